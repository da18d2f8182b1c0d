"""Life-cycle stress tasks for our FMUs, run in child interpreters (``tests.fresh``).

Each task drives FMUs through instantiate / step / FMU state / terminate / free many
times in one process, the way a long master session or a benchmark does, and returns
what an independent check needs: reference counts of the entry module's dict (PythonFMU
0.7.0 releases one reference to it per fmi2Instantiate that it never took, see
``fmus/build.py``), bit identity of a restored state, and plain results of whole runs.
The test (``tests/test_fmus_lifecycle.py``) runs them under ``PYTHONMALLOC=debug`` and
glibc's ``MALLOC_CHECK_``/``MALLOC_PERTURB_`` so that heap corruption aborts the child,
and checks the child's exit status.

Like ``tests/fmu_tasks.py``, this module imports neither ``models`` nor ``fmus``.
"""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

#: A few units with their inputs for a short run: feedthrough, stateful, ODE, algebraic.
UNITS = ("Tyre", "QuarterCar", "PneumaticActuator", "Reservoir", "PressureController")


class Unit:
    """One extracted FMU: its directory, variables and a factory of fmpy instances."""

    def __init__(self, fmu):
        self.dir = extract(str(fmu))
        self.md = read_model_description(self.dir)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.outputs = [v.valueReference for v in self.md.modelVariables
                        if v.causality == "output" and v.type == "Real"]
        entry = (Path(self.dir) / "resources" / "slavemodule.txt").read_text().strip()
        self.entry = entry

    def new(self, name):
        fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                        modelIdentifier=self.md.coSimulation.modelIdentifier,
                        instanceName=name)
        fmu.instantiate(loggingOn=True)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        return fmu

    def close(self):
        shutil.rmtree(self.dir, ignore_errors=True)


def _dict_refs(entry):
    """References held to the entry module's dict (None before its first import)."""
    module = sys.modules.get(entry)
    return None if module is None else sys.getrefcount(module.__dict__)


def _steps(fmu, vrs, t0, n, h=1e-3):
    out = []
    for k in range(n):
        fmu.doStep(currentCommunicationPoint=t0 + k * h, communicationStepSize=h)
        out.append(fmu.getReal(vrs))
    return out


def churn(fmus, rounds=6, per_unit=3, steps=5):
    """Interleaved instantiate/step/state/free cycles of several FMUs in one process.

    Per round and unit: ``per_unit`` instances live at the same time; each steps, saves
    its state (also serialized and deserialized), steps on, restores and steps again
    (the replay must be bit identical), frees its states, terminates, and the instances
    are freed in an order that changes from round to round. Every third round one
    instance is reset and reused.

    Returns
    -------
    dict
        ``refs``: {unit: [entry dict refcount after each round]}, ``replay_equal``: all
        replays bit identical, ``cycles``: instances made.
    """
    units = {Path(f).stem: Unit(f) for f in fmus}
    refs = {name: [] for name in units}
    equal, cycles = True, 0
    try:
        for r in range(rounds):
            for name, unit in units.items():
                live = [unit.new(f"{name}_{r}_{i}") for i in range(per_unit)]
                cycles += per_unit
                for i, fmu in enumerate(live):
                    _steps(fmu, unit.outputs, 0.0, steps)
                    state = fmu.getFMUstate()
                    blob = fmu.serializeFMUstate(state)
                    copy = fmu.deSerializeFMUstate(blob)
                    first = _steps(fmu, unit.outputs, steps * 1e-3, steps)
                    for saved in (state, copy, state):  # the same state restored twice
                        fmu.setFMUstate(saved)
                        equal &= _steps(fmu, unit.outputs, steps * 1e-3, steps) == first
                    fmu.freeFMUstate(copy)
                    fmu.freeFMUstate(state)
                    if r % 3 == 2 and i == 0:
                        fmu.reset()
                        fmu.setupExperiment(startTime=0.0)
                        fmu.enterInitializationMode()
                        fmu.exitInitializationMode()
                        _steps(fmu, unit.outputs, 0.0, steps)
                    fmu.terminate()
                order = live[r % per_unit:] + live[:r % per_unit]
                for fmu in order:
                    fmu.freeInstance()
                refs[name].append(_dict_refs(unit.entry))
    finally:
        for unit in units.values():
            unit.close()
    return {"refs": refs, "replay_equal": bool(equal), "cycles": cycles}


def fatal_then_continue(fmu, rounds=4):
    """Drive an instance into fmi2Fatal through ``cosim.slave``, then keep working.

    A PressureController with a negative ``C`` fails its parameter check when it
    builds, which PythonFMU reports as fmi2Fatal. The slave must call nothing on that
    instance afterwards (FMI 2.0 2.1.3) and free the rest; new instances of the same
    FMU must keep working in the same process.

    Returns
    -------
    dict
        ``fatal``: the errors seen, ``after``: an output of a healthy instance per round.
    """
    from cosim.errors import SimulationError
    from cosim.modeldesc import read as read_md
    from cosim.slave import FmpySlave

    md = read_md(fmu)
    vr = {n: v.value_reference for n, v in md.variables.items()}
    errors, after = [], []
    for r in range(rounds):
        bad = FmpySlave(f"bad{r}", md)
        good = FmpySlave(f"good{r}", md)
        try:
            for s in (bad, good):
                s.instantiate()
                s.setup_experiment(0.0)
                s.enter_initialization_mode()
            b = bad.batch("Real", [vr["C"]])
            b.values[:] = -1.0
            bad.set(b)
            try:
                bad.exit_initialization_mode()
                bad.do_step(0.0, 1e-3)
            except SimulationError as exc:
                errors.append(str(exc).splitlines()[0])
            good.exit_initialization_mode()
            good.do_step(0.0, 1e-3)
            out = good.batch("Real", [vr["v_reg"]])
            good.get(out)
            after.append(float(out.values[0]))
            try:
                bad.terminate()
            except SimulationError:
                pass
            good.terminate()
        finally:
            bad.free()
            good.free()
            bad.free()  # twice: must be a no-op
    return {"fatal": errors, "after": after}


def simulate_many(systems, repeats=2, stop=0.05):
    """Run every system ``repeats`` times in one process with ``cosim.simulate``.

    Returns
    -------
    list of tuple
        ``(system, rows, last row)`` per run, for the test to compare run to run.
    """
    import cosim

    out = []
    for r in range(repeats):
        for path in systems:
            res = cosim.simulate(path, stop=stop)
            data = res.data
            last = tuple(float(data[c][-1]) for c in data.dtype.names)
            out.append((str(path), len(data), last))
    return out
