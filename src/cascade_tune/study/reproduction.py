"""The reproduction of Ju, Gross & Hanenkamp (2022) from the shipped data.

:func:`reproduce` computes, in order: the element frequencies the machine file is calibrated to
and the coupled modes of the chain (Sect. 4), the tuned closed-loop resonance (docs/model.md §2.5),
the co-simulation of the experiment, the envelope spectra of the table acceleration
(Figs. 7-8), the variants that look for the cause of the 19.4 Hz line, the K_v sweep (Fig. 9)
and four predictions of the model that have an analytic or linear counterpart (following
error, mean cutting force, envelope change at A -> B, linear response at k f_t). It writes
figures and ``report.md`` / ``report.json``.

Every verdict comes from :mod:`cascade_tune.study.verdict` (vocabulary ``input``, ``reproduced``,
``partly``, ``not reproduced``, ``erratum``) applied to measured values with the threshold
stated in the row. All co-simulation variants (K_v, friction off, dt/2) run through
:func:`cascade_tune.sweeps.sweep` and are summarised by :func:`cascade_tune.summary.summarize`,
the one analysis pipeline; frequencies are those of the run (f_t from its spindle angle and
teeth, the resonance from its linear model), the paper's numbers (:mod:`cascade_tune.study.paper`)
are references only.

The report is a list of :class:`Table` objects (rows as dicts); the first is the verdict
table. Further analyses add a table with :meth:`Report.add_table`.
"""

from __future__ import annotations

import functools
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import signals
from .._toml import ParameterError
from ..cosim import compile_ahead, cosimulate
from ..errors import InputError, RunError
from ..experiment import Experiment, load_experiment
from ..files import atomic_write
from ..params import GAIN_KEYS
from ..signals import carrier_band, carrier_frequency
from ..summary import (
    LINE_TOL_HZ,
    MIN_SECTION_SAMPLES,
    envelope_spectrum,
    line_key,
    result_warnings,
    segment,
    summarize,
    tooth_passing_of,
)
from ..sweeps import sweep
from ..units import kv_to_m_min_mm
from . import paper
from . import verdict as V

__all__ = ["reproduce", "Report", "Row", "Table", "envelope_spectrum", "carrier_band",
           "carrier_frequency", "THRESHOLDS", "fig9_summary", "kv_trend", "TREND_METHODS"]

#: Stated thresholds of the verdicts (relative unless the name says Hz). docs/model.md,
#: "Verdicts and thresholds", gives the reasons.
THRESHOLDS = {
    # the machine file meets its calibration targets (mechanics.calibrate fits to 1e-6)
    "calibration": 1e-3,
    # the tuned gains put the compliance peak at the target (tune() solves to 1e-6)
    "tuning": 5e-3,
    # a frequency of the model agrees with a measured frequency of the paper
    "frequency": 0.01,
    # the printed value vs the paper's equation with the paper's inputs (printed to 3 digits)
    "erratum": 5e-3,
    # steady following error of a type-1 position loop: e = v (1 - k_ff) / K_v
    "following_error": 0.01,
    # mean force vs the Kienzle integral over h = f_z sin(phi) (trochoid, sampling ~0.5 %)
    "mean_force": 0.02,
    # co-simulated vs linear acceleration at k f_t (sample-and-hold ~ dead time, ~1.5 %)
    "linear": 0.03,
    # half-width of the search for a spectral line, Hz
    "line_tol_hz": LINE_TOL_HZ,
}

#: Lines whose amplitudes are followed in the K_v sweep: name -> multiple of f_t (None: the
#: closed-loop resonance of the run's linear model).
FIG9_LINES = {"resonance": None, "f_t": 1, "2 f_t": 2}

_METHODS = ("peaks", "hilbert")
#: The three measurements of a Fig. 9 trend (docs/model.md §6): the paper's peak envelope (the
#: verdict), the band-Hilbert envelope (a second method, reported beside it) and the raw line of
#: the table acceleration that both envelopes demodulate (exact-frequency DFT).
TREND_METHODS = ("peaks", "hilbert", "raw")
#: Key of the summary of the record that starts half a tooth period later (:func:`fig9_summary`).
SHIFT_KEY = "half_tooth_shift"


# =========================================================================== report


@dataclass
class Table:
    """A titled table of the report: ``columns`` and one dict per row."""

    title: str
    columns: tuple[str, ...]
    rows: list[dict] = field(default_factory=list)
    note: str = ""

    def markdown(self) -> list[str]:
        out = [f"## {self.title}", ""]
        if self.note:
            out += [self.note, ""]
        out += ["| " + " | ".join(self.columns) + " |",
                "|" + "---|" * len(self.columns)]
        for r in self.rows:
            cells = [_cell(r.get(c)) for c in self.columns]
            if "verdict" in self.columns:
                i = self.columns.index("verdict")
                cells[i] = f"**{cells[i]}**"
            out.append("| " + " | ".join(cells) + " |")
        return out + [""]

    def as_dict(self) -> dict:
        return {"title": self.title, "columns": list(self.columns), "rows": self.rows,
                "note": self.note}


def _cell(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v).replace("|", "\\|").replace("\n", " ")


@dataclass(frozen=True)
class Row:
    """One verdict: a quantity, the paper's value, ours, the deviation, the verdict computed
    against ``threshold``, and the reason assembled from the measured numbers."""

    quantity: str
    paper: str
    ours: str
    deviation: str
    verdict: str
    reason: str
    threshold: str
    #: further measured values of the row for report.json (e.g. ``raw_change``)
    extra: dict | None = None

    def __post_init__(self):
        if self.verdict not in V.VERDICTS:
            raise InputError(f"verdict {self.verdict!r} is not one of {V.VERDICTS}")

    def as_dict(self) -> dict:
        return {"quantity": self.quantity, "paper": self.paper, "ours": self.ours,
                "deviation": self.deviation, "verdict": self.verdict, "reason": self.reason,
                "threshold": self.threshold, **(self.extra or {})}


VERDICT_COLUMNS = ("quantity", "paper", "ours", "deviation", "verdict", "threshold", "reason")


@dataclass
class Report:
    """The verdict table, further tables, what was not run, figures, details, timing."""

    tables: list[Table] = field(default_factory=lambda: [
        Table("Comparison with the paper", VERDICT_COLUMNS)])
    not_run: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    figures: list = field(default_factory=list)
    details: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)
    #: the hypothesis study (:mod:`cascade_tune.study.hypotheses`), one dict per hypothesis
    hypotheses: list = field(default_factory=list)

    @property
    def rows(self) -> list[dict]:
        """The rows of the verdict table."""
        return self.tables[0].rows

    def add(self, row: Row) -> None:
        self.tables[0].rows.append(row.as_dict())

    def add_table(self, table: Table) -> None:
        self.tables.append(table)

    def counts(self) -> dict[str, int]:
        """Rows per verdict (every word of the vocabulary, zeros included)."""
        return {v: sum(r["verdict"] == v for r in self.rows) for v in V.VERDICTS}

    def as_dict(self) -> dict:
        return {"rows": self.rows, "counts": self.counts(), "not_run": self.not_run,
                "warnings": self.warnings,
                "tables": [t.as_dict() for t in self.tables[1:]], "hypotheses": self.hypotheses,
                "figures": self.figures,
                "thresholds": THRESHOLDS, "details": self.details, "timing": self.timing}

    def markdown(self) -> str:
        out = ["# cascade-tune: reproduction of Ju, Gross & Hanenkamp (2022)", "",
               "Verdicts (docs/model.md, \"Verdicts and thresholds\"): " + ", ".join(
                   f"{v} {n}" for v, n in self.counts().items()) + ".", ""]
        if self.not_run:
            out += ["Not run in this report: " + "; ".join(self.not_run) + ".", ""]
        if self.warnings:
            out += ["## Warnings", ""] + [f"- {w}" for w in self.warnings] + [""]
        for t in self.tables:
            out += t.markdown()
        out += ["## Timing", ""] + [f"- {k}: {v:.2f} s" for k, v in self.timing.items()]
        if self.figures:  # next to report.md
            out += ["", "## Figures", ""]
            out += [f"![{Path(f).stem}]({Path(f).name})\n" for f in self.figures]
        for k, v in self.details.items():
            out += ["", f"## {k}", "", "```", json.dumps(v, indent=1, default=_num), "```"]
        return "\n".join(out) + "\n"


