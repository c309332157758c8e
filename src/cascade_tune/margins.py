"""Stability margins, resonance peaks, poles and step figures of linear models.

The analysis half of the linear toolkit, apart from the models (:mod:`cascade_tune.linear`),
as python-control keeps ``margins.py`` apart from ``statesp.py``: margins from an FRD
(:meth:`Margins.from_frd`, :func:`control.stability_margins`) and their vectorised twin
(:func:`margins_from_response`), the peak finders (:func:`grid_peak`, :func:`refined_peak`,
:func:`resonance`), poles and damping (:func:`pole_damping`, :func:`dominant_poles`,
:func:`is_stable`) and :func:`step_metrics`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import control as ct
import numpy as np
from scipy.interpolate import splev, splprep
from scipy.optimize import brentq, minimize_scalar

from .errors import InputError
from .freqresp import default_omega, ss_frequency_response

__all__ = [
    "Margins",
    "Resonance",
    "loop_margins",
    "margins_from_response",
    "frd_stability_margins",
    "resonance",
    "resonance_from_response",
    "grid_peak",
    "refined_peak",
    "pole_damping",
    "dominant_poles",
    "is_stable",
    "step_metrics",
]


@dataclass(frozen=True)
class Margins:
    """Stability margins of an open loop from its frequency response.

    Attributes
    ----------
    gain_margin : float
        Factor by which the loop gain may *rise* until instability (``inf``: no phase
        crossover with ``|L| < 1``).
    phase_margin_deg : float
        ``180 deg + arg L`` (wrapped to [-180, 180)) at the gain crossover whose ``L`` lies
        closest in angle to -1 (``inf``: no gain crossover). Negative: that crossing
        encircles -1 on the wrong side.
    crossover_hz : float
        The first (lowest) gain crossover where ``|L|`` falls through 1, Hz (``nan``: none).
    phase_margin_first_deg : float
        ``180 deg + arg L`` at :attr:`crossover_hz` (the textbook figure of a loop tuned by
        an optimum; further crossings, e.g. at a mechanical resonance, can be closer to -1).
    phase_crossover_hz : float
        Frequency of the phase crossover that sets ``gain_margin``, Hz.
    ms : float
        Peak of the sensitivity ``max |1/(1 + L)|`` (``1/ms`` = distance to -1).
    crossovers : tuple of (float, float)
        Every gain crossover ``(f Hz, phase margin deg)``, ascending (empty from the
        vectorised :func:`margins_from_response`).
    """

    gain_margin: float
    phase_margin_deg: float
    crossover_hz: float
    phase_margin_first_deg: float
    phase_crossover_hz: float
    ms: float
    crossovers: tuple = ()

    @property
    def gain_margin_db(self) -> float:
        return 20 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf

    def as_dict(self) -> dict[str, float]:
        """The scalar figures (``crossovers`` left out) and ``gain_margin_db``."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
             if f.name != "crossovers"}
        d["gain_margin_db"] = self.gain_margin_db
        return d

    def __repr__(self) -> str:
        return (f"Margins(GM {self.gain_margin:.3g} at {self.phase_crossover_hz:.4g} Hz, "
                f"PM {self.phase_margin_deg:.1f} deg, first crossover "
                f"{self.crossover_hz:.4g} Hz (PM {self.phase_margin_first_deg:.1f} deg), "
                f"Ms {self.ms:.3g})")

    def describe(self) -> str:
        """One line: every gain crossover with its phase margin, the gain margin and Ms."""
        cs = ", ".join(f"{f:.3g} Hz PM {pm:.1f} deg" for f, pm in self.crossovers) or (
            f"{self.crossover_hz:.3g} Hz PM {self.phase_margin_first_deg:.1f} deg")
        gm = (f"GM {self.gain_margin:.3g} at {self.phase_crossover_hz:.3g} Hz"
              if math.isfinite(self.gain_margin) else "GM inf")
        return f"crossovers {cs}; {gm}, Ms {self.ms:.3g}"

    @classmethod
    def from_frd(cls, L: ct.FrequencyResponseData) -> Margins:
        """Margins of a SISO open loop given as an FRD, by python-control's method
        (:func:`frd_stability_margins`, equal to :func:`control.stability_margins`).

        python-control finds every crossing on its spline through the samples; from its
        lists: ``gain_margin`` is the smallest factor ``> 1`` (a phase crossover with
        ``|L| < 1``), the phase margin the one closest to -1 (python-control's choice),
        ``crossover_hz`` the first crossover where ``|L|`` falls through 1, ``ms`` the inverse
        of the smallest distance to -1 (or of the grid's, if that is smaller).
        """
        w = np.asarray(L.omega, float)
        H = np.asarray(L.frdata)[0, 0]
        GM, PM, SM, w180, wc, _ = frd_stability_margins(w, H)
        up = GM > 1.0
        i = int(np.argmin(np.where(up, GM, np.inf))) if up.any() else -1
        j = int(np.argmin(np.abs(PM))) if len(PM) else -1
        # direction of each gain crossover from the slope of log|L| on the grid
        slope = np.gradient(np.log(np.maximum(np.abs(H), 1e-300)), np.log(w))
        down = np.nonzero(np.interp(np.log(wc), np.log(w), slope) < 0)[0] if len(wc) else []
        k = int(down[0]) if len(down) else -1
        sm = min(SM.min() if len(SM) else np.inf, float(np.min(np.abs(1.0 + H))))
        return cls(
            gain_margin=float(GM[i]) if i >= 0 else math.inf,
            phase_margin_deg=float(PM[j]) if j >= 0 else math.inf,
            crossover_hz=float(wc[k] / (2 * math.pi)) if k >= 0 else math.nan,
            phase_margin_first_deg=float(PM[k]) if k >= 0 else math.nan,
            phase_crossover_hz=float(w180[i] / (2 * math.pi)) if i >= 0 else math.nan,
            ms=1.0 / sm,
            crossovers=tuple((float(f), float(m)) for f, m in zip(wc / (2 * math.pi), PM,
                                                                  strict=True)),
        )


