"""``cascade-tune reproduce``: the whole paper reproduction from the shipped data."""

from __future__ import annotations

import sys

from . import emit_json


def add_parser(p) -> None:
    p.add_argument("--out", default="cascade-tune-report",
                   help="output directory for report.md, report.json and figures "
                        "(default: ./cascade-tune-report)")
    p.add_argument("--quick", action="store_true",
                   help="smoke run: 1.5 s of section A, three K_v values, no extra variants")
    p.add_argument("--experiment", default="paper_2022",
                   help="experiment TOML (default: the shipped paper_2022)")
    p.add_argument("--json", action="store_true", help="print the report table as JSON")


def run(args) -> int:
    from ..reproduce import reproduce

    def say(msg):
        print(msg, file=sys.stderr, flush=True)

    rep = reproduce(args.out, quick=args.quick, experiment=args.experiment, progress=say)
    if args.json:
        emit_json({"rows": rep.rows, "figures": rep.figures, "timing": rep.timing,
                   "hypotheses": rep.hypotheses})
        return 0
    w = max(len(r["quantity"]) for r in rep.rows)
    for r in rep.rows:
        print(f"{r['quantity']:<{w}}  paper {str(r['paper']):>14}  ours {str(r['ours'])[:60]:<60}"
              f"  {r['deviation']:>10}  {r['verdict']}")
    if rep.hypotheses_md:
        print("\nWhat excites 19.4 Hz (hypothesis study):\n" + rep.hypotheses_md)
    print(f"\nreport: {args.out}/report.md  (total {rep.timing.get('total', 0):.1f} s)")
    return 0
