"""Tool-tip modes ([process.tool_dynamics]) and the linear mechanistic force model."""

import math

import numpy as np
import pytest
from process_files import MINIMAL_PROCESS

from cascade_tune._toml import ParameterError
from cascade_tune.process import (
    CuttingCoefficients,
    ToolDynamics,
    ToolMode,
    load_process_setup,
)
from cascade_tune.process.forces import forces_xy, kienzle_tooth_force, load_material

GOOD = MINIMAL_PROCESS.replace("[process.workpiece]", "dt = 1e-4\n[process.workpiece]", 1)

MODES = """
[process.tool_dynamics]
x = [{f_hz = 922.0, zeta = 0.011, k_N_m = 1.34e6}, {f_hz = 500.0, zeta = 0.05, k_N_m = 5e6}]
"""


def _load(exp_dir, body):
    f = exp_dir / "e.toml"
    f.write_text(body)
    return load_process_setup(f)


def test_modes_from_toml_missing_direction_is_rigid(exp_dir):
    s = _load(exp_dir, GOOD + MODES)
    td = s.tool_dynamics
    assert len(td.x) == 2 and td.y == () and not td.is_rigid
    assert td.x[0] == ToolMode(922.0, 0.011, 1.34e6)
    assert _load(exp_dir, GOOD).tool_dynamics.is_rigid
    assert _load(exp_dir, GOOD + "[process.tool_dynamics]\nx = []\n").tool_dynamics.is_rigid


def test_receptance_of_one_mode_by_hand():
    m = ToolMode.from_mass(922.0, 0.011, 0.03993)
    wn = 2 * math.pi * 922.0
    assert m.k == pytest.approx(0.03993 * wn**2)  # 1.34e6 N/m
    assert m.m == pytest.approx(0.03993) and m.c == pytest.approx(2 * 0.011 * 0.03993 * wn)
    assert m.receptance(0.0) == pytest.approx(1 / m.k)  # static compliance
    assert m.receptance(wn) == pytest.approx(1 / (2j * 0.011 * m.k))  # -90 deg, 1/(2 zeta k)
    # the mass-spring-damper: 1 / (k - m w^2 + j c w) at any w
    w = np.array([100.0, 3000.0, 9000.0])
    assert m.receptance(w) == pytest.approx(1 / (m.k - m.m * w**2 + 1j * m.c * w))
    td = ToolDynamics(x=(m, m), y=())
    assert td.receptance("x", w) == pytest.approx(2 * m.receptance(w))
    assert np.all(td.receptance("y", w) == 0) and td.f_max == 922.0
    H = td.frf(w)
    assert H.shape == (3, 2, 2) and np.all(H[:, 0, 1] == 0)


@pytest.mark.parametrize("body, key", [
    ("x = [{f_hz = 922.0, zeta = 0.011, k = 1e6}]", "process.tool_dynamics.x[0].k"),
    ("x = [{f_hz = 922.0, zeta = 0.011}]", "process.tool_dynamics.x[0].k_N_m"),
    ("y = [{f_hz = 922.0, zeta = 1.5, k_N_m = 1e6}]", "process.tool_dynamics.y[0].zeta"),
    ("y = [{f_hz = 922.0, zeta = 0.01, k_N_m = 1e16}]", "process.tool_dynamics.y[0].k_N_m"),
    ("z = []", "process.tool_dynamics.z"),
    ("x = 3", "process.tool_dynamics.x"),
])
def test_bad_modes_name_file_and_key(exp_dir, body, key):
    with pytest.raises(ParameterError) as e:
        _load(exp_dir, GOOD + "[process.tool_dynamics]\n" + body + "\n")
    assert e.value.key == key and e.value.file.endswith("e.toml")


def test_step_too_coarse_for_a_mode_is_an_error_naming_it(exp_dir):
    # 922 Hz at dt = 1e-4 s: 10.8 samples per period, passes; 1.2 kHz: 8.3, fails
    _load(exp_dir, GOOD + MODES)
    bad = GOOD + MODES.replace("{f_hz = 500.0", "{f_hz = 1200.0")
    with pytest.raises(ParameterError, match="1200 Hz has 8.33 samples") as e:
        _load(exp_dir, bad)
    assert e.value.key == "process.tool_dynamics.x[1].f_hz"


# ---- the linear mechanistic force model (Altintas, Manufacturing Automation, Sect. 2.4)

LIN = 'force_model = "linear"\n'
COEFS = "[process.cutting_coefficients]\nK_tc = 6e8\nK_rc = 2e8\nK_te = 2e4\nK_re = 1e4\n"


