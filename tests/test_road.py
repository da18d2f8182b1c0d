"""Road profiles against closed forms, numerical derivatives and ISO 8608's PSD."""
import copy
import pickle

import numpy as np
import pytest
from scipy import signal

from models.road import (ISO_CLASSES, KINDS, Road, RoadParams, iso8608_profile,
                         iso8608_psd, log_sweep_phase)


def test_bump_matches_formula():
    A, t0, T = 0.05, 0.5, 0.25
    road = Road(RoadParams(kind="bump", amplitude=A, t0=t0, duration=T))
    t = np.linspace(0.0, 1.5, 3001)
    inside = (t >= t0) & (t <= t0 + T)
    z_expect = np.where(inside, A / 2 * (1 - np.cos(2 * np.pi * (t - t0) / T)), 0.0)
    v_expect = np.where(inside, A * np.pi / T * np.sin(2 * np.pi * (t - t0) / T), 0.0)
    np.testing.assert_allclose(road.z(t), z_expect, atol=1e-15)
    np.testing.assert_allclose(road.v(t), v_expect, atol=1e-13)
    assert road.z(t0 + T / 2) == pytest.approx(A)


# Times that avoid the kinks of each kind, where a central difference is exact to O(h²).
_CASES = {
    "bump": dict(),
    "impulse": dict(width=0.02),
    "step": dict(ramp=0.05),
    "pulse": dict(ramp=0.03, duration=0.2),
    "sweep": dict(f_start=0.5, f_end=20.0, sweep_time=3.0, fade=0.2),
    "iso8608": dict(fade=0.3),
}


@pytest.mark.parametrize("kind", list(_CASES))
def test_rate_is_the_derivative_of_height(kind):
    road = Road(RoadParams(kind=kind, **_CASES[kind]))
    t = np.linspace(0.0, 4.0, 1601) + 1.234e-4  # off the grid of edges
    h = 1e-6
    numeric = (road.z(t + h) - road.z(t - h)) / (2 * h)
    scale = max(np.max(np.abs(road.v(t))), 1e-12)
    np.testing.assert_allclose(road.v(t), numeric, atol=1e-5 * scale)
    assert np.max(np.abs(road.v(t))) > 0


def test_step_pulse_impulse_closed_forms():
    A = 0.04
    step = Road(RoadParams(kind="step", amplitude=A, t0=0.5, ramp=0.1))
    assert step.z(0.49) == 0.0 and step.z(0.55) == pytest.approx(A / 2) and step.z(0.6) == A
    ideal = Road(RoadParams(kind="step", amplitude=A, t0=0.5, ramp=0.0))
    assert ideal.z(0.5) == A and ideal.z(0.4999) == 0.0 and ideal.v(0.5) == 0.0
    # Raised-cosine edges are odd about their midpoints, so ∫ pulse dt = A × duration.
    t = np.linspace(0.0, 2.0, 200001)
    pulse = Road(RoadParams(kind="pulse", amplitude=A, t0=0.3, duration=0.4, ramp=0.05))
    assert np.trapezoid(pulse.z(t), t) == pytest.approx(A * 0.4, rel=1e-6)
    assert pulse.z(0.5) == A
    impulse = Road(RoadParams(kind="impulse", amplitude=A, t0=0.3, width=0.01))
    assert np.trapezoid(impulse.z(t), t) == pytest.approx(A * 0.01 / 2, rel=1e-4)
    assert np.max(impulse.z(t)) == pytest.approx(A, rel=1e-6)


def test_sweep_frequency_and_bounds():
    f1, f2, T = 0.1, 30.0, 20.0
    tau = np.linspace(0.0, T, 200001)
    phi, f = log_sweep_phase(tau, f1, f2, T)
    assert f[0] == pytest.approx(f1) and f[-1] == pytest.approx(f2)
    # Instantaneous frequency is the phase rate / 2π.
    np.testing.assert_allclose(np.gradient(phi, tau)[1:-1] / (2 * np.pi), f[1:-1], rtol=1e-4)
    road = Road(RoadParams(kind="sweep", amplitude=0.01, t0=1.0))
    t = np.linspace(0.0, 25.0, 250001)
    z = road.z(t)
    assert np.max(np.abs(z)) <= 0.01 + 1e-15
    assert np.max(np.abs(z)) > 0.0099
    assert np.all(z[(t < 1.0) | (t > 21.0)] == 0.0)
    assert road.v(1.0) == 0.0 and abs(road.v(21.0)) < 1e-12


