"""Disturbance and sensor models of a feed drive and the cut, each optional and off by default.

One definition of each model lives here: a frozen dataclass (parsed from the ``[disturbances]``
table of an experiment TOML, strictly, errors naming the file and key) and, for the models
inside the drive, a compiled kernel that :mod:`cascade_tune.drive` calls at its measurement
and plant points. With no model switched on the co-simulation is bit for bit the clean model.

::

    [disturbances]
    seed = 1                    # one seed for every random model (same seed -> same run)
    start = "steady"            # "steady": drives start in steady motion (default);
                                # "rest": at rest, at the first section (warm-up 0)
    [disturbances.encoder]      # motor encoder (both axes; same motor type)
    counts_per_rev = 1048576
    lines_per_rev = 2048        # optional sin/cos signal periods per revolution ...
    interpolation_error = 0.01  # ... and the interpolation error, fraction of one period
    [disturbances.current_sensor]
    full_scale = 50.0           # A, ADC range +-full_scale
    bits = 12
    offset = [0.02, -0.01, 0.0] # A per phase a, b, c
    gain_error = [0.005, 0.0, -0.005]
    noise_rms = 0.01            # A per phase and sample
    [disturbances.torque_ripple]
    cogging_orders = [24]       # per mechanical revolution
    cogging_amplitudes = [0.05] # N m
    flux_orders = [6]           # per electrical revolution
    flux_amplitudes = [0.01]    # fraction of the torque k_T i_q
    [disturbances.force_noise]
    rms_fraction = 0.03         # RMS of the variation / mean force
    corner_hz = 100.0           # first-order (Lorentzian) spectrum

Spindle radial runout per insert is the cutter's ``runout_um`` (``[process.cutter]``,
:class:`cascade_tune.process.Cutter`); :func:`eccentric_runout` gives the per-insert values of
an eccentric tool. Plausible ranges for a machine of this class (DNM 500 class, 40 mm screw,
~11 N m PMSM, 40 mm face mill) and their sources are in :data:`PLAUSIBLE` and in each class.

Random numbers: the sensor noise is drawn inside the compiled step from a counter-based
generator (SplitMix64 of ``(seed, axis, step, channel)``; Steele, Lea & Flood, *Fast
splittable pseudorandom number generators*, OOPSLA 2014) so that the noise of a step does not
depend on how the run is split into blocks; the force variation is generated before the run with
:func:`numpy.random.default_rng`. Both depend on the seed only.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._jit import NO_REFCOUNT, njit
from ._toml import ParameterError, build, field, validate

__all__ = ["Encoder", "CurrentSensor", "TorqueRipple", "ForceNoise", "Disturbances",
           "load_disturbances", "PLAUSIBLE", "force_factor", "eccentric_runout",
           "force_noise_psd", "pack", "DP_SIZE", "DS_SIZE", "linear_disturbance_model",
           "LINEAR_INPUTS"]

#: Maximal number of harmonics per ripple kind packed for the kernel.
MAX_HARM = 6

# ---- layout of the disturbance block at the END of the controller vector cp --------------
(DP_enc_on, DP_enc_q, DP_enc_lines, DP_enc_err, DP_cur_on, DP_cur_lsb, DP_cur_fs, DP_off_a,
 DP_off_b, DP_off_c, DP_g_a, DP_g_b, DP_g_c, DP_noise, DP_seed, DP_rip_on, DP_kT,
 DP_n_cog, DP_n_flux) = range(19)
DP_COG = 19                      # orders, then amplitudes (MAX_HARM each)
DP_FLUX = DP_COG + 2 * MAX_HARM  # orders, then amplitudes
DP_SIZE = DP_FLUX + 2 * MAX_HARM
# ---- disturbance states at the END of the controller state cs -----------------------------
DS_th_prev, DS_init = range(2)
DS_SIZE = 2


# =========================================================================== models
@dataclass(frozen=True)
class Encoder:
    """Rotary motor encoder: finite resolution and interpolation error.

    The measured angle is ``theta_m = q round((theta + e_i(theta)) / q)``, ``q = 2 pi / N``
    (a uniform quantiser: error variance ``q^2/12``, Widrow & Kollár, *Quantization Noise*,
    2008, ch. 4), with the interpolation error of a sin/cos encoder with ``lines`` signal
    periods per revolution ``e_i = a (2 pi / lines) sin(lines theta)`` (first harmonic of the
    signal period; Heidenhain, *Position encoders for servo drives*, 2017: "interpolation
    error within one signal period", typically +-1 % of the period). The speed loop then
    measures ``omega = (theta_m[k] - theta_m[k - n_s]) / T_speed`` (backward difference of
    the encoder, as servo drives do) instead of the true speed; the current loop's
    decoupling keeps the true speed. With ``position_feedback = "table"`` the same quantiser
    acts on the table side (a linear scale of resolution ``lead / counts_per_rev``).

    Plausible for this class: ``counts_per_rev`` 2^13 (2048-line TTL x 4) to 2^23 (digital
    EnDat/Drive-CliQ encoders 20-23 bit); ``interpolation_error`` 0.001-0.01 with
    ``lines_per_rev`` 512-2048 (sin/cos); 0 for digital absolute encoders.
    """

    counts_per_rev: int = field(ge=4, le=2**32,
                                doc="counts per motor revolution after interpolation")
    lines_per_rev: int = field(ge=0, le=2**24, default=0,
                               doc="sin/cos signal periods per revolution")
    interpolation_error: float = field(ge=0, lt=0.5, default=0.0,
                                       doc="amplitude, fraction of one signal period")

    def __post_init__(self):
        validate(self)

    @property
    def q(self) -> float:
        """Quantisation step, rad."""
        return 2.0 * math.pi / self.counts_per_rev


@dataclass(frozen=True)
class CurrentSensor:
    """Phase-current measurement: per-phase gain and offset, white noise, ADC quantisation.

    Each phase current ``i_j`` (inverse Clarke/Park of the true ``i_d, i_q`` at the measured
    rotor angle) is measured as ``(1 + g_j) i_j + o_j + sigma n_j`` (``n_j`` standard
    normal, independent per sample and phase), clipped to ``+-full_scale`` and quantised to
    ``2 full_scale / 2^bits``; the controller uses the amplitude-invariant Clarke and the
    Park transform of the three measured phases (paper eqs. 1-4). An offset vector
    ``o_ab = Clarke(o_a, o_b, o_c)`` appears in dq as a rotating error of magnitude ``|o_ab|``
    at the electrical frequency; the current loop forces the *measured* current onto its
    set-point, so the motor torque carries a ripple ``k_T |o_ab|`` at ``f_e``; a gain mismatch
    one at ``2 f_e`` (Chung & Sul, *IEEE Trans. Ind. Appl.* 34 (1998) 1002-1008).

    Plausible for this class (servo converters, shunt or Hall sensors): 12-16 bit ADC over
    +-1.5-3 i_max; offsets 0.1-0.5 % of full scale after calibration (here <= 0.1 A);
    gain mismatch 0.2-1 %; noise 0.05-0.2 % of full scale RMS (LEM and TI application
    notes, e.g. TI SLAA 2017 "current sensing in motor drives").
    """

    full_scale: float = field(unit="A", gt=0, doc="ADC range +-full_scale")
    bits: int | None = field(ge=1, le=24, default=None,
                             doc="ADC resolution (omitted: not quantised)")
    offset: tuple[float, ...] = field(unit="A", default=(0.0, 0.0, 0.0), doc="per phase a b c")
    gain_error: tuple[float, ...] = field(default=(0.0, 0.0, 0.0), doc="relative, per phase")
    noise_rms: float = field(unit="A", ge=0, default=0.0, doc="white noise per phase")

    def __post_init__(self):
        validate(self)
        for name in ("offset", "gain_error"):
            v = tuple(float(x) for x in getattr(self, name))
            object.__setattr__(self, name, v)
            if len(v) != 3 or not all(math.isfinite(x) for x in v):
                raise ParameterError(None, name, f"needs 3 finite values (phases a, b, c), got {v}")
        if any(abs(g) >= 0.5 for g in self.gain_error):
            raise ParameterError(None, "gain_error", "must be within +-0.5")

    @property
    def lsb(self) -> float:
        """Quantisation step, A (0 when not quantised)."""
        return 0.0 if self.bits is None else 2.0 * self.full_scale / 2**self.bits

    def offset_vector(self) -> float:
        """``|Clarke(o_a, o_b, o_c)|``, A: the amplitude of the dq error at ``f_e``."""
        from .transforms import clarke

        return float(np.hypot(*clarke(self.offset)))


@dataclass(frozen=True)
class TorqueRipple:
    """PMSM cogging torque and flux-harmonic torque ripple.

    ``M_r = sum_n A_n sin(n theta) + k_T i_q sum_m c_m cos(m p theta)`` on the rotor
    (``theta`` mechanical angle, ``p`` pole pairs). Cogging orders per mechanical revolution are
    multiples of lcm(slots, 2 p) (Zhu & Howe, *IEEE Trans. Energy Convers.* 15 (2000) 407-412);
    the back-EMF harmonics 5 and 7 of the flux give torque orders 6 k per electrical
    revolution (Jahns & Soong, *IEEE Trans. Ind. Electron.* 43 (1996) 321-330). The ripple
    enters the plant in its nonlinear remainder (integrated with the rest by ETD2); the back
    EMF of the harmonics is neglected (``M_r`` is small against the driving torque).

    Plausible for an ~11 N m skewed servo motor with 8 poles: cogging 0.5-2 % of rated torque
    (0.05-0.2 N m) at order 24 (12 slots) or 72 (9 or 36 slots); flux ripple 0.5-3 % at
    orders 6 and 12.
    """

    cogging_orders: tuple[int, ...] = field(default=(), doc="per mechanical revolution")
    cogging_amplitudes: tuple[float, ...] = field(unit="N m", default=(), doc="")
    flux_orders: tuple[int, ...] = field(default=(), doc="per electrical revolution")
    flux_amplitudes: tuple[float, ...] = field(default=(), doc="fraction of k_T i_q")

    def __post_init__(self):
        for kind in ("cogging", "flux"):
            o = tuple(int(v) for v in getattr(self, f"{kind}_orders"))
            a = tuple(float(v) for v in getattr(self, f"{kind}_amplitudes"))
            object.__setattr__(self, f"{kind}_orders", o)
            object.__setattr__(self, f"{kind}_amplitudes", a)
            if len(o) != len(a):
                raise ParameterError(None, f"{kind}_amplitudes",
                                     f"needs one value per order ({len(o)}), got {len(a)}")
            if len(o) > MAX_HARM:
                raise ParameterError(None, f"{kind}_orders", f"at most {MAX_HARM} orders")
            if any(v < 1 for v in o) or not all(math.isfinite(v) for v in a):
                raise ParameterError(None, f"{kind}_orders", "orders >= 1, finite amplitudes")


@dataclass(frozen=True)
class ForceNoise:
    """Stochastic variation of the cutting force: ``F (1 + eps(t))``.

    ``eps`` is stationary Gaussian noise with RMS ``rms_fraction`` (so the variation has the
    RMS ``rms_fraction`` times the force) and a first-order (Lorentzian) spectrum with corner
    ``corner_hz``: the AR(1) process ``eps_k = a eps_{k-1} + sqrt(1 - a^2) sigma w_k``,
    ``a = exp(-2 pi f_c dt)`` (exact sampling of an Ornstein-Uhlenbeck process; Gillespie,
    *Phys. Rev. E* 54 (1996) 2084), one-sided PSD :func:`force_noise_psd`. Source of the
    variation: scatter of the specific cutting force with material inhomogeneity and tool
    wear; measured force scatter in steady milling 2-10 % RMS (Altintas, *Manufacturing
    Automation*, 2nd ed., 2012, ch. 2.5). Plausible: ``rms_fraction`` 0.02-0.10,
    ``corner_hz`` 10-1000.
    """

    rms_fraction: float = field(ge=0, lt=1, doc="RMS of eps")
    corner_hz: float = field(unit="Hz", gt=0, default=100.0, doc="first-order corner")

    def __post_init__(self):
        validate(self)


START = ("steady", "rest")


@dataclass(frozen=True)
class Disturbances:
    """The optional models of one experiment (all ``None``: the clean model)."""

    seed: int = field(ge=0, le=2**63 - 1, default=0, doc="seed of every random model")
    start: str = field(default="steady", choices=START, doc="drives start steady or at rest")
    encoder: Encoder | None = field(default=None, doc="")
    current_sensor: CurrentSensor | None = field(default=None, doc="")
    torque_ripple: TorqueRipple | None = field(default=None, doc="")
    force_noise: ForceNoise | None = field(default=None, doc="")

    @property
    def active(self) -> list[str]:
        """Names of the models switched on."""
        out = [n for n in ("encoder", "current_sensor", "torque_ripple", "force_noise")
               if getattr(self, n) is not None]
        return out + (["start_from_rest"] if self.start == "rest" else [])

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def load_disturbances(table: dict | None, file=None) -> Disturbances:
    """Build :class:`Disturbances` from the ``[disturbances]`` table (``None``: all off).

    Raises
    ------
    ParameterError
        Naming the file and the key (``disturbances.encoder.counts_per_rev``).
    """
    return build(Disturbances, table or {}, file, "disturbances.")


#: Plausible parameter ranges for a DNM-500-class axis (sources in the class docstrings).
PLAUSIBLE: dict[str, dict[str, tuple[float, float]]] = {
    "encoder": {"counts_per_rev": (2.0**13, 2.0**23), "interpolation_error": (0.0, 0.01)},
    "current_sensor": {"bits": (12, 16), "offset": (0.0, 0.1), "gain_error": (0.0, 0.01),
                       "noise_rms": (0.0, 0.1)},
    "torque_ripple": {"cogging_amplitudes": (0.0, 0.2), "flux_amplitudes": (0.0, 0.03)},
    "force_noise": {"rms_fraction": (0.0, 0.10), "corner_hz": (10.0, 1000.0)},
    "runout": {"runout": (0.0, 20e-6)},
}


def eccentric_runout(e: float, teeth: int, phase: float = 0.0) -> tuple[float, ...]:
    """Radial runout per insert of a tool whose axis is offset by ``e`` from the spindle axis:
    ``e_j = e cos(2 pi j / Z - phase)`` (first order in ``e / R``; Altintas 2012, ch. 2.6).

    Plausible ``e`` for a shrink-fit / Weldon face-mill holder on a service-grade spindle:
    2-20 um (ISO 1940 class, holder catalogues: TIR 3-10 um, insert-seat scatter
    +-5-10 um).
    """
    return tuple(float(e * math.cos(2.0 * math.pi * j / teeth - phase)) for j in range(teeth))


# =========================================================================== force noise
def force_noise_psd(f, model: ForceNoise, dt: float) -> np.ndarray:
    """One-sided PSD of ``eps`` (1/Hz) of the sampled AR(1) process at frequencies ``f``:
    ``S(f) = 2 dt sigma^2 (1 - a^2) / |1 - a e^{-j 2 pi f dt}|^2`` (Box & Jenkins, *Time
    Series Analysis*, 1976, eq. 3.2.12; integrates to ``sigma^2`` over 0..1/(2 dt))."""
    a = math.exp(-2.0 * math.pi * model.corner_hz * dt)
    z = np.exp(-2j * np.pi * np.asarray(f, float) * dt)
    return 2.0 * dt * model.rms_fraction**2 * (1 - a * a) / np.abs(1 - a * z) ** 2


def force_factor(model: ForceNoise | None, n: int, dt: float, seed: int) -> np.ndarray:
    """``1 + eps_k`` for ``n`` steps (ones without a model), see :class:`ForceNoise`."""
    if model is None or model.rms_fraction == 0.0:
        return np.ones(n)
    import scipy.signal

    rng = np.random.default_rng([int(seed), 0x464E])  # "FN": own stream of this model
    a = math.exp(-2.0 * math.pi * model.corner_hz * dt)
    s = model.rms_fraction
    w = rng.standard_normal(n) * s * math.sqrt(1 - a * a)
    eps, _ = scipy.signal.lfilter([1.0], [1.0, -a], w, zi=[a * s * rng.standard_normal()])
    return 1.0 + eps


# =========================================================================== packing
def pack(d: Disturbances | None, k_T: float, axis_index: int = 0) -> np.ndarray:
    """The disturbance block appended to the controller vector (zeros: all off)."""
    dp = np.zeros(DP_SIZE)
    if d is None:
        return dp
    dp[DP_seed] = float(d.seed * 16 + axis_index)
    if d.encoder is not None:
        e = d.encoder
        dp[DP_enc_on], dp[DP_enc_q] = 1.0, e.q
        dp[DP_enc_lines], dp[DP_enc_err] = e.lines_per_rev, e.interpolation_error
    if d.current_sensor is not None:
        c = d.current_sensor
        dp[DP_cur_on], dp[DP_cur_lsb], dp[DP_cur_fs] = 1.0, c.lsb, c.full_scale
        dp[DP_off_a:DP_off_c + 1] = c.offset
        dp[DP_g_a:DP_g_c + 1] = c.gain_error
        dp[DP_noise] = c.noise_rms
    if d.torque_ripple is not None:
        t = d.torque_ripple
        dp[DP_rip_on], dp[DP_kT] = 1.0, k_T
        dp[DP_n_cog], dp[DP_n_flux] = len(t.cogging_orders), len(t.flux_orders)
        for i, (o, a) in enumerate(zip(t.cogging_orders, t.cogging_amplitudes, strict=True)):
            dp[DP_COG + i], dp[DP_COG + MAX_HARM + i] = o, a
        for i, (o, a) in enumerate(zip(t.flux_orders, t.flux_amplitudes, strict=True)):
            dp[DP_FLUX + i], dp[DP_FLUX + MAX_HARM + i] = o, a
    return dp


# =========================================================================== kernels
_M1 = np.uint64(0x9E3779B97F4A7C15)
_M2 = np.uint64(0xBF58476D1CE4E5B9)
_M3 = np.uint64(0x94D049BB133111EB)


@njit(cache=True)
def _mix(z):
    """SplitMix64 finaliser (Steele, Lea & Flood 2014)."""
    z = z + _M1
    z = (z ^ (z >> np.uint64(30))) * _M2
    z = (z ^ (z >> np.uint64(27))) * _M3
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def uniform(seed, k, ch):
    """Uniform in (0, 1) from the counter ``(seed, k, ch)``; the same counter, the same value."""
    z = _mix(_mix(np.uint64(seed)) ^ np.uint64(k))
    z = _mix(z ^ np.uint64(ch))
    return ((z >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@njit(cache=True, **NO_REFCOUNT)
def normal(seed, k, ch):
    """Standard normal (Box-Muller of two counter uniforms)."""
    u1 = uniform(seed, k, 2 * ch)
    u2 = uniform(seed, k, 2 * ch + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True, **NO_REFCOUNT)
def measured_angle(theta, cp):
    """Encoder reading of the angle ``theta`` (rad); ``theta`` itself without an encoder."""
    b = cp.shape[0] - DP_SIZE
    if cp[b + DP_enc_on] == 0.0:
        return theta
    th = theta
    n_l = cp[b + DP_enc_lines]
    if n_l > 0.0:
        th += cp[b + DP_enc_err] * (2.0 * math.pi / n_l) * math.sin(n_l * theta)
    q = cp[b + DP_enc_q]
    return q * math.floor(th / q + 0.5)


@njit(cache=True, **NO_REFCOUNT)
def measured_speed(theta, omega, T_s, cp, cs):
    """Speed the speed loop sees: ``omega`` without an encoder, else the backward difference
    of the encoder reading over one speed period (the first call starts it from ``omega``)."""
    b = cp.shape[0] - DP_SIZE
    if cp[b + DP_enc_on] == 0.0:
        return omega
    s = cs.shape[0] - DS_SIZE
    th = measured_angle(theta, cp)
    if cs[s + DS_init] == 0.0:
        cs[s + DS_init] = 1.0
        cs[s + DS_th_prev] = measured_angle(theta - omega * T_s, cp)
    w = (th - cs[s + DS_th_prev]) / T_s
    cs[s + DS_th_prev] = th
    return w


@njit(cache=True, **NO_REFCOUNT)
def measured_currents(k, i_d, i_q, th_e, cp):
    """``(i_d, i_q)`` as the current controller measures them (:class:`CurrentSensor`)."""
    b = cp.shape[0] - DP_SIZE
    if cp[b + DP_cur_on] == 0.0:
        return i_d, i_q
    c = math.cos(th_e)
    s = math.sin(th_e)
    al = c * i_d - s * i_q
    be = s * i_d + c * i_q
    r3 = math.sqrt(3.0)
    ph0 = al
    ph1 = -0.5 * al + 0.5 * r3 * be
    ph2 = -0.5 * al - 0.5 * r3 * be
    lsb = cp[b + DP_cur_lsb]
    fs = cp[b + DP_cur_fs]
    sig = cp[b + DP_noise]
    seed = int(cp[b + DP_seed])
    m0 = 0.0
    m1 = 0.0
    m2 = 0.0
    for j in range(3):
        v = ph0 if j == 0 else (ph1 if j == 1 else ph2)
        v = (1.0 + cp[b + DP_g_a + j]) * v + cp[b + DP_off_a + j]
        if sig > 0.0:
            v += sig * normal(seed, k, j)
        if v > fs:
            v = fs
        elif v < -fs:
            v = -fs
        if lsb > 0.0:
            v = lsb * math.floor(v / lsb + 0.5)
        if j == 0:
            m0 = v
        elif j == 1:
            m1 = v
        else:
            m2 = v
    al = (2.0 / 3.0) * (m0 - 0.5 * (m1 + m2))
    be = (m1 - m2) / r3
    return c * al + s * be, -s * al + c * be


@njit(cache=True, **NO_REFCOUNT)
def ripple_torque(theta, i_q, p, cp):
    """Cogging plus flux-harmonic torque on the rotor, N m (:class:`TorqueRipple`)."""
    b = cp.shape[0] - DP_SIZE
    if cp[b + DP_rip_on] == 0.0:
        return 0.0
    M = 0.0
    for i in range(int(cp[b + DP_n_cog])):
        M += cp[b + DP_COG + MAX_HARM + i] * math.sin(cp[b + DP_COG + i] * theta)
    kq = cp[b + DP_kT] * i_q
    for i in range(int(cp[b + DP_n_flux])):
        M += kq * cp[b + DP_FLUX + MAX_HARM + i] * math.cos(cp[b + DP_FLUX + i] * p * theta)
    return M



# =========================================================================== linear model
#: Inputs of :func:`linear_disturbance_model`: error of the measured q current (A), of the
#: measured position (m) and of the measured motor speed (rad/s), torque on the rotor (N m).
LINEAR_INPUTS = ("n_i_q", "n_x", "n_w", "M_d")


def linear_disturbance_model(lin):
    """The linear cascade of ``lin`` (:func:`cascade_tune.linear_model`) with the inputs of
    the models that are linear, :data:`LINEAR_INPUTS`, and the outputs ``a_t`` and ``x_t``.

    The same blocks as the closed cascade, with the measurement errors added where the drive
    measures (:func:`measured_currents`: ``e_i_q = i_q* - (i_q + n_i_q)``; the encoder:
    ``x_meas = x + n_x``, ``omega_meas = omega_m + n_w``) and the ripple torque where the
    plant takes it (:func:`ripple_torque`: ``J_1 domega_1/dt += M_d``). So a current offset
    ``o`` acts as ``n_i_q`` of amplitude ``|Clarke(o)|`` at ``f_e``, a cogging harmonic as
    ``M_d`` at ``n f_rot``, an interpolation error ``e_i`` as ``n_x = r e_i`` and
    ``n_w = de_i/dt``; quantisation and clipping are not linear. Returns a copy of ``lin`` in
    which the model is ``"disturbance"`` (``lin2.frequency_response("disturbance", omega)``,
    exact delays, shape ``(n_omega, 2, 4)``).
    """
    import control as ct

    from .plant import axis_plant

    P = lin.block("plant")
    plant = axis_plant(lin.axis, rigid=lin.rigid)
    A, B, C, D = (np.asarray(M, float) for M in (P.A, P.B, P.C, P.D))
    b = np.zeros((A.shape[0], 1))
    b[plant.i_motor_speed, 0] = 1.0 / plant.J[0]
    i_w = plant.i_table + plant.n_mass
    d = np.zeros((C.shape[0], 1))
    d[list(P.output_labels).index("a_t"), 0] = lin.axis.r * b[i_w, 0]
    blocks = {}
    blocks["plant"] = ct.ss(A, np.hstack([B, b]), C, np.hstack([D, d]),
                            inputs=list(P.input_labels) + ["M_d"], outputs=P.output_labels,
                            states=P.state_labels, name="plant")
    blocks["sum_iq"] = ct.summing_junction(["i_q_ref", "-i_q", "-n_i_q"], "e_i_q",
                                           name="sum_iq")
    x_src = lin.block("enc").input_labels[0]
    blocks["enc"] = ct.summing_junction([x_src, "n_x"], "x_meas", name="enc")
    filt = lin.block("filt")
    blocks["meas_w"] = ct.summing_junction(["omega_m", "n_w"], "omega_m_meas", name="meas_w")
    blocks["filt"] = ct.ss(filt.A, filt.B, filt.C, filt.D, inputs=["omega_m_meas"],
                           outputs=filt.output_labels, states=filt.state_labels, name="filt")
    return lin.with_model("disturbance", LINEAR_INPUTS, ("a_t", "x_t"), blocks)
