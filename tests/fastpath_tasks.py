"""Child-process tasks for the shim's fast path (``tests/test_fmus_fastpath.py``).

The shim of our builds answers ``fmi2GetReal``/``fmi2SetReal`` from the unit's value
array (``fmus/shim/shim.c``, ``fmus/base.py``). These tasks load an FMU through fmpy,
count the calls that reach PythonFMU's Python side (``get_real``/``set_real`` of the
unit's class, looked up by name on every call, so patching the class counts them), and
return plain values for the test to check against closed forms and against a build
without the shim. Like the other task modules this one imports neither ``models`` nor
``fmus``.
"""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


class Counted:
    """One FMU instance, with the Python get/set calls of its class counted."""

    def __init__(self, fmu, name="inst"):
        self.dir = extract(str(fmu))
        self.md = read_model_description(self.dir)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(loggingOn=True, callbacks=self._callbacks())
        entry = (Path(self.dir) / "resources" / "slavemodule.txt").read_text().strip()
        cls = getattr(sys.modules[entry], self.md.coSimulation.modelIdentifier)
        self.calls = {"get_real": 0, "set_real": 0, "_fast_step": 0}
        for method in self.calls:
            original = getattr(cls, method)

            def counted(slave, *args, _original=original, _name=method):
                self.calls[_name] += 1
                return _original(slave, *args)
            setattr(cls, method, counted)

    def _callbacks(self):
        from fmpy.fmi2 import (defaultCallbacks, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE)

        def logger(_env, _name, status, _category, message):
            self.messages.append((int(status), message.decode("utf-8", "replace")))
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        self._keep = cb
        return cb

    def get(self, *names):
        return [float(x) for x in self.fmu.getReal([self.vr[n] for n in names])]

    def set(self, **values):
        self.fmu.setReal([self.vr[n] for n in values], [float(v) for v in values.values()])

    def counts(self):
        return dict(self.calls)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def quarter_car(fmu):
    """Drive a QuarterCar through sets, steps and gets; count what reaches Python.

    Returns
    -------
    dict
        ``after_*``: the call counts after each phase; ``states``/``accel``: values
        read, for the test's closed form of eq (1)-(2); ``params``: the parameters.
    """
    u = Counted(fmu)
    out = {}
    f = u.fmu
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    u.set(Ms=400.0)                       # a parameter: PythonFMU's path always
    out["after_param"] = u.counts()
    f.exitInitializationMode()
    out["params"] = dict(zip(("Ms", "Mu", "ks", "bs"), u.get("Ms", "Mu", "ks", "bs")))
    u.set(F_tyre=1500.0, F_act=-300.0)    # inputs
    out["after_inputs"] = u.counts()
    for k in range(20):
        f.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
    out["after_steps"] = u.counts()
    out["last_successful_time"] = _last_successful_time(f)
    out["states"] = u.get("z_s", "v_s", "z_u", "v_u", "defl", "defl_rate")
    out["after_state_gets"] = u.counts()
    u.set(F_tyre=-800.0, F_act=250.0)     # new inputs: the accelerations feed through
    out["accel"] = u.get("a_s", "a_u")
    out["states_again"] = u.get("z_s", "v_s", "z_u", "v_u")
    out["after_feedthrough"] = u.counts()
    state = f.getFMUstate()
    f.doStep(currentCommunicationPoint=0.02, communicationStepSize=1e-3)
    moved = u.get("z_s", "v_s")
    f.setFMUstate(state)                  # restored in place: the fast path reads it
    out["restored"] = u.get("z_s", "v_s", "z_u", "v_u")
    out["moved"] = moved
    f.freeFMUstate(state)
    f.reset()                             # a new Python instance registers again
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    before = u.counts()
    out["after_reset"] = u.get("z_s", "v_s", "Ms")
    u.set(F_tyre=100.0)
    u.get("z_s")
    out["reset_calls"] = {k: u.counts()[k] - before[k] for k in before}
    u.close()
    return out


def failing_sync(fmu):
    """A PressureController whose outputs cannot be computed for the inputs set.

    ``defl`` below ``-h0`` (a chamber with no volume) makes the control law raise; the
    shim's own call of ``_sync`` fails, and the get must go to PythonFMU, which reports
    the error.
    """
    import ctypes

    u = Counted(fmu)
    f = u.fmu
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    ok = u.get("v_reg")
    u.set(defl=-0.25)
    get = f.dll["fmi2GetReal"]   # raw: fmpy's wrapper raises before we see the status
    get.restype = ctypes.c_int
    status = get(ctypes.c_void_p(f.component), (ctypes.c_uint * 1)(u.vr["v_reg"]),
                 ctypes.c_size_t(1), (ctypes.c_double * 1)())
    # fmi2Fatal or fmi2Error: nothing else may be called on the instance now
    shutil.rmtree(u.dir, ignore_errors=True)
    return {"ok": ok, "status": int(status), "calls": u.counts(), "messages": u.messages}


