"""Wall time of 200 speeds of stability lobes: FDM (reference) and ZOA (fast).

Cases (5 000-25 000 rpm, Z = 2, K_t = 6e8, K_n = 2e8 N/m^2; the textbook benchmark of
Insperger & Stépán 2004, Sect. 5: one mode 922 Hz, zeta 0.011, m = 0.03993 kg):

* ``1dof slot``: 1 DOF (feed direction x), slotting (a/D = 1);
* ``1dof 0.05``: 1 DOF, a/D = 0.05 down milling;
* ``2dof+axes slot``: the mode in x and y plus the closed cascades' compliance of the
  shipped ``paper_2022`` machine (its gains and filters), slotting.

Targets (docs/model.md §9): FDM <= 20 s, ZOA <= 1 s wall on 2 cores. Prints wall and CPU time
(``time.process_time``, all threads of this process): on a shared machine the wall time is
the CPU time plus the waiting for the cores. Medians of ``--repeat`` runs, the methods
alternated inside each repeat.

    nice -n 10 python benchmarks/lobes_speed.py [--repeat 3] [--speeds 200] [--case NAME]
                                                [--samples S]

``--samples S``: FDM steps per period of the highest mode instead of the default rule (14.4
is the previous implementation's rule, 12 x 1.2, for a like-for-like time).

``--convergence``: instead, the FDM limit depth at a low (5 000 rpm) and a high (25 000 rpm)
speed of each case with the steps rule of :func:`cascade_tune.lobes.steps_per_speed`
(``samples`` per period of the highest mode, floor ``steps``) and with both doubled, the
relative change, and the time of one speed; ``--paper-tool`` adds the shipped
``paper_2022_tool`` at its own 796 rpm (Z = 5, modes 720/780 Hz, the feed axes in the loop).

    nice -n 10 python benchmarks/lobes_speed.py --convergence [--samples 6 12 24] [--paper-tool]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from cascade_tune.lobes import CuttingConditions, MillingDynamics, lobes
from cascade_tune.process import ToolDynamics, ToolMode

CASES = ("1dof slot", "1dof 0.05", "2dof+axes slot")


def case(name):
    """``(MillingDynamics, CuttingConditions)`` of a benchmark case (module docstring)."""
    mode = ToolMode.from_mass(922.0, 0.011, 0.03993)
    ae = 0.05 if name.endswith("0.05") else 1.0
    cond = CuttingConditions.from_immersion(2, 6e8, 2e8, ae, "down", beta=0.0, spin=-1)
    if name.startswith("1dof"):
        return MillingDynamics(ToolDynamics(x=(mode,))), cond
    from cascade_tune.experiment import load_experiment
    from cascade_tune.linear import linear_model

    exp = load_experiment("paper_2022")
    axes = {d: linear_model(exp.axes[d]) for d in ("x", "y")}
    return MillingDynamics(ToolDynamics(x=(mode,), y=(mode,)), axes=axes), cond


def convergence(names, samples_list, steps, paper_tool):
    """Limit depth with the steps rule and with the rule doubled (module docstring)."""
    from cascade_tune.lobes import SAMPLES_PER_PERIOD, highest_frequency, steps_per_speed

    runs = [(name, *case(name), rpm) for name in names for rpm in (5000.0, 25000.0)]
    if paper_tool:
        from cascade_tune.experiment import load_experiment
        from cascade_tune.lobes import cutting_conditions, milling_dynamics

        exp = load_experiment("paper_2022_tool")
        cond = cutting_conditions(exp)
        runs.append(("paper_2022_tool", milling_dynamics(exp), cond, cond.rpm))
    for name, dyn, cond, rpm in runs:
        f_hi = highest_frequency(dyn)
        tau = 60.0 / (cond.teeth * rpm)
        a_max = 20.0 * lobes(dyn, cond, [rpm], "zoa").a_min
        for s in samples_list or [SAMPLES_PER_PERIOD]:
            out = []
            for k in (1, 2):
                m = int(steps_per_speed(dyn, cond, [rpm], k * steps, k * s)[0])
                t0 = time.perf_counter()
                r = lobes(dyn, cond, [rpm], "fdm", steps=m, samples_per_period=0, a_max=a_max)
                out.append((m, float(r.a_lim_m[0]), time.perf_counter() - t0))
            (m1, a1, t1), (m2, a2, t2) = out
            print(f"{name:>15} {rpm:7.0f} rpm ({f_hi * tau:5.2f} periods of {f_hi:.0f} Hz per "
                  f"tooth period), samples {s:g}, floor {steps}: m {m1:4d} -> {m2:4d}: a_lim "
                  f"{a1 * 1e3:.5g} -> {a2 * 1e3:.5g} mm, change {100 * (a2 / a1 - 1):+.2f} %; "
                  f"one speed {t1:.2f} s -> {t2:.2f} s", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--speeds", type=int, default=200)
    ap.add_argument("--case", choices=CASES, action="append", default=None)
    ap.add_argument("--convergence", action="store_true")
    ap.add_argument("--samples", type=float, nargs="+", default=None)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--paper-tool", action="store_true")
    args = ap.parse_args()
    if args.convergence:
        convergence(args.case or CASES, args.samples, args.steps, args.paper_tool)
        return
    rpm = np.linspace(5000.0, 25000.0, args.speeds)
    for name in args.case or CASES:
        dyn, cond = case(name)
        a_max = lobes(dyn, cond, rpm, "zoa").a_max
        wall = {"zoa": [], "fdm": []}
        cpu = {"zoa": [], "fdm": []}
        res = {}
        for _ in range(args.repeat):
            for method in ("zoa", "fdm"):
                t0, c0 = time.perf_counter(), time.process_time()
                kw = {} if args.samples is None else {"samples_per_period": args.samples[0]}
                res[method] = lobes(dyn, cond, rpm, method, a_max=a_max, **kw)
                wall[method].append(time.perf_counter() - t0)
                cpu[method].append(time.process_time() - c0)
        for method in ("zoa", "fdm"):
            r = res[method]
            print(f"{name:>15} {method}: {args.speeds} speeds, wall median "
                  f"{statistics.median(wall[method]):6.2f} s, CPU median "
                  f"{statistics.median(cpu[method]):6.2f} s; min a_lim {r.a_min * 1e3:.4g} mm "
                  f"at {r.rpm[np.argmin(r.a_lim_m)]:.0f} rpm", flush=True)


if __name__ == "__main__":
    main()
