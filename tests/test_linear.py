"""Linear models: linear == linearised nonlinear, wiring of the cascade, exact delays, helpers."""

import dataclasses
import math

import control as ct
import numpy as np
import pytest

import cascade_tune as cst
from cascade_tune.evaluator import CascadeEvaluator
from cascade_tune.freqresp import default_omega
from cascade_tune.linear import delay_ss, linear_model, motor_ss, plant_ss
from cascade_tune.margins import (
    Margins,
    frd_stability_margins,
    grid_peak,
    is_stable,
    loop_margins,
    margins_from_response,
    pole_damping,
    resonance,
    step_metrics,
)
from cascade_tune.motor import pmsm_nlsys, steady_state_voltages
from cascade_tune.plant import axis_nlsys, axis_plant, operating_point

V_FEED = 4.69e-3  # m/s: 398 mm/min at 45 deg (paper section A)


@pytest.fixture(scope="module")
def machine():
    return cst.load_machine("dnm500")


@pytest.fixture(scope="module")
def lin_x(machine):
    return linear_model(machine.axes["x"])


def _assert_rel(M_lin, M_hand, rtol):
    """Entries agree to rtol relative to the largest entry of their row."""
    scale = np.abs(M_hand).max(axis=1, keepdims=True)
    scale = np.where(scale > 0, scale, 1.0)
    np.testing.assert_array_less(np.abs(M_lin - M_hand) / scale, rtol)


@pytest.mark.parametrize("v", [V_FEED, 0.5])  # feed and rapid traverse (v >> v_friction)
@pytest.mark.parametrize("rigid", [False, True])
def test_linearize_axis_nlsys_equals_hand_built(machine, rigid, v):
    """control.linearize (finite differences) of the nonlinear axis == plant_ss
    (complex-step Jacobian of the same right-hand side) at constant feed."""
    p = axis_plant(machine.axes["x"], rigid=rigid)
    op = operating_point(p, v=v, F_L=-200.0)
    L = ct.linearize(axis_nlsys(p), op.x, op.u)
    P = plant_ss(p, op.x, friction=True)
    _assert_rel(L.A, P.A, 1e-6)
    _assert_rel(L.B, P.B, 1e-6)
    _assert_rel(L.C, P.C[:7], 1e-6)  # a_t is an extra output of plant_ss
    np.testing.assert_array_equal(L.D, P.D[:7])
    assert list(P.state_labels) == p.state_names


@pytest.mark.parametrize("rigid", [False, True])
def test_operating_point_balances_the_losses(machine, rigid):
    """Steady feed (eqs. 6-11, 15-17 with d/dt = 0): k_T i_q = B w + (M_P + M_F) sgn w
    + r/eta (mu m g sgn v + c_v v - F_L), u_q = R i_q + p w psi_pm, u_d = -p w L_q i_q
    (i_d = 0), and every spring carries the loads beyond it."""
    ax = machine.axes["y"].replace(**{"table.viscous": 50.0, "motor.L_q": 7e-3})
    p = axis_plant(ax, rigid=rigid)
    v, F_L = 0.05, -300.0
    op = operating_point(p, v=v, F_L=F_L)
    m, s, t = ax.motor, ax.screw, ax.table
    w = v / ax.r
    sg = math.tanh(v / t.v_friction)
    M = (m.B * w + (s.preload_torque + s.bearing_torque) * sg
         + ax.r / s.efficiency * (t.mu * t.mass * 9.80665 * sg + t.viscous * v - F_L))
    assert op.torque == pytest.approx(M, rel=1e-12)
    assert op.x[1] == pytest.approx(M / m.k_T, rel=1e-12) and op.x[0] == 0.0
    assert op.u[1] == pytest.approx(m.R_s * op.x[1] + m.pole_pairs * w * m.psi_pm, rel=1e-12)
    assert op.u[0] == pytest.approx(-m.pole_pairs * w * m.L_q * op.x[1], rel=1e-12)
    N = p.n_mass
    np.testing.assert_allclose(op.x[2 + N:], w)
    assert op.x[2 + N - 1] == 0.0
    if not rigid:  # the last spring carries the table's load: guide friction, viscous, F_L
        F_table = t.mu * t.mass * 9.80665 * sg + t.viscous * v - F_L
        twist = op.x[2 + N - 2] - op.x[2 + N - 1]
        assert p.k[-1] * twist == pytest.approx(ax.r / s.efficiency * F_table, rel=1e-9)


