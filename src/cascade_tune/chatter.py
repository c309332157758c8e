"""Chatter detection on a co-simulation: the TCP vibration away from the tooth-passing
harmonics ``k f_t`` and its growth over the section (docs/model.md §11.3).

Why this works (Floquet theory of the milling equation with delay, e.g. Insperger & Stépán,
*Semi-Discretization for Time-Delay Systems*, Springer 2011, ch. 5; Altintas, *Manufacturing
Automation*, 2nd ed., 2012, Sect. 3.4): the cutting force is periodic in the tooth period
``T = 1 / f_t``. In a stable cut every free motion decays and the vibration settles on the
``T``-periodic forced response, whose spectrum holds only the lines ``k f_t``. At a
regenerative (Hopf) instability a free motion at the chatter frequency ``f_c`` (with its
side lines ``f_c + k f_t``), not a multiple of ``f_t``, grows until the tool leaves the cut.
So the two numbers are

* the **ratio** of the RMS of the vibration that is *not* a multiple of ``f_t`` to the RMS of
  the part that is, in the last window of the section, and
* the **growth rate** ``sigma`` (1/s) of the non-synchronous RMS over the section (least
  squares of its logarithm over consecutive windows): negative for a decaying transient,
  positive while chatter builds up, about zero once it saturates.

The split: in each window of at least :data:`PERIODS_PER_WINDOW` tooth periods the vibration
is fitted by least squares with a constant, a linear trend (the following error's drift) and
``cos, sin (2 pi k f_t t)`` for every harmonic below Nyquist; the residual is the
non-synchronous part. An exact projection, so no leakage of the (large) forced lines.

Detected (thresholds :data:`RATIO_THRESHOLD` and :data:`GROWTH_FACTOR_THRESHOLD`, their
reasoning in docs/model.md §11.3), with ``Delta t`` the time between the first and the last
window centre::

    detected = ratio >= RATIO_THRESHOLD  or  exp(sigma Delta t) >= GROWTH_FACTOR_THRESHOLD

(chatter that has saturated dominates the forced vibration; chatter still building up has
grown tenfold within the section).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import fft as spfft

from .errors import ArgumentError

__all__ = ["ChatterResult", "chatter_analysis", "chatter_of", "chatter_summary",
           "format_chatter", "RATIO_THRESHOLD", "GROWTH_FACTOR_THRESHOLD", "PERIODS_PER_WINDOW",
           "MAX_WINDOWS"]

#: Non-synchronous / synchronous RMS in the last window at and above which the vibration is
#: chatter: docs/model.md §11.3.
RATIO_THRESHOLD = 1.0

#: Growth of the non-synchronous RMS over the section, ``exp(sigma Delta t)``, at and above
#: which the vibration is chatter building up: docs/model.md §11.3.
GROWTH_FACTOR_THRESHOLD = 10.0

#: Tooth periods per analysis window (the harmonic fit resolves a line ``f_t / 4`` away from a
#: harmonic; shorter windows would absorb chatter near ``k f_t`` into the fit).
PERIODS_PER_WINDOW = 4

#: Most windows over the section (the growth fit needs at least 2).
MAX_WINDOWS = 8


@dataclass(frozen=True)
class ChatterResult:
    """Outcome of :func:`chatter_analysis` (SI units).

    Attributes
    ----------
    detected : bool
    frequency_hz : float or None
        Peak of the non-synchronous spectrum of the second half of the section (None when not
        detected).
    growth_per_s : float or None
        Growth rate ``sigma`` of the non-synchronous RMS, 1/s (None: fewer than 2 windows).
    growth_factor : float or None
        ``exp(sigma Delta t)``: its growth between the first and the last window.
    ratio : float
        Non-synchronous / synchronous RMS in the last window.
    t_window : ndarray
        Window centres, s.
    rms_ns, rms_sync : ndarray
        Non-synchronous and synchronous RMS of the TCP vibration per window, m.
    peak_hz : float or None
        The non-synchronous peak whether or not detected.
    """

    detected: bool
    frequency_hz: float | None
    growth_per_s: float | None
    growth_factor: float | None
    ratio: float
    t_window: np.ndarray
    rms_ns: np.ndarray
    rms_sync: np.ndarray
    peak_hz: float | None


def _harmonic_basis(t, f_t, fs) -> np.ndarray:
    """The columns ``1, t, cos/sin(2 pi k f_t t)`` (k = 1 .. below Nyquist) at ``t``, (n, c).

    The harmonics are the powers of ``exp(i 2 pi f_t t)`` (a running product: k roundings at
    the k-th harmonic, instead of a cosine and a sine per harmonic and sample)."""
    k_max = int(math.floor(0.5 * fs / f_t - 1e-9))
    tc = t - t.mean()
    M = np.empty((t.size, 2 + 2 * k_max))
    M[:, 0] = 1.0
    M[:, 1] = tc / max(np.ptp(tc), 1e-300)
    if k_max:
        z = np.exp(2j * math.pi * f_t * t)
        E = np.cumprod(np.broadcast_to(z[:, None], (t.size, k_max)), axis=1)
        M[:, 2::2] = E.real
        M[:, 3::2] = E.imag
    return M


def _harmonic_split(t, u, f_t, fs):
    """Least-squares split of ``u`` (n, c) into the part on ``1, t, cos/sin(2 pi k f_t t)``
    (returned without the constant and trend) and the residual.

    Solved by the normal equations ``(M^T M) c = M^T u``, with the pseudo-inverse of the
    symmetric ``M^T M`` (its eigenvalues below ``1e-12`` of the largest dropped: a harmonic at
    Nyquist has a vanishing sine). The columns are nearly orthogonal over a window of several
    tooth periods (condition of ``M^T M`` ~10), so this equals the SVD least squares to
    rounding, at a tenth of its cost (tests/test_chatter.py compares both)."""
    M = _harmonic_basis(t, f_t, fs)
    lam, V = np.linalg.eigh(M.T @ M)
    keep = lam > 1e-12 * lam[-1]
    coef = V[:, keep] @ ((V[:, keep].T @ (M.T @ u)) / lam[keep][:, None])
    fit = M @ coef
    sync = fit - M[:, :2] @ coef[:2]
    return sync, u - fit


def _peak(r, fs) -> float | None:
    """Frequency of the largest line of the residual ``r`` (n, c), Hz (Hann window, 8x zero
    padding, parabolic refinement between bins)."""
    n = r.shape[0]
    if n < 8:
        return None
    w = np.hanning(n)[:, None]
    nf = 8 * n
    P = (np.abs(spfft.rfft(r * w, n=nf, axis=0)) ** 2).sum(axis=1)
    P[0] = 0.0
    i = int(np.argmax(P))
    if P[i] <= 0:
        return None
    if 0 < i < P.size - 1:
        a, b, c = np.log(P[i - 1] + 1e-300), np.log(P[i]), np.log(P[i + 1] + 1e-300)
        den = a - 2 * b + c
        d = 0.5 * (a - c) / den if den != 0 else 0.0
    else:
        d = 0.0
    return float((i + d) * fs / nf)


def chatter_analysis(t, u, f_t: float) -> ChatterResult:
    """Chatter from the TCP vibration ``u`` (n, c) sampled at ``t`` (module docstring).

    Parameters
    ----------
    t : (n,) array
        Uniform sample times, s.
    u : (n,) or (n, c) array
        TCP relative to the workpiece minus its set-point, per direction, m.
    f_t : float
        Tooth passing frequency, Hz (> 0).
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    if not f_t > 0:
        raise ArgumentError("chatter_analysis", "f_t", f"must be > 0 Hz, got {f_t!r}")
    fs = 1.0 / (t[1] - t[0])
    n_win = int(min(MAX_WINDOWS, math.floor((t[-1] - t[0]) * f_t / PERIODS_PER_WINDOW)))
    n_win = max(n_win, 1)
    edges = np.linspace(0, t.size, n_win + 1).astype(int)
    tw, ns, sy = [], [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        sync, res = _harmonic_split(t[a:b], u[a:b], f_t, fs)
        tw.append(0.5 * (t[a] + t[b - 1]))
        ns.append(math.sqrt(np.mean(np.sum(res ** 2, axis=1))))
        sy.append(math.sqrt(np.mean(np.sum(sync ** 2, axis=1))))
    tw, ns, sy = np.array(tw), np.array(ns), np.array(sy)
    growth = factor = None
    if n_win >= 2 and np.all(ns > 0):
        growth = float(np.polyfit(tw, np.log(ns), 1)[0])
        factor = float(math.exp(min(growth * (tw[-1] - tw[0]), 700.0)))
    ratio = float(ns[-1] / sy[-1]) if sy[-1] > 0 else (math.inf if ns[-1] > 0 else 0.0)
    half = t.size // 2
    _, res = _harmonic_split(t[half:], u[half:], f_t, fs)
    peak = _peak(res, fs)
    detected = bool(ratio >= RATIO_THRESHOLD
                    or (factor is not None and factor >= GROWTH_FACTOR_THRESHOLD))
    return ChatterResult(detected=detected, frequency_hz=peak if detected else None,
                         growth_per_s=growth, growth_factor=factor, ratio=ratio,
                         t_window=tw, rms_ns=ns, rms_sync=sy, peak_hz=peak)


def cutting_span(result, seg: slice) -> slice:
    """The samples of ``seg`` from the first to the last one with a chip (any tooth): outside
    them the tool does not cut, nothing regenerates, and the forced vibration the ratio is
    taken against vanishes (a pass that ends before its section would divide two residues
    of rounding). ``seg`` itself without a chip signal; an empty slice without a chip."""
    if "h" not in result:
        return seg
    h = np.asarray(result["h"][seg])
    cut = np.flatnonzero(h.reshape(h.shape[0], -1).max(axis=1) > 0) if h.size else h
    start = 0 if seg.start is None else seg.start
    if not len(cut):
        return slice(start, start)
    return slice(start + int(cut[0]), start + int(cut[-1]) + 1)


def chatter_of(result, seg: slice | None = None, f_t: float | None = None) -> ChatterResult:
    """:func:`chatter_analysis` of a :class:`~cascade_tune.CosimResult` over the samples
    ``seg`` (default: the analysed window) where the tool cuts (:func:`cutting_span`): the TCP
    vibration ``tcp_{x,y} - {x,y}_ref``."""
    from .summary import tooth_passing_of

    seg = cutting_span(result, result.analysed if seg is None else seg)
    if f_t is None:
        f_t = tooth_passing_of(result, seg)
    return _tcp_chatter(result, seg, f_t)


def _tcp_chatter(result, seg: slice, f_t: float) -> ChatterResult:
    """:func:`chatter_analysis` of the TCP vibration over the samples ``seg`` as given."""
    u = np.column_stack([np.asarray(result[f"tcp_{a}"][seg] - result[f"{a}_ref"][seg],
                                    dtype=float) for a in ("x", "y")])
    return chatter_analysis(result.t[seg], u, f_t)


def chatter_summary(result, seg: slice, f_t: float) -> dict:
    """The ``chatter.*`` keys of the run summary: ``chatter.detected`` (bool),
    ``chatter.frequency_hz`` (Hz, None when not detected), ``chatter.growth_per_s`` (1/s) and
    ``chatter.growth_factor`` (-) (None if the section holds fewer than two windows),
    ``chatter.ratio`` (-), over the part of ``seg`` where the tool cuts (:func:`cutting_span`).
    False / None when the section has no tooth passing (``f_t = 0``: spindle stopped, or no
    chip) or cuts for less than one tooth period."""
    out = {"chatter.detected": False, "chatter.frequency_hz": None,
           "chatter.growth_per_s": None, "chatter.growth_factor": None, "chatter.ratio": None}
    seg = cutting_span(result, seg)
    n = seg.stop - seg.start if seg.stop is not None and seg.start is not None else None
    if not f_t or not f_t > 0 or (n is not None and n * result.dt * f_t < 1):
        return out
    c = _tcp_chatter(result, seg, f_t)
    out.update({"chatter.detected": c.detected, "chatter.frequency_hz": c.frequency_hz,
                "chatter.growth_per_s": c.growth_per_s, "chatter.growth_factor": c.growth_factor,
                "chatter.ratio": c.ratio})
    return out


def format_chatter(summary: dict) -> str | None:
    """One line of the text report from the ``chatter.*`` keys (None if they are absent)."""
    if "chatter.detected" not in summary:
        return None
    r, g = summary.get("chatter.ratio"), summary.get("chatter.growth_factor")
    meas = (f"off-harmonic / forced RMS {r:.3g}" if r is not None else "not measured") + (
        f", growth x{g:.3g} over the interval" if g is not None else "")
    if summary["chatter.detected"]:
        return f"  CHATTER at {summary['chatter.frequency_hz']:.1f} Hz ({meas})"
    return f"  no chatter ({meas}; threshold ratio {RATIO_THRESHOLD:g} or growth " \
           f"x{GROWTH_FACTOR_THRESHOLD:g})"
