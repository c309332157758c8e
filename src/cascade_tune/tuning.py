"""Tuning of the cascade: magnitude optimum, symmetrical optimum, K_v rules, numeric targets.

Textbook rules (each function names its source):

* current loop - **magnitude optimum** (Betragsoptimum; Kessler 1955; Schröder, *Elektrische
  Antriebe - Regelung von Antriebssystemen*, 4th ed., Springer 2015, Sect. 3.1):
  :func:`magnitude_optimum`;
* speed loop - **symmetrical optimum** with parameter ``a`` (Kessler 1958; Schröder
  Sect. 3.2): :func:`symmetrical_optimum`;
* position loop - the **non-overshooting K_v** of a P controller around the closed speed
  loop's equivalent lag, ``K_v <= 1/(4 T_eq)`` (Groß, Hamann, Wiegärtner, *Elektrische
  Vorschubantriebe in der Automatisierungstechnik*, 2nd ed., Publicis 2006, ch. 6), and the
  **mechanical limit** ``K_v < 2 D omega_0`` of the lowest lightly damped mode (Weck &
  Brecher, *Werkzeugmaschinen 3: Mechatronische Systeme, Vorschubantriebe,
  Prozessdiagnose*, Springer 2006, ch. 4): :func:`kv_aperiodic`, :func:`kv_mechanical_limit`;
* numeric tuning to targets (phase margins, crossovers, compliance peak frequency and
  height, frequency and damping of the resonant closed-loop pole pair, Ms) with
  :mod:`scipy.optimize` on the exact-delay frequency responses (and Padé-delay poles) of
  :class:`~cascade_tune.evaluator.CascadeEvaluator`: :func:`tune`.

The resonance of the closed cascade (docs/model.md §2.5)
------------------------------------------------
The paper's 19.4 Hz "motor resonance" is no mechanical mode of the axis; in the model it is
the peak of the compliance ``F_L -> x_t`` of the closed cascade (the controller's resonance,
set by the speed PI and K_v). ``tune(axes, resonance_hz=19.4)`` puts it there: the current
loop by the magnitude optimum, each speed loop by the symmetrical optimum of its axis
(``K_p = J/(a T_sigma)``, ``T_i = a^2 T_sigma``) with the design time constant
``T_sigma`` (>= the physical small time constant) solved so that the compliance peak sits at
the target, and one common K_v for the interpolating axes (equal K_v is the condition for
contour accuracy of interpolated paths; Weck & Brecher) from the K_v rules.

That design makes a *well-damped* peak (a pole pair near 25 Hz with ``zeta ~ 0.49``). The
hypothesis "a lightly damped resonance at 19.4 Hz" is the request
``tune(axes, resonance_hz=19.4, damping=0.1, min_phase_margin_deg=..., ...)``: the speed PI
and K_v are then solved numerically so that the compliance peak is at 19.4 Hz *and* the
resonant pole pair (:func:`resonant_pair`: the least damped complex closed-cascade pair with
its natural frequency in ``f_range``) has ``zeta = 0.1``; ``pole_hz`` targets the pair's
natural frequency instead of (or besides) the peak. The margins of the result are reported by
:func:`assess` and checked against the stated floors (a lightly damped pair has small margins:
for a second-order loop ``PM ~ 100 zeta`` deg, Ogata, *Modern Control Engineering*, 5th ed.,
sect. 7-6).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from .errors import ArgumentError, RunError, check_choice, check_instance, check_number
from .evaluator import CascadeEvaluator
from .linear import LinearAxis, equivalent_delays, linear_model
from .margins import dominant_poles, margins_from_response, pole_damping, refined_peak
from .mechanics import axis_chain, modal_analysis
from .params import Axis, CascadeGains
from .plausible import plausible_range
from .units import kv_to_m_min_mm

__all__ = [
    "TuningError",
    "TuningInputError",
    "magnitude_optimum",
    "MAGNITUDE_OPTIMUM_OVERSHOOT",
    "MAGNITUDE_OPTIMUM_PHASE_MARGIN_DEG",
    "symmetrical_optimum",
    "symmetrical_optimum_phase_margin_deg",
    "kv_aperiodic",
    "kv_mechanical_limit",
    "current_loop_design",
    "speed_small_time_constant",
    "speed_loop_design",
    "mechanical_mode",
    "resonant_pair",
    "kv_study",
    "tune",
    "Assessment",
    "assess",
    "TARGETS",
]


class TuningError(RunError, ValueError):
    """A valid tuning request that no gain set meets (an unreachable target, an unstable
    result, margins below the floors): a run error, exit status 1 on the command line."""


class TuningInputError(ArgumentError):
    """The tuning request itself is invalid (an unknown or out-of-range target, a bad
    argument): an input error, exit status 2 on the command line, ``function: argument:
    reason`` as every :class:`~cascade_tune.errors.ArgumentError`."""


def _arg(function, argument, value, check=check_number, **bounds):
    """``check(function, argument, value, ...)`` (cascade_tune.errors) as a TuningInputError."""
    try:
        return check(function, argument, value, **bounds)
    except ArgumentError as e:
        raise TuningInputError(e.function, e.argument, e.reason) from None


def _checked(check, argument, value, **bounds):
    """An argument of :func:`tune` (:func:`_arg`)."""
    return _arg("tune", argument, value, check, **bounds)


def _check_target(k: str, v, f_range) -> None:
    """A target of :func:`tune`: known (:data:`TARGETS`), finite, in its range; a frequency
    inside the search band ``f_range``."""
    if k not in TARGETS:
        raise TuningInputError("tune", k, f"unknown target; targets: {sorted(TARGETS)}")
    bounds = {"damping": dict(gt=0, lt=1)}.get(k) or (
        dict(gt=0, lt=90) if k.endswith("_deg") else dict(ge=1) if k.endswith("_ms")
        else dict(gt=0) if TARGETS[k][0] == "log" else {})
    v = _checked(check_number, k, v, **bounds)
    if k in ("resonance_hz", "pole_hz") and not f_range[0] < v < f_range[1]:
        raise TuningInputError("tune", k, f"{v:g} Hz is outside the search band f_range = "
                               f"{f_range} Hz")


# --------------------------------------------------------------------------------------------
# textbook rules


def magnitude_optimum(K_s: float, T_1: float, T_sigma: float) -> tuple[float, float]:
    """PI gains by the magnitude optimum for ``K_s / ((1 + s T_1)(1 + s T_sigma))``.

    Kessler (1955); Schröder, *Regelung von Antriebssystemen*, Sect. 3.1: the PI zero
    cancels the large time constant, ``T_i = T_1``, and ``K_p = T_1 / (2 K_s T_sigma)``. The
    open loop is ``1 / (2 T_sigma s (1 + s T_sigma))``, the closed loop
    ``1 / (1 + 2 T_sigma s + 2 T_sigma^2 s^2)`` (``zeta = 1/sqrt 2``): overshoot
    ``exp(-pi) = 4.3 %``, phase margin 65.5 deg at the exact crossover ``0.455/T_sigma``
    (63.4 deg with the textbook approximation ``omega_c = 1/(2 T_sigma)``), equivalent time
    constant ``2 T_sigma``.

    Returns
    -------
    (K_p, T_i)
        For the controller ``K_p (1 + 1/(T_i s))``.
    """
    _positive("magnitude_optimum", K_s=K_s, T_1=T_1, T_sigma=T_sigma)
    return T_1 / (2.0 * K_s * T_sigma), T_1


#: Step overshoot of the magnitude optimum, ``exp(-pi)`` (zeta = 1/sqrt 2).
MAGNITUDE_OPTIMUM_OVERSHOOT = math.exp(-math.pi)
#: Phase margin of the magnitude optimum, ``90 deg - atan(x)`` at the exact crossover
#: ``omega_c T_sigma = x = sqrt((sqrt 2 - 1)/2) = 0.455``: 65.5 deg (63.4 deg with the usual
#: approximation ``omega_c ~ 1/(2 T_sigma)``).
MAGNITUDE_OPTIMUM_PHASE_MARGIN_DEG = 90.0 - math.degrees(
    math.atan(math.sqrt((math.sqrt(2.0) - 1.0) / 2.0)))


def symmetrical_optimum(K_I: float, T_sigma: float, a: float = 2.0) -> tuple[float, float]:
    """PI gains by the symmetrical optimum for the plant ``K_I / (s (1 + s T_sigma))``.

    Kessler (1958); Schröder, *Regelung von Antriebssystemen*, Sect. 3.2: ``T_i = a^2
    T_sigma``, ``K_p = 1 / (a K_I T_sigma)``; the crossover ``omega_c = 1/(a T_sigma)`` lies
    at the geometric mean of the PI corner ``1/T_i`` and ``1/T_sigma``, where the phase is
    at its maximum, the phase margin ``asin((a^2 - 1)/(a^2 + 1))``
    (:func:`symmetrical_optimum_phase_margin_deg`; 36.9 deg for the classic ``a = 2``).

    For the speed loop of a drive ``K_I = 1/J`` (torque set point to speed) and ``T_sigma``
    the sum of the small time constants (:func:`speed_small_time_constant`).
    """
    _positive("symmetrical_optimum", K_I=K_I, T_sigma=T_sigma)
    _arg("symmetrical_optimum", "a", a, gt=1)
    return 1.0 / (a * K_I * T_sigma), a * a * T_sigma


def symmetrical_optimum_phase_margin_deg(a: float) -> float:
    """Phase margin of the symmetrical optimum, ``asin((a^2 - 1)/(a^2 + 1))`` in degrees."""
    return math.degrees(math.asin((a * a - 1.0) / (a * a + 1.0)))


def kv_aperiodic(T_eq: float) -> float:
    """Largest non-overshooting K_v of a P position loop around ``1/(s (1 + s T_eq))``.

    Characteristic polynomial ``T_eq s^2 + s + K_v``: critically damped (double pole at
    ``-1/(2 T_eq)``) for ``K_v = 1/(4 T_eq)``, aperiodic below (Groß, Hamann, Wiegärtner,
    *Elektrische Vorschubantriebe*, ch. 6; Weck & Brecher, *Werkzeugmaschinen 3*, ch. 4).
    ``T_eq`` is the equivalent time constant of the closed speed loop.
    """
    _positive("kv_aperiodic", T_eq=T_eq)
    return 1.0 / (4.0 * T_eq)


def kv_mechanical_limit(D: float, omega_0: float) -> float:
    """Stability limit ``K_v = 2 D omega_0`` of a P position loop around a lightly damped mode.

    For ``K_v/s * omega_0^2 / (s^2 + 2 D omega_0 s + omega_0^2)`` the characteristic
    polynomial ``s^3 + 2 D omega_0 s^2 + omega_0^2 s + K_v omega_0^2`` is Hurwitz iff
    ``K_v < 2 D omega_0`` (Routh); at the limit a pole pair sits at ``+-j omega_0``
    (Weck & Brecher, *Werkzeugmaschinen 3*, ch. 4; Groß et al., ch. 6).
    """
    _positive("kv_mechanical_limit", omega_0=omega_0)
    _arg("kv_mechanical_limit", "D", D, ge=0)
    return 2.0 * D * omega_0


def _positive(function: str, **values):
    for k, v in values.items():
        _arg(function, k, v, gt=0)


# --------------------------------------------------------------------------------------------
# the axis rules


def current_loop_design(axis: Axis) -> tuple[float, float]:
    """Current PI by the magnitude optimum on the dq RL plant: ``(K_p,i, T_i,i)``.

    Plant ``(1/R_s) / (1 + s L_q/R_s)`` (decoupled by the feed-forward), small time constant
    the equivalent voltage delay ``T_u = delay_samples T_current + T_current/2``
    (:func:`~cascade_tune.linear.equivalent_delays`): ``T_i,i = L_q/R_s``,
    ``K_p,i = L_q / (2 T_u)`` (:func:`magnitude_optimum`). ``L_q`` (the torque-forming axis)
    for both axes, one gain pair as in the drive.
    """
    m = axis.motor
    T_u = equivalent_delays(axis.control).voltage
    return magnitude_optimum(1.0 / m.R_s, m.L_q / m.R_s, T_u)


def speed_small_time_constant(axis: Axis) -> float:
    """Sum of the small time constants of the speed loop, s.

    The closed current loop (magnitude optimum) ``~ 1/(1 + 2 T_u s)``, the zero-order hold of
    the torque set point ``T_M`` (:func:`~cascade_tune.linear.equivalent_delays`) and the
    speed filter ``T_speed_filter``
    (Schröder Sect. 3.2, sum of small time constants):
    ``T_sigma = 2 T_u + T_M + T_speed_filter``.
    """
    c = axis.control
    d = equivalent_delays(c)
    return 2.0 * d.voltage + d.torque + c.T_speed_filter


def speed_loop_design(axis: Axis, a: float = 2.0,
                      T_sigma: float | None = None) -> tuple[float, float]:
    """Speed PI by the symmetrical optimum for the rigid axis ``1/(J_total s)``: ``(K_p, T_i)``.

    ``T_sigma`` defaults to :func:`speed_small_time_constant`; a larger design value lowers
    the crossover (``1/(a T_sigma)``) below the mechanical modes.
    """
    Ts = speed_small_time_constant(axis) if T_sigma is None else T_sigma
    return symmetrical_optimum(1.0 / axis.J_total, Ts, a)


def resonant_pair(poles, f_range=(1.0, 150.0)) -> tuple[float, float]:
    """The resonant closed-loop pole pair: ``(f_n Hz, zeta)``, ``(nan, nan)`` if there is none.

    The least damped complex pole pair (``Im p > 0``) whose natural frequency
    ``f_n = |p| / (2 pi)`` lies in ``f_range`` (the band of the compliance peak; the
    mechanical modes lie above it); ``zeta = -Re p / |p|`` (Ogata, *Modern Control
    Engineering*, sect. 5-3). It is the pair that makes the compliance peak of the cascade.

    Parameters
    ----------
    poles : array_like or system with ``.poles()``
        Closed-cascade poles (e.g. ``LinearAxis.cascade``).
    f_range : (float, float)
        Band of natural frequencies, Hz.
    """
    p, f, z = pole_damping(poles)
    sel = (p.imag > 0) & (f >= f_range[0]) & (f <= f_range[1])
    if not sel.any():
        return math.nan, math.nan
    i = np.nonzero(sel)[0][np.argmin(z[sel])]
    return float(f[i]), float(z[i])


def mechanical_mode(closed_speed_loop, zeta_max: float = 0.3) -> tuple[float, float]:
    """Lowest lightly damped pole pair of the closed speed loop: ``(omega_0 rad/s, D)``.

    The elastic mode of the chain as the speed-controlled motor sees it (between the
    motor-clamped and the free-free frequency, depending on the speed loop); the input of
    :func:`kv_mechanical_limit`. ``(inf, 1)`` for the rigid axis (no such pole).

    Parameters
    ----------
    closed_speed_loop : LinearAxis, LTI system or array of poles
        A :class:`LinearAxis` (its ``speed_closed``), the closed speed loop, or its poles
        (e.g. ``CascadeEvaluator.poles(0, kp, ti)``: the cascade with ``K_v = 0``).
    zeta_max : float
        Damping ratio below which a pole pair counts as lightly damped.
    """
    if isinstance(closed_speed_loop, LinearAxis):
        closed_speed_loop = closed_speed_loop.speed_closed
    p, f, z = pole_damping(closed_speed_loop)
    sel = (p.imag > 0) & (z < zeta_max)
    if not sel.any():
        return math.inf, 1.0
    i = np.nonzero(sel)[0][np.argmin(f[sel])]
    return float(2 * math.pi * f[i]), float(z[i])


# --------------------------------------------------------------------------------------------
# assessment


@dataclass(frozen=True)
class Assessment:
    """Figures of merit of one axis with a gain set (:func:`assess`).

    Attributes
    ----------
    gains : CascadeGains
    margins : dict
        ``current``, ``speed``, ``position`` -> :class:`~cascade_tune.margins.Margins`.
    resonance_hz, compliance_peak : float
        Peak of the compliance ``F_L -> x_t`` (Hz, m/N) in ``f_range``.
    stability : dict
        Per loop, from the closed-loop poles.
    reasons : list of str
        Why the set is not acceptable (empty when ``stable``).
    dominant : list
        Dominant closed-cascade poles ``(pole, f_n Hz, zeta)``.
    """

    gains: CascadeGains
    margins: dict
    resonance_hz: float
    compliance_peak: float
    stability: dict
    reasons: list
    dominant: list
    mechanical_mode_hz: float
    mechanical_mode_damping: float
    resonant_pair_hz: float = math.nan
    resonant_pair_damping: float = math.nan
    #: :meth:`cascade_tune.robust.WorstCase.as_dict` over the axis' uncertainty set
    #: (``assess(..., robust=...)``), else None.
    worst_case: dict | None = None

    @property
    def stable(self) -> bool:
        return all(self.stability.values())

    def as_dict(self) -> dict:
        g = self.gains
        return {
            "gains": {"kv": g.kv, "kv_m_min_mm": g.kv_m_min_mm, "kp": g.kp, "ti": g.ti,
                      "kp_i": g.kp_i, "ti_i": g.ti_i},
            "margins": {k: _finite_dict(m.as_dict()) for k, m in self.margins.items()},
            "resonance_hz": self.resonance_hz,
            "compliance_peak_m_per_N": self.compliance_peak,
            "stable": self.stable,
            "stability": dict(self.stability),
            "reasons": list(self.reasons),
            "dominant_poles": [{"f_hz": f, "zeta": z} for _, f, z in self.dominant],
            "mechanical_mode": {"f_hz": self.mechanical_mode_hz,
                                "zeta": self.mechanical_mode_damping},
            "resonant_pair": _finite_dict({"f_hz": self.resonant_pair_hz,
                                           "zeta": self.resonant_pair_damping}),
            "worst_case": self.worst_case,
        }


def _finite_dict(d: dict) -> dict:
    """inf/nan -> None for JSON."""
    return {k: (v if isinstance(v, float) and math.isfinite(v) else None) for k, v in d.items()}


def assess(axis: Axis, gains: CascadeGains | None = None, *, f_range=(1.0, 150.0),
           min_phase_margin_deg: float = 20.0, min_gain_margin: float = 1.5,
           lin: LinearAxis | None = None, robust=False) -> Assessment:
    """Stability (closed-loop poles), margins (exact delays), resonance of one gain set.

    A gain set is flagged (``reasons``) when a loop is unstable or a margin is below
    ``min_phase_margin_deg`` / ``min_gain_margin``. ``robust``: ``True`` (the axis'
    uncertainty set) or a mapping of factor ranges adds the worst-case margins over the set
    (:func:`cascade_tune.robust.worst_case_margins`, the same call as the check of
    ``optimize``) as :attr:`Assessment.worst_case`; a member that is unstable or below a
    floor is a reason too.
    """
    min_phase_margin_deg = check_number("assess", "min_phase_margin_deg", min_phase_margin_deg,
                                        ge=0, lt=90, unit="deg")
    min_gain_margin = check_number("assess", "min_gain_margin", min_gain_margin, ge=0)
    gains = axis.gains if gains is None else gains
    lin = linear_model(axis, gains) if lin is None else lin
    stab = lin.stability()
    mg = lin.margins()
    res = lin.resonance(f_range)
    reasons = [f"{k} loop unstable (closed-loop pole in the right half plane)"
               for k, ok in stab.items() if not ok]
    for k, m in mg.items():
        if stab.get(k, True) and m.phase_margin_deg < min_phase_margin_deg:
            reasons.append(f"{k} loop phase margin {m.phase_margin_deg:.1f} deg "
                           f"< {min_phase_margin_deg} deg")
        if stab.get(k, True) and m.gain_margin < min_gain_margin:
            reasons.append(f"{k} loop gain margin {m.gain_margin:.2f} < {min_gain_margin}")
    wc = None
    if robust is not False and robust is not None:
        from .robust import uncertainty_of, worst_case_margins

        ranges = uncertainty_of(axis, robust)
        if ranges:
            w = worst_case_margins(axis, gains, axis.filters, ranges)
            wc = w.as_dict()
            if not w.stable:
                reasons.append("a member of the uncertainty set is unstable")
            for k, d in w.worst.items():
                pm, who = d["phase_margin_deg"]
                if pm < min_phase_margin_deg:
                    reasons.append(f"{k} loop worst-case phase margin {pm:.1f} deg "
                                   f"< {min_phase_margin_deg} deg ({who})")
                gm_db, who = d["gain_margin_db"]
                if 10 ** (gm_db / 20) < min_gain_margin:
                    reasons.append(f"{k} loop worst-case gain margin {10 ** (gm_db / 20):.2f} "
                                   f"< {min_gain_margin} ({who})")
    w0, D = mechanical_mode(lin)
    f_pair, z_pair = resonant_pair(lin.cascade, f_range)
    return Assessment(gains=gains, margins=mg, resonance_hz=res.frequency_hz,
                      compliance_peak=res.peak, stability=stab, reasons=reasons,
                      dominant=dominant_poles(lin.cascade, 3) if stab["position"] else [],
                      mechanical_mode_hz=w0 / (2 * math.pi), mechanical_mode_damping=D,
                      resonant_pair_hz=f_pair, resonant_pair_damping=z_pair, worst_case=wc)


# --------------------------------------------------------------------------------------------
# tune


#: Numeric targets of :func:`tune` -> (kind, description). ``log``: relative error in log;
#: ``deg``: absolute error in degrees.
TARGETS = {
    "resonance_hz": ("log", "frequency of the compliance peak F_L -> x_t, Hz"),
    "compliance_peak": ("log", "height of the compliance peak, m/N"),
    "damping": ("log", "damping ratio zeta of the resonant closed-loop pole pair"),
    "pole_hz": ("log", "natural frequency of the resonant closed-loop pole pair, Hz"),
    "speed_phase_margin_deg": ("deg", "phase margin of the speed loop"),
    "speed_crossover_hz": ("log", "gain crossover of the speed loop, Hz"),
    "speed_ms": ("log", "peak sensitivity of the speed loop"),
    "position_phase_margin_deg": ("deg", "phase margin of the position loop"),
    "position_crossover_hz": ("log", "gain crossover of the position loop, Hz"),
    "position_ms": ("log", "peak sensitivity of the position loop"),
}


class _Axis:
    """Per-axis tuning state: evaluator with the current loop fixed."""

    def __init__(self, axis: Axis, kp_i: float, ti_i: float, f_range):
        self.axis = axis
        self.kp_i, self.ti_i = kp_i, ti_i
        base = CascadeGains(kv=1.0, kp=1.0, ti=1.0, kp_i=kp_i, ti_i=ti_i)
        self.ev = CascadeEvaluator(axis, base)
        self.f_range = f_range
        self.T_sigma_phys = speed_small_time_constant(axis)
        f = modal_analysis(axis_chain(axis)).frequencies_hz
        f = f[f > 0]
        self.omega_elastic = 2 * math.pi * float(f[0]) if len(f) else math.inf

    def peak(self, kv, kp, ti) -> tuple[float, float]:
        """Compliance peak (Hz, m/N) in f_range on the evaluator's grid, refined on the exact
        response (:func:`~cascade_tune.margins.refined_peak`)."""
        ev = self.ev
        r = refined_peak(lambda w: ev.responses(kv, kp, ti, omega=w,
                                                which=("compliance",))["compliance"],
                         self.f_range, ev.omega,
                         mag=np.abs(ev.responses(kv, kp, ti, which=("compliance",))["compliance"]))
        return r.frequency_hz, r.peak

    def speed_crossover(self, kp, ti) -> float:
        """First gain crossover of the speed open loop, rad/s (exact delays)."""
        m = margins_from_response(self.ev.omega, self.ev.responses(1.0, kp, ti)["speed_open"])
        return 2 * math.pi * m.crossover_hz

    def figures(self, kv, kp, ti) -> dict[str, float]:
        R = self.ev.responses(kv, kp, ti)
        out = {}
        for loop in ("speed", "position"):
            m = margins_from_response(self.ev.omega, R[f"{loop}_open"])
            out[f"{loop}_phase_margin_deg"] = m.phase_margin_deg
            out[f"{loop}_gain_margin"] = m.gain_margin
            out[f"{loop}_crossover_hz"] = m.crossover_hz
            out[f"{loop}_ms"] = m.ms
        out["resonance_hz"], out["compliance_peak"] = self.peak(kv, kp, ti)
        p = self.ev.poles(kv, kp, ti)
        out["max_real_pole"] = float(p.real.max())
        out["pole_hz"], out["damping"] = resonant_pair(p, self.f_range)
        return out


def _current(axis: Axis, current) -> tuple[float, float]:
    if current == "magnitude_optimum":
        return current_loop_design(axis)
    if isinstance(current, CascadeGains):
        return current.kp_i, current.ti_i
    try:
        kp_i, ti_i = (float(v) for v in current)
    except (TypeError, ValueError):
        raise TuningInputError("tune", "current", "must be 'magnitude_optimum', CascadeGains or "
                               f"(kp_i, ti_i), got {current!r}") from None
    _checked(check_number, "current", kp_i, gt=0, unit="V/A")
    _checked(check_number, "current", ti_i, gt=0, unit="s")
    return kp_i, ti_i


def tune(axis: Axis | Mapping[str, Axis], *, a: float = 2.0, kv: float | str = "aperiodic",
         kv_mechanical_factor: float = 0.5, current="magnitude_optimum",
         f_range=(1.0, 150.0), rtol: float = 1e-3, min_phase_margin_deg: float = 20.0,
         min_gain_margin: float = 1.5, **targets):
    """Tune the cascade of one axis, or of several interpolating axes with a common K_v.

    Parameters
    ----------
    axis : Axis or mapping name -> Axis
        For a mapping (e.g. ``machine.axes``) all axes get the same K_v (contour accuracy of
        interpolated paths requires equal K_v, Weck & Brecher, *Werkzeugmaschinen 3*) and
        their own speed PI; a dict name -> :class:`CascadeGains` is returned.
    a : float
        Parameter of the symmetrical optimum (speed loop), ``a > 1``; 2 is Kessler's classic.
    kv : float or "aperiodic"
        A fixed K_v (1/s), or ``"aperiodic"``: ``min(1/(4 T_eq), f 2 D omega_0)`` with
        ``T_eq = 1/omega_c`` the equivalent lag of the closed speed loop (``omega_c`` its
        exact gain crossover; :func:`kv_aperiodic`) and ``f = kv_mechanical_factor`` times
        the mechanical limit of the lowest lightly damped mode (:func:`kv_mechanical_limit`,
        :func:`mechanical_mode`), minimised over the axes.
    kv_mechanical_factor : float
        Safety factor on the mechanical K_v limit (0.5: half the stability limit; assumed).
    current : "magnitude_optimum", CascadeGains or (kp_i, ti_i)
        Current PI (default :func:`current_loop_design`).
    f_range : (float, float)
        Band (Hz) in which the compliance peak is searched.
    rtol : float
        Tolerance on the targets (relative; ``*_deg`` targets: ``100 rtol`` degrees).
    min_phase_margin_deg, min_gain_margin : float
        The result must keep these margins in the speed and position loops (exact delays),
        else :class:`TuningError` (set 0 and 0 to accept any stable result).
    **targets
        Any of :data:`TARGETS`. Only ``resonance_hz``: the rule-based design - symmetrical
        optimum with the design time constant ``T_sigma`` solved (Brent) so that the
        compliance peak is at the target, K_v by the rule (fixed point over the axes).
        Other targets: least squares (``scipy.optimize.least_squares``) over ``log K_p``,
        ``log T_i`` per axis (and ``log K_v`` unless fixed), started from the rule design
        at ``resonance_hz`` (or ``pole_hz``; without either: the speed crossover a decade
        below the lowest elastic mode). ``damping`` and ``pole_hz`` refer to the resonant
        closed-loop pole pair (:func:`resonant_pair`, natural frequency in ``f_range``),
        e.g. ``resonance_hz=19.4, damping=0.1`` for a lightly damped resonance at 19.4 Hz.

    Returns
    -------
    CascadeGains, or dict of them for a mapping.

    Raises
    ------
    TuningInputError
        An invalid request: an unknown or out-of-range target or argument (exit status 2).
    TuningError
        A target that no gain set reaches within ``rtol`` (the message gives what was
        reached), an unstable result, or margins below the floors (exit status 1).

    Examples
    --------
    The shipped gains of ``dnm500.toml``::

        tune(load_machine("dnm500").axes, resonance_hz=19.4)

    The hypothesis of a lightly damped 19.4 Hz resonance (its margins by :func:`assess`)::

        tune(load_machine("dnm500").axes, resonance_hz=19.4, damping=0.1,
             min_phase_margin_deg=10.0)
    """
    single = isinstance(axis, Axis)
    _checked(check_instance, "axis", axis, types=(Axis, Mapping),
             what="an Axis or a mapping name -> Axis")
    axes = {axis.name: axis} if single else dict(axis)
    if not axes or not all(isinstance(v, Axis) for v in axes.values()):
        raise TuningInputError("tune", "axis", "must be an Axis or a non-empty mapping of Axis "
                               "objects")
    a = _checked(check_number, "a", a, gt=1, lt=100)  # symmetrical optimum: a = 2 .. 4 in practice
    if isinstance(kv, str):
        _checked(check_choice, "kv", kv, choices=("aperiodic",))
    else:
        kv = _checked(check_number, "kv", kv, gt=0, le=plausible_range("1/s")[1], unit="1/s")
    kv_mechanical_factor = _checked(check_number, "kv_mechanical_factor", kv_mechanical_factor,
                                    gt=0, le=1)
    if isinstance(f_range, (str, bytes)) or np.ndim(f_range) != 1 or len(f_range) != 2:
        raise TuningInputError("tune", "f_range", f"must be (low, high) in Hz, got {f_range!r}")
    lo = _checked(check_number, "f_range", f_range[0], gt=0, unit="Hz")
    f_range = (lo, _checked(check_number, "f_range", f_range[1], gt=lo, unit="Hz"))
    rtol = _checked(check_number, "rtol", rtol, gt=0, lt=1)
    min_phase_margin_deg = _checked(check_number, "min_phase_margin_deg", min_phase_margin_deg,
                                    ge=0, lt=90, unit="deg")
    min_gain_margin = _checked(check_number, "min_gain_margin", min_gain_margin, ge=0)
    for k, v in targets.items():
        _check_target(k, v, f_range)
    st = {n: _Axis(ax, *_current(ax, current), f_range) for n, ax in axes.items()}
    numeric = bool(set(targets) - {"resonance_hz"})
    # start of the numeric design: the rule design at the requested frequency, if any
    f_start = targets.get("resonance_hz", targets.get("pole_hz"))
    # start clear of the mechanics: speed crossover a decade below the lowest elastic mode
    T_clear = {n: max(s.T_sigma_phys, 10.0 / (a * s.omega_elastic)) for n, s in st.items()}
    T_start = T_clear if numeric and f_start is None else None
    try:
        design = _rule_design(st, a, kv, kv_mechanical_factor, f_start, T_start)
    except TuningError:
        if "resonance_hz" in targets:
            raise
        # pole_hz was only the start of the numeric design: start clear of the mechanics
        design = _rule_design(st, a, kv, kv_mechanical_factor, None, T_clear)
    if numeric:
        design = _numeric_design(st, design, kv, targets, rtol)
    gains = {n: CascadeGains(kv=design["kv"], kp=design["speed"][n][0],
                             ti=design["speed"][n][1], kp_i=s.kp_i, ti_i=s.ti_i)
             for n, s in st.items()}
    _verify(st, gains, targets, rtol, min_phase_margin_deg, min_gain_margin)
    return gains[next(iter(gains))] if single else gains


def _rule_design(st: dict[str, _Axis], a, kv, kv_factor, resonance_hz,
                 T_start: dict | None = None) -> dict:
    """SO per axis (T_sigma solved for the resonance target) and the K_v rule (fixed point)."""

    def so(s: _Axis, T) -> tuple[float, float]:
        return symmetrical_optimum(1.0 / s.axis.J_total, T, a)

    def T_for(s: _Axis, kv_val, strict: bool) -> float:
        """Design T_sigma putting the compliance peak at the target for this K_v."""
        if resonance_hz is None:
            return s.T_sigma_phys

        def g(log_T):
            return math.log(s.peak(kv_val, *so(s, math.exp(log_T)))[0] / resonance_hz)

        lo, hi = math.log(s.T_sigma_phys), 0.0
        if g(lo) < 0:
            if not strict:
                return s.T_sigma_phys
            f_max = s.peak(kv_val, *so(s, s.T_sigma_phys))[0]
            raise TuningError(
                f"axis {s.axis.name}: resonance_hz={resonance_hz} not reachable - even the "
                f"fastest symmetrical optimum (T_sigma = {s.T_sigma_phys:.3g} s, the physical "
                f"small time constant) puts the compliance peak at {f_max:.4g} Hz "
                f"(K_v = {kv_val:.4g} 1/s)")
        if g(hi) > 0:
            raise TuningError(f"axis {s.axis.name}: resonance_hz={resonance_hz} not reachable "
                              "with T_sigma <= 1 s (target too low for f_range?)")
        return math.exp(scipy.optimize.brentq(g, lo, hi, xtol=1e-13, rtol=1e-13))

    def kv_rule(s: _Axis, T) -> float:
        kp, ti = so(s, T)
        wc = s.speed_crossover(kp, ti)
        if not math.isfinite(wc):  # crossover off the analysis grid: inadmissible here
            return 1e-300
        w0, D = mechanical_mode(s.ev.poles(0.0, kp, ti))
        if D <= 0:  # speed loop destabilises the mode: no admissible K_v at this T_sigma
            return 1e-300
        lim = kv_factor * kv_mechanical_limit(D, w0) if math.isfinite(w0) else math.inf
        return min(kv_aperiodic(1.0 / wc), lim)

    def result(kv_val):
        speed = {}
        for n, s in st.items():
            T = T_for(s, kv_val, strict=True)
            speed[n] = (*so(s, T), T)
        return {"kv": float(kv_val), "speed": speed}

    if not isinstance(kv, str):
        return result(kv)
    if resonance_hz is None:  # T_sigma fixed per axis: the rule directly
        T_design = {n: (s.T_sigma_phys if T_start is None else T_start[n])
                    for n, s in st.items()}
        kv_val = min(kv_rule(s, T_design[n]) for n, s in st.items())
        return {"kv": kv_val, "speed": {n: (*so(s, T_design[n]), T_design[n])
                                        for n, s in st.items()}}
    # K_v common to all axes: solve  min_i rule_i(T_i(K_v)) = K_v  (Brent on log K_v)
    def h(log_kv):
        kv_val = math.exp(log_kv)
        return math.log(min(kv_rule(s, T_for(s, kv_val, strict=False))
                            for s in st.values()) / kv_val)

    # bracket the consistent K_v on a log grid below the rule's value at the fastest
    # speed loop (at the extremes the target is unreachable or the mode unstable: h < 0)
    kv_hi = min(kv_aperiodic(1.0 / s.speed_crossover(*so(s, s.T_sigma_phys)))
                for s in st.values())
    grid = np.log(kv_hi) + np.log(10.0) * np.linspace(-3.0, 0.0, 13)
    hs = [h(z) for z in grid]
    bracket = None
    for i in range(len(grid) - 1, 0, -1):
        if hs[i - 1] > 0 >= hs[i]:
            bracket = (grid[i - 1], grid[i])
            break
    if bracket is None:
        raise TuningError(
            f"no K_v satisfies the K_v rule together with resonance_hz={resonance_hz} for "
            f"a={a}: the speed loop that would put the peak there is too fast for the "
            "mechanics (its lightly damped mode loses damping) or the target is unreachable")
    kv_val = math.exp(scipy.optimize.brentq(h, *bracket, xtol=1e-13, rtol=1e-13))
    if abs(h(math.log(kv_val))) > 1e-6:
        raise TuningError(f"K_v rule and resonance_hz={resonance_hz} are inconsistent for "
                          f"a={a} (K_v rule jumps at K_v = {kv_val:.4g} 1/s)")
    return result(kv_val)


def _numeric_design(st: dict[str, _Axis], design: dict, kv, targets: dict, rtol) -> dict:
    """Least squares over log gains for the targets (all axes share K_v)."""
    names = list(st)
    free_kv = isinstance(kv, str)
    z0 = []
    for n in names:
        kp, ti, _ = design["speed"][n]
        z0 += [math.log(kp), math.log(ti)]
    if free_kv:
        z0.append(math.log(design["kv"]))
    z0 = np.array(z0)

    def unpack(z):
        kv_val = math.exp(z[-1]) if free_kv else float(kv)
        return kv_val, {n: (math.exp(z[2 * i]), math.exp(z[2 * i + 1]))
                        for i, n in enumerate(names)}

    def residual(z):
        kv_val, sp = unpack(z)
        res = []
        for n in names:
            fig = st[n].figures(kv_val, *sp[n])
            unstable = fig["max_real_pole"] >= 0
            for k, v in targets.items():
                got = fig[k]
                if not math.isfinite(got) or unstable:
                    res.append(10.0)
                elif TARGETS[k][0] == "log":
                    res.append(math.log(got / v))
                else:
                    res.append((got - v) / 100.0)
        return np.array(res)

    # diff_step: the refined peak carries ~1e-9 noise; finite differences need a wider step
    sol = scipy.optimize.least_squares(residual, z0, xtol=1e-10, ftol=1e-12, gtol=1e-12,
                                       diff_step=1e-4, max_nfev=400, bounds=(z0 - 6, z0 + 6))
    kv_val, sp = unpack(sol.x)
    return {"kv": kv_val, "speed": {n: (*sp[n], math.nan) for n in names}}


def _verify(st: dict[str, _Axis], gains: dict[str, CascadeGains], targets: dict, rtol,
            min_pm: float, min_gm: float):
    """Every axis stable, with margins, every target met; else TuningError saying why."""
    problems = []
    for n, s in st.items():
        g = gains[n]
        fig = s.figures(g.kv, g.kp, g.ti)
        if fig["max_real_pole"] >= 0:
            problems.append(f"axis {n}: closed cascade unstable (max Re p = "
                            f"{fig['max_real_pole']:.3g} 1/s)")
            continue
        for loop in ("speed", "position"):
            pm, gm = fig[f"{loop}_phase_margin_deg"], fig[f"{loop}_gain_margin"]
            if pm < min_pm or gm < min_gm:
                problems.append(f"axis {n}: {loop} loop margins PM {pm:.1f} deg, GM {gm:.2f} "
                                f"below min_phase_margin_deg={min_pm}, min_gain_margin={min_gm}")
        for k, v in targets.items():
            got = fig[k]
            ok = (abs(got / v - 1) <= rtol if TARGETS[k][0] == "log"
                  else abs(got - v) <= 100 * rtol)
            if not (math.isfinite(got) and ok):
                problems.append(f"axis {n}: {k} = {got:.6g}, target {v:.6g}")
    if problems:
        raise TuningError("targets not reached: " + "; ".join(problems))


# --------------------------------------------------------------------------------------------
# K_v study


def kv_study(axis: Axis, kv_values, freqs_hz, gains: CascadeGains | None = None,
             f_range=(1.0, 150.0)) -> list[dict]:
    """Compliance of the closed cascade at ``freqs_hz`` for several K_v, speed loop fixed.

    The linear prediction of a K_v study such as the paper's Fig. 9 (Sect. 4: a higher K_v
    lowers the resonance line and raises the tooth-passing lines). Exact delays.

    Parameters
    ----------
    axis : Axis
    kv_values : sequence of float
        Position loop gains, 1/s.
    freqs_hz : sequence of float
        Lines at which the compliance is reported, Hz.
    gains : CascadeGains, optional
        The speed and current loop (default ``axis.gains``).
    f_range : (f_lo, f_hi), default (1, 150)
        Window of the compliance peak, Hz.

    Returns
    -------
    list of dict
        One row per K_v: ``kv`` (1/s), ``kv_m_min_mm``, ``compliance`` (dict Hz -> m/N),
        ``acceleration`` (dict Hz -> (m/s^2)/N), ``peak_hz``, ``peak`` (m/N), ``stable``.
    """
    fn = "kv_study"
    check_instance(fn, "axis", axis, Axis)
    if gains is not None:
        check_instance(fn, "gains", gains, CascadeGains)
    for name, vals in (("kv_values", kv_values), ("freqs_hz", freqs_hz)):
        if isinstance(vals, (str, bytes)) or not np.iterable(vals) or len(vals) == 0:
            raise ArgumentError(fn, name, f"must be a non-empty sequence of numbers, got "
                                f"{vals!r}")
        for i, v in enumerate(vals):
            check_number(fn, f"{name}[{i}]", v, gt=0, unit="1/s" if name == "kv_values"
                         else "Hz")
    gains = axis.gains if gains is None else gains
    ev = CascadeEvaluator(axis, gains)
    st = _Axis.__new__(_Axis)
    st.axis, st.ev, st.f_range = axis, ev, f_range
    w = 2 * np.pi * np.asarray(freqs_hz, float)
    rows = []
    for kv in kv_values:
        if not kv > 0:
            raise TuningInputError("kv_study", "kv_values", f"must be > 0, got {kv}")
        R = ev.responses(kv, gains.kp, gains.ti, omega=w)
        f_pk, c_pk = st.peak(kv, gains.kp, gains.ti)
        stable = bool(ev.poles(kv, gains.kp, gains.ti).real.max() < 0)
        rows.append({
            "kv": float(kv),
            "kv_m_min_mm": kv_to_m_min_mm(float(kv)),
            "compliance": {float(f): float(abs(c))
                           for f, c in zip(freqs_hz, R["compliance"], strict=True)},
            "acceleration": {float(f): float(abs(c))
                             for f, c in zip(freqs_hz, R["compliance_acc"], strict=True)},
            "peak_hz": f_pk,
            "peak": c_pk,
            "stable": stable,
        })
    return rows
