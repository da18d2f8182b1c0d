"""Functions the FMU tests run in fresh processes (``tests.fresh.run_fresh``).

Every function loads FMUs through fmpy, so it must run in a child interpreter: this
module imports neither ``models`` nor ``fmus`` (a PythonFMU FMU shares ``sys.modules``
with its host). Arguments and results are plain picklable values.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path


ROOT = Path(__file__).resolve().parent.parent
FOREIGN = Path(__file__).resolve().parent / "foreign"


def build(out_dir):
    """Build every FMU with ``python -m fmus.build --out out_dir``; return the paths."""
    proc = subprocess.run([sys.executable, "-m", "fmus.build", "--out", str(out_dir)],
                          cwd=str(ROOT), capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
        raise RuntimeError(f"fmus.build failed:\n{proc.stderr[-3000:]}")
    return [Path(line) for line in proc.stdout.split()]


class Instance:
    """One FMU instance through fmpy, addressed by variable names."""

    def __init__(self, fmu, name="inst", start=None, start_time=0.0):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        self.dir = extract(str(fmu))
        self.md = read_model_description(self.dir)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        self.set(**(start or {}))
        self.fmu.exitInitializationMode()
        self.t = start_time

    def set(self, **values):
        for name, value in values.items():
            v = self.vars[name]
            if v.type == "Real":
                self.fmu.setReal([v.valueReference], [float(value)])
            elif v.type == "Integer":
                self.fmu.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                self.fmu.setBoolean([v.valueReference], [bool(value)])
            else:
                self.fmu.setString([v.valueReference], [str(value)])

    def get(self, *names):
        out = []
        for name in names:
            v = self.vars[name]
            getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger,
                      "Boolean": self.fmu.getBoolean, "String": self.fmu.getString}[v.type]
            out.append(getter([v.valueReference])[0])
        return out

    def step(self, h):
        self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
        self.t += h

    def outputs(self):
        return [v.name for v in self.md.modelVariables if v.causality == "output"]

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def simulate(fmu, h, stop, start_values=None):
    """``fmpy.simulate_fmu`` with ``output_interval=h``: (names, rows) of the outputs."""
    import fmpy
    r = fmpy.simulate_fmu(str(fmu), stop_time=stop, step_size=h, output_interval=h,
                          start_values=start_values or {})
    return list(r.dtype.names), [tuple(float(x) for x in row) for row in r]


def probe_feedthrough(fmu, start=None):
    """Which outputs change, at the same instant, when each input is moved.

    Returns ``{input: [outputs that changed]}`` after one step (so state outputs are not
    all zero), moving one input at a time without stepping.
    """
    inst = Instance(fmu, start=start)
    inputs = [v.name for v in inst.md.modelVariables if v.causality == "input"]
    inst.step(1e-3)
    outs = inst.outputs()
    result = {}
    for name in inputs:
        v = inst.vars[name]
        before = inst.get(*outs)
        old = inst.get(name)[0]
        new = (not old) if v.type == "Boolean" else old * 1.5 + 0.37
        inst.set(**{name: new})
        after = inst.get(*outs)
        inst.set(**{name: old})
        result[name] = [o for o, a, b in zip(outs, after, before) if a != b]
    inst.close()
    return result


def save_restore(fmu, start, inputs, h, n_before, n_after, serialize=False):
    """Step, save the FMU state, step, restore, step again: the two output traces.

    ``inputs(k)`` is replaced by a list of dicts, one per step after the save (the same
    inputs are replayed after the restore).
    """
    inst = Instance(fmu, start=start)
    outs = inst.outputs()
    for k in range(n_before):
        inst.set(**inputs[k % len(inputs)])
        inst.step(h)
    state = inst.fmu.getFMUstate()
    if serialize:
        state = inst.fmu.deSerializeFMUstate(inst.fmu.serializeFMUstate(state))
    t_saved = inst.t
    traces = []
    for _ in range(2):
        inst.fmu.setFMUstate(state)
        inst.t = t_saved
        trace = []
        for k in range(n_after):
            inst.set(**inputs[(n_before + k) % len(inputs)])
            inst.step(h)
            trace.append(inst.get(*outs))
        traces.append(trace)
    inst.fmu.freeFMUstate(state)
    inst.close()
    return traces


def run_inputs(fmu, start, schedule, h, stop, names, ramps=None):
    """Run with piecewise-constant inputs ``schedule`` = [(t_from, {input: value})].

    ``ramps`` = {input: (value at 0, slope)} sets those inputs to ``value + slope·t``
    at every communication point t (a deflection moving at a constant rate, say).
    Returns (times, rows of ``names``), sampled at every communication point.
    """
    inst = Instance(fmu, start=start)
    n = int(round(stop / h))
    times, rows = [0.0], [inst.get(*names)]
    for k in range(n):
        t = k * h
        for t_from, values in schedule:
            if t >= t_from - 1e-12:
                inst.set(**values)
        inst.set(**{name: v0 + slope * t for name, (v0, slope) in (ramps or {}).items()})
        inst.step(h)
        times.append((k + 1) * h)
        rows.append(inst.get(*names))
    inst.close()
    return times, rows


def initial_values(fmu, start, names):
    """Values of ``names`` right after initialization (no step)."""
    inst = Instance(fmu, start=start)
    values = inst.get(*names)
    inst.close()
    return values


def two_instances(fmu, start_a, start_b, inputs, h, n, names):
    """Two instances of one FMU stepped alternately in one process."""
    a, b = Instance(fmu, "a", start_a), Instance(fmu, "b", start_b)
    ra, rb = [], []
    for _ in range(n):
        for inst, rows in ((a, ra), (b, rb)):
            inst.set(**inputs)
            inst.step(h)
            rows.append(inst.get(*names))
    a.close()
    b.close()
    return ra, rb


def build_foreign(out_dir):
    """Build the foreign PythonFMU FMU (tests/foreign/model.py + its ``models``)."""
    from pythonfmu.builder import FmuBuilder
    path = FmuBuilder.build_FMU(FOREIGN / "model.py", dest=str(out_dir),
                                project_files=[FOREIGN / "models"])
    return str(path)


def foreign_and_ours(foreign_fmu, our_fmu, ours_first):
    """Load the foreign FMU and our Tyre in one process, in either order.

    The repository is taken off ``sys.path`` first, so neither FMU can borrow a
    ``models`` package from it. Returns the foreign gain output, our tyre force, and
    the top-level ``models``'s file after both loaded.
    """
    sys.path[:] = [p for p in sys.path
                   if p not in ("", ".") and Path(p).resolve() != ROOT]
    for mod in [m for m in sys.modules if m == "models" or m.startswith("models.")]:
        del sys.modules[mod]
    order = [("ours", our_fmu), ("foreign", foreign_fmu)]
    if not ours_first:
        order.reverse()
    insts = {}
    for key, fmu in order:
        if key == "ours":
            insts[key] = Instance(fmu, "ours", start={"kt": 2.0e5, "z_r": 0.01})
        else:
            insts[key] = Instance(fmu, "foreign", start={"u": 3.0})
    for inst in insts.values():
        inst.step(1e-3)
    y = insts["foreign"].get("y")[0]
    F = insts["ours"].get("F_tyre")[0]
    top = sys.modules.get("models")
    where = getattr(top, "__file__", None) if top is not None else None
    for inst in insts.values():
        inst.close()
    return y, F, where, sorted(m for m in sys.modules if m == "fmus" or m.startswith("fmus."))


def build_once(base):
    """Build into ``base/fmus`` once per pytest session (worker); return the dir."""
    out = Path(base) / "fmus"
    done = out / ".done"
    if not done.exists():
        build(out)
        done.touch()
    return out


def batch(calls):
    """Run several tasks of this module in one child: ``[(name, args, kwargs)]``."""
    return [globals()[name](*args, **kwargs) for name, args, kwargs in calls]


def run_system(components, stop=0.01, step=1e-3, params=None, record=None, connect=(),
               cwd=None):
    """Run ``components`` = {name: (fmu, parameters)} with the project's master.

    ``connect`` lists ``(start, end)`` pairs; ``cwd`` is the directory to run in (for
    relative file parameters). Returns ``("ok", {column: list})`` or ``("error",
    message)`` for a ``CosimError``.
    """
    import os
    import warnings

    import cosim
    from cosim.errors import CosimError

    s = cosim.System("probe")
    for name, (fmu, parameters) in components.items():
        s.add_component(name, fmu, parameters=parameters)
    for start, end in connect:
        s.connect(start, end)
    old = os.getcwd()
    if cwd is not None:
        os.chdir(cwd)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = cosim.simulate(s, stop=stop, step=step, params=params, record=record)
        return "ok", {c: [float(x) for x in res[c]] for c in res.columns}
    except CosimError as exc:
        return "error", str(exc)
    finally:
        os.chdir(old)


def refusals(fmu, values):
    """For each ``{parameter: value}`` in ``values`` (Reals), the error the unit itself
    gives when a host sets them and initializes it (None if it took them): through the
    slave layer alone, since the master's check refuses a value that is not finite
    before any FMU sees it, and other hosts (fmpy, libcosim, ecos) do not."""
    from cosim import modeldesc
    from cosim.errors import SimulationError
    from cosim.slave import FmpySlave

    md = modeldesc.read(fmu)
    out = []
    for parameters in values:
        slave = FmpySlave("u", md)
        try:
            slave.instantiate()
            slave.setup_experiment(0.0, 0.01)
            for name, value in parameters.items():
                batch = slave.batch("Real", [md.variables[name].value_reference])
                batch.values[0] = value
                slave.set(batch)
            slave.enter_initialization_mode()
            outputs = [v.value_reference for v in md.by_causality("output") if v.type == "Real"]
            slave.get(slave.batch("Real", outputs))   # as the master's first exchange does
            slave.exit_initialization_mode()
            slave.do_step(0.0, 1e-3)
            out.append(None)
        except SimulationError as exc:
            out.append(str(exc))
        finally:
            slave.free()
    return out


def run_ssd(ssd, params, stop=0.01):
    """Run the system file ``ssd`` with ``params`` overrides: as :func:`run_system`."""
    import warnings

    import cosim
    from cosim.errors import CosimError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = cosim.simulate(ssd, stop=stop, params=params)
        return "ok", {c: [float(x) for x in res[c]] for c in res.columns}
    except CosimError as exc:
        return "error", str(exc)


def compiled_on_instantiate(fmu):
    """Instantiate ``fmu`` and report which of its bundled modules Python compiled.

    Counts ``SourceLoader.source_to_code`` calls (what an import does when no valid
    bytecode is found) on files inside the extracted FMU, and the modules imported
    from it.
    """
    import importlib._bootstrap_external as bootstrap
    import sys

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    d = str(extract(str(fmu)))
    compiled = []
    original = bootstrap.SourceLoader.source_to_code

    def counting(self, data, path, **kwargs):
        if str(path).startswith(d):
            compiled.append(str(path)[len(d):])
        return original(self, data, path, **kwargs)
    bootstrap.SourceLoader.source_to_code = counting
    md = read_model_description(d)
    f = FMU2Slave(guid=md.guid, unzipDirectory=d,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    f.instantiate()
    imported = [m for m in sys.modules.values()
                if str(getattr(m, "__file__", "") or "").startswith(d)]
    f.freeInstance()
    shutil.rmtree(d, ignore_errors=True)
    return {"compiled": compiled, "imported": len(imported)}