def test_linearize_pmsm_nlsys_equals_hand_built(machine):
    ax = machine.axes["x"]
    mot = ax.motor
    w0, iq0 = V_FEED / ax.r, 3.0
    x0 = np.array([0.2, iq0, w0, 0.3])
    ud, uq = steady_state_voltages(mot, w0, 0.2, iq0)
    L = ct.linearize(pmsm_nlsys(mot), x0, [ud, uq, mot.k_T * iq0])
    P = motor_ss(ax, x0)
    for a, b in ((L.A, P.A), (L.B, P.B), (L.C, P.C)):
        _assert_rel(a, b, 1e-6)


def test_acceleration_output_is_s2_times_position(lin_x):
    w = default_omega(1.0, 1000.0, 200)
    H = lin_x.frequency_response("compliance", w)[:, 0, 0]
    Ha = lin_x.frequency_response("compliance_acc", w)[:, 0, 0]
    np.testing.assert_allclose(Ha, -(w**2) * H, rtol=1e-8)


def test_rigid_cascade_wiring_against_hand_formula(machine):
    """Without delays the rigid cascade's compliance is a closed formula (checks every wire).

    ``J s^2 theta = M + (r/eta) F``, ``M = M*/(1 + tau s)`` (magnitude-optimum current loop
    with the back-EMF feed-forward: ``tau = L/K_p,i``), ``M* = K_p (1 + 1/(T_i s))
    (omega* - s theta)``, ``omega* = -K_v theta``::

        x/F = (r^2/eta) s (1 + tau s) / (J s^3 (1 + tau s) + K_p (s + 1/T_i)(s + K_v))
    """
    ax = machine.axes["x"]
    g = ax.gains
    lin = linear_model(ax, rigid=True, pade_order=0)
    w = default_omega(0.5, 2000.0, 300)
    s = 1j * w
    tau = ax.motor.L_q / g.kp_i
    r, eta, J = ax.r, ax.screw.efficiency, ax.J_total
    C = (r * r / eta) * s * (1 + tau * s) / (
        J * s**3 * (1 + tau * s) + g.kp * (s + 1 / g.ti) * (s + g.kv))
    H = lin.frequency_response("compliance", w, exact=False)[:, 0, 0]
    np.testing.assert_allclose(H, C, rtol=1e-6)
    # and the closed speed loop omega_ref -> omega_m
    Tw = g.kp * (1 + 1 / (g.ti * s)) / ((1 + tau * s) * J * s + g.kp * (1 + 1 / (g.ti * s)))
    np.testing.assert_allclose(lin.frequency_response("speed_closed", w, exact=False)[:, 0, 0],
                               Tw, rtol=1e-6)


def test_named_signals(lin_x):
    assert lin_x.compliance.input_labels == ["F_L"]
    assert lin_x.compliance.output_labels == ["x_t"]
    assert lin_x.speed_open.input_labels == ["e_w"]
    assert lin_x.speed_open.output_labels == ["omega_meas"]
    assert lin_x.position_closed.input_labels == ["x_ref"]
    assert lin_x.current_closed.input_labels == ["i_d_ref", "i_q_ref"]
    assert set(lin_x.cascade.input_labels) == {"x_ref", "v_ref", "F_L"}
    assert "plant_omega_motor" in lin_x.cascade.state_labels
    frd = lin_x.frd("compliance", default_omega(1, 100, 20))
    assert frd.input_labels == ["F_L"] and frd.output_labels == ["x_t"]


