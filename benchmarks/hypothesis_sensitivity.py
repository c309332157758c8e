"""Benchmark: how far the hypothesis study's line criterion (a) moves under round-off.

    python benchmarks/hypothesis_sensitivity.py [--eps 0 1e-12 -1e-12 1e-9 -1e-9]

For each hypothesis at its plausible values (its section, tuned K_v, as the study runs it),
K_p of both axes is multiplied by (1 + eps) and the 19.4 Hz line / local floor ratio of the
peak envelope (``hypotheses.line_ratio``, the study's (a) at >= 3) is printed per axis. A
smooth model gives the same ratio for every eps; a model with quantisation (encoder, current
sensor) is a discontinuous closed loop, whose trajectory a change of 1e-12 moves, and with it
the ratio. Nothing here asserts a value; docs/model.md §7 gives a measured table.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--eps", type=float, nargs="+", default=[0.0, 1e-12, -1e-12, 1e-9, -1e-9])
    args = ap.parse_args()
    from cascade_tune.cosim import cosimulate
    from cascade_tune.experiment import load_experiment
    from cascade_tune.study import hypotheses as H
    from cascade_tune.study import paper
    from cascade_tune.summary import summarize

    exp = load_experiment("paper_2022")
    an = functools.partial(summarize, tol_hz=H.TOL_HZ,
                           extra_lines_hz=(paper.MOTOR_RESONANCE_HZ,), accuracy=False,
                           chatter=False, methods=("peaks",))
    print(f"line / floor ratio at 19.4 Hz, X / Y ('-': no local maximum), K_p x (1 + eps); "
          f"a line: >= {H.LINE_FLOOR_RATIO:g}")
    print("hypothesis | " + " | ".join(f"eps {e:+.0e}" for e in args.eps))
    for h in H.default_hypotheses():
        e0 = h.apply(exp)  # the tuned gains of a damping hypothesis are its own
        if h.section is not None:  # as the study: the run ends with the section it reads
            e0 = e0.with_window(t_end=min(e0.t_end, e0.sections[h.section][1]))
        cells = []
        for eps in args.eps:
            axes = {a: dataclasses.replace(e0.axes[a], gains=dataclasses.replace(
                e0.axes[a].gains, kp=e0.axes[a].gains.kp * (1.0 + eps))) for a in ("x", "y")}
            s = an(cosimulate(dataclasses.replace(e0, axes=axes)), section=h.section)
            r = [H.line_ratio(s, a) for a in ("x", "y")]
            cells.append(" / ".join("-" if v is None else f"{v[2]:.2f}" for v in r))
        print(f"{h.name} | " + " | ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
