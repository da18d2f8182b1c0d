"""The floor of any fmpy-based master: a hand-written fixed-step loop over the FMUs.

Set-up reuses the project's SSP reader, connection resolver and dependency schedule
(``cosim.ssp``, ``cosim.resolve``, ``cosim.graph``), so this loop does exactly the
master's work per step: the same micro-ticks, the same components stepping, the same
batched gets and sets in the same order, the same recorded columns. What it leaves out
is every layer of the master: per step it is a flat list of tuples, raw
``fmi2DoStep``/``fmi2GetReal``/``fmi2SetReal`` entry points of the library
:class:`fmpy.fmi2.FMU2Slave` loaded, without ctypes argument conversion
(``cosim.slave.raw_functions``), on cached ctypes pointers into one NumPy value
vector, the vector's ``take`` to gather inputs, and an inline status check.

Run as ``python -m benchmarks.minimal_loop SYSTEM.ssd|.ssp --stop 20`` (prints a JSON
line), or use :func:`run` in a process of its own (PythonFMU FMUs share the
interpreter's ``sys.modules``).
"""
from __future__ import annotations

import argparse
import ctypes
import json
import math
import shutil
import tempfile
import time
from fractions import Fraction

import numpy as np

_DBL = ctypes.POINTER(ctypes.c_double)
_INT = ctypes.POINTER(ctypes.c_int)
_UINT = ctypes.POINTER(ctypes.c_uint)
_NP = {"Real": np.float64, "Integer": np.int32, "Enumeration": np.int32, "Boolean": np.int32}
_FN = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean"}


class LoopError(RuntimeError):
    """An FMU returned error or fatal, or the system is outside what this loop runs."""


def _ptr(array):
    return array.ctypes.data_as(_DBL if array.dtype == np.float64 else _INT)


class MinimalLoop:
    """The system of ``path`` set up for a fixed-step run with base step ``step`` (s)."""

    def __init__(self, path, step=None):
        from cosim import graph, resolve, ssp

        self.system = ssp.read(path)
        report = resolve.resolve(self.system)
        report.raise_if_errors()
        self.models = report.models
        self.step = float(step if step is not None else self.system.step)
        self.conns = [c for c in report.connections if c.start[0] and c.end[0]]
        self.record = [(c, v.name) for c, md in self.models.items()
                       for v in md.by_causality("output") if v.type in _NP]
        ft = {c: md.feedthrough for c, md in self.models.items()}
        g = graph.build(ft, [(c.start, c.end) for c in self.conns], self.record)
        self.schedule = graph.schedule(g, list(self.system.components))
        if any(isinstance(op, graph.Loop) for op in self.schedule):
            raise LoopError("the minimal loop does not iterate algebraic loops")
        self._rates()
        self._load()
        self._allocate()

    # -- set-up ----------------------------------------------------------------------
    def _rates(self):
        rates = {n: Fraction(c.rate) for n, c in self.system.components.items()}
        self.ticks_per_step = math.lcm(*(r.denominator for r in rates.values()))
        self.period = {n: int(r * self.ticks_per_step) for n, r in rates.items()}
        self.cycle = math.lcm(*self.period.values())

    def _load(self):
        import fmpy
        from fmpy.fmi2 import FMU2Slave

        from cosim.slave import raw_functions

        self.dirs, self.fmus, self.raw, self.c = {}, {}, {}, {}
        for name in self.system.components:
            md = self.models[name]
            if md.path not in self.dirs:
                self.dirs[md.path] = fmpy.extract(str(md.path), tempfile.mkdtemp(prefix="minloop_"))
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.dirs[md.path],
                            modelIdentifier=md.model_identifier, instanceName=name)
            fmu.instantiate()
            self.fmus[name] = fmu
            self.raw[name] = raw_functions(fmu.dll)
            self.c[name] = ctypes.c_void_p(fmu.component)

    def _allocate(self):
        self.slot = {}
        for op in self.schedule:
            if op.kind == "get":
                for var in op.variables:
                    self.slot[(op.component, var)] = len(self.slot)
        for key in self.record:
            self.slot.setdefault(key, len(self.slot))
        self.y = np.zeros(len(self.slot))
        self.source = {c.end: c for c in self.conns}
        self.rec_idx = np.array([self.slot[r] for r in self.record], dtype=np.intp)
        self._keep = []  # arrays whose ctypes pointers are cached: keep them alive

    def _op(self, op):
        """One scheduled get/set as flat tuples ``(fn, c, vr, n, ptr, src, buf, fac, off, dst)``."""
        fmu, md = self.fmus[op.component], self.models[op.component]
        out = []
        by_type = {}
        for var in op.variables:
            by_type.setdefault(md.variables[var].type, []).append(var)
        for type_, names in by_type.items():
            vr = np.array([md.variables[v].value_reference for v in names], dtype=np.uint32)
            buf = np.zeros(len(names), dtype=_NP[type_])
            fn = self.raw[op.component][f"fmi2{'Get' if op.kind == 'get' else 'Set'}{_FN[type_]}"]
            src = fac = off = dst = None
            if op.kind == "get":
                dst = np.array([self.slot[(op.component, v)] for v in names], dtype=np.intp)
                if type_ == "Real" and np.all(np.diff(dst) == 1):
                    buf, dst = self.y[dst[0]:dst[-1] + 1], None  # get straight into y
            else:
                conns = [self.source[(op.component, v)] for v in names]
                src = np.array([self.slot[c.start] for c in conns], dtype=np.intp)
                fac = np.array([c.factor for c in conns])
                off = np.array([c.offset for c in conns])
                if type_ == "Real" and np.all(fac == 1.0) and np.all(off == 0.0):
                    fac = off = None
            self._keep += [vr, buf]
            out.append((fn, self.c[op.component], vr.ctypes.data_as(_UINT),
                        ctypes.c_size_t(len(names)), _ptr(buf),
                        src, buf, fac, off, dst))
        return out

    def _ops(self, active):
        return [t for op in self.schedule if op.component in active for t in self._op(op)]

    # -- run -------------------------------------------------------------------------
    def _initialize(self, stop):
        for name, comp in self.system.components.items():
            fmu, md = self.fmus[name], self.models[name]
            for var, value in comp.parameters.items():
                if var not in md.variables:
                    continue
                v = md.variables[var]
                {"Real": fmu.setReal, "Integer": fmu.setInteger, "Enumeration": fmu.setInteger,
                 "Boolean": fmu.setBoolean, "String": fmu.setString}[v.type]([v.value_reference], [value])
            fmu.setupExperiment(startTime=0.0, stopTime=stop)
        full = self._ops(set(self.fmus))
        for fmu in self.fmus.values():
            fmu.enterInitializationMode()
        _exchange(full, self.y)
        for fmu in self.fmus.values():
            fmu.exitInitializationMode()
        _exchange(full, self.y)

    def run(self, stop):
        """Run from 0 to ``stop`` (a whole number of base steps); return the recorded rows.

        Returns
        -------
        ndarray, shape (n_steps + 1, 1 + n_columns)
            Time and :attr:`record` columns at every base communication point.
        """
        n = stop / self.step
        if abs(n - round(n)) > 1e-9 * n:
            raise LoopError(f"stop {stop} s is not a whole number of {self.step} s steps")
        self._initialize(stop)
        delta = self.step / self.ticks_per_step
        phases = []
        for r in range(self.cycle):
            due = [c for c, p in self.period.items() if (r + 1) % p == 0]
            steppers = [(self.raw[c]["fmi2DoStep"], self.c[c], self.period[c]) for c in due]
            phases.append((steppers, self._ops(set(due))))
        rows = np.empty((round(n) + 1, 1 + len(self.record)))
        rows[0, 0] = 0.0
        self.y.take(self.rec_idx, out=rows[0, 1:])
        _loop(phases, self.y, rows, self.rec_idx, delta, round(n) * self.ticks_per_step,
              self.ticks_per_step, self.cycle)
        for fmu in self.fmus.values():
            fmu.terminate()
        return rows

    def free(self):
        for fmu in self.fmus.values():
            fmu.freeInstance()
            fmu.freeLibrary()
        for d in self.dirs.values():
            shutil.rmtree(d, ignore_errors=True)
        self.fmus, self.dirs = {}, {}