def frd_stability_margins(omega, H):
    """:func:`control.stability_margins` (``returnall=True``) of the SISO frequency response
    ``H`` on ``omega``, by python-control's own FRD method, with its spline evaluated on
    whole arrays.

    The same steps as python-control (0.10): the interpolating cubic spline through the
    samples (``FRD(smooth=True)``: :func:`scipy.interpolate.splprep` in ``omega``, weights
    ``1 / (|H| + 0.001)``, ``s = 0``); the sign changes of ``arg(-H)``, of ``|H| - 1`` and of
    the slope of ``|1 + H|`` on the grid; each refined by :func:`scipy.optimize.brentq`
    (crossovers) or :func:`scipy.optimize.minimize_scalar` (distance to -1) on the spline.
    python-control evaluates the spline one frequency at a time (about 0.5 s per call on a
    4000-point grid, most of every margin check); here the grid is evaluated in one call of
    :func:`scipy.interpolate.splev`, which computes each point exactly as the scalar call
    does, so the results are the same numbers (a test compares them).

    Returns
    -------
    GM, PM, SM, w_180, w_c, w_stab : ndarray
        Gain margins (at the phase crossovers ``w_180`` with ``Re H <= 0``), phase margins in
        degrees (at the gain crossovers ``w_c``), distances to -1 (at their local minima
        ``w_stab``); frequencies in rad/s.
    """
    w = np.asarray(omega, float)
    H = np.asarray(H, complex)
    if w.size < 2:
        raise InputError("stability margins need at least 2 frequencies")
    k = 3 if w.size > 3 else w.size - 1
    tck, _ = splprep(u=w, x=[H.real, H.imag], w=1.0 / (np.abs(H) + 0.001), s=0.0, k=k)

    def resp(x):
        re, im = splev(np.atleast_1d(np.asarray(x, float)), tck)
        return re + 1j * im

    def mod1(x):  # |H| - 1 (scalar, for the root finders)
        return float(np.abs(resp(x)[0])) - 1.0

    def arg180(x):  # arg(-H)
        return float(np.angle(-resp(x)[0]))

    def dstab(x):  # |1 + H|
        return float(np.abs(resp(x)[0] + 1.0))

    Hg = resp(w)
    i = np.nonzero(np.diff(np.sign(np.angle(-Hg))))[0]
    i = i[np.real(Hg[i]) <= 0]
    w180 = np.array([brentq(arg180, w[j], w[j + 1]) for j in i], float)
    i = np.nonzero(np.diff(np.sign(np.abs(Hg) - 1.0)))[0]
    wc = np.array([brentq(mod1, w[j], w[j + 1]) for j in i], float)
    i, = np.nonzero(np.diff(np.sign(np.diff(np.abs(Hg + 1.0)))) > 0)
    ws = np.array([minimize_scalar(dstab, bracket=(w[j], w[j + 1])).x for j in i], float)
    ws = ws[(ws >= w[0]) * (ws <= w[-1])]
    with np.errstate(divide="ignore"):
        GM = 1.0 / np.abs(resp(w180)) if w180.size else np.array([])
    PM = (np.remainder(np.angle(resp(wc), deg=True), 360.0) - 180.0 if wc.size
          else np.array([]))
    SM = np.abs(resp(ws) + 1.0) if ws.size else np.array([])
    return GM, PM, SM, w180, wc, ws


