"""Tyre with lift-off (docs/interfaces.md): force in contact and at the lift-off threshold."""
import pytest

from models.tyre import TyreParams, tyre_force


def test_defaults():
    p = TyreParams()
    assert p.kt == pytest.approx(112 * 9806.65)
    assert p.ct == 0.0
    assert p.F_static == pytest.approx(2630 * 9.81)


def test_force_in_contact_is_linear_spring_damper():
    p = TyreParams(ct=500.0)
    F, contact = tyre_force(p, z_u=-0.002, v_u=0.1, z_r=0.003, v_r=-0.2)
    assert contact
    assert F == pytest.approx(p.kt * 0.005 + 500.0 * (-0.3))
    assert tyre_force(p, 0.0, 0.0, 0.0, 0.0) == (0.0, True)


def test_lift_off_at_threshold():
    """Wheel up by F_static/kt above the road: total load exactly zero, still touching."""
    p = TyreParams(kt=1e6, F_static=31250.0)  # binary-exact: threshold at 2⁻⁵ m
    z_lift = 0.03125
    F, contact = tyre_force(p, z_u=z_lift, v_u=0.0, z_r=0.0, v_r=0.0)
    assert contact and F == -p.F_static
    for dz in (1e-9, 1e-6, 0.1):
        F, contact = tyre_force(p, z_u=z_lift + dz, v_u=0.0, z_r=0.0, v_r=0.0)
        assert not contact and F == -p.F_static  # the tyre never pulls
    F, contact = tyre_force(p, z_u=z_lift - 1e-6, v_u=0.0, z_r=0.0, v_r=0.0)
    assert contact and F == pytest.approx(-p.F_static + p.kt * 1e-6, rel=1e-6)


def test_damping_can_lift_the_wheel():
    """With ct > 0 a fast upward wheel lifts off before the spring alone would."""
    p = TyreParams(ct=2000.0)
    z = 0.5 * p.F_static / p.kt               # spring carries half the static load
    v = 0.6 * p.F_static / p.ct               # damper pulls more than the remaining half
    assert tyre_force(p, z, v, 0.0, 0.0) == (-p.F_static, False)
    assert tyre_force(p, z, 0.0, 0.0, 0.0)[1]


def test_bad_parameters_raise_one_line():
    with pytest.raises(ValueError, match=r"TyreParams\.kt"):
        TyreParams(kt=0.0)