def example_run(ssd, stop, params=None):
    """``cosim.simulate`` of a system: every recorded column as a list of floats."""
    import cosim

    res = cosim.simulate(ssd, stop=stop, params=params)
    return {name: [float(x) for x in res.data[name]] for name in res.data.dtype.names}


def failing_step(fmu):
    """A PneumaticActuator stepped with its chamber squeezed to no volume.

    ``defl`` below ``-h0`` makes the step raise the model's one-line error; returns the
    status of the raw fmi2DoStep and what the host's logger received.
    """
    import ctypes

    u = Counted(fmu)
    f = u.fmu
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    u.set(defl=-0.25)
    step = f.dll["fmi2DoStep"]
    step.restype = ctypes.c_int
    status = step(ctypes.c_void_p(f.component), ctypes.c_double(0.0),
                  ctypes.c_double(1e-3), 1)
    shutil.rmtree(u.dir, ignore_errors=True)
    return {"status": int(status), "messages": u.messages}


def _last_successful_time(f):
    """fmi2GetRealStatus(fmi2LastSuccessfulTime) of an fmpy instance."""
    import ctypes

    from fmpy.fmi2 import fmi2LastSuccessfulTime

    fn = f.dll["fmi2GetRealStatus"]
    fn.restype = ctypes.c_int
    value = ctypes.c_double(float("nan"))
    status = fn(ctypes.c_void_p(f.component), ctypes.c_int(fmi2LastSuccessfulTime),
                ctypes.byref(value))
    return int(status), value.value


def interrupted_cosim(where, argv, at_step=5, exc="SIGINT"):
    """``cosim.cli.main(argv)`` with an interruption at the QuarterCar's ``at_step``-th step.

    ``where="step"``: the QuarterCar FMU's ``advance`` raises it, so it comes up inside
    the unit's ``_fast_step``, under the shim; ``where="sync"``: its
    ``compute_feedthrough`` after that step, inside ``_sync`` (the shim's stale get of
    ``a_s``). ``exc="SIGINT"`` delivers a SIGINT to this process there (Python's handler
    raises KeyboardInterrupt in the code it interrupts), ``exc="exit"`` calls
    ``sys.exit(7)``. ``where="master"``: a SIGINT delivered in the master's own Python
    code at the same time (the CSV recorder's ``observe``), for the master's interrupt
    handling to compare with. Prints what passed through ``_fast_step`` and ``_sync`` as
    the last stdout line; returns the CLI's exit status.
    """
    import signal

    from fmpy.fmi2 import FMU2Slave

    from cosim import cli, observers

    seen, steps = [], [0]

    def interrupt():
        if exc == "exit":
            sys.exit(7)
        signal.raise_signal(signal.SIGINT)

    def watched(name, method):
        def call(self, *args):
            try:
                return method(self, *args)
            except BaseException as e:
                seen.append(f"{name}: {type(e).__name__}")
                raise
        return call

    def patch(cls):
        advance, feedthrough = cls.advance, cls.compute_feedthrough

        def counted_advance(self, t, h):
            steps[0] += 1
            if steps[0] == at_step and where == "step":
                interrupt()
            return advance(self, t, h)

        def interrupted_feedthrough(self):
            if steps[0] == at_step and where == "sync":
                interrupt()
            return feedthrough(self)
        cls.advance, cls.compute_feedthrough = counted_advance, interrupted_feedthrough
        cls._fast_step = watched("_fast_step", cls._fast_step)
        cls._sync = watched("_sync", cls._sync)

    instantiate = FMU2Slave.instantiate

    def instantiate_and_patch(self, *args, **kwargs):
        instantiate(self, *args, **kwargs)
        if self.modelIdentifier == "QuarterCar":
            entry = (Path(self.unzipDirectory) / "resources" / "slavemodule.txt")
            patch(getattr(sys.modules[entry.read_text().strip()], "QuarterCar"))
    FMU2Slave.instantiate = instantiate_and_patch

    observe, observe_block = observers.CsvRecorder.observe, observers.CsvRecorder.observe_block

    def observe_and_interrupt(self, t, values):
        if where == "master" and steps[0] >= at_step:
            signal.raise_signal(signal.SIGINT)
        return observe(self, t, values)

    def observe_block_and_interrupt(self, times, rows):
        if where == "master" and steps[0] >= at_step:
            signal.raise_signal(signal.SIGINT)
        return observe_block(self, times, rows)
    observers.CsvRecorder.observe = observe_and_interrupt
    observers.CsvRecorder.observe_block = observe_block_and_interrupt
    try:
        return cli.main(argv)
    finally:
        print(f"\npassed through: {seen} after {steps[0]} steps", flush=True)


def few_steps(fmu, steps=3):
    """A QuarterCar set, stepped and read: the calls that reached Python, the logger's
    messages and the values read (``z_s``, ``a_s`` after the inputs set last)."""
    u = Counted(fmu)
    f = u.fmu
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    for k in range(steps):
        u.set(F_tyre=1500.0, F_act=-300.0 + 100.0 * k)
        f.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
    values = u.get("z_s", "a_s")
    out = {"calls": u.counts(), "messages": u.messages, "values": values}
    u.close()
    return out
