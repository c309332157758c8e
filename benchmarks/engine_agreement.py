"""The compiled engagement kernel against the shapely reference engine (issue 19's figures).

    python benchmarks/engine_agreement.py [--programs N] [--no-jobs] [--resolution UM ...]
                                          [--dt-half]

1. Seeded random programs (the generator of tests/test_engagement_kernel.py), process alone:
   worst chip difference per tooth and step (max and 99.5 % quantile), and the relative
   differences of the RMS chip, the mean force and the removed area.
2. The paper job and the slot-and-arc job, co-simulated with both engines: per section the
   mean cutting force, the RMS chip thickness and the table acceleration at k f_t (k = 1..3,
   one DFT bin over the section's whole tooth periods), relative differences; with
   ``--resolution``, the compiled engine at each dexel spacing given (um) against the one
   shapely run (the error of the small lines falls with s); with ``--dt-half``, both engines
   again at dt/2: how far each k f_t line moves with the time step (its numerical resolution
   at the job's dt) beside the engines' difference at either step.

Not part of the test run.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _rms(h):
    h = h[h > 0]
    return float(np.sqrt(np.mean(h**2))) if h.size else 0.0


def _rel(a, b):
    return abs(a / b - 1.0) if b else abs(a - b)


def random_programs(n):
    sys.path.insert(0, str(HERE.parent / "tests"))
    from test_engagement_kernel import _random_job

    from cascade_tune.process import load_material, simulate_process

    steel = load_material()
    worst = dict(h_max=0.0, h_q995=0.0, rms=0.0, force=0.0, area=0.0)
    for seed in range(n):
        prog, cutter, wp, t_end = _random_job(seed)
        c = simulate_process(prog, cutter, wp, steel, t_end=t_end)
        r = simulate_process(prog, cutter, wp, steel, t_end=t_end, engine="shapely")
        eng = (c.h > 0) | (r.h > 0)
        dh = np.abs(c.h - r.h)[eng]
        f = (np.linalg.norm(c.F.mean(0)), np.linalg.norm(r.F.mean(0)))
        row = dict(h_max=dh.max(), h_q995=np.quantile(dh, 0.995), rms=_rel(_rms(c.h), _rms(r.h)),
                   force=_rel(*f), area=_rel(c.area_removed, r.area_removed))
        print(f"  seed {seed}: {cutter.teeth} teeth D {cutter.diameter * 1e3:.1f} mm, "
              f"{eng.sum()} engaged tooth-steps: chip max {row['h_max'] * 1e6:.3f} um, "
              f"99.5 % {row['h_q995'] * 1e6:.2e} um, RMS chip {row['rms'] * 100:.4f} %, "
              f"mean force {row['force'] * 100:.4f} %, area {row['area'] * 100:.4f} %")
        for k in worst:
            worst[k] = max(worst[k], row[k])
    print(f"worst over {n} programs: chip max {worst['h_max'] * 1e6:.3f} um, 99.5 % "
          f"{worst['h_q995'] * 1e6:.2e} um; RMS chip {worst['rms'] * 100:.4f} %, mean force "
          f"{worst['force'] * 100:.4f} %, removed area {worst['area'] * 100:.4f} %")


def _bin(x, t, f):
    return 2 * abs(np.mean((x - x.mean()) * np.exp(-2j * math.pi * f * t)))


def job(name, resolutions=(None,)):
    from cascade_tune.cosim import cosimulate
    from cascade_tune.experiment import load_experiment

    exp = load_experiment(name)
    r = cosimulate(exp, engine="shapely")
    for res in resolutions:
        if res is not None:
            print(f"  dexel spacing {res:g} um:")
        c = cosimulate(exp) if res is None else cosimulate(exp, resolution=res * 1e-6)
        _compare(exp, c, r)


def _lines(exp, res):
    """``{(section, axis, k): |a(k f_t)|}`` of a run, as in :func:`_compare`."""
    cut = exp.process.cutter
    out = {}
    for lab in exp.sections:
        sl = res.section(lab)
        t = res.t[sl]
        w = float(exp.setpoints.spindle_speed[int(round(t[len(t) // 2] / exp.dt))])
        ft = cut.tooth_passing_frequency(w)
        k1 = int(round(int((t[-1] - t[0]) * ft) / ft / exp.dt))
        sc = slice(sl.start, sl.start + k1)
        for ax in ("x", "y"):
            for k in (1, 2, 3):
                out[(lab, ax, k)] = _bin(res[f"{ax}.a_table"][sc], res.t[sc], k * ft)
    return out


def dt_half(name):
    """Each k f_t line at the job's dt and at dt/2, both engines."""
    from cascade_tune.cosim import cosimulate
    from cascade_tune.experiment import load_experiment

    exp = load_experiment(name)
    half = exp.with_dt(exp.dt / 2)
    L = {(e.dt, eng): _lines(e, cosimulate(e, engine=eng))
         for e in (exp, half) for eng in ("shapely", "compiled")}
    worst = dict(step=0.0, eng=0.0, eng_half=0.0)
    for key, r1 in L[(exp.dt, "shapely")].items():
        r2 = L[(half.dt, "shapely")][key]
        c1, c2 = L[(exp.dt, "compiled")][key], L[(half.dt, "compiled")][key]
        print(f"  {exp.name} {key[0]} a_{key[1]}({key[2]} f_t): shapely {r1:.4g} m/s^2, at dt/2 "
              f"{r2:.4g} ({(r2 / r1 - 1) * 100:+.2f} %); compiled vs shapely "
              f"{_rel(c1, r1) * 100:.3f} % at dt, {_rel(c2, r2) * 100:.3f} % at dt/2")
        worst["step"] = max(worst["step"], _rel(r2, r1))
        worst["eng"] = max(worst["eng"], _rel(c1, r1))
        worst["eng_half"] = max(worst["eng_half"], _rel(c2, r2))
    print(f"worst over {exp.name}'s lines: change with dt/2 {worst['step'] * 100:.2f} %, engines "
          f"{worst['eng'] * 100:.3f} % at dt, {worst['eng_half'] * 100:.3f} % at dt/2")


