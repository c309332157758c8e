"""Nonlinear discrete-time feed axis: cascade controllers + PMSM + torsional chain.

The axis is stepped at a fixed ``dt`` (default 0.1 ms, as the paper). Per step ``k``:

1. **Position P** (every ``T_position``): ``e_x = x* - x_meas``, ``x_meas = r theta_motor``
   (semi-closed loop) or ``r theta_table``; ``omega* = (K_v e_x + k_ffv v*) / r``.
2. **Speed PI** (every ``T_speed``): ``e_w = omega* - omega_f`` with the motor speed through an
   optional first-order filter; ``M* = K_p (e_w + I_w / T_i)``, through the current-setpoint
   filter (``axis.filters``, Tustin biquads, :mod:`cascade_tune.filters`), clamped to
   ``+-k_T i_max`` (torque/current limit), anti-windup by conditional integration
   (Åström & Hägglund, *Advanced PID Control*, 2006, Sect. 3.5); ``i_q* = M*/k_T``, ``i_d* = 0``.
3. **Current PI** (every ``T_current``) in dq with decoupling feed-forward
   ``u_d += -omega_e L_q i_q``, ``u_q += omega_e (L_d i_d + psi_pm)`` (Schröder,
   *Elektrische Antriebe - Regelung von Antriebssystemen*, 4th ed., ch. 15), voltage limit
   ``|u_dq| <= u_dc/sqrt(3)`` (space-vector modulation) with conditional integration. The
   command goes through inverse Park (eq. 5) with angle advance ``omega_e (n_d + 1/2) T_c`` and
   a computation delay of ``n_d = delay_samples`` current samples; the converter holds the
   alpha-beta voltage and the motor sees it through Park (eq. 4) at the rotor angle.
4. **Plant** (:mod:`cascade_tune.plant`, whose ``_derivative`` is the one definition of the
   axis equations): exact zero-order-hold discretisation of the linear part ``A0`` (electrical,
   back-EMF, torque constant, chain; the Jacobian of the plant at standstill without Coulomb
   friction; Van Loan 1978 block exponential) and the nonlinear remainder
   ``g(x) = f(x,u) - A0 x - B0 u`` (omega-cross-coupling, reluctance torque, friction) by
   second-order exponential time differencing (ETD2, Cox & Matthews 2002), written in terms
   of ``f`` alone (:func:`_plant_step`). The undamped linear chain is therefore integrated
   exactly (energy conserved to round-off) and the 1154 Hz mode at ``omega dt ~ 0.73`` is
   neither damped nor detuned, which explicit Euler and RK4 would do.

The compiled kernels take flat arrays only so that :mod:`cascade_tune.cosim` can interleave
two axes and the milling process inside one compiled loop. The controller
(:func:`_controller`) and the plant step (:func:`_plant_step`) are separate kernels that
:func:`axis_step` calls in turn.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from . import disturbances as _dist
from ._jit import NO_REFCOUNT, njit
from ._toml import ParameterError
from .disturbances import measured_angle, measured_currents, measured_speed, ripple_torque
from .errors import ArgumentError, check_instance, check_integer, check_number
from .filters import COEF_PER_SECTION, biquad_chain, discrete_coefficients, steady_state
from .motor import _torque
from .params import GAIN_KEYS, MAX_FILTER_SECTIONS, Axis, CascadeGains
from .plant import (
    SIGNAL_NAMES,
    AxisPlant,
    PK_L_d,
    PK_L_q,
    PK_p,
    PK_psi_pm,
    _derivative,
    axis_plant,
    linear_matrices,
    operating_point,
)
from .plausible import plausible_range
from .results import SimResult, SimulationDiverged

__all__ = [
    "DriveModel",
    "drive_model",
    "simulate_axis",
    "SimResult",
    "SimulationDiverged",
    "DRIVE_SIGNALS",
]

# ---- controller parameter vector (module-level ints: numba constants) ----
(CP_kv, CP_kp, CP_ti, CP_kpi, CP_tii, CP_r, CP_kT, CP_Mmax, CP_imax, CP_umax, CP_kffv, CP_Tc,
 CP_Ts, CP_Tp, CP_alpha, CP_nc, CP_ns, CP_np, CP_delay, CP_fbtab, CP_p, CP_Ld, CP_Lq, CP_psi,
 CP_dt, CP_wmax, CP_speed_mode, CP_nfilt) = range(28)
CP_FILT = 28  # current-setpoint filter: COEF_PER_SECTION coefficients per section
CP_SIZE = CP_FILT + COEF_PER_SECTION * MAX_FILTER_SECTIONS
# ---- controller state vector ----
(CS_Iw, CS_Id, CS_Iq, CS_wref, CS_Mref, CS_iqref, CS_wf, CS_ud, CS_uq, CS_ua, CS_ub, CS_ex,
 CS_sat) = range(13)
CS_BUF = 13  # delay line: 2 * MAX_DELAY slots (alpha, beta), oldest first
MAX_DELAY = 4
CS_FILT = CS_BUF + 2 * MAX_DELAY  # current-setpoint filter: 2 states per section
# + states of the sensor models (last)
CS_SIZE = CS_FILT + 2 * MAX_FILTER_SECTIONS + _dist.DS_SIZE

#: Recorded per-step signals after the N positions and N speeds (see :func:`signal_names`;
#: names of :data:`cascade_tune.plant.SIGNAL_NAMES`).
DRIVE_SIGNALS = ("i_d", "i_q", "u_d", "u_q", "M_M", SIGNAL_NAMES["a_t"], "e_x", "omega_ref",
                 "M_ref", "i_q_ref", "x_ref", "F_L", SIGNAL_NAMES["v_t"], "I_w", "I_d", "I_q")
N_EXTRA = len(DRIVE_SIGNALS)
#: What the set-point input commands: table position (m), motor speed (rad/s), torque (N m).
DRIVE_MODES = ("position", "speed", "torque")


def signal_names(chain_names) -> list[str]:
    """Names of the recorded columns for a chain with the given inertia names: ``x_<name>``
    (``r theta``) and ``omega_<name>`` per inertia, the last inertia's position named
    ``x_table`` (the table; of a rigid axis, its one inertia), then :data:`DRIVE_SIGNALS`.
    Every column has its own name."""
    *inner, _ = chain_names
    return ([f"x_{n}" for n in inner] + [SIGNAL_NAMES["x_t"]]
            + [f"omega_{n}" for n in chain_names] + list(DRIVE_SIGNALS))


# ------------------------------------------------------------------ compiled step
@njit(cache=True, inline="always")
def _due(k, period):
    """Is step ``k`` a sample instant of a loop sampled every ``period`` steps? (A period of
    one step, the current and usually the speed loop, needs no integer division.)"""
    n = int(period)
    return n <= 1 or k % n == 0


@njit(cache=True, **NO_REFCOUNT)
def _controller(k, x, cs, x_ref, v_ref, cp, N):
    """Position P, speed PI, current PI at their sample instants (module docstring)."""
    r = cp[CP_r]
    p = cp[CP_p]
    w = x[2 + N]
    mode = cp[CP_speed_mode]
    if mode > 1.5:  # torque-controlled drive: the set-point is the torque M* itself
        if _due(k, cp[CP_ns]):
            M = min(max(x_ref, -cp[CP_Mmax]), cp[CP_Mmax])
            cs[CS_Mref] = M
            cs[CS_iqref] = M / cp[CP_kT]
            cs[CS_sat] = 0.0 if M == x_ref else (1.0 if M > 0 else -1.0)
    elif mode > 0.5:  # speed-controlled drive: the set-point is omega* itself
        cs[CS_wref] = x_ref
    elif _due(k, cp[CP_np]):
        i_fb = 2 + N - 1 if cp[CP_fbtab] > 0.5 else 2
        ex = x_ref - r * measured_angle(x[i_fb], cp)
        cs[CS_ex] = ex
        cs[CS_wref] = (cp[CP_kv] * ex + cp[CP_kffv] * v_ref) / r
    if mode < 1.5 and _due(k, cp[CP_ns]):
        w_m = measured_speed(x[2], w, cp[CP_Ts], cp, cs)
        wf = cs[CS_wf] + cp[CP_alpha] * (w_m - cs[CS_wf])
        cs[CS_wf] = wf
        ew = cs[CS_wref] - wf
        M = cp[CP_kp] * (ew + cs[CS_Iw] / cp[CP_ti])
        if cp[CP_nfilt] > 0.5:  # current-setpoint filter, before the torque limit
            M = biquad_chain(M, cp, CP_FILT, cs, CS_FILT, int(cp[CP_nfilt]))
        sat = 0.0
        if M > cp[CP_Mmax]:
            M = cp[CP_Mmax]
            sat = 1.0
        elif M < -cp[CP_Mmax]:
            M = -cp[CP_Mmax]
            sat = -1.0
        if sat == 0.0 or sat * ew < 0.0:
            cs[CS_Iw] += cp[CP_Ts] * ew
        cs[CS_Mref] = M
        cs[CS_iqref] = M / cp[CP_kT]
        cs[CS_sat] = sat
    if _due(k, cp[CP_nc]):
        i_d, i_q = measured_currents(k, x[0], x[1], p * measured_angle(x[2], cp), cp)
        we = p * w
        ed = -i_d
        eq = cs[CS_iqref] - i_q
        kpi = cp[CP_kpi]
        tii = cp[CP_tii]
        ud = kpi * (ed + cs[CS_Id] / tii) - we * cp[CP_Lq] * i_q
        uq = kpi * (eq + cs[CS_Iq] / tii) + we * (cp[CP_Ld] * i_d + cp[CP_psi])
        mag = math.sqrt(ud * ud + uq * uq)
        if mag > cp[CP_umax]:
            s = cp[CP_umax] / mag
            ud *= s
            uq *= s
        else:
            cs[CS_Id] += cp[CP_Tc] * ed
            cs[CS_Iq] += cp[CP_Tc] * eq
        cs[CS_ud] = ud
        cs[CS_uq] = uq
        nd = int(cp[CP_delay])
        th = p * x[2] + we * (nd + 0.5) * cp[CP_Tc]
        c = math.cos(th)
        sn = math.sin(th)
        ua = c * ud - sn * uq
        ub = sn * ud + c * uq
        if nd == 0:
            cs[CS_ua] = ua
            cs[CS_ub] = ub
        else:
            cs[CS_ua] = cs[CS_BUF]
            cs[CS_ub] = cs[CS_BUF + 1]
            for j in range(nd - 1):
                cs[CS_BUF + 2 * j] = cs[CS_BUF + 2 * j + 2]
                cs[CS_BUF + 2 * j + 1] = cs[CS_BUF + 2 * j + 3]
            cs[CS_BUF + 2 * nd - 2] = ua
            cs[CS_BUF + 2 * nd - 1] = ub


@njit(cache=True, inline="always")  # inlined into axis_step: ~12% of the drive step
def _plant_step(x, cs, F_L, pk, J, k, d, Phi, G0, G1, cp, u, f0, f1, xp, h):
    """Advance the plant by dt with the held converter voltage and load (ETD2).

    ETD2 in predictor form (Cox & Matthews 2002) for ``dx/dt = A0 x + B0 u + g(x)`` is
    ``x_p = Phi x + G0 (B0 u + g(x))``, ``x+ = x_p + G1 (g(x_p) - g(x)) / dt``. With
    ``A0 G0 = Phi - I`` it needs only the full right-hand side ``f = _derivative``:
    ``x_p = x + G0 f(x)``, ``x+ = x_p + G1 (f(x_p) - Phi f(x)) / dt`` (same cost, and no
    remainder ``g`` to write out; ``A0, B0`` enter only through ``Phi, G0, G1``).
    ``f0, f1, xp, h`` are scratch.
    """
    N = J.shape[0]
    n = x.shape[0]
    p = cp[CP_p]
    th = p * (x[2] + 0.5 * cp[CP_dt] * x[2 + N])
    c = math.cos(th)
    s = math.sin(th)
    u[0] = c * cs[CS_ua] + s * cs[CS_ub]
    u[1] = -s * cs[CS_ua] + c * cs[CS_ub]
    u[2] = F_L
    _derivative(x, u, pk, J, k, d, f0)
    f0[2 + N] += ripple_torque(x[2], x[1], p, cp) / J[0]  # disturbances.TorqueRipple
    for i in range(n):
        acc = x[i]
        phf = 0.0
        for j in range(n):
            acc += G0[i, j] * f0[j]
            phf += Phi[i, j] * f0[j]
        xp[i] = acc
        h[i] = phf
    _derivative(xp, u, pk, J, k, d, f1)
    f1[2 + N] += ripple_torque(xp[2], xp[1], p, cp) / J[0]
    inv_dt = 1.0 / cp[CP_dt]
    for j in range(n):
        f1[j] = (f1[j] - h[j]) * inv_dt
    for i in range(n):
        acc = xp[i]
        for j in range(n):
            acc += G1[i, j] * f1[j]
        x[i] = acc


@njit(cache=True, **NO_REFCOUNT)
def _diverged(x, cp, N):
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return True
    if abs(x[0]) > 20.0 * cp[CP_imax] or abs(x[1]) > 20.0 * cp[CP_imax]:
        return True
    for i in range(N):
        if abs(x[2 + N + i]) > cp[CP_wmax]:
            return True
    return False


@njit(cache=True, **NO_REFCOUNT)
def _record(rec, x, x_old, cs, u, x_ref, F_L, pk, J, cp, N):
    """Write one row: positions (r theta), speeds, then DRIVE_SIGNALS (state at t_k)."""
    r = cp[CP_r]
    for i in range(N):
        rec[i] = r * x_old[2 + i]
        rec[N + i] = x_old[2 + N + i]
    b = 2 * N
    rec[b + 0] = x_old[0]
    rec[b + 1] = x_old[1]
    rec[b + 2] = u[0]
    rec[b + 3] = u[1]
    rec[b + 4] = _torque(pk[PK_p], pk[PK_L_d], pk[PK_L_q], pk[PK_psi_pm], x_old[0], x_old[1])
    rec[b + 5] = r * (x[2 * N + 1] - x_old[2 * N + 1]) / cp[CP_dt]
    rec[b + 6] = cs[CS_ex]
    rec[b + 7] = cs[CS_wref]
    rec[b + 8] = cs[CS_Mref]
    rec[b + 9] = cs[CS_iqref]
    rec[b + 10] = x_ref
    rec[b + 11] = F_L
    rec[b + 12] = r * x_old[2 * N + 1]
    rec[b + 13] = cs[CS_Iw]
    rec[b + 14] = cs[CS_Id]
    rec[b + 15] = cs[CS_Iq]


# fastmath: fused multiply-adds, reordered sums (the 8 x 8 matrix-vector products of the
# ETD2 step vectorise) and reciprocals; no finite-math flags, so _diverged still sees NaN/inf.
# Results move by ~1e-12 relative; the step costs ~0.9x.
@njit(cache=True, fastmath={"contract", "reassoc", "arcp"}, **NO_REFCOUNT)
def axis_step(k, x, cs, x_ref, v_ref, F_L, pk, J, kk, d, Phi, G0, G1, cp, work, rec):
    """One fixed step of the controlled axis (controllers at step k, then plant over dt).

    ``work`` is a (5, n) scratch array; ``rec`` (length 2N + N_EXTRA) receives the signals at
    t_k. Returns ``True`` when the new state left the physical range.
    """
    N = J.shape[0]
    _controller(k, x, cs, x_ref, v_ref, cp, N)
    x_old = work[4]
    for i in range(x.shape[0]):
        x_old[i] = x[i]
    u = work[3, :3]
    _plant_step(x, cs, F_L, pk, J, kk, d, Phi, G0, G1, cp, u, work[0], work[1],
                work[2], work[3, 3:])
    _record(rec, x, x_old, cs, u, x_ref, F_L, pk, J, cp, N)
    return _diverged(x, cp, N)


@njit(cache=True)
def _run(k0, n, x, cs, xr, vr, F, pk, J, kk, d, Phi, G0, G1, cp, rec):
    """Run ``n`` steps from step index ``k0``; returns the index of divergence or -1."""
    work = np.zeros((5, max(x.shape[0], 3 + x.shape[0])))
    for i in range(n):
        if axis_step(k0 + i, x, cs, xr[i], vr[i], F[i], pk, J, kk, d, Phi, G0, G1,
                     cp, work, rec[i]):
            return i
    return -1


# ------------------------------------------------------------------ Python side
def discretise(A: np.ndarray, dt: float):
    """``Phi = e^{A dt}``, ``G0 = int_0^dt e^{As} ds``, ``G1 = int_0^dt e^{A(dt-s)} s ds``.

    One block-triangular matrix exponential (Van Loan, *IEEE TAC* 23 (1978) 395-404).
    Memoised on the bytes of ``A`` and ``dt`` (a pure function; ~5 ms per axis, which every
    run of a study with the same axes would pay again); returns fresh copies.
    """
    A = np.ascontiguousarray(A, dtype=np.float64)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"discretise: A must be square, got shape {A.shape}")
    return tuple(m.copy() for m in _discretise(A.tobytes(), A.shape[0], float(dt)))


@functools.lru_cache(maxsize=128)
def _discretise(a_bytes: bytes, n: int, dt: float):
    A = np.frombuffer(a_bytes, dtype=np.float64).reshape(n, n)
    M = np.zeros((3 * n, 3 * n))
    M[:n, :n] = A
    M[:n, n:2 * n] = np.eye(n)
    M[n:2 * n, 2 * n:] = np.eye(n)
    E = scipy.linalg.expm(M * dt)
    out = E[:n, :n].copy(), E[:n, n:2 * n].copy(), E[:n, 2 * n:].copy()
    for m in out:
        m.flags.writeable = False
    return out


@dataclass
class DriveModel:
    """A controlled axis ready to step: packed plant, discretisation, controller vector.

    Build with :func:`drive_model`. ``x`` and ``cs`` are the plant and controller states
    (mutated by :meth:`run`); :meth:`reset` restores the initial ones.
    """

    axis: Axis
    gains: CascadeGains
    plant: AxisPlant
    dt: float
    A0: np.ndarray
    B0: np.ndarray
    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    cp: np.ndarray
    x: np.ndarray
    cs: np.ndarray
    k: int = 0

    def __repr__(self) -> str:
        g = self.gains
        return (f"DriveModel(axis {self.axis.name!r}, {self.plant.n_states} plant states, dt "
                f"{self.dt * 1e3:g} ms, at step {self.k}, K_v {g.kv:.4g} 1/s, K_p {g.kp:.4g} "
                f"N m s/rad, T_i {g.ti * 1e3:.4g} ms)")

    @property
    def names(self) -> list[str]:
        return signal_names(self.plant.chain.names)

    @property
    def n_rec(self) -> int:
        return 2 * self.plant.n_mass + N_EXTRA

    def kernel_args(self):
        """The flat arrays :func:`axis_step` takes after ``(k, x, cs, x_ref, v_ref, F_L)``."""
        P = self.plant
        return (P.pk, P.J, P.k, P.d, self.Phi, self.G0, self.G1, self.cp)

    def set_initial(self, x_ref0: float = 0.0, v0: float = 0.0, F_L0: float = 0.0,
                    steady: bool | None = None) -> None:
        """Initial state: at rest at ``x_ref0`` or in steady motion at speed ``v0``."""
        self.x, self.cs = initial_state(self, x_ref0, v0, F_L0,
                                        steady=(v0 != 0.0) if steady is None else steady)
        self.k = 0

    def run(self, x_ref, v_ref, F_L, out=None) -> tuple[np.ndarray, int]:
        """Run ``len(x_ref)`` steps; returns (recorded rows, index of divergence or -1)."""
        n = len(x_ref)
        rec = np.zeros((n, self.n_rec)) if out is None else out
        bad = _run(self.k, n, self.x, self.cs, np.ascontiguousarray(x_ref, float),
                   np.ascontiguousarray(v_ref, float), np.ascontiguousarray(F_L, float),
                   *self.kernel_args(), rec)
        self.k += n if bad < 0 else bad + 1
        return rec, bad

    @property
    def x_table(self) -> float:
        """Current table position ``r theta_table``, m (the TCP of this axis)."""
        return float(self.cp[CP_r] * self.x[self.plant.i_table])

    def state_dict(self) -> dict[str, float]:
        return dict(zip(self.plant.state_names, self.x.tolist(), strict=False))


def controller_vector(axis: Axis, gains: CascadeGains, dt: float) -> np.ndarray:
    """Pack gains, limits and sampling of the cascade for the compiled controller."""
    c, m, lim = axis.control, axis.motor, axis.limits
    cp = np.zeros(CP_SIZE + _dist.DP_SIZE)  # disturbance block last (disturbances.pack)
    cp[CP_nc], cp[CP_ns], cp[CP_np] = controller_ratios(axis, dt)
    cp[CP_kv], cp[CP_kp], cp[CP_ti] = gains.kv, gains.kp, gains.ti
    cp[CP_kpi], cp[CP_tii] = gains.kp_i, gains.ti_i
    cp[CP_r], cp[CP_kT] = axis.r, m.k_T
    cp[CP_imax], cp[CP_Mmax], cp[CP_umax] = lim.i_max, m.k_T * lim.i_max, lim.u_max
    cp[CP_kffv] = c.kff_v
    cp[CP_Tc], cp[CP_Ts], cp[CP_Tp] = c.T_current, c.T_speed, c.T_position
    cp[CP_alpha] = 1.0 if c.T_speed_filter == 0 else 1.0 - math.exp(-c.T_speed / c.T_speed_filter)
    cp[CP_delay] = c.delay_samples
    cp[CP_fbtab] = 1.0 if c.position_feedback == "table" else 0.0
    cp[CP_p], cp[CP_Ld], cp[CP_Lq], cp[CP_psi] = m.pole_pairs, m.L_d, m.L_q, m.psi_pm
    cp[CP_dt] = dt
    # runaway bound: 3x the speed at which the back-EMF alone reaches the voltage limit
    cp[CP_wmax] = 3.0 * lim.u_max / (m.pole_pairs * m.psi_pm)
    cp[CP_speed_mode] = 0.0
    coef = discrete_coefficients(axis.filters, c.T_speed)
    cp[CP_nfilt] = len(coef)
    cp[CP_FILT:CP_FILT + coef.size] = coef.ravel()
    return cp


#: Largest slope*dt of the explicitly (ETD2) treated friction regularisation that is stable.
#: Most steps simulate_axis accepts (the record of 50 M steps is already ~9 GB).
_MAX_STEPS = 50_000_000

FRICTION_STIFFNESS_LIMIT = 1.8


def controller_ratios(axis: Axis, dt: float) -> tuple[int, int, int]:
    """Steps per sample of the current, speed and position controllers at step ``dt``.

    Raises
    ------
    ParameterError
        (key ``control.<period>``) if a period is not an integer multiple of ``dt``, if the
        periods are not ordered ``T_current <= T_speed <= T_position`` (an inner loop samples
        at least as often as the one around it), or ``delay_samples > MAX_DELAY``.
    """
    c = axis.control
    out = []
    for name in ("T_current", "T_speed", "T_position"):
        T = getattr(c, name)
        n = round(T / dt)
        if n < 1 or abs(n * dt - T) > 1e-9 * T:
            raise ParameterError(None, f"control.{name}",
                                 f"{T:g} s is not an integer multiple of the step dt = {dt:g} s"
                                 f" (the controller samples every n steps); use a dt that "
                                 f"divides it, e.g. {T / math.ceil(T / dt - 1e-9):g} s")
        out.append(n)
    if not c.T_current <= c.T_speed <= c.T_position:
        raise ParameterError(None, "control", "periods must be ordered T_current <= T_speed "
                             f"<= T_position, got {c.T_current:g}, {c.T_speed:g}, "
                             f"{c.T_position:g} s")
    if c.delay_samples > MAX_DELAY:
        raise ParameterError(None, "control.delay_samples",
                             f"{c.delay_samples} > {MAX_DELAY} (largest supported delay)")
    return out[0], out[1], out[2]


def friction_stiffness(plant, dt: float) -> float:
    """``max |slope| dt`` of the regularised Coulomb friction at standstill: the explicit
    (ETD2) treatment is stable below :data:`FRICTION_STIFFNESS_LIMIT` (diagonal of
    ``A_friction - A_0``, eqs. 16-17 linearised at v = 0)."""
    A0, _ = linear_matrices(plant, friction=False)
    A_f, _ = linear_matrices(plant, friction=True)
    return float(np.max(np.abs(np.diag(A_f - A0))) * dt)


def check_step(axis: Axis, dt: float, rigid: bool = False) -> None:
    """All checks of the fixed step ``dt`` against an axis: controller periods
    (:func:`controller_ratios`) and the friction-regularisation stability limit.

    Raises
    ------
    ParameterError
        With the key of the axis parameter (``control.T_speed``, ``table.v_friction``);
        ``file`` is ``"<python>"`` -- callers that know the files re-raise with them.
        ``dt`` itself is the caller's to check (a finite number > 0 s).
    """
    controller_ratios(axis, dt)
    stiff = friction_stiffness(axis_plant(axis, rigid=rigid), dt)
    if stiff > FRICTION_STIFFNESS_LIMIT:
        f = stiff / FRICTION_STIFFNESS_LIMIT
        raise ParameterError(None, "table.v_friction",
                             f"friction regularisation too stiff for dt = {dt:g} s (slope*dt = "
                             f"{stiff:.3g} > {FRICTION_STIFFNESS_LIMIT}): raise v_friction to "
                             f">= {axis.table.v_friction * f:.3g} m/s or reduce dt to <= "
                             f"{dt / f:.3g} s")


def drive_model(axis: Axis, gains: CascadeGains | None = None, dt: float = 1e-4,
                rigid: bool = False, mode: str = "position", disturbances=None,
                axis_index: int = 0) -> DriveModel:
    """Assemble the discrete nonlinear axis (module docstring) for fixed step ``dt``.

    ``disturbances`` (:class:`cascade_tune.disturbances.Disturbances`) switches on the
    encoder, current-sensor and torque-ripple models of this axis; ``axis_index`` makes its
    random stream differ from the other axis'.

    ``mode="speed"`` opens the position loop: the set-point input is then the motor speed
    reference ``omega*`` in rad/s (a speed-controlled drive; used for speed-loop FRFs).
    ``mode="torque"`` opens the speed loop too: the set-point is the torque ``M*`` in N m
    (clamped to ``k_T i_max``; a torque-controlled drive, for mechanical FRFs).

    Raises
    ------
    ParameterError
        (a ValueError) A controller period that is not an integer multiple of ``dt``, or a
        friction regularisation too stiff for the explicit treatment at this ``dt``
        (:func:`check_step`).
    """
    dt = check_number("drive_model", "dt", dt, gt=0, unit="s")
    gains = gains or axis.gains
    plant = axis_plant(axis, rigid=rigid)
    A0, B0 = linear_matrices(plant, friction=False)
    # the friction slope at standstill is treated explicitly (ETD2): keep it stable
    stiff = friction_stiffness(plant, dt)
    if stiff > FRICTION_STIFFNESS_LIMIT:
        check_step(axis, dt, rigid=rigid)  # raises with the keys and the remedy
    Phi, G0, G1 = discretise(A0, dt)
    if mode not in DRIVE_MODES:
        raise ArgumentError("drive_model", "mode", f"must be one of {DRIVE_MODES}, got {mode!r}")
    cp = controller_vector(axis, gains, dt)
    cp[CP_speed_mode] = float(DRIVE_MODES.index(mode))
    cp[-_dist.DP_SIZE:] = _dist.pack(disturbances, axis.motor.k_T, axis_index)
    dm = DriveModel(axis=axis, gains=gains, plant=plant, dt=dt, A0=A0, B0=B0, Phi=Phi, G0=G0,
                    G1=G1, cp=cp, x=np.zeros(plant.n_states), cs=np.zeros(CS_SIZE))
    dm.set_initial()
    return dm


def initial_state(dm: DriveModel, x_ref0: float, v0: float, F_L0: float, steady: bool):
    """Plant and controller states at rest at ``x_ref0`` or in steady motion at ``v0``.

    Steady motion (type-1 position loop): following error ``e_x = v (1 - k_ffv) / K_v``, all
    inertias at ``v/r``, springs twisted by the transmitted friction, integrators holding the
    steady torque and voltages (so the run starts without a transient).
    """
    P, cp = dm.plant, dm.cp
    N, r = P.n_mass, cp[CP_r]
    cs = np.zeros(CS_SIZE)
    if cp[CP_speed_mode] > 1.5:  # set-point is M*: x_ref0 is a torque; motion from v0
        x_ref0 = 0.0
    elif cp[CP_speed_mode] > 0.5:  # set-point is omega*: x_ref0 is the speed
        v0, x_ref0 = x_ref0 * r, 0.0
        steady = v0 != 0.0
    if not steady:
        x = np.zeros(P.n_states)
        x[2:2 + N] = x_ref0 / r
        return x, cs
    op = operating_point(P, v0, F_L0)
    x = op.x.copy()
    ex = v0 * (1.0 - cp[CP_kffv]) / cp[CP_kv]
    i_fb = 2 + N - 1 if cp[CP_fbtab] > 0.5 else 2
    x[2:2 + N] += (x_ref0 - ex) / r - x[i_fb]
    w = v0 / r
    m = dm.axis.motor
    cs[CS_ex], cs[CS_wref], cs[CS_wf] = ex, w, w
    cs[CS_Mref] = op.torque
    nf = int(cp[CP_nfilt])
    coef = cp[CP_FILT:CP_FILT + COEF_PER_SECTION * nf].reshape(nf, COEF_PER_SECTION)
    cs[CS_FILT:CS_FILT + 2 * nf] = steady_state(coef, op.torque).ravel()
    cs[CS_Iw] = op.torque * cp[CP_ti] / cp[CP_kp]
    i_q = op.torque / cp[CP_kT]
    cs[CS_iqref] = i_q
    cs[CS_Iq] = m.R_s * i_q * cp[CP_tii] / cp[CP_kpi]
    u_d, u_q = op.u[0], op.u[1]
    cs[CS_ud], cs[CS_uq] = u_d, u_q
    nd = int(cp[CP_delay])
    p, Tc = cp[CP_p], cp[CP_Tc]
    th_now = p * x[2]
    we = p * w
    for j in range(nd + 1):  # j samples ago (j = nd: the value being applied now)
        th = th_now - we * j * Tc + we * (nd + 0.5) * Tc
        ua = math.cos(th) * u_d - math.sin(th) * u_q
        ub = math.sin(th) * u_d + math.cos(th) * u_q
        if j == nd:
            cs[CS_ua], cs[CS_ub] = ua, ub
        else:  # buffer oldest first: slot 0 was computed nd-1 samples ago
            slot = nd - 1 - j
            cs[CS_BUF + 2 * slot], cs[CS_BUF + 2 * slot + 1] = ua, ub
    return x, cs


def _as_series(value, t: np.ndarray, name: str, function: str = "simulate_axis",
               bound=None) -> np.ndarray:
    """A signal argument (number, one value per step, or a function of t) as an array;
    ``bound``: a row of :data:`cascade_tune.plausible.PLAUSIBLE` its magnitude must keep."""
    try:
        if value is None:
            return np.zeros_like(t)
        if callable(value):
            out = np.asarray(np.vectorize(value, otypes=[float])(t), float)
        elif np.ndim(value) == 0:
            out = np.full_like(t, float(value))
        else:
            out = np.asarray(value, float)
    except (TypeError, ValueError) as e:
        raise ArgumentError(function, name, f"must be a number, an array of {t.shape[0]} "
                            f"values or a function of t ({e})") from None
    if out.shape != t.shape:
        raise ArgumentError(function, name, f"expected {t.shape[0]} samples (one per step), "
                            f"got shape {out.shape}")
    if not np.all(np.isfinite(out)):
        raise ArgumentError(function, name, "contains non-finite values")
    if bound is not None and out.size and np.abs(out).max() > bound[1]:
        raise ArgumentError(function, name, f"reaches {np.abs(out).max():.3g} {bound[2]}, not a "
                            f"plausible {bound[3]} (|value| <= {bound[1]:g} {bound[2]}; "
                            "cascade_tune.plausible)")
    return out


def simulate_axis(
    axis: Axis,
    gains: CascadeGains | None = None,
    t_end: float = 1.0,
    dt: float = 1e-4,
    setpoint=0.0,
    load_force=None,
    velocity=None,
    *,
    steady_start: bool | None = None,
    rigid: bool = False,
    mode: str = "position",
    disturbances=None,
    chunk: int = 20000,
) -> SimResult:
    """Simulate one controlled feed axis at fixed step ``dt``.

    Parameters
    ----------
    axis : Axis
    gains : CascadeGains, optional
        Default ``axis.gains``.
    t_end, dt : float
        Duration and fixed step, s.
    setpoint : float, array or callable
        Table position set-point x*(t), m (array: one value per step ``t_k = k dt``); with
        ``mode="speed"`` the motor speed set-point (rad/s), with ``mode="torque"`` the
        torque set-point M*(t) (N m).
    load_force : float, array or callable, optional
        Process force on the moved part in the axis direction, N.
    velocity : float, array or callable, optional
        Velocity set-point v*(t) for feed-forward and the initial state; default the
        numerical derivative of ``setpoint``.
    steady_start : bool, optional
        Start in steady motion at ``v*(0)`` instead of at rest. Default: only when
        ``velocity`` is given and ``v*(0) != 0`` (a numerically differentiated step is never
        taken for a motion).
    mode : {"position", "speed", "torque"}
        Which loops are closed (:func:`drive_model`). In the speed and torque modes
        ``velocity`` defaults to zero; a torque-controlled run with ``velocity=v0`` starts in
        steady motion at ``v0`` (the set-point must then hold the friction torque).
    disturbances : Disturbances, optional
        Encoder, current-sensor and torque-ripple models (:mod:`cascade_tune.disturbances`).

    Returns
    -------
    SimResult
        Signals ``x_<mass>``, ``omega_<mass>``, ``i_d``, ``i_q``, ``u_d``, ``u_q``, ``M_M``,
        ``a_table``, ``e_x``, ``omega_ref``, ``M_ref``, ``i_q_ref``, ``x_ref``, ``F_L``,
        ``x_table``, ``v_table``, and the controller integrators ``I_w`` (speed PI,
        rad), ``I_d``, ``I_q`` (current PIs, A s).

    Raises
    ------
    SimulationDiverged
        With the time, the state and ``.partial`` (the result up to there).
    """
    fn = "simulate_axis"
    check_instance(fn, "axis", axis, Axis)
    if gains is not None:
        check_instance(fn, "gains", gains, CascadeGains)
    dt = check_number(fn, "dt", dt, gt=0, unit="s")
    t_end = check_number(fn, "t_end", t_end, gt=0, unit="s")
    chunk = check_integer(fn, "chunk", chunk, ge=1)
    if not t_end / dt <= _MAX_STEPS:
        raise ArgumentError(fn, "t_end", f"{t_end:g} s at dt = {dt:g} s is {t_end / dt:.3g} "
                            f"steps (more than {_MAX_STEPS:.0e}; the record alone would not "
                            "fit in memory)")
    n = round(t_end / dt)
    if n < 1:
        raise ArgumentError(fn, "t_end", f"{t_end} s is shorter than one step dt = {dt} s")
    t = np.arange(n) * dt
    xr = _as_series(setpoint, t, "setpoint", bound=plausible_range("m"))
    if velocity is not None:
        vr = _as_series(velocity, t, "velocity", bound=plausible_range("m/s"))
    else:
        vr = np.gradient(xr, dt) if mode == "position" else np.zeros_like(t)
    F = _as_series(load_force, t, "load_force")
    dm = drive_model(axis, gains, dt, rigid=rigid, mode=mode, disturbances=disturbances)
    if steady_start is None:
        steady_start = velocity is not None and vr[0] != 0.0
    dm.set_initial(xr[0], vr[0] if steady_start else 0.0, F[0], steady=steady_start)
    rec = np.zeros((n, dm.n_rec))
    done = 0
    bad = -1
    try:
        while done < n and bad < 0:
            m = min(chunk, n - done)
            _, bad = dm.run(xr[done:done + m], vr[done:done + m], F[done:done + m],
                            out=rec[done:done + m])
            done += m if bad < 0 else bad + 1
    except KeyboardInterrupt:
        pass
    result = _make_result(dm, t, rec, done, complete=(done == n and bad < 0))
    if bad >= 0:
        raise SimulationDiverged(done * dt, dm.state_dict(), "state non-finite or beyond "
                                 "20 i_max / 3x the voltage-limited speed", result)
    return result


def _make_result(dm: DriveModel, t, rec, n_done: int, complete: bool) -> SimResult:
    names = dm.names
    units = {nm: ("m" if nm.startswith("x_") else "rad/s" if nm.startswith("omega") else "")
             for nm in names}
    units.update({"i_d": "A", "i_q": "A", "u_d": "V", "u_q": "V", "M_M": "N m",
                  "a_table": "m/s^2", "e_x": "m", "M_ref": "N m", "i_q_ref": "A", "F_L": "N",
                  "v_table": "m/s", "I_w": "rad", "I_d": "A s", "I_q": "A s"})
    sig = {nm: rec[:n_done, j].copy() for j, nm in enumerate(names)}
    meta = {"axis": dm.axis.name, "dt": dm.dt, "complete": complete,
            "gains": {k: getattr(dm.gains, k) for k in GAIN_KEYS}}
    return SimResult(t=t[:n_done].copy(), signals=sig, units=units, meta=meta)
