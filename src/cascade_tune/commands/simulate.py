"""``cascade-tune simulate``: co-simulate an experiment (both feed drives + milling).

::

    cascade-tune simulate [EXPERIMENT] [--kv KV ...] [--kv-m-min-mm KV ...]
                          [--t-start S] [--t-end S | --duration S | --quick]
                          [--section A] [--lines HZ ...] [--out DIR] [--json] [--workers N]

``EXPERIMENT`` is an experiment TOML or a shipped name (default ``paper_2022``). ``--kv`` in
1/s, ``--kv-m-min-mm`` in the CNC unit (m/min)/mm (converted with
:func:`cascade_tune.units.kv_from_m_min_mm`); both set K_v of both axes. Several values run as
a sweep (:func:`cascade_tune.sweeps.sweep`, in parallel), printing one row per K_v.

Window (program time, s): ``--t-start``/``--t-end`` as in :func:`cascade_tune.cosimulate`
(default: the experiment's sections, A-C); ``--duration S`` ends ``S`` s after the start;
``--quick`` is ``--duration 0.3``. The warm-up before the start is the experiment's.

Printed: wall time and real-time factor, the largest peaks of the envelope spectra of the
table acceleration (peak envelope at the carrier period, Hilbert envelope of the band around
the carrier) and their amplitudes at the ``--lines`` (default: the paper's motor resonance),
f_t and 2 f_t, TCP deviation statistics in um, mean forces
(:func:`cascade_tune.summary.summarize`, over ``--section``, default the experiment's first).
``--json`` prints the
summary as JSON instead (SI units, keys as in :func:`~cascade_tune.summary.summarize`, plus
``experiment``, ``gains``, ``files`` and ``wall_time`` of the whole run, s; no spectra
arrays).

``--out DIR`` writes ``result.npz`` (:meth:`cascade_tune.SimResult.save`), ``summary.json``
(with the spectra), and the figures ``time_envelope_{x,y}.png`` (Fig. 7 style: 1 s across the
A->B feed change, or the first second), ``envelope_spectrum_{x,y}.png`` (Fig. 8 style),
``forces.png``. With several K_v: one sub-directory per K_v (``kv_30/``, ...) with these
files, plus ``sweep.json`` and ``kv_spectra_{x,y}.png`` (Fig. 9 style).

Exit status: 0 on success, 1 if a co-simulation failed (e.g. diverged; the partial result is
still written with ``--out``) or, with ``--strict``, produced warnings (no engagement, a line
not found, ...), 2 on bad arguments or files, including a rapid (G0) through material or
cutting with the spindle stopped. ``--out`` is checked first and replaced as a whole at the
end (README, "Inputs, errors and exit status").
"""

from __future__ import annotations

from ..errors import InputError, UsageError
from ..files import output_dir
from ..outputs import (
    format_summary,
    format_table,
    gains_dict,
    save_summary,
    without_spectra,
    write_figures,
    write_kv_figures,
)
from ..study import paper
from ..units import KV_M_MIN_MM
from . import count, emit_json, number, progress_enabled, stage, warn

#: ``--quick``: analysed window, s.
QUICK_DURATION = 0.3

# --------------------------------------------------------------------------- arguments


