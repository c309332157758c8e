"""The compiled engagement kernel against the shapely reference engine (issue 19's figures).

    python benchmarks/engine_agreement.py [--programs N] [--no-jobs] [--resolution UM ...]

1. Seeded random programs (the generator of tests/test_engagement_kernel.py), process alone:
   worst chip difference per tooth and step (max and 99.5 % quantile), and the relative
   differences of the RMS chip, the mean force and the removed area.
2. The paper job and the slot-and-arc job, co-simulated with both engines: per section the
   mean cutting force, the RMS chip thickness and the table acceleration at k f_t (k = 1..3,
   one DFT bin over the section's whole tooth periods), relative differences; with
   ``--resolution``, the compiled engine at each dexel spacing given (um) against the one
   shapely run (the error of the small lines falls as s^2).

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
    args = ap.parse_args()
    random_programs(args.programs)
    if not args.no_jobs:
        job("paper_2022", args.resolution)
        job(str(HERE / "jobs" / "slot_arc" / "slot_arc.toml"), args.resolution)
    return 0


if __name__ == "__main__":
    sys.exit(main())