def _exchange(ops, y):
    take = y.take
    for fn, c, vr, n, ptr, src, buf, fac, off, dst in ops:
        if src is not None:
            take(src, out=buf) if fac is None else np.copyto(
                buf, take(src) * fac + off, casting="unsafe")
        if fn(c, vr, n, ptr) > 1:
            raise LoopError(f"{fn.__name__} failed")
        if dst is not None:
            y[dst] = buf


def _loop(phases, y, rows, rec_idx, delta, ticks, per_step, cycle):
    """The hot loop: micro-ticks, steps of the due FMUs, their exchange, the record."""
    take, double = y.take, ctypes.c_double
    for m in range(ticks):
        steppers, ops = phases[m % cycle]
        for do_step, c, p in steppers:
            if do_step(c, double((m + 1 - p) * delta), double(p * delta), 1) > 1:
                raise LoopError(f"fmi2DoStep failed at t = {(m + 1 - p) * delta:.9g} s")
        for fn, c, vr, n, ptr, src, buf, fac, off, dst in ops:
            if src is not None:
                if fac is None:
                    take(src, out=buf)
                else:
                    np.copyto(buf, take(src) * fac + off, casting="unsafe")
            if fn(c, vr, n, ptr) > 1:
                raise LoopError(f"FMI get/set failed at t = {(m + 1) * delta:.9g} s")
            if dst is not None:
                y[dst] = buf
        if (m + 1) % per_step == 0:
            row = rows[(m + 1) // per_step]
            row[0] = (m + 1) * delta
            take(rec_idx, out=row[1:])


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.minimal_loop", description=__doc__.split("\n")[0])
    ap.add_argument("system")
    ap.add_argument("--stop", type=float, required=True)
    ap.add_argument("--step", type=float)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    loop = MinimalLoop(args.system, args.step)
    t1 = time.perf_counter()
    rows = loop.run(args.stop)
    t2 = time.perf_counter()
    loop.free()
    print(json.dumps({"setup": t1 - t0, "run": t2 - t1, "rows": len(rows),
                      "final": dict(zip(["time", *(f"{c}.{v}" for c, v in loop.record)],
                                        map(float, rows[-1])))}))


if __name__ == "__main__":
    main()
