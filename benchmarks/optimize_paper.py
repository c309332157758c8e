"""Wall time of vibration-aware tuning (issue 14): linear candidates and the whole optimize run.

Run::

    .venv/bin/python benchmarks/optimize_paper.py [--n 10000] [--skip-cli]

1. **Linear candidates**: ``--n`` random candidate sets of the X axis (K_p, T_i and a low-pass
   and a notch section of the current-setpoint filter, inside the default bounds of
   :func:`cascade_tune.optimize.tune_for_process`), each evaluated completely by
   :meth:`cascade_tune.optimize.AxisSearch.evaluate`: the TCP displacement and table
   acceleration at the first four tooth passing harmonics, margins (PM, GM, Ms, crossover) of
   the speed and position loops on the search grid, and the closed-loop poles of the
   candidates whose margins pass. Timed twice; the second (warm) figure counts.
2. **The whole command**: ``cascade-tune optimize paper_2022`` (baseline co-simulation of
   section A, search of both axes, fine re-check, 8 co-simulated verification candidates
   through ``sweep()`` with the default process pool) in a subprocess, warm (the numba
   cache is filled by a first run in this script if needed).

Timings only inform; nothing here is asserted and the tests never run this script.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine_info import print_header  # noqa: E402

import cascade_tune as cst  # noqa: E402
from cascade_tune.optimize import AxisSearch, harmonic_summary, process_load  # noqa: E402
from cascade_tune.sweeps import sweep  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=10000, help="linear candidates")
    ap.add_argument("--skip-cli", action="store_true", help="only the linear candidates")
    args = ap.parse_args(argv)
    print_header("vibration-aware tuning: linear candidates and cascade-tune optimize")
    exp = cst.load_experiment("paper_2022")
    b = sweep(exp, gains=[{}], analyse=harmonic_summary, max_workers=1,
              t_end=exp.sections["A"][1])
    b.raise_for_errors()
    load = process_load(b.summaries[0])
    srch = AxisSearch(exp.axes["x"], load, "x")
    lo, hi = np.array(srch.scipy_bounds()).T
    X = lo + (hi - lo) * np.random.default_rng(0).random((args.n, len(lo)))
    print(f"search grid: {len(srch.omega)} frequencies; free parameters: {srch.free}")
    for run in ("cold", "warm"):
        t0 = time.perf_counter()
        r = srch.evaluate(X)
        dt = time.perf_counter() - t0
        print(f"{run}: {args.n} linear candidates in {dt:.2f} s "
              f"({1e3 * dt / args.n:.3f} ms each); feasible {int((r['violation'] == 0).sum())}")
    if args.skip_cli:
        return 0
    exe = Path(sys.executable).with_name("cascade-tune")
    cmd = [str(exe), "optimize", "paper_2022", "--json"]
    for run in ("first", "warm"):
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True)
        dt = time.perf_counter() - t0
        print(f"{run}: `cascade-tune optimize paper_2022` (8 co-simulated verifications) "
              f"{dt:.1f} s wall, exit {p.returncode}")
    import json

    d = json.loads(p.stdout)
    t = d["timing"]
    print("  phases (s): baseline cosim {:.1f}, search {:.1f} ({} linear candidates), "
          "verification {:.1f}, total in-process {:.1f}".format(
              t["baseline_s"], t["search_s"], t["linear_candidates"],
              t.get("verification_s", 0.0), t["total_s"]))
    for a, c in d["cosimulated"].items():
        print(f"  {a}: co-simulated TCP at f_t {100 * c['change_f_t']:+.1f} %, "
              f"RMS of 4 harmonics {100 * c['change_rms']:+.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
