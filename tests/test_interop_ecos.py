"""The exported quarter-car LQR .ssp runs in ecos's command line, with no environment.

ecos (ecospy's ``ecos`` binary) is a C++ master without Python: our PythonFMU FMUs run
there only through the libpython shim. ecos steps all components from the previous
step's outputs, as our master does with ``algorithm="jacobi"``; the runs must agree
within 1 % RMS (ecos writes 6 decimals).

What ecos records differs in one respect: it samples an output with direct feedthrough
(``car.a_s``, ``lqr.F_des``, ``tyre.F_tyre``) after the new inputs are set, one exchange
later than our master. The comparison therefore uses the states and the inputs, which
both tools record at the same instant.
"""
from __future__ import annotations

import numpy as np
import pytest

from tests import interop_tasks as tasks
from tests.fresh import run_fresh

pytestmark = [pytest.mark.interop,
              pytest.mark.skipif(tasks.gcc() is None, reason="needs gcc for the shim")]

UNITS = ["Road", "Tyre", "QuarterCar", "LqrQuarterCar"]
# states and inputs (see the module docstring)
COLUMNS = ["car.z_s", "car.v_s", "car.z_u", "car.defl", "car.F_tyre", "car.F_act", "road.z_r"]
STEP, STOP = 1e-3, 3.0


@pytest.fixture(scope="module")
def ecos():
    why = tasks.ecos_runs()
    if why:
        pytest.skip(why)


@pytest.fixture(scope="module")
def runs(ecos, tmp_path_factory):
    tree = tasks.build_tree(tmp_path_factory.mktemp("ecos"), UNITS)
    ssd = tree / "examples" / "quarter_car_lqr.ssd"
    ssp = tree / "out" / "quarter_car_lqr.ssp"
    run_fresh("tests.interop_tasks:export_ssp", str(ssd), str(ssp))
    (pset,) = tasks.parameter_set_names(ssp)  # the road's bump; ecos needs its name
    theirs = tasks.read_ecos_csv(tasks.run_ecos(ssp, STEP, STOP, pset))
    ours = run_fresh("tests.interop_tasks:simulate", str(ssd), COLUMNS, "jacobi", STOP)
    gauss_seidel = run_fresh("tests.interop_tasks:simulate", str(ssd), COLUMNS,
                             "gauss-seidel", STOP)
    return ours, theirs, gauss_seidel


def relative_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b ** 2)))


def test_ecos_samples_the_same_instants(runs):
    ours, theirs, _ = runs
    np.testing.assert_allclose(theirs["time"], ours["time"], atol=1e-9)


def test_ecos_applied_the_road_bump(runs):
    """ecos drops inline parameter bindings unless named; a flat road would prove nothing."""
    _, theirs, _ = runs
    assert np.max(theirs["road.z_r"]) == pytest.approx(0.05, abs=1e-6)


@pytest.mark.parametrize("column", COLUMNS)
def test_ecos_run_matches_our_jacobi_run(runs, column):
    ours, theirs, _ = runs
    assert relative_rms(theirs[column], ours[column]) < 0.01


def test_gauss_seidel_differs_from_ecos_more_than_jacobi(runs):
    """Control: the ordering matters, so the Jacobi agreement is not an accident."""
    ours, theirs, gauss_seidel = runs
    jacobi = relative_rms(theirs["car.defl"], ours["car.defl"])
    other = relative_rms(theirs["car.defl"], gauss_seidel["car.defl"])
    assert other > 10 * jacobi
