"""Disturbance and sensor models (cascade_tune.disturbances) against independent references:
the uniform quantiser's q^2/12, cogging at order x rotation frequency, a current offset's torque
ripple at f_e with the analytic amplitude, the force noise's RMS and spectrum, seeds, input
errors, and the clean model staying the default."""

import math

import numpy as np
import pytest
import scipy.signal

import cascade_tune as cst
from cascade_tune._toml import ParameterError
from cascade_tune.disturbances import (
    CurrentSensor,
    Disturbances,
    Encoder,
    ForceNoise,
    TorqueRipple,
    force_factor,
    force_noise_psd,
    load_disturbances,
    measured_angle,
    pack,
)
from cascade_tune.drive import CP_SIZE, controller_vector


@pytest.fixture(scope="module")
def axis():
    return cst.load_machine("dnm500").axes["x"]


def _cp(axis, d):
    cp = controller_vector(axis, axis.gains, 1e-4)
    cp[CP_SIZE:] = pack(d, axis.motor.k_T)
    return cp


def _sine_amplitude(t, y, f):
    """Least-squares amplitude of the component at f (record of whole periods)."""
    A = np.column_stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(A, y, rcond=None)
    return math.hypot(c[0], c[1])


def test_encoder_quantisation_noise_is_q2_over_12(axis):
    enc = Encoder(counts_per_rev=4096)
    cp = _cp(axis, Disturbances(encoder=enc))
    th = np.random.default_rng(1).uniform(0, 20 * math.pi, 200_000)
    err = np.array([measured_angle(v, cp) for v in th]) - th
    q = 2 * math.pi / 4096
    assert np.abs(err).max() <= q / 2 * (1 + 1e-9)
    assert np.var(err) == pytest.approx(q**2 / 12, rel=0.02)
    # interpolation error: the first harmonic of the signal period with the stated amplitude
    enc = Encoder(counts_per_rev=2**24, lines_per_rev=512, interpolation_error=0.01)
    cp = _cp(axis, Disturbances(encoder=enc))
    th = np.linspace(0, 2 * math.pi, 100_000, endpoint=False)
    err = np.array([measured_angle(v, cp) for v in th]) - th
    amp = _sine_amplitude(th / (2 * math.pi), err, 512.0)
    assert amp == pytest.approx(0.01 * 2 * math.pi / 512, rel=0.01)


def _constant_speed(axis, v, t_end, d):
    return cst.simulate_axis(axis, t_end=t_end, setpoint=lambda t: v * t, velocity=v,
                             disturbances=d)


def test_cogging_appears_at_order_times_rotation_frequency(axis):
    v = 0.05  # m/s -> motor at v / lead rev/s
    f_rot = v / axis.screw.lead
    order = 24
    d = Disturbances(torque_ripple=TorqueRipple(cogging_orders=(order,),
                                                cogging_amplitudes=(0.2,)))
    t_end = 40 / (order * f_rot)  # 40 cogging periods
    r = _constant_speed(axis, v, t_end, d)
    w = r[[k for k in r.signals if k.startswith("omega_")][0]]
    f, a = scipy.signal.periodogram(w - w.mean(), fs=1e4, window="hann", scaling="spectrum")
    band = (f > 2) & (f < 2000)
    f_peak = f[band][np.argmax(a[band])]
    assert f_peak == pytest.approx(order * f_rot, abs=1.5 * (f[1] - f[0]))
    # without the model there is nothing at that frequency
    r0 = _constant_speed(axis, v, t_end, None)
    w0 = r0[[k for k in r0.signals if k.startswith("omega_")][0]]
    t = r.t
    assert _sine_amplitude(t, w0, order * f_rot) < 1e-3 * _sine_amplitude(t, w, order * f_rot)


def test_current_offset_gives_torque_ripple_at_fe_with_the_analytic_amplitude(axis):
    # f_e = 2.5 Hz, far below the current loop's ~530 Hz crossover, where the loop puts the
    # measured current on its set-point up to ~f_e/f_c (at 25 Hz the speed loop's reaction to
    # the ripple, tracked by the current loop, adds ~3 %)
    v = 0.01
    f_e = axis.motor.pole_pairs * v / axis.screw.lead
    cs = CurrentSensor(full_scale=60.0, offset=(0.3, -0.1, 0.05))
    r = _constant_speed(axis, v, 20 / f_e, Disturbances(current_sensor=cs))
    k_T = axis.motor.k_T
    # the loop puts the measured current on its set-point: the true torque differs from the
    # commanded by the offset vector rotating at f_e
    ripple = r["M_M"] - k_T * r["i_q_ref"]
    sl = slice(int(0.1 * len(r.t)), None)
    n = int((len(r.t) - sl.start) * r.t[1] * f_e) / f_e / r.t[1]
    sl = slice(sl.start, sl.start + int(n))
    amp = _sine_amplitude(r.t[sl], ripple[sl], f_e)
    assert cs.offset_vector() == pytest.approx(
        math.hypot(2 / 3 * (0.3 - 0.5 * (-0.1 + 0.05)), (-0.1 - 0.05) / math.sqrt(3)))
    assert amp == pytest.approx(k_T * cs.offset_vector(), rel=0.005)
    # and no ripple at f_e without the offset
    r0 = _constant_speed(axis, v, 20 / f_e, None)
    amp0 = _sine_amplitude(r0.t[sl], (r0["M_M"] - k_T * r0["i_q_ref"])[sl], f_e)
    assert amp0 < 0.01 * amp


