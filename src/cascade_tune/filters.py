"""Current-setpoint filters: cascaded second-order sections, continuous and discrete.

One parameter definition (:class:`~cascade_tune.params.FilterSection`, TOML
``[axes.<name>.filters]``) feeds both models:

* the continuous model (:mod:`cascade_tune.linear`,
  :class:`~cascade_tune.evaluator.CascadeEvaluator`):
  each section ``H(s) = (b2 s^2 + b1 s + b0) / (s^2 + a1 s + a0)`` with (unit DC gain)
  ``a1 = 2 zeta_d w_d``, ``a0 = w_d^2``, ``b2 = w_d^2/w_n^2``, ``b1 = 2 zeta_n w_d^2/w_n``,
  ``b0 = w_d^2``; a low-pass has ``w_n = inf`` (``b2 = b1 = 0``). :func:`coefficients`,
  :func:`frequency_response`, :func:`state_space` (vectorised over candidates).
* the discrete drive (:mod:`cascade_tune.drive`): every section by the **bilinear (Tustin)
  transform with pre-warping** at its characteristic frequency (``f_num`` of a band-stop,
  ``f_den`` of a low-pass), ``s = K (z - 1)/(z + 1)``, ``K = w_0 / tan(w_0 T/2)``
  (Oppenheim & Schafer, *Discrete-Time Signal Processing*, 3rd ed., Sect. 7.2;
  ``scipy.signal.bilinear`` with ``fs = K/2``), run as a direct-form-II-transposed biquad
  (:func:`biquad_chain`), two states per section.

Why Tustin and not the exact ZOH: the filter acts on a sampled signal inside the controller
(no hold in front of it), and Tustin maps the ``j w`` axis onto the unit circle, so a notch
stays a notch - zero gain (``zeta_num = 0``) exactly at the pre-warped frequency, the same
depth ``zeta_num/zeta_den`` there and the same DC gain - while the ZOH equivalent's zeros are
not the images of the continuous zeros (notch depth and frequency shift) and it adds half a
sample of delay that the continuous model already accounts for once (the torque-set-point
hold, :func:`~cascade_tune.linear.equivalent_delays`). The price, frequency warping away from
``w_0``, is below 1 % in frequency up to 500 Hz at ``T = 0.1 ms``.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .params import CurrentSetpointFilters, FilterSection

__all__ = [
    "coefficients",
    "section_arrays",
    "frequency_response",
    "state_space",
    "discrete_coefficients",
    "biquad_chain",
    "steady_state",
    "COEF_PER_SECTION",
]

#: Discrete coefficients per section in the controller vector: ``b0 b1 b2 a1 a2``.
COEF_PER_SECTION = 5


def section_arrays(filters: CurrentSetpointFilters | None):
    """``(f_num, zeta_num, f_den, zeta_den)`` arrays of shape ``(n_sections,)``, Hz
    (``f_num = inf`` for a low-pass)."""
    secs = () if filters is None else filters.sections
    return (np.array([math.inf if s.f_num is None else s.f_num for s in secs], float),
            np.array([s.zeta_num for s in secs], float),
            np.array([s.f_den for s in secs], float),
            np.array([s.zeta_den for s in secs], float))


def coefficients(f_num, zeta_num, f_den, zeta_den):
    """Continuous section coefficients ``(b2, b1, b0, a1, a0)`` (module docstring), broadcast.

    Frequencies in Hz; ``f_num = inf``: low-pass.
    """
    f_num, zeta_num, f_den, zeta_den = np.broadcast_arrays(
        *(np.asarray(v, float) for v in (f_num, zeta_num, f_den, zeta_den)))
    wn, wd = 2 * np.pi * f_num, 2 * np.pi * f_den
    lowpass = np.isinf(wn)
    wn = np.where(lowpass, 1.0, wn)
    b2 = np.where(lowpass, 0.0, wd**2 / wn**2)
    b1 = np.where(lowpass, 0.0, 2 * zeta_num * wd**2 / wn)
    return b2, b1, wd**2, 2 * zeta_den * wd, wd**2


def frequency_response(f_num, zeta_num, f_den, zeta_den, omega) -> np.ndarray:
    """Product of the sections at ``s = j omega``: arrays ``(..., n_sections)`` -> ``(..., n)``.

    An empty last axis gives 1 (no filter).
    """
    return coefficient_response(coefficients(f_num, zeta_num, f_den, zeta_den), omega)


def coefficient_response(coef, omega) -> np.ndarray:
    """:func:`frequency_response` from the sections' :func:`coefficients` ``(b2, b1, b0, a1,
    a0)`` (for a caller that evaluates the same filters at many frequencies)."""
    b2, b1, b0, a1, a0 = (c[..., None] for c in coef)
    s = 1j * np.asarray(omega, float)
    H = (b2 * s**2 + b1 * s + b0) / (s**2 + a1 * s + a0)
    return np.prod(H, axis=-2)


def state_space(f_num, zeta_num, f_den, zeta_den):
    """Batched state space of the cascaded sections: ``A (m, 2n, 2n), B (m, 2n, 1),
    C (m, 1, 2n), D (m, 1, 1)`` for parameter arrays ``(m, n)``.

    Each section in controllable canonical form ``H = b2 + ((b1 - b2 a1) s + (b0 - b2 a0)) /
    (s^2 + a1 s + a0)``, the sections in series (section ``j`` driven by ``j - 1``).
    """
    b2, b1, b0, a1, a0 = (np.atleast_2d(c) for c in
                          coefficients(f_num, zeta_num, f_den, zeta_den))
    m, n = b2.shape
    A = np.zeros((m, 2 * n, 2 * n))
    B = np.zeros((m, 2 * n, 1))
    C = np.zeros((m, 1, 2 * n))
    D = np.ones((m, 1, 1))
    for j in range(n):
        i = 2 * j
        A[:, i, i + 1] = 1.0
        A[:, i + 1, i] = -a0[:, j]
        A[:, i + 1, i + 1] = -a1[:, j]
        # input of section j = output of the chain so far: C x + D u
        A[:, i + 1, :i] += C[:, 0, :i]
        B[:, i + 1, 0] = D[:, 0, 0]
        cj = np.stack([b0[:, j] - b2[:, j] * a0[:, j], b1[:, j] - b2[:, j] * a1[:, j]], -1)
        C = C * b2[:, j, None, None]
        C[:, 0, i:i + 2] = cj
        D = D * b2[:, j, None, None]
    return A, B, C, D


def discrete_coefficients(filters: CurrentSetpointFilters, T: float) -> np.ndarray:
    """Tustin coefficients with pre-warping (module docstring), ``(n_sections, 5)`` rows
    ``b0 b1 b2 a1 a2`` of ``(b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)``."""
    import scipy.signal  # here: the module's import (~1 s) is not paid by every command

    rows = []
    for sec in filters.sections:
        b2, b1, b0, a1, a0 = (float(c) for c in coefficients(*_one(sec)))
        f0 = sec.f_den if sec.f_num is None else sec.f_num
        w0 = 2 * math.pi * f0
        K = w0 / math.tan(w0 * T / 2)
        bz, az = scipy.signal.bilinear([b2, b1, b0], [1.0, a1, a0], fs=K / 2)
        bz = np.concatenate([np.zeros(3 - len(bz)), bz]) if len(bz) < 3 else bz
        rows.append([bz[0], bz[1], bz[2], az[1], az[2]])
    return np.array(rows, float).reshape(-1, COEF_PER_SECTION)


def _one(sec: FilterSection):
    return (math.inf if sec.f_num is None else sec.f_num, sec.zeta_num, sec.f_den,
            sec.zeta_den)


def steady_state(coef: np.ndarray, u: float) -> np.ndarray:
    """Biquad states ``(n_sections, 2)`` holding a constant input ``u`` (output ``u``, unit
    DC gain): ``s2 = (b2 - a2) u``, ``s1 = (b1 - a1) u + s2``."""
    out = np.zeros((len(coef), 2))
    for j, (_, b1, b2, a1, a2) in enumerate(coef):
        out[j, 1] = (b2 - a2) * u
        out[j, 0] = (b1 - a1) * u + out[j, 1]
    return out


@njit(cache=True)
def biquad_chain(u, cp, i_coef, cs, i_state, n):
    """Run ``u`` through ``n`` cascaded biquads (direct form II transposed); returns y.

    Coefficients ``b0 b1 b2 a1 a2`` of section ``j`` at ``cp[i_coef + 5 j:]``, its two states
    at ``cs[i_state + 2 j:]`` (updated in place).
    """
    x = u
    for j in range(n):
        c = i_coef + 5 * j
        s = i_state + 2 * j
        y = cp[c] * x + cs[s]
        cs[s] = cp[c + 1] * x - cp[c + 3] * y + cs[s + 1]
        cs[s + 1] = cp[c + 2] * x - cp[c + 4] * y
        x = y
    return x

