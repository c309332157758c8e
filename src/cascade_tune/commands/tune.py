"""``cascade-tune tune``: gains, margins, crossovers, resonance and stability of each axis.

By default the gains of the machine file are assessed; ``--retune`` runs the documented tune
call instead (:func:`cascade_tune.tuning.tune`; all axes of the machine together, since the
interpolating axes share K_v) and reports its gains.

JSON (``--json``)::

    {"machine": ..., "source": ..., "tune_call": null | "tune(...)", "stable": bool,
     "axes": {"x": {"gains": {"kv", "kv_m_min_mm", "kp", "ti", "kp_i", "ti_i"},
                    "margins": {"current" | "speed" | "position":
                                {"gain_margin", "gain_margin_db", "phase_margin_deg",
                                 "crossover_hz", "phase_margin_first_deg",
                                 "phase_crossover_hz", "ms"}},
                    "resonance_hz", "compliance_peak_m_per_N", "stable",
                    "stability": {"current", "speed", "position"}, "reasons": [...],
                    "dominant_poles": [{"f_hz", "zeta"}], "mechanical_mode": {"f_hz", "zeta"}},
              "y": ...}}

All SI; ``null`` where a margin is infinite (no crossover). ``stable`` is false, with the
reasons, when a loop is unstable or a margin is below the floor (PM 20 deg, GM 1.5).
"""

from __future__ import annotations

from . import emit_json, select_axes


def add_parser(p) -> None:
    p.add_argument("machine", nargs="?", default="dnm500",
                   help="machine TOML file or shipped name (default: dnm500)")
    p.add_argument("--axis", help="only this axis (default: all)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--retune", action="store_true",
                   help="run tune(axes, resonance_hz=..., a=...) instead of reading the gains")
    p.add_argument("--resonance-hz", type=float, default=None,
                   help="with --retune: compliance-peak target, Hz (default 19.4, the paper's)")
    p.add_argument("-a", type=float, default=None,
                   help="with --retune: symmetrical-optimum parameter a (default 2)")


def tune_report(machine, axis=None, retune=False, resonance_hz=19.4, a=2.0) -> dict:
    """The report printed by the command (module docstring for the keys)."""
    from ..tuning import assess, tune

    axes = select_axes(machine, axis)
    call = None
    gains = {n: ax.gains for n, ax in axes.items()}
    if retune:
        call = f"tune(load_machine({machine.source!r}).axes, resonance_hz={resonance_hz!r}"
        call += ")" if a == 2.0 else f", a={a!r})"
        gains = tune(machine.axes, resonance_hz=resonance_hz, a=a)
    out = {"machine": machine.name, "source": machine.source, "tune_call": call, "axes": {}}
    for n, ax in axes.items():
        out["axes"][n] = assess(ax, gains[n]).as_dict()
    out["stable"] = all(v["stable"] for v in out["axes"].values())
    return out


def _fmt(v, spec):
    return "  -  " if v is None else format(v, spec)


def run(args) -> int:
    from ..errors import UsageError
    from ..params import load_machine
    from ..tuning import TuningError

    for opt, v in (("--resonance-hz", args.resonance_hz), ("-a", args.a)):
        if v is not None and not args.retune:
            raise UsageError(opt, "only has an effect with --retune")
    if args.resonance_hz is not None and not 0.1 <= args.resonance_hz <= 1e4:
        raise UsageError("--resonance-hz", f"must be 0.1 .. 1e4 Hz, got {args.resonance_hz!r}")
    if args.a is not None and not 1 < args.a < 100:
        raise UsageError("-a", f"must be > 1 and < 100, got {args.a!r}")
    args.resonance_hz = 19.4 if args.resonance_hz is None else args.resonance_hz
    args.a = 2.0 if args.a is None else args.a
    try:
        rep = tune_report(load_machine(args.machine), args.axis, args.retune,
                          args.resonance_hz, args.a)
    except TuningError as e:
        import sys

        print(f"cascade-tune tune: error: {e}", file=sys.stderr)
        return 1
    if args.json:
        emit_json(rep)
        return 0 if rep["stable"] else 1
    print(f"{rep['machine']}  ({rep['source']})")
    if rep["tune_call"]:
        print(f"gains from {rep['tune_call']}")
    for n, a in rep["axes"].items():
        g = a["gains"]
        print(f"\naxis {n}")
        print(f"  position P   K_v  = {g['kv']:.4g} 1/s = {g['kv_m_min_mm']:.4g} (m/min)/mm")
        print(f"  speed PI     K_p  = {g['kp']:.4g} N m s/rad, T_i = {g['ti'] * 1e3:.4g} ms")
        print(f"  current PI   K_pi = {g['kp_i']:.4g} V/A, T_ii = {g['ti_i'] * 1e3:.4g} ms")
        print("  loop       crossover    PM(min)  PM(first)   GM        Ms    stable")
        for loop, m in a["margins"].items():
            gm = m["gain_margin_db"]
            pm, pm1 = m["phase_margin_deg"], m["phase_margin_first_deg"]
            print(f"  {loop:<9s}  {_fmt(m['crossover_hz'], '8.2f')} Hz  "
                  f"{_fmt(pm, '6.1f')}   {_fmt(pm1, '6.1f')}    {_fmt(gm, '5.1f')} dB  "
                  f"{_fmt(m['ms'], '5.2f')}   {a['stability'][loop]}")
        print(f"  resonance (compliance peak F_L -> x_t): {a['resonance_hz']:.3f} Hz, "
              f"{a['compliance_peak_m_per_N'] * 1e6:.4g} um/N")
        mm = a["mechanical_mode"]
        print(f"  lowest lightly damped mode of the closed speed loop: {mm['f_hz']:.1f} Hz, "
              f"D = {mm['zeta']:.3f}")
        why = "" if a["stable"] else f"  ({'; '.join(a['reasons'])})"
        print(f"  stable: {a['stable']}{why}")
    print(f"\nall loops stable: {rep['stable']}")
    return 0 if rep["stable"] else 1
