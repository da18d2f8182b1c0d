"""The C FMU kit (tests/cfmu): valid FMI 2.0, and each FMU does what it stands for.

References: fmpy's ``simulate_fmu`` (its own master: setup, start values, initialize,
step) and closed forms; the tool-like misbehaviour (a reset in fmi2SetupExperiment, a
clamp, a model that ends the run) is shown with fmpy's FMU2Slave called by hand.
"""
from __future__ import annotations

import math

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave, fmi2Terminated
from fmpy.validation import validate_fmu

from tests import cfmu

pytestmark = pytest.mark.skipif(cfmu.gcc() is None, reason="needs gcc for the C FMUs")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("cfmu")
    return {name: cfmu.build(name, d) for name in cfmu.FMUS}


@pytest.mark.parametrize("name", sorted(cfmu.FMUS))
def test_every_kit_fmu_is_valid_fmi2(fmus, name):
    assert validate_fmu(str(fmus[name])) == []


def sim(fmu, stop=1.0, step=0.1, **start):
    return fmpy.simulate_fmu(str(fmu), stop_time=stop, step_size=step, output_interval=step,
                             start_values=start)


def test_block_is_a_gain_an_integrator_and_a_ramp(fmus):
    r = sim(fmus["Block"], a=3.0, b=1.0, slope=0.5, u=2.0)
    t = r["time"]
    np.testing.assert_allclose(r["y"], 7.0)
    np.testing.assert_allclose(r["x"], 2.0 * t, atol=1e-12)
    np.testing.assert_allclose(r["ramp"], 0.5 * t, atol=1e-12)
    np.testing.assert_array_equal(r["n_steps"], np.arange(len(t)))


class Slave:
    """The FMU under fmpy's FMU2Slave, by variable name."""

    def __init__(self, fmu, tmp_path, callbacks=None):
        md = fmpy.read_model_description(str(fmu))
        self.vars = {v.name: v for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(fmu), tmp_path),
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName="it")
        self.fmu.instantiate(callbacks=callbacks)

    def set(self, **values):
        for name, value in values.items():
            v = self.vars[name]
            kind = "Integer" if v.type == "Enumeration" else v.type
            getattr(self.fmu, f"set{kind}")([v.valueReference], [value])

    def get(self, name):
        v = self.vars[name]
        kind = "Integer" if v.type == "Enumeration" else v.type
        value = getattr(self.fmu, f"get{kind}")([v.valueReference])[0]
        return value.decode() if isinstance(value, bytes) else value

    def initialize(self, before_setup=None, **values):
        self.set(**(before_setup or {}))
        self.fmu.setupExperiment(startTime=0.0)
        self.set(**values)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()


def test_setup_reset_forgets_what_was_set_before_setup_experiment(fmus, tmp_path):
    values = dict(k=2.5, n=4, on=True, label="set")
    early = Slave(fmus["SetupReset"], tmp_path / "a")
    early.initialize(before_setup=values)
    assert [early.get(n) for n in values] == [1.0, 1, False, "default"]   # the starts
    late = Slave(fmus["SetupReset"], tmp_path / "b")
    late.initialize(**values)
    assert [late.get(n) for n in values] == [2.5, 4, True, "set"]
    # fmpy sets start values after fmi2SetupExperiment: y = k t
    r = sim(fmus["SetupReset"], k=2.5)
    np.testing.assert_allclose(r["y"], 2.5 * r["time"], atol=1e-12)


def test_clamp_takes_a_value_above_its_max_as_the_max(fmus, tmp_path):
    s = Slave(fmus["Clamp"], tmp_path)
    s.initialize(gain=20.0, count=9)
    assert (s.get("gain"), s.get("count")) == (10.0, 5)
    assert s.get("y") == 50.0  # u = 1


