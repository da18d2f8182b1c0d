"""Numbers that are no numbers (issue 12.7).

A value given to an FMU must be one it can take: ``1e400`` reads as infinity and is
refused like NaN, wherever it comes from (an .ssv, ``--param``, ``params=``, a system
built in code), and so is an Integer outside a C int. Each refusal is one line naming
where the value came from.
"""
from __future__ import annotations

import math

import pytest

import cosim
from cosim import resolve, ssp
from cosim.errors import SystemDescriptionError
from cosim.system import System
from tests import cfmu

pytestmark = pytest.mark.skipif(cfmu.gcc() is None, reason="needs gcc for the C FMUs")


@pytest.fixture(scope="module")
def kit(tmp_path_factory):
    d = tmp_path_factory.mktemp("nonfinite")
    return {name: cfmu.build(name, d) for name in ("Block", "Clamp")}


def one(fmu, **parameters):
    s = System("one")
    s.add_component("b", str(fmu), parameters=parameters)
    return s


@pytest.mark.parametrize("text", ["1e400", "-1e400", "nan", "inf"])
def test_an_override_that_is_no_finite_number_is_refused(kit, text):
    with pytest.raises(SystemDescriptionError) as exc:
        cosim.simulate(one(kit["Block"]), stop=0.1, step=0.1, params=[f"b.a={text}"])
    assert str(exc.value) == (f"parameter override b.a={text}: b.a = {float(text)!r} is not "
                              "a finite number")


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan, 1e308 * 10])
def test_a_value_set_in_code_that_is_no_finite_number_is_refused(kit, value):
    report = resolve.resolve(one(kit["Block"], slope=value))
    assert report.errors == [f"parameter binding: b.slope = {value!r} is not a finite number"]


def test_an_ssv_value_that_overflows_is_refused_naming_the_file(kit, tmp_path):
    ssd = ssp.write(one(kit["Block"]), tmp_path / "one.ssd")
    (tmp_path / "big.ssv").write_text(
        f'<?xml version="1.0"?>\n<ssv:ParameterSet xmlns:ssv="{ssp.SSV_NS}" version="1.0" '
        'name="big"><ssv:Parameters>\n'
        '<ssv:Parameter name="b.a"><ssv:Real value="1e400"/></ssv:Parameter>\n'
        '</ssv:Parameters></ssv:ParameterSet>\n')
    with pytest.raises(SystemDescriptionError) as exc:
        cosim.load(ssd, parameter_sets=[tmp_path / "big.ssv"])
    assert str(exc.value) == (f"{tmp_path / 'big.ssv'}:3: Real value='1e400' is not a "
                              "finite number")


@pytest.mark.parametrize("value", [2**31, -2**31 - 1, 10**20])
def test_an_integer_outside_a_c_int_is_refused(kit, value):
    report = resolve.resolve(one(kit["Clamp"], count=value))
    assert report.errors == [f"parameter binding: b.count = {value} is out of the range of an "
                             "fmi2Integer (-2147483648..2147483647)"]
    assert resolve.resolve(one(kit["Clamp"], count=2**31 - 1)).ok