def _num(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _pct(x: float | None, digits: int = 2) -> str:
    return "-" if x is None else f"{x * 100:+.{digits}f} %"


def _hz(values) -> str:
    return " / ".join(f"{v:.1f}" for v in values)


def _thr(key: str) -> str:
    v = THRESHOLDS[key]
    return f"{v:g} Hz" if key.endswith("_hz") else f"{v * 100:g} %"


# =========================================================================== pipeline


def reproduce(out: str | Path = "cascade-tune-report", *, quick: bool = False,
              experiment: Experiment | str | Path = "paper_2022", kv_factors=None,
              workers: int | None = None, executor=None, figures: bool = True,
              progress=print) -> Report:
    """Run the whole reproduction and write ``out/report.md``, ``report.json``, figures.

    Parameters
    ----------
    out : path
        Output directory (created).
    quick : bool
        1.5 s of the first section, K_v at 0.5/1/2 times the tuned value, no re-run of the
        tuning and none of the variants friction-off, dt/2 and the A -> B windows (they are
        listed as not run).
    experiment : Experiment, str or path
        Default: the shipped ``paper_2022``.
    kv_factors : sequence of float, optional
        K_v of the sweep as multiples of the tuned value (default 0.5, 1, 1.5, 2).
    workers : int, optional
        Worker processes of the variants (:func:`cascade_tune.sweeps.sweep`; 1: this process).
    executor : concurrent.futures.Executor, optional
        Run the variants there instead (e.g. a Dask client's executor).
    figures : bool
        Write the figures.
    progress : callable
        Called with one line of text per stage (``None``: silent).
    """
    from ..files import OutputDir

    with OutputDir(out) as od:  # checked first; replaces `out` as a whole at the end
        rep = _reproduce(od.path, quick, experiment, kv_factors, workers, executor, figures,
                         progress)
    rep.figures = [str(od.final_path(f)) for f in rep.figures]
    (progress or (lambda *_: None))(f"wrote {od.final / 'report.md'}")
    return rep


def _check_sections(exp: Experiment) -> None:
    """The reproduction analyses the first section (and the feed changes between sections)."""
    if not exp.sections:
        raise ParameterError(exp.source, "process.sections",
                             "the paper reproduction needs at least one section (label = N "
                             "number of a G-code line, as the cut of Table 1)")


def _reproduce(outdir: Path, quick, experiment, kv_factors, workers, executor, figures,
               progress) -> Report:
    say = progress or (lambda *_: None)
    exp = load_experiment(experiment) if isinstance(experiment, (str, Path)) else experiment
    _check_sections(exp)
    rep = Report()
    t_all = time.perf_counter()
    # on an empty numba cache the kernels compile in the background (~20-35 s) while the
    # mechanics and the tuning run here; the co-simulation [3/8] then loads them
    compile_ahead(exp)

    say("[1/8] element frequencies and coupled modes")
    _mechanics_rows(exp, rep)
    say("[2/8] tuned cascade: closed-loop resonance (linear model)")
    lin = _resonance_rows(exp, rep, quick)
    f_res = {ax: lin[ax]["f_hz"] for ax in exp.axes}
    # the study's tunes [8/8], ahead at the lowest priority: on a core the compile leaves idle
    from .hypotheses import prefetch_tuned_gains, study_dampings

    collect_tunes = prefetch_tuned_gains(exp, study_dampings(quick=quick))

    first = next(iter(exp.sections))
    say("[3/8] co-simulation of " + (f"1.5 s of section {first} (quick)" if quick
                                     else "the experiment"))
    run_exp = exp.with_window(t_end=exp.t_start + 1.5) if quick else exp
    t0 = time.perf_counter()
    r = cosimulate(run_exp)
    rep.warnings += result_warnings(r, first)
    rep.timing["co-simulation (warm-up + window)"] = time.perf_counter() - t0
    seg, label = segment(r, first)
    steady = first if label == first else None
    f_t = tooth_passing_of(r, seg)
    teeth = r["h"].shape[1] if r["h"].ndim == 2 else 1
    lines = sorted({round(f, 2) for f in f_res.values()} | {paper.MOTOR_RESONANCE_HZ}
                   | {k * f_t for k in range(1, 5)})
    analyse = functools.partial(fig9_summary, section=steady, lines_hz=lines,
                                tol_hz=THRESHOLDS["line_tol_hz"])
    base = analyse(r)
    rep.details["cosim"] = {"simulated_s": float(r.t[-1] - r.t[0]), "steps": len(r.t),
                            "wall_s": r.meta["wall_s"], "f_t_hz": f_t, "teeth": teeth,
                            "spindle_rpm": f_t / teeth * 60.0, "summary_section": base["section"]}

    say("[4/8] envelope spectra: tooth passing frequency and harmonics")
    main_ax = max("xy", key=lambda a: base[line_key(a, "peaks", f_t)])
    _tooth_rows(rep, base, f_t, teeth, main_ax)

    say("[5/8] variants: K_v sweep and the cause of the resonance line (sweep())")
    variants = _variants(exp, run_exp, steady, quick, kv_factors)
    by_name = {}
    if variants["runs"]:
        t0 = time.perf_counter()
        sw = sweep(variants["experiment"], gains=[v["gains"] for v in variants["runs"]],
                   analyse=analyse, max_workers=workers, executor=executor)
        rep.timing["variant co-simulations (sweep)"] = time.perf_counter() - t0
        rep.details["variants"] = {"executor": sw.meta["executor"],
                                   "names": [v["name"] for v in variants["runs"]]}
        for v, s, e in zip(variants["runs"], sw.summaries, sw.errors, strict=True):
            if e is not None:
                raise RunError(f"variant {v['name']!r} failed: {e['type']}: {e['message']}")
            by_name[v["name"]] = s
    if variants["reuse_base"]:
        by_name["baseline"] = base
    rep.not_run += variants["not_run"]

    say("[6/8] the resonance line and the K_v trend (Fig. 9)")
    windows = _transition_windows(exp, r, quick, analyse)
    _resonance_line_row(rep, exp, r, seg, base, by_name, windows, f_res, f_t)
    kv_table, fig9_table, trends = _kv_rows(rep, exp, by_name, variants["kv"], f_res, f_t)
    rep.add_table(fig9_table)
    rep.add_table(kv_table)

    say("[7/8] predictions: following error, mean force, A->B envelope, linear at k f_t")
    _following_error_row(rep, exp, r)
    _mean_force_row(rep, exp, r)
    _transition_row(rep, windows)
    _linear_row(rep, exp, r, seg, f_t)

    say("[8/8] hypothesis study: what could excite the resonance line")
    t0 = time.perf_counter()
    noise = {(ax, 0 if k is None else k): trends[(ln, ax)]["noise"]
             for ln, k in FIG9_LINES.items() for ax in exp.axes}
    # the clean model's runs of the study are the K_v and dt/2 variants above: shared
    from .hypotheses import run_key

    var_exp = variants["experiment"]
    shared = {run_key(var_exp, kv): by_name[n] for kv, n in variants["kv"] if n in by_name}
    if "dt/2" in by_name:
        shared[run_key(var_exp.with_dt(var_exp.dt / 2), var_exp.axes["x"].gains.kv)] = \
            by_name["dt/2"]
    if collect_tunes is not None:
        rep.details["study_tunes_ahead"] = collect_tunes()
    # the figures of [3/8]..[7/8] (~4 s of one core; they need none of the study's rows)
    # are drawn by a forked process while the study runs
    args = (outdir, exp, r, base, windows, trends, f_res, f_t, main_ax, quick)
    figs = _Forked(_figures, args) if figures else None
    rows = _run_hypotheses(exp, quick, say, workers, noise, shared)
    rep.timing["hypothesis study"] = time.perf_counter() - t0
    _hypothesis_rows(rep, rows, quick, outdir if figures else None)
    if figs is not None:
        rep.figures += figs.result()
    rep.timing["total"] = time.perf_counter() - t_all
    with atomic_write(outdir / "report.md") as fh:
        fh.write(rep.markdown())
    d = rep.as_dict()
    # the figures by name, next to report.json: this folder is renamed when the run ends
    d["figures"] = [Path(f).name for f in rep.figures]
    with atomic_write(outdir / "report.json") as fh:
        fh.write(json.dumps(d, indent=1, default=_num))
    return rep


class _Forked:
    """``fn(*args)`` in a forked process, which returns a picklable value, while this process
    goes on; :meth:`result` returns that value. Where no fork is safe
    (:func:`cascade_tune.sweeps.default_start_method`), or the process failed (its error is
    not reported there), :meth:`result` calls ``fn(*args)`` here: the same value either
    way."""

    def __init__(self, fn, args):
        import multiprocessing as mp

        from ..sweeps import default_start_method

        self._fn, self._args, self._proc = fn, args, None
        if default_start_method() != "fork":
            return
        ctx = mp.get_context("fork")
        self._recv, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=self._child, args=(send,), daemon=True)
        self._proc.start()
        send.close()

    def _child(self, send) -> None:
        from ..sweeps import _quiet_sigint

        _quiet_sigint()  # Ctrl-C: the parent reports it
        try:
            send.send(self._fn(*self._args))
        except Exception:  # noqa: BLE001 - the parent calls fn itself, which reports it
            pass

    def result(self):
        if self._proc is not None:
            try:
                value = self._recv.recv()
            except EOFError:  # the process failed: here instead
                value = None
            self._proc.join()
            if value is not None:
                return value
        return self._fn(*self._args)