def _octave_ratios(h, dx, iso_class):
    f, pxx = signal.welch(h, fs=1.0 / dx, nperseg=2**14)
    edges = 0.011 * 2.0 ** np.arange(9)  # 0.011 .. 2.816 cycles/m
    ratios = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        band = (f >= lo) & (f < hi)
        ratios.append(pxx[band].mean() / iso8608_psd(f[band], iso_class).mean())
    return np.array(ratios)


@pytest.mark.parametrize("iso_class", ["A", "C"])
def test_iso8608_welch_psd_and_variance(iso_class):
    profile = iso8608_profile(iso_class, seed=3)
    dx = 0.1
    x, h = profile.sample(10_000.0, dx)
    ratios = _octave_ratios(h, dx, iso_class)
    assert np.all(np.abs(ratios - 1) < 0.25), ratios
    # ∫ Gd dn over [n_min, n_max] with Gd = Gd0 (n/n0)^-2, ISO class centre Gd0.
    gd0 = {"A": 16e-6, "C": 256e-6}[iso_class]
    variance = gd0 * 0.1**2 * (1 / 0.011 - 1 / 2.83)
    # The waves' mean square (one-sided: a cosine of amplitude a has a²/2) is exact;
    # a 10 km sample of a random road scatters by a few per cent about it, because
    # the lowest octave holds half the variance in only ~200 independent samples.
    assert np.sum(profile.amplitude**2) / 2 == pytest.approx(variance, rel=1e-12)
    assert np.var(h) == pytest.approx(variance, rel=0.10)
    # The fast grid evaluation agrees with the direct sum.
    idx = np.arange(0, x.size, 997)
    np.testing.assert_allclose(h[idx], profile.height(x[idx]), atol=1e-12)


def test_iso8608_variance_over_seeds():
    variance = 256e-6 * 0.1**2 * (1 / 0.011 - 1 / 2.83)
    sample = [np.var(iso8608_profile("C", seed=s).sample(10_000.0, 0.1)[1]) for s in range(4)]
    assert np.mean(sample) == pytest.approx(variance, rel=0.05)


def test_iso8608_class_centres_and_slope():
    assert [ISO_CLASSES[c] / 1e-6 for c in "ABCDEFGH"] == [
        16, 64, 256, 1024, 4096, 16384, 65536, 262144]
    p = iso8608_profile("D", n_waves=300, seed=1)
    x = np.linspace(0, 50, 5001)
    np.testing.assert_allclose(p.slope(x)[1:-1], np.gradient(p.height(x), x)[1:-1], atol=2e-3)


def test_iso_road_in_time_starts_at_zero_and_follows_the_profile():
    p = RoadParams(kind="iso8608", iso_class="B", t0=0.5, fade=0.5, speed=20.0, seed=7)
    road = Road(p)
    profile = iso8608_profile("B", seed=7)
    assert road.z(0.2) == 0.0 and road.v(0.2) == 0.0 and road.z(0.5) == 0.0
    t = np.linspace(1.0, 5.0, 41)
    np.testing.assert_allclose(road.z(t), profile.height(20.0 * (t - 0.5)), atol=1e-15)
    np.testing.assert_allclose(road.v(t), 20.0 * profile.slope(20.0 * (t - 0.5)), atol=1e-13)
    clone = copy.deepcopy(road)
    assert clone.z(2.0) == road.z(2.0)


@pytest.mark.parametrize("speed, t0, fade, h", [(60 / 3.6, 0.5, 1.0, 1e-3),
                                                 (25.0, 0.0, 0.0, 1e-3),
                                                 (8.3, 0.1234, 0.3, 5e-4)])