def test_force_noise_has_the_stated_rms_and_spectrum():
    dt = 1e-4
    m = ForceNoise(rms_fraction=0.05, corner_hz=100.0)
    x = force_factor(m, 400_000, dt, seed=7) - 1.0
    assert np.std(x) == pytest.approx(0.05, rel=0.05)
    assert abs(np.mean(x)) < 0.01
    f, S = scipy.signal.welch(x, fs=1 / dt, nperseg=4096)
    ref = force_noise_psd(f, m, dt)
    for lo, hi in ((5, 50), (50, 200), (200, 1000), (1000, 4000)):
        b = (f >= lo) & (f < hi)
        assert S[b].mean() == pytest.approx(ref[b].mean(), rel=0.1), (lo, hi)
    # the analytic PSD integrates to the variance
    ff = np.linspace(0, 0.5 / dt, 200_001)
    assert np.trapezoid(force_noise_psd(ff, m, dt), ff) == pytest.approx(0.05**2, rel=1e-3)
    # same seed, same series; another seed, another series
    assert np.array_equal(force_factor(m, 1000, dt, 7), force_factor(m, 1000, dt, 7))
    assert not np.array_equal(force_factor(m, 1000, dt, 7), force_factor(m, 1000, dt, 8))
    assert np.array_equal(force_factor(None, 10, dt, 7), np.ones(10))


def test_current_noise_is_seeded_and_white_with_the_stated_rms(axis):
    cs = CurrentSensor(full_scale=60.0, noise_rms=0.05)
    runs = [_constant_speed(axis, 0.01, 0.05, Disturbances(seed=s, current_sensor=cs))
            for s in (1, 1, 2)]
    assert np.array_equal(runs[0]["i_q"], runs[1]["i_q"])
    assert not np.array_equal(runs[0]["i_q"], runs[2]["i_q"])
    # the sampled noise of one phase: stated RMS (kernel output against a zero current)
    from cascade_tune.disturbances import measured_currents

    cp = _cp(axis, Disturbances(seed=3, current_sensor=cs))
    dq = np.array([measured_currents(k, 0.0, 0.0, 0.0, cp) for k in range(20000)])
    # at theta_e = 0: i_d = Clarke alpha = 2/3 (n_a - (n_b + n_c)/2): variance 2/3 sigma^2
    assert np.std(dq[:, 0]) == pytest.approx(0.05 * math.sqrt(2 / 3), rel=0.03)
    assert abs(np.corrcoef(dq[1:, 0], dq[:-1, 0])[0, 1]) < 0.03


def test_current_measurement_kernel_matches_the_transforms(axis):
    from cascade_tune.disturbances import measured_currents
    from cascade_tune.transforms import abc_to_dq, dq_to_abc

    cs = CurrentSensor(full_scale=60.0, offset=(0.2, -0.1, 0.03), gain_error=(0.01, 0, -0.02))
    cp = _cp(axis, Disturbances(current_sensor=cs))
    for i_d, i_q, th in ((0.0, 5.0, 0.3), (-1.0, 12.0, 4.0)):
        abc = dq_to_abc(np.array([i_d, i_q]), th)
        ref = abc_to_dq(abc * (1 + np.array(cs.gain_error)) + np.array(cs.offset), th)
        assert np.allclose(measured_currents(0, i_d, i_q, th, cp), ref, atol=1e-12)


def test_all_models_off_is_the_clean_model_bit_for_bit(axis):
    a = _constant_speed(axis, 0.01, 0.05, None)
    b = _constant_speed(axis, 0.01, 0.05, Disturbances(seed=5))
    assert all(np.array_equal(a[k], b[k]) for k in a.signals)
    assert Disturbances().active == []


