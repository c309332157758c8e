"""Benchmark and agreement check: the compiled and the shapely engine with tool-tip modes.

    python benchmarks/cosim_tool_engines.py [--factors 0.6,1.5] [--resolution 10e-6 ...]
        [--duration 0.3] [--limit-mm 1.088] [--repeats 1]

The tool of docs/model.md §11.4 (ASSUMED: one mode per direction, 900 Hz, zeta 0.02,
k 2e7 N/m; linear force model K_tc 2e9, K_rc 0.6e9 N/m^2) on the paper's cut at ``factor``
times the FDM limit depth (1.088 mm at 796 rpm), 0.1 s warm-up, ``--duration`` analysed.
Prints per run and engine (and dexel spacing): chatter.detected, chatter.frequency_hz, the
RMS of the TCP vibration (tcp - ref, mean removed, X and Y together), the RMS tool deflection,
the mean force magnitude, the RMS chip thickness of the engaged samples and the wall time
(warm; median of ``--repeats`` runs, interleaved over the engines), then the compiled
engine's differences to the shapely one. Nothing here asserts anything.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time

import numpy as np


def _figures(r) -> dict:
    from cascade_tune.chatter import chatter_of

    a = r.analysed
    c = chatter_of(r)
    vib = [r[f"tcp_{d}"][a] - r[f"{d}_ref"][a] for d in ("x", "y")]
    vib = np.concatenate([v - v.mean() for v in vib])
    defl = np.concatenate([r[f"tool_d{d}"][a] - r[f"tool_d{d}"][a].mean() for d in ("x", "y")])
    h = r["h"][a]
    return {
        "detected": bool(c.detected),
        "f_hz": c.frequency_hz,
        "ratio": float(c.ratio),
        "tcp_rms_um": float(np.sqrt(np.mean(vib**2))) * 1e6,
        "tool_rms_um": float(np.sqrt(np.mean(defl**2))) * 1e6,
        "F_mean_N": float(np.mean(np.hypot(r["F_x"][a], r["F_y"][a]))),
        "h_rms_um": float(np.sqrt(np.mean(h[h > 0] ** 2))) * 1e6,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--factors", default="0.6,1.5")
    ap.add_argument("--resolution", type=float, nargs="+", default=[10e-6])
    ap.add_argument("--duration", type=float, default=0.3)
    ap.add_argument("--limit-mm", type=float, default=1.088)
    ap.add_argument("--no-shapely", action="store_true")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    import cascade_tune as cst
    from cascade_tune.cosim import cosimulate

    mode = cst.ToolMode(f_hz=900.0, zeta=0.02, k_N_m=2e7)
    tool = cst.ToolDynamics(x=(mode,), y=(mode,))
    cc = cst.CuttingCoefficients(K_tc=2e9, K_rc=0.6e9)
    base = cst.load_experiment("paper_2022").with_window(warmup=0.1)

    def variant(a_p):
        wp = dataclasses.replace(base.process.workpiece, a_p=a_p)
        p = dataclasses.replace(base.process, workpiece=wp, tool_dynamics=tool,
                                force_model="linear", cutting_coefficients=cc)
        return dataclasses.replace(base, process=p)

    e = variant(1e-3)
    for eng in ("compiled", "shapely"):  # compile / load the numba cache
        cosimulate(e, t_start=e.t_start, t_end=e.t_start + 0.01, engine=eng)
    for fac in (float(f) for f in args.factors.split(",")):
        e = variant(fac * args.limit_mm * 1e-3)
        kw = dict(t_start=e.t_start, t_end=e.t_start + args.duration)
        cases = ([] if args.no_shapely else [("shapely", None)]) + [
            ("compiled", s) for s in args.resolution]
        walls = {c: [] for c in cases}
        out = {}
        for _ in range(max(1, args.repeats)):
            for eng, s in cases:
                t0 = time.perf_counter()
                out[eng, s] = cosimulate(e, engine=eng, **({} if s is None else
                                                            {"resolution": s}), **kw)
                walls[eng, s].append(time.perf_counter() - t0)
        runs = [(eng, s, out[eng, s], statistics.median(walls[eng, s])) for eng, s in cases]
        ref = None
        for eng, s, r, wall in runs:
            f = _figures(r)
            tag = eng if s is None else f"{eng} s={s * 1e6:g}um"
            fh = "none" if f["f_hz"] is None else f"{f['f_hz']:.1f} Hz"
            line = (f"{fac:.2f}x limit ({e.process.a_p * 1e3:.3f} mm) {tag:>22}: "
                    f"chatter {f['detected']!s:5} at {fh:>9}, ratio {f['ratio']:.3f}, "
                    f"TCP vib {f['tcp_rms_um']:.3f} um RMS, tool {f['tool_rms_um']:.3f} um, "
                    f"|F| mean {f['F_mean_N']:.2f} N, h RMS {f['h_rms_um']:.3f} um, "
                    f"wall {wall:.2f} s")
            if ref is not None:
                d = {k: f[k] / ref[k] - 1 for k in ("tcp_rms_um", "F_mean_N", "h_rms_um")}
                line += (f"  | vs shapely: TCP vib {d['tcp_rms_um']:+.2%}, |F| "
                         f"{d['F_mean_N']:+.2%}, h RMS {d['h_rms_um']:+.2%}")
                if f["f_hz"] is not None and ref["f_hz"] is not None:
                    line += f", f {f['f_hz'] - ref['f_hz']:+.2f} Hz"
            if eng == "shapely":
                ref = f
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
