"""Child-process tasks for ``tests/test_pythonfmu_contract.py``: what PythonFMU 0.7.0's
C++ library does with our units, observed from outside.

Each task loads an FMU through fmpy (in a fresh interpreter, as every FMU test does),
patches methods of the unit's class (PythonFMU looks every method up by name at each
call, so a patched method sees the call), drives raw FMI calls and returns plain values.
Like the other task modules this one imports neither ``models`` nor ``fmus``.
"""
from __future__ import annotations

import ctypes
import gc
import shutil
import sys
import threading
from pathlib import Path

from tests.fastpath_tasks import Counted

#: The unit's methods PythonFMU calls, by the FMI function that calls them.
METHODS = ("__init__", "setup_experiment", "enter_initialization_mode",
           "exit_initialization_mode", "do_step", "terminate", "get_real", "get_integer",
           "get_boolean", "get_string", "set_real", "set_integer", "set_boolean",
           "set_string", "_get_fmu_state", "_set_fmu_state")
STATIC = ("_fmu_state_to_bytes", "_fmu_state_from_bytes")


def exported(library, names):
    """Which of ``names`` ``library`` exports; then call its finalizePythonInterpreter
    with no instance made (the shim calls it at exit): it must return."""
    lib = ctypes.CDLL(str(library))
    found = {n: hasattr(lib, n) for n in names}
    lib.finalizePythonInterpreter.restype = None
    lib.finalizePythonInterpreter()
    return found


def _instance(u):
    """The live Python instance of the unit behind ``u`` (a :class:`Counted`)."""
    cls = u.cls
    live = [o for o in gc.get_objects() if type(o) is cls]
    assert len(live) == 1, live
    return live[0]


def _counted(fmu):
    """A :class:`Counted` instance, with ``cls`` its unit's class."""
    u = Counted(fmu)
    entry = (Path(u.dir) / "resources" / "slavemodule.txt").read_text().strip()
    u.cls = getattr(sys.modules[entry], u.md.coSimulation.modelIdentifier)
    return u


def _free(u):
    u.fmu.freeInstance()
    shutil.rmtree(u.dir, ignore_errors=True)


def method_calls(fmu):
    """Each FMI call, with the unit's methods it reached: ``{call: [method, ...]}``.

    Also ``"same_state"``: whether fmi2SetFMUstate handed ``_set_fmu_state`` the very
    object ``_get_fmu_state`` returned for fmi2GetFMUstate, and ``"new_instance"``:
    whether fmi2Reset made a new Python instance.
    """
    u = _counted(fmu)
    cls, log, seen = u.cls, [], {}
    for name in METHODS:
        original = getattr(cls, name)

        def wrapped(self, *args, _original=original, _name=name, **kwargs):
            log.append(_name)
            seen.setdefault(_name, []).append((id(self), [id(a) for a in args]))
            result = _original(self, *args, **kwargs)
            if _name == "_get_fmu_state":
                seen["state"] = id(result)
            return result
        setattr(cls, name, wrapped)
    for name in STATIC:
        original = getattr(cls, name)

        def wrapped_static(*args, _original=original, _name=name):
            log.append(_name)
            return _original(*args)
        setattr(cls, name, staticmethod(wrapped_static))
    f, out = u.fmu, {}

    def record(call, fn, *args):
        del log[:]
        result = fn(*args)
        out[call] = list(log)
        return result
    record("fmi2SetupExperiment", f.setupExperiment, None, 0.0)
    record("fmi2EnterInitializationMode", f.enterInitializationMode)
    record("fmi2ExitInitializationMode", f.exitInitializationMode)
    record("fmi2DoStep", f.doStep, 0.0, 1e-3)
    for kind in ("Real", "Integer", "Boolean", "String"):
        record(f"fmi2Get{kind}", getattr(f, f"get{kind}"), [])
        record(f"fmi2Set{kind}", getattr(f, f"set{kind}"), [], [])
    state = record("fmi2GetFMUstate", f.getFMUstate)
    record("fmi2SetFMUstate", f.setFMUstate, state)
    out["same_state"] = seen["_set_fmu_state"][-1][1] == [seen["state"]]
    data = record("fmi2SerializeFMUstate", f.serializeFMUstate, state)
    record("fmi2DeSerializeFMUstate", f.deSerializeFMUstate, data)
    record("fmi2Terminate", f.terminate)
    before = id(_instance(u))
    record("fmi2Reset", f.reset)
    out["new_instance"] = id(_instance(u)) != before
    _free(u)
    return out


