"""The summary of one co-simulation run: envelope spectra, line amplitudes, RMS, forces.

:func:`summarize` is the default ``analyse`` of :func:`cascade_tune.sweeps.sweep` and the
report of ``cascade-tune simulate``; :func:`envelope_spectrum` is the one envelope analysis of
the summary and of ``cascade-tune reproduce``; :func:`result_warnings` states what makes a
result meaningless or partial; :func:`line_key` names a line's summary key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import signals
from .chatter import chatter_summary
from .errors import ArgumentError, InputError
from .params import GAIN_KEYS, CascadeGains
from .process.accuracy import accuracy_summary
from .signals import carrier_band, carrier_frequency

__all__ = [
    "summarize",
    "envelope_spectrum",
    "result_warnings",
    "line_key",
    "tooth_passing_of",
    "segment",
]

#: Half-width of the search for a line, Hz (the default of :func:`summarize`; the bins of a
#: 0.3 s record are 3.3 Hz apart and the refined frequency must fall within it).
LINE_TOL_HZ = 1.0
#: A section shorter than this (samples) is not summarised alone; the analysed window is.
MIN_SECTION_SAMPLES = 1000


def _fkey(f: float) -> str:
    """Frequency in a summary key, rounded to 0.01 Hz: ``12.5``, ``66.33``, ``132.67``."""
    return f"{round(float(f), 2):g}"


def line_key(axis: str, method: str, f_hz: float, what: str = "a") -> str:
    """Summary key of a line: ``line_key("x", "peaks", 66.333)`` -> ``"x.peaks.a@66.33Hz"``
    (``what="f"``: the frequency found, None if no line)."""
    return f"{axis}.{method}.{what}@{_fkey(f_hz)}Hz"


def segment(result, section: str | None, window=None) -> tuple[slice, str]:
    """The one section slice: ``window`` (t0, t1) in s, else ``section`` within the analysed
    window if it holds :data:`MIN_SECTION_SAMPLES` samples there, else the analysed window;
    and its label (``section``, ``"t0-t1 s"`` or ``"analysed"``)."""
    an = result.analysed
    if window is not None:
        t0, t1 = (float(v) for v in window)
        sl = slice(max(int(np.searchsorted(result.t, t0)), an.start),
                   min(int(np.searchsorted(result.t, t1)), an.stop))
        if sl.stop - sl.start < MIN_SECTION_SAMPLES:
            raise InputError(f"window {t0:.3f}..{t1:.3f} s holds {max(sl.stop - sl.start, 0)} "
                             f"samples of the analysed window (need {MIN_SECTION_SAMPLES})")
        return sl, f"{t0:.3f}-{t1:.3f} s"
    if section is not None and section in result.meta.get("sections", {}):
        sec = result.section(section)
        sl = slice(max(sec.start, an.start), min(sec.stop, an.stop))
        if sl.stop - sl.start >= MIN_SECTION_SAMPLES:
            return sl, section
    return an, "analysed"


def tooth_passing_of(result, segment: slice | None = None) -> float:
    """Tooth passing frequency (Hz) of a result: mean spindle speed over ``segment`` (from
    the spindle angle ``psi``) times the number of teeth (columns of ``h``)."""
    sl = segment or result.analysed
    t, psi = result.t[sl], result["psi"][sl]
    if len(t) < 2 or t[-1] <= t[0]:
        return 0.0
    teeth = result["h"].shape[1] if result["h"].ndim == 2 else 1
    return abs(float(psi[-1] - psi[0])) / float(t[-1] - t[0]) / (2.0 * math.pi) * teeth


def _where(label: str) -> str:
    return "the analysed window" if label == "analysed" else f"section {label}"


def result_warnings(result, section: str | None = "A") -> list[str]:
    """What makes a co-simulation result meaningless or partial (thresholds stated):

    the run did not finish (``meta["complete"]``); ``section`` is not in the analysed window
    for ``MIN_SECTION_SAMPLES`` steps (the whole window is used); blocks in which the TCP
    deviated from the set-point motion by more than the experiment's ``window_margin``
    (``meta["window_retries"]``); no chip in the summarised interval (``h.max == 0``: the
    tool never touches the material; always the last entry).
    """
    r = result
    seg, label = segment(r, section)
    out = []
    if not r.meta.get("complete", True):
        out.append("the run did not finish (partial result)")
    if section is not None and label != section:
        out.append(f"section {section!r} is not in the analysed window for at least "
                   f"{MIN_SECTION_SAMPLES} steps: summarised the whole analysed window")
    if r.meta.get("window_retries"):
        out.append(
            f"the TCP deviated from the set-point motion by more than window_margin = "
            f"{r.meta['window_margin'] * 1e6:.3g} um within {r.meta['window_retries']} "
            f"block(s), by up to {r.meta['window_pad_max'] * 1e6:.4g} um: the drives do not "
            "follow the program (gains? forces?)")
    if "h" in r and not np.max(r["h"][seg], initial=0.0) > 0:
        out.append(f"no engagement: the tool removes no material in {_where(label)} "
                   f"({float(r.t[seg][0]):.4g}-{float(r.t[seg][-1]):.4g} s; largest chip 0 m, "
                   "|F| = 0 N)")
    return out



#: The envelope methods of :func:`envelope_spectrum` (and :func:`summarize`): the paper's
#: peak envelope, and the Hilbert envelope of a band-pass around the carrier.
ENVELOPE_METHODS = ("peaks", "hilbert")


def envelope_spectrum(result, axis: str, segment: slice, method: str = "peaks",
                      f_ref: float | None = None,
                      band: tuple[float, float] | None = None) -> signals.EnvelopeSpectrum:
    """Envelope spectrum of the table acceleration of ``axis`` over the ``segment`` samples.

    The one envelope analysis of :func:`summarize` and ``cascade-tune reproduce`` (paper
    Sect. 4; docs/model.md, "Envelope"): ``"peaks"``, a spline through one local maximum per
    period of the carrier ``f_ref`` (default :func:`carrier_frequency` of the segment), or
    ``"hilbert"``, the Hilbert envelope of the ``band`` band-pass (default
    :func:`carrier_band` around that carrier, sidebands up to 2 f_t). The envelope is taken of
    the whole record and then cut to the segment (no edge effects at the segment's ends).
    """
    fs = 1.0 / result.dt
    acc = np.asarray(result[f"{axis}.a_table"], dtype=float)
    t0 = float(result.t[0])
    seg = (float(result.t[segment][0]) - t0, float(result.t[segment][-1]) - t0)
    if method not in ENVELOPE_METHODS:
        raise ArgumentError("envelope_spectrum", "method",
                            f"must be 'peaks' or 'hilbert', got {method!r}")
    fc = f_ref if f_ref is not None else carrier_frequency(acc[segment], fs)
    if method == "hilbert":
        if band is None:
            band = carrier_band(fc, tooth_passing_of(result, segment), fs)
        return signals.vibration_amplitude(acc, fs, method="hilbert", band=tuple(band),
                                           segment=seg)
    return signals.vibration_amplitude(acc, fs, method="peaks", f_ref=fc, periods=1.0,
                                       segment=seg)


def summarize(
    result,
    *,
    section: str | None = "A",
    window: tuple[float, float] | None = None,
    f_ref: str | float = "carrier",
    band: tuple[float, float] | None = None,
    lines_hz: Sequence[float] | None = None,
    extra_lines_hz: Sequence[float] = (),
    tol_hz: float = LINE_TOL_HZ,
    n_peaks: int = 5,
    spectra: bool = True,
    accuracy: bool = True,
    chatter: bool = True,
    methods: Sequence[str] = ENVELOPE_METHODS,
) -> dict:
    """A compact summary of a co-simulation: envelope spectra, line amplitudes, RMS, forces.

    The default ``analyse`` of :func:`sweep` and the report of ``cascade-tune simulate``.
    All values SI (m/s², m, N, Hz, s); keys are flat strings, ``{ax}`` is ``x`` or ``y``:

    ``section``, ``t_from``, ``t_to``
        The summarised interval: ``section`` within the analysed window, or the whole
        analysed window (``"analysed"``) if the section is absent or shorter than 0.1 s.
    ``steps``, ``sim_time``, ``cosim_wall_time``, ``real_time_factor``, ``complete``
        Samples, simulated time including the warm-up (s), wall time of the time stepping of
        ``cosimulate`` (s, ``meta["wall_s"]``: without the set-up of the drives and the
        workpiece and without loading the compiled kernels), their ratio (> 1: faster than
        real time), whether the run finished.
    ``f_t``
        Tooth passing frequency, Hz (from the spindle angle, :func:`tooth_passing_of`).
    ``{ax}.acc_rms``
        RMS of the table acceleration over the interval, m/s².
    ``{ax}.carrier_hz``
        Carrier of the peak envelope (see ``f_ref``), Hz.
    ``{ax}.hilbert_band``
        Pass band of the Hilbert envelope, ``[f_lo, f_hi]`` Hz (None: not computed).
    ``{ax}.{m}.a@{f}Hz``, ``{ax}.{m}.f@{f}Hz``
        For both envelope methods ``m`` (``peaks``: spline through one local maximum per
        carrier period, the paper's envelope; ``hilbert``: Hilbert envelope of the ``band``
        band-pass around the carrier, docs/model.md §5.4 second method) and every line
        ``f`` of ``lines_hz``:
        the amplitude of the envelope spectrum of the interval (m/s²) and the frequency
        of the line found
        within ``tol_hz`` of ``f`` (:func:`cascade_tune.peak_near`, frequency and amplitude
        refined between bins); if no line is there, ``f@`` is None and ``a@`` the spectrum's
        value at ``f`` (a floor, not a line amplitude).
    ``{ax}.{m}.mean``
        Mean of the envelope over the interval, m/s² (the level of Fig. 7).
    ``{ax}.{m}.top``
        The ``n_peaks`` largest peaks of that spectrum, ``[[f, a], ...]``.
    ``{ax}.tcp_dev.mean``, ``.std``, ``.max_abs``
        TCP deviation from the set-point (``tcp_{ax} - {ax}_ref``), m.
    ``tcp_dev.max``
        Largest distance of the TCP from the set-point, m.
    ``F_x.mean``, ``F_y.mean``, ``F.mean``, ``F.max``
        Mean force components and mean / largest magnitude on the tool, N.
    ``h.max``
        Largest chip thickness, m.
    ``contour.{s}.rms``, ``.max``, ``.mean``; ``wall.{s}.rms``, ``.max``, ``.mean``, ``.points``
        For every section ``s`` of the experiment: the contour error of the TCP (normal
        distance from the programmed path) and the deviation of the machined wall of the
        final workpiece from the programmed wall, m
        (:func:`cascade_tune.process.accuracy.accuracy_summary`, sign conventions there).
    ``chatter.detected``, ``chatter.frequency_hz``, ``chatter.growth_per_s``,
    ``chatter.growth_factor``, ``chatter.ratio``
        Regenerative chatter from the TCP vibration away from ``k f_t`` and its growth over
        the interval (:func:`cascade_tune.chatter.chatter_summary`, docs/model.md §11.3).
    ``spectra``
        (``spectra=True``) ``{"{ax}.{m}": {"f": ndarray, "a": ndarray}}``: the envelope
        spectra up to 500 Hz (for :func:`cascade_tune.plots.plot_kv_spectra`).
    ``warnings``
        What makes the numbers meaningless or partial, computed against stated thresholds:
        no chip in the interval (``h.max == 0``: the tool does not touch the material; the
        spectra are then not computed, they would show numerical noise as peaks); a line of
        ``lines_hz`` not found within ``tol_hz``; blocks in which the TCP deviated from the
        set-point motion by more than the experiment's ``window_margin``
        (``meta["window_retries"]`` of :func:`cascade_tune.cosimulate`); a run that did not
        finish; an envelope that could not be computed.

    Parameters
    ----------
    result : CosimResult
    section : str or None, default "A"
        Section label to summarise (the paper analyses section A).
    window : (t0, t1), optional
        Summarise this interval (s, within the analysed window) instead of a section.
    f_ref : "carrier", "f_t" or float, default "carrier"
        Carrier of the peak envelope: the largest acceleration line above 300 Hz
        (:func:`carrier_frequency`), the tooth passing frequency, or a frequency in Hz.
        ``"f_t"`` puts one knot per tooth period; the envelope is then sampled at f_t and
        cannot show lines at f_t and above (they alias to 0 Hz and to
        ``f_t (1 - frac(steps per tooth))``, 16.3 Hz here): use it only for lines well below
        f_t / 2.
    band : (f_lo, f_hi), optional
        Band-pass of the Hilbert envelope, Hz; default :func:`cascade_tune.signals.
        carrier_band` around each axis' carrier (``{ax}.hilbert_band``).
    lines_hz : sequence of float, optional
        Lines whose amplitudes are reported, Hz (default: ``extra_lines_hz``, f_t and 2 f_t).
    extra_lines_hz : sequence of float, default ()
        Lines reported before f_t and 2 f_t when ``lines_hz`` is not given, Hz (e.g. a
        resonance of the axis).
    tol_hz : float, default :data:`LINE_TOL_HZ` (1 Hz)
        Half-width of the search for a line, Hz (the bins of a 0.3 s record are 3.3 Hz
        apart; the refined frequency must still fall within ``tol_hz``).
    n_peaks : int, default 5
        Peaks listed per spectrum.
    spectra : bool, default True
        Include the spectra arrays.
    accuracy : bool, default True
        Include the ``contour.*`` and ``wall.*`` keys. They describe the whole run, not the
        interval, and are computed once per result (the final workpiece's geometry is the
        costly part); an analysis that reads only the spectra (the K_v and hypothesis
        studies) leaves them out.
    chatter : bool, default True
        Include the ``chatter.*`` keys (an analysis that reads only the spectra leaves them
        out).
    methods : sequence of str, default :data:`ENVELOPE_METHODS` (both)
        The envelope methods whose ``{ax}.{m}.*`` keys are computed (an analysis that reads
        only the paper's ``"peaks"`` envelope, the hypothesis study, leaves ``"hilbert"``
        out: about half of the summary's time).

    Returns
    -------
    dict
    """
    bad = [m for m in methods if m not in ENVELOPE_METHODS]
    if bad or isinstance(methods, str):
        raise ArgumentError("summarize", "methods",
                            f"must be a sequence of {ENVELOPE_METHODS}, got {methods!r}")
    r = result
    fs = 1.0 / r.dt
    seg, label = segment(r, section, window)
    t_from, t_to = float(r.t[seg][0]), float(r.t[seg][-1])
    sim_time = float(len(r.t) * r.dt)
    wall = r.meta.get("wall_s")
    out: dict[str, Any] = {
        "section": label,
        "t_from": t_from,
        "t_to": t_to,
        "steps": len(r.t),
        "sim_time": sim_time,
        "cosim_wall_time": wall,
        "real_time_factor": sim_time / wall if wall else None,
        "complete": bool(r.meta.get("complete", True)),
    }
    warnings = result_warnings(r, section)
    engaged = "h" not in r or bool(np.max(r["h"][seg], initial=0.0) > 0)
    if not engaged:
        warnings[-1:] = [warnings[-1] + ": spectra not computed"] if warnings else []
    f_t = tooth_passing_of(r, seg)
    out["f_t"] = f_t
    lines = list(lines_hz) if lines_hz is not None else (
        [float(f) for f in extra_lines_hz] + ([f_t, 2.0 * f_t] if f_t > 0 else []))
    spec_out: dict[str, dict] = {}
    missing: dict[str, list[str]] = {}  # line -> spectra without it
    for ax in ("x", "y"):
        key = f"{ax}.a_table"
        if key not in r:
            continue
        acc_seg = np.asarray(r[key][seg], dtype=float)
        out[f"{ax}.acc_rms"] = float(np.sqrt(np.mean(acc_seg**2)))
        if f_ref == "carrier":
            fc = carrier_frequency(acc_seg, fs)
        elif f_ref == "f_t":
            fc = f_t
        else:
            fc = float(f_ref)
        out[f"{ax}.carrier_hz"] = fc
        try:
            b = band if band is not None else (carrier_band(fc, f_t, fs) if f_t > 0 else None)
        except ValueError as e:
            b = None
            warnings.append(f"{ax}.hilbert: {e}")
        out[f"{ax}.hilbert_band"] = None if b is None else [float(v) for v in b]
        for m in (methods if engaged else ()):
            if m == "hilbert" and b is None:
                continue
            try:
                es = envelope_spectrum(r, ax, seg, m, fc, b)
            except ValueError as e:
                warnings.append(f"{ax}.{m}: {e}")
                continue
            out[f"{ax}.{m}.mean"] = float(np.mean(es.envelope))
            for f0 in lines:
                pk = es.peak_near(f0, tol_hz)
                k = _fkey(f0)
                if pk is None:
                    out[f"{ax}.{m}.a@{k}Hz"] = float(np.interp(f0, es.f, es.a))
                    out[f"{ax}.{m}.f@{k}Hz"] = None
                    missing.setdefault(k, []).append(f"{ax}.{m}")
                else:
                    out[f"{ax}.{m}.a@{k}Hz"] = float(pk.amplitude)
                    out[f"{ax}.{m}.f@{k}Hz"] = float(pk.frequency)
            out[f"{ax}.{m}.top"] = [[float(p.frequency), float(p.amplitude)]
                                    for p in es.peaks(n=n_peaks, fmin=1.0)]
            if spectra:
                spec_out[f"{ax}.{m}"] = {"f": es.f, "a": es.a}
    for k, where in missing.items():
        warnings.append(f"no spectral line within {tol_hz:g} Hz of {k} Hz in "
                        f"{', '.join(where)} (the a@{k}Hz reported there is the spectrum's "
                        "floor, not a line)")
    dev = {}
    for ax in ("x", "y"):
        if f"tcp_{ax}" in r and f"{ax}_ref" in r:
            d = np.asarray(r[f"tcp_{ax}"][seg] - r[f"{ax}_ref"][seg], dtype=float)
            dev[ax] = d
            out[f"{ax}.tcp_dev.mean"] = float(d.mean())
            out[f"{ax}.tcp_dev.std"] = float(d.std())
            out[f"{ax}.tcp_dev.max_abs"] = float(np.abs(d).max())
    if len(dev) == 2:
        out["tcp_dev.max"] = float(np.hypot(dev["x"], dev["y"]).max())
    Fx, Fy = np.asarray(r["F_x"][seg]), np.asarray(r["F_y"][seg])
    Fm = np.hypot(Fx, Fy)
    out.update({"F_x.mean": float(Fx.mean()), "F_y.mean": float(Fy.mean()),
                "F.mean": float(Fm.mean()), "F.max": float(Fm.max())})
    if "h" in r:
        out["h.max"] = float(np.max(r["h"][seg]))
    if accuracy:
        out.update(accuracy_summary(r))
    if chatter:
        out.update(chatter_summary(r, seg, f_t if engaged else 0.0))
    out["lines_hz"] = [float(f) for f in lines]
    if spectra:
        out["spectra"] = spec_out
    out["warnings"] = warnings
    return out



def _jsonable(o):
    if isinstance(o, Mapping):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, CascadeGains):
        return {k: getattr(o, k) for k in GAIN_KEYS}
    if isinstance(o, Path):
        return str(o)
    if o is None or isinstance(o, bool | int | str):
        return o
    return str(o)
