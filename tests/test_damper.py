"""The digressive, asymmetric damper (models/damper.py) against its characteristic
typed in from the docstring's four lines, the first-harmonic energy balance
(scipy.integrate.quad) and the properties a passive damper must have."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from models.damper import DamperParams, damper_force

#: Defaults per docs/physics.md: bs = 2·0.35·√(ks·Ms) of the quarter car, split 3:1.
BS = 2 * 0.35 * math.sqrt(42 * 9806.65 * 2305.0)


def test_defaults_average_the_linear_damping_and_split_it_three_to_one():
    p = DamperParams()
    assert (p.c_rebound + p.c_compression) / 2 == pytest.approx(BS, rel=2e-3)
    assert p.c_rebound == pytest.approx(3 * p.c_compression)
    assert p.c_rebound_blowoff == pytest.approx(0.35 * p.c_rebound)
    assert p.c_compression_blowoff == pytest.approx(0.35 * p.c_compression)
    assert p.v_knee_rebound == p.v_knee_compression == 0.2


@pytest.mark.parametrize("v, expected", [
    (0.0, 0.0),
    (0.1, 32.4e3 * 0.1),                          # rebound, below the knee
    (0.2, 32.4e3 * 0.2),                          # at the knee: 6480 N
    (0.5, 32.4e3 * 0.2 + 11.34e3 * 0.3),          # valve open: 9882 N
    (-0.1, -10.8e3 * 0.1),                        # compression, below the knee
    (-0.2, -10.8e3 * 0.2),
    (-0.5, -10.8e3 * 0.2 - 3.78e3 * 0.3),         # -3294 N
])
def test_force_on_each_branch(v, expected):
    assert damper_force(DamperParams(), v) == pytest.approx(expected, rel=1e-15, abs=1e-12)


def test_continuous_at_zero_and_at_the_knees_with_the_given_slopes():
    p = DamperParams(c_rebound=30e3, c_compression=9e3, v_knee_rebound=0.25,
                     v_knee_compression=0.15, c_rebound_blowoff=6e3,
                     c_compression_blowoff=2e3)
    eps = 1e-9
    for knee in (0.0, 0.25, -0.15):
        assert damper_force(p, knee + eps) - damper_force(p, knee - eps) == \
            pytest.approx(0.0, abs=1e-4)
    d = 1e-6    # central differences inside each of the four pieces
    for v, slope in ((0.1, 30e3), (0.6, 6e3), (-0.1, 9e3), (-0.6, 2e3)):
        assert (damper_force(p, v + d) - damper_force(p, v - d)) / (2 * d) == \
            pytest.approx(slope, rel=1e-6)


def test_with_one_slope_everywhere_it_is_the_linear_damper():
    p = DamperParams(BS, BS, 0.2, 0.2, BS, BS)
    for v in np.linspace(-1.0, 1.0, 41):
        assert damper_force(p, v) == pytest.approx(BS * v, rel=1e-14, abs=1e-9)


def test_energy_per_cycle_below_the_knees_is_that_of_the_mean_slope():
    """For v = V sin(ωt) below both knees the work per cycle is ∫ f(v) v dt
    = (c_r + c_c)/2 · π V²/ω, that of a linear damper of the mean slope: why the
    defaults average bs (the first harmonic of the damping is unchanged)."""
    p, V, w = DamperParams(), 0.15, 2 * np.pi * 1.9     # the body mode, 1.9 Hz
    work, _ = quad(lambda t: damper_force(p, V * np.sin(w * t)) * V * np.sin(w * t),
                   0.0, 2 * np.pi / w, points=[np.pi / w], epsabs=1e-10)
    assert work == pytest.approx((p.c_rebound + p.c_compression) / 2 * np.pi * V**2 / w,
                                 rel=1e-9)
    # above the knees the valves cut it: less work than the low-speed slopes would do
    V = 0.6
    work, _ = quad(lambda t: damper_force(p, V * np.sin(w * t)) * V * np.sin(w * t),
                   0.0, 2 * np.pi / w, limit=200)
    assert work < (p.c_rebound + p.c_compression) / 2 * np.pi * V**2 / w


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(c=st.lists(st.floats(0.0, 1e5), min_size=4, max_size=4),
       knees=st.lists(st.floats(1e-3, 2.0), min_size=2, max_size=2),
       v=st.lists(st.floats(-5.0, 5.0), min_size=2, max_size=2))
def test_passive_and_non_decreasing_for_any_parameters(c, knees, v):
    p = DamperParams(c[0], c[1], knees[0], knees[1], c[2], c[3])
    lo, hi = sorted(v)
    assert damper_force(p, lo) * lo >= 0.0            # it only dissipates
    assert damper_force(p, hi) >= damper_force(p, lo)


@pytest.mark.parametrize("field, value", [("c_rebound", -1.0), ("v_knee_rebound", 0.0),
                                          ("c_compression_blowoff", math.nan)])
def test_bad_parameters_raise_one_line(field, value):
    with pytest.raises(ValueError, match=rf"DamperParams\.{field}"):
        DamperParams(**{field: value})
