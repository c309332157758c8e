"""The continuous-time nonlinear plant of one feed axis: PMSM (dq) + torsional chain + loads.

This module writes the axis physics once, in the compiled right-hand side
:func:`_derivative` (which calls the motor equations of :mod:`cascade_tune.motor`). Everything
else is derived from it, nothing is typed again:

* the python-control ``nlsys`` (:func:`axis_nlsys`) calls it;
* its Jacobian (:func:`linear_matrices`, used by :mod:`cascade_tune.linear` and, at
  standstill without Coulomb friction, as the linear part ``A0, B0`` that the drive
  discretises exactly) is the **complex-step derivative** of the same kernel: ``f`` is
  analytic (polynomials and ``tanh``), so ``Im f(x + i h e_j) / h`` is exact to round-off
  for any tiny ``h`` -- no finite-difference step to tune, and no hand-derived Jacobian to
  keep consistent. (Automatic differentiation would need a new dependency; a symbolic build
  step a generated file to keep in sync.) The kernel's Python function runs it, on a 2-D
  complex array that holds every step at once (:func:`cascade_tune._jit.interpreted`: no
  complex signature to compile). A test compares it with ``control.linearize``;
* the discrete drive step (:func:`cascade_tune.drive._plant_step`) evaluates ``f`` itself and
  never the remainder ``f - A0 x - B0 u`` explicitly;
* the steady state (:func:`operating_point`) is the root of ``f``'s current and speed rows.

State ``x = [i_d, i_q, theta_0 .. theta_{N-1}, omega_0 .. omega_{N-1}]`` (currents in A,
mechanical angles of the chain's inertias in rad, speeds in rad/s; inertia 0 is the motor
rotor, the last is the table reflected through the lead). Input ``u = [u_d, u_q, F_L]``:
dq voltages (V) and the process force on the moved part in the axis direction (N).

Equations:

* motor: paper eqs. 6-12 with the corrected torque (:mod:`cascade_tune.motor`);
* chain: ``J_i domega_i/dt = sum of spring/damper torques`` (:mod:`cascade_tune.mechanics`);
* load (paper eqs. 15-17): on the table inertia ``(r/eta) (F_L - F_guide)`` with the guide
  friction ``F_guide = mu m g sgn(v) + c_v v`` (eq. 16) and ``r = P/(2 pi)``; the preload and
  bearing torques ``M_P + M_F`` (eq. 17) act on the screw as Coulomb friction
  ``(M_P + M_F) sgn(omega_screw)``. ``sgn`` is regularised, ``tanh(v / v_friction)``.

The paper applies eq. 15 with ``1/eta`` regardless of the direction of power flow; so do we
(conservative, and linear in ``F_L``).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np
from numba import types
from numba.extending import overload

from ._jit import interpreted, njit
from .mechanics import Chain, axis_chain
from .motor import _di_dq, _torque
from .params import G_GRAVITY, Axis

__all__ = [
    "AxisPlant",
    "axis_plant",
    "linear_matrices",
    "axis_nlsys",
    "OperatingPoint",
    "operating_point",
    "PK",
    "derivative",
    "output_matrices",
    "SIGNAL_NAMES",
]


# Indices into the packed scalar parameter vector ``pk`` of the compiled kernels
# (module-level ints: numba freezes them as constants).
(PK_R_s, PK_L_d, PK_L_q, PK_psi_pm, PK_p, PK_B, PK_r, PK_eta, PK_F_c, PK_c_v, PK_v_f, PK_M_PF,
 PK_i_screw, PK_i_table, PK_r_eta) = range(15)
PK_SIZE = 15


class PK:
    """Indices into the packed parameter vector ``pk`` (Python-side names)."""

    R_s, L_d, L_q, psi_pm, p, B, r, eta, F_c, c_v, v_f, M_PF, i_screw, i_table, r_eta = range(15)
    size = PK_SIZE


@dataclass(frozen=True)
class AxisPlant:
    """Flat-array form of an axis for compiled kernels (built by :func:`axis_plant`).

    Attributes
    ----------
    axis : Axis
    chain : Chain
    pk : ndarray
        Packed scalars, indexed by :class:`PK`.
    J, k, d : ndarray
        Chain inertias, springs, dampers.
    """

    axis: Axis
    chain: Chain
    pk: np.ndarray
    J: np.ndarray
    k: np.ndarray
    d: np.ndarray

    @property
    def n_mass(self) -> int:
        return self.chain.n

    @property
    def n_states(self) -> int:
        return 2 + 2 * self.chain.n

    @property
    def state_names(self) -> list[str]:
        names = self.chain.names
        return ["i_d", "i_q"] + [f"theta_{n}" for n in names] + [f"omega_{n}" for n in names]

    @property
    def i_table(self) -> int:
        """State index of the table angle."""
        return 2 + self.chain.n - 1

    @property
    def i_motor_angle(self) -> int:
        return 2

    @property
    def i_motor_speed(self) -> int:
        return 2 + self.chain.n


def axis_plant(axis: Axis, rigid: bool = False) -> AxisPlant:
    """Pack an :class:`Axis` for the compiled plant kernels."""
    chain = axis_chain(axis, rigid=rigid)
    m, s, t = axis.motor, axis.screw, axis.table
    pk = np.zeros(PK.size)
    pk[PK.R_s], pk[PK.L_d], pk[PK.L_q], pk[PK.psi_pm] = m.R_s, m.L_d, m.L_q, m.psi_pm
    pk[PK.p], pk[PK.B], pk[PK.r], pk[PK.eta] = m.pole_pairs, m.B, axis.r, s.efficiency
    pk[PK.F_c] = t.mu * t.mass * G_GRAVITY
    pk[PK.c_v], pk[PK.v_f] = t.viscous, t.v_friction
    pk[PK.M_PF] = s.preload_torque + s.bearing_torque
    pk[PK.i_screw] = 0 if rigid else 1
    pk[PK.i_table] = chain.n - 1
    pk[PK.r_eta] = axis.r / s.efficiency
    return AxisPlant(
        axis=axis, chain=chain, pk=pk,
        J=np.array(chain.J), k=np.array(chain.k), d=np.array(chain.d),
    )


@njit(cache=True, inline="always")
def _tanh_real(x):
    """``tanh x = sign x · expm1(2|x|) / (expm1(2|x|) + 2)`` for ``|x| <= 20``, ``sign x``
    beyond (where ``1 - |tanh x| < 1e-17``): odd, within 4e-16 of libm's ``tanh`` and 16 vs
    27 ns per call in a loop; the drive step takes four per axis and step (the friction of
    :func:`_derivative`)."""
    a = abs(x)
    if a > 20.0:
        return math.copysign(1.0, x)
    e = math.expm1(2.0 * a)
    return math.copysign(e / (e + 2.0), x)


def _tanh(z):
    """``tanh`` of a real or complex scalar, usable inside the kernels.

    In compiled code the real version is :func:`_tanh_real` and the complex one
    ``cmath.tanh`` (numba's ``np.tanh`` drops the tiny imaginary part of a complex step and
    overflows to NaN for large real parts), so :func:`_derivative` runs on both. In Python
    an array goes to numpy's ``tanh`` (C99 ``ctanh``: ``Im tanh(a + ib) = tan b / (1 +
    (1 + tan^2 b) sinh^2 a)``, exact for a tiny ``b`` at any ``a``), the batched complex step.
    """
    if isinstance(z, np.ndarray):
        return np.tanh(z)
    return cmath.tanh(z) if isinstance(z, complex) else _tanh_real.py_func(z)


@overload(_tanh)
def _tanh_overload(z):
    if isinstance(z, types.Complex):
        return lambda z: cmath.tanh(z)
    return lambda z: _tanh_real(z)


@njit(cache=True, inline="always")
def _derivative(x, u, pk, J, k, d, out):
    """``dx/dt = f(x, u)`` of the axis plant (module docstring), written into ``out``.

    The one definition of the axis physics. It is analytic in ``x`` and ``u`` (``tanh``, no
    ``abs`` or branches on the state), so it also runs on complex arrays: that is how the
    exact Jacobian is obtained (:func:`linear_matrices`). Inlined into its callers
    (``inline="always"``, as the motor kernels): the drive step calls it twice per step and a
    call costs more than its arithmetic.
    """
    N = J.shape[0]
    p = pk[PK_p]
    w_m = x[2 + N]
    di_d, di_q = _di_dq(pk[PK_R_s], pk[PK_L_d], pk[PK_L_q], pk[PK_psi_pm], p,
                        x[0], x[1], w_m, u[0], u[1])
    out[0] = di_d
    out[1] = di_q
    for i in range(N):
        out[2 + i] = x[2 + N + i]
        out[2 + N + i] = 0.0
    out[2 + N] = _torque(p, pk[PK_L_d], pk[PK_L_q], pk[PK_psi_pm], x[0], x[1]) - pk[PK_B] * w_m
    for i in range(N - 1):
        t = k[i] * (x[2 + i] - x[3 + i]) + d[i] * (x[2 + N + i] - x[3 + N + i])
        out[2 + N + i] -= t
        out[3 + N + i] += t
    r = pk[PK_r]
    v_f = pk[PK_v_f]
    it = int(pk[PK_i_table])
    v = r * x[2 + N + it]
    out[2 + N + it] += pk[PK_r_eta] * (u[2] - pk[PK_F_c] * _tanh(v / v_f) - pk[PK_c_v] * v)
    i_s = int(pk[PK_i_screw])
    out[2 + N + i_s] -= pk[PK_M_PF] * _tanh(r * x[2 + N + i_s] / v_f)
    for i in range(N):
        out[2 + N + i] /= J[i]


def derivative(plant: AxisPlant, x, u) -> np.ndarray:
    """``dx/dt`` of the axis plant: the kernel :func:`_derivative`, run by the interpreter
    (:func:`cascade_tune._jit.interpreted`; ~10 µs a call, and no compile of a stand-alone
    version, ~1 s, in each process that finds an operating point)."""
    out = np.empty(plant.n_states)
    interpreted(_derivative)(np.asarray(x, float), np.asarray(u, float), plant.pk, plant.J,
                             plant.k, plant.d, out)
    return out


#: Imaginary step of the complex-step derivative. Any tiny value works: the derivative is the
#: imaginary part over the step, with no difference of nearly equal numbers (Squire & Trapp,
#: *SIAM Review* 40 (1998) 110-112; Martins, Sturdza & Alonso, *ACM TOMS* 29 (2003) 245-262).
_H_CS = 1e-30


def _complex_step(fun, x0, n_out: int) -> np.ndarray:
    """Jacobian ``d fun / d x`` at real ``x0`` by the complex step, ``Im f(x + ih e_j) / h``.

    Exact to round-off for a function analytic in ``x`` (error ``O(h^2)`` with ``h = 1e-30``),
    unlike a finite difference, whose step trades truncation against cancellation.
    ``fun(z, out)`` writes its ``n_out`` complex values into ``out``; it is called once, on
    all the steps at the same time: column ``j`` of the 2-D ``z`` is ``x0 + ih e_j``, and
    ``out`` has a column per step (``fun`` written element-wise, as the kernels are, runs on
    such arrays in Python: :func:`cascade_tune._jit.interpreted`).
    """
    x0 = np.asarray(x0, float)
    z = x0[:, None] + 1j * _H_CS * np.eye(x0.size)
    out = np.empty((n_out, x0.size), complex)
    fun(z, out)
    return out.imag / _H_CS


def linear_matrices(plant: AxisPlant, x0=None, friction: bool = True):
    """Exact Jacobian ``(A, B)`` of :func:`_derivative` at the state ``x0``.

    Derived from :func:`_derivative` itself by the complex step (:func:`_complex_step`),
    so a change of the plant equations changes the linear models with it; the cross-check
    against ``control.linearize`` (finite differences of :func:`axis_nlsys`) is a test.
    ``f`` is affine in ``u`` with constant coefficients, so ``A`` and ``B`` do not depend on
    the input.

    Parameters
    ----------
    plant : AxisPlant
    x0 : array_like, optional
        Operating point (default: the origin, i.e. standstill and zero current).
    friction : bool
        Include the slope of the regularised Coulomb friction (``True``: exact Jacobian; at
        standstill it is the large ``F_c / v_friction``, at constant feed nearly zero).
        ``False``: the Jacobian of the same equations with the Coulomb amplitudes ``F_c``
        and ``M_P + M_F`` set to zero; at the origin this is the linear part ``A0, B0``
        that the drive discretises exactly.

    Returns
    -------
    A : ndarray, (n, n)
    B : ndarray, (n, 3)
        Inputs ``u_d, u_q, F_L``.
    """
    n = plant.n_states
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, float)
    pk = plant.pk
    if not friction:
        pk = pk.copy()
        pk[PK.F_c] = pk[PK.M_PF] = 0.0
    J, k, d = plant.J, plant.k, plant.d
    xu = np.concatenate([x0, np.zeros(3)])
    f = interpreted(_derivative)  # on complex 2-D arrays: no complex signature compiled
    Jac = _complex_step(lambda z, out: f(z[:n], z[n:], pk, J, k, d, out), xu, n)
    return Jac[:, :n], Jac[:, n:]


@dataclass(frozen=True)
class OperatingPoint:
    """Steady motion at constant table speed: state ``x``, input ``u`` and motor torque."""

    x: np.ndarray
    u: np.ndarray
    torque: float
    v: float


def operating_point(plant: AxisPlant, v: float, F_L: float = 0.0) -> OperatingPoint:
    """The steady state of the plant at constant table speed ``v`` (m/s), ``i_d = 0``.

    All inertias turn at ``omega = v / r`` and the current, the spring twists and the
    voltages are those that make the current and speed derivatives of :func:`_derivative`
    vanish (eqs. 6-11, 15-17 in steady state: the motor torque balances all losses, each
    spring carries the load torques downstream of it). With ``i_d = 0`` and the speeds fixed
    these rows are affine in the unknowns ``(i_q, theta_0 .. theta_{N-2}, u_d, u_q)``, so one
    Newton step with the exact Jacobian (:func:`linear_matrices`) solves them; the loop
    checks the residual. Angles are referred to a table angle of zero at ``t = 0``.
    """
    N = plant.n_mass
    n = plant.n_states
    w = v / plant.pk[PK.r]
    x = np.concatenate([np.zeros(2 + N), np.full(N, w)])
    u = np.array([0.0, 0.0, F_L])
    rows = np.r_[0, 1, 2 + N:n]                  # di/dt and domega/dt
    cols = np.r_[1, 2:2 + N - 1]                 # i_q and all angles but the table's
    for _ in range(5):
        A, B = linear_matrices(plant, x)
        res = derivative(plant, x, u)[rows]
        step = np.linalg.solve(np.hstack([A[np.ix_(rows, cols)], B[rows, :2]]), -res)
        x[cols] += step[:len(cols)]
        u[:2] += step[len(cols):]
        if np.all(np.abs(step) <= 1e-12 * (1.0 + np.abs(np.r_[x[cols], u[:2]]))):
            break
    else:
        raise ArithmeticError(f"operating_point: Newton did not converge at v = {v} m/s")
    M = _torque.py_func(plant.pk[PK.p], plant.pk[PK.L_d], plant.pk[PK.L_q],
                        plant.pk[PK.psi_pm], x[0], x[1])
    return OperatingPoint(x=x, u=u, torque=float(M), v=v)


#: Outputs of :func:`axis_nlsys` (and of :func:`_outputs`).
NLSYS_OUTPUTS = ("i_d", "i_q", "omega_m", "x_m", "x_t", "v_t", "M_M")

#: One name per signal of a feed axis: its label in the linear models (python-control signal
#: names, :mod:`cascade_tune.linear`) -> its name in a simulation result
#: (:func:`cascade_tune.simulate_axis`, ``"x."``/``"y."`` + name in a co-simulation). The
#: table position, speed and acceleration ``r theta_table``, ``r omega_table``, the motor angle
#: as a position ``r theta_motor`` and the motor speed; the electrical signals, the torque and
#: the load keep one name.
SIGNAL_NAMES = {
    "x_t": "x_table", "v_t": "v_table", "a_t": "a_table", "x_m": "x_motor",
    "omega_m": "omega_motor", "i_d": "i_d", "i_q": "i_q", "u_d": "u_d", "u_q": "u_q",
    "M_M": "M_M", "F_L": "F_L", "x_ref": "x_ref", "e_x": "e_x", "omega_ref": "omega_ref",
}


def _outputs(x, pk, N, y):
    """The measured signals of the plant (:data:`NLSYS_OUTPUTS`), written into ``y``.

    Motor-encoder position ``x_m = r theta_0``, table position and speed ``r theta_table``,
    ``r omega_table``, motor torque (corrected eq. 10). Analytic in ``x`` like
    :func:`_derivative` (its Jacobian :func:`output_matrices` is a complex step). Plain
    Python: the torque by ``_torque``'s Python function, the same formula, so that the
    complex step compiles no complex version of it (~1 s of a first linear model).
    """
    r = pk[PK.r]
    it = 2 + int(pk[PK.i_table])
    y[0] = x[0]
    y[1] = x[1]
    y[2] = x[2 + N]
    y[3] = r * x[2]
    y[4] = r * x[it]
    y[5] = r * x[it + N]
    y[6] = _torque.py_func(pk[PK.p], pk[PK.L_d], pk[PK.L_q], pk[PK.psi_pm], x[0], x[1])


def axis_nlsys(plant: AxisPlant, name: str = "axis_plant"):
    """The axis plant as a python-control ``NonlinearIOSystem`` with named signals.

    Inputs ``u_d, u_q, F_L``; outputs ``i_d, i_q, omega_m, x_m`` (motor-encoder position
    ``r theta_0``), ``x_t`` (table position ``r theta_table``), ``v_t``, ``M_M``
    (:func:`_outputs`). The right-hand side is :func:`_derivative`.
    """
    import control

    N = plant.n_mass

    def updfcn(t, x, u, params):
        return derivative(plant, x, u)

    def outfcn(t, x, u, params):
        y = np.empty(len(NLSYS_OUTPUTS))
        _outputs(np.asarray(x, float), plant.pk, N, y)
        return y

    return control.nlsys(
        updfcn, outfcn, name=name, states=plant.state_names,
        inputs=["u_d", "u_q", "F_L"], outputs=list(NLSYS_OUTPUTS),
    )


def output_matrices(plant: AxisPlant, x0=None):
    """``(C, D)`` of :func:`axis_nlsys`'s outputs, linearised at ``x0`` (complex step of
    :func:`_outputs`; the outputs do not depend on the input, ``D = 0``)."""
    n = plant.n_states
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, float)
    C = _complex_step(lambda z, y: _outputs(z, plant.pk, plant.n_mass, y), x0,
                      len(NLSYS_OUTPUTS))
    return C, np.zeros((len(NLSYS_OUTPUTS), 3))