def test_pade_converges_to_exact_delay(machine):
    ax = machine.axes["x"]
    w = default_omega(1.0, 1500.0, 300)
    errs = []
    for n in (1, 3, 5):
        lin = linear_model(ax, pade_order=n)
        He = lin.frequency_response("speed_open", w)[:, 0, 0]
        Hp = lin.frequency_response("speed_open", w, exact=False)[:, 0, 0]
        errs.append(np.max(np.abs(Hp / He - 1)))
    assert errs[0] > errs[1] > errs[2]
    assert errs[1] < 1e-3 and errs[2] < 1e-7


def test_delay_block_exact_at_low_frequency():
    d = delay_ss(1e-3, 3, "a", "b", "dl")
    w = np.array([10.0, 100.0])
    H = np.asarray(d(1j * w)).reshape(-1)
    np.testing.assert_allclose(H, np.exp(-1j * w * 1e-3), rtol=1e-6)
    assert delay_ss(0.0, 3, "a", "b", "dl").nstates == 0


def test_evaluator_equals_linear_model(machine):
    """The vectorised loop algebra reproduces the python-control models (FRF and poles)."""
    ax = machine.axes["y"]
    g = ax.gains
    ev = CascadeEvaluator(ax)
    lin = linear_model(ax)
    R = ev.responses(g.kv, g.kp, g.ti)
    for k in ("speed_open", "speed_closed", "position_open", "position_closed", "compliance",
              "compliance_acc"):
        H = lin.frequency_response(k, ev.omega)[:, 0, 0]
        np.testing.assert_allclose(R[k], H, rtol=1e-7, err_msg=k)
    p_ev = np.sort_complex(ev.poles(g.kv, g.kp, g.ti))
    p_lin = np.sort_complex(lin.cascade.poles())
    np.testing.assert_allclose(p_ev, p_lin, rtol=1e-8, atol=1e-8 * np.abs(p_lin).max())
    # vectorised over candidates: the same as one at a time
    kv = np.array([20.0, g.kv, 80.0])
    out = ev.analyse(kv, g.kp, g.ti)
    one = ev.analyse(g.kv, g.kp, g.ti)
    assert out["peak_hz"][1] == pytest.approx(float(one["peak_hz"]), rel=1e-12)


def test_feedforward_decouples_current_loop(machine):
    """At constant feed the decoupling makes i_q* -> i_q nearly the frozen-speed loop."""
    ax = machine.axes["x"]
    lin = linear_model(ax, operating_point=(V_FEED, -200.0))
    w = default_omega(1.0, 1000.0, 100)
    H = lin.frequency_response("current_closed", w)
    # d/q cross-coupling removed by the feed-forward (up to the voltage delay)
    assert np.max(np.abs(H[:, 0, 1])) < 1e-2
    assert np.max(np.abs(H[:, 1, 1] - H[:, 0, 0])) < 1e-2


def test_stability_and_resonance_of_shipped_gains(machine):
    for ax in machine.axes.values():
        lin = linear_model(ax)
        assert lin.stable, lin.stability()
        res = lin.resonance()  # where the tuning put it: pinned by test_tuning
        # the same peak from an FRD (grid + parabola) and from the state space
        frd = lin.frd("compliance", default_omega(1, 150, 1500))
        assert resonance(frd).frequency_hz == pytest.approx(res.frequency_hz, rel=2e-3)


