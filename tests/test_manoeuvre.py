"""Double lane change against the cycloid path's closed form and its kinematics."""
import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from models.manoeuvre import Manoeuvre, ManoeuvreParams, double_lane_change

V = 50.0 / 3.6
Y = 3.5
T0 = 0.5
# Section starts along the course, m: transition 1 at 15, lane 2 at 45, transition 2 at 70.
S1, L1, S2, L2, END = 15.0, 30.0, 70.0, 25.0, 110.0


def _path_left(xi):
    """ISO 3888-1 path written independently: lateral position to the left, m."""
    def cyc(u, length):
        u = np.clip(u, 0.0, length)
        return Y * (u / length - np.sin(2 * np.pi * u / length) / (2 * np.pi))
    return cyc(xi - S1, L1) - cyc(xi - S2, L2)


def test_peaks_and_their_times_equal_the_closed_form():
    dlc = Manoeuvre(ManoeuvreParams(kind="dlc"))
    for start, length, sign in ((S1, L1, -1.0), (S2, L2, +1.0)):
        peak = 0.1 * V**2 * 2 * np.pi * Y / length**2
        t_quarter = T0 + (start + length / 4) / V
        t_three = T0 + (start + 3 * length / 4) / V
        assert dlc.a_y(t_quarter) == pytest.approx(sign * peak, rel=1e-12)
        assert dlc.a_y(t_three) == pytest.approx(-sign * peak, rel=1e-12)
        # ...and they are the extremes of that transition.
        t = np.linspace(T0 + start / V, T0 + (start + length) / V, 20001)
        assert np.max(np.abs(dlc.a_y(t))) == pytest.approx(peak, rel=1e-6)


def test_car_level_peaks_of_physics_md():
    # docs/physics.md §6: ≈ 4.7 m/s² on the 30 m and ≈ 6.8 m/s² on the 25 m transition.
    t = np.linspace(0, 10, 100001)
    a = double_lane_change(t, scale=1.0)
    first = t < T0 + S2 / V
    assert np.max(np.abs(a[first])) == pytest.approx(4.7, abs=0.05)
    assert np.max(np.abs(a[~first])) == pytest.approx(6.8, abs=0.05)


def test_ay_is_second_derivative_of_path_to_the_right():
    dt = 1e-4
    t = np.arange(0.0, 10.0, dt)
    y_right = -_path_left(V * (t - T0))
    ay_numeric = np.gradient(np.gradient(y_right, dt), dt)
    ay = Manoeuvre(ManoeuvreParams(kind="dlc", scale=1.0)).a_y(t)
    np.testing.assert_allclose(ay[2:-2], ay_numeric[2:-2], atol=2e-3)


def test_starts_and_ends_at_rest_and_is_continuous():
    dlc = Manoeuvre(ManoeuvreParams(kind="dlc"))
    assert dlc.end_time == pytest.approx(T0 + END / V)
    eps = 1e-9
    for xi in (0.0, S1, S1 + L1, S2, S2 + L2, END):
        tb = T0 + xi / V
        assert abs(dlc.a_y(tb - eps)) < 1e-6 and abs(dlc.a_y(tb + eps)) < 1e-6
    dt = 1e-4
    t = np.arange(0.0, dlc.end_time + 1.0, dt)
    a = dlc.a_y(t)
    assert a[0] == 0.0 and a[-1] == 0.0
    slope_max = 0.1 * V**3 * (2 * np.pi) ** 2 * Y / L2**3
    assert np.max(np.abs(np.diff(a))) <= slope_max * dt * 1.001
    # Kinematics: back to the original lane at rest, 0.1·Y to the left in between.
    vy = cumulative_trapezoid(a, t, initial=0.0)
    y = cumulative_trapezoid(vy, t, initial=0.0)
    assert abs(vy[-1]) < 1e-6 and abs(y[-1]) < 1e-5
    mid = np.argmin(np.abs(t - (T0 + (S1 + L1 + 10.0) / V)))
    assert y[mid] == pytest.approx(-0.1 * Y, rel=1e-4)


def test_step_pulse_none():
    step = Manoeuvre(ManoeuvreParams(kind="step", t0=1.0, amplitude=2.0))
    assert step.a_y(0.999) == 0.0 and step.a_y(1.0) == 2.0 and step.a_y(50.0) == 2.0
    pulse = Manoeuvre(ManoeuvreParams(kind="pulse", t0=1.0, amplitude=-1.5, duration=0.5))
    np.testing.assert_array_equal(pulse.a_y([0.9, 1.0, 1.49, 1.5]), [0.0, -1.5, -1.5, 0.0])
    assert Manoeuvre().a_y(3.0) == 0.0


@pytest.mark.parametrize("params, field", [
    (ManoeuvreParams(kind="slalom"), "kind"),
    (ManoeuvreParams(kind="dlc", speed=0.0), "speed"),
    (ManoeuvreParams(kind="pulse", duration=-1.0), "duration"),
])
def test_bad_parameters_name_the_field(params, field):
    with pytest.raises(ValueError, match=field):
        Manoeuvre(params)
