"""DSP invariants of cascade_tune.signals (envelopes, spectra, peaks, expected/alias lines)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cascade_tune import signals as S

FS = 10_000.0  # 0.1 ms step, as the paper
F_CARRIER = 1154.2  # stiff mode ("serially connected mechanical elements")
F_TOOTH = 796.0 * 5 / 60.0  # 66.333 Hz
F_RES = 19.4
A_CARRIER = 2.0
M_TOOTH, M_RES = 0.3, 0.2  # modulation depths


def _t(duration: float, fs: float = FS) -> np.ndarray:
    return np.arange(int(round(duration * fs))) / fs


@pytest.fixture(scope="module")
def am_signal():
    """Carrier at 1154.2 Hz, amplitude-modulated at 66.33 Hz and 19.4 Hz (known depths)."""
    t = _t(4.0)
    env = A_CARRIER * (
        1.0
        + M_TOOTH * np.cos(2 * np.pi * F_TOOTH * t + 0.3)
        + M_RES * np.cos(2 * np.pi * F_RES * t + 1.1)
    )
    return t, env * np.cos(2 * np.pi * F_CARRIER * t + 0.7), env


ENVELOPE_CASES = {
    "peaks": dict(method="peaks", f_ref=F_CARRIER),
    "peaks-|x|": dict(method="peaks", f_ref=F_CARRIER, rectify=True),
    "peaks-sine": dict(method="peaks", f_ref=F_CARRIER, interp="sine"),
    "peaks-2periods": dict(method="peaks", f_ref=F_CARRIER, periods=2.0),
    "peaks-window": dict(method="peaks", window=9),
    "hilbert": dict(method="hilbert"),
}


# --------------------------------------------------------------------------- envelope


@pytest.mark.parametrize("case", list(ENVELOPE_CASES))
def test_envelope_spectrum_recovers_modulation(am_signal, case):
    t, x, _ = am_signal
    env = S.envelope(x, FS, **ENVELOPE_CASES[case])
    assert env.shape == x.shape
    f, a = S.amplitude_spectrum(env, FS, fmax=500.0)
    df = f[1] - f[0]
    for f0, amp in ((F_TOOTH, M_TOOTH * A_CARRIER), (F_RES, M_RES * A_CARRIER)):
        p = S.peak_near(f, a, f0, 1.0)
        assert p is not None
        assert abs(p.frequency - f0) < 0.05 * df  # a fraction of the bin width
        assert p.amplitude == pytest.approx(amp, rel=0.02)
    # the two modulation lines are the two largest lines of the envelope spectrum
    top = S.peaks(f, a, n=2, sort="frequency")
    assert [round(p.frequency, 1) for p in top] == [F_RES, round(F_TOOTH, 1)]


@pytest.mark.parametrize("case", ["peaks", "peaks-sine", "hilbert"])
def test_envelope_tracks_true_amplitude(am_signal, case):
    _, x, env_true = am_signal
    env = S.envelope(x, FS, **ENVELOPE_CASES[case])
    inner = slice(200, -200)  # edge effects (spline hold, Hilbert periodicity)
    assert np.max(np.abs(env[inner] - env_true[inner])) < 0.02 * A_CARRIER


def test_peak_refinement_reduces_sampling_bias(am_signal):
    """At 8.7 samples per carrier period the largest sample is up to 6.5 % low."""
    _, x, env_true = am_signal
    inner = slice(200, -200)
    err = {
        interp: np.max(np.abs(S.envelope(x, FS, f_ref=F_CARRIER, interp=interp) - env_true)[inner])
        for interp in ("none", "parabolic", "sine")
    }
    assert err["none"] > 0.04 * A_CARRIER
    assert err["parabolic"] < err["none"] / 5
    assert err["sine"] < err["parabolic"]


def test_envelope_knots_are_crests(am_signal):
    t, x, _ = am_signal
    tk, vk = S.envelope_knots(x, FS, f_ref=F_CARRIER)
    assert np.all(np.diff(tk) > 0)
    # one crest per carrier period
    assert tk.size == pytest.approx(t[-1] * F_CARRIER, abs=3)
    true = A_CARRIER * (
        1.0
        + M_TOOTH * np.cos(2 * np.pi * F_TOOTH * tk + 0.3)
        + M_RES * np.cos(2 * np.pi * F_RES * tk + 1.1)
    )
    np.testing.assert_allclose(vk, true, rtol=0.015)


def test_envelope_estimates_reference_frequency(am_signal):
    _, x, _ = am_signal
    np.testing.assert_allclose(S.envelope(x, FS), S.envelope(x, FS, f_ref=F_CARRIER), atol=1e-3)


def test_upper_envelope_keeps_low_frequency_component_abs_doubles_it():
    """Design decision: maxima of x (default) vs of |x| with an additive 19.4 Hz motion."""
    t = _t(4.0)
    b = 0.5 * np.cos(2 * np.pi * F_RES * t)
    x = b + A_CARRIER * np.cos(2 * np.pi * F_CARRIER * t)
    f, a = S.amplitude_spectrum(S.envelope(x, FS, f_ref=F_CARRIER), FS, fmax=500)
    p = S.peak_near(f, a, F_RES, 0.5)
    assert p is not None and p.amplitude == pytest.approx(0.5, rel=0.02)
    assert S.peak_near(f, a, 2 * F_RES, 0.5) is None
    f, a = S.amplitude_spectrum(
        S.envelope(x, FS, f_ref=F_CARRIER, rectify=True, periods=2.0), FS, fmax=500
    )
    assert S.peak_near(f, a, F_RES, 0.5) is None
    p2 = S.peak_near(f, a, 2 * F_RES, 0.5)  # |b| has its fundamental at 2 f
    assert p2 is not None and p2.amplitude == pytest.approx(0.5 * 4 / (3 * np.pi), rel=0.05)


def test_bandpassed_hilbert_sees_only_the_modulation():
    """Cross-check recipe: band-pass around the carrier, then Hilbert -> modulation alone."""
    t = _t(4.0)
    env_true = A_CARRIER * (1 + M_TOOTH * np.cos(2 * np.pi * F_TOOTH * t))
    x = 0.5 * np.cos(2 * np.pi * F_RES * t) + env_true * np.cos(2 * np.pi * F_CARRIER * t)
    res = S.vibration_amplitude(x, FS, band=(800.0, 1500.0), method="hilbert")
    p = res.peak_near(F_TOOTH, 0.5)
    assert p is not None and p.amplitude == pytest.approx(M_TOOTH * A_CARRIER, rel=0.02)
    assert res.peak_near(F_RES, 1.0) is None


# --------------------------------------------------------------------------- spectrum


@pytest.mark.parametrize("window", ["hann", "boxcar", "flattop", ("kaiser", 8.0)])
def test_on_bin_sinusoid_peak_equals_amplitude(window):
    n = 4000
    k = 321
    x = 1.7 * np.cos(2 * np.pi * k * np.arange(n) / n + 0.4)
    f, a = S.amplitude_spectrum(x, FS, window=window)
    assert f[np.argmax(a)] == pytest.approx(k * FS / n)
    assert a.max() == pytest.approx(1.7, rel=1e-6)  # leakage of the -f image only


def test_dc_and_nyquist_are_not_doubled():
    n = 64
    x = 0.5 + 0.25 * np.cos(np.pi * np.arange(n))  # DC and Nyquist
    f, a = S.amplitude_spectrum(x, FS, window="boxcar", detrend=None)
    assert a[0] == pytest.approx(0.5)
    assert f[-1] == pytest.approx(FS / 2)
    assert a[-1] == pytest.approx(0.25)
    _, a_mean = S.amplitude_spectrum(x, FS, window="boxcar")
    assert a_mean[0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("offset", [0.13, 0.37, 0.5, 0.81])
def test_off_bin_sinusoid_scalloping_and_refinement(offset):
    n = 4000
    f0 = (321 + offset) * FS / n
    x = 1.7 * np.cos(2 * np.pi * f0 * np.arange(n) / FS + 0.9)
    f, a = S.amplitude_spectrum(x, FS)
    scallop = 8.0 / (3.0 * np.pi)  # Hann at half a bin: 0.8488 (1.42 dB) [Harris 1978]
    assert 1.7 * scallop * 0.999 <= a.max() <= 1.7
    p = S.peaks(f, a, n=1)[0]
    assert p.frequency == pytest.approx(f0, abs=1e-3 * FS / n)
    assert p.amplitude == pytest.approx(1.7, rel=1e-3)
    g = S.peaks(f, a, n=1, refine="gaussian")[0]
    assert g.frequency == pytest.approx(f0, abs=0.02 * FS / n)
    assert g.amplitude == pytest.approx(1.7, rel=0.04)
    raw = S.peaks(f, a, n=1, refine=False)[0]
    assert raw.amplitude == pytest.approx(a.max())


def test_refinement_on_zero_padded_and_boxcar_spectra():
    n = 1000
    f0 = 123.456
    x = np.sin(2 * np.pi * f0 * np.arange(n) / FS)
    f, a = S.amplitude_spectrum(x, FS, nfft=4 * n)
    p = S.peaks(f, a, n=1, zero_pad=4)[0]
    assert p.frequency == pytest.approx(f0, abs=1e-3)
    assert p.amplitude == pytest.approx(1.0, rel=1e-3)
    # boxcar sidelobes decay slowly: the -f0 image leaks ~1/(2 pi k) into the line's bins,
    # so use a longer record (line at bin ~123) for a tight check
    x = np.sin(2 * np.pi * f0 * np.arange(10 * n) / FS)
    f, a = S.amplitude_spectrum(x, FS, window="boxcar")
    p = S.peaks(f, a, n=1, window="boxcar")[0]
    assert p.frequency == pytest.approx(f0, abs=0.01 * (f[1] - f[0]))
    assert p.amplitude == pytest.approx(1.0, rel=0.01)


def test_fmax_limits_spectrum():
    x = np.random.default_rng(1).standard_normal(2000)
    f, a = S.amplitude_spectrum(x, FS, fmax=500.0)
    assert f[-1] <= 500.0 < f[-1] + (f[1] - f[0]) + 1e-9
    assert f.shape == a.shape


# --------------------------------------------------------------------------- peaks


@pytest.fixture(scope="module")
def two_lines():
    rng = np.random.default_rng(7)
    t = _t(2.0)
    x = (
        1.0 * np.cos(2 * np.pi * 66.7 * t)
        + 0.4 * np.cos(2 * np.pi * 19.4 * t + 1.0)
        + 0.01 * rng.standard_normal(t.size)
    )
    return S.amplitude_spectrum(x, FS, fmax=500.0)


def test_peaks_finds_known_lines(two_lines):
    f, a = two_lines
    pk = S.peaks(f, a, n=2)
    assert [round(p.frequency, 2) for p in pk] == [66.7, 19.4]  # descending amplitude
    assert pk[0].amplitude == pytest.approx(1.0, rel=0.01)
    assert pk[1].amplitude == pytest.approx(0.4, rel=0.01)
    by_f = S.peaks(f, a, n=2, sort="frequency")
    assert [p.frequency for p in by_f] == sorted(p.frequency for p in pk)
    assert np.array(pk).shape == (2, 2)
    assert len(S.peaks(f, a, n=None, prominence=0.1)) == 2
    only = S.peaks(f, a, n=3, fmin=30.0, fmax=100.0, prominence=0.1)
    assert len(only) == 1 and only[0].frequency == pytest.approx(66.7, abs=0.01)


def test_peak_near(two_lines):
    f, a = two_lines
    p = S.peak_near(f, a, 19.4, 1.0)
    assert p is not None and p.frequency == pytest.approx(19.4, abs=0.01)
    assert S.peak_near(f, a, 30.0, 1.0) is None
    assert S.peak_near(f, a, 250.0, 5.0) is None  # noise only
    # "tooth passing within 1 % of 66.7 Hz"
    assert S.peak_near(f, a, 66.7 * 1.0055, rtol=0.01) is not None
    assert S.peak_near(f, a, 66.7 * 1.02, rtol=0.01) is None
    # the window's sidelobes beside a strong line are not peaks
    df = f[1] - f[0]
    assert S.peak_near(f, a, 66.7 + 4 * df, 1.6 * df) is None
    near = S.peak_near(f, a, 66.7, 1.0, select="nearest")
    assert near is not None and near.frequency == pytest.approx(66.7, abs=0.01)


# --------------------------------------------------------------------------- expected lines


def test_tooth_passing_frequency_and_harmonics():
    ft = S.tooth_passing_frequency(796, 5)
    assert ft == pytest.approx(66.3333333, rel=1e-9)
    assert abs(ft - 63.3) > 3  # the paper's eq. 19 prints 63.3 Hz (arithmetic error)
    assert (66.7 - ft) / ft == pytest.approx(0.0055, abs=0.0002)  # measured peak +0.55 %
    np.testing.assert_allclose(S.harmonics(ft, 4), [66.333, 132.667, 199.0, 265.333], atol=1e-3)


def _tooth_force(n: np.ndarray, steps_per_tooth: float) -> np.ndarray:
    """Point-sampled climb-milling tooth force: jump at entry (max chip), 0 at exit."""
    u = (n / steps_per_tooth) % 1.0
    engaged = 0.7375  # a_e = 8 mm on D = 40 mm: 53.1 deg of the 72 deg tooth pitch
    h = np.sin(np.deg2rad(53.13) * np.clip(1.0 - u / engaged, 0.0, 1.0))
    return np.where(u < engaged, h**0.79, 0.0)


@pytest.mark.parametrize(("steps_per_tooth", "order"), [(150.75, 3), (FS / F_TOOTH, 4), (150.0, 4)])
def test_alias_lines_match_point_sampled_force(steps_per_tooth, order):
    ft = FS / steps_per_tooth
    n = np.arange(60300)
    f, a = S.amplitude_spectrum(_tooth_force(n, steps_per_tooth), FS, fmax=500.0)
    df = f[1] - f[0]
    lines = S.peaks(f, a, n=None, prominence=1e-3 * a.max())
    alias = S.alias_lines(ft, 1.0 / FS, fmax=500.0, order=order)
    harm = S.harmonics(ft, 8)
    unexplained = [
        p
        for p in lines
        if np.min(np.abs(harm - p.frequency)) > 0.5 * df
        and (alias.size == 0 or np.min(np.abs(alias - p.frequency)) > 0.5 * df)
    ]
    assert unexplained == []
    if float(steps_per_tooth).is_integer():
        assert alias.size == 0
        assert all(np.min(np.abs(harm - p.frequency)) < 0.5 * df for p in lines)
    else:
        frac = steps_per_tooth % 1.0
        f_first = ft * (1.0 - frac)  # docs/model.md §5.4: f_t (1 - frac(steps per tooth))
        assert np.min(np.abs(alias - f_first)) < 1e-9
        assert S.peak_near(f, a, f_first, df, rel_prominence=1e-3) is not None
        assert S.peak_near(f, a, ft * frac, df, rel_prominence=1e-3) is not None


def test_alias_lines_values_and_origin():
    ft = FS / 150.75
    fr, m, j = S.alias_lines(ft, 1e-4, fmax=60.0, order=1, return_origin=True)
    np.testing.assert_allclose(fr, [0.25 * ft, 0.75 * ft])
    assert list(m) == [151, 150] and list(j) == [1, 1]
    np.testing.assert_allclose(np.abs(m * ft - j * FS), fr)
    fr2 = S.alias_lines(ft, 1e-4, fmax=60.0, order=2)
    np.testing.assert_allclose(fr2, [0.25 * ft, 0.5 * ft, 0.75 * ft])
    full = S.alias_lines(ft, 1e-4)
    assert full.max() <= FS / 2 and np.all(np.diff(full) > 0)


# --------------------------------------------------------------------------- convenience


def test_vibration_amplitude_segment_and_band(am_signal):
    t, x, _ = am_signal
    res = S.vibration_amplitude(x, FS, f_ref=F_CARRIER, segment=(0.5, 3.5), band=(500, 2000))
    assert res.f[-1] <= 500.0
    assert res.t[0] >= 0.5 and res.t[-1] <= 3.5
    assert res.t.shape == res.envelope.shape == res.signal.shape
    p = res.peak_near(F_TOOTH, 0.5)
    assert p is not None and p.amplitude == pytest.approx(M_TOOTH * A_CARRIER, rel=0.02)
    assert res.peaks(n=2, sort="frequency")[0].frequency == pytest.approx(F_RES, abs=0.05)


def test_bandpass():
    t = _t(1.0)
    x = np.cos(2 * np.pi * 1154.2 * t) + np.cos(2 * np.pi * 19.4 * t)
    y = S.bandpass(x, FS, (800.0, 1500.0))
    f, a = S.amplitude_spectrum(y[1000:-1000], FS)
    assert S.peaks(f, a, n=1)[0].amplitude == pytest.approx(1.0, rel=0.02)
    assert a[np.argmin(np.abs(f - 19.4))] < 1e-3
    assert S.bandpass(x, FS, (None, 100.0)).shape == x.shape
    assert S.bandpass(x, FS, (100.0, None)).shape == x.shape


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(x=np.ones((10, 2))), "1-D"),
        (dict(x=np.r_[np.ones(20), np.nan]), "finite"),
        (dict(x=np.ones(5)), "at least"),
        (dict(fs=0.0), "fs"),
        (dict(fs=-1.0), "fs"),
        (dict(fs=float("nan")), "fs"),
        (dict(method="wavelet"), "method"),
        (dict(f_ref=5000.0), "Nyquist"),
        (dict(f_ref=3000.0, periods=0.5), "at least 2 samples"),
        (dict(window=1), "window"),
        (dict(window=10, f_ref=100.0), "either"),
        (dict(window=10, interp="sine"), "needs f_ref"),
        (dict(interp="cubic"), "interp"),
        (dict(periods=0.0), "periods"),
        (dict(f_ref=1.0), "knot"),
    ],
)
def test_envelope_validation(kwargs, match):
    args = dict(x=np.cos(2 * np.pi * 500 * _t(0.1)), fs=FS)
    args.update(kwargs)
    x, fs = args.pop("x"), args.pop("fs")
    with pytest.raises(ValueError, match=match):
        S.envelope(x, fs, **args)


def test_spectrum_and_peak_validation():
    x = np.cos(2 * np.pi * 50 * _t(0.2))
    with pytest.raises(ValueError, match="nfft"):
        S.amplitude_spectrum(x, FS, nfft=10)
    with pytest.raises(ValueError, match="detrend"):
        S.amplitude_spectrum(x, FS, detrend="quadratic")
    with pytest.raises(ValueError, match="window"):
        S.amplitude_spectrum(x, FS, window=np.ones(3))
    with pytest.raises(ValueError, match="fmax"):
        S.amplitude_spectrum(x, FS, fmax=-1)
    f, a = S.amplitude_spectrum(x, FS)
    with pytest.raises(ValueError, match="uniformly"):
        S.peaks(f[::-1], a)
    with pytest.raises(ValueError, match="equal length"):
        S.peaks(f, a[:-1])
    with pytest.raises(ValueError, match="tolerance"):
        S.peak_near(f, a, 50.0)
    with pytest.raises(ValueError, match="refine"):
        S.peaks(f, a, refine="cubic")
    with pytest.raises(ValueError, match="sort"):
        S.peaks(f, a, sort="phase")
    with pytest.raises(ValueError, match="teeth"):
        S.tooth_passing_frequency(796, 0)
    with pytest.raises(ValueError, match="n_rpm"):
        S.tooth_passing_frequency(-796, 5)
    with pytest.raises(ValueError, match="k: must"):
        S.harmonics(66.3, 0)
    with pytest.raises(ValueError, match="dt"):
        S.alias_lines(66.3, 0.0)
    with pytest.raises(ValueError, match="Nyquist"):
        S.bandpass(x, FS, (100.0, 6000.0))
    with pytest.raises(ValueError, match="f_lo < f_hi"):
        S.bandpass(x, FS, (500.0, 100.0))
    with pytest.raises(ValueError, match="segment"):
        S.vibration_amplitude(np.cos(2 * np.pi * 500 * _t(0.2)), FS, f_ref=500, segment=(5, 6))


def test_constant_signal_has_no_peak_envelope():
    with pytest.raises(ValueError, match="local maxima"):
        S.envelope(np.ones(100), FS, f_ref=100.0)
    assert math.isfinite(S.envelope(np.ones(100), FS, method="hilbert")[0])


def test_hann_kernel_closed_form_is_the_window_dtft():
    """The O(1) Dirichlet form of the Hann kernel used by the peak refinement equals the DTFT
    of the window samples (the sum it replaces), main lobe and side lobes."""
    w = S._named_window("hann")
    n = np.arange(w.size, dtype=float)
    for nu in np.linspace(-3.0, 3.0, 241):
        direct = abs(np.dot(w, np.exp(-2j * np.pi * nu * n / w.size))) / w.sum()
        assert S._kernel_mag(w, n, nu) == pytest.approx(direct, abs=1e-12)
    assert S._kernel_mag(w, n, 0.0) == pytest.approx(1.0)
    assert S._kernel_mag(w, n, 2.0) == pytest.approx(0.0, abs=1e-12)  # Hann's first null


def test_named_windows_are_computed_once_per_length_and_read_only():
    """amplitude_spectrum's named window comes from a cache per (window, length): the same
    samples as scipy's periodic window, shared and read-only (a caller cannot change the next
    spectrum's window)."""
    import scipy.signal as sps

    from cascade_tune.signals import _window_array

    w = _window_array("hann", 1001)
    np.testing.assert_array_equal(w, sps.get_window("hann", 1001, fftbins=True))
    assert _window_array("hann", 1001) is w and not w.flags.writeable
    with pytest.raises(ValueError):
        w[0] = 1.0
    assert _window_array(("kaiser", 8.0), 1001) is not w