def _run_hypotheses(exp, quick, say, workers, noise=None, shared=None) -> list[dict]:
    """The rows of :func:`cascade_tune.study.hypotheses.run_study` for the reproduction."""
    from . import hypotheses

    return hypotheses.run_study(exp, quick=quick, max_workers=workers, noise=noise,
                                progress=lambda m: say("  " + m.strip()), shared=shared)


def _hypothesis_rows(rep: Report, rows: list[dict], quick, outdir) -> None:
    """The study's ``rows`` in the report: its table, ``report.json["hypotheses"]``, the
    figure of the best two next to the clean model (``outdir``: None, no figure), and a
    citation in the resonance-line rows of the verdict table."""
    from .. import plots
    from . import hypotheses

    rep.hypotheses = hypotheses.public(rows)
    if quick:
        rep.not_run.append("hypothesis study: dt/2 runs and the search for the needed values "
                           "(quick)")
    concl = hypotheses.conclusion(rows)
    note = (hypotheses.criteria() + " " + concl[0].upper() + concl[1:] + "."
            + (" Quick: 1.5 s of the first section, no dt/2 runs, no search for the needed "
               "values." if quick else ""))
    rep.add_table(Table("What excites the 19.4 Hz line: hypothesis study", hypotheses.COLUMNS,
                        hypotheses.table_rows(rows), note))
    if outdir is not None:
        fig = hypotheses.plot_best(rows)
        rep.figures.append(str(plots.save(fig, outdir / "hypotheses_best_spectra.png")))
    for row in rep.rows:
        if row["quantity"].startswith(("resonance line", "Fig. 9: envelope line resonance")):
            row["reason"] += f" Hypothesis study (its table): {concl}."


# =========================================================================== inputs


def _mechanics_rows(exp: Experiment, rep: Report) -> None:
    """The four element frequencies (input: the machine is calibrated to them) and the
    coupled modes of the chain (a prediction)."""
    from ..mechanics import converged_modes, element_frequencies

    found, modes = {}, {}
    for name, ax in exp.axes.items():
        found.update(element_frequencies(ax))
        cm = converged_modes(ax)
        modes[name] = {"free_hz": cm.free_hz[1:].tolist(),
                       "motor_clamped_hz": cm.clamped_hz.tolist(),
                       "screw_segments": cm.segments,
                       "simulated_chain_free_hz": cm.reduced_free_hz[1:].tolist(),
                       "simulated_chain_motor_clamped_hz": cm.reduced_clamped_hz.tolist()}
    n_seg = max(m["screw_segments"] for m in modes.values())
    labels = {"ball_screw": "eigenfrequency ball screw",
              "rotor_on_coupling": "eigenfrequency serially connected elements",
              "axis_x": "eigenfrequency axis X", "axis_y": "eigenfrequency axis Y"}
    rtol = THRESHOLDS["calibration"]
    for key, ref in paper.ELEMENT_FREQUENCIES_HZ.items():
        ours = found[key]
        d = V.relative_deviation(ours, ref)
        rep.add(Row(labels[key] + " (Hz)", f"{ref}", f"{ours:.2f}", _pct(d),
                    V.judge_input(ours, ref, rtol),
                    f"calibration target: the machine file is fitted to it "
                    f"(mechanics.calibrate), single-element sqrt(k/J)/2pi (docs/model.md §2.4); "
                    f"residual {_pct(d, 4)}", f"residual <= {_thr('calibration')}"))
    # prediction: the coupled chain's modes against the paper's values
    pairs = []
    for name in exp.axes:
        ref_axis = paper.ELEMENT_FREQUENCIES_HZ.get(f"axis_{name}")
        if ref_axis is not None:
            pairs.append((f"axis {name.upper()}: lowest mode, motor held", ref_axis,
                          min(modes[name]["motor_clamped_hz"])))
        pairs.append((f"axis {name.upper()}: second free mode (rotor on coupling)",
                      paper.ELEMENT_FREQUENCIES_HZ["rotor_on_coupling"],
                      max(modes[name]["free_hz"])))
    rtol = THRESHOLDS["frequency"]
    parts = [(lab, ref, f, V.judge_value(f, ref, rtol)) for lab, ref, f in pairs]
    rep.add(Row("coupled modes of the chain vs the paper's eigenfrequencies (Hz)",
                ", ".join(f"{ref}" for _, ref, _, _ in parts),
                ", ".join(f"{f:.1f}" for _, _, f, _ in parts),
                ", ".join(_pct(V.relative_deviation(f, ref), 1) for _, ref, f, _ in parts),
                V.combine(v for *_, v in parts),
                f"prediction of the calibrated chain, screw as {n_seg} torsional elements "
                f"(converged modes): " + "; ".join(
                    f"{lab} {f:.1f} Hz vs {ref} ({v})" for lab, ref, f, v in parts)
                + ". In a chain each spring is loaded by more than one inertia, so the "
                  "modes differ from the single-element values; the simulated reduced chain: "
                + "; ".join(f"{n.upper()} free {_hz(m['simulated_chain_free_hz'])}, "
                            f"motor held {_hz(m['simulated_chain_motor_clamped_hz'])}"
                            for n, m in modes.items()) + " Hz",
                f"|deviation| <= {_thr('frequency')} each"))
    rep.details["coupled_modes_hz"] = modes