def _compare(exp, c, r):
    cut = exp.process.cutter
    worst = dict(force=0.0, rms=0.0, acc=0.0, h=0.0)
    for lab in exp.sections:
        sl_c, sl_r = c.section(lab), r.section(lab)
        t = c.t[sl_c]
        w = float(exp.setpoints.spindle_speed[int(round(t[len(t) // 2] / exp.dt))])
        ft = cut.tooth_passing_frequency(w)
        m = int((t[-1] - t[0]) * ft)  # whole tooth periods
        k1 = int(round(m / ft / exp.dt))
        sc = slice(sl_c.start, sl_c.start + k1)
        sr = slice(sl_r.start, sl_r.start + k1)
        fc = np.hypot(c["F_x"][sc].mean(), c["F_y"][sc].mean())
        fr = np.hypot(r["F_x"][sr].mean(), r["F_y"][sr].mean())
        line = [f"  {exp.name} {lab}: mean |F| {fc:.2f} vs {fr:.2f} N ({_rel(fc, fr) * 100:.4f} %)",
                f"RMS chip {_rel(_rms(c['h'][sc]), _rms(r['h'][sr])) * 100:.4f} %"]
        worst["force"] = max(worst["force"], _rel(fc, fr))
        worst["rms"] = max(worst["rms"], _rel(_rms(c["h"][sc]), _rms(r["h"][sr])))
        worst["h"] = max(worst["h"], float(np.abs(c["h"][sc] - r["h"][sr]).max()))
        tt = c.t[sc]
        for ax in ("x", "y"):
            for k in (1, 2, 3):
                a_c = _bin(c[f"{ax}.a_table"][sc], tt, k * ft)
                a_r = _bin(r[f"{ax}.a_table"][sr], tt, k * ft)
                worst["acc"] = max(worst["acc"], _rel(a_c, a_r))
                line.append(f"a_{ax}({k} f_t) {a_c:.4g} vs {a_r:.4g} m/s^2 "
                            f"({_rel(a_c, a_r) * 100:.3f} %)")
        print(", ".join(line))
    print(f"worst over {exp.name}'s sections: mean force {worst['force'] * 100:.4f} %, RMS chip "
          f"{worst['rms'] * 100:.4f} %, table acceleration at k f_t {worst['acc'] * 100:.3f} %, "
          f"chip max {worst['h'] * 1e6:.3f} um")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--programs", type=int, default=8)
    ap.add_argument("--no-jobs", action="store_true")
    ap.add_argument("--resolution", type=float, nargs="+", default=[None],
                    help="dexel spacings of the compiled engine, um (default: its default)")
    ap.add_argument("--dt-half", action="store_true",
                    help="also both engines at dt/2: the k f_t lines' change with the step")
    args = ap.parse_args()
    random_programs(args.programs)
    if not args.no_jobs:
        job("paper_2022", args.resolution)
        job(str(HERE / "jobs" / "slot_arc" / "slot_arc.toml"), args.resolution)
    if args.dt_half:
        dt_half("paper_2022")
        dt_half(str(HERE / "jobs" / "slot_arc" / "slot_arc.toml"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
