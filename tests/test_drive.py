"""Nonlinear discrete axis: integrator accuracy, energy, step halving, limits, divergence."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import cascade_tune as cst
from cascade_tune import drive
from cascade_tune.mechanics import axis_chain
from cascade_tune.plant import PK, derivative


@pytest.fixture(scope="module")
def machine():
    return cst.load_machine("dnm500")


def _conservative(ax):
    """The axis with the electromechanical coupling, damping and friction switched off."""
    return ax.replace(**{"motor.psi_pm": 1e-12, "coupling.zeta": 0.0, "screw.zeta": 0.0,
                         "table.mu": 0.0, "screw.preload_torque": 0.0,
                         "screw.bearing_torque": 0.0})


def _open_loop(dm, n, ua=0.0, ub=0.0, F=0.0):
    """Step the plant alone with a held alpha-beta voltage (controller bypassed)."""
    dm.cs[drive.CS_ua], dm.cs[drive.CS_ub] = ua, ub
    n_s = dm.plant.n_states
    u, f, g0, g1, xp = (np.zeros(3), np.zeros(n_s), np.zeros(n_s), np.zeros(n_s),
                        np.zeros(n_s))
    P = dm.plant
    xs = [dm.x.copy()]
    for _ in range(n):
        drive._plant_step(dm.x, dm.cs, F, P.pk, P.J, P.k, P.d, dm.Phi, dm.G0,
                          dm.G1, dm.cp, u, f, g0, g1, xp)
        xs.append(dm.x.copy())
    return np.array(xs)


def test_undamped_chain_conserves_energy_over_1s(machine):
    ax = _conservative(machine.axes["x"])
    dm = drive.drive_model(ax)
    N = dm.plant.n_mass
    dm.x[:] = 0.0
    dm.x[2:2 + N] = [1e-3, 0.0, -2e-3]  # twisted chain: all modes excited, 1682 Hz included
    xs = _open_loop(dm, 10000)
    chain = axis_chain(ax)
    E = chain.energy(xs[:, 2:2 + N], xs[:, 2 + N:])
    assert np.max(np.abs(E / E[0] - 1)) < 1e-9


def _open_loop_error(ax, dt, T, ua, ub):
    dm = drive.drive_model(ax, dt=dt)
    P = dm.plant
    N = P.n_mass
    dm.x[:] = 0.0
    dm.x[2 + N:] = 150.0  # rad/s everywhere: omega_e = 600 rad/s, strong cross-coupling
    dm.x[1] = 3.0
    x0 = dm.x.copy()
    n = int(round(T / dt))
    xs = _open_loop(dm, n, ua, ub)

    def rhs(t, x):  # the converter holds u_alpha,beta; the motor sees it through Park (eq. 4)
        th = P.pk[4] * x[2]
        return derivative(P, x, [np.cos(th) * ua + np.sin(th) * ub,
                                 -np.sin(th) * ua + np.cos(th) * ub, 0.0])

    sol = solve_ivp(rhs, (0, T), x0, method="Radau", rtol=1e-11, atol=1e-12,
                    t_eval=np.arange(n + 1) * dt)
    return np.max(np.abs(xs[:, :2] - sol.y[:2].T)) / np.max(np.abs(sol.y[:2]))


def test_plant_step_second_order_against_tight_ode(machine):
    """ETD2 plant step (with the held alpha-beta voltage seen at the mid-step angle) against
    scipy Radau (rtol 1e-11) of the continuous nonlinear plant, at high speed where the
    omega-cross-coupling, reluctance torque and friction act: error < 2 % of the current
    after 10 ms open loop at 0.1 ms, and second order (halving dt divides it by > 3)."""
    ax = machine.axes["x"].replace(**{"motor.L_q": 8e-3})
    e1 = _open_loop_error(ax, 1e-4, 0.01, 40.0, 250.0)
    e2 = _open_loop_error(ax, 5e-5, 0.01, 40.0, 250.0)
    assert e1 < 0.02
    assert e1 / e2 > 3.0


def test_step_halving_closed_loop(machine):
    """dt 0.1 ms vs 0.05 ms (controllers at the same absolute periods): the table trace of a
    10 um step changes by a small amount."""
    ax = machine.axes["x"]
    kw = dict(t_end=0.3, setpoint=lambda t: 1e-5 if t >= 0.01 else 0.0)
    r1 = cst.simulate_axis(ax, dt=1e-4, **kw)
    r2 = cst.simulate_axis(ax, dt=5e-5, **kw)
    x1, x2 = r1["x_table"], r2["x_table"][::2]
    diff = np.sqrt(np.mean((x1 - x2) ** 2)) / 1e-5
    assert diff < 0.01


def test_steady_start_has_no_transient(machine):
    for ax in machine.axes.values():
        v = 4.69e-3
        r = cst.simulate_axis(ax, t_end=0.2, setpoint=v * np.arange(2000) * 1e-4, velocity=v)
        assert np.ptp(r["e_x"]) < 1e-9 * abs(r["e_x"][0]) + 1e-12
        assert r["e_x"][0] == pytest.approx(v / ax.gains.kv)
        assert np.allclose(r["v_table"], v, rtol=1e-8)


def test_large_step_hits_current_and_voltage_limits(machine):
    ax = machine.axes["x"]
    r = cst.simulate_axis(ax, t_end=0.4, setpoint=lambda t: 0.05 if t > 0.01 else 0.0)
    i_max = ax.limits.i_max
    assert np.max(np.abs(r["i_q_ref"])) == pytest.approx(i_max, rel=1e-9)
    assert np.max(np.hypot(r["u_d"], r["u_q"])) <= ax.limits.u_max * (1 + 1e-9)
    assert np.max(np.abs(r["i_q"])) < 1.2 * i_max


def test_divergence_is_reported_with_partial_result(machine):
    """A load far beyond the motor's peak torque runs the axis away: the run stops with the
    time and the state, and keeps what it computed."""
    ax = machine.axes["x"]
    with pytest.raises(cst.SimulationDiverged) as ei:
        cst.simulate_axis(ax, t_end=2.0, load_force=lambda t: 5e5 if t > 0.01 else 0.0)
    e = ei.value
    assert 0.01 < e.time < 2.0
    assert "omega_motor" in e.state and "t =" in str(e)
    assert len(e.partial.t) == round(e.time / 1e-4)
    assert e.partial.meta["complete"] is False


def test_controller_period_must_be_multiple_of_dt(machine):
    with pytest.raises(ValueError, match="integer multiple"):
        drive.drive_model(machine.axes["x"], dt=3e-5)


def test_result_save_load_dataframe(tmp_path, machine):
    r = cst.simulate_axis(machine.axes["y"], t_end=0.01)
    p = r.save(tmp_path / "r.npz")
    r2 = cst.SimResult.load(p)
    assert r2.names == r.names and np.array_equal(r2["x_table"], r["x_table"])
    assert r2.meta["axis"] == "y"


def test_step_at_first_sample_starts_at_rest(machine):
    """A set-point step at t = 0 must not be read as a motion (np.gradient's one-sided
    difference would say step/dt)."""
    ax = machine.axes["x"]
    r = cst.simulate_axis(ax, t_end=0.01, setpoint=lambda t: 1e-5 if t > 0 else 0.0)
    assert r["v_table"][0] == 0.0 and r["x_table"][0] == 0.0


def test_plant_step_is_etd2_of_the_linear_part_plus_remainder(machine):
    """The step written with f alone equals the textbook ETD2 (Cox & Matthews 2002) with the
    remainder g = f - A0 x - B0 u: x_p = Phi x + G0 (B0 u + g(x)),
    x+ = x_p + G1 (g(x_p) - g(x)) / dt."""
    rng = np.random.default_rng(3)
    for name in ("x", "y"):
        ax = machine.axes[name].replace(**{"motor.L_q": 7e-3, "table.viscous": 50.0})
        dm = drive.drive_model(ax)
        P = dm.plant
        n = P.n_states

        def g(x, u, P=P, dm=dm):
            return derivative(P, x, u) - dm.A0 @ x - dm.B0 @ u

        for _ in range(20):
            x = rng.normal(size=n) * np.r_[5, 5, np.ones(P.n_mass), 50 * np.ones(P.n_mass)]
            ua, ub, F = rng.normal(size=3) * [100, 100, 500]
            dm.x[:] = x
            xs = _open_loop(dm, 1, ua, ub, F)
            th = P.pk[PK.p] * (x[2] + 0.5 * dm.dt * x[2 + P.n_mass])
            u = np.array([np.cos(th) * ua + np.sin(th) * ub, -np.sin(th) * ua + np.cos(th) * ub,
                          F])
            xp = dm.Phi @ x + dm.G0 @ (dm.B0 @ u + g(x, u))
            x_ref = xp + dm.G1 @ (g(xp, u) - g(x, u)) / dm.dt
            scale = np.abs(x_ref - x).max()
            np.testing.assert_allclose(xs[1], x_ref, rtol=0, atol=1e-9 * scale)


def test_controller_integrators_are_recorded_and_hold_the_steady_torque(machine):
    """At constant feed the speed integrator holds the friction torque: M = K_p I_w / T_i."""
    ax = machine.axes["x"]
    v = 4.69e-3
    r = cst.simulate_axis(ax, t_end=0.05, setpoint=v * np.arange(500) * 1e-4, velocity=v)
    g = ax.gains
    np.testing.assert_allclose(g.kp * r["I_w"] / g.ti, r["M_M"], rtol=1e-6)
    assert r.units["I_q"] == "A s"


def test_kernel_tanh_matches_libm_over_the_range_and_saturates():
    """The friction's tanh (expm1 form, sign beyond |x| 20) against libm's tanh: relative
    error at the rounding level near 0 (where 1 - e^{2x} cancels in the naive form), absolute
    beyond; exactly odd and exactly +-1 far out."""
    import math

    from numba import njit

    from cascade_tune.plant import _tanh

    f = njit(lambda x: _tanh(x))
    xs = np.concatenate([np.geomspace(1e-300, 1e-3, 200), np.linspace(1e-3, 25.0, 2001),
                         [19.999, 20.0, 20.001, 40.0, 1e300, np.inf]])
    for x in xs:
        got, ref = f(x), math.tanh(x)
        assert abs(got - ref) <= 4e-16 * abs(ref), x
        assert f(-x) == -got
    assert f(0.0) == 0.0 and f(25.0) == 1.0 and f(-np.inf) == -1.0
    assert _tanh(0.3) == f(0.3) and _tanh(0.3 + 0j) == np.tanh(0.3 + 0j)  # Python and complex


def test_discretise_memo_returns_fresh_copies_equal_to_the_expm():
    """The memoised Van Loan discretisation: the same matrices as a direct expm, and a
    caller's change to them does not reach the next caller."""
    import scipy.linalg

    from cascade_tune.drive import discretise

    A = np.array([[0.0, 1.0], [-4.0e4, -20.0]])
    dt = 1e-4
    Phi, G0, G1 = discretise(A, dt)
    assert np.allclose(Phi, scipy.linalg.expm(A * dt), rtol=1e-14, atol=0)
    assert np.allclose(A @ G0, Phi - np.eye(2), rtol=1e-12, atol=1e-15)  # A G0 = Phi - I
    Phi[:] = 0.0
    G0[:] = 0.0
    Phi2, G02, _ = discretise(A.copy(), dt)
    assert np.allclose(Phi2, scipy.linalg.expm(A * dt), rtol=1e-14, atol=0)
    assert np.any(G02 != 0.0) and Phi2.flags.writeable
    assert not np.allclose(discretise(A, 2 * dt)[0], Phi2)  # dt is part of the key
