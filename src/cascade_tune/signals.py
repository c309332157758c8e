"""Vibration analysis of Ju, Gross & Hanenkamp (2022), Sect. 4: envelopes, spectra, peaks.

The paper compares measured and simulated table acceleration through their *envelopes*
("spline interpolation over the local maxima within the configured number of vibration
amplitudes", Fig. 7) and the FFT amplitude spectra of those envelopes up to 500 Hz
(Figs. 8 and 9), where it reads the tooth passing frequency (eq. 19), its harmonics and the
19.4 Hz "motor resonance".

This module provides

* :func:`envelope` / :func:`envelope_knots` -- the paper's peak-spline envelope, and a Hilbert
  envelope to cross-check it (docs/model.md §5.4: peak picking is sensitive to ringing modes);
* :func:`amplitude_spectrum` -- single-sided spectrum scaled so that a sinusoid of amplitude
  ``A`` shows a peak of height ``A`` (window coherent gain removed);
* :func:`peaks` / :func:`peak_near` -- spectral peaks with between-bin frequency refinement and
  window-aware amplitude correction;
* :func:`tooth_passing_frequency`, :func:`harmonics`, :func:`alias_lines` -- the lines to expect,
  and the spurious lines a fixed-step, point-sampled tooth force writes into spectra;
* :func:`bandpass` and :func:`vibration_amplitude` -- the whole chain for an accelerometer
  signal: band limit, envelope, envelope spectrum.

All quantities are SI: time in s, frequency in Hz, sampling rate ``fs`` in Hz (``fs = 1/dt``);
amplitudes carry the unit of the input signal (e.g. m/s² for table acceleration).

References
----------
.. [JGH22] S. Ju, D. Gross, N. Hanenkamp, "Cutting force and vibration prediction of milling
   processes regarding the nonlinear behavior of cascade controlled feed drives",
   *Production Engineering* 16 (2022), Sect. 4 and eq. 19.
.. [Har78] F. J. Harris, "On the use of windows for harmonic analysis with the discrete Fourier
   transform", *Proc. IEEE* 66(1), 51-83, 1978.
.. [OS10] A. V. Oppenheim, R. W. Schafer, *Discrete-Time Signal Processing*, 3rd ed., 2010
   (sampling and aliasing, ch. 4; DFT and windowing, chs. 8 and 10; Hilbert transform, ch. 12).
.. [Gra83] T. Grandke, "Interpolation algorithms for discrete Fourier transforms of weighted
   signals", *IEEE Trans. Instrum. Meas.* 32(2), 350-355, 1983.
.. [SmS87] J. O. Smith III, X. Serra, "PARSHL: an analysis/synthesis program for non-harmonic
   sounds based on a sinusoidal representation", *Proc. ICMC*, 1987 (quadratic interpolation
   of the log-magnitude spectrum).
.. [Ran11] R. B. Randall, *Vibration-based Condition Monitoring*, Wiley, 2011, ch. 3
   (envelope analysis).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import fft as spfft
from scipy import interpolate, optimize
from scipy import signal as sps

from .errors import ArgumentError, InputError

__all__ = [
    "Peak",
    "EnvelopeSpectrum",
    "envelope",
    "envelope_knots",
    "amplitude_spectrum",
    "peaks",
    "peak_near",
    "tooth_passing_frequency",
    "harmonics",
    "harmonic_phasors",
    "alias_lines",
    "bandpass",
    "vibration_amplitude",
]

FloatArray = NDArray[np.float64]
WindowSpec = str | tuple | ArrayLike

#: Smallest number of envelope knots accepted (a cubic spline needs four).
_MIN_KNOTS = 4
#: Smallest signal length accepted by the functions of this module.
_MIN_SAMPLES = 8


# --------------------------------------------------------------------------- validation


def _as_signal(x: ArrayLike, name: str = "x", min_len: int = _MIN_SAMPLES) -> FloatArray:
    """Return ``x`` as a finite 1-D float array of at least ``min_len`` samples."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise InputError(f"{name} must be 1-D, got an array of shape {arr.shape}")
    if arr.size < min_len:
        raise InputError(f"{name} needs at least {min_len} samples, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise InputError(f"{name} must be finite; sample {bad} is {arr[bad]}")
    return arr


def _check_positive(value: float, name: str) -> float:
    """Return ``value`` as float if it is finite and > 0, else InputError (a ValueError)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a positive number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise InputError(f"{name} must be finite and > 0, got {value!r}")
    return v


def _check_spectrum(f: ArrayLike, a: ArrayLike) -> tuple[FloatArray, FloatArray, float]:
    """Validate a spectrum (uniform frequency grid) and return ``(f, a, df)``."""
    f = np.asarray(f, dtype=float)
    a = np.asarray(a, dtype=float)
    if f.ndim != 1 or a.ndim != 1 or f.shape != a.shape:
        raise InputError(
            f"f and a must be 1-D arrays of equal length, got shapes {f.shape} and {a.shape}"
        )
    if f.size < 3:
        raise InputError(f"a spectrum needs at least 3 bins, got {f.size}")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(a))):
        raise InputError("f and a must be finite")
    df = (f[-1] - f[0]) / (f.size - 1)
    if df <= 0 or not np.allclose(np.diff(f), df, rtol=1e-6, atol=0.0):
        raise InputError("f must be a uniformly spaced, increasing frequency grid")
    return f, a, float(df)


# --------------------------------------------------------------------------- spectrum


def _window_array(window: WindowSpec, n: int) -> FloatArray:
    """Window samples for an ``n``-point DFT (periodic, "DFT-even" form [Har78]); a named
    window is computed once per length (read-only: a study's summaries take the same ones
    hundreds of times, 1.4 ms each for the Hann window of a 55 000-sample record)."""
    if isinstance(window, str | tuple):
        return _named_window_of(window, n)
    w = np.asarray(window, dtype=float)
    if w.shape != (n,):
        raise InputError(f"an array window must have the signal's length {n}, got {w.shape}")
    if not np.all(np.isfinite(w)) or w.sum() <= 0:
        raise InputError("an array window must be finite with a positive sum")
    return w


@functools.lru_cache(maxsize=16)
def _named_window_of(window: str | tuple, n: int) -> FloatArray:
    w = np.asarray(sps.get_window(window, n, fftbins=True), dtype=float)
    w.flags.writeable = False
    return w


def amplitude_spectrum(
    x: ArrayLike,
    fs: float,
    *,
    window: WindowSpec = "hann",
    detrend: Literal["mean", "linear"] | None = "mean",
    fmax: float | None = None,
    nfft: int | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Single-sided amplitude spectrum, scaled to sinusoid amplitude.

    ``a[k] = c_k |X_k| / sum(w)`` with ``X = DFT(w * x)`` and ``c_k = 2`` except at 0 Hz (and
    at the Nyquist bin of an even ``nfft``), where ``c_k = 1``. Dividing by ``sum(w) = N * CG``
    removes the window's coherent gain ``CG`` [Har78], so a sinusoid ``A cos(2 pi f0 t)`` with
    ``f0`` on a bin gives a peak of height exactly ``A``. Off-bin the peak bin is lower by the
    window's scalloping loss (Hann: at most 1.42 dB, i.e. factor 0.849 halfway between bins);
    :func:`peaks` with ``refine=True`` recovers ``A``.

    Parameters
    ----------
    x : array_like, shape (N,)
        Real signal, uniformly sampled.
    fs : float
        Sampling rate, Hz.
    window : str, tuple or array_like, default "hann"
        Any :func:`scipy.signal.get_window` specification (``"hann"``, ``"boxcar"``,
        ``("kaiser", 8.0)``, ``"flattop"``...) or an array of ``N`` window samples. Named windows
        are taken in their periodic (DFT-even) form.
    detrend : {"mean", "linear", None}, default "mean"
        Removed before windowing (:func:`scipy.signal.detrend`). "mean" suppresses the 0 Hz line
        and its window leakage into the lowest bins.
    fmax : float, optional
        Return only bins with ``f <= fmax`` (Hz); the paper shows envelope spectra up to 500 Hz.
    nfft : int, optional
        DFT length ``>= N`` (zero padding interpolates the spectrum; it does not add
        resolution). Default ``N``. Pass ``zero_pad=nfft/N`` to :func:`peaks` when used.

    Returns
    -------
    f : ndarray
        Frequencies, Hz (``k fs / nfft``).
    a : ndarray
        Amplitudes in the unit of ``x``.

    References
    ----------
    [Har78] Sect. IV (coherent gain, scalloping loss); [OS10] ch. 10.
    """
    x = _as_signal(x, min_len=4)
    fs = _check_positive(fs, "fs")
    n = x.size
    if nfft is None:
        nfft = n
    elif int(nfft) != nfft or nfft < n:
        raise ArgumentError("amplitude_spectrum", "nfft",
                            f"must be an integer >= len(x) = {n}, got {nfft!r}")
    nfft = int(nfft)
    if detrend == "mean":
        x = x - x.mean()
    elif detrend == "linear":
        x = sps.detrend(x, type="linear")
    elif detrend not in (None, "none"):
        raise ArgumentError("amplitude_spectrum", "detrend",
                            f"must be 'mean', 'linear' or None, got {detrend!r}")
    w = _window_array(window, n)
    # scipy's pocketfft: the same transform as numpy's, about 2x faster on record lengths
    # with a large prime factor (55325 = 5^2 x 2213: 6 vs 12.5 ms)
    spec = np.abs(spfft.rfft(x * w, nfft)) / w.sum()
    spec[1:] *= 2.0
    if nfft % 2 == 0:
        spec[-1] /= 2.0  # the Nyquist bin has no mirror image
    f = np.fft.rfftfreq(nfft, 1.0 / fs)
    if fmax is not None:
        keep = f <= _check_positive(fmax, "fmax")
        f, spec = f[keep], spec[keep]
    return f, spec


# --------------------------------------------------------------------------- peaks


class Peak(NamedTuple):
    """A spectral line: ``frequency`` in Hz and ``amplitude`` in the unit of the spectrum.

    A plain named tuple: ``f, a = peak`` and ``np.array(list_of_peaks)`` (shape (k, 2)) work.
    """

    frequency: float
    amplitude: float


_KERNEL_LEN = 4096


@functools.lru_cache(maxsize=32)
def _named_window(window: str | tuple) -> FloatArray:
    return np.asarray(sps.get_window(window, _KERNEL_LEN, fftbins=True), dtype=float)


def _kernel(window: WindowSpec) -> tuple[FloatArray, FloatArray]:
    """Window samples and phase ramp basis used to evaluate the normalised kernel."""
    if isinstance(window, str | tuple):
        w = _named_window(window)
    else:
        w = np.asarray(window, dtype=float)
        if w.ndim != 1 or w.size < 4 or w.sum() <= 0:
            raise InputError("an array window must be 1-D with >= 4 samples and positive sum")
    return w, np.arange(w.size, dtype=float)


def _dirichlet(mu: float, size: int) -> complex:
    """``sum_{n<L} e^{-j 2 pi mu n / L}`` in closed form (a geometric series):
    ``e^{-j pi mu (L-1)/L} sin(pi mu) / sin(pi mu / L)``, ``L`` at ``mu = 0``."""
    s = math.sin(math.pi * mu / size)
    if abs(s) < 1e-15:
        return complex(size)
    return complex(np.exp(-1j * math.pi * mu * (size - 1) / size)) * (math.sin(math.pi * mu) / s)


def _kernel_mag(w: FloatArray, n: FloatArray, nu: float) -> float:
    """|W(nu)| / W(0): window's DTFT magnitude ``nu`` DFT bins (of length len(w)) off centre.

    For the periodic Hann window ``w_n = 1/2 - 1/2 cos(2 pi n / L)`` (the default of the
    spectra) the DTFT is three Dirichlet kernels, ``W = D(nu)/2 - D(nu-1)/4 - D(nu+1)/4``
    (Harris, *Proc. IEEE* 66 (1978) 51-83, eq. 30), in O(1) instead of a sum over ``L``; the
    refinement calls it hundreds of times per spectrum."""
    if w is _named_window("hann"):
        L = w.size
        W = 0.5 * _dirichlet(nu, L) - 0.25 * (_dirichlet(nu - 1.0, L)
                                               + _dirichlet(nu + 1.0, L))
        return abs(W) / (0.5 * L)
    return float(abs(np.dot(w, np.exp(-2j * np.pi * nu * n / w.size))) / w.sum())


def _refine_gaussian(a_l: float, a_0: float, a_r: float) -> tuple[float, float]:
    """Quadratic interpolation of the log magnitude [SmS87]: (bin offset, amplitude)."""
    if min(a_l, a_0, a_r) <= 0.0:
        return 0.0, a_0
    l, c, r = math.log(a_l), math.log(a_0), math.log(a_r)
    den = l - 2.0 * c + r
    if den >= 0.0:  # not a maximum of the parabola
        return 0.0, a_0
    d = 0.5 * (l - r) / den
    d = min(max(d, -0.5), 0.5)
    return d, math.exp(c - 0.25 * (l - r) * d)


def _refine_window(
    a_l: float, a_0: float, a_r: float, w: FloatArray, n: FloatArray, zero_pad: float
) -> tuple[float, float]:
    """Fit the window's own main lobe to three bins: (bin offset, amplitude).

    With the true line at bin ``k + d``, bin ``k + j`` has magnitude ``A K((j - d)/zero_pad)``
    where ``K`` is the window's normalised kernel. ``d`` solves
    ``a_r K((1 + d)/p) = a_l K((1 - d)/p)`` (root bracketed in [-0.6, 0.6]) and
    ``A = a_0 / K(d/p)``. For the Hann window without zero padding this is Grandke's
    interpolation [Gra83]; it is exact for an isolated sinusoid on any window.
    """
    if a_0 <= 0.0:
        return 0.0, a_0
    if max(a_l, a_r) <= 1e-12 * a_0:  # on-bin line of a window with nulls at +-1 bin
        return 0.0, a_0

    def g(d: float) -> float:
        return a_r * _kernel_mag(w, n, (1.0 + d) / zero_pad) - a_l * _kernel_mag(
            w, n, (1.0 - d) / zero_pad
        )

    lo, hi = -0.6, 0.6
    g_lo, g_hi = g(lo), g(hi)
    if g_lo * g_hi > 0.0:  # interference: the three bins do not look like one main lobe
        return _refine_gaussian(a_l, a_0, a_r)
    d = optimize.brentq(g, lo, hi, xtol=1e-10)
    return d, a_0 / _kernel_mag(w, n, d / zero_pad)


def _refined(
    f: FloatArray,
    a: FloatArray,
    df: float,
    idx: NDArray[np.intp],
    refine: bool | str,
    window: WindowSpec,
    zero_pad: float,
) -> list[Peak]:
    """Peaks at bin indices ``idx`` (interior bins), refined as requested."""
    if refine is False or refine == "none":
        return [Peak(float(f[k]), float(a[k])) for k in idx]
    if refine is True or refine == "window":
        w, n = _kernel(window)
        fun = functools.partial(_refine_window, w=w, n=n, zero_pad=zero_pad)
    elif refine == "gaussian":
        fun = _refine_gaussian
    else:
        raise InputError(f"refine must be True, False, 'window' or 'gaussian', got {refine!r}")
    out = []
    for k in idx:
        d, amp = fun(float(a[k - 1]), float(a[k]), float(a[k + 1]))
        out.append(Peak(float(f[k] + d * df), float(amp)))
    return out


def _local_maxima(
    f: FloatArray,
    a: FloatArray,
    fmin: float | None,
    fmax: float | None,
    prominence: float | None,
) -> NDArray[np.intp]:
    """Interior bins that are local maxima of ``a`` with ``fmin <= f <= fmax``."""
    idx, _ = sps.find_peaks(a, prominence=prominence)
    keep = np.ones(idx.size, dtype=bool)
    if fmin is not None:
        keep &= f[idx] >= fmin
    if fmax is not None:
        keep &= f[idx] <= fmax
    return idx[keep]


def peaks(
    f: ArrayLike,
    a: ArrayLike,
    *,
    n: int | None = 10,
    fmin: float | None = None,
    fmax: float | None = None,
    prominence: float | None = None,
    refine: bool | Literal["window", "gaussian", "none"] = True,
    window: WindowSpec = "hann",
    zero_pad: float = 1.0,
    sort: Literal["amplitude", "frequency"] = "amplitude",
) -> list[Peak]:
    """Largest spectral peaks, with frequency refinement between bins.

    Candidates are the local maxima of ``a`` (:func:`scipy.signal.find_peaks`, so never the
    first or last bin) whose bin frequency lies in ``[fmin, fmax]``; the ``n`` largest (by bin
    amplitude) are refined and returned.

    Refinement (``refine=True`` or ``"window"``) fits the main lobe of the analysis ``window`` to
    the peak bin and its two neighbours: the line's frequency offset ``d`` (bins) solves the
    neighbours' ratio and the amplitude is divided by the window's kernel at ``d``. For the Hann
    window this is Grandke's exact interpolation [Gra83]; for every window it is exact for an
    isolated, noise-free sinusoid and removes the scalloping loss (Hann: up to 15 %).
    ``"gaussian"`` is window-agnostic quadratic interpolation of the log magnitude [SmS87]
    (Hann: frequency bias <= 0.016 bin, amplitude error <= 4 %). ``False`` returns bin values.

    Parameters
    ----------
    f, a : array_like
        Spectrum from :func:`amplitude_spectrum` (uniform grid, Hz; amplitudes).
    n : int or None, default 10
        Number of peaks to return (``None``: all).
    fmin, fmax : float, optional
        Frequency band searched, Hz.
    prominence : float, optional
        Minimum prominence in the unit of ``a`` (:func:`scipy.signal.find_peaks`); use it to
        ignore window sidelobes and noise (Hann sidelobes are <= -31.5 dB of their line).
    refine : bool or {"window", "gaussian", "none"}, default True
        See above.
    window : str, tuple or array_like, default "hann"
        The window the spectrum was computed with (only used by ``refine=True``).
    zero_pad : float, default 1.0
        ``nfft / N`` of the spectrum, if it was zero padded.
    sort : {"amplitude", "frequency"}, default "amplitude"
        Order of the result: descending amplitude, or ascending frequency.

    Returns
    -------
    list of Peak
        ``(frequency [Hz], amplitude)`` named tuples.

    References
    ----------
    [Gra83], [SmS87], [Har78].
    """
    f, a, df = _check_spectrum(f, a)
    zero_pad = _check_positive(zero_pad, "zero_pad")
    if n is not None and (int(n) != n or n < 1):
        raise ArgumentError("peaks", "n", f"must be a positive integer or None, got {n!r}")
    if sort not in ("amplitude", "frequency"):
        raise ArgumentError("peaks", "sort", f"must be 'amplitude' or 'frequency', got {sort!r}")
    idx = _local_maxima(f, a, fmin, fmax, prominence)
    idx = idx[np.argsort(a[idx], kind="stable")[::-1]]
    if n is not None:
        idx = idx[: int(n)]
    out = _refined(f, a, df, idx, refine, window, zero_pad)
    if sort == "amplitude":
        out.sort(key=lambda p: -p.amplitude)
    else:
        out.sort(key=lambda p: p.frequency)
    return out


def peak_near(
    f: ArrayLike,
    a: ArrayLike,
    f0: float,
    tol: float | None = None,
    *,
    rtol: float | None = None,
    rel_prominence: float = 0.01,
    prominence: float | None = None,
    select: Literal["largest", "nearest"] = "largest",
    refine: bool | Literal["window", "gaussian", "none"] = True,
    window: WindowSpec = "hann",
    zero_pad: float = 1.0,
) -> Peak | None:
    """The refined spectral peak within a tolerance of ``f0``, or None.

    Answers checks such as "is there a peak at 19.4 Hz +- 1 Hz" (``peak_near(f, a, 19.4, 1.0)``)
    or "is the tooth passing line within 1 % of 66.7 Hz" (``peak_near(f, a, 66.7, rtol=0.01)``).

    A candidate is a local maximum whose prominence is at least ``prominence`` (absolute) and
    at least ``rel_prominence`` times the largest amplitude of the spectrum above 0 Hz; its
    *refined* frequency must lie within the tolerance. A significance threshold is needed:
    every spectrum has local maxima everywhere (window sidelobes, noise), so without one the
    answer would never be None.

    Parameters
    ----------
    f, a : array_like
        Spectrum (uniform grid, Hz; amplitudes).
    f0 : float
        Expected frequency, Hz.
    tol : float, optional
        Absolute tolerance, Hz.
    rtol : float, optional
        Relative tolerance (``0.01`` = 1 %). Give ``tol`` or ``rtol`` (if both, the larger
        band is used).
    rel_prominence : float, default 0.01
        Minimum prominence as a fraction of ``max(a[f > 0])``; 0 disables it.
    prominence : float, optional
        Minimum absolute prominence in the unit of ``a``.
    select : {"largest", "nearest"}, default "largest"
        If several candidates qualify: the largest (robust against sidelobes and noise bumps
        beside a strong line) or the one nearest ``f0``.
    refine, window, zero_pad
        As in :func:`peaks`.

    Returns
    -------
    Peak or None
    """
    f, a, df = _check_spectrum(f, a)
    zero_pad = _check_positive(zero_pad, "zero_pad")
    f0 = float(f0)
    if not math.isfinite(f0):
        raise ArgumentError("peak_near", "f0", f"must be finite, got {f0!r}")
    if tol is None and rtol is None:
        raise InputError("give a tolerance: tol (Hz) or rtol (fraction of f0)")
    band = max(
        _check_positive(tol, "tol") if tol is not None else 0.0,
        _check_positive(rtol, "rtol") * abs(f0) if rtol is not None else 0.0,
    )
    if rel_prominence < 0:
        raise ArgumentError("peak_near", "rel_prominence", f"must be >= 0, got {rel_prominence!r}")
    if select not in ("largest", "nearest"):
        raise ArgumentError("peak_near", "select",
                            f"must be 'largest' or 'nearest', got {select!r}")
    pos = f > 0
    floor = rel_prominence * float(a[pos].max()) if np.any(pos) else 0.0
    need = max(floor, prominence or 0.0)
    # Search one bin wider than the band: refinement moves a line by up to half a bin.
    idx = _local_maxima(f, a, f0 - band - df, f0 + band + df, need if need > 0 else None)
    cands = [
        p
        for p in _refined(f, a, df, idx, refine, window, zero_pad)
        if abs(p.frequency - f0) <= band
    ]
    if not cands:
        return None
    if select == "largest":
        return max(cands, key=lambda p: p.amplitude)
    return min(cands, key=lambda p: abs(p.frequency - f0))


# --------------------------------------------------------------------------- expected lines


def tooth_passing_frequency(n_rpm: float, teeth: int) -> float:
    """Tooth passing frequency ``f_t = n Z / 60``, Hz ([JGH22] eq. 19).

    The paper prints 796 rpm * 5 / 60 = 63.3 Hz; the correct value is 66.33 Hz, and the
    measured peak (66.7 Hz) is +0.55 % from it (docs/model.md §2.3).

    Parameters
    ----------
    n_rpm : float
        Spindle speed magnitude, rpm (>= 0).
    teeth : int
        Number of cutting edges ``Z`` (>= 1).

    Returns
    -------
    float
        ``f_t`` in Hz.
    """
    n = float(n_rpm)
    if not math.isfinite(n) or n < 0:
        raise ArgumentError("tooth_passing_frequency", "n_rpm",
                            f"must be a finite speed magnitude >= 0, got {n_rpm!r}")
    if isinstance(teeth, bool) or int(teeth) != teeth or teeth < 1:
        raise ArgumentError("tooth_passing_frequency", "teeth",
                            f"must be a positive integer, got {teeth!r}")
    return n * int(teeth) / 60.0


def harmonics(f0: float, k: int) -> FloatArray:
    """The first ``k`` harmonics ``[f0, 2 f0, ..., k f0]`` of ``f0`` (Hz).

    Parameters
    ----------
    f0 : float
        Fundamental, Hz (> 0).
    k : int
        Number of harmonics (>= 1), the fundamental included.

    Returns
    -------
    ndarray, shape (k,)
    """
    f0 = _check_positive(f0, "f0")
    if isinstance(k, bool) or int(k) != k or k < 1:
        raise ArgumentError("harmonics", "k", f"must be a positive integer, got {k!r}")
    return f0 * np.arange(1, int(k) + 1, dtype=float)


def harmonic_phasors(x: ArrayLike, fs: float, freqs_hz: ArrayLike) -> NDArray[np.complex128]:
    """Complex amplitudes ``X_k`` of the lines at ``freqs_hz``: ``x(t) ~ sum Re(X_k e^{j w_k t})``.

    The Hann-windowed discrete-time Fourier transform evaluated at each frequency (not at
    the FFT bins), ``X = 2 sum w x e^{-j w t} / sum w``, after removing a linear trend (the
    steady following error of a ramp). Exact for a line at ``f`` up to the leakage of the
    other lines through the Hann window's side lobes (-31 dB, falling 18 dB/octave: negligible
    once the record holds many periods of the line spacing; Harris, *Proc. IEEE* 66 (1978)
    51-83). ``t = 0`` at the first sample.

    Parameters
    ----------
    x : array_like
        Samples at ``fs``.
    fs : float
        Sampling rate, Hz.
    freqs_hz : array_like
        Line frequencies, Hz (known, e.g. the tooth passing harmonics).

    Returns
    -------
    ndarray, complex
        One amplitude per frequency (``|X_k|`` is the line amplitude, in the unit of ``x``).
    """
    y = _as_signal(x)
    fs = _check_positive(fs, "fs")
    t = np.arange(len(y)) / fs
    y = y - np.polyval(np.polyfit(t, y, 1), t)
    w = np.hanning(len(y))
    f = np.atleast_1d(np.asarray(freqs_hz, float))
    E = np.exp(-2j * np.pi * f[:, None] * t[None, :])
    return 2.0 * (E @ (w * y)) / np.sum(w)


def alias_lines(
    f_t: float,
    dt: float,
    *,
    fmax: float | None = None,
    order: int = 4,
    return_origin: bool = False,
) -> FloatArray | tuple[FloatArray, NDArray[np.int_], NDArray[np.int_]]:
    """Spurious lines a point-sampled periodic tooth force writes below ``fmax``.

    A force periodic in ``T_t = 1/f_t`` has harmonics ``m f_t``; sampled at ``fs = 1/dt`` each
    harmonic appears at ``|m f_t - j fs|`` for every integer ``j`` [OS10, ch. 4]. With
    ``P = fs / f_t`` steps per tooth (796 rpm, 5 teeth, 0.1 ms: ``P = 150.75``) the harmonics
    ``m = ceil(P)`` and ``m = floor(P)`` fold to ``f_t (1 - frac(P))`` and ``f_t frac(P)``
    (16.6 Hz and 49.7 Hz for ``P = 150.75``), and the family continues at
    ``f_t (i + 1 - frac(P))``, ``f_t (i + frac(P))`` and, for ``j = 2, 3, ...``, at the same
    expressions in ``frac(j P)`` (docs/model.md §5.4). Aliases coinciding with a harmonic ``i f_t``
    (always, if ``P`` is an integer) are not returned: they are indistinguishable from
    physics and only alter its amplitude.

    How strong the lines are depends on the force: harmonic ``m ~ j P`` of a force with a jump
    at tooth entry (climb milling) is ~``1/(j P)`` of the fundamental, so fold ``j`` is ~``1/j``
    as strong as fold 1; an impulse-like force aliases at full strength. At exactly 796 rpm
    (``P = 150.754``) fold 4 has ``frac(4 P) = 0.015`` and puts lines 1.0 Hz beside every
    harmonic, which look like modulation sidebands; if ``frac(P) = p/q`` all lines fall on
    multiples of ``f_t / q`` (``P = 150.75``: ``f_t / 4``). Before calling a line physics,
    compare a run with a smaller ``dt`` or with an integer number of steps per tooth.

    Parameters
    ----------
    f_t : float
        Tooth passing frequency, Hz.
    dt : float
        Fixed simulation step (sampling interval of the force), s.
    fmax : float, optional
        Upper limit, Hz; default the Nyquist frequency ``1 / (2 dt)``.
    order : int, default 4
        Largest fold ``j`` (multiples of ``fs``) considered.
    return_origin : bool, default False
        Also return, per line, the harmonic number ``m`` and the fold ``j``.

    Returns
    -------
    freqs : ndarray
        Predicted spurious line frequencies in ``(0, fmax]``, ascending, Hz.
    m, j : ndarray of int
        Only with ``return_origin=True``: ``freqs = |m f_t - j / dt|``.
    """
    f_t = _check_positive(f_t, "f_t")
    fs = 1.0 / _check_positive(dt, "dt")
    fmax = fs / 2.0 if fmax is None else _check_positive(fmax, "fmax")
    if isinstance(order, bool) or int(order) != order or order < 1:
        raise ArgumentError("alias_lines", "order", f"must be a positive integer, got {order!r}")
    tol = 1e-9 * fs
    fr, ms, js = [], [], []
    for j in range(1, int(order) + 1):
        lo = math.floor((j * fs - fmax) / f_t)
        hi = math.ceil((j * fs + fmax) / f_t)
        m = np.arange(max(lo, 1), hi + 1)
        fa = np.abs(m * f_t - j * fs)
        near_harmonic = np.abs(fa - np.round(fa / f_t) * f_t) <= tol
        keep = (fa > tol) & (fa <= fmax + tol) & ~near_harmonic
        fr.append(fa[keep])
        ms.append(m[keep])
        js.append(np.full(int(keep.sum()), j))
    freqs = np.concatenate(fr)
    m_all = np.concatenate(ms)
    j_all = np.concatenate(js)
    order_idx = np.lexsort((j_all, freqs))
    freqs, m_all, j_all = freqs[order_idx], m_all[order_idx], j_all[order_idx]
    if return_origin:
        return freqs, m_all, j_all
    # different (m, j) can land on the same frequency: report each line once
    if freqs.size:
        first = np.concatenate(([True], np.diff(freqs) > tol))
        freqs = freqs[first]
    return freqs


# --------------------------------------------------------------------------- envelope


def _window_length(
    x: FloatArray, fs: float, periods: float, f_ref: float | None, window: int | None
) -> tuple[float, float | None]:
    """Window length in samples (float) and the reference frequency used (if any)."""
    if window is not None:
        if f_ref is not None:
            raise InputError("give either window (samples) or f_ref/periods, not both")
        if isinstance(window, bool) or int(window) != window or window < 2:
            raise InputError(f"window must be an integer number of samples >= 2, got {window!r}")
        return float(window), None
    periods = _check_positive(periods, "periods")
    if f_ref is None:
        fr, ar = amplitude_spectrum(x, fs)
        top = peaks(fr, ar, n=1)
        if not top:
            raise InputError("cannot estimate f_ref (no spectral peak); pass f_ref or window")
        f_ref = top[0].frequency
    f_ref = _check_positive(f_ref, "f_ref")
    if f_ref >= fs / 2:
        raise InputError(f"f_ref = {f_ref} Hz must be below the Nyquist frequency {fs / 2} Hz")
    length = periods * fs / f_ref
    if length < 2.0:
        raise InputError(
            f"the window of {periods} period(s) of {f_ref} Hz is {length:.2f} samples at "
            f"fs = {fs} Hz; it must span at least 2 samples"
        )
    return length, f_ref


def envelope_knots(
    x: ArrayLike,
    fs: float,
    *,
    periods: float = 1.0,
    f_ref: float | None = None,
    window: int | None = None,
    rectify: bool = False,
    interp: Literal["parabolic", "sine", "none"] = "parabolic",
) -> tuple[FloatArray, FloatArray]:
    """The local maxima the paper's envelope is splined through ([JGH22] Sect. 4, Fig. 7).

    The signal is cut into consecutive windows of ``periods`` periods of ``f_ref`` (or of
    ``window`` samples). In each window the largest *local* maximum of ``y = x`` (or
    ``y = |x|`` with ``rectify=True``) is a knot, so a window whose largest *sample* lies on a
    slope at its edge (the crest belongs to the neighbour) cannot add a false knot, and a window
    without a local maximum adds none. The knot is then refined
    between samples, because at 10 kHz a 1154 Hz mode has only 8.7 samples per period and the
    largest sample lies up to 6.5 % below the crest (a spurious modulation at the beat of the
    mode against the sampling):

    * ``"parabolic"``: vertex of the parabola through the three samples (<= 0.6 % at 1154 Hz,
      10 kHz; model-free).
    * ``"sine"``: exact for an offset plus a sinusoid at ``f_ref`` (needs ``f_ref``).
    * ``"none"``: the sample itself.

    The remaining error is periodic in the drift of the crest against the sampling grid and
    appears as weak spurious lines at ``|fs - k f_ref|`` (1154.2 Hz at 10 kHz: 387.8 Hz) and
    their combinations; they are a property of the sampled record, not of the process.

    Parameters
    ----------
    x : array_like, shape (N,)
        Signal (e.g. table acceleration, m/s²).
    fs : float
        Sampling rate, Hz.
    periods : float, default 1.0
        Window length in periods of ``f_ref`` (the paper's "configured number of vibration
        amplitudes").
    f_ref : float, optional
        Reference frequency, Hz (the carrier whose amplitude is tracked, e.g. a stiff mode).
        Default: the largest peak of the amplitude spectrum of ``x``; pass it explicitly for
        reproducible results.
    window : int, optional
        Window length in samples, instead of ``periods``/``f_ref``.
    rectify : bool, default False
        Pick maxima of ``|x|`` instead of ``x``. See :func:`envelope` for the difference. With
        ``rectify=True`` use ``periods >= 1.5`` when the signal has an additive low-frequency
        part: crests drift across the boundaries of one-period windows, so some windows hold
        only the lower crest of the two signs and the envelope mixes ``A + |b|`` and
        ``A - |b|``.
    interp : {"parabolic", "sine", "none"}, default "parabolic"
        Between-sample refinement of each maximum.

    Returns
    -------
    t_k : ndarray
        Knot times, s (``t = 0`` at sample 0), strictly increasing.
    v_k : ndarray
        Knot values, unit of ``x``.
    """
    x = _as_signal(x)
    fs = _check_positive(fs, "fs")
    length, f_used = _window_length(x, fs, periods, f_ref, window)
    if interp not in ("parabolic", "sine", "none"):
        raise ArgumentError("envelope_knots", "interp",
                            f"must be 'parabolic', 'sine' or 'none', got {interp!r}")
    if interp == "sine" and f_used is None:
        raise InputError("interp='sine' needs f_ref (the frequency of the fitted sinusoid)")
    y = np.abs(x) if rectify else x
    # strict local maxima (first sample of a plateau)
    i = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    if i.size == 0:
        raise ArgumentError("envelope_knots", "x",
                            "has no local maxima; cannot build a peak envelope")
    win = np.floor(i / length).astype(np.intp)
    # per window the largest local maximum: sort by (window, value), take the last per window
    o = np.lexsort((y[i], win))
    i, win = i[o], win[o]
    last = np.concatenate((win[1:] != win[:-1], [True]))
    i = i[last]
    if i.size < _MIN_KNOTS:
        raise InputError(
            f"only {i.size} envelope knot(s) in {x.size} samples with a window of "
            f"{length:.1f} samples; need >= {_MIN_KNOTS} (longer record or shorter window)"
        )
    y_l, y_0, y_r = y[i - 1], y[i], y[i + 1]
    if interp == "none":
        d = np.zeros(i.size)
        v = y_0.copy()
    elif interp == "parabolic":
        den = y_l - 2.0 * y_0 + y_r
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.where(den < 0, 0.5 * (y_l - y_r) / den, 0.0)
        d = np.clip(d, -0.5, 0.5)
        v = y_0 - 0.25 * (y_l - y_r) * d
    else:  # sine: y_n = c + P cos(w n) + Q sin(w n) around the maximum, w known
        w = 2.0 * math.pi * f_used / fs
        q = (y_r - y_l) / (2.0 * math.sin(w))
        p = (y_r + y_l - 2.0 * y_0) / (2.0 * (math.cos(w) - 1.0))
        c = y_0 - p
        amp = np.hypot(p, q)
        d = np.clip(np.arctan2(q, p) / w, -0.5, 0.5)
        v = c + amp
    return (i + d) / fs, v


def envelope(
    x: ArrayLike,
    fs: float,
    *,
    method: Literal["peaks", "hilbert"] = "peaks",
    periods: float = 1.0,
    f_ref: float | None = None,
    window: int | None = None,
    rectify: bool = False,
    interp: Literal["parabolic", "sine", "none"] = "parabolic",
) -> FloatArray:
    """Envelope of a vibration signal, evaluated at every sample.

    ``method="peaks"`` is the paper's envelope ([JGH22] Sect. 4, Fig. 7): a cubic spline
    (not-a-knot, :class:`scipy.interpolate.CubicSpline`) through the local maxima of
    :func:`envelope_knots`, held constant before the first and after the last knot.

    ``method="hilbert"`` is the magnitude of the analytic signal of ``x - mean(x)``
    (:func:`scipy.signal.hilbert`) [OS10 ch. 12; Ran11]. It needs no window, but it is the
    amplitude of a *narrowband* signal: apply it to a band around the carrier (see
    :func:`bandpass`). The FFT-based transform treats the record as periodic, so the first and
    last few carrier periods are distorted; a tapered spectrum (Hann) of the envelope
    suppresses that.

    Use both: docs/model.md §5.4 requires an envelope trend to be cross-checked by a second method,
    because peak picking is sensitive to ringing of stiff modes.

    Notes
    -----
    *Maxima of x or of |x|* (``rectify``). The default follows the paper literally: the local
    maxima of ``x``, i.e. the upper envelope. For a zero-mean amplitude-modulated carrier both
    choices give the same envelope (|x| uses both half-waves and is classical demodulation).
    They differ for a signal that also contains a *low-frequency component* ``b(t)``, which
    table acceleration does (the 19.4 Hz cascade resonance and the tooth passing force move
    the table directly): the upper envelope is ``A(t) + b(t)`` and shows ``b`` at its own
    frequency, while the envelope of ``|x|`` is ``A(t) + |b(t)|`` and moves ``b`` to twice its
    frequency and its even harmonics. The Hilbert envelope of the broadband signal is neither;
    after a band-pass around the carrier it is ``A(t)`` alone.

    Parameters
    ----------
    x : array_like, shape (N,)
        Signal, unit e.g. m/s².
    fs : float
        Sampling rate, Hz.
    method : {"peaks", "hilbert"}, default "peaks"
        Envelope method.
    periods, f_ref, window, rectify, interp
        Only for ``method="peaks"``; see :func:`envelope_knots`.

    Returns
    -------
    ndarray, shape (N,)
        Envelope in the unit of ``x``.
    """
    x = _as_signal(x)
    fs = _check_positive(fs, "fs")
    if method == "hilbert":
        return np.abs(sps.hilbert(x - x.mean()))
    if method != "peaks":
        raise ArgumentError("envelope", "method", f"must be 'peaks' or 'hilbert', got {method!r}")
    t_k, v_k = envelope_knots(
        x, fs, periods=periods, f_ref=f_ref, window=window, rectify=rectify, interp=interp
    )
    t = np.arange(x.size) / fs
    spline = interpolate.CubicSpline(t_k, v_k, bc_type="not-a-knot", extrapolate=False)
    return spline(np.clip(t, t_k[0], t_k[-1]))


# --------------------------------------------------------------------------- filtering


def bandpass(
    x: ArrayLike,
    fs: float,
    band: tuple[float | None, float | None],
    *,
    order: int = 4,
) -> FloatArray:
    """Zero-phase Butterworth band-, high- or low-pass (:func:`scipy.signal.sosfiltfilt`).

    Parameters
    ----------
    x : array_like, shape (N,)
        Signal.
    fs : float
        Sampling rate, Hz.
    band : (f_lo, f_hi)
        Pass band edges (-3 dB per pass, -6 dB after the forward-backward pass), Hz. ``f_lo =
        None`` gives a low-pass at ``f_hi``, ``f_hi = None`` a high-pass at ``f_lo``.
    order : int, default 4
        Butterworth order (the forward-backward pass doubles the attenuation).

    Returns
    -------
    ndarray, shape (N,)
    """
    x = _as_signal(x)
    fs = _check_positive(fs, "fs")
    try:
        lo, hi = band
    except (TypeError, ValueError):
        raise ArgumentError("bandpass", "band",
                            f"must be a pair (f_lo, f_hi), got {band!r}") from None
    nyq = fs / 2.0
    lo = None if lo is None else _check_positive(lo, "band[0]")
    hi = None if hi is None else _check_positive(hi, "band[1]")
    for v in (lo, hi):
        if v is not None and v >= nyq:
            raise ArgumentError("bandpass", "band",
                                f"edge {v} Hz must be below the Nyquist frequency {nyq} Hz")
    if lo is None and hi is None:
        return x.copy()
    if lo is not None and hi is not None:
        if lo >= hi:
            raise ArgumentError("bandpass", "band", f"must have f_lo < f_hi, got {band!r}")
        sos = sps.butter(order, [lo, hi], btype="bandpass", fs=fs, output="sos")
    elif lo is not None:
        sos = sps.butter(order, lo, btype="highpass", fs=fs, output="sos")
    else:
        sos = sps.butter(order, hi, btype="lowpass", fs=fs, output="sos")
    return sps.sosfiltfilt(sos, x)


# --------------------------------------------------------------------------- convenience


@dataclass(frozen=True)
class EnvelopeSpectrum:
    """What :func:`vibration_amplitude` computed.

    Attributes
    ----------
    t : ndarray
        Time, s (``t = 0`` at the first sample).
    signal : ndarray
        The (band-limited) signal the envelope was taken of.
    envelope : ndarray
        Its envelope (Fig. 7), same length.
    f, a : ndarray
        Amplitude spectrum of the envelope (Figs. 8 and 9), Hz and unit of the signal.
    method : str
        Envelope method used.
    window : str, tuple or ndarray
        Spectral window (for :func:`peaks`'s refinement).
    """

    t: FloatArray
    signal: FloatArray
    envelope: FloatArray
    f: FloatArray
    a: FloatArray
    method: str
    window: WindowSpec = "hann"

    def __repr__(self) -> str:
        df = self.f[1] - self.f[0] if len(self.f) > 1 else float("nan")
        return (f"EnvelopeSpectrum({len(self.t)} samples over {self.t[-1]:.4g} s, method "
                f"{self.method!r}, {len(self.f)} lines to {self.f[-1]:.4g} Hz, df {df:.3g} Hz)")

    def peaks(self, **kwargs) -> list[Peak]:
        """:func:`peaks` of the envelope spectrum (``window`` preset)."""
        kwargs.setdefault("window", self.window)
        return peaks(self.f, self.a, **kwargs)

    def peak_near(self, f0: float, tol: float | None = None, **kwargs) -> Peak | None:
        """:func:`peak_near` of the envelope spectrum (``window`` preset)."""
        kwargs.setdefault("window", self.window)
        return peak_near(self.f, self.a, f0, tol, **kwargs)


def vibration_amplitude(
    acc: ArrayLike,
    fs: float,
    *,
    band: tuple[float | None, float | None] | None = None,
    method: Literal["peaks", "hilbert"] = "peaks",
    periods: float = 1.0,
    f_ref: float | None = None,
    window: int | None = None,
    rectify: bool = False,
    interp: Literal["parabolic", "sine", "none"] = "parabolic",
    fmax: float | None = 500.0,
    spectrum_window: WindowSpec = "hann",
    detrend: Literal["mean", "linear"] | None = "mean",
    segment: tuple[float, float] | None = None,
) -> EnvelopeSpectrum:
    """Envelope analysis of what the accelerometer saw ([JGH22] Sect. 4, Figs. 7-9).

    Steps: optional band limit (:func:`bandpass`), envelope of the whole record
    (:func:`envelope`), optional cut to a time ``segment`` (the paper analyses section A,
    5.54 s), amplitude spectrum of the envelope up to ``fmax`` (:func:`amplitude_spectrum`).
    The envelope is taken before cutting so that the segment has no envelope edge effects.

    Parameters
    ----------
    acc : array_like, shape (N,)
        Table acceleration, m/s² (any vibration signal).
    fs : float
        Sampling rate, Hz (``1/dt``).
    band : (f_lo, f_hi), optional
        Pass band applied first, Hz (either edge may be None).
    method, periods, f_ref, window, rectify, interp
        Passed to :func:`envelope`.
    fmax : float or None, default 500.0
        Upper frequency of the envelope spectrum, Hz (the paper's Figs. 8-9 stop at 500 Hz).
    spectrum_window, detrend
        Passed to :func:`amplitude_spectrum` as ``window`` and ``detrend``.
    segment : (t0, t1), optional
        Time interval (s, from the first sample) whose envelope is analysed.

    Returns
    -------
    EnvelopeSpectrum
    """
    acc = _as_signal(acc, name="acc")
    fs = _check_positive(fs, "fs")
    sig = bandpass(acc, fs, band) if band is not None else acc
    env = envelope(
        sig,
        fs,
        method=method,
        periods=periods,
        f_ref=f_ref,
        window=window,
        rectify=rectify,
        interp=interp,
    )
    t = np.arange(acc.size) / fs
    if segment is not None:
        t0, t1 = (float(v) for v in segment)
        sel = (t >= t0) & (t <= t1)
        if sel.sum() < _MIN_SAMPLES:
            raise ArgumentError("vibration_amplitude", "segment",
                                f"{segment!r} s holds fewer than {_MIN_SAMPLES} samples")
        t, sig, env = t[sel], sig[sel], env[sel]
    f, a = amplitude_spectrum(env, fs, window=spectrum_window, detrend=detrend, fmax=fmax)
    return EnvelopeSpectrum(
        t=t, signal=sig, envelope=env, f=f, a=a, method=method, window=spectrum_window
    )


#: Sidebands of the carrier that the band of the Hilbert envelope passes, in multiples of the
#: modulation frequency (f_t): the lines Fig. 9 follows are f_t and 2 f_t (docs/model.md §5.4).
CARRIER_SIDEBANDS = 2
#: Lower bound of the search for the carrier of the peak envelope, Hz.
CARRIER_FMIN_HZ = 300.0


def carrier_band(f_c: float, f_mod: float, fs: float, sidebands: int = CARRIER_SIDEBANDS
                 ) -> tuple[float, float]:
    """Pass band of the Hilbert envelope around the carrier it demodulates, Hz.

    An amplitude modulation of the carrier ``f_c`` at ``k f_mod`` puts sidebands at
    ``f_c +- k f_mod`` (Oppenheim & Schafer, *Discrete-Time Signal Processing*, 3rd ed., 2010,
    sect. 12.2: the envelope of a narrowband signal is the magnitude of its analytic signal). To
    demodulate the lines up to ``sidebands * f_mod`` the band is
    ``f_c +- (sidebands + 1/2) f_mod``: when the carrier is itself a harmonic of ``f_mod`` (the
    table acceleration of a cut: 8 f_t or 7 f_t) the edges fall midway between two harmonics,
    where no line sits on the steep -3 dB edge of the filter. The lower edge is kept above
    ``f_mod / 2`` (no mean or slow motion in the band) and the upper one below ``0.45 fs``.

    Parameters
    ----------
    f_c : float
        Carrier, Hz (:func:`carrier_frequency`).
    f_mod : float
        Modulation frequency, Hz (the tooth passing frequency).
    fs : float
        Sampling rate, Hz.
    sidebands : int, default :data:`CARRIER_SIDEBANDS`
        Highest multiple of ``f_mod`` the envelope must show.
    """
    f_c, f_mod = _check_positive(f_c, "f_c"), _check_positive(f_mod, "f_mod")
    fs = _check_positive(fs, "fs")
    if isinstance(sidebands, bool) or int(sidebands) != sidebands or sidebands < 1:
        raise ArgumentError("carrier_band", "sidebands",
                            f"must be a positive integer, got {sidebands!r}")
    half = (sidebands + 0.5) * f_mod
    lo, hi = max(f_c - half, 0.5 * f_mod), min(f_c + half, 0.45 * fs)
    if not lo < f_c < hi:
        raise ArgumentError("carrier_band", "f_c", f"no band around the carrier {f_c:g} Hz: "
                            f"modulation {f_mod:g} Hz, sampling {fs:g} Hz")
    return float(lo), float(hi)


def carrier_frequency(acc: ArrayLike, fs: float, f_min: float = CARRIER_FMIN_HZ) -> float:
    """The dominant structural vibration: the largest spectral line above ``f_min`` Hz.

    Its period is the window of the paper's envelope ("local maxima within the configured
    number of vibration amplitudes", Sect. 4): shorter than a tooth period, so that the
    envelope keeps the tooth-passing modulation. 1000 Hz if there is no line.
    """
    f, a = amplitude_spectrum(acc, fs, fmax=min(0.45 * fs, 3000.0))
    pk = peaks(f, a, n=1, fmin=f_min)
    return float(pk[0].frequency) if pk else 1000.0