def test_toml_errors_name_the_file_and_key(tmp_path):
    d = load_disturbances({"seed": 2, "encoder": {"counts_per_rev": 8192}}, "m.toml")
    assert d.encoder.q == pytest.approx(2 * math.pi / 8192)
    with pytest.raises(ParameterError, match=r"m.toml: disturbances.encoder.count"):
        load_disturbances({"encoder": {"counts": 8192}}, "m.toml")
    with pytest.raises(ParameterError, match=r"disturbances.current_sensor.offset"):
        load_disturbances({"current_sensor": {"full_scale": 50.0, "offset": [0.1]}}, "m.toml")
    with pytest.raises(ParameterError, match=r"disturbances.start"):
        load_disturbances({"start": "moving"}, "m.toml")
    with pytest.raises(ParameterError, match=r"torque_ripple.cogging_amplitudes"):
        load_disturbances({"torque_ripple": {"cogging_orders": [24]}}, "m.toml")
    # through an experiment file
    src = (cst._toml.data_path("experiments", "paper_2022.toml")).read_text()
    gdir = cst._toml.data_path("gcode")
    p = tmp_path / "e.toml"
    p.write_text(src.replace('gcode = "paper_2022.ngc"', f'gcode = "{gdir / "paper_2022.ngc"}"')
                 + '\n[disturbances.force_noise]\nrms_fraction = 2.0\n')
    with pytest.raises(ParameterError, match=r"e.toml: disturbances.force_noise.rms_fraction"):
        cst.load_experiment(p)


def test_start_from_rest_begins_at_the_first_section():
    exp = cst.load_experiment("paper_2022")
    t0 = exp.t_start
    r = cst.cosimulate(exp.with_disturbances(start="rest"), t_end=t0 + 0.2)
    assert r.t[0] == pytest.approx(t0, abs=exp.dt)
    assert r["x.v_table"][0] == 0.0 and r["y.v_table"][0] == 0.0
    v = math.hypot(exp.setpoints.vx[int(round(t0 / exp.dt))],
                   exp.setpoints.vy[int(round(t0 / exp.dt))])
    assert abs(r["x.v_table"][-1]) == pytest.approx(v / math.sqrt(2), rel=0.05)


def test_the_commented_example_of_the_shipped_experiment_parses():
    import tomllib

    src = cst._toml.data_path("experiments", "paper_2022.toml").read_text()
    block = src[src.index("# [disturbances]"):]
    table = tomllib.loads("\n".join(line[2:] for line in block.splitlines()))
    d = load_disturbances(table["disturbances"], "paper_2022.toml")
    assert d.active == ["encoder", "current_sensor", "torque_ripple", "force_noise",
                        "start_from_rest"]
    # and the shipped experiment itself has every model off
    assert cst.load_experiment("paper_2022").disturbances == Disturbances()


def test_cosimulation_same_seed_same_result():
    """Bit for bit with the same seed (not across block sizes: the geometry of other blocks
    differs by ~1e-10 N, which an ADC quantiser can turn into one step)."""
    exp = cst.load_experiment("paper_2022")
    d = Disturbances(seed=4, current_sensor=CurrentSensor(50.0, 12, noise_rms=0.05),
                     force_noise=ForceNoise(0.05))
    runs = [cst.cosimulate(exp.with_disturbances(d, seed=s), t_end=exp.t_start + 0.1)
            for s in (4, 4, 5)]
    assert np.array_equal(runs[0]["F_x"], runs[1]["F_x"])
    assert np.array_equal(runs[0]["x.i_q"], runs[1]["x.i_q"])
    assert not np.array_equal(runs[0]["x.i_q"], runs[2]["x.i_q"])
    assert runs[0].meta["disturbances"] == ["current_sensor", "force_noise"]


def _steady_amplitude(r, sig, f, skip=0.3):
    t = r.t
    k0 = int(skip * len(t))
    n = int(int((len(t) - k0) * (t[1] - t[0]) * f) / f / (t[1] - t[0]))
    sl = slice(k0, k0 + n)
    return _sine_amplitude(t[sl], np.asarray(r[sig])[sl], f)


@pytest.mark.parametrize("case", ["cogging", "current offset"])
def test_linear_model_predicts_the_nonlinear_response(axis, case):
    """The linear parts of the models (disturbances.linear_disturbance_model) give the table
    acceleration of the co-simulated drive at the disturbance frequency within 3 % (the
    report's linear-vs-co-simulation threshold: sample-and-hold as half-period delays)."""
    from cascade_tune.disturbances import LINEAR_INPUTS, linear_disturbance_model

    v = 0.05  # cogging order 24 at 75 Hz, the current offset at f_e = 12.5 Hz
    f_rot = v / axis.screw.lead
    if case == "cogging":
        d = Disturbances(torque_ripple=TorqueRipple(cogging_orders=(24,),
                                                    cogging_amplitudes=(0.2,)))
        f, amp, inp = 24 * f_rot, 0.2, "M_d"
    else:
        cs = CurrentSensor(full_scale=60.0, offset=(0.3, -0.1, 0.05))
        d = Disturbances(current_sensor=cs)
        f, amp, inp = axis.motor.pole_pairs * f_rot, cs.offset_vector(), "n_i_q"
    r = _constant_speed(axis, v, 30 / f, d)
    measured = _steady_amplitude(r, "a_table", f)
    lin = linear_disturbance_model(cst.linear_model(axis))
    H = lin.frequency_response("disturbance", np.array([2 * np.pi * f]))
    predicted = abs(H[0, 0, LINEAR_INPUTS.index(inp)]) * amp
    assert measured == pytest.approx(predicted, rel=0.03), (f, measured, predicted)
