"""Process-step benchmark: the fast path vs the literal per-step shapely reference.

    python benchmarks/geometry.py            # same 1 s of section A, both methods
    python benchmarks/geometry.py --paper    # the whole paper experiment + figures

Not run by the tests (no timing assertions). The first mode runs the fast path up to the
start of the window to obtain the workpiece as cut so far, then simulates the same 1 s of
cutting from that polygon with both methods and prints the time per step, their ratio and
the largest chip-thickness difference. ``--paper`` runs the whole experiment of
data/experiments/paper_2022.toml with ideal axes, prints µs/step over the first and the last
second of section A, and writes figs/process_*.png (override with --out).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cascade_tune.process import Workpiece, load_process_setup, simulate_process


def _warm_up(setup):
    """Load the compiled kernels (numba cache) so that they are not timed."""
    import warnings

    sp = setup.setpoints()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the first 30 ms do not cut
        simulate_process(sp.slice(0, 300), setup.cutter, setup.workpiece, setup.material)


def compare(seconds: float = 1.0, t_offset: float = 0.5, repeat: int = 3) -> None:
    setup = load_process_setup("paper_2022")
    _warm_up(setup)
    sp = setup.setpoints()
    a = sp.samples_of_n(setup.sections["A"])
    i0 = a.start + int(round(t_offset / setup.dt))
    i1 = i0 + int(round(seconds / setup.dt))
    before = simulate_process(sp.slice(0, i0), setup.cutter, setup.workpiece, setup.material)
    wp = Workpiece(before.polygon_final, a_p=setup.a_p)
    # start one sample early: the sweep from i0-1 to i0 (already removed in `before`) is
    # then the first sweep of the window; the chip of that first sample is not compared
    window = sp.slice(i0 - 1, i1)
    print(f"window: t = {sp.t[i0]:.3f} .. {sp.t[i1 - 1]:.3f} s ({i1 - i0} steps of section A),"
          f" workpiece with {len(np.asarray(wp.polygon.exterior.coords))} vertices")
    res = {}
    for method, reps in (("fast", repeat), ("reference", 1)):
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            res[method] = simulate_process(window, setup.cutter, wp, setup.material,
                                           method=method)
            times.append(time.perf_counter() - t0)
        el = min(times)
        print(f"  {method:9s}: {el:7.3f} s  = {el / (i1 - i0 + 1) * 1e6:8.2f} us/step"
              + (f" (best of {reps})" if reps > 1 else ""))
        res[method + "_t"] = el
    dh = np.abs(res["fast"].h[1:] - res["reference"].h[1:]).max()
    dF = np.abs(res["fast"].F[1:] - res["reference"].F[1:]).max()
    print(f"  ratio reference/fast: {res['reference_t'] / res['fast_t']:.1f}")
    print(f"  max |h_fast - h_ref| = {dh * 1e3:.3e} mm,  max |F_fast - F_ref| = {dF:.3e} N,  "
          f"h_max = {res['fast'].h[1:].max() * 1e3:.4f} mm")
    sd = res["fast"].polygon_final.symmetric_difference(res["reference"].polygon_final).area
    print(f"  final polygons: symmetric difference {sd * 1e6:.3e} mm^2")


def paper(out: Path, repeat: int = 3) -> None:
    setup = load_process_setup("paper_2022")
    _warm_up(setup)
    sp = setup.setpoints()
    secs = {}
    for label, nn in setup.sections.items():
        sl = sp.samples_of_n(nn)
        secs[label] = (sp.t[sl.start - 1], sp.t[sl.stop - 1])
    ta0, ta1 = secs["A"]
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = setup.simulate()
        el = time.perf_counter() - t0
        runs.append((el, res.us_per_step(ta0, ta0 + 1.0), res.us_per_step(ta1 - 1.0, ta1)))
    n = len(res.t)
    el, first, last = (min(r[i] for r in runs) for i in range(3))
    print(f"paper experiment: {n} steps ({res.t[-1]:.2f} s simulated) in {el:.2f} s = "
          f"{el / n * 1e6:.2f} us/step overall ({res.block_steps} steps per removal batch; "
          f"best of {repeat} runs, wall clock)")
    print(f"section A: first second {first:.2f} us/step, last second {last:.2f} us/step")
    print("  per run (total s, first s, last s of A in us/step): "
          + ", ".join(f"({a:.2f}, {b:.2f}, {c:.2f})" for a, b, c in runs))
    for label, (a, b) in secs.items():
        m = (res.t > a) & (res.t <= b)
        Fm = res.F[m].mean(axis=0)
        print(f"  section {label}: {a:.3f}-{b:.3f} s ({b - a:.3f} s), mean F = "
              f"({Fm[0]:.1f}, {Fm[1]:.1f}) N, max h = {res.h[m].max() * 1e3:.4f} mm")
    print(f"removed {res.area_removed * 1e6:.2f} mm^2 (strip 8 x 60 = 480 mm^2)")
    _figures(setup, sp, res, secs, out)


def _figures(setup, sp, res, secs, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import shapely

    out.mkdir(parents=True, exist_ok=True)
    mm = 1e3
    colors = {"A": "tab:blue", "B": "tab:orange", "C": "tab:green"}

    # --- workpiece before / after, tool path, sections
    fig, ax = plt.subplots(1, 2, figsize=(12, 5.6), sharex=True, sharey=True)
    for a, geom, title in ((ax[0], res.polygon_initial, "before"),
                           (ax[1], res.polygon_final, "after")):
        for poly in shapely.get_parts(geom):
            x, y = poly.exterior.xy
            a.fill(np.asarray(x) * mm, np.asarray(y) * mm, color="0.8", ec="k", lw=0.8)
        a.plot(sp.x * mm, sp.y * mm, color="0.4", lw=0.8, ls="--", label="tool path (TCP)")
        for label, (t0, t1) in secs.items():
            m = (sp.t >= t0) & (sp.t <= t1)
            a.plot(sp.x[m] * mm, sp.y[m] * mm, color=colors[label], lw=3, label=f"section {label}")
        for t_mark in (secs["A"][0], secs["C"][1]):
            i = int(np.searchsorted(res.t, t_mark))
            circ = plt.Circle((res.x[i] * mm, res.y[i] * mm), setup.cutter.radius * mm,
                              fill=False, color="tab:red", lw=0.8)
            a.add_patch(circ)
        a.set_title(f"workpiece {title} ({geom.area * 1e6:.0f} mm²)")
        a.set_aspect("equal")
        a.set_xlabel("X in mm")
        a.grid(alpha=0.3)
    ax[0].set_ylabel("Y in mm")
    ax[0].legend(loc="lower left", fontsize=8)
    fig.suptitle("Paper experiment (Sect. 4): 60 x 60 mm X2CrNiMo17-12-2 rotated 45°, "
                 "D = 40 mm, a_e = 8 mm, climb; tool at start of A and end of C in red")
    fig.tight_layout()
    fig.savefig(out / "process_workpiece.png", dpi=120)
    plt.close(fig)

    # --- force trace
    fig, ax = plt.subplots(3, 1, figsize=(12, 9))
    ax[0].plot(res.t, res.F[:, 0], lw=0.3, label="F_x")
    ax[0].plot(res.t, res.F[:, 1], lw=0.3, label="F_y")
    for label, (t0, t1) in secs.items():
        ax[0].axvspan(t0, t1, color=colors[label], alpha=0.12)
        ax[0].text(0.5 * (t0 + t1), ax[0].get_ylim()[1] * 0.9 if label else 0, label,
                   ha="center")
    ax[0].set_ylabel("force on tool in N")
    ax[0].set_title("Ideal axes: force of the workpiece on the tool (tangential Kienzle, "
                    "paper model), sections A/B/C shaded")
    ax[0].legend(loc="upper right")
    tb = secs["B"][0]
    m = (res.t > tb - 0.06) & (res.t < tb + 0.06)
    ax[1].plot(res.t[m], res.F[m, 0], label="F_x")
    ax[1].plot(res.t[m], res.F[m, 1], label="F_y")
    ax[1].plot(res.t[m], np.hypot(*res.F[m].T), "k", lw=0.8, label="|F|")
    ax[1].axvline(tb, color="k", ls=":")
    ax[1].set_title("zoom: transition A -> B (f_z 0.1 -> 0.05 mm), tooth period 15.1 ms")
    ax[1].set_ylabel("N")
    ax[1].legend(loc="upper right")
    for j in range(setup.cutter.teeth):
        ax[2].plot(res.t[m], res.h[m, j] * mm, lw=1, label=f"tooth {j + 1}")
    ax[2].axvline(tb, color="k", ls=":")
    ax[2].set_ylabel("chip thickness h in mm")
    ax[2].set_xlabel("t in s")
    ax[2].legend(loc="upper right", ncol=5, fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "process_forces.png", dpi=120)
    plt.close(fig)

    # --- cost per step along the run
    fig, ax = plt.subplots(figsize=(10, 3.5))
    ends = np.append(res.block_start[1:], res.t.size)
    steps = ends - res.block_start
    us = res.block_seconds / steps * 1e6
    full = steps >= 0.5 * res.block_steps  # the short last batch is not representative
    ax.plot(res.t[res.block_start][full], us[full], lw=0.6)
    for label, (t0, t1) in secs.items():
        ax.axvspan(t0, t1, color=colors[label], alpha=0.12)
    ax.set_xlabel("t in s")
    ax.set_ylabel("µs per step")
    ax.set_title("Fast path: wall time per 0.1 ms step (kernel + window + material removal), "
                 "per removal batch")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "process_timing.png", dpi=120)
    plt.close(fig)
    print(f"figures: {out}/process_workpiece.png, process_forces.png, process_timing.png")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paper", action="store_true", help="whole experiment + figures")
    ap.add_argument("--seconds", type=float, default=1.0, help="compared window length, s")
    ap.add_argument("--out", type=Path, default=Path("figs"), help="figure directory")
    ap.add_argument("--repeat", type=int, default=3, help="timing runs (best is printed)")
    args = ap.parse_args()
    if args.paper:
        paper(args.out, args.repeat)
    else:
        compare(args.seconds, repeat=args.repeat)


if __name__ == "__main__":
    main()