def test_margins_from_response_type2_loop():
    """Type-2 loop (PI around an integrator with a lag): phase starts at -180 deg."""
    T, a = 1e-3, 2.0
    L = ct.tf([a * a * T, 1], [a**3 * T**3, a**3 * T**2, 0, 0])
    m = loop_margins(L, default_omega(0.01, 1e4, 6000))
    assert m.phase_margin_deg == pytest.approx(math.degrees(math.asin(0.6)), abs=0.05)
    assert m.crossover_hz == pytest.approx(1 / (a * T) / (2 * math.pi), rel=1e-3)
    assert math.isinf(m.gain_margin)
    # type-0 loop against python-control
    L0 = ct.tf([8.0], [1, 3, 3, 1])
    gm, pm, wg, wp = ct.margin(L0)
    m0 = margins_from_response(default_omega(0.001, 100, 8000), np.asarray(
        L0(1j * default_omega(0.001, 100, 8000))).reshape(-1))
    assert m0.gain_margin == pytest.approx(gm, rel=1e-3)
    assert m0.phase_margin_deg == pytest.approx(pm, abs=0.05)


def test_is_stable_and_step_metrics(lin_x):
    assert not is_stable(ct.tf([1], [1, -1]))
    assert is_stable(ct.tf([1], [1, 0]), free_integrators=1)
    assert not is_stable(ct.tf([1], [1, 0]))
    sm = step_metrics(lin_x.speed_closed, T=np.linspace(0, 0.2, 4001))
    assert sm["steady_state"] == pytest.approx(1.0, rel=1e-6)


def test_bad_inputs(machine):
    ax = machine.axes["x"]
    with pytest.raises(TypeError):
        linear_model(ax, gains={"kv": 1})
    with pytest.raises(ValueError):
        linear_model(ax, pade_order=-1)
    with pytest.raises(cst.ParameterError):
        cst.CascadeGains(kv=-1.0, kp=1.0, ti=0.01, kp_i=10.0, ti_i=0.01)


def test_exact_delay_response_of_the_whole_cascade():
    """The closed cascade (outputs that are delayed signals, a signal listed twice) has an
    exact-delay frequency response; at low frequency it equals the Pade one."""
    import cascade_tune as cst

    lm = cst.linear_model(cst.load_machine("dnm500").axes["x"])
    w = 2 * np.pi * np.array([1.0, 19.4, 66.3])
    H = lm.frequency_response("cascade", w)
    Hp = lm.frequency_response("cascade", w, exact=False)
    assert H.shape == (3, len(lm.cascade.output_labels), 3)
    np.testing.assert_allclose(H, Hp, rtol=1e-6, atol=1e-6 * np.abs(H).max())
    i = list(lm.cascade.output_labels).index("x_t")
    np.testing.assert_allclose(H[:, i, 2], np.squeeze(lm.frequency_response("compliance", w)),
                               rtol=1e-9)


def test_batched_margins_and_damping_equal_python_control(machine):
    """The vectorised margins (tuning's evaluator) equal control.stability_margins on the
    same FRD, and the batched damping equals control.damp, on a sample of candidates.

    Tolerances: the vectorised crossings interpolate linearly in log omega between grid
    points, python-control on a spline; on a 4000-point grid both agree to ~1e-4, the gain
    margin to 1e-3: at a steep phase crossing (near the chain mode) the linear interpolation
    is 4.3e-4 off (measured: 8.2106 vs python-control 8.2071; 8.20713 on 40000 points)."""
    ax = machine.axes["x"]
    g = ax.gains
    w = default_omega(0.01, 4000.0, 4000)
    ev = CascadeEvaluator(ax, omega=w)
    rng = np.random.default_rng(7)
    kv = g.kv * np.exp(rng.uniform(-0.7, 0.7, 4))
    kp = g.kp * np.exp(rng.uniform(-0.5, 0.5, 4))
    ti = g.ti * np.exp(rng.uniform(-0.5, 0.5, 4))
    R = ev.responses(kv, kp, ti, which=("speed_open", "position_open"))
    for loop in ("speed", "position"):
        batch = margins_from_response(w, R[f"{loop}_open"])
        for c in range(len(kv)):
            ref = Margins.from_frd(ct.frd(R[f"{loop}_open"][c], w))
            assert batch["phase_margin_deg"][c] == pytest.approx(ref.phase_margin_deg, abs=0.01)
            assert batch["crossover_hz"][c] == pytest.approx(ref.crossover_hz, rel=1e-4)
            assert batch["gain_margin"][c] == pytest.approx(ref.gain_margin, rel=1e-3)
            assert batch["phase_crossover_hz"][c] == pytest.approx(ref.phase_crossover_hz,
                                                                   rel=1e-4)
            assert batch["ms"][c] == pytest.approx(ref.ms, rel=1e-3)
    _, f_b, z_b = pole_damping(ev.poles(kv, kp, ti))  # batched: (candidates, poles)
    for c in range(len(kv)):
        lin = linear_model(ax, dataclasses.replace(g, kv=kv[c], kp=kp[c], ti=ti[c]))
        wn, zeta, _ = ct.damp(lin.cascade, doprint=False)
        np.testing.assert_allclose(np.sort(f_b[c]), np.sort(wn) / (2 * math.pi), rtol=1e-7)
        np.testing.assert_allclose(np.sort(z_b[c]), np.sort(zeta), rtol=1e-6, atol=1e-9)


