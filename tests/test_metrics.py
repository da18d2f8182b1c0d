"""Metrics against ISO 2631-1's published gains and closed forms for sines."""
import numpy as np
import pytest
from scipy import signal

from models import metrics


# ISO 2631-1:1997 Table 3 (Wk), gains read from the standard, not from our filter.
@pytest.mark.parametrize("f, gain", [(0.5, 0.418), (1.0, 0.482), (6.3, 1.054), (80.0, 0.132)])
def test_wk_analog_gain_matches_iso_table(f, gain):
    assert metrics.wk_gain(f) == pytest.approx(gain, rel=0.02)


def test_wk_digital_follows_analog_below_50_hz():
    fs = 1000.0
    f = np.geomspace(0.2, 50.0, 60)
    _, h = signal.sosfreqz(metrics.wk_weighting(fs), worN=f, fs=fs)
    np.testing.assert_allclose(np.abs(h), metrics.wk_gain(f), rtol=0.03)


def test_wk_digital_is_stable():
    p = signal.sos2zpk(metrics.wk_weighting(200.0))[1]
    assert np.all(np.abs(p) < 1.0)


def _sine(f, amp, duration, fs):
    t = np.arange(int(round(duration * fs))) / fs
    return amp * np.sin(2 * np.pi * f * t)


def test_weighted_rms_of_sine_is_gain_times_rms():
    fs, f, amp = 1000.0, 6.3, 2.0
    a = _sine(f, amp, 40.0, fs)
    assert metrics.weighted_rms(a, fs) == pytest.approx(1.054 * amp / np.sqrt(2), rel=0.02)


def test_vdv_of_sine_closed_form():
    # ∫ (A sin ωt)^4 dt over whole periods = 3/8 A^4 T.
    fs, f, amp, T = 2000.0, 4.0, 1.5, 10.0
    a = _sine(f, amp, T, fs)
    assert metrics.vdv(a, fs, weighted=False) == pytest.approx(amp * (3 * T / 8) ** 0.25, rel=1e-6)
    g = metrics.wk_gain(f)
    assert metrics.vdv(a, fs) == pytest.approx(g * amp * (3 * T / 8) ** 0.25, rel=0.02)


def test_crest_factor_of_sine_is_sqrt2():
    a = _sine(5.0, 3.0, 4.0, 1000.0)
    assert metrics.crest_factor(a) == pytest.approx(np.sqrt(2), rel=1e-4)
    # The weighted sine is still a sine once the filter has settled.
    assert metrics.crest_factor(a, fs=1000.0) == pytest.approx(
        np.sqrt(2), rel=0.05)


def test_rms_based_metrics_of_a_sine():
    x = _sine(2.0, 0.03, 5.0, 1000.0)
    r = 0.03 / np.sqrt(2)
    assert metrics.rms(x) == pytest.approx(r, rel=1e-6)
    assert metrics.working_space(x) == pytest.approx((r, 0.03), rel=1e-6)
    assert metrics.roll_stats(-x) == pytest.approx((0.03, r), rel=1e-6)
    assert metrics.dynamic_tyre_load(1000 * x, 30.0) == pytest.approx(1000 * r / 30.0, rel=1e-6)
    assert metrics.tracking_error(x + 7.0, np.full_like(x, 7.0)) == pytest.approx(r, rel=1e-6)


def test_time_saturated_of_clipped_sine():
    # 2 sin(2πt) clipped to ±1 sits at a limit where |sin| ≥ 1/2: 2/3 of each period.
    dt = 1e-5
    t = np.arange(0, 3.0, dt)
    x = np.clip(2 * np.sin(2 * np.pi * t), -1.0, 1.0)
    assert metrics.time_saturated(x, -1.0, 1.0, dt) == pytest.approx(2.0, abs=1e-3)
    assert metrics.time_saturated(x, -5.0, 5.0, dt) == 0.0
    # With tol = 0.5 any sample with |x| ≥ 0.5 now counts: |sin| ≥ 1/4.
    expect = 3.0 * (1 - 2 * np.arcsin(0.25) / np.pi)
    assert metrics.time_saturated(x, -1.0, 1.0, dt, tol=0.5) == pytest.approx(expect, abs=1e-3)


@pytest.mark.parametrize("tau", [0.0123, -0.004, 0.0])
def test_lag_of_delayed_signal(tau):
    dt = 1e-3
    t = np.arange(0, 4.0, dt)

    def demand(s):
        return 5e5 + 2e4 * np.sin(2 * np.pi * 1.3 * s) + 1e4 * np.sin(2 * np.pi * 3.7 * s + 1)

    assert metrics.lag(demand(t), demand(t - tau), dt) == pytest.approx(tau, abs=0.2 * dt)
    assert metrics.lag(demand(t), demand(t - tau), dt, max_lag=0.05) == pytest.approx(
        tau, abs=0.2 * dt)


def test_user_errors_are_one_line():
    with pytest.raises(ValueError, match="F_static"):
        metrics.dynamic_tyre_load([1.0], 0.0)
    with pytest.raises(ValueError, match="'defl' is empty"):
        metrics.working_space([])
    with pytest.raises(ValueError, match="samples"):
        metrics.tracking_error([1.0, 2.0], [1.0])
