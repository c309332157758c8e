"""Torsional chain: analytic frequencies, energy, calibration, shipped DNM 500 element values."""

import math

import numpy as np
import pytest

import cascade_tune as cst
from cascade_tune import paper
from cascade_tune.mechanics import (
    Chain,
    axis_chain,
    calibrate,
    element_frequencies,
    modal_analysis,
)


def test_two_mass_analytic():
    J1, J2, k = 2e-3, 5e-3, 3e4
    modes = modal_analysis(Chain(J=[J1, J2], k=[k]))
    f = math.sqrt(k * (J1 + J2) / (J1 * J2)) / (2 * math.pi)
    assert modes.frequencies_hz[0] == 0.0
    assert modes.frequencies_hz[1] == pytest.approx(f, rel=1e-12)
    # clamped J1: J2 on the spring
    clamped = modal_analysis(Chain(J=[J1, J2], k=[k]), clamped=0)
    assert clamped.frequencies_hz[0] == pytest.approx(math.sqrt(k / J2) / (2 * math.pi))


def test_mode_shapes_mass_normalised_and_orthogonal():
    ch = Chain(J=[1e-3, 2e-3, 4e-3], k=[5e4, 2e4])
    m = modal_analysis(ch)
    np.testing.assert_allclose(m.shapes.T @ ch.M @ m.shapes, np.eye(3), atol=1e-10)
    w2 = (2 * np.pi * m.frequencies_hz) ** 2
    np.testing.assert_allclose(m.shapes.T @ ch.K @ m.shapes, np.diag(w2), atol=1e-6 * w2.max())


def test_chain_validation():
    with pytest.raises(ValueError, match="springs"):
        Chain(J=[1, 2, 3], k=[1])
    with pytest.raises(ValueError, match="> 0"):
        Chain(J=[1, -2], k=[1])


def test_shipped_element_frequencies_within_0p1_percent():
    m = cst.load_machine("dnm500")
    for name, ax in m.axes.items():
        f = element_frequencies(ax)
        for key, val in f.items():
            assert val == pytest.approx(paper.ELEMENT_FREQUENCIES_HZ[key], rel=1e-3), (name, key)


def test_coupled_modes_differ_from_element_values():
    """docs/model.md §2.4: the coupled chain's modes are not the element values."""
    ax = cst.load_machine("dnm500").axes["x"]
    free = modal_analysis(axis_chain(ax)).frequencies_hz
    assert free[0] == 0.0
    for f_el in element_frequencies(ax).values():
        assert np.min(np.abs(free[1:] / f_el - 1)) > 0.01


def test_calibrate_recovers_known_parameters():
    ax = cst.load_machine("dnm500").axes["x"]
    truth = ax.replace(**{"coupling.k": 9.1e4, "motor.J": 1.1e-3, "table.mass": 700.0})
    targets = element_frequencies(truth)
    del targets["ball_screw"]
    cal = calibrate(ax, targets, ["coupling.k", "table.mass"])
    assert cal.values["table.mass"] == pytest.approx(700.0, rel=1e-8)
    # one equation, coupling.k and motor.J: fix J, recover k
    cal2 = calibrate(ax.replace(**{"motor.J": 1.1e-3}), targets, ["coupling.k", "table.mass"])
    assert cal2.values["coupling.k"] == pytest.approx(9.1e4, rel=1e-8)
    assert max(abs(e) for e in cal2.relative_errors.values()) < 1e-10


def test_calibrate_on_coupled_modes():
    """calibrate works on any named frequencies, here the coupled free modes."""
    ax = cst.load_machine("dnm500").axes["x"]

    def coupled(a):
        f = modal_analysis(axis_chain(a)).frequencies_hz
        return {"mode1": f[1], "mode2": f[2]}

    truth = ax.replace(**{"coupling.k": 6e4, "table.mass": 550.0})
    cal = calibrate(ax, coupled(truth), ["coupling.k", "table.mass"], frequencies=coupled)
    assert cal.values["coupling.k"] == pytest.approx(6e4, rel=1e-6)
    assert cal.values["table.mass"] == pytest.approx(550.0, rel=1e-6)


def test_shipped_values_are_the_documented_calibrate_call():
    """dnm500.toml says its screw length, rotor inertia and masses come from calibrate()
    started at the nominal values; re-run that call."""
    ax = cst.load_machine("dnm500").axes["x"]
    nominal = ax.replace(**{"screw.length": 1.2, "motor.J": 14.3e-4, "table.mass": 481.0})
    keys = ["ball_screw", "rotor_on_coupling", "axis_x"]
    cal = calibrate(nominal, {k: paper.ELEMENT_FREQUENCIES_HZ[k] for k in keys},
                    ["screw.length", "motor.J", "table.mass"])
    assert cal.values["screw.length"] == pytest.approx(ax.screw.length, rel=1e-9)
    assert cal.values["motor.J"] == pytest.approx(ax.motor.J, rel=1e-9)
    assert cal.values["table.mass"] == pytest.approx(ax.table.mass, rel=1e-9)
    ay = cst.load_machine("dnm500").axes["y"]
    cal_y = calibrate(ay.replace(**{"table.mass": 1307.0}), {"axis_y": 199.1}, ["table.mass"])
    assert cal_y.values["table.mass"] == pytest.approx(ay.table.mass, rel=1e-9)


def test_energy_of_chain():
    ch = Chain(J=[1.0, 2.0], k=[3.0])
    assert ch.energy([1.0, 0.0], [0.0, 1.0])[0] == pytest.approx(0.5 * 3.0 + 0.5 * 2.0)
