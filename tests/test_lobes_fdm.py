"""FDM lobes: the fast monodromy against the explicit step-matrix product, the limit against
a plain bisection on that product, the steps rule's convergence (a check that fails for a
coarse discretization), and an independent semi-discretization (Insperger & Stépán 2004)."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from cascade_tune.errors import ArgumentError
from cascade_tune.lobes import (
    SAMPLES_PER_PERIOD,
    CuttingConditions,
    MillingDynamics,
    _fdm_monodromy,
    _fdm_monodromy_reference,
    _fdm_operators,
    _step_averages,
    highest_frequency,
    lobes,
    steps_per_speed,
)
from cascade_tune.lobes import _one_blas_thread as _one_thread
from cascade_tune.process import ToolDynamics, ToolMode

# the textbook benchmark (Insperger & Stépán 2004, Sect. 5): 2 teeth, K_t = 6e8, K_n = 2e8
# N/m^2, f_n = 922 Hz, zeta = 0.011, m = 0.03993 kg
MODE = ToolMode.from_mass(922.0, 0.011, 0.03993)
ONE_DOF = MillingDynamics(ToolDynamics(x=(MODE,)))
# 2 DOF with a second, stiffer mode in y: the directional matrix couples x and y
TWO_DOF = MillingDynamics(ToolDynamics(x=(MODE,), y=(ToolMode.from_mass(1300.0, 0.02, 0.05),)))
#: relative change of the limit depth when the discretization is doubled that counts as
#: converged (docs/model.md §9)
CONVERGED = 0.01


@pytest.fixture(autouse=True)
def _one_blas_thread():
    # the reference products are many ~100 x 100 matrix operations: a threaded BLAS only
    # slows them down (as in the FDM itself)
    with _one_thread():
        yield


def bench(ae_over_D, milling="down"):
    return CuttingConditions.from_immersion(2, 6e8, 2e8, ae_over_D, milling, beta=0.0, spin=-1)


def _first_unstable(grid, rho):
    """Index of the first depth of ``grid`` with ``rho(a) > 1`` (a stable one before it)."""
    j = next(i for i, a in enumerate(grid) if rho(a) > 1)
    assert j > 0
    return j


def _reduced(dyn, cond, m):
    A, Bf, C, _ = dyn.state_space()
    dirs = [i for i in (0, 1) if np.any(C[i])]
    return A, Bf[:, dirs], C[dirs], _step_averages(cond, m)[:, dirs][:, :, dirs]


def _rho_reference(dyn, cond, rpm, m, a):
    A, Bf, C, Hk = _reduced(dyn, cond, m)
    h = 60.0 / (cond.teeth * rpm) / m
    return np.max(np.abs(np.linalg.eigvals(_fdm_monodromy_reference(A, Bf, C, Hk, h, a))))


@pytest.mark.parametrize("dyn, cond", [(ONE_DOF, bench(1.0)), (TWO_DOF, bench(0.3, "up"))])
def test_fast_monodromy_equals_the_explicit_step_product(dyn, cond):
    m = 24
    A, Bf, C, Hk = _reduced(dyn, cond, m)
    rpm = np.array([6000.0, 15854.0])
    h = 60.0 / (cond.teeth * rpm) / m
    a = np.array([[2e-4, 1e-3, 4e-3]] * 2)
    mu = _fdm_monodromy(_fdm_operators(A, Bf, C, Hk, h), C, a)
    for s in range(2):
        for p in range(3):
            ev = np.linalg.eigvals(_fdm_monodromy_reference(A, Bf, C, Hk, h[s], a[s, p]))
            ref = ev[np.argmax(np.abs(ev))]
            assert abs(mu[s, p]) == pytest.approx(abs(ref), rel=1e-9)
            # the same multiplier (a real one may be either of a conjugate pair's sign of 0)
            assert min(abs(mu[s, p] - ref), abs(mu[s, p] - np.conj(ref))) < 1e-8 * abs(ref)


def test_large_monodromy_largest_multipliers_equal_the_full_eigenproblem(monkeypatch):
    # above DENSE_MAX only the multipliers of largest modulus are computed (Arnoldi)
    import cascade_tune.lobes as lobes_module

    m = 160  # D = 4 + 2 x 160 = 324 > DENSE_MAX
    A, Bf, C, Hk = _reduced(TWO_DOF, bench(0.3, "up"), m)
    h = 60.0 / (2 * np.array([3000.0])) / m
    ops = _fdm_operators(A, Bf, C, Hk, h)
    a = np.array([[2e-4, 1e-3, 4e-3]])
    assert 4 + 2 * m > lobes_module.DENSE_MAX
    mu = _fdm_monodromy(ops, C, a)
    monkeypatch.setattr(lobes_module, "DENSE_MAX", 10_000)
    full = _fdm_monodromy(ops, C, a)
    assert np.abs(mu) == pytest.approx(np.abs(full), rel=1e-10)
    assert np.abs(mu.imag) == pytest.approx(np.abs(full.imag), rel=1e-8, abs=1e-12)


@pytest.mark.parametrize("dyn, cond, rpm", [
    (ONE_DOF, bench(1.0), 10000.0),           # slotting, Hopf
    (ONE_DOF, bench(0.05), 18166.0),          # low immersion, flip
    (TWO_DOF, bench(0.3, "up"), 15000.0),     # 2 DOF, coupled
])
def test_limit_equals_a_plain_bisection_on_the_explicit_product(dyn, cond, rpm):
    m = 40
    res = lobes(dyn, cond, [rpm], "fdm", steps=m, samples_per_period=0, a_max=0.02)
    # the plain way: the first unstable depth on a fine geometric scan, then bisection
    grid = np.geomspace(1e-5, 0.02, 16)
    j = _first_unstable(grid, lambda a: _rho_reference(dyn, cond, rpm, m, a))
    lo, hi = grid[j - 1], grid[j]
    for _ in range(24):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if _rho_reference(dyn, cond, rpm, m, mid) > 1 else (mid, hi)
    # the fast search: 6 Illinois steps on log rho(log a); its bracket is ~1e-4 wide here
    assert res.a_lim_m[0] == pytest.approx(math.sqrt(lo * hi), rel=1e-3)


def test_steps_rule_counts_samples_of_the_highest_mode():
    assert highest_frequency(TWO_DOF) == 1300.0
    rpm = np.array([2000.0, 5000.0, 25000.0])
    m = steps_per_speed(TWO_DOF, bench(1.0), rpm, 40)
    tau = 60.0 / (2 * rpm)
    assert np.all(m >= SAMPLES_PER_PERIOD * 1300.0 * tau) and np.all(m >= 40)
    assert np.all(m % 8 == 0) and np.all(m - 8 < np.maximum(SAMPLES_PER_PERIOD * 1300 * tau, 40))
    assert list(steps_per_speed(TWO_DOF, bench(1.0), rpm, 40, samples=0)) == [40] * 3
    with pytest.raises(ArgumentError):
        lobes(ONE_DOF, bench(1.0), [1e4], samples_per_period=-1)


def _doubling_change(rpm, steps, samples, cond):
    a = [lobes(ONE_DOF, cond, [rpm], "fdm", steps=k * steps, samples_per_period=k * samples,
               a_max=0.02).a_lim_m[0] for k in (1, 2)]
    return a[1] / a[0] - 1


@pytest.mark.parametrize("rpm, coarse", [
    (5000.0, (40, 6.0)),   # low speed: 5.5 mode periods per tooth period; coarse: m = 40
    (25000.0, (8, 0.0)),   # high speed: 1.1 mode periods; the floor decides; coarse: m = 8
])
def test_steps_rule_is_converged_and_a_coarse_one_is_not(rpm, coarse):
    cond = bench(1.0)
    assert abs(_doubling_change(rpm, 40, SAMPLES_PER_PERIOD, cond)) < CONVERGED
    assert abs(_doubling_change(rpm, *coarse, cond)) > CONVERGED


# ----------------------------------------------------- semi-discretization (independent)
def _sdm_radius(rpm, a, cond, k):
    """Zeroth-order semi-discretization (Insperger & Stépán, Int. J. Numer. Meth. Eng. 61
    (2004) 117-141, Sect. 2-3) of the 1-DOF milling DDE x'' + 2 zeta wn x' + wn^2 x =
    -(a/m) h(t) (x(t) - x(t - tau)): over step i the coefficient h is its step average, the
    present term is kept exactly, e^{A_i dt}, and the delayed one x(t - tau) is the
    constant w x_{i-r+1} + (1 - w) x_{i-r} (r = tau/dt = k, w = 1/2). State (y_i, x_{i-1},
    ..., x_{i-k}); spectral radius of the product of the k step matrices."""
    wn, z, mm = MODE.omega_n, MODE.zeta, MODE.m
    tau = 60.0 / (cond.teeth * rpm)
    dt = tau / k
    h = _step_averages(cond, k)[:, 0, 0]  # the x-x entry = h(t) of their eq. 46
    D = 2 + k
    Phi = np.eye(D)
    for i in range(k):
        Ai = np.array([[0.0, 1.0], [-wn * wn - a * h[i] / mm, -2 * z * wn]])
        P = expm(Ai * dt)
        R = (P - np.eye(2)) @ np.linalg.solve(Ai, np.array([0.0, a * h[i] / mm]))
        # z_{i+1} = G_i z_i, applied row-wise (G_i is a shift but for its first two rows):
        # y_{i+1} = P y_i + R (x_{i-k+1} + x_{i-k}) / 2, then x_i, x_{i-1}, ..., x_{i+1-k}
        y = P @ Phi[:2] + 0.5 * np.outer(R, Phi[D - 2] + Phi[D - 1])
        Phi = np.concatenate([y, Phi[:1], Phi[2:D - 1]])
    return np.max(np.abs(np.linalg.eigvals(Phi)))


def _sdm_limit(rpm, cond, k, a_lo=1e-4, a_hi=0.02):
    grid = np.geomspace(a_lo, a_hi, 12)
    j = _first_unstable(grid, lambda a: _sdm_radius(rpm, a, cond, k))
    lo, hi = grid[j - 1], grid[j]
    for _ in range(18):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if _sdm_radius(rpm, mid, cond, k) > 1 else (mid, hi)
    return math.sqrt(lo * hi)


@pytest.mark.parametrize("ae, milling, rpm", [
    (1.0, "down", 10000.0),
    (0.05, "down", 18166.0),
    (0.05, "up", 10000.0),
])
def test_fdm_and_semi_discretization_converge_to_the_same_limit(ae, milling, rpm):
    cond = bench(ae, milling)
    fdm = lobes(ONE_DOF, cond, [rpm], "fdm", a_max=0.02).a_lim_m[0]
    # the SDM with 2x the FDM's steps (both methods converge as 1/m^2)
    k = 2 * int(steps_per_speed(ONE_DOF, cond, [rpm])[0])
    sdm = _sdm_limit(rpm, cond, k)
    # both within ~1 % of their limit (the doubling test above): the same lobes within 2 %
    assert fdm == pytest.approx(sdm, rel=0.02)



def test_cli_fdm_json_reports_the_steps_of_the_rule(capsys):
    import json

    from cascade_tune.cli import main

    assert main(["lobes", "paper_2022_tool", "--rpm", "2000:3000:2", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["method"] == "fdm" and all(a is not None and a > 0 for a in d["a_lim_m"])
    # Z = 5, the highest tool mode 780 Hz: m >= 24 x 780 Hz x 60 / (5 n)
    tau = 60.0 / (5 * np.array(d["rpm"]))
    assert np.all(np.array(d["fdm_steps"]) >= SAMPLES_PER_PERIOD * 780.0 * tau)
