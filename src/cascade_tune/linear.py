"""Linear models of the cascade-controlled feed axis (python-control, named signals).

Every model here is built from the same parameters and the same equations as the nonlinear
drive: the motor + chain plant is :func:`cascade_tune.plant.linear_matrices` (the exact,
complex-step Jacobian of the nonlinear plant's right-hand side), never retyped; the controller
structure is the one of the discrete drive (:mod:`cascade_tune.drive`, docs/model.md §1)::

    position P     omega* = (K_v (x* - x_meas) + k_ff v*) / r,
                   x_meas = r theta_motor ("motor") or r theta_table ("table")
    speed PI       M* = K_p (e_w + 1/T_i int e_w),   e_w = omega* - omega_meas,
                   omega_meas = omega_motor / (1 + T_f s)            (T_f = T_speed_filter, 0: none)
    setpoint filt. M_f = F(s) M*   (cascaded second-order sections, cascade_tune.filters)
    torque/current i_q* = M_f / k_T,  i_d* = 0
    current PI     u* = K_p,i (e_i + 1/T_i,i int e_i) + u_ff        (d and q)
    decoupling     u_d,ff = -omega_e L_q i_q,   u_q,ff = omega_e (L_d i_d + psi_pm)
    inverter       u = u*(t - T_u)                                  (computation delay + ZOH)

Continuous approximation of the sampled controllers
---------------------------------------------------
Each sampled controller is replaced by its continuous equivalent plus the average delay of
sample-and-hold, half a sample period (e.g. Föllinger, *Regelungstechnik*, ch. 12; Schröder,
*Elektrische Antriebe - Regelung von Antriebssystemen*, 4th ed., Sect. 3.2):

* voltage (current loop):  ``T_u = delay_samples T_current + T_current / 2``
* torque set point (speed loop ZOH, sampled by the current loop):
  ``T_M = (T_speed - T_current) / 2`` (a held sequence of period ``T_speed`` read every
  ``T_current``; 0 when both loops run at the same instants: the current controller then sees
  the same sample sequence and no continuous signal sees the hold, whose delay is the
  converter's, in ``T_u``. Measured: with ``T_M = T_speed/2`` the drive's speed-loop phase led
  the model by ``omega T_speed/2``, 9 deg at 500 Hz)
* speed set point (position loop ZOH):  ``T_w = T_position / 2``

In state space each delay is a Padé approximant of order ``pade_order``
(:func:`delay_ss`); frequency-domain analyses (:meth:`LinearAxis.frd`, margins, the
compliance peak) use the exact ``exp(-s T)`` by closing the delays of the delay-free model as
a linear fractional transformation on the frequency grid (:func:`lft_delays`). The
approximation is good well below the Nyquist frequencies (5 kHz current/speed, 1.25 kHz
position with the shipped periods); above, the discrete drive aliases and the continuous model
does not. Limits (torque, voltage) and friction nonlinearities are outside a linear model.

Operating point
---------------
``operating_point=None`` linearises at standstill with zero current and *without* the slope of
the regularised Coulomb friction (``linear_matrices(friction=False)``): the model of an axis
in motion (at feed rates far above ``v_friction`` the slope ``F_c/v_f sech^2`` vanishes) with
the speed-dependent dq coupling of standstill. Pass an :class:`~cascade_tune.plant.OperatingPoint`
or a tuple ``(v, F_L)`` for the exact Jacobian at constant feed. The decoupling feed-forward is
linearised at the same point, so that it compensates the plant's back-EMF and dq coupling
(up to the delay ``T_u``), as in the drive.

Signals (names used by every model)
-----------------------------------
``x_ref v_ref e_x x_meas omega_star omega_ref e_w omega_meas M_star M_ref i_d_ref i_q_ref
e_i_d e_i_q u_d_pi u_q_pi u_d_ff u_q_ff u_d_star u_q_star u_d u_q F_L`` and the plant outputs
``i_d i_q omega_m x_m x_t v_t M_M a_t`` (:func:`plant_ss`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from types import MappingProxyType

import control as ct
import numpy as np

from .errors import ArgumentError, InputError, check_instance, check_integer, check_number
from .filters import section_arrays
from .filters import state_space as filter_state_space
from .freqresp import default_omega, lft, lft_delays, ss_frequency_response
from .margins import Margins, Resonance, is_stable, refined_peak, resonance_from_response
from .measured_plant import MECHANICAL_SIGNALS, electrical_ss, measured_mechanics
from .params import Axis, CascadeGains, ControllerConfig
from .plant import (
    NLSYS_OUTPUTS,
    PK,
    AxisPlant,
    OperatingPoint,
    axis_plant,
    linear_matrices,
    output_matrices,
)
from .plant import operating_point as _plant_operating_point

__all__ = [
    "LinearAxis",
    "linear_model",
    "EquivalentDelays",
    "equivalent_delays",
    "plant_ss",
    "rl_plant_ss",
    "motor_ss",
    "delay_ss",
    "pi_ss",
    "lag_ss",
    "setpoint_filter_ss",
]

#: Highest Padé order linear_model accepts (beyond ~10 the approximant is ill-conditioned).
_MAX_PADE = 20

PLANT_OUTPUTS = [*NLSYS_OUTPUTS, "a_t"]


# --------------------------------------------------------------------------------------------
# delays


@dataclass(frozen=True)
class EquivalentDelays:
    """Dead times replacing the sampling of each loop (module docstring), s.

    Attributes
    ----------
    voltage : float
        ``T_u = delay_samples T_current + T_current/2`` on the inverter voltage.
    torque : float
        ``T_M = (T_speed - T_current)/2`` on the torque (current) set point of the speed
        controller (module docstring).
    speed_ref : float
        ``T_w = T_position/2`` on the speed set point of the position controller.
    """

    voltage: float
    torque: float
    speed_ref: float


def equivalent_delays(control: ControllerConfig) -> EquivalentDelays:
    """Equivalent dead times of the sampled cascade (zero-order hold = T/2, + computation)."""
    return EquivalentDelays(
        voltage=control.delay_samples * control.T_current + 0.5 * control.T_current,
        torque=0.5 * max(control.T_speed - control.T_current, 0.0),
        speed_ref=0.5 * control.T_position,
    )


def _static(D, inputs, outputs, name) -> ct.StateSpace:
    D = np.atleast_2d(np.asarray(D, float))
    m, p = D.shape[1], D.shape[0]
    return ct.ss(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p, 0)), D,
                 inputs=inputs, outputs=outputs, name=name)


def delay_ss(T: float, order: int, inp: str, out: str, name: str) -> ct.StateSpace:
    """Dead time ``exp(-s T)`` as a Padé approximant of ``order`` (``ct.pade``), named.

    Realised for the unit delay and time-scaled (``A = A_1/T``, ``B = B_1/T``), which keeps
    the matrices well conditioned for the short delays of a drive. ``T = 0`` or
    ``order = 0``: a unit gain.
    """
    if T <= 0 or order <= 0:
        return _static([[1.0]], [inp], [out], name)
    num, den = ct.pade(1.0, order)
    s1 = ct.tf2ss(num, den)
    return ct.ss(s1.A / T, s1.B / T, s1.C, s1.D, inputs=[inp], outputs=[out],
                 states=[f"p{i}" for i in range(order)], name=name)


def pi_ss(kp: float, ti: float, inp: str, out: str, name: str) -> ct.StateSpace:
    """PI controller ``kp (1 + 1/(ti s))`` (parallel form of the drive), state ``z = int e``."""
    return ct.ss([[0.0]], [[1.0]], [[kp / ti]], [[kp]], inputs=[inp], outputs=[out],
                 states=["z"], name=name)


def setpoint_filter_ss(filters, inp: str, out: str, name: str) -> ct.StateSpace:
    """The current-setpoint filter (:func:`cascade_tune.filters.state_space`), named; no
    sections: a unit gain."""
    arrays = section_arrays(filters)
    if not len(arrays[0]):
        return _static([[1.0]], [inp], [out], name)
    A, B, C, D = (M[0] for M in filter_state_space(*(a[None] for a in arrays)))
    return ct.ss(A, B, C, D, inputs=[inp], outputs=[out],
                 states=[f"f{i}" for i in range(A.shape[0])], name=name)


def lag_ss(T: float, inp: str, out: str, name: str) -> ct.StateSpace:
    """First-order lag ``1/(1 + T s)`` (measurement filter); ``T = 0``: a unit gain."""
    if T <= 0:
        return _static([[1.0]], [inp], [out], name)
    return ct.ss([[-1.0 / T]], [[1.0 / T]], [[1.0]], [[0.0]], inputs=[inp], outputs=[out],
                 states=["y"], name=name)


# --------------------------------------------------------------------------------------------
# plant


def _x0(plant: AxisPlant, operating_point) -> tuple[np.ndarray, bool]:
    """State of linearisation and whether to use the friction slope (module docstring)."""
    if operating_point is None:
        return np.zeros(plant.n_states), False
    if isinstance(operating_point, OperatingPoint):
        op = operating_point
    else:
        if isinstance(operating_point, (str, bytes)) or np.ndim(operating_point) != 1 \
                or len(operating_point) != 2:
            raise ArgumentError("linear_model", "operating_point",
                                f"must be an OperatingPoint or (v, F_L), got {operating_point!r}")
        v, F_L = (check_number("linear_model", f"operating_point[{i}]", w)
                  for i, w in enumerate(operating_point))
        op = _plant_operating_point(plant, v, F_L)
    if len(op.x) != plant.n_states:
        raise InputError(f"operating point has {len(op.x)} states, the plant {plant.n_states} "
                         "(rigid and elastic variants differ)")
    return np.asarray(op.x, float), True


def plant_ss(plant: AxisPlant, x0=None, friction: bool = True,
             name: str = "plant") -> ct.StateSpace:
    """Motor + chain, linearised: ``(A, B)`` of :func:`~cascade_tune.plant.linear_matrices`.

    Inputs ``u_d, u_q, F_L``; outputs ``i_d, i_q, omega_m, x_m, x_t, v_t, M_M``
    (:func:`~cascade_tune.plant.output_matrices`) and the table acceleration
    ``a_t = r domega_table/dt`` (the row of ``A, B`` of the table speed, times ``r``).
    States as :attr:`AxisPlant.state_names`.
    """
    A, B = linear_matrices(plant, x0, friction=friction)
    C, D = output_matrices(plant, x0)
    r = plant.pk[PK.r]
    i_w = plant.i_table + plant.n_mass
    C = np.vstack([C, r * A[i_w]])
    D = np.vstack([D, r * B[i_w]])
    return ct.ss(A, B, C, D, inputs=["u_d", "u_q", "F_L"], outputs=PLANT_OUTPUTS,
                 states=plant.state_names, name=name)


def rl_plant_ss(plant: AxisPlant, x0=None, name: str = "rl") -> ct.StateSpace:
    """The dq RL plant at frozen speed: the electrical rows/columns of ``linear_matrices``.

    ``L di/dt = u - R i (+ omega_e L i coupling at the operating speed)``; the mechanics
    are held at the operating point (the design model of the current loop; in the cascade
    the full :func:`plant_ss` is used). Inputs ``u_d, u_q``; outputs ``i_d, i_q``.
    """
    A, B = linear_matrices(plant, x0, friction=False)
    return ct.ss(A[:2, :2], B[:2, :2], np.eye(2), np.zeros((2, 2)), inputs=["u_d", "u_q"],
                 outputs=["i_d", "i_q"], states=["i_d", "i_q"], name=name)


def motor_ss(axis: Axis, x0=None) -> ct.StateSpace:
    """The PMSM on its own rotor inertia, linearised, in the signals of ``motor.pmsm_nlsys``.

    Built with :func:`~cascade_tune.plant.linear_matrices` on a one-inertia plant of the
    rotor inertia ``J_m`` with the load input acting as a torque (``r = eta = 1``, no guide
    or screw friction): states ``i_d, i_q, omega_m, theta_m``; inputs ``u_d, u_q, M_L``
    (``M_L = -F_L``); outputs ``i_d, i_q, omega_m, theta_m, M_M``. ``x0`` in that order.
    """
    p = axis_plant(axis, rigid=True)
    pk = p.pk.copy()
    pk[PK.r] = pk[PK.eta] = pk[PK.r_eta] = 1.0
    pk[PK.F_c] = pk[PK.c_v] = pk[PK.M_PF] = 0.0
    pm = dataclasses.replace(p, pk=pk, J=np.array([axis.motor.J]))
    x0 = np.zeros(4) if x0 is None else np.asarray(x0, float)
    # plant order [i_d, i_q, theta, omega] <- motor order [i_d, i_q, omega, theta]
    perm = [0, 1, 3, 2]
    A, B = linear_matrices(pm, x0[perm], friction=False)
    A, B = A[np.ix_(perm, perm)], B[perm]
    B[:, 2] *= -1.0
    C, _ = output_matrices(pm, x0[perm])
    Cm = np.zeros((5, 4))
    Cm[0, 0] = Cm[1, 1] = Cm[2, 2] = Cm[3, 3] = 1.0
    Cm[4] = C[6][perm]
    return ct.ss(A, B, Cm, np.zeros((5, 3)), inputs=["u_d", "u_q", "M_L"],
                 outputs=["i_d", "i_q", "omega_m", "theta_m", "M_M"],
                 states=["i_d", "i_q", "omega_m", "theta_m"], name="pmsm")


def _decoupling(plant: AxisPlant, x0, with_speed: bool, name: str) -> ct.StateSpace:
    """Linearised decoupling feed-forward of the current controller (module docstring).

    ``u_d,ff = -p omega L_q i_q``, ``u_q,ff = p omega (L_d i_d + psi_pm)`` at ``x0``.
    """
    m = plant.axis.motor
    p = m.pole_pairs
    N = plant.n_mass
    i_d0, i_q0, w0 = x0[0], x0[1], x0[2 + N]
    D = np.array([
        [0.0, -p * w0 * m.L_q, -p * m.L_q * i_q0],
        [p * w0 * m.L_d, 0.0, p * (m.L_d * i_d0 + m.psi_pm)],
    ])
    inputs = ["i_d", "i_q", "omega_m"]
    if not with_speed:
        D, inputs = D[:, :2], inputs[:2]
    return _static(D, inputs, ["u_d_ff", "u_q_ff"], name)


# --------------------------------------------------------------------------------------------
# the model


@dataclass(frozen=True)
class _Spec:
    """Which blocks, inputs and outputs make one of the models (for exact-delay FRDs)."""

    blocks: tuple
    inputs: tuple
    outputs: tuple
    ignore: tuple


@dataclass(frozen=True, eq=False)
class LinearAxis:
    """Linear models of one cascade-controlled axis (:func:`linear_model`).

    All systems are python-control ``StateSpace`` objects with named signals; delays are
    Padé approximants (order :attr:`pade_order`). :meth:`frd` gives the exact-delay
    frequency response of any of them.

    Attributes
    ----------
    plant : StateSpace
        Motor + chain (:func:`plant_ss`), inputs ``u_d, u_q, F_L``.
    current_open : StateSpace
        q-current loop opened at ``e_i_q`` (d loop closed): ``e_i_q -> i_q`` (frozen speed).
    current_closed : StateSpace
        ``i_d_ref, i_q_ref -> i_d, i_q`` on the dq RL plant at frozen speed.
    speed_open : StateSpace
        Speed loop opened at ``e_w``: ``e_w -> omega_meas`` (closed current loop, mechanics).
    speed_closed : StateSpace
        ``omega_ref -> omega_m``. Has one pole at 0: the angle, unobservable from speed.
    position_open : StateSpace
        Position loop opened at ``e_x``: ``e_x -> x_meas``.
    position_closed : StateSpace
        ``x_ref -> x_t`` (``v_ref = 0``; feed-forward enters through :attr:`cascade`).
    compliance : StateSpace
        ``F_L -> x_t`` of the closed cascade (``x_ref = 0``), m/N: the dynamic compliance
        (inverse dynamic stiffness) of the controlled axis.
    compliance_acc : StateSpace
        ``F_L -> a_t``, (m/s^2)/N.
    cascade : StateSpace
        The closed cascade, inputs ``x_ref, v_ref, F_L``, outputs
        ``x_t x_m x_meas v_t a_t omega_m omega_meas omega_ref M_star M_M i_d i_q u_d u_q e_x``.

    Frozen: every field, and the block diagram (read-only mappings), is fixed at
    construction; :meth:`with_model` returns a new object. The one thing written later is
    ``_cache``, by design a memo of pure functions of the fields (the delay-free augmented
    system of each model, computed on its first frequency response); it takes no part in
    equality.
    """

    axis: Axis
    gains: CascadeGains
    rigid: bool
    pade_order: int
    delays: EquivalentDelays
    x0: np.ndarray
    plant: ct.StateSpace
    current_open: ct.StateSpace
    current_closed: ct.StateSpace
    speed_open: ct.StateSpace
    speed_closed: ct.StateSpace
    position_open: ct.StateSpace
    position_closed: ct.StateSpace
    compliance: ct.StateSpace
    compliance_acc: ct.StateSpace
    cascade: ct.StateSpace
    _blocks: dict = field(repr=False, default_factory=dict)
    _specs: dict = field(repr=False, default_factory=dict)
    _delay_blocks: dict = field(repr=False, default_factory=dict)
    _cache: dict = field(repr=False, compare=False, default_factory=dict)
    plant_frd: object = None

    def __repr__(self) -> str:
        g, d = self.gains, self.delays
        return (f"LinearAxis(axis {self.axis.name!r}{', rigid' if self.rigid else ''}, "
                f"{self.cascade.nstates} states (Pade order {self.pade_order}), K_v {g.kv:.4g} "
                f"1/s, K_p {g.kp:.4g} N m s/rad, T_i {g.ti * 1e3:.4g} ms, delays T_u "
                f"{d.voltage * 1e6:.0f} us, T_M {d.torque * 1e6:.0f} us, T_w "
                f"{d.speed_ref * 1e6:.0f} us)")

    MODELS = ("current_open", "current_closed", "speed_open", "speed_closed", "position_open",
              "position_closed", "compliance", "compliance_acc", "cascade")
    OPEN_LOOPS = {"current": "current_open", "speed": "speed_open", "position": "position_open"}

    def block(self, name: str) -> ct.StateSpace:
        """One block of the diagram the models are connected from (e.g. ``"plant"``,
        ``"enc"``, ``"filt"``, ``"sum_iq"``), a named python-control system."""
        return self._blocks[name]

    def with_model(self, name: str, inputs, outputs, blocks=None) -> LinearAxis:
        """A copy with one more model ``name``: the closed cascade's block diagram, in which
        ``blocks`` (name -> named system) replace or add blocks, from ``inputs`` to
        ``outputs`` (the cascade's own inputs left unconnected). Its exact-delay response is
        ``frequency_response(name, omega)``; the other models are unchanged.

        E.g. disturbance inputs where the drive measures
        (:func:`cascade_tune.disturbances.linear_disturbance_model`).
        """
        new = dict(self._blocks, **(blocks or {}))
        added = tuple(b for b in new if b not in self._blocks)
        cas = self._specs["cascade"]
        spec = _Spec(tuple(cas.blocks) + added, tuple(inputs), tuple(outputs),
                     tuple(cas.ignore) + tuple(cas.inputs))
        return dataclasses.replace(self, _blocks=MappingProxyType(new),
                                   _specs=MappingProxyType({**self._specs, name: spec}),
                                   _cache={})

    def frequency_response(self, name: str, omega=None, exact: bool = True) -> np.ndarray:
        """Complex response ``(n_omega, n_out, n_in)`` of model ``name`` on ``omega`` (rad/s).

        ``exact=True`` closes the exact dead times ``exp(-j omega T)`` (:func:`lft_delays`);
        ``False`` evaluates the Padé state space.
        """
        omega = self._grid(omega, default_omega())
        if not exact:
            if self.plant_frd is not None:
                raise InputError("exact=False (Pade state space) is not available with a "
                                 "measured plant_frd")
            sys = getattr(self, name)
            return ss_frequency_response(sys.A, sys.B, sys.C, sys.D, omega)
        aug, n_out, n_in, T = self._augmented(name)
        H = ss_frequency_response(aug.A, aug.B, aug.C, aug.D, omega)
        if self.plant_frd is None:
            return lft_delays(H, n_out, n_in, T, omega)
        mech_out, mech_in = self._cache[("mech", name)]
        if not mech_out:
            return lft_delays(H, n_out, n_in, T, omega)
        k_d = len(T)
        Delta = np.zeros((len(omega), k_d + len(mech_out), k_d + len(mech_in)), complex)
        Delta[:, np.arange(k_d), np.arange(k_d)] = np.exp(-1j * omega[:, None] * np.array(T))
        Delta[:, k_d:, k_d:] = measured_mechanics(self.plant_frd, self.axis.r, mech_out,
                                                   mech_in, omega)
        return lft(H, n_out, n_in, Delta)

    def _grid(self, omega, default):
        """``omega`` as an array; default: ``default``, or the grid of a measured plant."""
        if omega is not None:
            return np.asarray(omega, float)
        return default if self.plant_frd is None else np.asarray(self.plant_frd.omega, float)

    def frd(self, name: str, omega=None, exact: bool = True) -> ct.FrequencyResponseData:
        """The model ``name`` as a python-control FRD (exact delays by default), named."""
        omega = self._grid(omega, default_omega())
        H = self.frequency_response(name, omega, exact)
        sys = getattr(self, name)
        return ct.frd(np.moveaxis(H, 0, -1), omega, inputs=sys.input_labels,
                      outputs=sys.output_labels, name=f"{name}_frd")

    def _augmented(self, name: str):
        cache = self._cache
        if name in cache:
            return cache[name]
        spec: _Spec = self._specs[name]
        blocks, d_in, d_out, T = [], [], [], []
        if self.plant_frd is not None:
            spec = self._measured_spec(name, spec)
        for b in spec.blocks:
            if b in self._delay_blocks and self._delay_blocks[b][2] > 0:
                src, dst, Tb = self._delay_blocks[b]
                d_in.append(dst)
                d_out.append(src)
                T.append(Tb)
            else:
                blocks.append(self._blocks[b])
        mech_out, mech_in = self._cache.get(("mech", name), ([], []))
        ins = list(spec.inputs) + d_in + mech_out
        # an output that is a delay's (or the measured plant's) output becomes an input of
        # the delay-free system: read it through a unity pass-through block
        outs = []
        for o in spec.outputs:
            if o in d_in or o in mech_out:
                blocks.append(_static(np.eye(1), [o], [f"{o}__pass"], f"pass_block_{o}"))
                o = f"{o}__pass"
            outs.append(o)
        outs += d_out
        if mech_out:
            outs += ["M_M"] + (["F_L__mech"] if "F_L" in mech_in else [])
            if "F_L" in mech_in:
                blocks.append(_static(np.eye(1), ["F_L"], ["F_L__mech"], "pass_block_F_L"))
        aug = _connect(blocks, ins, outs, spec.ignore, name=f"{name}_aug")
        cache[name] = (aug, len(spec.outputs), len(spec.inputs), T)
        return cache[name]

    def _measured_spec(self, name: str, spec: _Spec) -> _Spec:
        """The spec with the plant replaced by its electrical part; records which mechanical
        signals the measured plant must deliver (``_cache[("mech", name)]``)."""
        if "plant" not in spec.blocks:
            self._cache[("mech", name)] = ([], [])
            return spec
        others = [self._blocks[b] for b in spec.blocks if b != "plant"]
        used = {u for b in others for u in b.input_labels} | set(spec.outputs)
        mech_out = [s for s in MECHANICAL_SIGNALS if s in used or s == "omega_m"]
        mech_in = ["M_M"] + (["F_L"] if "F_L" in spec.inputs else [])
        have_in = set(self.plant_frd.input_labels)
        for u in mech_in:
            if u not in have_in:
                raise InputError(f"model {name!r} needs the measured plant's response to {u}; "
                                 f"plant_frd has inputs {sorted(have_in)}")
        measured_mechanics(self.plant_frd, self.axis.r, mech_out, mech_in, None, name)
        self._cache[("mech", name)] = (mech_out, mech_in)
        ignore = tuple(u for u in spec.ignore if u != "F_L")
        return _Spec(("plant_el",) + tuple(b for b in spec.blocks if b != "plant"),
                     spec.inputs, spec.outputs, ignore)

    def margins(self, omega=None) -> dict[str, Margins]:
        """Margins of the current, speed and position loops (exact delays, FRD based)."""
        omega = self._grid(omega, default_omega(0.01, 4000.0, 4000))
        return {k: Margins.from_frd(self.frd(v, omega)) for k, v in self.OPEN_LOOPS.items()}

    def resonance(self, f_range=(1.0, 150.0), omega=None) -> Resonance:
        """The closed cascade's resonance: the peak of :attr:`compliance` in ``f_range`` Hz.

        docs/model.md §2.5: the paper's 19.4 Hz "motor resonance". Exact delays; the grid
        maximum is refined by a bounded scalar search on the exact response (with a measured
        plant: by a parabola on its grid).
        """
        if self.plant_frd is not None:
            w = self._grid(omega, None)
            return resonance_from_response(w, self.frequency_response("compliance", w)[:, 0, 0],
                                           f_range)
        return refined_peak(lambda w: self.frequency_response("compliance", w)[:, 0, 0],
                            f_range, omega)

    def stability(self) -> dict[str, bool]:
        """Closed-loop stability of each loop (poles of the Padé state space).

        The speed loop's one pole at the origin (the free angle, unobservable from speed)
        is not counted. Not available with a measured plant (no poles; use :meth:`margins`).
        """
        if self.plant_frd is not None:
            raise InputError("stability() needs poles; a measured plant_frd has none - judge it "
                             "by margins() (Nyquist on the measured grid)")
        return {
            "current": is_stable(self.current_closed),
            "speed": is_stable(self.speed_closed, free_integrators=1),
            "position": is_stable(self.cascade),
        }

    @property
    def stable(self) -> bool:
        """All loops stable."""
        return all(self.stability().values())


def linear_model(axis: Axis, gains: CascadeGains | None = None, *, rigid: bool = False,
                 pade_order: int = 3, operating_point=None, plant_frd=None) -> LinearAxis:
    """Linear models of the cascade-controlled axis (module docstring for the structure).

    Parameters
    ----------
    axis : Axis
        Parameters (motor, chain, limits, :attr:`Axis.control` for sampling and structure).
    gains : CascadeGains, optional
        Default ``axis.gains``.
    rigid : bool
        One rigid inertia ``J_total`` instead of the elastic chain.
    pade_order : int
        Order of the Padé approximants of the dead times in the state-space models.
    operating_point : OperatingPoint or (v, F_L), optional
        Point of linearisation (module docstring); default standstill without friction slope.
    plant_frd : control.FrequencyResponseData, optional
        A measured mechanics: inputs ``M_M`` (motor torque, N m) and optionally ``F_L``,
        outputs among ``omega_m, x_m, x_t, v_t, a_t`` (e.g.
        :attr:`cascade_tune.measurement.Measurement.frd` of a ``mechanics`` FRF). It replaces
        the chain in every frequency response (:meth:`LinearAxis.frequency_response`,
        ``frd``, ``margins``, ``resonance``) on its own grid, closed with the electrical part
        of the model (currents, back-EMF) and the exact delays by an LFT (:func:`lft`);
        ``x_m = r omega_m/(j omega)`` and ``v_t, a_t`` from ``x_t`` are derived. The
        state-space attributes stay those of the parametric model.

    Returns
    -------
    LinearAxis
    """
    fn = "linear_model"
    check_instance(fn, "axis", axis, Axis)
    gains = axis.gains if gains is None else gains
    check_instance(fn, "gains", gains, CascadeGains)
    pade_order = check_integer(fn, "pade_order", pade_order, ge=0, le=_MAX_PADE)
    plant = axis_plant(axis, rigid=rigid)
    x0, friction = _x0(plant, operating_point)
    cfg = axis.control
    dl = equivalent_delays(cfg)
    r = axis.r
    g = gains
    n = pade_order
    x_meas_src = "x_m" if cfg.position_feedback == "motor" else "x_t"
    blocks = {
        "plant": plant_ss(plant, x0, friction),
        "rl": rl_plant_ss(plant, x0),
        "sum_id": ct.summing_junction(["i_d_ref", "-i_d"], "e_i_d", name="sum_id"),
        "sum_iq": ct.summing_junction(["i_q_ref", "-i_q"], "e_i_q", name="sum_iq"),
        "pi_id": pi_ss(g.kp_i, g.ti_i, "e_i_d", "u_d_pi", "pi_id"),
        "pi_iq": pi_ss(g.kp_i, g.ti_i, "e_i_q", "u_q_pi", "pi_iq"),
        "ff": _decoupling(plant, x0, True, "ff"),
        "ff_rl": _decoupling(plant, x0, False, "ff_rl"),
        "sum_ud": ct.summing_junction(["u_d_pi", "u_d_ff"], "u_d_star", name="sum_ud"),
        "sum_uq": ct.summing_junction(["u_q_pi", "u_q_ff"], "u_q_star", name="sum_uq"),
        "dl_ud": delay_ss(dl.voltage, n, "u_d_star", "u_d", "dl_ud"),
        "dl_uq": delay_ss(dl.voltage, n, "u_q_star", "u_q", "dl_uq"),
        "isf": setpoint_filter_ss(axis.filters, "M_ref", "M_filt", "isf"),
        "kT": _static([[1.0 / axis.motor.k_T]], ["M_filt"], ["i_q_ref"], "kT"),
        "dl_M": delay_ss(dl.torque, n, "M_star", "M_ref", "dl_M"),
        "filt": lag_ss(cfg.T_speed_filter, "omega_m", "omega_meas", "filt"),
        "sum_w": ct.summing_junction(["omega_ref", "-omega_meas"], "e_w", name="sum_w"),
        "pi_w": pi_ss(g.kp, g.ti, "e_w", "M_star", "pi_w"),
        "dl_w": delay_ss(dl.speed_ref, n, "omega_star", "omega_ref", "dl_w"),
        "enc": _static([[1.0]], [x_meas_src], ["x_meas"], "enc"),
        "sum_x": ct.summing_junction(["x_ref", "-x_meas"], "e_x", name="sum_x"),
        "pos": _static([[g.kv / r, cfg.kff_v / r]], ["e_x", "v_ref"], ["omega_star"], "pos"),
    }
    delay_blocks = {
        "dl_ud": ("u_d_star", "u_d", dl.voltage),
        "dl_uq": ("u_q_star", "u_q", dl.voltage),
        "dl_M": ("M_star", "M_ref", dl.torque),
        "dl_w": ("omega_star", "omega_ref", dl.speed_ref),
    }
    cur = ("sum_id", "pi_id", "pi_iq", "sum_ud", "sum_uq", "dl_ud", "dl_uq")
    inner = ("plant", "ff", "sum_iq", "isf", "kT", "dl_M", "filt", "pi_w") + cur
    specs = {
        "current_open": _Spec(("rl", "ff_rl") + cur, ("e_i_q",), ("i_q",), ("i_d_ref",)),
        "current_closed": _Spec(("rl", "ff_rl", "sum_iq") + cur, ("i_d_ref", "i_q_ref"),
                                ("i_d", "i_q"), ()),
        "speed_open": _Spec(inner, ("e_w",), ("omega_meas",), ("F_L", "i_d_ref")),
        "speed_closed": _Spec(inner + ("sum_w",), ("omega_ref",), ("omega_m",),
                              ("F_L", "i_d_ref")),
        "position_open": _Spec(inner + ("sum_w", "dl_w", "enc", "pos"), ("e_x",), ("x_meas",),
                               ("F_L", "i_d_ref", "v_ref")),
        "cascade": _Spec(
            inner + ("sum_w", "dl_w", "enc", "pos", "sum_x"), ("x_ref", "v_ref", "F_L"),
            ("x_t", "x_m", "x_meas", "v_t", "a_t", "omega_m", "omega_meas", "omega_ref",
             "M_star", "M_M", "i_d", "i_q", "u_d", "u_q", "e_x"),
            ("i_d_ref",)),
    }
    for name, i, o in (("position_closed", "x_ref", "x_t"), ("compliance", "F_L", "x_t"),
                       ("compliance_acc", "F_L", "a_t")):
        other = tuple(u for u in specs["cascade"].inputs if u != i)
        specs[name] = _Spec(specs["cascade"].blocks, (i,), (o,), ("i_d_ref",) + other)
    systems = {}
    for name in ("current_open", "current_closed", "speed_open", "speed_closed",
                 "position_open", "cascade"):
        s = specs[name]
        systems[name] = _connect([blocks[b] for b in s.blocks], s.inputs, s.outputs,
                                 s.ignore, name=name)
    cas = systems["cascade"]
    systems["position_closed"] = _named(cas["x_t", "x_ref"], "position_closed")
    systems["compliance"] = _named(cas["x_t", "F_L"], "compliance")
    systems["compliance_acc"] = _named(cas["a_t", "F_L"], "compliance_acc")
    if plant_frd is not None:
        blocks["plant_el"] = electrical_ss(plant, x0, friction)
    return LinearAxis(axis=axis, gains=g, rigid=rigid, pade_order=n, delays=dl, x0=x0,
                      plant_frd=plant_frd,
                      plant=blocks["plant"], **systems, _blocks=MappingProxyType(blocks),
                      _specs=MappingProxyType(specs), _delay_blocks=MappingProxyType(delay_blocks))


def _connect(blocks, inputs, outputs, ignore=(), name=None) -> ct.StateSpace:
    """The interconnection of LTI ``blocks`` by signal names, as ``control.interconnect``
    wires them: every block input is fed by the block output of the same name and by the
    external input of that name (both summed), unused block outputs are simply not used,
    unused block *inputs* must be listed in ``ignore``. A signal listed twice as an output
    gets a unique label (``name#2``); an output may also name a block input.

    The closed system by block algebra (e.g. Skogestad & Postlethwaite, *Multivariable
    Feedback Control*, 2nd ed., Sect. 3.2): the stacked blocks ``x' = A x + B u_b``,
    ``y_b = C x + D u_b`` with ``u_b = K y_b + E u`` give ``y_b = W (C x + D E u)``,
    ``W = (I - D K)^-1`` (invertible for a loop-free wiring, ``D K`` nilpotent). python-control
    obtains the same matrices by linearising the interconnected system numerically (about
    40 ms per call, the largest cost of building a model); a test compares both.
    """
    inputs, outputs = list(inputs), list(outputs)
    y_lab = [y for b in blocks for y in b.output_labels]
    u_lab = [u for b in blocks for u in b.input_labels]
    y_of = {}
    for q, y in enumerate(y_lab):
        if y in y_of:
            raise ValueError(f"signal {y!r} is the output of two blocks")
        y_of[y] = q
    ignored = set(ignore)
    K = np.zeros((len(u_lab), len(y_lab)))
    E = np.zeros((len(u_lab), len(inputs)))
    for p, u in enumerate(u_lab):
        fed = False
        if u in y_of:
            K[p, y_of[u]] = 1.0
            fed = True
        for e, name_e in enumerate(inputs):
            if name_e == u:
                E[p, e] = 1.0
                fed = True
        if not fed and u not in ignored:
            raise ValueError(f"block input {u!r} is connected to nothing and not ignored")
    nx = [b.nstates for b in blocks]
    nu = [b.ninputs for b in blocks]
    ny = [b.noutputs for b in blocks]
    A = _block_rows([b.A for b in blocks], nx, nx)
    B = _block_rows([b.B for b in blocks], nx, nu)
    C = _block_rows([b.C for b in blocks], ny, nx)
    D = _block_rows([b.D for b in blocks], ny, nu)
    W = np.linalg.solve(np.eye(len(y_lab)) - D @ K, np.eye(len(y_lab)))
    Cy, Dy = W @ C, W @ D @ E              # y_b = Cy x + Dy u
    Cu, Du = K @ Cy, K @ Dy + E            # u_b = Cu x + Du u
    rows_C, rows_D, labels, seen = [], [], [], {}
    for o in outputs:
        if o in y_of:
            rows_C.append(Cy[y_of[o]])
            rows_D.append(Dy[y_of[o]])
        elif o in u_lab:
            p = u_lab.index(o)
            rows_C.append(Cu[p])
            rows_D.append(Du[p])
        else:
            raise ValueError(f"output {o!r} is no signal of the blocks")
        seen[o] = seen.get(o, 0) + 1
        labels.append(o if seen[o] == 1 else f"{o}#{seen[o]}")
    states = [f"{b.name}_{x}" for b in blocks for x in b.state_labels]
    n = len(states)
    return ct.ss(A + B @ Cu, B @ Du, np.reshape(rows_C, (len(outputs), n)),
                 np.reshape(rows_D, (len(outputs), len(inputs))), inputs=inputs,
                 outputs=labels, states=states, name=name)


def _block_rows(mats, rows, cols) -> np.ndarray:
    """The block-diagonal matrix of ``mats`` (block ``k`` is ``rows[k] x cols[k]``, possibly
    empty)."""
    out = np.zeros((sum(rows), sum(cols)))
    r = c = 0
    for M, nr, nc in zip(mats, rows, cols, strict=True):
        if nr and nc:
            out[r:r + nr, c:c + nc] = np.reshape(M, (nr, nc))
        r += nr
        c += nc
    return out


def _named(sys: ct.StateSpace, name: str) -> ct.StateSpace:
    return ct.ss(sys.A, sys.B, sys.C, sys.D, inputs=sys.input_labels,
                 outputs=sys.output_labels, states=sys.state_labels, name=name)