@pytest.mark.parametrize("kappa_deg", [90.0, 60.0])
def test_linear_force_of_a_hand_computed_chip(kappa_deg):
    c = CuttingCoefficients(K_tc=6e8, K_rc=2e8, K_te=2e4, K_re=1e4)
    kap = math.radians(kappa_deg)
    coef = c.coefficients("linear", kap)
    # h_r = 0.1 mm in the tool plane, a_p = 2 mm: h = h_r sin(kappa), b = a_p / sin(kappa);
    # F_t = K_tc b h + K_te b = 6e8 * 2e-3 * 1e-4 + 2e4 * 2e-3 / sin(kappa) = 120 N + 40 N / s
    h, ft, fr = kienzle_tooth_force(1e-4, 2e-3, coef)
    s = math.sin(kap)
    assert h == pytest.approx(1e-4 * s)
    assert ft == pytest.approx(120.0 + 40.0 / s, rel=1e-12)
    # F_r (in plane) = (K_rc b h + K_re b) sin(kappa) = 2e8*2e-3*1e-4 s + 1e4 * 2e-3 = 40 s + 20
    assert fr == pytest.approx(40.0 * s + 20.0, rel=1e-12)
    assert kienzle_tooth_force(0.0, 2e-3, coef)[1:] == (0.0, 0.0)  # out of cut: no edge force
    # the Python law agrees with the compiled one
    assert ft == pytest.approx(float(c.cutting_force(h, 2e-3 / s)))
    # resolved to X/Y: the tangential part opposes the edge velocity
    fx, fy = forces_xy(ft, 0.0, 0.0, 1.0)
    assert (float(fx), float(fy)) == pytest.approx((0.0, -ft))


def test_kienzle_coefficients_have_no_edge_terms():
    k = load_material("x2crnimo17-12-2").kienzle
    for model in ("paper", "full"):
        assert np.all(k.coefficients(model)[7:] == 0.0)
    with pytest.raises(ParameterError, match="cutting_coefficients"):
        k.coefficients("linear")


def test_linear_model_from_toml(exp_dir):
    s = _load(exp_dir, GOOD.replace("dt = 1e-4\n", "dt = 1e-4\n" + LIN) + COEFS)
    assert s.force_model == "linear" and s.force_law.K_tc == 6e8
    assert s.force_coefficients()[7] == 2e4
    with pytest.raises(ParameterError) as e:
        _load(exp_dir, GOOD.replace("dt = 1e-4\n", "dt = 1e-4\n" + LIN))
    assert e.value.key == "process.cutting_coefficients"
    with pytest.raises(ParameterError, match="only used with") as e:
        _load(exp_dir, GOOD + COEFS)
    with pytest.raises(ParameterError) as e:
        _load(exp_dir, GOOD.replace("dt = 1e-4\n", "dt = 1e-4\n" + LIN)
              + COEFS.replace("K_tc = 6e8", "K_tc = 6e2"))
    assert e.value.key == "process.cutting_coefficients.K_tc"


# ---- a measured tool-tip FRF fitted to modes (cascade_tune.fit_tool_modes)

def test_fit_tool_modes_recovers_known_modes_from_a_noisy_frf(tmp_path):
    from cascade_tune import fit_tool_modes, read_frf
    from cascade_tune.measurement import Measurement, write_frf

    truth = ToolDynamics(x=(ToolMode(600.0, 0.03, 3e7), ToolMode(1400.0, 0.02, 8e7)))
    f = np.linspace(200.0, 2500.0, 800)
    rng = np.random.default_rng(7)
    noise = 0.02  # std of ln|H| and of the phase (rad)
    H = truth.receptance("x", 2 * np.pi * f) * np.exp(noise * (rng.standard_normal(f.size)
                                                               + 1j * rng.standard_normal(f.size)))
    path = tmp_path / "tip.csv"
    write_frf(path, Measurement.from_response(f, H, "tool_tip"))
    m = read_frf(path)
    assert m.transfer == "tool_tip"
    fit = fit_tool_modes(m, n_modes=2)
    for got, sd, ref in zip(fit.modes, fit.std, truth.x, strict=True):
        for k in ("f_hz", "zeta", "k_N_m"):
            assert abs(getattr(got, k) - getattr(ref, k)) < 4 * sd[k]  # within 4 sigma
            assert sd[k] < 0.05 * getattr(ref, k)  # and determined to a few %
    # the residual RMS is the noise that was added
    assert fit.sigma == pytest.approx(noise, rel=0.1)


def test_fit_tool_modes_refuses_other_transfers():
    from cascade_tune import FitError, fit_tool_modes
    from cascade_tune.measurement import Measurement

    m = Measurement.from_response([10.0, 20.0, 30.0], [1e-6, 2e-6, 1e-6], "compliance")
    with pytest.raises(FitError, match="tool_tip"):
        fit_tool_modes(m)