def _resonance_rows(exp: Experiment, rep: Report, quick: bool) -> dict:
    """The closed-cascade compliance peak: an input (the gains are tuned to put it at the
    paper's 19.4 Hz)."""
    from ..linear import linear_model

    res = {}
    for name, ax in exp.axes.items():
        lm = linear_model(ax)
        rz = lm.resonance()
        res[name] = {"f_hz": float(rz.frequency_hz), "peak_m_per_N": float(rz.peak),
                     "stable": bool(lm.stable), "kv": ax.gains.kv, "kp": ax.gains.kp,
                     "ti": ax.gains.ti}
    ref = paper.MOTOR_RESONANCE_HZ
    rerun = ""
    if not quick:
        from ..tuning import tune

        t0 = time.perf_counter()
        retuned = tune(exp.machine.axes, resonance_hz=ref)
        rep.timing["tune() re-run"] = time.perf_counter() - t0
        drift = max(abs(getattr(retuned[n], k) / getattr(exp.machine.axes[n].gains, k) - 1)
                    for n in retuned for k in GAIN_KEYS)
        rep.details["tune_rerun_max_relative_difference"] = drift
        rerun = f"; tune() re-run: gains differ from the shipped ones by {drift:.1e} at most"
    else:
        rep.not_run.append("re-run of tune() (quick)")
    devs = {n: V.relative_deviation(v["f_hz"], ref) for n, v in res.items()}
    worst = max(devs.values(), key=abs)
    verdict = V.judge_input(ref * (1 + worst), ref, THRESHOLDS["tuning"])
    unstable = [n.upper() for n, v in res.items() if not v["stable"]]
    if unstable:
        verdict = V.NOT_REPRODUCED
    rep.add(Row("motor resonance = closed-cascade compliance peak (Hz)", f"{ref}",
                ", ".join(f"{n.upper()} {v['f_hz']:.2f}" for n, v in res.items()),
                f"{_pct(worst)} (worst)", verdict,
                "tuning target: the shipped gains come from tune(axes, resonance_hz=19.4) "
                "(docs/model.md §2.5); not a mechanical mode of any plausible chain"
                + (f"; UNSTABLE: {', '.join(unstable)}" if unstable else "") + rerun,
                f"residual <= {_thr('tuning')}, all loops stable"))
    rep.details["closed_loop_resonance"] = res
    return res


# =========================================================================== lines


def _line(s: dict, ax: str, m: str, f: float) -> tuple[float | None, float]:
    """(frequency of the line found or None, amplitude or floor value) from a summary."""
    return s[line_key(ax, m, f, "f")], s[line_key(ax, m, f)]


def raw_lines(result, segment: slice, lines_hz, tol_hz: float) -> dict:
    """The lines of the table acceleration itself over ``segment``, the quantity the envelopes
    demodulate: ``{ax}.raw.a@{f}Hz``, the magnitude of the exact-frequency (Hann-windowed)
    DFT at ``f`` (:func:`cascade_tune.signals.harmonic_phasors`), and ``{ax}.raw.f@{f}Hz``,
    the line of the amplitude spectrum within ``tol_hz`` of ``f`` (None: no line there, and
    the amplitude is a floor, as in :func:`cascade_tune.sweeps.summarize`)."""
    fs = 1.0 / result.dt
    out = {}
    for ax in ("x", "y"):
        key = f"{ax}.a_table"
        if key not in result:
            continue
        acc = np.asarray(result[key][segment], dtype=float)
        f, a = signals.amplitude_spectrum(acc, fs, fmax=min(0.45 * fs, 1.5 * max(lines_hz)))
        amp = np.abs(signals.harmonic_phasors(acc, fs, list(lines_hz)))
        for f0, a0 in zip(lines_hz, amp, strict=True):
            pk = signals.peak_near(f, a, f0, tol_hz)
            out[line_key(ax, "raw", f0)] = float(a0)
            out[line_key(ax, "raw", f0, "f")] = None if pk is None else float(pk.frequency)
    return out


def fig9_summary(result, *, section=None, window=None, lines_hz, tol_hz: float) -> dict:
    """:func:`cascade_tune.sweeps.summarize` of ``section`` (or ``window``) with what a trend
    of Figs. 7 and 9 needs.

    Added: the raw lines (:func:`raw_lines`) and, under :data:`SHIFT_KEY`, the line keys of
    and envelope means of the same analysis of the record that starts half a tooth period
    ``1/(2 f_t)`` later. The
    tooth pulse repeats at f_t, so moving the start by half its period puts the other phase of
    the pulse at the record's tapered edges: a line amplitude that changes with that is not
    fixed by the physics but by where the record was cut, and the change is a numerical
    uncertainty of the line (docs/model.md §6). The envelope itself is the same (taken of the
    whole record, then cut); only the spectral window moves. Without the ``contour.*``,
    ``wall.*`` and ``chatter.*`` keys (``summarize(accuracy=False, chatter=False)``): no trend
    of the reproduction reads them (its tool is rigid).
    """
    s = summarize(result, section=section, window=window, lines_hz=lines_hz, tol_hz=tol_hz,
                  accuracy=False, chatter=False)
    t = result.t
    seg = slice(int(np.searchsorted(t, s["t_from"])), int(np.searchsorted(t, s["t_to"])) + 1)
    s.update(raw_lines(result, seg, lines_hz, tol_hz))
    f_t = s["f_t"]
    if f_t > 0:
        t0 = s["t_from"] + 0.5 / f_t
        sh = summarize(result, window=(t0, s["t_to"] + 0.5 * result.dt), lines_hz=lines_hz,
                       tol_hz=tol_hz, spectra=False, accuracy=False, chatter=False)
        shifted = {k: v for k, v in sh.items() if "@" in k or k.endswith(".mean")}
        shifted.update(raw_lines(result, slice(int(np.searchsorted(t, t0)), seg.stop),
                                 lines_hz, tol_hz))
        s[SHIFT_KEY] = shifted
    return s


