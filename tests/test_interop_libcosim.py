"""Every FMU of the project loads and steps in libcosim (libcosimpy), and so does the
exported quarter-car LQR system.

libcosim is another FMI master (C++, FMI Library): it reads our modelDescriptions, calls
our binaries (through the shim) from its worker threads, and must get the values that a
closed form or a conservation law predicts. Each FMU runs in a fresh interpreter, since
a PythonFMU FMU shares ``sys.modules`` with its host and libcosim aborts the process on
a model error.
"""
from __future__ import annotations

import numpy as np
import pytest

from tests import interop_tasks as tasks
from tests.fresh import run_fresh

libcosimpy = pytest.importorskip(
    "libcosimpy", reason="libcosimpy is not installed (pip install libcosimpy)")
pytestmark = [pytest.mark.interop,
              pytest.mark.skipif(tasks.gcc() is None, reason="needs gcc for the shim")]

MS, MU = 2305.0, 325.0
P_ATM = 101356.0
H, N = 1e-3, 100


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    return tasks.build_tree(tmp_path_factory.mktemp("libcosim"))


def step(tree, unit, start=None):
    fmu = tree / "build" / "fmus" / f"{unit}.fmu"
    res = run_fresh("tests.interop_tasks:libcosim_step_fmu", str(fmu), H, N, start)
    assert res["ok"], res
    assert res["time"] == pytest.approx(H * N)
    assert all(np.isfinite(list(res["outputs"].values())))
    return res["outputs"]


def test_every_project_fmu_is_tested_here(tree):
    """The list below must follow the build: a new unit has to be stepped in libcosim."""
    from fmus.build import UNITS
    assert set(UNITS) == set(CHECKS)


def _road(out):
    assert out["z_r"] == pytest.approx(0.05) and out["v_r"] == pytest.approx(0.0)


def _quarter_car(out):
    # F_act is internal and F_tyre = 0: total momentum stays zero while the masses move
    assert MS * abs(out["v_s"]) > 0.1
    assert MS * out["v_s"] + MU * out["v_u"] == pytest.approx(0.0, abs=1e-9)


def _tyre(out):
    kt = 112 * 9806.65
    assert out["F_tyre"] == pytest.approx(kt * 0.01) and out["defl_tyre"] == pytest.approx(-0.01)


def _reservoir(out):
    assert out["p_supply"] == pytest.approx(P_ATM + 900e3) and out["m_used"] == 0.0


def _pressure_controller(out):
    # no force demand: the desired pressure is the bias, Patm + 450 kPa (docs/physics.md §4)
    assert out["p_des"] == pytest.approx(P_ATM + 450e3)


def _table(out):
    assert out["y[1]"] == pytest.approx(10.0 * H * N) and out["y[2]"] == pytest.approx(-2.0)


def _finite(out):
    assert out


CHECKS = {
    "Road": ({"kind": "step", "amplitude": 0.05, "t0": 0.02}, _road),
    "Manoeuvre": (None, _finite),
    "Table": ("table", _table),
    "Tyre": ({"z_r": 0.01}, _tyre),
    "QuarterCar": ({"F_act": 3000.0}, _quarter_car),
    "HalfCarRoll": ({"a_y": 0.5}, _finite),
    "LqrQuarterCar": ({"defl": 0.01}, _finite),
    "LqrHalfCar": ({"alpha_s": 0.01}, _finite),
    "PressureController": (None, _pressure_controller),
    "PneumaticActuator": ({"v_reg": 5.0}, _finite),
    "Reservoir": (None, _reservoir),
}


@pytest.mark.parametrize("unit", sorted(CHECKS))
def test_fmu_steps_in_libcosim(tree, tmp_path, unit):
    start, check = CHECKS[unit]
    if start == "table":
        csv = tmp_path / "table.csv"
        csv.write_text("time,a,b\n0,0,-2\n1,10,-2\n")
        start = {"file": str(csv)}
    check(step(tree, unit, start))


@pytest.fixture(scope="module")
def exported(tree):
    ssp = tree / "out" / "quarter_car_lqr.ssp"
    run_fresh("tests.interop_tasks:export_ssp", str(tree / "examples" / "quarter_car_lqr.ssd"),
              str(ssp))
    return ssp


COLUMNS = ["car.z_s", "car.z_u", "car.defl"]


def test_exported_system_loads_in_libcosim_as_written(exported):
    """libcosim reads our annotations: their namespaces are declared on the SSD root."""
    run_fresh("tests.interop_tasks:libcosim_run_ssp", str(exported), 1e-3, 0.01, COLUMNS)


def test_exported_system_runs_in_libcosim(tree, exported):
    """libcosim runs the exported .ssp (Jacobi-like fixed step) like our master (Jacobi)."""
    ssp = exported
    ours = run_fresh("tests.interop_tasks:simulate", str(tree / "examples" /
                     "quarter_car_lqr.ssd"), COLUMNS, "jacobi", 0.8)
    theirs = run_fresh("tests.interop_tasks:libcosim_run_ssp", str(ssp), 1e-3, 0.8, COLUMNS)
    assert theirs["ok"]
    for c in COLUMNS:   # mid-bump (t0 0.5 s + 0.25 s): the car is well away from rest
        assert abs(ours[c][-1]) > 1e-3
        # both are Jacobi over the same FMUs: equal to rounding (measured 2e-15)
        assert theirs["values"][c] == pytest.approx(ours[c][-1], rel=1e-9)