def _unwrapped_phase(L: np.ndarray) -> np.ndarray:
    """Phase unwrapped along the last axis, the first point in (-270, 90] deg.

    (Type-0..2 loops start near 0, -90 or -180 deg.)
    """
    ph = np.unwrap(np.angle(L), axis=-1)
    ph0 = ph[..., :1]
    shift = np.ceil((ph0 - 0.5 * np.pi) / (2 * np.pi)) * 2 * np.pi
    return ph - shift


def margins_from_response(omega, L) -> Margins | dict:
    """Gain/phase margin, crossovers and Ms of many open loops given as frequency responses.

    The vectorised twin of :meth:`Margins.from_frd` (python-control's
    ``stability_margins``) for the batched evaluator (:class:`CascadeEvaluator`, tuning),
    where calling python-control per candidate would cost ~0.5 s each; a test checks that
    both agree on a sample of candidates. Crossings are located between grid points by
    linear interpolation in ``log omega``. ``L`` may have leading axes (candidates), in which
    case a dict of arrays is returned; a 1-D ``L`` gives a :class:`Margins` (without
    ``crossovers``).

    Parameters
    ----------
    omega : array_like, (n,)
        rad/s, ascending.
    L : array_like, complex, (..., n)
    """
    w = np.asarray(omega, float)
    L = np.asarray(L, complex)
    lw = np.log(w)
    mag = np.abs(L)
    lm = np.log(np.maximum(mag, 1e-300))
    ph = _unwrapped_phase(L)
    # gain crossovers
    a, b = lm[..., :-1], lm[..., 1:]
    cross = (a >= 0) != (b >= 0)
    t = np.where(cross, a / np.where(a - b == 0, 1, a - b), 0.0)
    ph_c = ph[..., :-1] + t * (ph[..., 1:] - ph[..., :-1])
    pm = np.mod(ph_c + np.pi + np.pi, 2 * np.pi) - np.pi  # wrap to [-pi, pi)
    pm = np.where(pm == -np.pi, np.pi, pm)
    # the crossover closest to -1 in angle sets the phase margin
    i_pm = np.argmin(np.where(cross, np.abs(pm), np.inf), axis=-1)
    pm_min = np.where(cross.any(axis=-1),
                      np.take_along_axis(pm, i_pm[..., None], -1)[..., 0], np.inf)
    down = cross & (a >= 0)
    has_down = down.any(axis=-1)
    i_down = np.argmax(down, axis=-1)
    t_down = np.take_along_axis(t, i_down[..., None], -1)[..., 0]
    lw_c = lw[i_down] + t_down * (lw[np.minimum(i_down + 1, len(w) - 1)] - lw[i_down])
    wc = np.where(has_down, np.exp(lw_c), np.nan)
    pm_first = np.where(has_down, np.take_along_axis(pm, i_down[..., None], -1)[..., 0], np.nan)
    # phase crossovers: arg L + pi crosses a multiple of 2 pi
    q = (ph + np.pi) / (2 * np.pi)
    k_lo, k_hi = np.floor(q[..., :-1]), np.floor(q[..., 1:])
    pcross = k_lo != k_hi
    level = np.maximum(k_lo, k_hi)
    den = q[..., 1:] - q[..., :-1]
    tp = np.where(pcross, (level - q[..., :-1]) / np.where(den == 0, 1, den), 0.0)
    lm_p = lm[..., :-1] + tp * (lm[..., 1:] - lm[..., :-1])
    gm_all = np.where(pcross & (lm_p < 0), np.exp(-lm_p), np.inf)
    i_gm = np.argmin(gm_all, axis=-1)
    gm = np.take_along_axis(gm_all, i_gm[..., None], -1)[..., 0]
    tp_g = np.take_along_axis(tp, i_gm[..., None], -1)[..., 0]
    w180 = np.exp(lw[i_gm] + tp_g * (lw[np.minimum(i_gm + 1, len(w) - 1)] - lw[i_gm]))
    w180 = np.where(np.isfinite(gm), w180, np.nan)
    ms = np.max(1.0 / np.abs(1.0 + L), axis=-1)
    out = dict(gain_margin=gm, phase_margin_deg=np.degrees(pm_min),
               crossover_hz=wc / (2 * np.pi), phase_margin_first_deg=np.degrees(pm_first),
               phase_crossover_hz=w180 / (2 * np.pi), ms=ms)
    if L.ndim == 1:
        return Margins(**{k: float(v) for k, v in out.items()})
    return out


