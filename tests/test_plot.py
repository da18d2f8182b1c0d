"""``cosim run --plot``: panels grouped by unit, at most 8 a figure, angles in degrees,
constant signals left out and listed; ``--plot-vars`` chooses."""
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from cosim import plot
from cosim.errors import UsageError
from tests.fresh import ROOT


def test_plan_groups_by_unit_and_leaves_constants_out():
    t = np.linspace(0, 1, 11)
    units = {f"a{i}.p": "Pa" for i in range(8)} | {"c.F": "N", "c.G": "N", "d.k": "N/m",
                                                  "e.alpha": "rad", "f.x": ""}
    data = {n: t * (i + 1) for i, n in enumerate(units)}
    data["d.k"] = np.full_like(t, 411879.0)          # a constant
    p = plot.plan(list(units), units, data)
    assert p.constant == {"d.k": 411879.0}
    panels = [pan for fig in p.figures for pan in fig]
    # eight pressures: a panel of 6 and one of 2; the forces together; one each more
    assert [(pan.unit, len(pan.names)) for pan in panels] == [
        ("Pa", 6), ("Pa", 2), ("N", 2), ("rad", 1), ("", 1)]
    assert all(len(fig) <= plot.PER_FIGURE for fig in p.figures)


def test_more_than_eight_panels_make_more_files():
    units = {f"u{i}.x": f"unit{i}" for i in range(19)}
    data = {n: np.arange(3.0) for n in units}
    p = plot.plan(list(units), units, data)
    assert [len(f) for f in p.figures] == [8, 8, 3]
    assert [x.name for x in plot.paths("out/r.png", 3)] == ["r.png", "r_2.png", "r_3.png"]


def test_angles_are_drawn_in_degrees():
    assert plot.shown("rad") == ("deg", 180 / math.pi)
    assert plot.shown("rad/s")[0] == "deg/s" and plot.shown("Pa") == ("Pa", 1.0)


def test_plot_vars_choose_by_glob_and_refuse_a_pattern_that_names_nothing():
    cols = ["actuator_r.p", "actuator_l.p", "actuator_r.T", "car.alpha_s"]
    assert plot.choose(cols, ["actuator*.p", "car.*"]) == ["actuator_r.p", "actuator_l.p",
                                                           "car.alpha_s"]
    with pytest.raises(UsageError, match="--plot-vars 'tyre.*': no recorded variable"):
        plot.choose(cols, ["tyre.*"])


def test_cli_plot_of_the_half_car_writes_several_files(tmp_path):
    """Every output of the pneumatic half car into the lane change: 9 units' worth of
    panels and constant signals (the compressor, off)."""
    png = tmp_path / "hc.png"
    proc = subprocess.run(
        [sys.executable, "-m", "cosim", "run", str(ROOT / "examples" / "half_car_pneumatic.ssd"),
         "--stop", "2", "--plot", str(png)], capture_output=True, text=True, cwd=ROOT,
        timeout=120, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 0, proc.stderr
    assert png.is_file() and (tmp_path / "hc_2.png").is_file()
    assert "constant signal(s) left out, listed in the caption" in proc.stdout