def kv_trend(values, expected: str, *, dt_pair=None, shifted=None) -> dict:
    """The trend of one line over K_v against its numerical noise (docs/model.md §6).

    The noise is numerical only, the larger of: the relative change of the tuned K_v's value
    between the run at dt and at dt/2 (``dt_pair``), and the largest relative change of a
    value when the record starts half a tooth period later (``shifted``, one per K_v). A part
    that was not measured (None) is reported as such and not used; a second method never
    enters the noise.

    Parameters
    ----------
    values : sequence of float or None
        The line's amplitude per K_v (ascending K_v; None: no line).
    expected : {"rises", "falls"}
        The paper's direction.
    dt_pair : (float, float), optional
        The value at the tuned K_v with dt and with dt/2.
    shifted : sequence of float or None, optional
        ``values`` of the record shifted by half a tooth period.

    Returns
    -------
    dict
        ``values``, ``noise``, ``noise_parts`` ({"dt/2": ..., "half tooth shift": ...}),
        ``trend`` and ``change`` (:func:`cascade_tune.verdict.trend`), ``verdict``
        (:func:`cascade_tune.verdict.judge_trend`).
    """
    values = list(values)
    parts: dict[str, float | None] = {"dt/2": None, "half tooth shift": None}
    if dt_pair is not None and None not in dt_pair:
        parts["dt/2"] = abs(float(dt_pair[1]) / float(dt_pair[0]) - 1.0)
    if shifted is not None and None not in values and None not in shifted:
        parts["half tooth shift"] = max(abs(float(b) / float(a) - 1.0)
                                        for a, b in zip(values, shifted, strict=True))
    known = [v for v in parts.values() if v is not None]
    noise = max(known) if known else 0.0
    tr, r = V.trend(values, noise)
    return {"values": values, "noise": noise, "noise_parts": parts, "trend": tr, "change": r,
            "verdict": V.judge_trend(values, expected, noise)}


def _tooth_rows(rep: Report, base: dict, f_t: float, teeth: int, ax: str) -> None:
    rtol = THRESHOLDS["frequency"]
    f_found, _ = _line(base, ax, "peaks", f_t)
    ref = paper.TOOTH_PASSING_MEASURED_HZ
    n_rpm = f_t / teeth * 60.0
    rep.add(Row("tooth passing peak (Hz), measured (Fig. 8)", f"{ref}",
                "no line" if f_found is None else
                f"{f_found:.2f} ({ax.upper()}, envelope spectrum of {base['section']})",
                "-" if f_found is None else _pct(V.relative_deviation(f_found, ref)),
                V.judge_value(f_found, ref, rtol),
                f"the run's f_t = n Z / 60 = {n_rpm:.1f} rpm x {teeth} / 60 = {f_t:.2f} Hz "
                f"(spindle angle of the run)" + ("; no line within "
                                                 f"{_thr('line_tol_hz')} of it"
                                                 if f_found is None else ""),
                f"|deviation| <= {_thr('frequency')}"))
    printed, evaluated = paper.TOOTH_PASSING_PRINTED_HZ, paper.TOOTH_PASSING_HZ
    rep.add(Row("tooth passing frequency eq. 19 (Hz)", f"{printed} (printed)",
                f"{f_t:.2f} (run)", f"printed {_pct(V.relative_deviation(printed, evaluated))} "
                f"vs eq. 19", V.judge_erratum(printed, evaluated, f_t, THRESHOLDS["erratum"]),
                f"eq. 19 with the paper's n = {paper.SPINDLE_RPM:g} rpm, Z = {paper.TEETH}: "
                f"{evaluated:.2f} Hz (corrected value; docs/model.md §2.3); the run's f_t = "
                f"{f_t:.2f} Hz", f"printed vs evaluated > {_thr('erratum')} is an erratum"))
    for k, ref in zip((2, 3, 4), paper.HARMONICS_MEASURED_HZ, strict=True):
        fk, _ = _line(base, ax, "peaks", k * f_t)
        rep.add(Row(f"harmonic {k} f_t (Hz), measured (Fig. 8)", f"{ref}",
                    "no line" if fk is None else f"{fk:.2f}",
                    "-" if fk is None else _pct(V.relative_deviation(fk, ref)),
                    V.judge_value(fk, ref, rtol),
                    f"model line at {k} x {f_t:.2f} = {k * f_t:.2f} Hz; the paper's value is "
                    f"{_pct(V.relative_deviation(ref, k * paper.TOOTH_PASSING_MEASURED_HZ), 1)}"
                    f" off {k} x its measured {paper.TOOTH_PASSING_MEASURED_HZ} Hz",
                    f"|deviation| <= {_thr('frequency')}"))


# =========================================================================== variants


def _variants(exp: Experiment, run_exp: Experiment, steady: str | None, quick: bool,
              kv_factors) -> dict:
    """The co-simulation variants of the sweep: name, gains entry (sweep's format)."""
    t_end = exp.sections[steady][1] if steady and not quick else run_exp.t_end
    var_exp = run_exp.with_window(t_end=t_end)
    reuse = math.isclose(t_end, run_exp.t_end)  # the baseline run covers the same window
    runs, not_run = [], []
    if not reuse:
        runs.append({"name": "baseline", "gains": {}})
    if quick:
        not_run += ["variant friction and screw drag off (quick)",
                    "variant dt/2 (quick): no dt/2 noise estimate",
                    "windows across and before the A->B feed change (quick)",
                    "following error and mean force of sections after the first (quick)"]
    else:
        runs.append({"name": "friction off", "gains": {"axes": {
            "table.mu": 0.0, "screw.preload_torque": 0.0, "screw.bearing_torque": 0.0}}})
        runs.append({"name": "dt/2", "gains": {"dt": exp.dt / 2}})
    factors = list(kv_factors or ((0.5, 1.0, 2.0) if quick else (0.5, 1.0, 1.5, 2.0)))
    kv0 = exp.axes["x"].gains.kv
    kv = []
    for f in factors:
        name = "baseline" if math.isclose(f, 1.0) else f"kv x {f:g}"
        if name != "baseline" and name not in [r["name"] for r in runs]:
            runs.append({"name": name, "gains": {"kv": kv0 * f}})
        kv.append((kv0 * f, name))
    return {"experiment": var_exp, "runs": runs, "reuse_base": reuse, "kv": kv,
            "not_run": not_run}


def _transition_windows(exp, r, quick, analyse) -> dict:
    """Summaries of 1 s across the first feed change and of the steady second before it."""
    labels = list(exp.sections)
    if quick or len(labels) < 2:
        return {}
    tB = exp.sections[labels[1]][0]
    name = f"{labels[0]}->{labels[1]}"
    return {"change": name,
            "across": analyse(r, window=(tB - 0.5, tB + 0.5)),
            "steady": analyse(r, window=(tB - 1.5, tB - 0.5)),
            "before": analyse(r, window=(tB - 0.6, tB - 0.1)),
            "after": analyse(r, window=(tB + 0.1, tB + 0.6))}


