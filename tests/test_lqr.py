"""LQR with cross term (eqs 9-11): Riccati residual, python-control, closed forms, Figs 3-4."""
import control
import numpy as np
import pytest
import scipy.linalg

from models import half_car as hc
from models import quarter_car as qc
from models.lqr import LqrError, lqr, riccati_residual


def _problems():
    A, B, _ = qc.paper_state_space(qc.QuarterCarParams())
    yield ("quarter", A, B, *qc.lqr_weights(qc.QuarterCarParams()))
    A, B, _ = hc.state_space(hc.HalfCarParams())
    yield ("half", A, B, *hc.lqr_weights(hc.HalfCarParams()))


@pytest.mark.parametrize("name, A, B, Q, N, R", list(_problems()), ids=lambda v: str(v)[:8])
def test_lqr_against_python_control_and_residual(name, A, B, Q, N, R):
    res = lqr(A, B, Q, R, N)
    assert riccati_residual(A, B, Q, R, N, res.P) < 1e-8
    K_ref, _, _ = control.lqr(A, B, Q, R, N)
    np.testing.assert_allclose(res.K, K_ref, rtol=1e-6, atol=1e-6 * np.abs(K_ref).max())
    assert np.all(res.poles.real < 0)
    np.testing.assert_allclose(np.sort_complex(res.poles),
                               np.sort_complex(np.linalg.eigvals(A - B @ res.K)), rtol=1e-9)
    assert np.all(np.linalg.eigvalsh(res.P) > 0)


def test_cross_term_equals_transformed_form():
    """docs/physics.md §1: with Ā = A − B R⁻¹Nᵀ, Q̄ = Q − N R⁻¹Nᵀ the plain CARE gives the same P."""
    p = qc.QuarterCarParams()
    A, B, _ = qc.paper_state_space(p)
    Q, N, R = qc.lqr_weights(p)
    Rinv = np.linalg.inv(R)
    P_bar = scipy.linalg.solve_continuous_are(A - B @ Rinv @ N.T, B, Q - N @ Rinv @ N.T, R)
    res = lqr(A, B, Q, R, N)
    np.testing.assert_allclose(res.P, P_bar, rtol=1e-6)
    np.testing.assert_allclose(res.K, Rinv @ (B.T @ P_bar + N.T), rtol=1e-6)


def test_scalar_closed_form_with_cross_term():
    """ẋ = a x + b u: 2aP − (bP + n)²/r + q = 0, positive root; K = (bP + n)/r."""
    a, b, q, r, n = 0.7, 2.0, 3.0, 0.5, 0.4
    # quadratic in P: (b²/r) P² + (2bn/r − 2a) P + (n²/r − q) = 0
    c2, c1, c0 = b * b / r, 2 * b * n / r - 2 * a, n * n / r - q
    P = (-c1 + np.sqrt(c1 * c1 - 4 * c2 * c0)) / (2 * c2)
    res = lqr([[a]], [[b]], [[q]], [[r]], [[n]])
    assert res.P[0, 0] == pytest.approx(P, rel=1e-12)
    assert res.K[0, 0] == pytest.approx((b * P + n) / r, rel=1e-12)


def test_double_integrator_closed_form():
    res = lqr([[0, 1], [0, 0]], [[0], [1]], np.eye(2), [[1.0]])
    np.testing.assert_allclose(res.K, [[1.0, np.sqrt(3.0)]], rtol=1e-12)


def _acc_and_tyre(A, B, L, C1, D1, K, f):
    """|z̈s/zr| and |(zu−zr)/zr| at f Hz, road displacement zr in, żr = jω zr."""
    s = 2j * np.pi * f
    x = np.linalg.solve(s * np.eye(4) - (A - B @ K), L[:, 0] * s)
    return abs(((C1 - D1 @ K) @ x)[0]), abs(x[2])


def test_quarter_car_lqr_trades_comfort_for_tyre_load():
    """Figs 3-4: less body acceleration at the body mode, no less tyre deflection at hop."""
    p = qc.QuarterCarParams()
    A, B, L = qc.paper_state_space(p)
    C1, D1 = qc.sprung_acceleration_output(p)
    Q, N, R = qc.lqr_weights(p)
    K = lqr(A, B, Q, R, N).K
    passive = np.zeros_like(K)
    f_body = np.linspace(1.0, 3.0, 81)
    acc_p = [_acc_and_tyre(A, B, L, C1, D1, passive, f)[0] for f in f_body]
    f_peak = f_body[int(np.argmax(acc_p))]
    assert 1.6 < f_peak < 2.2
    acc_a = _acc_and_tyre(A, B, L, C1, D1, K, f_peak)[0]
    assert acc_a < 0.5 * max(acc_p)
    for f in (10.0, 10.5, 11.0):
        assert (_acc_and_tyre(A, B, L, C1, D1, K, f)[1]
                >= _acc_and_tyre(A, B, L, C1, D1, passive, f)[1])


def test_unstabilizable_pair_raises():
    A = np.diag([1.0, -1.0])          # unstable mode 1 is not reached by B
    B = np.array([[0.0], [1.0]])
    with pytest.raises(LqrError, match="not stabilizable") as exc:
        lqr(A, B, np.eye(2), [[1.0]])
    assert isinstance(exc.value, ValueError) and "\n" not in str(exc.value)
    # a marginal (integrator) uncontrolled mode is just as bad
    with pytest.raises(LqrError):
        lqr(np.diag([0.0, -1.0]), B, np.eye(2), [[1.0]])


def test_uncontrollable_but_stable_mode_is_fine():
    res = lqr(np.diag([-2.0, 1.0]), [[0.0], [1.0]], np.eye(2), [[1.0]])
    assert np.all(res.poles.real < 0)
    assert res.K[0, 1] == pytest.approx(1 + np.sqrt(2))  # scalar CARE of the reached mode


def test_undetectable_marginal_mode_is_not_stabilized():
    """Q = 0 on an integrator: the optimum is u = 0, which leaves the pole at 0."""
    with pytest.raises(LqrError):
        lqr([[0.0]], [[1.0]], [[0.0]], [[1.0]])


def test_shape_errors_are_lqr_errors():
    with pytest.raises(LqrError, match="Q has shape"):
        lqr(np.eye(2), np.ones((2, 1)), np.eye(3), [[1.0]])
