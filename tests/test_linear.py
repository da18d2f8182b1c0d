"""Exact ZOH stepping: against scipy's cont2discrete, a closed form and solve_ivp."""
import copy

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

from models import half_car as hc
from models import quarter_car as qc
from models.linear import LinearUnit, zoh


def _systems():
    A, B, C, D = qc.split_state_space(qc.QuarterCarParams())
    yield A, B, C, D
    yield hc.unit_state_space(hc.HalfCarParams())


@pytest.mark.parametrize("h", [1e-4, 1e-3, 1e-2])
@pytest.mark.parametrize("k", [0, 1])
def test_zoh_matches_cont2discrete(h, k):
    A, B, C, D = list(_systems())[k]
    Ad, Bd = zoh(A, B, h)
    Ad_ref, Bd_ref, *_ = cont2discrete((A, B, C, D), h, method="zoh")
    np.testing.assert_allclose(Ad, Ad_ref, rtol=0, atol=1e-12 * np.abs(Ad_ref).max())
    np.testing.assert_allclose(Bd, Bd_ref, rtol=0, atol=1e-12 * np.abs(Bd_ref).max())


def test_zoh_double_integrator_closed_form():
    """Singular A: Ad = [[1, h], [0, 1]], Bd = [h²/2, h]."""
    h = 0.3
    Ad, Bd = zoh([[0, 1], [0, 0]], [[0], [1]], h)
    np.testing.assert_allclose(Ad, [[1, h], [0, 1]], atol=1e-15)
    np.testing.assert_allclose(Bd, [[h * h / 2], [h]], atol=1e-15)


def test_zoh_rejects_bad_step():
    with pytest.raises(ValueError, match="step h"):
        zoh(np.eye(2), np.ones((2, 1)), 0.0)


def _inputs(t):
    """A piecewise-constant tyre and actuator force, changing every 10 ms."""
    k = np.floor(t / 0.01)
    return np.array([800.0 * np.sin(0.7 * k), 300.0 * np.cos(1.3 * k)])


def test_linear_unit_matches_solve_ivp():
    A, B, C, D = qc.split_state_space(qc.QuarterCarParams())
    x0 = [0.01, 0.0, -0.005, 0.1]
    unit = LinearUnit(A, B, C, D, x0=x0)
    h, n = 1e-3, 300
    xs = [unit.x.copy()]
    for i in range(n):
        unit.step(_inputs(i * h + h / 2), h)
        xs.append(unit.x.copy())
    xs = np.array(xs)
    # reference: integrate each 10 ms segment with its input held
    x, ref = np.array(x0, float), [np.array(x0, float)]
    for seg in range(n // 10):
        u = _inputs(seg * 0.01 + 0.005)
        sol = solve_ivp(lambda t, x: A @ x + B @ u, (0, 0.01), x, method="DOP853",
                        rtol=1e-10, atol=1e-14, t_eval=np.linspace(0, 0.01, 11))
        ref.extend(sol.y.T[1:])
        x = sol.y[:, -1]
    ref = np.array(ref)
    scale = np.abs(ref).max(axis=0)
    assert np.max(np.abs(xs - ref) / scale) < 1e-8
    # the outputs follow C x + D u, a_s being v̇s
    u = _inputs(0.3)
    y = unit.output(u)
    assert y[2] == pytest.approx((A @ unit.x + B @ u)[1], rel=1e-12)


def test_state_is_deep_copyable():
    A, B, C, D = hc.unit_state_space(hc.HalfCarParams())
    unit = LinearUnit(A, B, C, D)
    u = np.array([1.0, 500.0, -200.0])
    for _ in range(5):
        unit.step(u, 1e-3)
    saved = copy.deepcopy(unit)
    first = [unit.step(u, 1e-3).copy() for _ in range(5)]
    unit = saved  # restore and replay
    again = [unit.step(u, 1e-3).copy() for _ in range(5)]
    np.testing.assert_array_equal(first, again)
    assert np.abs(first[-1]).max() > 0


def test_float_path_equals_matrix_products():
    """step_values/output_values (plain floats) against numpy's Ad x + Bd u, C x + D u."""
    rng = np.random.default_rng(3)
    A, B = rng.normal(size=(4, 4)), rng.normal(size=(4, 2))
    C, D = rng.normal(size=(8, 4)), np.zeros((8, 2))
    C[0, 1:] = 0.0
    D[2] = rng.normal(size=2)
    unit = LinearUnit(A, B, C, D, x0=rng.normal(size=4))
    Ad, Bd = zoh(A, B, 1e-3)
    x = unit.x
    for _ in range(20):
        u = rng.normal(size=2)
        np.testing.assert_allclose(unit.output_values(list(u)), C @ x + D @ u,
                                   rtol=1e-13, atol=1e-13)
        unit.step_values(list(u), 1e-3)
        x = Ad @ x + Bd @ u
        np.testing.assert_allclose(unit.x, x, rtol=1e-13, atol=1e-13)