def _line_text(s: dict, ax: str, f0: float) -> str:
    parts = []
    for m in _METHODS:
        f, a = _line(s, ax, m, f0)
        parts.append(f"{m} no line (floor {a:.2g} m/s^2)" if f is None
                     else f"{m} line at {f:.2f} Hz, {a:.3g} m/s^2")
    return f"{ax.upper()} " + ", ".join(parts)


def _resonance_line_row(rep, exp, r, seg, base, by_name, windows, f_res, f_t) -> None:
    """Paper Fig. 8: a line at the 19.4 Hz resonance in the envelope spectrum of the steady
    cut. Per axis: a line within the search width in both envelope methods."""
    tol = THRESHOLDS["line_tol_hz"]
    per_axis = {ax: V.REPRODUCED if all(_line(base, ax, m, f_res[ax])[0] is not None
                                        for m in _METHODS) else V.NOT_REPRODUCED
                for ax in exp.axes}
    probes = [("baseline", base)] + [(n, s) for n, s in by_name.items()
                                     if n in ("friction off", "dt/2")]
    if windows:
        probes += [(f"1 s across {windows['change']}", windows["across"]),
                   (f"1 s steady before {windows['change']}", windows["steady"])]
    variant_rows = []
    for name, s in probes:
        for ax in exp.axes:
            for m in _METHODS:
                f, a = _line(s, ax, m, f_res[ax])
                variant_rows.append({"variant": name, "axis": ax.upper(), "envelope": m,
                                     "line (Hz)": "no line" if f is None else f"{f:.2f}",
                                     "amplitude or floor (m/s^2)": a})
    rep.add_table(Table(f"Envelope line at the closed-loop resonance (+-{tol:g} Hz), per "
                        "variant", ("variant", "axis", "envelope", "line (Hz)",
                                    "amplitude or floor (m/s^2)"), variant_rows))
    # the operating point that decides whether anything excites the resonance
    op = []
    for ax in exp.axes:
        v = np.asarray(r[f"{ax}.v_table"][seg])
        vm = float(np.mean(v))
        dv = float(np.max(np.abs(v - vm)))
        lim = exp.axes[ax].limits
        i_pk = float(np.max(np.hypot(r[f"{ax}.i_d"][seg], r[f"{ax}.i_q"][seg])))
        u_pk = float(np.max(np.hypot(r[f"{ax}.u_d"][seg], r[f"{ax}.u_q"][seg])))
        op.append(f"{ax.upper()}: table speed {abs(vm) * 1e3:.2f} mm/s, vibration velocity "
                  f"up to {dv * 1e3:.2f} mm/s ({'never reverses' if dv < abs(vm) else 'reverses'}"
                  f" the sliding direction), |i| <= {i_pk / lim.i_max * 100:.1f} % of i_max, "
                  f"|u| <= {u_pk / lim.u_max * 100:.1f} % of u_max")
    steps = 1.0 / (f_t * r.dt)
    text = "; ".join(f"{name}: " + ", ".join(_line_text(s, ax, f_res[ax]) for ax in exp.axes)
                     for name, s in probes)
    not_run = [n for n in rep.not_run if n.startswith(("variant", "windows"))]
    where = ", ".join(f"{a.upper()} {f:.2f}" for a, f in f_res.items())
    reason = (f"searched at the run's closed-loop resonance ({where} Hz). "
              f"{text}. Operating point of the steady cut: {'; '.join(op)}; "
              f"{steps:.2f} steps of dt per tooth period (alias lines of the point-sampled "
              f"force below f_t unless integer)."
              + (f" Not run: {'; '.join(not_run)}." if not_run else ""))
    verdict = V.combine(per_axis.values())
    rep.add(Row("resonance line in the envelope spectrum of the steady cut (Fig. 8)",
                f"{paper.MOTOR_RESONANCE_HZ} (seen)",
                ", ".join(f"{a.upper()} {'line' if v == V.REPRODUCED else 'no line'}"
                          for a, v in per_axis.items()), "-", verdict, reason,
                f"line within +-{tol:g} Hz in both envelopes, per axis"))


def _kv_rows(rep, exp, by_name, kv, f_res, f_t):
    """Fig. 9: per line and axis, the trend of the envelope line with K_v against the
    numerical noise of the same quantity (dt/2, record shifted by half a tooth period;
    :func:`kv_trend`), with the band-Hilbert envelope and the raw line of the table
    acceleration beside it, each with its own trend, and the linear compliance."""
    kv_rows, trends = [], {}
    for kv_val, name in kv:
        s = by_name[name]
        row = {"K_v (1/s)": kv_val, "K_v ((m/min)/mm)": kv_to_m_min_mm(kv_val)}
        for ln, k in FIG9_LINES.items():
            for ax in exp.axes:
                f0 = f_res[ax] if k is None else k * f_t
                fl, a = _line(s, ax, "peaks", f0)
                row[f"{ax.upper()} {ln} (m/s^2)"] = "no line" if fl is None else a
        for ax in exp.axes:
            row[f"{ax.upper()} carrier (Hz)"] = s[f"{ax}.carrier_hz"]
        kv_rows.append(row)
    base, half = by_name["baseline"], by_name.get("dt/2")
    from ..tuning import kv_study

    kv_vals = [x for x, _ in kv]
    lin = {}
    for ax in exp.axes:
        fl = [f_res[ax] if k is None else k * f_t for k in FIG9_LINES.values()]
        rows = kv_study(exp.axes[ax], kv_values=kv_vals, freqs_hz=fl)
        lin[ax] = {f: [row["compliance"][f] for row in rows] for f in fl}

    def value(s, ax, m, f0):
        fl, a = _line(s, ax, m, f0)
        return None if fl is None else a

    per_axis = []
    for ln, k in FIG9_LINES.items():
        expected = paper.FIG9_TRENDS[ln]
        parts, texts = [], []
        extra = {"raw_change": {}, "second_method_change": {}, "numerical_noise": {},
                 "linear_compliance_change": {}}
        for ax in exp.axes:
            f0 = f_res[ax] if k is None else k * f_t
            meth = {}
            for m in TREND_METHODS:
                vals = [value(by_name[n], ax, m, f0) for _, n in kv]
                shifted = [value(by_name[n].get(SHIFT_KEY, {}), ax, m, f0)
                           if SHIFT_KEY in by_name[n] else None for _, n in kv]
                pair = None
                if half is not None:
                    pair = (value(base, ax, m, f0), value(half, ax, m, f0))
                meth[m] = kv_trend(vals, expected, dt_pair=pair,
                                   shifted=None if None in shifted else shifted)
            c = lin[ax][f0]
            lin_change = c[-1] / c[0] - 1
            p = meth["peaks"]
            parts.append(p["verdict"])
            trends[(ln, ax)] = {"kv": kv_vals, "f_hz": f0, "values": p["values"],
                                "hilbert": meth["hilbert"]["values"],
                                "raw": meth["raw"]["values"], "linear": c,
                                "noise": p["noise"], "noise_parts": p["noise_parts"],
                                "trend": p["trend"], "change": p["change"],
                                "verdict": p["verdict"], "methods": meth,
                                "hilbert_band": base.get(f"{ax}.hilbert_band")}
            extra["raw_change"][ax] = meth["raw"]["change"]
            extra["second_method_change"][ax] = meth["hilbert"]["change"]
            extra["numerical_noise"][ax] = p["noise"]
            extra["linear_compliance_change"][ax] = lin_change
            band = base.get(f"{ax}.hilbert_band")
            per_axis.append({
                "line": ln, "axis": ax.upper(), "f (Hz)": f0,
                "change": _change_text(p), "numerical noise": _noise_text(p),
                "second method (band-Hilbert)": _change_text(meth["hilbert"]) + (
                    f", band {band[0]:.0f}-{band[1]:.0f} Hz" if band else ""),
                "raw_change": _change_text(meth["raw"]),
                "linear compliance": _pct(lin_change), "verdict": p["verdict"]})
            vt = ("no line" if p["change"] is None else
                  f"{p['trend']} {_pct(p['change'])} ({p['values'][0]:.4g} -> "
                  f"{p['values'][-1]:.4g} m/s^2)")
            texts.append(f"{ax.upper()} at {f0:.2f} Hz: peak envelope {vt}; numerical noise "
                         f"{_noise_text(p)}; second method (band-Hilbert"
                         + (f" {band[0]:.0f}-{band[1]:.0f} Hz" if band else "") + ") "
                         f"{_change_text(meth['hilbert'])}; raw line of the table "
                         f"acceleration {_change_text(meth['raw'])}; linear compliance "
                         f"{_pct(lin_change)}")
        kvs = ", ".join(f"{kv_to_m_min_mm(x):.2f}" for x, _ in kv)
        rep.add(Row(f"Fig. 9: envelope line {ln} vs K_v", f"{expected} with K_v",
                    "; ".join(f"{ax.upper()} {trends[(ln, ax)]['trend']}" for ax in exp.axes),
                    "; ".join(f"{ax.upper()} {_pct(trends[(ln, ax)]['change'])}"
                              for ax in exp.axes), V.combine(parts),
                    f"K_v = {kvs} (m/min)/mm. " + "; ".join(texts),
                    "peak envelope: |change| > numerical noise (dt/2, half-tooth shift) and "
                    "monotonic, per axis", extra=extra))
    cols = tuple(kv_rows[0]) if kv_rows else ()
    fig9 = Table("Fig. 9 per axis: peak envelope against its numerical noise, second method, "
                 "raw line, linear compliance", FIG9_COLUMNS, per_axis,
                 "change: peak envelope (the paper's method; the verdict) from the first to "
                 "the last K_v. Numerical noise: the larger of the same line's change at dt/2 "
                 "and in the record starting half a tooth period later (docs/model.md §6). "
                 "Second method and raw line: their own trend against their own numerical "
                 "noise, reported, not added to the noise.")
    return Table("K_v sweep: envelope lines (peak envelope, first section)", cols,
                 kv_rows), fig9, trends


