"""``cascade-tune modes``: element frequencies and coupled modes of each axis."""

from __future__ import annotations

from . import emit_json, select_axes


def add_parser(p) -> None:
    p.add_argument("machine", nargs="?", default="dnm500",
                   help="machine TOML file or shipped name (default: dnm500)")
    p.add_argument("--axis", help="only this axis (default: all)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def modes_report(machine, axis=None) -> dict:
    """Element frequencies (docs/model.md §2.4), free / motor-clamped coupled modes per axis, Hz."""
    from ..mechanics import axis_chain, element_frequencies, modal_analysis

    out = {"machine": machine.name, "source": machine.source, "axes": {}}
    for name, ax in select_axes(machine, axis).items():
        chain = axis_chain(ax)
        out["axes"][name] = {
            "elements": element_frequencies(ax),
            "modes_free_hz": modal_analysis(chain).frequencies_hz.tolist(),
            "modes_clamped_hz": modal_analysis(chain, clamped="motor").frequencies_hz.tolist(),
            "chain": {"names": list(chain.names), "J": list(chain.J), "k": list(chain.k)},
        }
    return out


def run(args) -> int:
    from .. import paper
    from ..params import load_machine

    rep = modes_report(load_machine(args.machine), args.axis)
    if args.json:
        emit_json(rep)
        return 0
    print(f"{rep['machine']}  ({rep['source']})")
    for name, a in rep["axes"].items():
        print(f"\naxis {name}: element frequencies sqrt(k/J) (paper Sect. 4)")
        for el, f in a["elements"].items():
            ref = paper.ELEMENT_FREQUENCIES_HZ.get(el)
            dev = f"  paper {ref:7.1f} Hz  ({(f / ref - 1) * 100:+.3f} %)" if ref else ""
            print(f"  {el:<20s} {f:9.2f} Hz{dev}")
        free = ", ".join(f"{f:.1f}" for f in a["modes_free_hz"])
        clamped = ", ".join(f"{f:.1f}" for f in a["modes_clamped_hz"])
        print(f"  coupled modes, free-free      : {free} Hz")
        print(f"  coupled modes, motor clamped  : {clamped} Hz")
    return 0
