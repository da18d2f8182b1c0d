"""Parameters are applied the way every other master applies them (issue 12.1).

``fmi2SetupExperiment`` first, then the start values and bindings, then
``fmi2EnterInitializationMode``, as fmpy and libcosim do: the kit's SetupReset FMU
puts its parameters back to their start values in fmi2SetupExperiment, as 20-sim's
exported code does, so a value set before it is lost. After initialization every bound
value is read back: where an FMU did not take it (the kit's Clamp clamps to its
declared max and says fmi2OK), one warning line and a mark in the sidecar, and with
``--strict`` an error. References: fmpy's ``simulate_fmu`` and closed forms.
"""
from __future__ import annotations

import contextlib
import io
import json

import fmpy
import numpy as np
import pytest

from cosim import ssp
from cosim.cli import main
from cosim.system import System
from tests import cfmu

pytestmark = pytest.mark.skipif(cfmu.gcc() is None, reason="needs gcc for the C FMUs")


@pytest.fixture(scope="module")
def kit(tmp_path_factory):
    d = tmp_path_factory.mktemp("init")
    return {name: cfmu.build(name, d) for name in ("SetupReset", "Clamp")}


def cosim(*args):
    """The command line in this process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def one(tmp_path, fmu, name, **parameters):
    s = System(name, stop_time=1.0, step=0.1)
    s.add_component(name.lower(), str(fmu), parameters=parameters)
    return ssp.write(s, tmp_path / f"{name}.ssd")


def test_values_set_after_setup_experiment_hold_in_a_20sim_like_fmu(kit, tmp_path):
    ssd = one(tmp_path, kit["SetupReset"], "Reset", k=2.5, n=4, on=True, label="set")
    code, out, err = cosim("run", ssd, "--out", tmp_path / "r.csv", "--param", "reset.n=7")
    assert (code, err) == (0, "")   # no warning: every value was taken
    data = np.genfromtxt(tmp_path / "r.csv", delimiter=",", names=True)
    ref = fmpy.simulate_fmu(str(kit["SetupReset"]), stop_time=1.0, step_size=0.1,
                            output_interval=0.1, start_values={"k": 2.5})
    np.testing.assert_allclose(data["resety"], ref["y"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(data["resety"], 2.5 * data["time"], rtol=0, atol=1e-12)
    sidecar = json.loads((tmp_path / "r.json").read_text())
    assert sidecar["parameters"] == {"reset": {"k": 2.5, "n": 7, "on": True, "label": "set"}}
    assert sidecar["parameters_checked"] is True and "parameters_not_taken" not in sidecar


def test_a_value_the_fmu_did_not_take_is_a_warning_and_a_mark(kit, tmp_path):
    ssd = one(tmp_path, kit["Clamp"], "Clamp", gain=20.0, count=9, u=1.0)
    code, out, err = cosim("run", ssd, "--out", tmp_path / "c.csv")
    assert code == 0
    assert err.splitlines() == [
        "cosim: warning: component 'clamp': gain was set to 20.0, but the FMU holds 10.0 after "
        "initialization (it did not take the value); --strict makes this an error",
        "cosim: warning: component 'clamp': count was set to 9, but the FMU holds 5 after "
        "initialization (it did not take the value); --strict makes this an error"]
    sidecar = json.loads((tmp_path / "c.json").read_text())
    # the sidecar reports what the FMU holds, never what was only asked for
    assert sidecar["parameters"] == {"clamp": {"gain": 10.0, "count": 5, "u": 1.0}}
    assert sidecar["parameters_not_taken"] == {"clamp": {
        "gain": {"wanted": 20.0, "actual": 10.0}, "count": {"wanted": 9, "actual": 5}}}
    data = np.genfromtxt(tmp_path / "c.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(data["clampy"], 10.0 * 5 * 1.0)   # y = gain count u


def test_strict_makes_a_value_not_taken_an_error(kit, tmp_path):
    ssd = one(tmp_path, kit["Clamp"], "Clamp", gain=20.0, count=9, u=1.0)
    code, out, err = cosim("run", ssd, "--strict", "--out", tmp_path / "s.csv")
    assert code == 2
    assert err.splitlines() == [
        "cosim: error: component 'clamp': gain was set to 20.0, but the FMU holds 10.0 after "
        "initialization (it did not take the value) (and 1 more); --strict refuses it"]
    sidecar = json.loads((tmp_path / "s.json").read_text())
    assert sidecar["status"] == "failed"
    # failed, but what it says was applied is what was read back
    assert sidecar["parameters_checked"] is True
    assert sidecar["parameters"] == {"clamp": {"gain": 10.0, "count": 5, "u": 1.0}}
    assert sidecar["parameters_not_taken"]["clamp"]["gain"] == {"wanted": 20.0, "actual": 10.0}
    code, _, err = cosim("run", ssd, "--strict", "--param", "clamp.gain=3",
                         "--param", "clamp.count=2")
    assert (code, err) == (0, "")


def test_the_api_and_a_study_worker_report_what_was_read_back(kit, tmp_path):
    import warnings

    import cosim
    from cosim.api import Simulator
    from cosim.errors import CosimWarning, SimulationError

    ssd = one(tmp_path, kit["Clamp"], "Clamp", gain=20.0, count=2, u=1.0)
    with pytest.raises(SimulationError, match="--strict refuses it$"):
        cosim.simulate(ssd, strict=True)
    with warnings.catch_warnings(record=True) as seen, Simulator(ssd) as sim:
        warnings.simplefilter("always")
        first, second = sim.run(), sim.run({"clamp.gain": 4.0})
    assert [w.category for w in seen] == [CosimWarning]        # the first run's gain only
    assert first.meta["parameters"]["clamp"] == {"gain": 10.0, "count": 2, "u": 1.0}
    assert first.meta["parameters_not_taken"] == {"clamp": {"gain": {"wanted": 20.0,
                                                                     "actual": 10.0}}}
    assert second.meta["parameters"]["clamp"]["gain"] == 4.0
    assert "parameters_not_taken" not in second.meta and second.meta["parameters_checked"]
    np.testing.assert_array_equal(first["clamp.y"], 10.0 * 2)  # y = gain count u
    np.testing.assert_array_equal(second["clamp.y"], 4.0 * 2)