#: Columns of the per-axis Fig. 9 table.
FIG9_COLUMNS = ("line", "axis", "f (Hz)", "change", "numerical noise",
                "second method (band-Hilbert)", "raw_change", "linear compliance", "verdict")


def _change_text(t: dict) -> str:
    if t["change"] is None:
        return "no line"
    return f"{t['trend']} {_pct(t['change'])} (noise {t['noise'] * 100:.2f} %)"


def _noise_text(t: dict) -> str:
    if t["change"] is None:
        return "- (no line)"
    nz = ", ".join(f"{k} {'not run' if v is None else f'{v * 100:.2f} %'}"
                   for k, v in t["noise_parts"].items())
    return f"{t['noise'] * 100:.2f} % ({nz})"


# =========================================================================== predictions


def _section_slices(exp, r, skip: float = 0.2) -> dict:
    """Steady part of every section in the run (``skip`` s after its start)."""
    out = {}
    for label, (t0, t1) in exp.sections.items():
        a = int(np.searchsorted(r.t, t0 + skip))
        b = min(int(np.searchsorted(r.t, t1)), len(r.t))
        if b - a >= MIN_SECTION_SAMPLES and t0 >= r.meta["t_start"] - 1e-9:
            out[label] = slice(a, b)
    return out


def _following_error_row(rep, exp, r) -> None:
    """Steady following error of the position loop, e = v (1 - k_ff,v) / K_v (type-1 loop
    with an integrating speed loop; Groß, Hamann, Wiegärtner, *Electrical Feed Drives*)."""
    rtol = THRESHOLDS["following_error"]
    parts = []
    for label, sl in _section_slices(exp, r).items():
        for ax in exp.axes:
            t = r.t[sl]
            xr = r[f"{ax}.x_ref"][sl]
            v = float((xr[-1] - xr[0]) / (t[-1] - t[0]))
            axis = exp.axes[ax]
            pred = v * (1.0 - axis.control.kff_v) / axis.gains.kv
            ours = float(np.mean(r[f"{ax}.e_x"][sl]))
            parts.append((f"{label} {ax.upper()}", pred, ours,
                          V.judge_value(ours, pred, rtol) if pred != 0 else V.NOT_REPRODUCED))
    if not parts:
        return
    rep.add(Row("steady following error per section and axis (um)", "no paper value",
                ", ".join(f"{n} {o * 1e6:.3f}" for n, _, o, _ in parts),
                ", ".join(f"{n} {_pct(V.relative_deviation(o, p))}" for n, p, o, _ in parts),
                V.combine(v for *_, v in parts),
                "prediction v (1 - k_ff,v) / K_v: " + ", ".join(
                    f"{n} {p * 1e6:.3f} um" for n, p, _, _ in parts)
                + "; v from the set-point, mean of the controller's error e_x 0.2 s after "
                  "each section starts", f"|deviation| <= {_thr('following_error')} each"))


def _mean_force_row(rep, exp, r) -> None:
    """Mean cutting force per section vs the Kienzle integral over h = f_z sin(phi)."""
    from ..process.forces import mean_cutting_force

    setup = exp.process
    cutter = setup.cutter
    coef = setup.force_coefficients()
    a_p = setup.workpiece.a_p
    R = cutter.diameter / 2.0
    rtol = THRESHOLDS["mean_force"]
    parts = []
    for label, sl in _section_slices(exp, r).items():
        t = r.t[sl]
        f_t = tooth_passing_of(r, sl)
        d = np.hypot(np.diff(r["x_ref"][sl][[0, -1]]), np.diff(r["y_ref"][sl][[0, -1]]))[0]
        v_f = float(d / (t[-1] - t[0]))
        f_z = v_f / f_t
        engaged = float(np.mean(r["h"][sl] > 0.0)) * 2.0 * math.pi   # per tooth
        pred = mean_cutting_force(coef, a_p, f_z, engaged, cutter.teeth)
        ours = float(np.hypot(np.mean(r["F_x"][sl]), np.mean(r["F_y"][sl])))
        parts.append((label, pred, ours, V.judge_value(ours, pred, rtol), f_z, engaged))
    if not parts:
        return
    rep.add(Row("mean cutting force per section (N)", "no paper value",
                ", ".join(f"{n} {o:.2f}" for n, _, o, *_ in parts),
                ", ".join(f"{n} {_pct(V.relative_deviation(o, p))}" for n, p, o, *_ in parts),
                V.combine(p[3] for p in parts),
                "prediction Z/(2pi) |integral of the Kienzle force over h = f_z sin(phi)|: "
                + ", ".join(f"{n} {p:.2f} N (f_z = {fz * 1e3:.4f} mm, engagement "
                            f"{math.degrees(e):.1f} deg, a_e = "
                            f"{R * (1 - math.cos(e)) * 1e3:.2f} mm)"
                            for n, p, _, _, fz, e in parts)
                + f"; force model {setup.force_model!r}; f_z and the engagement arc from the "
                  "run's set-point speed, spindle angle and chip record",
                f"|deviation| <= {_thr('mean_force')} each"))


