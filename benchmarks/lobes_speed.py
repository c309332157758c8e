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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--speeds", type=int, default=200)
    ap.add_argument("--case", choices=CASES, action="append", default=None)
    args = ap.parse_args()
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
                res[method] = lobes(dyn, cond, rpm, method, a_max=a_max)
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