def loop_margins(L, omega=None) -> Margins:
    """Margins of a SISO open loop given as an LTI system or FRD (:meth:`Margins.from_frd`).

    An LTI system is sampled on ``omega`` first (default 0.01 Hz - 4 kHz), which reads
    type-1 and type-2 loops with a free rigid-body mode correctly. For a
    :class:`LinearAxis` loop with exact delays use :meth:`LinearAxis.margins` or pass
    ``lin.frd("speed_open")``.
    """
    if not isinstance(L, ct.FrequencyResponseData):
        w = default_omega(0.01, 4000.0, 4000) if omega is None else np.asarray(omega, float)
        L = ct.frd(_siso_response(L, w), w)
    return Margins.from_frd(L)


def _abcd(sys):
    s = ct.ss(sys)
    return s.A, s.B, s.C, s.D


def _siso_response(sys, omega) -> np.ndarray:
    """``sys(j omega)`` of a SISO LTI system (no states: its static gain)."""
    if sys.nstates == 0:
        return np.asarray(sys(1j * np.asarray(omega))).reshape(-1) * np.ones(len(omega))
    return ss_frequency_response(*_abcd(sys), omega)[:, 0, 0]


@dataclass(frozen=True)
class Resonance:
    """A resonance peak: frequency (Hz), height (the magnitude, in the unit of the
    response) and the height relative to the low-frequency value (``nan`` if that is 0)."""

    frequency_hz: float
    peak: float
    relative_peak: float


def _window(omega, f_range) -> np.ndarray:
    """Indices of the grid points inside ``f_range`` (Hz; ``None``: all)."""
    w = np.asarray(omega, float)
    if f_range is None:
        return np.arange(len(w))
    idx = np.nonzero((w >= 2 * math.pi * f_range[0]) & (w <= 2 * math.pi * f_range[1]))[0]
    if not len(idx):
        raise InputError(f"no frequency of the grid in f_range = {f_range} Hz")
    return idx