def _transition_row(rep, windows) -> None:
    """Fig. 7: the envelope falls at the A -> B feed change (half the chip), beyond the
    numerical noise of the mean envelope (windows starting half a tooth period later;
    :func:`kv_trend`); the band-Hilbert envelope is reported beside it."""
    if not windows:
        return
    parts, texts, ours = [], [], []
    for ax in "xy":
        t = {}
        for m in _METHODS:
            key = f"{ax}.{m}.mean"
            vals = [windows[w].get(key) for w in ("before", "after")]
            sh = [windows[w].get(SHIFT_KEY, {}).get(key) for w in ("before", "after")]
            t[m] = kv_trend(vals, paper.FIG7_AB_TREND,
                            shifted=None if None in sh or None in vals else sh)
        p = t["peaks"]
        parts.append(p["verdict"])
        ours.append(f"{ax.upper()} {_pct(p['change'], 1)}")
        texts.append(f"{ax.upper()}: peak envelope {p['values'][0]:.3g} -> "
                     f"{p['values'][1]:.3g} m/s^2 ({p['trend']} {_pct(p['change'], 1)}), "
                     f"numerical noise {_noise_text(p)}; second method (band-Hilbert) "
                     f"{_change_text(t['hilbert'])}")
    rep.add(Row(f"envelope change at {windows['change']} (Fig. 7)",
                f"{paper.FIG7_AB_TREND} (\"downward inclination\")",
                ", ".join(ours), "-", V.combine(parts),
                "mean envelope 0.1-0.6 s before vs after the change: " + "; ".join(texts)
                + " (the dt/2 variant covers the first section only)",
                "peak envelope: |change| > numerical noise (half-tooth shift), per axis"))


def _linear_row(rep, exp, r, seg, f_t) -> None:
    """Linear prediction |G_acc(j 2 pi k f_t)| |F(k f_t)| vs the co-simulated acceleration."""
    from ..linear import linear_model

    fs = 1.0 / r.dt
    tol = THRESHOLDS["line_tol_hz"]
    parts = []
    for ax in exp.axes:
        lm = linear_model(exp.axes[ax])
        fF, sF = signals.amplitude_spectrum(r[f"F_{ax}"][seg], fs, fmax=500.0)
        fa, sa = signals.amplitude_spectrum(r[f"{ax}.a_table"][seg], fs, fmax=500.0)
        for k in range(1, 5):
            fk = k * f_t
            G = abs(lm.frequency_response("compliance_acc", [2 * np.pi * fk])[0, 0, 0])
            pF, pa = signals.peak_near(fF, sF, fk, tol), signals.peak_near(fa, sa, fk, tol)
            if pF is None or pa is None:
                parts.append((f"{ax.upper()} {k}", None, None, V.NOT_REPRODUCED))
                continue
            pred = G * pF.amplitude
            parts.append((f"{ax.upper()} {k}", pred, float(pa.amplitude),
                          V.judge_value(float(pa.amplitude), pred, THRESHOLDS["linear"])))
    rep.add(Row("table acceleration at k f_t, co-simulation vs linear model (m/s^2)",
                "no paper value",
                ", ".join(f"{n}: {'-' if o is None else f'{o:.3g}'}" for n, _, o, _ in parts),
                ", ".join(f"{n}: {'-' if o is None else _pct(V.relative_deviation(o, p))}"
                          for n, p, o, _ in parts), V.combine(v for *_, v in parts),
                "linear |G_acc(j 2 pi k f_t)| |F(k f_t)| with the co-simulated force spectrum "
                "(k = 1..4, both axes): " + ", ".join(
                    f"{n}: {'-' if p is None else f'{p:.3g}'}" for n, p, _, _ in parts),
                f"|deviation| <= {_thr('linear')} each"))


# =========================================================================== figures


def _figures(outdir, exp, r, base, windows, trends, f_res, f_t, main_ax, quick) -> list[str]:
    from .. import plots

    files = []
    fs = 1.0 / r.dt
    labels = list(exp.sections)
    tB = exp.sections[labels[1]][0] if len(labels) > 1 else None
    if windows:
        t0, t1, trans = tB - 0.5, tB + 0.5, {f"feed change {labels[0]}->{labels[1]}": tB}
    else:
        t0 = r.t[r.analysed][0]
        t1, trans = t0 + 1.0, None
    sl = slice(int(np.searchsorted(r.t, t0)), int(np.searchsorted(r.t, t1)))
    acc = r[f"{main_ax}.a_table"]
    env = signals.envelope(acc, fs, method="peaks", f_ref=base[f"{main_ax}.carrier_hz"],
                           periods=1.0)
    fig = plots.plot_time_envelope(r.t[sl], acc[sl], env[sl],
                                   labels=[f"table acceleration {main_ax.upper()}"],
                                   transitions=trans, signal_lw=0.6, envelope_lw=2.5,
                                   title=f"Table acceleration and its peak envelope, axis "
                                         f"{main_ax.upper()}")
    if windows:  # the levels the A->B row compares
        ax7 = fig.axes[0]
        for j, (key, (a, b)) in enumerate((("before", (tB - 0.6, tB - 0.1)),
                                           ("after", (tB + 0.1, tB + 0.6)))):
            m = windows[key][f"{main_ax}.peaks.mean"]
            ax7.plot([max(a, t0), min(b, t1)], [m, m], color="k", lw=2.0, zorder=4,
                     label="mean envelope 0.1-0.6 s before / after" if j == 0 else None)
        ax7.set_xlim(t0, t1)
        ax7.legend(loc="upper right", fontsize="small")
    files.append(str(plots.save(fig, outdir / "fig7_time_envelope.png")))
    for ax in "xy":
        sp = base["spectra"].get(f"{ax}.peaks")
        if sp is None:
            continue
        fig = plots.plot_envelope_spectrum(
            sp["f"], sp["a"],
            label=f"peak envelope, axis {ax.upper()}, section {base['section']}",
            f_t=f_t, f_res=f_res[ax],
            title=f"Envelope spectrum of the table acceleration, axis {ax.upper()}")
        files.append(str(plots.save(fig, outdir / f"fig8_envelope_spectrum_{ax}.png")))
    fig = plots.plot_kv_trend(trends)
    files.append(str(plots.save(fig, outdir / "fig9_kv_trend.png")))
    fig = plots.plot_workpiece([exp.process.workpiece.polygon, r.polygon_final],
                               path_xy=np.column_stack([r["x_ref"], r["y_ref"]]),
                               labels=["before", "after"])
    files.append(str(plots.save(fig, outdir / "workpiece.png")))
    fig = plots.plot_forces(r.t[sl], r["F_x"][sl], r["F_y"][sl])
    files.append(str(plots.save(fig, outdir / "forces.png")))
    import matplotlib.pyplot as plt

    plt.close("all")
    return files

