"""Half-car roll (eqs 5-8): modes and static gradient of docs/physics.md §3, hand formulas, signs."""
import numpy as np
import pytest

from models import half_car as hc
from tests import reference


def _modes(A):
    ev = np.linalg.eigvals(A)
    ev = ev[ev.imag > 0]
    ev = ev[np.argsort(np.abs(ev))]
    return np.abs(ev) / (2 * np.pi), -ev.real / np.abs(ev)


def test_roll_modes_are_those_of_eqs_5_6_and_match_physics_md():
    A, _, _ = hc.state_space(hc.HalfCarParams())
    ev, ev_hand = (np.sort_complex(np.linalg.eigvals(M)) for M in (A, reference.half_car()[0]))
    np.testing.assert_allclose(ev, ev_hand, rtol=1e-10)
    fn, zeta = _modes(A)
    assert fn.size == 2
    assert fn[0] == pytest.approx(0.27, abs=0.01)    # body roll
    assert zeta[0] == pytest.approx(0.10, abs=0.01)
    assert fn[1] == pytest.approx(6.7, abs=0.1)      # axle roll


def _hand_static(p):
    """Static roll per unit ay from the two moment balances (eqs 5-6 with α̈ = 0), Cramer."""
    ks = (p.ksl + p.ksr) * p.s ** 2 / 4
    kt = (p.ktl + p.ktr) * p.t ** 2 / 4
    gu, gs = p.Mu * p.g * p.h1, p.Ms * p.g * p.h2
    # [[kt + ks - gu, -ks], [-ks, ks - gs]] [α1, α2] = [Mu h1, Ms h2] ay
    a, b, c, d = kt + ks - gu, -ks, -ks, ks - gs
    r1, r2 = p.Mu * p.h1, p.Ms * p.h2
    det = a * d - b * c
    return (r1 * d - b * r2) / det, (a * r2 - c * r1) / det


def test_static_roll_gradient():
    p = hc.HalfCarParams()
    A, _, E = hc.state_space(p)
    x = np.linalg.solve(A, -E[:, 0])  # A x + E ay = 0 with ay = 1 m/s²
    assert x[2] == pytest.approx(0.137, abs=0.002)   # docs/physics.md: ≈ 0.137 rad per m/s²
    assert np.degrees(x[2]) * 9.81 == pytest.approx(77, abs=2)  # ≈ 77°/g
    a1, a2 = _hand_static(p)
    assert x[0] == pytest.approx(a1, rel=1e-10)
    assert x[2] == pytest.approx(a2, rel=1e-10)
    assert x[1] == x[3] == 0.0


def test_asymmetric_springs_enter_as_sum():
    """ksl ≠ ksr: A[3, 2] = (−(ksl+ksr)s²/4 + Ms g h2)/(Is + Ms h2²), by hand numbers."""
    p = hc.HalfCarParams(ksl=300e3, ksr=500e3, bsl=10e3, bsr=30e3)
    A, B, E = hc.state_space(p)
    Is_ = 6500 + 4610 * 1.6 ** 2
    Iu_ = 900 + 650 * 0.8 ** 2
    assert A[3, 2] == pytest.approx((-(800e3) * 0.807 ** 2 / 4 + 4610 * 9.81 * 1.6) / Is_)
    assert A[3, 3] == pytest.approx(-(40e3) * 0.807 ** 2 / 4 / Is_)
    assert A[1, 0] == pytest.approx((-2 * 112 * 9806.65 * 2.014 ** 2 / 4
                                     - 800e3 * 0.807 ** 2 / 4 + 650 * 9.81 * 0.8) / Iu_)
    # a stiffer total roll rate lowers the static gradient, as the hand solve says
    x = np.linalg.solve(A, -E[:, 0])
    assert x[2] == pytest.approx(_hand_static(p)[1], rel=1e-10)
    assert x[2] != pytest.approx(_hand_static(hc.HalfCarParams())[1], rel=1e-3)


def test_force_inputs_moment_arms():
    """Body gets +(Fr − Fl) s/2, axle the opposite (Newton's third law)."""
    p = hc.HalfCarParams()
    _, B, _ = hc.state_space(p)
    Is_, Iu_ = p.Is + p.Ms * p.h2 ** 2, p.Iu + p.Mu * p.h1 ** 2
    Fr, Fl = 3000.0, 1000.0
    acc = B @ [Fr, Fl]
    assert acc[3] * Is_ == pytest.approx((Fr - Fl) * p.s / 2)
    assert acc[1] * Iu_ == pytest.approx(-(Fr - Fl) * p.s / 2)


def test_unit_outputs_and_deflection_signs():
    p = hc.HalfCarParams()
    A, Bu, C, D = hc.unit_state_space(p)
    A0, B0, E0 = hc.state_space(p)
    np.testing.assert_array_equal(A, A0)
    np.testing.assert_array_equal(Bu, np.hstack([E0, B0]))
    assert not D.any()
    # body rolled right-side-up by α2 over a level axle: the right spring stretches
    a1, w1, a2, w2 = 0.01, -0.2, 0.03, 0.5
    y = dict(zip(hc.UNIT_OUTPUTS, C @ [a1, w1, a2, w2]))
    assert (y["alpha_u"], y["omega_u"], y["alpha_s"], y["omega_s"]) == (a1, w1, a2, w2)
    assert y["defl_r"] == pytest.approx(p.s / 2 * (a2 - a1)) and y["defl_r"] > 0
    assert y["defl_l"] == pytest.approx(-p.s / 2 * (a2 - a1)) and y["defl_l"] < 0
    assert y["defl_rate_r"] == pytest.approx(p.s / 2 * (w2 - w1))
    assert y["defl_rate_l"] == pytest.approx(-p.s / 2 * (w2 - w1))


def test_right_turn_and_right_force_lift_the_right_side():
    """docs/interfaces.md: ay > 0 rolls the body right side up; so does a held Fr > 0."""
    p = hc.HalfCarParams()
    A, Bu, C, _ = hc.unit_state_space(p)
    for u in ([1.0, 0.0, 0.0], [0.0, 1000.0, 0.0], [0.0, 0.0, -1000.0]):
        y = dict(zip(hc.UNIT_OUTPUTS, C @ np.linalg.solve(A, -Bu @ u)))
        assert y["alpha_s"] > 0 and y["defl_r"] > 0 and y["defl_l"] < 0


def test_lqr_weights_table_i():
    Q, N, R = hc.lqr_weights(hc.HalfCarParams())
    np.testing.assert_array_equal(np.diag(Q), [16, 16, 4e4, 16])
    assert not N.any() and N.shape == (4, 2)
    np.testing.assert_array_equal(R, np.diag([1e-9, 1e-9]))


def test_bad_parameters_raise_one_line():
    with pytest.raises(ValueError, match=r"HalfCarParams\.s ") as exc:
        hc.HalfCarParams(s=-1.0)
    assert "\n" not in str(exc.value)