def add_run_arguments(p, *, sweep: bool = False) -> None:
    """Arguments shared by ``simulate`` and ``sweep``."""
    p.add_argument("experiment", nargs="?", default="paper_2022",
                   help="experiment TOML file or shipped name (default: paper_2022)")
    p.add_argument("--kv", type=number, nargs="+", default=[], metavar="KV",
                   help="position loop gain K_v of both axes, 1/s" +
                   (" (several: a sweep)" if not sweep else " (values of the sweep)"))
    p.add_argument("--kv-m-min-mm", type=number, nargs="+", default=[], metavar="KV",
                   help=f"K_v in (m/min)/mm (1 (m/min)/mm = {KV_M_MIN_MM:.4g} 1/s)")
    p.add_argument("--t-start", type=number, default=None, metavar="S",
                   help="start of the analysed window, program time s (default: the experiment's)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--t-end", type=number, default=None, metavar="S",
                   help="end of the analysed window, program time s (default: end of C)")
    g.add_argument("--duration", type=number, default=None, metavar="S",
                   help="analysed window of S seconds from the start")
    g.add_argument("--quick", action="store_true",
                   help=f"a short run: --duration {QUICK_DURATION}")
    p.add_argument("--section", default=None,
                   help="section summarised (default: the experiment's first, A in the "
                        "shipped paper job)")
    p.add_argument("--lines", type=number, nargs="*", default=[paper.MOTOR_RESONANCE_HZ],
                   metavar="HZ",
                   help="envelope lines reported besides f_t and 2 f_t and marked in the "
                        f"spectra, Hz (default: the paper's {paper.MOTOR_RESONANCE_HZ:g} Hz "
                        "motor resonance; --lines alone: none)")
    p.add_argument("--out", default=None, metavar="DIR", help="write results and figures here")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument("--workers", type=count, default=None, metavar="N",
                   help="parallel workers for several variants (default: CPU count)")
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (auto: only on a terminal)")


def add_parser(p) -> None:
    add_run_arguments(p)


def load(args, command: str):
    """The experiment named on the command line, or an error exit code."""
    from ..experiment import load_experiment

    return load_experiment(args.experiment)  # errors: cascade_tune.errors (cli.main)


def window(args, exp) -> tuple[float | None, float | None]:
    """``(t_start, t_end)`` for :func:`cosimulate` from the window options (s)."""
    import math

    if args.section is None and exp.sections:  # the first section of the experiment
        args.section = next(iter(exp.sections))
    if args.section not in exp.sections:
        raise UsageError("--section", f"no section {args.section!r} in {exp.source}; have "
                         f"{sorted(exp.sections)}")
    t_start = args.t_start
    duration = args.duration if args.duration is not None else (
        QUICK_DURATION if args.quick else None)
    if duration is not None:
        if not (duration > 0 and math.isfinite(duration)):
            raise UsageError("--duration", f"must be > 0 s, got {duration}")
        t_end = (exp.t_start if t_start is None else t_start) + duration
    else:
        t_end = args.t_end
    try:  # the one window check (Experiment.with_window), named by the option
        exp.with_window(t_start, t_end)
    except InputError as e:
        raise UsageError("--t-start" if args.t_start is not None else "--t-end/--duration",
                         str(e)) from None
    return t_start, t_end


def kv_values(args) -> list[float]:
    """K_v values of ``--kv`` and ``--kv-m-min-mm``, 1/s."""
    from ..plausible import plausible_range
    from ..units import kv_from_m_min_mm

    lo, hi, _, _ = plausible_range("1/s")
    kvs = [float(v) for v in args.kv] + [kv_from_m_min_mm(float(v)) for v in args.kv_m_min_mm]
    bad = [v for v in kvs if not lo <= v <= hi]
    if bad:
        raise UsageError("--kv" if args.kv else "--kv-m-min-mm",
                         f"K_v must be {lo:g} .. {hi:g} 1/s (cascade_tune.plausible), got {bad}")
    return kvs


def analyser(args):
    """The ``analyse`` function of a sweep for ``--section`` (picklable)."""
    from ..outputs import summary_function

    return summary_function(args.section, args.lines)


def progress_bar(args, total=None, desc="", unit="step"):
    """The tqdm bar of ``--progress`` (:func:`cascade_tune.progress.progress_bar`)."""
    from ..progress import progress_bar as bar

    return bar(total, desc=desc, unit=unit,
               enabled=progress_enabled(args))


# --------------------------------------------------------------------------- run


def run(args) -> int:
    from ..results import SimulationDiverged

    kvs = kv_values(args)
    # --out is checked (and its staging folder made) before any work; it replaces the old
    # folder as a whole at the end, or is dropped on an error or Ctrl-C (files.OutputDir)
    with output_dir(args.out) as od:
        stage(args, f"loading {args.experiment}")
        exp = load(args, "simulate")
        t_start, t_end = window(args, exp)
        if len(kvs) > 1:
            return _run_many(args, exp, kvs, t_start, t_end, od)
        try:
            return _run_one(args, exp, kvs[0] if kvs else None, t_start, t_end, od)
        except SimulationDiverged as e:
            diverged = e  # the folder keeps the partial result: commit it, then report
    raise diverged  # a RunError: the CLI's one error path (exit 1)