def grid_peak(omega, mag, f_range=None):
    """Largest ``mag`` on the grid inside ``f_range`` (Hz), refined by a parabola in log-log.

    The one peak finder on sampled responses; vectorised over leading axes of ``mag``
    (candidates, ``(..., n)``). The parabola through the grid maximum and its neighbours
    (any spacing) gives the vertex, clamped to the neighbours' interval; at the ends of
    the grid the grid value is returned.

    Returns
    -------
    f_hz, peak : ndarray (or float for 1-D ``mag``)
    i : ndarray of int
        Index of the grid maximum.
    """
    w = np.asarray(omega, float)
    mag = np.asarray(mag, float)
    idx = _window(w, f_range)
    i = idx[np.argmax(mag[..., idx], axis=-1)]
    n = len(w)
    lw = np.log(w)
    lm = np.log(np.maximum(mag, 1e-300))
    im, ip = np.clip(i - 1, 0, n - 1), np.clip(i + 1, 0, n - 1)
    inner = (i > 0) & (i < n - 1)

    def at(j):
        return np.take_along_axis(lm, np.asarray(j)[..., None], -1)[..., 0]

    y0, y1, y2 = at(im), at(i), at(ip)
    h0 = np.where(inner, lw[im] - lw[i], -1.0)
    h2 = np.where(inner, lw[ip] - lw[i], 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = ((y2 - y1) / h2 - (y0 - y1) / h0) / (h2 - h0)
        b = (y2 - y1) / h2 - a * h2
        t = np.where(inner & (a < 0), -b / (2 * np.where(a < 0, a, -1.0)), 0.0)
    t = np.clip(t, h0, h2)
    t = np.where(inner, t, 0.0)
    f_hz = np.exp(lw[i] + t) / (2 * np.pi)
    peak = np.exp(y1 + np.where(inner, b * t + a * t * t, 0.0))
    if mag.ndim == 1:
        return float(f_hz), float(peak), i
    return f_hz, peak, i


def resonance_from_response(omega, H, f_range=None) -> Resonance:
    """Resonance of a sampled response: :func:`grid_peak` of ``|H|`` in ``f_range`` Hz.

    ``relative_peak`` refers to the first grid point of the window.
    """
    mag = np.abs(np.asarray(H).reshape(-1))
    f_hz, peak, _ = grid_peak(omega, mag, f_range)
    m0 = mag[_window(omega, f_range)[0]]
    return Resonance(f_hz, peak, peak / m0 if m0 > 0 else math.nan)


def _parabolic_max(g, lo: float, x: float, hi: float, gx: float, xatol: float,
                   shrink: float = 100.0, max_iter: int = 8):
    """Maximum ``(x*, g(x*))`` of a smooth ``g`` (vectorised) near ``x``, ``lo < x < hi`` with
    ``g(x)`` (``gx``) the largest of the three grid values: successive parabolic
    interpolation (the vertex of the parabola through three equally spaced points, e.g.
    Press et al., *Numerical Recipes*, 3rd ed., Sect. 10.3), each on a stencil ``shrink``
    times narrower around the last vertex, one vectorised call of ``g`` per step, until the
    stencil is below ``xatol`` or the three values differ by round-off only (then they are
    no longer concave, and the last vertex is as precise as ``g`` itself). The vertex error
    of a stencil of half-width ``h`` is ``O(h^2)`` of ``h`` for a smooth maximum, so every
    step gains about the factor ``shrink``. None when the grid's own three points are not
    concave, a vertex leaves its stencil or ``(lo, hi)``, or the result is below ``gx``: not
    a smooth single maximum at this scale (the caller then searches as before)."""
    h = min(x - lo, hi - x)
    c = x
    for it in range(max_iter):
        y0, y1, y2 = g(np.array([c - h, c, c + h]))
        den = y0 - 2.0 * y1 + y2
        if not den < 0.0 or not math.isfinite(den):
            if it == 0:  # not concave on the grid's own scale
                return None
            break  # the differences are down to round-off: the last vertex is as good
        v = c + 0.5 * h * (y0 - y2) / den
        if not lo < v < hi or abs(v - c) > h:
            return None
        c = v
        if h < xatol:
            break
        h /= shrink
    gc = float(g(np.array([c]))[0])
    return (c, gc) if gc >= gx else None


def refined_peak(fresp, f_range, omega=None, xatol: float = 1e-9, mag=None) -> Resonance:
    """Peak of ``|fresp(omega)|`` in ``f_range`` Hz for a response that can be evaluated at
    any frequency: the grid maximum (``omega``, default 600 log-spaced points over the
    range) refined by a bounded scalar search between its neighbours (to ``xatol`` in
    ``log omega``). A maximum on the edge of the window is returned as is. ``mag``:
    ``|fresp(omega)|`` if already at hand.
    """
    import scipy.optimize

    lo, hi = f_range
    w = (2 * math.pi * np.logspace(math.log10(lo), math.log10(hi), 600)
         if omega is None else np.asarray(omega, float))
    idx = _window(w, f_range)
    w = w[idx]
    mag = np.abs(fresp(w)) if mag is None else np.asarray(mag, float)[idx]
    i = int(np.argmax(mag))
    if 0 < i < len(w) - 1:
        def g(lw):  # log |fresp| over log omega, vectorised
            return np.log(np.abs(fresp(np.exp(lw))))

        lo_w, hi_w = math.log(w[i - 1]), math.log(w[i + 1])
        found = _parabolic_max(g, lo_w, math.log(w[i]), hi_w, math.log(mag[i]), xatol)
        if found is None:  # not a smooth single maximum there: the bounded scalar search
            res = scipy.optimize.minimize_scalar(lambda lw: -g(np.array([lw]))[0],
                                                 bounds=(lo_w, hi_w), method="bounded",
                                                 options={"xatol": xatol})
            found = (float(res.x), -float(res.fun))
        w_pk, m_pk = math.exp(found[0]), math.exp(found[1])
    else:
        w_pk, m_pk = w[i], mag[i]
    m0 = mag[0]
    return Resonance(w_pk / (2 * math.pi), float(m_pk), float(m_pk / m0) if m0 > 0 else math.nan)


def resonance(sys, f_range=(1.0, 150.0), omega=None) -> Resonance:
    """Resonance peak (frequency, height) of a SISO closed loop or compliance in ``f_range``.

    ``sys``: LTI (evaluated exactly at refined frequencies, :func:`refined_peak`) or FRD
    (grid + parabola, :func:`resonance_from_response`).
    """
    if isinstance(sys, ct.FrequencyResponseData):
        return resonance_from_response(sys.omega, sys.frdata[0, 0], f_range)
    A, B, C, D = _abcd(sys)
    return refined_peak(lambda w: ss_frequency_response(A, B, C, D, w)[:, 0, 0], f_range, omega)


def pole_damping(sys_or_poles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Poles, natural frequencies (Hz) and damping ratios ``zeta = -Re p / |p|``.

    An LTI system goes through :func:`control.damp`; an array of poles (any shape, e.g. the
    batched :meth:`CascadeEvaluator.poles`) through the same two formulas. A pole at the
    origin has ``zeta = nan``.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        if hasattr(sys_or_poles, "poles"):
            wn, zeta, p = ct.damp(sys_or_poles, doprint=False)
        else:
            p = np.asarray(sys_or_poles)
            wn = np.abs(p)
            zeta = -p.real / wn
    return p, wn / (2 * math.pi), zeta


def dominant_poles(sys, n: int = 2, f_min_hz: float = 1e-6):
    """The ``n`` poles closest to the imaginary axis (smallest ``|Re p|``) above ``f_min_hz``.

    Returns a list of ``(pole, f_n in Hz, zeta)``, conjugate pairs counted once (the one
    with positive imaginary part). Poles at the origin (free angles) are skipped.
    """
    p, f, z = pole_damping(sys)
    keep = (f > f_min_hz) & (p.imag >= 0)
    order = np.argsort(np.abs(p.real[keep]))
    sel = np.nonzero(keep)[0][order][:n]
    return [(complex(p[i]), float(f[i]), float(z[i])) for i in sel]


def is_stable(sys_or_poles, free_integrators: int = 0, rtol: float = 1e-9) -> bool:
    """All poles in the open left half plane, apart from ``free_integrators`` poles at 0.

    A pole counts as "at 0" if ``|p| < rtol * max|p|``; those beyond ``free_integrators``
    make the system unstable (marginal).
    """
    p = np.asarray(sys_or_poles.poles() if hasattr(sys_or_poles, "poles") else sys_or_poles)
    if not len(p):
        return True
    scale = max(np.abs(p).max(), 1.0)
    at0 = np.abs(p) < rtol * scale
    if at0.sum() > free_integrators:
        return False
    return bool(np.all(p[~at0].real < -rtol * scale * 1e-3))


def step_metrics(sys, T=None) -> dict[str, float]:
    """Step response figures of a SISO closed loop (``control.step_info``): overshoot %,
    rise time (10-90 %), settling time (2 %), peak, steady-state value.

    The final value is the response at a near-zero frequency, so that a free angle (a pole
    at 0 unobservable from the output, as in :attr:`LinearAxis.speed_closed`) does not spoil
    it.
    """
    A, B, C, D = _abcd(sys)
    w_eps = 1e-9 * max(1.0, float(np.abs(np.linalg.eigvals(A)).max()) if A.size else 1.0)
    yfinal = float(ss_frequency_response(A, B, C, D, [w_eps])[0, 0, 0].real)
    info = ct.step_info(sys, T=T, yfinal=yfinal)
    return {"overshoot_pct": float(info["Overshoot"]), "rise_time": float(info["RiseTime"]),
            "settling_time": float(info["SettlingTime"]), "peak": float(info["Peak"]),
            "steady_state": float(info["SteadyStateValue"])}
