"""``cascade-tune lobes``: stability lobes of an experiment (tool modes + feed axes).

    cascade-tune lobes [EXPERIMENT] --rpm LO:HI:N [--method fdm|zoa]
                       [--axes-compliance on|off] [--kv KV ...] [--section S]
                       [--immersion AE_D] [--milling down|up] [--json] [--out DIR]

Prints the limit axial depth and the chatter frequency per spindle speed
(:func:`cascade_tune.lobes.stability_lobes`), how the cutting coefficients were obtained
(a Kienzle law is linearised at the section's mean chip) and whether the experiment's own
operating point (spindle speed, a_p) is stable. ``--json`` prints ``{"rpm", "a_lim_m",
"chatter_hz", "method", ...}`` (a limit beyond the examined depth is ``null``); with several
``--kv`` the further curves are in ``"kv_curves"``. ``--out DIR`` writes ``lobes.png`` and
``lobes.json``.
"""

from __future__ import annotations

from ..errors import UsageError
from ..files import output_dir
from . import count, emit_json, number, stage

#: Most speeds ``--rpm`` may ask for.
MAX_SPEEDS = 5000


def add_parser(p) -> None:
    p.add_argument("experiment", nargs="?", default="paper_2022",
                   help="experiment TOML file or shipped name (default: paper_2022)")
    p.add_argument("--rpm", required=True, metavar="LO:HI:N",
                   help="spindle speeds: N evenly spaced from LO to HI rev/min")
    p.add_argument("--method", choices=("fdm", "zoa"), default="fdm",
                   help="fdm: full discretization (reference, default); zoa: zero-order "
                   "approximation (fast)")
    p.add_argument("--axes-compliance", choices=("on", "off"), default="on",
                   help="add the feed axes' closed-cascade compliance (default on)")
    p.add_argument("--kv", type=number, nargs="+", default=[], metavar="KV",
                   help="position loop gain K_v of both axes, 1/s (several: one curve each)")
    p.add_argument("--section", default=None,
                   help="section whose engagement is analysed (default: the first one)")
    p.add_argument("--immersion", type=number, default=None, metavar="AE_D",
                   help="override the radial immersion a_e/D (0 < a_e/D <= 1)")
    p.add_argument("--milling", choices=("down", "up"), default=None,
                   help="override up/down milling (with --immersion)")
    p.add_argument("--steps", type=count, default=40, metavar="M",
                   help="least FDM steps per tooth period (default 40); more at low speed: "
                   "24 per period of the highest tool mode (docs/model.md §9)")
    p.add_argument("--out", default=None, metavar="DIR", help="write lobes.png, lobes.json")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")


def parse_rpm(text: str):
    """``LO:HI:N`` -> N speeds (rev/min); a :class:`UsageError` otherwise."""
    import math

    import numpy as np

    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise UsageError("--rpm", f"must be LO:HI:N (e.g. 5000:25000:200), got {text!r}") \
            from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise UsageError("--rpm", f"needs 0 < LO < HI rev/min, got {text!r}")
    if not 2 <= n <= MAX_SPEEDS:
        raise UsageError("--rpm", f"N must be 2 .. {MAX_SPEEDS}, got {n}")
    return np.linspace(lo, hi, n)