def test_margins_list_every_crossover(machine):
    """The X speed loop crosses 0 dB three times (34, 456, 509 Hz): the phase margin is the
    one closest to -1, the first crossover's margin is larger."""
    m = linear_model(machine.axes["x"]).margins()["speed"]
    assert len(m.crossovers) >= 2
    fs = [f for f, _ in m.crossovers]
    assert fs == sorted(fs) and fs[0] == pytest.approx(m.crossover_hz)
    assert m.phase_margin_deg == min((pm for _, pm in m.crossovers), key=abs)
    assert m.phase_margin_first_deg > m.phase_margin_deg


def test_grid_peak_of_a_sampled_resonance_and_batched():
    """grid_peak on a second-order resonance (f_0 = 20 Hz, zeta = 0.05): peak at
    f_0 sqrt(1 - 2 zeta^2), height 1/(2 zeta sqrt(1 - zeta^2)); the batch equals one by one."""
    f0, z = 20.0, 0.05
    w = default_omega(1.0, 150.0, 400)
    wn = 2 * math.pi * f0
    H = wn**2 / (wn**2 - w**2 + 2j * z * wn * w)
    f, pk, _ = grid_peak(w, np.abs(H), (1.0, 150.0))
    assert f == pytest.approx(f0 * math.sqrt(1 - 2 * z * z), rel=1e-3)
    assert pk == pytest.approx(1 / (2 * z * math.sqrt(1 - z * z)), rel=1e-3)
    Hb = np.stack([H, 2 * H, np.abs(H) ** 0.5])
    fb, pb, _ = grid_peak(w, np.abs(Hb), (1.0, 150.0))
    for k in range(3):
        f1, p1, _ = grid_peak(w, np.abs(Hb[k]), (1.0, 150.0))
        assert (fb[k], pb[k]) == (f1, p1)


def test_frd_stability_margins_equal_python_control(machine):
    """The array-evaluated FRD margins are python-control's ``stability_margins`` numbers:
    the three loops of both axes at the shipped and at detuned gains, a loop with several
    crossovers, and a noisy FRD (as measured data are), every list equal to 1e-12."""
    cases = []
    for ax in machine.axes.values():
        for f in (1.0, 2.5):
            g = dataclasses.replace(ax.gains, kv=ax.gains.kv * f, kp=ax.gains.kp * f)
            lin = linear_model(ax, g)
            w = default_omega(0.01, 4000.0, 4000)
            cases += [lin.frd(v, w) for v in lin.OPEN_LOOPS.values()]
    rng = np.random.default_rng(3)
    L = cases[1]
    noisy = np.asarray(L.frdata)[0, 0] * (1 + 0.05 * rng.standard_normal(len(L.omega)))
    cases.append(ct.frd(noisy, L.omega))
    for L in cases:
        ref = ct.stability_margins(L, returnall=True)
        ours = frd_stability_margins(L.omega, np.asarray(L.frdata)[0, 0])
        for r, o in zip(ref, ours, strict=True):
            r = np.atleast_1d(np.asarray(r, float))
            assert o.shape == r.shape
            np.testing.assert_allclose(o, r, rtol=1e-12, atol=0)


