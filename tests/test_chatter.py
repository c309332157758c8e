"""Chatter detection (issue 20, item 6) on signals whose answer is known by construction:
the forced response on k f_t alone, plus a free motion that decays, grows or has saturated."""

import math

import numpy as np
import pytest

from cascade_tune.chatter import GROWTH_FACTOR_THRESHOLD, RATIO_THRESHOLD, chatter_analysis

FS, F_T = 1e4, 796 / 60 * 5  # the paper's sampling and tooth passing frequency


def _forced(t, amp=4e-6):
    """A T-periodic response: lines at k f_t with a static part and a following-error drift."""
    u = 5e-6 + 1e-4 * t
    for k, a in ((1, 1.0), (2, 0.5), (3, 0.3), (7, 0.1), (14, 0.05)):
        u = u + amp * a * np.cos(2 * math.pi * k * F_T * t + 0.3 * k)
    return u


T = np.arange(0, 0.3, 1 / FS)
F_C = 903.7  # between harmonics 13 and 14 of f_t, not a multiple of f_t / 4 either


def test_forced_response_alone_is_not_chatter():
    u = np.column_stack([_forced(T), 0.5 * _forced(T)])
    c = chatter_analysis(T, u, F_T)
    assert not c.detected and c.frequency_hz is None
    assert c.ratio < 1e-6  # the harmonic fit takes the forced lines exactly


@pytest.mark.parametrize(("sigma", "amp", "detected"), [
    (-30.0, 8e-6, False),  # a decaying transient, large at first
    (0.0, 1e-6, False),  # a small steady line off k f_t (ratio < threshold, no growth)
    (0.0, 3e-6, False),  # a steady line off k f_t below the forced vibration (0.56 of it)
    (0.0, 10e-6, True),  # saturated chatter: dominates the forced vibration (1.8 x)
    (15.0, 0.05e-6, True),  # chatter building up: grows e^(15 * 0.22) = 27x, still small
])
def test_free_motion_off_the_harmonics(sigma, amp, detected):
    free = amp * np.exp(sigma * T) * np.sin(2 * math.pi * F_C * T)
    u = np.column_stack([_forced(T) + free, _forced(T) - 0.7 * free])
    c = chatter_analysis(T, u, F_T)
    assert c.detected is detected, (c.ratio, c.growth_factor)
    assert c.growth_per_s == pytest.approx(sigma, abs=2.0)
    assert c.peak_hz == pytest.approx(F_C, abs=1.0)
    assert (c.frequency_hz is not None) is detected
    assert (c.ratio >= RATIO_THRESHOLD or c.growth_factor >= GROWTH_FACTOR_THRESHOLD) is detected


def test_chatter_near_a_harmonic_is_still_resolved():
    """A free motion f_t / 4 from a harmonic (the resolution of a 4-period window)."""
    fc = 14 * F_T - F_T / 4
    u = _forced(T) + 10e-6 * np.sin(2 * math.pi * fc * T)
    c = chatter_analysis(T, u, F_T)
    assert c.detected and c.frequency_hz == pytest.approx(fc, abs=1.0)


@pytest.mark.parametrize(("f_t", "n"), [(F_T, 1210), (F_T, 55000), (5000 / 3.0 - 1e-3, 400)])
def test_harmonic_split_equals_svd_least_squares(f_t, n):
    """The normal-equation split is the textbook least squares (SVD, np.linalg.lstsq) on the
    same columns, also with a harmonic next to Nyquist (f_t = fs/6 - 1 mHz: k = 3 at Nyquist's
    edge, its sine column nearly zero)."""
    from cascade_tune.chatter import _harmonic_split

    rng = np.random.default_rng(1)
    t = 2.0 + np.arange(n) / FS
    u = np.column_stack([_forced(t), 1e-6 * rng.standard_normal(n)])
    k_max = int(math.floor(0.5 * FS / f_t - 1e-9))
    cols = [np.ones(n), (t - t.mean()) / np.ptp(t)]
    for k in range(1, k_max + 1):
        cols += [np.cos(2 * math.pi * k * f_t * t), np.sin(2 * math.pi * k * f_t * t)]
    M = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(M, u, rcond=None)
    res_ref = u - M @ coef
    sync, res = _harmonic_split(t, u, f_t, FS)
    assert np.max(np.abs(res - res_ref)) < 1e-9 * np.max(np.abs(u))
    assert np.max(np.abs(sync + res + M[:, :2] @ coef[:2] - u)) < 1e-9 * np.max(np.abs(u))


def test_cutting_span_trims_to_the_samples_with_a_chip():
    """Outside the cut nothing regenerates: the analysis starts at the first chip of the
    interval and ends at its last (an interval without a chip is empty)."""
    from cascade_tune.chatter import cutting_span

    h = np.zeros((100, 3))
    h[20:70:5, 1] = 1e-5
    assert cutting_span({"h": h}, slice(10, 90)) == slice(20, 66)
    assert cutting_span({"h": h}, slice(80, 100)) == slice(80, 80)
    assert cutting_span({}, slice(3, 9)) == slice(3, 9)  # no chip signal: as given


def test_simulate_summarises_the_experiments_first_section(capsys):
    """An experiment whose sections are not named A (two_pass: P1, P2) is summarised over
    its first section by default."""
    import json

    from cascade_tune.cli import main

    assert main(["simulate", "two_pass", "--duration", "0.2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["section"] == "P1"
