"""Parameter values checked before any FMU starts (issue 14.5): ``cosim check`` takes
the overrides of ``cosim run``; a String value outside those the FMU lists (its
``Allowed`` annotation) is refused by both in one line, with the values it takes; a
negative step is a number, and refused as one.

The systems run in their own interpreters (``python -m cosim``).
"""
import pytest

from tests.fresh import ROOT
from tests.test_cli import assert_user_error, cosim

EX = ROOT / "examples"


# -- parameter values, before any FMU starts -----------------------------------------

@pytest.mark.parametrize("command", ["check", "run"])
def test_a_value_the_fmu_does_not_take_is_refused_in_one_line(command):
    proc = cosim(command, EX / "quarter_car_pneumatic.ssd", "--param", "road.kind=bumpp")
    assert_user_error(proc, "road.kind = 'bumpp' is not one of the values FMU Road.fmu "
                      "takes: none, impulse, step, pulse, bump, sweep, iso8608",
                      "closest: 'bump'", "parameter override road.kind=bumpp")
    assert "fatal" not in proc.stderr


def test_check_takes_the_overrides_of_run():
    ok = cosim("check", EX / "quarter_car_pneumatic.ssd", "--param", "road.kind=iso8608",
               "--param", "road.iso_class=c")                 # any case: the FMU says so
    assert ok.returncode == 0 and ok.stdout.endswith("OK\n"), ok.stderr
    assert_user_error(cosim("check", EX / "quarter_car_pneumatic.ssd", "--param",
                            "road.iso_class=Z"), "'Z'", "A, B, C, D, E, F, G, H")
    assert_user_error(cosim("check", EX / "quarter_car_pneumatic.ssd", "--param",
                            "road.amplitudee=1"), "'road'", "closest: 'amplitude'")


@pytest.mark.parametrize("command", ["check", "run"])
@pytest.mark.parametrize("args, text", [
    (["--step", "-1e-3"], "argument --step: step must be positive, not -1e-3"),
    (["--step", "-1E+0"], "argument --step: step must be positive, not -1E+0"),
    (["--step", "0"], "argument --step: step must be positive, not 0"),
])
def test_a_negative_step_is_a_number_that_must_be_positive(command, args, text):
    assert_user_error(cosim(command, EX / "quarter_car_lqr.ssd", *args), text)