def _run_one(args, exp, kv, t_start, t_end, od) -> int:
    from ..cosim import cosimulate
    from ..progress import callback
    from ..results import SimulationDiverged
    from ..summary import _jsonable, summarize

    out = od.path
    import time

    bar = progress_bar(args, desc="co-simulation", unit="step")
    t0 = time.perf_counter()
    try:
        res = cosimulate(exp, kv=kv, t_start=t_start, t_end=t_end, progress=callback(bar))
    except SimulationDiverged as e:
        bar.close()
        if out is not None and e.partial is not None:
            p = e.partial.save(out / "partial.npz")
            e.add_note(f"partial result written to {od.final_path(p)}")
        raise
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    stage(args, "envelope spectra")
    summary = summarize(res, section=args.section, extra_lines_hz=args.lines)
    summary["wall_time"] = wall
    gains = gains_dict(exp, kv)
    files = []
    if out is not None:
        stage(args, f"writing {od.final}")
        files.append(str(res.save(out / "result.npz")))
        files.append(save_summary(summary, out / "summary.json",
                                  {"experiment": exp.name, "source": exp.source,
                                   "gains": gains}))
        files += write_figures(res, summary, out, exp, f_res=args.lines)
    files = [str(od.final_path(f)) for f in files]
    warn(args, summary["warnings"], echo=args.json)
    if args.json:
        emit_json(_jsonable({"experiment": exp.name, "source": exp.source, "gains": gains,
                             **without_spectra(summary), "files": files}))
    else:
        print(format_summary(summary, exp, gains, wall))
        for f in files:
            print(f"wrote {f}")
    return 0 if summary.get("complete", True) else 1


def _run_many(args, exp, kvs, t_start, t_end, od) -> int:
    from ..progress import callback
    from ..sweeps import sweep

    out = od.path
    bar = progress_bar(args, len(kvs), desc="sweep", unit="variant")
    with bar:
        sw = sweep(exp, kv=kvs, max_workers=args.workers, progress=callback(bar),
                   analyse=analyser(args),
                   keep_results=out is not None, t_start=t_start, t_end=t_end)
    files = []
    if out is not None:
        for kv, res, s in zip(kvs, sw.results, sw.summaries, strict=True):
            if res is None:
                continue
            sub = out / f"kv_{kv:g}"
            files.append(str(res.save(sub / ("result.npz" if s else "partial.npz"))))
            if s is not None:
                files.append(save_summary(s, sub / "summary.json",
                                          {"experiment": exp.name, "kv": kv}))
                files += write_figures(res, s, sub, exp, f_res=args.lines)
        sw.to_json(out / "sweep.json", spectra=True, tracebacks=True)
        files.append(str(out / "sweep.json"))
        files += write_kv_figures(sw, out, f_res=args.lines)
    return report_sweep(args, sw, [str(od.final_path(f)) for f in files])


def report_sweep(args, sw, files) -> int:
    """Print a sweep's table (or JSON) and return the exit status."""
    for i, s in enumerate(sw.summaries):
        warn(args, [f"variant {i} ({sw.labels[i]}): {w}" for w in (s or {}).get("warnings", [])])
    if args.json:
        d = sw.as_dict()
        d["table"] = sw.table()
        d["files"] = files
        emit_json(d)
    else:
        print(f"{sw.meta['experiment']}: {len(sw)} variants in {sw.elapsed:.2f} s on "
              f"{sw.meta['executor']}")
        print(format_table(sw.table()))
        for i in sw.failed:
            e = sw.errors[i]
            when = f" at t = {e['time']:.4f} s" if e.get("time") is not None else ""
            print(f"variant {i} ({sw.labels[i]}) failed in {e['stage']}{when}: "
                  f"{e['type']}: {e['message']}")
        for f in files:
            print(f"wrote {f}")
    return 1 if sw.failed else 0