def test_terminator_ends_the_run_at_t_end(fmus, tmp_path):
    # fmpy stops at the discard with fmi2Terminated and samples the last successful time
    r = sim(fmus["Terminator"], stop=1.0, step=0.1, t_end=0.35)
    assert r["time"][-1] == pytest.approx(0.35)
    np.testing.assert_allclose(r["x"], r["time"], atol=1e-12)
    s = Slave(fmus["Terminator"], tmp_path)
    s.initialize(t_end=0.35, terminated=False)
    for k in range(3):
        s.fmu.doStep(0.1 * k, 0.1)
    with pytest.raises(fmpy.fmi1.FMICallException):
        s.fmu.doStep(0.3, 0.1)
    assert s.fmu.getBooleanStatus(fmi2Terminated) is False


def test_labeller_moves_strings_and_enumerations(fmus, tmp_path):
    s = Slave(fmus["Labeller"], tmp_path)
    s.initialize(prefix="k=", u_text="hello", u_int=3, u_mode=2)
    for k in range(4):
        s.fmu.doStep(0.1 * k, 0.1)
    assert (s.get("text"), s.get("echo"), s.get("length")) == ("k=4", "hello", 5)
    assert (s.get("count"), s.get("mode"), s.get("y")) == (4, 2, 23.0)


@pytest.mark.parametrize("kind, value", [(0, math.nan), (1, math.inf), (2, -math.inf)])
def test_nan_at_turns_non_finite_at_t_bad(fmus, kind, value):
    r = sim(fmus["NanAt"], t_bad=0.45, kind=kind)
    before = r["time"] < 0.45
    np.testing.assert_allclose(r["y"][before], r["time"][before], atol=1e-12)
    np.testing.assert_array_equal(r["y"][~before], value)
    assert np.all(r["z"] == 1.0)


LOGGING = r'''
#include "variables.h"
#include "fmi2_cs.h"
static void model_reset(Instance *m) { (void)m; }
static void model_outputs(Instance *m) { m->r[V_y] = m->time; }
static fmi2Status model_step(Instance *m, double t, double h)
{
    LOG(m, fmi2Warning, "logStatusWarning", "step %d from t = %g s", (int)(t / h + 0.5), t);
    m->time = t + h;
    return fmi2OK;
}
'''


def logged(fmu: str, tmp: str) -> tuple[list[str], float]:
    """Step ``fmu`` once from t = 0.25 s under a logger behind fmpy's C proxy, which
    formats the printf arguments (run it fresh: the proxy keeps the logger in a global
    of the process)."""
    import ctypes

    from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.logging import addLoggerProxy

    messages = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg:
                                       messages.append(msg.decode()))
    cb.allocateMemory, cb.freeMemory = defaultCallbacks.allocateMemory, defaultCallbacks.freeMemory
    addLoggerProxy(ctypes.byref(cb))
    s = Slave(fmu, tmp, callbacks=cb)
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    s.fmu.doStep(0.25, 0.25)
    return messages, s.get("y")


def test_a_source_in_a_test_builds_for_other_platforms_or_none(tmp_path):
    """LOG hands the printf arguments to the host, which formats them."""
    import zipfile

    from tests.fresh import run_fresh

    xml = cfmu.model_description("Logging", [cfmu.Var("y", "output")])
    fmu = cfmu.build_c_fmu("Logging", LOGGING, xml, tmp_path)
    assert run_fresh("tests.test_cfmu:logged", str(fmu), str(tmp_path / "x")) == \
        (["step 1 from t = 0.25 s"], 0.5)

    elsewhere = cfmu.build_c_fmu("Logging", LOGGING, xml, tmp_path / "w", platforms=("win64",))
    with zipfile.ZipFile(elsewhere) as z:
        assert [n for n in z.namelist() if n.startswith("binaries/")] == \
            ["binaries/win64/Logging.dll"]
    bare = cfmu.build_c_fmu("Logging", None, xml, tmp_path / "d")
    with zipfile.ZipFile(bare) as z:
        assert z.namelist() == ["modelDescription.xml"]