def format_lobes(results, exp) -> str:
    """The text report: conditions (with the linearisation), a table, the operating point."""
    import numpy as np

    r0 = results[0]
    c = r0.conditions
    lines = [f"stability lobes of {exp.name} ({exp.source}): method {r0.method}, feed axes' "
             f"compliance {'on' if r0.axes_compliance else 'off'}, tool "
             f"{exp.tool_dynamics!r}",
             f"cut: {c.teeth} teeth, K_t {c.K_t:.4g} N/m^2, K_r {c.K_r:.4g} N/m^2, "
             f"a_e/D {c.ae_over_D:.3g} ({c.milling} milling)",
             f"  {c.note}"]
    for r in results:
        kv = f"K_v {r.kv:.4g} 1/s: " if r.kv is not None else ""
        i = int(np.argmin(r.a_lim_m))
        lines.append(f"{kv}min a_lim {r.a_lim_m[i] * 1e3:.4g} mm at {r.rpm[i]:.0f} rpm "
                     f"(chatter {r.chatter_hz[i]:.1f} Hz, {r.kind[i]})")
    step = max(1, r0.rpm.size // 20)
    lines.append(f"{'rpm':>10} {'a_lim (mm)':>12} {'chatter (Hz)':>13} kind")
    for i in range(0, r0.rpm.size, step):
        a = r0.a_lim_m[i]
        lines.append(f"{r0.rpm[i]:10.0f} {a * 1e3 if np.isfinite(a) else float('inf'):12.4g} "
                     f"{r0.chatter_hz[i]:13.1f} {r0.kind[i]}")
    for r in results:
        op = r.operating_point
        if op is None:
            continue
        kv = f" (K_v {r.kv:.4g} 1/s)" if r.kv is not None else ""
        lim = (f"limit {op['a_lim_m'] * 1e3:.4g} mm" if op["a_lim_m"] is not None
               else f"no limit up to {r.a_max * 1e3:.4g} mm")
        lines.append(f"operating point{kv}: {op['rpm']:.0f} rpm, a_p {op['a_p_m'] * 1e3:.4g} "
                     f"mm: {'stable' if op['stable'] else 'CHATTER'} ({lim})")
    return "\n".join(lines)


def run(args) -> int:
    import json

    from .. import plots
    from ..experiment import load_experiment
    from ..lobes import lobes_figure, stability_lobes
    from ..plausible import plausible_range

    rpm = parse_rpm(args.rpm)
    axes = args.axes_compliance == "on"
    if args.kv and not axes:
        raise UsageError("--kv", "has no effect with --axes-compliance off (the tool alone)")
    lo, hi, _, _ = plausible_range("1/s")
    bad = [v for v in args.kv if not lo <= v <= hi]
    if bad:
        raise UsageError("--kv", f"K_v must be {lo:g} .. {hi:g} 1/s, got {bad}")
    if args.milling is not None and args.immersion is None:
        raise UsageError("--milling", "needs --immersion (the radial immersion a_e/D)")
    if args.immersion is not None and not 0 < args.immersion <= 1:
        raise UsageError("--immersion", f"must be 0 < a_e/D <= 1, got {args.immersion:g}")
    with output_dir(args.out) as od:
        stage(args, f"loading {args.experiment}")
        exp = load_experiment(args.experiment)
        if args.section is not None and args.section not in exp.sections:
            raise UsageError("--section", f"no section {args.section!r} in {exp.source}; have "
                             f"{sorted(exp.sections)}")
        from ..lobes import cutting_conditions

        stage(args, "engagement of the section")
        cond = cutting_conditions(exp, args.section, immersion=args.immersion,
                                  milling=args.milling)
        results = []
        for kv in (args.kv or [None]):
            stage(args, f"lobes ({args.method}" + (f", K_v {kv:g} 1/s)" if kv else ")"))
            results.append(stability_lobes(exp, rpm, args.method, axes_compliance=axes, kv=kv,
                                           conditions=cond, steps=args.steps,
                                           **({"a_max": results[0].a_max} if results else {})))
        doc = results[0].to_dict()
        doc = {"experiment": exp.name, "source": exp.source, **doc}
        if len(results) > 1:
            doc["kv_curves"] = [{"kv": r.kv, "a_lim_m": r.to_dict()["a_lim_m"],
                                 "chatter_hz": r.to_dict()["chatter_hz"],
                                 "operating_point": r.operating_point} for r in results]
        files = []
        if od.path is not None:
            stage(args, f"writing {od.final}")
            fig = lobes_figure(results, title=f"Stability lobes of {exp.name}")
            p = plots.save(fig, od.path / "lobes.png", dpi=130)
            import matplotlib.pyplot as plt

            plt.close(fig)
            files.append(str(od.final_path(p)))
            q = od.path / "lobes.json"
            q.write_text(json.dumps(doc, indent=2) + "\n")
            files.append(str(od.final_path(q)))
        if args.json:
            emit_json({**doc, "files": files})
        else:
            print(format_lobes(results, exp))
            for f in files:
                print(f"wrote {f}")
    return 0