def test_iso_road_on_a_step_grid_is_the_direct_sum(speed, t0, fade, h):
    # the waves rotated from a block's anchor (SineGrid) against the plain sum of
    # 2000 cosines at x = speed (t - t0), over 60 s of road (up to 1.5 km)
    p = RoadParams(kind="iso8608", iso_class="C", seed=11, speed=speed, t0=t0, fade=fade)
    road = Road(p)
    road.use_step(h)
    # ~1000 times, an odd stride: every offset within a block of 64 comes up
    j = np.arange(0, round(60.0 / h) + 1, int(0.061 / h) | 1)
    zv = np.array([road.zv(float(k * h)) for k in j])
    t = j * h
    profile = iso8608_profile("C", seed=11)
    x = speed * np.maximum(t - t0, 0.0)
    w = np.clip((t - t0) / fade, 0.0, 1.0) if fade else (t >= t0) * 1.0
    dw = np.where((w > 0) & (w < 1), 0.5 * np.pi / (fade or 1) * np.sin(np.pi * w), 0.0)
    w = 0.5 * (1 - np.cos(np.pi * w)) if fade else w
    height = profile.height(x)
    z_ref = w * height
    v_ref = dw * height + w * speed * profile.slope(x)
    assert np.max(np.abs(zv[:, 0] - z_ref)) <= 1e-9
    assert np.max(np.abs(zv[:, 1] - v_ref)) <= 1e-9
    assert np.max(np.abs(z_ref)) > 0.02     # a class C road, not a flat one
    # a time off the grid is the direct sum itself
    off = 12.3456789e-4 + 3.0
    assert road.zv(off) == Road(p).zv(off)


def test_iso_road_on_a_step_grid_is_a_function_of_t_alone():
    # whatever was asked before (forwards, backwards, a jump, a copy, a pickle),
    # the value at a time is the same bits
    p = RoadParams(kind="iso8608", iso_class="D", seed=5, t0=0.2, fade=0.5)
    times = [k * 1e-3 for k in range(0, 3000, 13)]
    first = Road(p)
    first.use_step(1e-3)
    forwards = [first.zv(t) for t in times]
    assert len(set(forwards)) == 1 + sum(t > 0.2 for t in times)   # 0 before t0
    again = Road(p)
    again.use_step(1e-3)
    assert [again.zv(t) for t in reversed(times)][::-1] == forwards
    for clone in (copy.deepcopy(first), pickle.loads(pickle.dumps(first))):
        assert [clone.zv(t) for t in times] == forwards
    rng = np.random.default_rng(0)
    order = rng.permutation(len(times))
    assert all(again.zv(times[i]) == forwards[i] for i in order)
    # the grid is the first step's: a second call changes nothing
    again.use_step(2e-3)
    assert again.step == 1e-3 and again.zv(times[5]) == forwards[5]


def test_none_is_flat_and_kinds_listed():
    assert set(KINDS) == {"none", "impulse", "step", "pulse", "bump", "sweep", "iso8608"}
    road = Road()
    assert road.z(1.0) == 0.0 and road.v(1.0) == 0.0


@pytest.mark.parametrize("params, field", [
    (RoadParams(kind="hill"), "kind"),
    (RoadParams(kind="iso8608", iso_class="Z"), "iso_class"),
    (RoadParams(kind="step", ramp=-1.0), "ramp"),
    (RoadParams(kind="bump", duration=0.0), "duration"),
    (RoadParams(kind="sweep", f_start=5.0, f_end=1.0), "f_end"),
])
def test_bad_parameters_name_the_field(params, field):
    with pytest.raises(ValueError, match=field):
        Road(params)


@pytest.mark.parametrize("kind, extra", [("bump", {}), ("impulse", dict(width=0.02)),
                                         ("step", dict(ramp=0.05)), ("step", dict(ramp=0.0)),
                                         ("pulse", dict(ramp=0.03, duration=0.2)),
                                         ("none", {})])
def test_scalar_time_path_equals_the_array_path(kind, extra):
    """The FMU calls zv at one float time (math path); it must agree with numpy's."""
    road = Road(RoadParams(kind=kind, **extra))
    t = np.concatenate([np.linspace(0.0, 1.2, 1201), [0.5, 0.52, 0.55, 0.7, 0.75]])
    z, v = road.zv(t)
    scalar = [road.zv(float(ti)) for ti in t]
    assert all(type(a) is float and type(b) is float for a, b in scalar)
    np.testing.assert_allclose([a for a, _ in scalar], z, rtol=1e-14, atol=1e-17)
    np.testing.assert_allclose([b for _, b in scalar], v, rtol=1e-14, atol=1e-15)
    assert road.z(0.6) == pytest.approx(float(road.z(np.array([0.6]))[0]), rel=1e-14)
