"""PMSM dq model (eqs. 6-12, corrected torque): steady state, torque, energy balance."""

import numpy as np
import pytest

import cascade_tune as cst
from cascade_tune import motor as mot


@pytest.fixture
def pm():
    return cst.PMSM(R_s=0.55, L_d=5.5e-3, L_q=7.0e-3, psi_pm=0.224, pole_pairs=4, J=1.4e-3)


def test_corrected_torque_sign(pm):
    """M = 3/2 p (psi_d i_q - psi_q i_d): with L_d < L_q a negative i_d adds reluctance torque."""
    M0 = mot.torque(pm, 0.0, 10.0)
    assert M0 == pytest.approx(1.5 * 4 * 0.224 * 10.0)
    M_neg = mot.torque(pm, -5.0, 10.0)
    psi_d, psi_q = mot.flux_linkage(pm, -5.0, 10.0)
    assert M_neg == pytest.approx(1.5 * 4 * (psi_d * 10.0 - psi_q * -5.0))
    assert M_neg > M0  # (L_d - L_q) i_d i_q > 0 for i_d < 0, L_d < L_q


def test_steady_state_gives_zero_current_derivative_and_back_emf(pm):
    w_m, i_d, i_q = 150.0, -2.0, 8.0
    u_d, u_q = mot.steady_state_voltages(pm, w_m, i_d, i_q)
    di_d, di_q = mot.current_derivatives(pm, i_d, i_q, w_m, u_d, u_q)
    assert abs(di_d) < 1e-9 and abs(di_q) < 1e-9
    # open-circuit: u_q equals the back-EMF p*omega*psi_pm
    u_d0, u_q0 = mot.steady_state_voltages(pm, w_m, 0.0, 0.0)
    assert u_d0 == 0.0 and u_q0 == pytest.approx(4 * w_m * 0.224)


def test_power_balance(pm):
    """3/2 (u.i) = copper loss + mechanical power + d/dt magnetic energy (eqs. 6-11)."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        i_d, i_q, w, u_d, u_q = rng.normal(size=5) * [3, 10, 100, 50, 50]
        di_d, di_q = mot.current_derivatives(pm, i_d, i_q, w, u_d, u_q)
        p_el = mot.electrical_power(u_d, u_q, i_d, i_q)
        p_cu = 1.5 * pm.R_s * (i_d**2 + i_q**2)
        p_mech = mot.torque(pm, i_d, i_q) * w
        dW = 1.5 * (pm.L_d * i_d * di_d + pm.L_q * i_q * di_q)
        assert p_el == pytest.approx(p_cu + p_mech + dW, rel=1e-9, abs=1e-9)


def test_nlsys_steady_speed(pm):
    """The python-control nlsys accelerates with M/J and holds constant speed when the
    steady-state voltages and the matching load torque are applied."""
    sys = mot.pmsm_nlsys(pm)
    w, i_q = 100.0, 5.0
    u_d, u_q = mot.steady_state_voltages(pm, w, 0.0, i_q)
    M = mot.torque(pm, 0.0, i_q)
    dx = sys.updfcn(0.0, np.array([0.0, i_q, w, 0.0]), np.array([u_d, u_q, M]), {})
    np.testing.assert_allclose(dx, [0, 0, 0, w], atol=1e-9)
    dx = sys.updfcn(0.0, np.array([0.0, i_q, w, 0.0]), np.array([u_d, u_q, 0.0]), {})
    assert dx[2] == pytest.approx(M / pm.J)


def test_torque_constant_rms_figure():
    """docs/model.md §3: psi_pm 0.224 V s, p = 4 gives k_T 1.344 N m/A_peak = 1.90 N m/A_rms."""
    m = cst.load_machine("dnm500").axes["x"].motor
    assert m.k_T == pytest.approx(1.344)
    assert m.k_T * np.sqrt(2) == pytest.approx(1.90, abs=0.01)
