"""Quarter car (eqs 1-4): transfer functions derived by hand, modes, split form, weights."""
import numpy as np
import numpy.polynomial.polynomial as P
import pytest

from models import quarter_car as qc
from models.units import kgf_per_mm

FREQS = (0.5, 1.9, 4.0, 10.5, 25.0)  # Hz


def hand_zs_over_zr(p, s):
    """zs/zr from the two Newton equations by hand, as polynomials in s.

    (Ms s² + bs s + ks) Zs = (bs s + ks) Zu,
    (Mu s² + bs s + ks + kt) Zu = (bs s + ks) Zs + kt Zr.
    """
    susp = [p.ks, p.bs]                       # ks + bs s   (ascending powers)
    body = [p.ks, p.bs, p.Ms]
    wheel = [p.ks + p.kt, p.bs, p.Mu]
    num = P.polymul([p.kt], susp)
    den = P.polysub(P.polymul(body, wheel), P.polymul(susp, susp))
    return P.polyval(s, num) / P.polyval(s, den)


def hand_zu_over_zr(p, s):
    body = [p.ks, p.bs, p.Ms]
    susp = [p.ks, p.bs]
    wheel = [p.ks + p.kt, p.bs, p.Mu]
    den = P.polysub(P.polymul(body, wheel), P.polymul(susp, susp))
    return P.polyval(s, P.polymul([p.kt], body)) / P.polyval(s, den)


@pytest.mark.parametrize("f", FREQS)
def test_paper_state_space_matches_hand_transfer_function(f):
    p = qc.QuarterCarParams()
    A, B, L = qc.paper_state_space(p)
    s = 2j * np.pi * f
    x = np.linalg.solve(s * np.eye(4) - A, L[:, 0] * s)  # input żr = s zr, per unit zr
    zs = x[0] + x[2] + 1.0                              # zs = (zs-zu) + (zu-zr) + zr
    zu = x[2] + 1.0
    assert zs == pytest.approx(hand_zs_over_zr(p, s), rel=1e-10)
    assert zu == pytest.approx(hand_zu_over_zr(p, s), rel=1e-10)
    C1, D1 = qc.sprung_acceleration_output(p)
    assert (C1 @ x)[0] == pytest.approx(s ** 2 * hand_zs_over_zr(p, s), rel=1e-9)


@pytest.mark.parametrize("f", FREQS)
def test_split_closed_with_tyre_matches_hand_transfer_function(f):
    p = qc.QuarterCarParams()
    A, B, C, D = qc.split_state_space(p)
    # F_tyre = kt (zr - zu): feedback -kt on zu, input kt zr
    Acl = A - p.kt * np.outer(B[:, 0], [0, 0, 1, 0])
    s = 2j * np.pi * f
    x = np.linalg.solve(s * np.eye(4) - Acl, B[:, 0] * p.kt)
    assert x[0] == pytest.approx(hand_zs_over_zr(p, s), rel=1e-10)
    assert x[2] == pytest.approx(hand_zu_over_zr(p, s), rel=1e-10)


def test_split_closed_with_tyre_has_paper_eigenvalues():
    for p in (qc.QuarterCarParams(), qc.QuarterCarParams(Ms=1000.0, bs=5000.0)):
        A, B, _, _ = qc.split_state_space(p)
        Acl = A - p.kt * np.outer(B[:, 0], [0, 0, 1, 0])
        Ap, _, _ = qc.paper_state_space(p)
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Acl)),
                                   np.sort_complex(np.linalg.eigvals(Ap)), rtol=1e-10)


def test_modes_body_and_wheel_hop():
    """docs/physics.md §1: body mode ≈ 1.9 Hz, wheel hop ≈ 10.5 Hz."""
    A, _, _ = qc.paper_state_space(qc.QuarterCarParams())
    ev = np.linalg.eigvals(A)
    fn = np.sort(np.abs(ev[ev.imag > 0]) / (2 * np.pi))
    assert fn.size == 2
    assert fn[0] == pytest.approx(1.9, abs=0.1)
    assert fn[1] == pytest.approx(10.5, abs=0.3)


def test_default_parameters_from_table_ii():
    p = qc.QuarterCarParams()
    assert p.ks == pytest.approx(42 * 9806.65)
    assert p.kt == pytest.approx(112 * 9806.65)
    assert p.bs == pytest.approx(2 * 0.35 * np.sqrt(p.ks * 2305.0))
    assert p.bs == pytest.approx(21.6e3, rel=0.01)  # docs/physics.md §1
    assert kgf_per_mm(1.0) == pytest.approx(9806.65)


def test_split_outputs_by_newton():
    """Every output row against Newton's second law written out by hand."""
    p = qc.QuarterCarParams()
    A, B, C, D = qc.split_state_space(p)
    rng = np.random.default_rng(1)
    for _ in range(5):
        zs, vs, zu, vu = rng.normal(size=4) * [0.01, 0.1, 0.01, 0.1]
        Ft, Fa = rng.normal(size=2) * 1e3
        y = dict(zip(qc.SPLIT_OUTPUTS, C @ [zs, vs, zu, vu] + D @ [Ft, Fa]))
        spring = p.ks * (zs - zu) + p.bs * (vs - vu)
        assert y["a_s"] == pytest.approx((-spring + Fa) / p.Ms, rel=1e-12)
        assert y["a_u"] == pytest.approx((spring + Ft - Fa) / p.Mu, rel=1e-12)
        assert (y["z_s"], y["v_s"], y["z_u"], y["v_u"]) == (zs, vs, zu, vu)
        assert y["defl"] == pytest.approx(zs - zu)
        assert y["defl_rate"] == pytest.approx(vs - vu)
    # only the accelerations feed through
    assert set(np.flatnonzero(np.any(D != 0, axis=1))) == {2, 5}


def test_static_actuator_force_pushes_masses_apart():
    """A held F_act = F with the tyre closed: defl = F/ks, zu = 0 (no net external load)."""
    p = qc.QuarterCarParams()
    A, B, _, _ = qc.split_state_space(p)
    Acl = A - p.kt * np.outer(B[:, 0], [0, 0, 1, 0])
    F = 1000.0
    x = np.linalg.solve(Acl, -B[:, 1] * F)
    np.testing.assert_allclose(x, [F / p.ks, 0, 0, 0], atol=1e-15)


def test_lqr_weights_reproduce_index_4():
    """xᵀQx + 2xᵀN Fa + R Fa² equals z̈s² + Σ ρi xi², z̈s by Newton (eq 1)."""
    p = qc.QuarterCarParams()
    Q, N, R = qc.lqr_weights(p)
    rng = np.random.default_rng(2)
    for _ in range(5):
        x = rng.normal(size=4) * [0.01, 0.1, 0.005, 0.2]
        Fa = rng.normal() * 2e3
        acc = (-p.ks * x[0] - p.bs * (x[1] - x[3]) + Fa) / p.Ms
        expected = acc ** 2 + np.dot(qc.RHO_QUARTER, x ** 2)
        got = x @ Q @ x + 2 * x @ N[:, 0] * Fa + R[0, 0] * Fa ** 2
        assert got == pytest.approx(expected, rel=1e-9)


def test_bad_parameters_raise_one_line():
    with pytest.raises(ValueError, match=r"QuarterCarParams\.Ms") as exc:
        qc.QuarterCarParams(Ms=0.0)
    assert "\n" not in str(exc.value)
    with pytest.raises(ValueError, match="rho"):
        qc.lqr_weights(qc.QuarterCarParams(), rho=(1.0, 2.0))