def _interconnect(blocks, inputs, outputs, ignore):
    """The same wiring by ``control.interconnect`` (numerical linearisation)."""
    consumed = {u for b in blocks for u in b.input_labels} | set(outputs)
    unused = sorted({y for b in blocks for y in b.output_labels} - consumed)
    return ct.interconnect(list(blocks), inplist=list(inputs), outlist=list(outputs),
                           inputs=list(inputs), outputs=list(outputs),
                           ignore_inputs=list(ignore), ignore_outputs=unused)


@pytest.mark.parametrize("rigid", [False, True])
def test_block_algebra_equals_control_interconnect(machine, rigid):
    """Every model of the cascade wired by block algebra (``linear._connect``) equals
    ``control.interconnect``'s: the same matrices (to rounding: measured 2e-16 of the
    largest entry) and the same state, input and output labels."""
    from cascade_tune.linear import _connect
    lin = linear_model(machine.axes["y"], rigid=rigid)
    for name, spec in lin._specs.items():
        blocks = [lin._blocks[b] for b in spec.blocks]
        ours = _connect(blocks, spec.inputs, spec.outputs, spec.ignore)
        ref = _interconnect(blocks, spec.inputs, spec.outputs, spec.ignore)
        assert list(ours.state_labels) == list(ref.state_labels), name
        assert list(ours.input_labels) == list(ref.input_labels), name
        assert list(ours.output_labels) == list(ref.output_labels), name
        for M, R in zip((ours.A, ours.B, ours.C, ours.D), (ref.A, ref.B, ref.C, ref.D),
                        strict=True):
            np.testing.assert_allclose(M, R, rtol=1e-12, atol=1e-12 * max(np.abs(R).max(), 1))
    with pytest.raises(ValueError, match="connected to nothing"):
        spec = lin._specs["speed_open"]
        _connect([lin._blocks[b] for b in spec.blocks], spec.inputs, spec.outputs, ())


@pytest.mark.parametrize("zeta", [0.005, 0.03, 0.1, 0.3, 0.6])
def test_refined_peak_finds_the_analytic_resonance(zeta, monkeypatch):
    """refined_peak on a second-order system H = 1 / (1 - r^2 + 2 j zeta r), r = w / w_n:
    the peak lies at w_n sqrt(1 - 2 zeta^2) with |H| = 1 / (2 zeta sqrt(1 - zeta^2))
    (textbook, e.g. Ogata, Modern Control Engineering, Sect. 7-2). The successive parabolas
    reach it to round-off; a kinked (non-smooth) maximum is left to the bounded scalar
    search and found as well."""
    from cascade_tune import margins as M

    found = []
    orig = M._parabolic_max
    monkeypatch.setattr(M, "_parabolic_max", lambda *a, **k: found.append(orig(*a, **k))
                        or found[-1])
    wn = 2 * np.pi * 40.0
    r = M.refined_peak(lambda w: 1.0 / (1.0 - (w / wn) ** 2 + 2j * zeta * w / wn),
                       (1.0, 150.0))
    assert found[-1] is not None  # smooth: the parabolas
    assert r.frequency_hz == pytest.approx(40.0 * np.sqrt(1 - 2 * zeta**2), rel=1e-7)
    assert r.peak == pytest.approx(1 / (2 * zeta * np.sqrt(1 - zeta**2)), rel=1e-12)
    rt = M.refined_peak(lambda w: 2.0 - np.abs(np.log(w / (2 * np.pi * 33.3))), (1.0, 150.0))
    assert found[-1] is None  # a kink: the scalar search
    assert rt.frequency_hz == pytest.approx(33.3, rel=1e-6) and rt.peak == pytest.approx(2.0)
