"""``cascade-tune reproduce``: the whole paper reproduction from the shipped data."""

from __future__ import annotations

import sys
import textwrap

from . import count, emit_json, warn

#: Column widths of the console table (characters); longer cells wrap.
_WIDTHS = {"quantity": 34, "paper": 14, "ours": 30, "deviation": 18, "verdict": 14}


def add_parser(p) -> None:
    p.add_argument("--out", default="cascade-tune-report",
                   help="output directory for report.md, report.json and figures "
                        "(default: ./cascade-tune-report)")
    p.add_argument("--quick", action="store_true",
                   help="smoke run: 1.5 s of section A, three K_v values, no extra variants")
    p.add_argument("--experiment", default="paper_2022",
                   help="experiment TOML (default: the shipped paper_2022)")
    p.add_argument("--workers", type=count, default=None,
                   help="worker processes of the co-simulation variants (default: one per "
                        "CPU; 1 runs them in this process)")
    p.add_argument("--json", action="store_true",
                   help="print the report (rows, counts, not run, tables) as JSON")


def table_text(rows: list[dict]) -> str:
    """The verdict table for the console, every cell wrapped (never cut)."""
    cols = list(_WIDTHS)
    lines = ["  ".join(f"{c:<{_WIDTHS[c]}}" for c in cols)]
    lines.append("  ".join("-" * _WIDTHS[c] for c in cols))
    for r in rows:
        # a number keeps its unit: no break before "%" / "Hz", nor at hyphens
        cells = [[ln.replace("\xa0", " ") for ln in textwrap.wrap(
            str(r[c]).replace(" %", "\xa0%").replace(" Hz", "\xa0Hz"), _WIDTHS[c],
            break_on_hyphens=False)] or [""] for c in cols]
        for i in range(max(len(c) for c in cells)):
            lines.append("  ".join(f"{(c[i] if i < len(c) else ''):<{_WIDTHS[k]}}"
                                   for c, k in zip(cells, cols, strict=True)).rstrip())
    return "\n".join(lines)


def run(args) -> int:
    from .._early import start

    start(args.experiment)  # the first compile, while the rest is imported (_early)
    from ..study.reproduction import reproduce

    def say(msg):
        print(msg, file=sys.stderr, flush=True)

    rep = reproduce(args.out, quick=args.quick, experiment=args.experiment,
                    workers=args.workers, progress=say)
    warn(args, rep.warnings)
    if args.json:
        d = rep.as_dict()
        emit_json({k: d[k] for k in ("rows", "counts", "not_run", "tables", "hypotheses",
                                     "thresholds", "figures", "timing")})
        return 0
    print(table_text(rep.rows))
    print("\n" + ", ".join(f"{v}: {n}" for v, n in rep.counts().items()))
    if rep.not_run:
        print("not run: " + "; ".join(rep.not_run))
    if rep.hypotheses:
        from ..study import paper
        from ..study.hypotheses import markdown_table

        print(f"\nWhat excites the {paper.MOTOR_RESONANCE_HZ:g} Hz line (hypothesis study):\n"
              + markdown_table(rep.hypotheses))
    print(f"report (with the reasons): {args.out}/report.md  "
          f"(total {rep.timing.get('total', 0):.1f} s)")
    return 0
