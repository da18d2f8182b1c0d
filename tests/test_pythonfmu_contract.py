"""What our units and the shim assume of PythonFMU 0.7.0's internals, one test each.

``fmus/base.py`` and ``fmus/shim/shim.c`` rely on more of PythonFMU than its documented
API: the names of the library's symbols and of the methods its C++ calls, that
``fmi2Reset`` builds a new Python instance, that an empty ``fmi2GetReal`` delivers the
log queue, from which list, and so on. The pin ``pythonfmu==0.7.0`` (pyproject.toml)
holds because of them; a new release must pass this file before the pin moves, so that
a changed internal fails here, by name, instead of in a run (docs/interop.md lists these
tests). Each test says which of our lines depends on it.

The FMUs are a plain build (PythonFMU's library alone, so every call reaches it), and
a shim build where the shim's registration is what is assumed.
"""
from __future__ import annotations

import hashlib
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import pythonfmu

from tests import fmu_tasks
from tests.fresh import ROOT, run_fresh

PINNED = "0.7.0"
#: sha256 of the linux64 library of the pinned wheel: the binary these tests describe.
LIBRARY_SHA256 = "4be156a552c16f30eb4395805c59855d8d4086056d0f165442565f6c5fbac0c9"
LIBRARY = Path(pythonfmu.__file__).parent / "resources/binaries/linux64/libpythonfmu-export.so"


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    out = tmp_path_factory.mktemp("pythonfmu_plain")
    proc = subprocess.run([sys.executable, "-m", "fmus.build", "--out", str(out),
                           "--no-shim", "Tyre"], cwd=str(ROOT), capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out / "Tyre.fmu"


@pytest.fixture(scope="module")
def shimmed(tmp_path_factory):
    return fmu_tasks.build_once(tmp_path_factory.getbasetemp()) / "Tyre.fmu"


def test_the_pin_is_the_installed_release_and_its_binary():
    """pyproject.toml pins the release these tests were written against, and the
    installed library is that release's binary (a rebuilt one may differ inside)."""
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert f"pythonfmu=={PINNED}" in deps
    assert pythonfmu.__version__ == PINNED
    assert hashlib.sha256(LIBRARY.read_bytes()).hexdigest() == LIBRARY_SHA256


def test_the_library_exports_every_function_the_shim_forwards_and_its_finalizer():
    """shim.c dlsym()s each FMI 2.0 function by its standard name, and
    finalizePythonInterpreter, which it calls at exit before the library's static
    destructors run (see release_real_state): the names must exist and the finalizer
    must be callable with no instance made."""
    from fmus.shim import SOURCE

    shim = SOURCE.read_text()
    names = sorted(set(re.findall(r'resolve\("(\w+)"\)', shim))
                   | set(re.findall(r"^FORWARD\((\w+),", shim, re.M))
                   | set(re.findall(r'dlsym\(real_handle, "(\w+)"\)', shim)))
    assert len(names) >= 30 and "finalizePythonInterpreter" in names
    found = run_fresh("tests.pythonfmu_tasks:exported", str(LIBRARY), names)
    assert [n for n, ok in found.items() if not ok] == []


def test_the_fmi_calls_reach_the_unit_methods_of_these_names(plain):
    """UnitSlave overrides the methods PythonFMU's C++ calls by name (get_real ...
    set_string, do_step, the life cycle, and _get_fmu_state/_set_fmu_state/
    _fmu_state_to_bytes/_fmu_state_from_bytes for the whole-instance FMU state): a
    renamed call would silently fall back to Fmi2Slave's own (for the state: only the
    registered variables, of which our units have none)."""
    calls = run_fresh("tests.pythonfmu_tasks:method_calls", str(plain))
    assert calls["fmi2SetupExperiment"] == ["setup_experiment"]
    assert calls["fmi2EnterInitializationMode"] == ["enter_initialization_mode"]
    assert calls["fmi2ExitInitializationMode"] == ["exit_initialization_mode"]
    assert calls["fmi2DoStep"] == ["do_step"]
    assert calls["fmi2Terminate"] == ["terminate"]
    for kind in ("Real", "Integer", "Boolean", "String"):
        assert calls[f"fmi2Get{kind}"] == [f"get_{kind.lower()}"]
        assert calls[f"fmi2Set{kind}"] == [f"set_{kind.lower()}"]
    assert calls["fmi2GetFMUstate"] == ["_get_fmu_state"]
    assert calls["fmi2SetFMUstate"] == ["_set_fmu_state"]
    assert calls["same_state"]       # the state is the object _get_fmu_state returned
    # size, then bytes: the class's static method, twice
    assert calls["fmi2SerializeFMUstate"] == ["_fmu_state_to_bytes"] * 2
    assert calls["fmi2DeSerializeFMUstate"] == ["_fmu_state_from_bytes"]


def test_reset_builds_a_new_python_instance(plain):
    """The shim drops an instance's fast path at fmi2Reset and takes the registration of
    the new Python instance PythonFMU builds (its constructor runs again)."""
    calls = run_fresh("tests.pythonfmu_tasks:method_calls", str(plain))
    assert calls["fmi2Reset"] == ["__init__"] and calls["new_instance"]


def test_an_empty_get_delivers_the_log_queue_from_the_list_given_at_instantiation(plain):
    """The shim's fmi2DoStep has PythonFMU deliver a step's messages with an
    fmi2GetReal of zero values; PythonFMU reads them from the list ``_get_log_queue()``
    returned at instantiation and empties it, so ``log_queue`` must stay that list
    (``_NOT_STATE`` keeps a state restore from replacing it)."""
    out = run_fresh("tests.pythonfmu_tasks:log_delivery", str(plain))
    assert out["same_list"] and out["queue_type"] == "list"
    assert out["status"] == 0
    assert out["delivered"] == [(1, "one message")] and out["left"] == 0
    assert out["after_rebinding"] == []   # a new list is never read


def test_the_unit_is_constructed_with_the_resources_directory_as_a_path(plain):
    """_register_fast_path finds the shim as ``<resources>/../binaries/linux64/
    <class>.so``: PythonFMU passes the extracted resources folder as a plain path (not
    the file:// URI the host gave) and the class is the model identifier."""
    out = run_fresh("tests.pythonfmu_tasks:constructor_arguments", str(plain))
    assert out["resources"] == f"{out['extracted']}/resources"
    assert out["instance_name"] == "inst" and not out["visible"]
    assert out["class"] == "Tyre"


def test_exceptions_are_fatal_and_a_false_step_is_discard(plain):
    """_fast_step answers as PythonFMU would: a raised step is fmi2Fatal with the
    exception in a "Fatal py exception encountered" message (cosim/slave.py strips that
    prefix), a step that returns False is fmi2Discard. PythonFMU clears every exception,
    a KeyboardInterrupt too: an interrupt in a call PythonFMU serves is lost to the host
    (docs/interop.md), the shim hands back only those of its own calls."""
    out = run_fresh("tests.pythonfmu_tasks:exceptions", str(plain))
    assert out["raise"]["status"] == 4
    assert any(m.startswith("Fatal py exception encountered: [doStep]") and
               "the unit's own error" in m for _, m in out["raise"]["messages"])
    assert out["refuse"]["status"] == 2
    assert out["interrupt"]["status"] == 4   # and the child went on: nothing left set
    assert any("KeyboardInterrupt" in m for _, m in out["interrupt"]["messages"])


def test_fmi2slave_attributes_are_reserved_and_log_queue_is_a_list():
    """A unit variable may not take an attribute name of Fmi2Slave's (``_RESERVED``):
    a new attribute in a new release would be overwritten by a variable of that name."""
    from pythonfmu import Fmi2Slave
    from pythonfmu.enums import Fmi2Status

    from fmus.base import _RESERVED

    class Bare(Fmi2Slave):
        def do_step(self, current_time, step_size):
            return True
    slave = Bare(instance_name="x", resources=None)
    assert set(vars(slave)) <= _RESERVED
    assert slave._get_log_queue() is slave.log_queue == []
    slave.log("m", Fmi2Status.warning)
    msg = slave.log_queue[0]   # what PythonFMU's C++ reads of a message
    assert (int(msg.status), msg.category, msg.msg) == (1, "logStatusWarning", "m")


def test_fmi2status_values_are_the_fmi_status_codes():
    """_fast_step returns ``int(Fmi2Status.x)`` and the shim returns it as fmi2Status
    (fmi2FunctionTypes.h: fmi2OK = 0 ... fmi2Fatal = 4; 0.7.0 has no pending)."""
    from pythonfmu.enums import Fmi2Status

    assert [(s.name, int(s)) for s in Fmi2Status] == [
        ("ok", 0), ("warning", 1), ("discard", 2), ("error", 3), ("fatal", 4)]


def test_a_unit_registers_inside_fmi2instantiate_on_the_calling_thread(shimmed):
    """The shim keeps the registration in a thread-local slot and takes it when the
    real fmi2Instantiate returns: PythonFMU must construct the unit synchronously, on
    the thread that called fmi2Instantiate (here not the main one)."""
    out = run_fresh("tests.pythonfmu_tasks:registers_on_any_thread", str(shimmed))
    assert out["z_r"] == [0.01]
    assert out["calls"] == {"get_real": 0, "set_real": 0, "_fast_step": 0}
