"""Third-party FMUs swapped into examples/quarter_car_lqr.ssd through SSP connections.

The third-party tyre (examples/thirdparty/tyre) speaks mm, mm/s and total force in kN; the system
``examples/quarter_car_lqr_thirdparty_tyre.ssd`` adapts it with SSP unit conversion and a
LinearTransformation offset of −F_static. The native vehicle (RK4 sub-steps) replaces our
exact-ZOH QuarterCar in ``..._thirdparty_vehicle.ssd``. Reference: the same system with our
units; the same physics must give the same run (required: within 0.5 % RMS).
"""
from __future__ import annotations

import copy

import numpy as np
import pytest

from tests import interop_tasks as tasks
from tests.fresh import run_fresh

pytestmark = [pytest.mark.interop,
              pytest.mark.skipif(tasks.gcc() is None, reason="needs gcc for native FMUs")]

COLUMNS = ["car.a_s", "car.z_s", "car.defl", "car.F_tyre", "lqr.F_des"]
UNITS = ["Road", "Tyre", "QuarterCar", "LqrQuarterCar"]


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    return tasks.build_tree(tmp_path_factory.mktemp("swap"), UNITS)


@pytest.fixture(scope="module")
def reference(tree):
    return run_fresh("tests.interop_tasks:simulate",
                     str(tree / "examples" / "quarter_car_lqr.ssd"), COLUMNS)


def relative_rms(got, ref):
    return {c: float(np.sqrt(np.mean((got[c] - ref[c]) ** 2) / np.mean(ref[c] ** 2)))
            for c in COLUMNS}


def test_reference_run_is_not_trivial(reference):
    """The bump must excite the car, or agreement below would prove nothing."""
    assert np.max(np.abs(reference["car.a_s"])) > 1.0          # m/s²
    assert np.max(np.abs(reference["car.F_tyre"])) > 5e3       # N


@pytest.mark.parametrize("which", ["tyre", "vehicle"])
def test_native_unit_reproduces_our_run(tree, reference, which):
    ssd = tree / "examples" / f"quarter_car_lqr_thirdparty_{which}.ssd"
    got = run_fresh("tests.interop_tasks:simulate", str(ssd), COLUMNS)
    np.testing.assert_array_equal(got["time"], reference["time"])
    errors = relative_rms(got, reference)
    assert max(errors.values()) < 0.005, errors
    # The tyre is the same arithmetic in other units: agreement to rounding.
    # The vehicle integrates with RK4 instead of the exact ZOH: agreement to ~1e-10.
    assert max(errors.values()) < (1e-12 if which == "tyre" else 1e-8), errors


def test_static_load_offset_is_needed(tree, reference):
    """Control: without the LinearTransformation the 25.8 kN static load acts on the car."""
    from cosim import ssp
    system = ssp.read(tree / "examples" / "quarter_car_lqr_thirdparty_tyre.ssd")
    broken = copy.deepcopy(system)
    (conn,) = [c for c in broken.connections if c.end == ("car", "F_tyre")]
    conn.transformation = None
    got = run_fresh("tests.interop_tasks:simulate", broken, COLUMNS)
    assert relative_rms(got, reference)["car.z_s"] > 1.0