def log_delivery(fmu):
    """What an empty fmi2GetReal delivers of the unit's log queue, and from which list.

    Returns ``same_list``: ``_get_log_queue()`` is ``log_queue``; ``delivered``: the
    messages the host's logger got for a message logged, then an empty get;
    ``left``: the queue's length after it; ``after_rebinding``: what the logger gets
    when ``log_queue`` is a new list (PythonFMU reads the list it got at instantiation).
    """
    from pythonfmu.enums import Fmi2Status

    u = _counted(fmu)
    inst = _instance(u)
    get = u.fmu.dll["fmi2GetReal"]
    get.restype = ctypes.c_int
    component = ctypes.c_void_p(u.fmu.component)
    out = {"same_list": inst._get_log_queue() is inst.log_queue,
           "queue_type": type(inst.log_queue).__name__}
    inst.log("one message", Fmi2Status.warning)
    out["status"] = get(component, None, ctypes.c_size_t(0), None)
    out["delivered"], out["left"] = list(u.messages), len(inst.log_queue)
    del u.messages[:]
    inst.log_queue = []
    inst.log("to the new list", Fmi2Status.warning)
    get(component, None, ctypes.c_size_t(0), None)
    out["after_rebinding"] = list(u.messages)
    _free(u)
    return out


def constructor_arguments(fmu):
    """The keyword arguments PythonFMU constructs the unit with, as the unit sees them."""
    u = _counted(fmu)
    inst = _instance(u)
    out = {"instance_name": inst.instance_name, "resources": inst.resources,
           "visible": inst.visible, "class": type(inst).__name__,
           "extracted": str(u.dir)}
    _free(u)
    return out


def exceptions(fmu):
    """The status and message PythonFMU gives for what a unit's method does: raise a
    ValueError in do_step; return False from do_step; raise KeyboardInterrupt in
    get_boolean (and whether Python is left with an exception set afterwards)."""
    out = {}

    def raising(exc):
        def method(self, *args):
            raise exc
        return method
    for case, method, replacement in (
            ("raise", "do_step", raising(ValueError("Tyre: the unit's own error"))),
            ("refuse", "do_step", lambda self, t, h: False),
            ("interrupt", "get_boolean", raising(KeyboardInterrupt()))):
        u = _counted(fmu)
        f = u.fmu
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        original = getattr(u.cls, method)
        setattr(u.cls, method, replacement)
        component = ctypes.c_void_p(f.component)
        if method == "do_step":
            fn = f.dll["fmi2DoStep"]
            fn.restype = ctypes.c_int
            status = fn(component, ctypes.c_double(0.0), ctypes.c_double(1e-3), 1)
        else:
            fn = f.dll["fmi2GetBoolean"]
            fn.restype = ctypes.c_int
            status = fn(component, (ctypes.c_uint * 1)(0), ctypes.c_size_t(1),
                        (ctypes.c_int * 1)())
        setattr(u.cls, method, original)
        out[case] = {"status": status, "messages": list(u.messages)}
    return out


def registers_on_any_thread(fmu):
    """Instantiate, set an input and read it on a thread of its own: the calls that
    reached Python (none, if the unit's registration during fmi2Instantiate reached the
    shim on that thread)."""
    result = {}

    def run():
        u = _counted(fmu)
        f = u.fmu
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        u.set(z_r=0.01)
        result["z_r"] = u.get("z_r")
        result["calls"] = u.counts()
        _free(u)
    t = threading.Thread(target=run)
    t.start()
    t.join()
    return result
