"""Unit conversion (cosim/units.py) against hand-computed SI definitions."""
import pytest

from cosim import units
from cosim.errors import IncompatibleConnectionError
from cosim.system import Unit

LENGTH = (0, 1, 0, 0, 0, 0, 0, 0)
FORCE = (1, 1, -2, 0, 0, 0, 0, 0)
TEMP = (0, 0, 0, 0, 1, 0, 0, 0)
m, mm = Unit("m", LENGTH), Unit("mm", LENGTH, 1e-3)
N, kN = Unit("N", FORCE), Unit("kN", FORCE, 1e3)
K, degC = Unit("K", TEMP), Unit("degC", TEMP, 1.0, 273.15)
degF = Unit("degF", TEMP, 5 / 9, 273.15 - 32 * 5 / 9)


def apply(start, end, x):
    f, o = units.conversion(start.name, start, end.name, end)
    return f * x + o


def test_mm_to_m_and_back():
    assert apply(mm, m, 50.0) == pytest.approx(0.05, rel=1e-15)
    assert apply(m, mm, 0.05) == pytest.approx(50.0, rel=1e-15)


def test_kN_to_N():
    assert apply(kN, N, 2.5) == pytest.approx(2500.0, rel=1e-15)


def test_degC_to_K_uses_the_offset():
    assert apply(degC, K, 20.0) == pytest.approx(293.15, rel=1e-15)
    assert apply(K, degC, 0.0) == pytest.approx(-273.15, rel=1e-15)


def test_degC_to_degF_composes_two_affine_maps():
    # 100 degC is 212 degF, -40 is -40 (the two scales cross there)
    assert apply(degC, degF, 100.0) == pytest.approx(212.0, rel=1e-12)
    assert apply(degC, degF, -40.0) == pytest.approx(-40.0, rel=1e-12)


def test_incompatible_dimensions_refused_naming_both():
    with pytest.raises(IncompatibleConnectionError, match=r"a\.y -> b\.u: incompatible units 'mm' \[m\] and 'N' \[kg m s-2\]"):
        units.conversion("mm", mm, "N", N, "a.y -> b.u")


def test_unit_known_by_name_only_is_compatible_only_with_itself():
    assert units.conversion("bar", None, "bar", None) == (1.0, 0.0)
    with pytest.raises(IncompatibleConnectionError, match="'bar' has no definition"):
        units.conversion("bar", None, "Pa", Unit("Pa", (1, -1, -2, 0, 0, 0, 0, 0)))


def test_no_unit_on_one_side_is_the_identity():
    assert units.conversion(None, None, "mm", mm) == (1.0, 0.0)


def test_lookup_prefers_the_ssd_table():
    ssd = {"mm": Unit("mm", LENGTH, 1e-3)}
    fmu = {"mm": Unit("mm", LENGTH, 1.0), "N": N}
    assert units.lookup("mm", ssd, fmu).factor == 1e-3
    assert units.lookup("N", ssd, fmu) is N
    assert units.lookup("bar", ssd, fmu) is None
