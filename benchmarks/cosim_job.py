"""Benchmark: one co-simulation job warm, median of several runs (before/after comparisons).

    python benchmarks/cosim_job.py paper_2022 [--repeats N] [--engine compiled|shapely]
    python benchmarks/cosim_job.py benchmarks/jobs/slot_arc/slot_arc.toml
    python benchmarks/cosim_job.py paper_2022 --ab-precut   (A/B: entry pre-cut off / on)

Prints one line: ``job, engine, median wall (s), simulated (s), real-time factor, us per
co-simulated step, peak RSS (MB)``, then the per-chunk cost of the first and last seconds.
Runs on any checkout (``PYTHONPATH=<checkout>/src`` for an older one, which has no
``engine`` argument: leave ``--engine`` out there). Nothing here asserts a timing.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import time


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("job")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--engine", default=None)
    ap.add_argument("--ab-precut", action="store_true",
                    help="alternate runs without and with the entry pre-cut; both medians")
    args = ap.parse_args()
    from cascade_tune.cosim import cosimulate
    from cascade_tune.experiment import load_experiment

    exp = load_experiment(args.job).with_window(warmup=0.0)
    kw = {} if args.engine is None else {"engine": args.engine}
    cosimulate(exp, t_end=exp.t_start + 0.05, **kw)  # compile / load the numba cache
    if args.ab_precut:
        walls = {False: [], True: []}
        for _ in range(max(1, args.repeats)):
            for pc in (False, True):
                t0 = time.perf_counter()
                cosimulate(exp, precut=pc, **kw)
                walls[pc].append(time.perf_counter() - t0)
        sim = exp.t_end - exp.t_start
        for pc, w in walls.items():
            med = statistics.median(w)
            print(f"{exp.name}: precut {'on ' if pc else 'off'}: wall {med:.3f} s (min "
                  f"{min(w):.3f}, max {max(w):.3f}) -> {sim / med:.1f}x real time")
        print(f"on/off: {statistics.median(walls[True]) / statistics.median(walls[False]):.3f}")
        return 0
    walls = []
    for _ in range(max(1, args.repeats)):
        t0 = time.perf_counter()
        r = cosimulate(exp, **kw)
        walls.append(time.perf_counter() - t0)
    med = statistics.median(walls)
    sim = exp.t_end - exp.t_start
    n_all = round(exp.t_end / exp.dt) + 1  # the ideal-axes entry cut included
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    eng = r.meta.get("engine", "shapely (base)")
    print(f"{exp.name}: engine {eng}, wall {med:.3f} s (min {min(walls):.3f}, max "
          f"{max(walls):.3f}, {len(walls)} runs) for {sim:.2f} s simulated -> "
          f"{sim / med:.1f}x real time; {med / n_all * 1e6:.2f} us per step "
          f"({n_all} steps incl. the entry cut); peak RSS {rss:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
