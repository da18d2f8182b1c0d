"""Numbers as people read them (issue 14.7): ``cosim info`` prints a parameter or a
transformation with 15 significant digits (25800.3, not 25800.300000000003), while a
written SSD keeps every value exact (``repr``) and gives it back.

The systems are only read: no FMU is instantiated.
"""
import math
import subprocess
import sys

import pytest

from cosim import api
from cosim.text import number
from tests.fresh import ROOT

EX = ROOT / "examples"


def info(path):
    return subprocess.run([sys.executable, "-m", "cosim", "info", str(path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("x, text", [
    ((2305 + 325) * 9.81, "25800.3"), (0.1 + 0.2, "0.3"), (0.0027, "0.0027"), (1e-7, "1e-07"),
    (-1.0, "-1"), (20129.26, "20129.26"), (1.0 / 3.0, "0.333333333333333"), (5e9, "5000000000"),
])
def test_number_shows_15_significant_digits(x, text):
    assert number(x) == text
    assert float(text) == pytest.approx(x, rel=1e-15)


def test_info_prints_parameters_readably_and_an_ssd_keeps_them_exact(tmp_path):
    shown = info(EX / "quarter_car_lqr_thirdparty_tyre.ssd")
    assert shown.returncode == 0 and "(x 1 -25800.3)" in shown.stdout, shown.stdout
    system = api.load(EX / "quarter_car_lqr.ssd")
    system.components["road"].parameters["amplitude"] = 0.1 + 0.2
    path = api.save(system, tmp_path / "s.ssd")
    shown = info(path)
    assert "amplitude=0.3," in shown.stdout and "0.30000000000000004" not in shown.stdout
    assert api.load(path).components["road"].parameters["amplitude"] == 0.1 + 0.2
    assert not math.isclose(0.1 + 0.2, 0.3, rel_tol=0, abs_tol=0)
