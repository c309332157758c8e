"""``cascade-tune simulate``: co-simulate an experiment (both feed drives + milling).

::

    cascade-tune simulate [EXPERIMENT] [--kv KV ...] [--kv-m-min-mm KV ...]
                          [--t-start S] [--t-end S | --duration S | --quick]
                          [--section A] [--out DIR] [--json] [--workers N]

``EXPERIMENT`` is an experiment TOML or a shipped name (default ``paper_2022``). ``--kv`` in
1/s, ``--kv-m-min-mm`` in the CNC unit (m/min)/mm (converted with
:func:`cascade_tune.units.kv_from_m_min_mm`); both set K_v of both axes. Several values run as
a sweep (:func:`cascade_tune.sweep.sweep`, in parallel), printing one row per K_v.

Window (program time, s): ``--t-start``/``--t-end`` as in :func:`cascade_tune.cosimulate`
(default: the experiment's sections, A-C); ``--duration S`` ends ``S`` s after the start;
``--quick`` is ``--duration 0.3``. The warm-up before the start is the experiment's.

Printed: wall time and real-time factor, the largest peaks of the envelope spectra of the
table acceleration (peak envelope at the carrier period, Hilbert envelope of 800-1500 Hz) and
their amplitudes at 19.4 Hz, f_t and 2 f_t, TCP deviation statistics in um, mean forces
(:func:`cascade_tune.sweep.summarize`, over ``--section``, default A). ``--json`` prints the
summary as JSON instead (SI units, keys as in :func:`~cascade_tune.sweep.summarize`, plus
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

import sys
from pathlib import Path

from ..errors import UsageError
from ..files import atomic_write, output_dir
from . import emit_json, stage, warn

#: ``--quick``: analysed window, s.
QUICK_DURATION = 0.3
#: Keys of the summary printed in the table of a sweep (``{ax}`` is x and y).
TABLE_COLUMNS = (
    ("wall_time", "wall s", "{:.2f}", 1.0),
    ("cosim_wall_time", "loop s", "{:.2f}", 1.0),
    ("real_time_factor", "x RT", "{:.1f}", 1.0),
    ("{ax}.acc_rms", "{AX} a_rms m/s2", "{:.3g}", 1.0),
    ("{ax}.peaks.a@19.4Hz", "{AX} @19.4", "{:.3g}", 1.0),
    ("{ax}.peaks.a@{ft}Hz", "{AX} @f_t", "{:.3g}", 1.0),
    ("{ax}.peaks.a@{ft2}Hz", "{AX} @2f_t", "{:.3g}", 1.0),
    ("{ax}.tcp_dev.std", "{AX} dev std um", "{:.3g}", 1e6),
    ("F.mean", "|F| mean N", "{:.1f}", 1.0),
)


# --------------------------------------------------------------------------- arguments


def add_run_arguments(p, *, sweep: bool = False) -> None:
    """Arguments shared by ``simulate`` and ``sweep``."""
    p.add_argument("experiment", nargs="?", default="paper_2022",
                   help="experiment TOML file or shipped name (default: paper_2022)")
    p.add_argument("--kv", type=float, nargs="+", default=[], metavar="KV",
                   help="position loop gain K_v of both axes, 1/s" +
                   (" (several: a sweep)" if not sweep else " (values of the sweep)"))
    p.add_argument("--kv-m-min-mm", type=float, nargs="+", default=[], metavar="KV",
                   help="K_v in (m/min)/mm (1 (m/min)/mm = 16.67 1/s)")
    p.add_argument("--t-start", type=float, default=None, metavar="S",
                   help="start of the analysed window, program time s (default: section A)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="end of the analysed window, program time s (default: end of C)")
    g.add_argument("--duration", type=float, default=None, metavar="S",
                   help="analysed window of S seconds from the start")
    g.add_argument("--quick", action="store_true",
                   help=f"a short run: --duration {QUICK_DURATION}")
    p.add_argument("--section", default="A",
                   help="section summarised (default: A; the whole window if absent)")
    p.add_argument("--out", default=None, metavar="DIR", help="write results and figures here")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="parallel workers for several variants (default: CPU count)")
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (auto: only on a terminal)")


def add_parser(p) -> None:
    add_run_arguments(p)


def fail(command: str, message: str, code: int = 2) -> int:
    print(f"cascade-tune {command}: error: {message}", file=sys.stderr)
    return code


def load(args, command: str):
    """The experiment named on the command line, or an error exit code."""
    from ..experiment import load_experiment

    return load_experiment(args.experiment)  # errors: cascade_tune.errors (cli.main)


def window(args, exp) -> tuple[float | None, float | None]:
    """``(t_start, t_end)`` for :func:`cosimulate` from the window options (s)."""
    import math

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
    t0 = exp.t_start if t_start is None else t_start
    t1 = exp.t_end if t_end is None else t_end
    t_prog = float(exp.setpoints.t[-1])
    opt = "--t-start" if args.t_start is not None else "--t-end/--duration"
    if not (math.isfinite(t0) and math.isfinite(t1)) or t0 < 0 or not t1 > t0:
        raise UsageError(opt, f"the window {t0:.4g}..{t1:.4g} s is empty or negative")
    if t0 >= t_prog or t1 > t_prog + exp.dt:
        raise UsageError(opt, f"the window {t0:.4g}..{t1:.4g} s is not within the program "
                         f"(0..{t_prog:.4g} s)")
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
    import functools

    from ..sweep import summarize

    return summarize if args.section == "A" else functools.partial(summarize,
                                                                   section=args.section)


def progress_bar(args, total=None, desc="", unit="step"):
    from ..progress import ProgressBar

    enabled = {"auto": None, "on": True, "off": False}[args.progress]
    return ProgressBar(total, desc=desc, unit=unit, enabled=enabled)


# --------------------------------------------------------------------------- output


def _um(v) -> str:
    return "   -   " if v is None else f"{v * 1e6:8.2f}"


def gains_dict(exp, kv=None) -> dict:
    out = {}
    for name, ax in exp.axes.items():
        g = ax.gains
        out[name] = {"kv": g.kv if kv is None else kv, "kp": g.kp, "ti": g.ti,
                     "kp_i": g.kp_i, "ti_i": g.ti_i}
    return out


def format_summary(s: dict, exp, gains: dict, wall_time: float | None = None) -> str:
    """The text report of one run (``wall_time``: of the whole call, s)."""
    lines = [f"{exp.name}  ({exp.source})"]
    total = f"{wall_time:.2f} s wall, " if wall_time is not None else ""
    lines.append(f"  co-simulated {s['sim_time']:.3f} s ({s['steps']} steps of "
                 f"{exp.dt * 1e3:g} ms, incl. {exp.warmup:g} s warm-up) in {total}"
                 f"{s['cosim_wall_time']:.2f} s time stepping: "
                 f"{s['real_time_factor']:.1f} x real time"
                 + ("" if s["complete"] else "  (INCOMPLETE)"))
    for name, g in gains.items():
        lines.append(f"  axis {name}: K_v {g['kv']:.4g} 1/s ({g['kv'] / (1000 / 60):.3g} "
                     f"(m/min)/mm), K_p {g['kp']:.4g} N m s/rad, T_i {g['ti'] * 1e3:.4g} ms")
    where = ("the analysed window" if s["section"] == "analysed"
             else f"section {s['section']}")
    lines.append(f"  summary of {where} ({s['t_from']:.3f}-{s['t_to']:.3f} s), tooth passing "
                 f"f_t = {s['f_t']:.2f} Hz")
    for ax in ("x", "y"):
        if f"{ax}.acc_rms" not in s:
            continue
        lines.append(f"  table acceleration {ax.upper()}: RMS {s[f'{ax}.acc_rms']:.4g} m/s^2, "
                     f"carrier {s[f'{ax}.carrier_hz']:.1f} Hz")
        for m, title in (("peaks", "peak envelope"), ("hilbert", "Hilbert envelope")):
            top = s.get(f"{ax}.{m}.top")
            if top is None:
                continue
            pk = ", ".join(f"{f:.2f} Hz {a:.3g}" for f, a in top)
            lines.append(f"    {title:<16s} peaks: {pk}")
            at = []
            for f0 in s["lines_hz"]:
                k = f"{round(f0, 2):g}"
                a, f = s[f"{ax}.{m}.a@{k}Hz"], s[f"{ax}.{m}.f@{k}Hz"]
                at.append(f"{k} Hz {a:.3g}" + ("" if f is not None else " (no line)"))
            lines.append(f"    {'':<16s} at:    {', '.join(at)}   (m/s^2)")
    lines.append("  TCP deviation from the set-point (um):   mean      std    max|.|")
    for ax in ("x", "y"):
        if f"{ax}.tcp_dev.mean" in s:
            lines.append(f"    {ax.upper()}{'':<36s} {_um(s[f'{ax}.tcp_dev.mean'])} "
                         f"{_um(s[f'{ax}.tcp_dev.std'])} {_um(s[f'{ax}.tcp_dev.max_abs'])}")
    if "tcp_dev.max" in s:
        lines.append(f"    largest distance {s['tcp_dev.max'] * 1e6:.2f} um")
    lines.append(f"  forces on the tool: mean F_x {s['F_x.mean']:.1f} N, F_y {s['F_y.mean']:.1f} "
                 f"N, |F| mean {s['F.mean']:.1f} N, max {s['F.max']:.1f} N")
    for w in s.get("warnings", []):
        lines.append(f"  warning: {w}")
    return "\n".join(lines)


def format_table(rows: list[dict]) -> str:
    """A fixed-width table of sweep rows (parameters, status and key summary values)."""
    if not rows:
        return "(no variants)"
    param_keys = []
    skip = {"variant", "label", "status", "error", "wall_time", "worker", "kv_m_min_mm"}
    for r in rows:
        for k in r:
            if k in skip or k in param_keys:
                continue
            if k in ("kv", "kp", "ti", "kp_i", "ti_i") or k[:2] in ("x.", "y.") and \
                    k.split(".", 1)[1] in ("kv", "kp", "ti", "kp_i", "ti_i"):
                param_keys.append(k)
    ft = next((r["f_t"] for r in rows if r.get("f_t")), None)
    fmt = {"ft": f"{round(ft, 2):g}" if ft else "?", "ft2": f"{round(2 * ft, 2):g}" if ft else "?"}
    cols = [(k, k, "{:.4g}", 1.0) for k in param_keys]
    if any("kv" in r for r in rows):
        cols.append(("kv_m_min_mm", "(m/min)/mm", "{:.3g}", 1.0))
    for key, head, f, scale in TABLE_COLUMNS:
        if "{ax}" in key:
            for ax in ("x", "y"):
                cols.append((key.format(ax=ax, **fmt), head.format(AX=ax.upper()), f, scale))
        else:
            cols.append((key, head, f, scale))
    cols = [c for c in cols if any(c[0] in r for r in rows)]
    table = [[h for _, h, _, _ in cols] + ["status"]]
    for r in rows:
        line = []
        for k, _, f, scale in cols:
            v = r.get(k)
            line.append("-" if v is None else f.format(v * scale))
        line.append(r["status"] if r["status"] == "ok" else f"error: {r['error']}")
        table.append(line)
    widths = [max(len(row[i]) for row in table) for i in range(len(cols))]
    out = []
    for row in table:
        cells = [c.rjust(w) for c, w in zip(row[:-1], widths, strict=True)]
        out.append("  ".join(cells) + "  " + row[-1])
    return "\n".join(out)


def write_figures(res, summary: dict, out: Path, exp=None) -> list[str]:
    """Fig. 7/8-style figures and the forces of one result into ``out``; returns the paths."""
    import numpy as np

    from .. import paper, plots, signals

    out.mkdir(parents=True, exist_ok=True)
    files = []
    fs = 1.0 / res.dt
    an = res.analysed
    t = res.t[an]
    secs = res.meta.get("sections", {})
    tB = secs["B"][0] if "B" in secs else None
    if tB is not None and t[0] + 0.1 < tB < t[-1] - 0.1:
        t0, t1, transitions = max(tB - 0.5, t[0]), min(tB + 0.5, t[-1]), [tB]
    else:
        t0, t1, transitions = t[0], min(t[0] + 1.0, t[-1]), None
    sl = slice(int(np.searchsorted(t, t0)), int(np.searchsorted(t, t1)))
    f_t = summary.get("f_t") or None
    for ax in ("x", "y"):
        key = f"{ax}.a_table"
        if key not in res:
            continue
        acc = np.asarray(res[key][an], dtype=float)
        try:
            env = signals.envelope(acc, fs, method="peaks",
                                   f_ref=summary.get(f"{ax}.carrier_hz"), periods=1.0)
            env = env[sl]
        except ValueError:
            env = None
        fig = plots.plot_time_envelope(
            t[sl], acc[sl], None if env is None else [env],
            labels=[f"table acceleration {ax.upper()}"], transitions=transitions,
            title=f"{res.meta.get('experiment', '')}: table acceleration {ax.upper()} "
                  "and its envelope")
        files.append(str(plots.save(fig, out / f"time_envelope_{ax}.png")))
        plots.plt.close(fig)
        spec = summary.get("spectra", {})
        where = ("analysed window" if summary["section"] == "analysed"
                 else f"section {summary['section']}")
        if f"{ax}.peaks" in spec:
            sp = spec[f"{ax}.peaks"]
            alias = signals.alias_lines(f_t, res.dt, fmax=500.0, order=2) if f_t else None
            fig = plots.plot_envelope_spectrum(
                sp["f"], sp["a"], label="peak envelope (carrier period)", f_t=f_t,
                f_res=paper.MOTOR_RESONANCE_HZ, alias=alias,
                title=f"Envelope spectrum, table acceleration {ax.upper()}, {where}")
            if f"{ax}.hilbert" in spec:
                sh = spec[f"{ax}.hilbert"]
                plots.plot_envelope_spectrum(sh["f"], sh["a"], ax=fig.axes[0], mark=False,
                                             label="Hilbert envelope (800-1500 Hz)")
            files.append(str(plots.save(fig, out / f"envelope_spectrum_{ax}.png")))
            plots.plt.close(fig)
    tt = res.t
    fsl = slice(int(np.searchsorted(tt, t0)), int(np.searchsorted(tt, t1)))
    fig = plots.plot_forces(tt[fsl], res["F_x"][fsl], res["F_y"][fsl], resultant=True,
                            title="Cutting force on the tool")
    files.append(str(plots.save(fig, out / "forces.png")))
    plots.plt.close(fig)
    return files


def write_kv_figures(sw, out: Path) -> list[str]:
    """Fig. 9-style figures (envelope spectra of every variant) of a sweep result."""
    from .. import paper, plots

    files = []
    f_t = next((s.get("f_t") for s in sw.summaries if s and s.get("f_t")), None)
    for ax in ("x", "y"):
        curves = sw.spectra(f"{ax}.peaks")
        if not curves:
            continue
        fig = plots.plot_kv_spectra(curves, f_t=f_t, f_res=paper.MOTOR_RESONANCE_HZ,
                                    title=f"Envelope spectra of the table acceleration "
                                          f"{ax.upper()} (peak envelope)")
        files.append(str(plots.save(fig, out / f"kv_spectra_{ax}.png")))
        plots.plt.close(fig)
    return files


def save_summary(summary: dict, path: Path, extra: dict | None = None) -> str:
    import json

    from ..sweep import _jsonable

    with atomic_write(path) as fh:
        fh.write(json.dumps(_jsonable({**(extra or {}), **summary}), indent=1,
                            allow_nan=False) + "\n")
    return str(path)


def _without_spectra(s: dict) -> dict:
    return {k: v for k, v in s.items() if k != "spectra"}


# --------------------------------------------------------------------------- run


def run(args) -> int:
    kvs = kv_values(args)
    # --out is checked (and its staging folder made) before any work; it replaces the old
    # folder as a whole at the end, or is dropped on an error or Ctrl-C (files.OutputDir)
    with output_dir(args.out) as od:
        stage(args, f"loading {args.experiment}")
        exp = load(args, "simulate")
        t_start, t_end = window(args, exp)
        if len(kvs) > 1:
            return _run_many(args, exp, kvs, t_start, t_end, od)
        return _run_one(args, exp, kvs[0] if kvs else None, t_start, t_end, od)


def _run_one(args, exp, kv, t_start, t_end, od) -> int:
    from ..cosim import cosimulate
    from ..results import SimulationDiverged
    from ..sweep import _jsonable, summarize

    out = od.path
    import time

    bar = progress_bar(args, desc="co-simulation", unit="step")
    t0 = time.perf_counter()
    try:
        res = cosimulate(exp, kv=kv, t_start=t_start, t_end=t_end, progress=bar)
    except SimulationDiverged as e:
        bar.close()
        if out is not None and e.partial is not None:
            p = e.partial.save(out / "partial.npz")
            print(f"partial result written to {od.final_path(p)}", file=sys.stderr)
        return fail("simulate", str(e), 1)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    stage(args, "envelope spectra")
    summary = summarize(res, section=args.section)
    summary["wall_time"] = wall
    gains = gains_dict(exp, kv)
    files = []
    if out is not None:
        stage(args, f"writing {od.final}")
        files.append(str(res.save(out / "result.npz")))
        files.append(save_summary(summary, out / "summary.json",
                                  {"experiment": exp.name, "source": exp.source,
                                   "gains": gains}))
        files += write_figures(res, summary, out, exp)
    files = [str(od.final_path(f)) for f in files]
    warn(args, summary["warnings"], echo=args.json)
    if args.json:
        emit_json(_jsonable({"experiment": exp.name, "source": exp.source, "gains": gains,
                             **_without_spectra(summary), "files": files}))
    else:
        print(format_summary(summary, exp, gains, wall))
        for f in files:
            print(f"wrote {f}")
    return 0 if summary.get("complete", True) else 1


def _run_many(args, exp, kvs, t_start, t_end, od) -> int:
    from ..sweep import sweep

    out = od.path
    bar = progress_bar(args, len(kvs), desc="sweep", unit="variant")
    with bar:
        sw = sweep(exp, kv=kvs, max_workers=args.workers, progress=bar, analyse=analyser(args),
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
                files += write_figures(res, s, sub, exp)
        sw.to_json(out / "sweep.json", spectra=True, tracebacks=True)
        files.append(str(out / "sweep.json"))
        files += write_kv_figures(sw, out)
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
