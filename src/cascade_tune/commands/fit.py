"""``cascade-tune fit``: fit the axis model to a measured frequency response.

Reads the measurement (:func:`cascade_tune.measurement.read_frf`), fits the chain parameters
of one axis (:func:`cascade_tune.fit.fit_axis`) and writes to ``--out DIR``:

* ``machine.toml`` - the input machine file with the fitted values in place, each commented
  with its standard deviation (:func:`cascade_tune.fit.write_fitted_machine`);
* ``fit_<axis>.png`` - measured vs fitted vs start, magnitude and phase, and the fit error.

``--json`` prints the fitted values, standard deviations, identifiability, correlations and
the fit residual (RMS dB, max dB, RMS deg) (:meth:`cascade_tune.fit.FitResult.as_dict`)
plus ``files``. Exit status 0; 2 for bad input (the message names file and line/key).
``--out`` is checked before the fit and replaced as a whole at the end
(:class:`cascade_tune.files.OutputDir`); the measurement may be a path or the bare name of a
shipped data set (``synthetic_x_mechanics``).
"""

from __future__ import annotations

from . import emit_json


def add_parser(p) -> None:
    p.add_argument("measurement", help="CSV/TSV of the measured FRF (f_hz, re, im | mag, "
                   "phase_deg [, coherence, weight])")
    p.add_argument("--machine", default="dnm500",
                   help="machine TOML file or shipped name with the start values (default: "
                   "dnm500)")
    p.add_argument("--axis", default="x", help="axis to fit (default: x)")
    p.add_argument("--transfer", choices=("mechanics", "speed_closed", "compliance"),
                   help="what was measured (default: the file's '# transfer:' line)")
    p.add_argument("--unit", help="unit of the response column (default: the file's "
                   "'# unit:' line, else SI)")
    p.add_argument("--free", nargs="+", metavar="PARAM",
                   help="parameters to fit, e.g. motor.J coupling.k (default: the chain's "
                   "inertias, stiffnesses and damping ratios)")
    p.add_argument("--weights", default="coherence", choices=("coherence", "uniform", "file"),
                   help="weights of the points (default: from the coherence column)")
    p.add_argument("--segments", type=int, metavar="N",
                   help="screw elements of the fitted chain (N + 2 masses; default: the "
                   "machine file's)")
    p.add_argument("--f-min", type=float, help="lowest frequency fitted, Hz")
    p.add_argument("--f-max", type=float, help="highest frequency fitted, Hz")
    p.add_argument("--out", default="fit", help="output directory (default: ./fit)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def run(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import output_dir
    from ..fit import fit_axis, plot_fit, write_fitted_machine
    from ..measurement import read_frf
    from ..params import load_machine

    m = read_frf(args.measurement, transfer=args.transfer, unit=args.unit)
    machine = load_machine(args.machine)
    f_range = None
    if args.f_min is not None or args.f_max is not None:
        f_range = (args.f_min or 0.0, args.f_max or float("inf"))
    # checked before the fit; written into a staging folder that replaces --out at the end
    with output_dir(args.out) as od:
        res = fit_axis(m, machine, args.axis, args.free, weights=args.weights,
                       f_range=f_range, segments=args.segments)
        toml = write_fitted_machine(res, machine.source, od.path / "machine.toml")
        fig = plot_fit(res)
        png = od.path / f"fit_{res.axis.name}.png"
        fig.savefig(png, dpi=120)
        plt.close(fig)
    rep = res.as_dict()
    rep["files"] = [str(od.final_path(toml)), str(od.final_path(png))]
    if args.json:
        emit_json(rep)
        return 0
    print(f"fit of axis {res.axis.name} ({machine.source}) to {m.source} ({m.transfer}), "
          f"{len(m.omega)} points")
    print(f"  residual: RMS {res.rms_db:.3f} dB, max {res.max_db:.3f} dB, RMS {res.rms_deg:.3f} "
          "deg")
    for p, d in rep["parameters"].items():
        sd = "inf" if d["std"] is None else f"{d['std']:.4g}"
        flag = "" if d["identifiable"] else f"   NOT IDENTIFIABLE: {d['reason']}"
        print(f"  {p:22s} {d['value']:.6g}  sd {sd}  (start {d['start']:.6g}){flag}")
    for a, b, rho in res.correlated_pairs:
        print(f"  correlated: {a} / {b}: rho = {rho:+.3f}")
    for f in rep["files"]:
        print(f"wrote {f}")
    return 0
