"""The C executor: a plan's micro-ticks in C where every call is a raw one (``fastloop.c``).

:class:`CExecutor` runs a :class:`~cosim.plan.Plan` whose phases are nothing but raw
``fmi2DoStep``/``fmi2GetReal``/``fmi2SetReal`` (and Integer/Boolean gets) calls on
FMUs loaded through ctypes (what :class:`cosim.slave.FmpySlave` offers in
:meth:`~cosim.slave.Slave.raw_calls`), Real sets through a unit conversion included:
:func:`pneusim_run_ticks` makes the same calls
in the same order with the same arithmetic as :class:`cosim.executor.PythonExecutor`,
without the 1 µs of Python around each of the 23 calls per step of the pneumatic
quarter car. A failing call comes back with where it happened, and the error the
Python executor would have raised is raised.

The C source is compiled on first use with the system's C compiler (``$CC`` or gcc)
into the cache (:mod:`cosim.cache`: ``$COSIM_CACHE``, else ``<tmp>/cosim-<uid>``),
named by the hash of the source and of this interpreter's ABI, so it is built once per
machine. A library is loaded from there only if that directory and the file are this
user's and writable by nobody else; otherwise it is compiled into a private temporary
directory, removed once the library is loaded.
Before it runs anything, its structs' sizes and field offsets (``pneusim_layout``) are
compared with the ctypes mirrors here: a mismatch refuses the C loop with a warning
naming the field. Without a compiler, with such a mismatch, or with
``COSIM_FASTLOOP=0``, the Python executor runs: the results are the same to the last
bit (``tests/test_fastloop.py``), only slower.
"""
from __future__ import annotations

import ctypes
import os
import warnings
from pathlib import Path

import numpy as np

from . import clib
from .executor import PythonExecutor, fail, non_finite
from .plan import Get, Loop, Set

SOURCE = Path(__file__).with_name("fastloop.c")
_lib = None
_tried = False


class _Stepper(ctypes.Structure):
    _fields_ = [("fn", ctypes.c_void_p), ("c", ctypes.c_void_p), ("period", ctypes.c_longlong),
                ("time", ctypes.c_void_p)]


class _Xfer(ctypes.Structure):
    _fields_ = [("fn", ctypes.c_void_p), ("c", ctypes.c_void_p), ("vr", ctypes.c_void_p),
                ("n", ctypes.c_size_t), ("values", ctypes.c_void_p), ("src", ctypes.c_void_p),
                ("dst", ctypes.c_void_p), ("factor", ctypes.c_void_p),
                ("offset", ctypes.c_void_p), ("watch", ctypes.c_void_p)]


class _Phase(ctypes.Structure):
    _fields_ = [("steppers", ctypes.POINTER(_Stepper)), ("n_steppers", ctypes.c_size_t),
                ("xfers", ctypes.POINTER(_Xfer)), ("n_xfers", ctypes.c_size_t)]


class _Failure(ctypes.Structure):
    _fields_ = [("tick", ctypes.c_longlong), ("kind", ctypes.c_longlong),
                ("index", ctypes.c_longlong), ("status", ctypes.c_longlong)]


class CallTimer(ctypes.Structure):
    """Wall time (s) and count of the FMI calls the C loop made (benchmarks)."""
    _fields_ = [("seconds", ctypes.c_double), ("calls", ctypes.c_longlong)]


class _Layout(ctypes.Structure):
    _fields_ = [("name", ctypes.c_char_p), ("value", ctypes.c_size_t)]


#: the ctypes mirror of each struct of fastloop.c, by its C name
MIRRORS = {"Stepper": _Stepper, "Xfer": _Xfer, "Phase": _Phase, "Failure": _Failure,
           "Timer": CallTimer}


#: Set to a :class:`CallTimer` before a run to have the C loop time its FMI calls (two
#: clock reads per call, about 40 ns; for the master's own share in ``benchmarks``).
TIMER = None


def library():
    """The loaded C loop, compiling it on first use; None if it cannot be had."""
    global _lib, _tried
    if _tried:
        return _lib
    _tried = True
    if os.environ.get("COSIM_FASTLOOP", "1") == "0":
        return None
    lib = clib.compiled(SOURCE, ctypes.PyDLL)  # PyDLL: the GIL stays held (PythonFMU takes it)
    if lib is None:
        return None
    # no argtypes: CExecutor passes ctypes objects made once (a conversion of ten
    # arguments per base step would cost more than the call)
    lib.pneusim_run_ticks.restype = ctypes.c_int
    lib.pneusim_run_steps.restype = ctypes.c_int
    problem = layout_mismatch(lib)
    if problem is not None:
        warnings.warn(f"cosim.fastloop: {problem}; the C loop is not used (the Python "
                      "executor runs, with the same results, slower)", RuntimeWarning,
                      stacklevel=2)
        return None
    _lib = lib
    return _lib


def layout_mismatch(lib, mirrors=None) -> str | None:
    """How the C loop's structs (``pneusim_layout``) differ from their ctypes mirrors
    (:data:`MIRRORS`): the first size or offset that differs, a field on one side
    only; None if they agree."""
    mirrors = MIRRORS if mirrors is None else mirrors
    table = ctypes.POINTER(_Layout)()
    lib.pneusim_layout.restype = ctypes.c_size_t
    n = lib.pneusim_layout(ctypes.byref(table))
    c_side = {table[i].name.decode(): table[i].value for i in range(n)}
    py_side = {}
    for struct, mirror in mirrors.items():
        py_side[struct] = ctypes.sizeof(mirror)
        for field, *_ in mirror._fields_:
            py_side[f"{struct}.{field}"] = getattr(mirror, field).offset
    fields_first = sorted(c_side.keys() | py_side.keys(),
                          key=lambda n: (n.split(".")[0], "." not in n, n))
    for name in fields_first:
        if name not in py_side:
            return f"fastloop.c has {name}, its ctypes mirror in cosim/fastloop.py has not"
        if name not in c_side:
            return f"cosim/fastloop.py has {name}, fastloop.c has not"
        if c_side[name] != py_side[name]:
            what = "size of" if "." not in name else "offset of"
            return (f"the {what} {name} is {c_side[name]} in fastloop.c but "
                    f"{py_side[name]} in its ctypes mirror in cosim/fastloop.py")
    return None


def _address_of(fn) -> int | None:
    """The C address of a ctypes function object; None for anything else (a wrapper)."""
    if not isinstance(fn, ctypes._CFuncPtr):
        return None
    return ctypes.cast(fn, ctypes.c_void_p).value


class CExecutor(PythonExecutor):
    """Runs a plan's micro-ticks in C (initialization and the last exchange in Python).

    Build with :meth:`of`, which returns None when some call of the plan is not a
    raw call the C loop can make, or the C loop cannot be had.
    """

    kind = "C"

    @classmethod
    def of(cls, plan):
        lib = library()
        if lib is None:
            return None
        phases = [_c_phase(ph, plan) for ph in plan.phases]
        if any(ph is None for ph in phases):
            return None
        return cls(plan, lib, phases)

    def __init__(self, plan, lib, phases):
        super().__init__(plan)
        self._fn = lib.pneusim_run_ticks
        self._steps_fn = lib.pneusim_run_steps
        self._keep = []            # every array whose address the structures hold
        self._c_phases = (_Phase * len(phases))()
        for ph, (steppers, xfers, keep) in zip(self._c_phases, phases):
            s_arr = (_Stepper * max(1, len(steppers)))(*steppers)
            x_arr = (_Xfer * max(1, len(xfers)))(*xfers)
            self._keep += [s_arr, x_arr, *keep]
            ph.steppers, ph.n_steppers = s_arr, len(steppers)
            ph.xfers, ph.n_xfers = x_arr, len(xfers)
        self._tick = ctypes.c_longlong(0)
        self._end = ctypes.c_longlong(0)
        self._time = ctypes.c_double(0.0)
        self._failure = _Failure()
        self._args = None   # made at the first run, when t0 is known

    def begin(self, t0):
        super().begin(t0)
        self._time.value = self.time

    def _constants(self):
        """The arguments both C functions share, as ctypes objects made once per run
        (``t0`` does not change within one): phases, cycle, y, tick, t0, delta, time,
        failure, timer."""
        key = (self.t0, TIMER)
        if self._args is None or self._args[0] != key:
            timer = None if TIMER is None else ctypes.byref(TIMER)
            plan = self.plan
            self._args = (key, (ctypes.byref(self._c_phases), ctypes.c_longlong(plan.cycle),
                                ctypes.c_void_p(plan.y.ctypes.data),
                                ctypes.byref(self._tick), ctypes.c_double(self.t0),
                                ctypes.c_double(plan.delta), ctypes.byref(self._time),
                                ctypes.byref(self._failure), timer))
        return self._args[1]

    def run_ticks(self, first, last):
        phases, cyc, y, tick_ref, t0_, delta_, time_ref, failure_ref, timer = \
            self._constants()
        self._tick.value, self._end.value = first, last
        rc = self._fn(phases, cyc, y, tick_ref, self._end, t0_, delta_, time_ref,
                      failure_ref, timer)
        self._returned(rc)

    def run_steps(self, first, times, rows, deadline=None):
        phases, cyc, y, tick_ref, t0_, delta_, time_ref, failure_ref, timer = \
            self._constants()
        plan, done = self.plan, ctypes.c_longlong(0)
        rec = plan.record_idx
        self._tick.value = first
        try:
            rc = self._steps_fn(phases, cyc, y, tick_ref,
                                ctypes.c_longlong(plan.ticks_per_step),
                                ctypes.c_longlong(len(times)), t0_, delta_, time_ref,
                                failure_ref, timer, ctypes.c_void_p(rec.ctypes.data),
                                ctypes.c_size_t(len(rec)), ctypes.c_void_p(times.ctypes.data),
                                ctypes.c_void_p(rows.ctypes.data), ctypes.byref(done),
                                ctypes.c_double(0.0 if deadline is None else deadline))
        finally:  # the steps made, also if an exception comes up as the call returns
            self.tick = self._tick.value
        self._returned(rc)

    def _returned(self, rc):
        """Take the C loop's tick and time; raise what the Python executor would have
        raised for the call that failed, if one did."""
        self.tick = self._tick.value
        if rc == 0:
            self.time = self._time.value
            return
        f = self._failure
        self.time = self.t0 + (f.tick + 1) * self.plan.delta
        phase = self.plan.phases[f.tick % self.plan.cycle]
        if f.kind == 1:
            step = phase.steps[f.index]
            p, delta = step.period, self.plan.delta
            fail(step, f.status, self.t0 + (f.tick + 1 - p) * delta, p * delta)
        if f.kind == 3:
            non_finite(self.plan, phase.calls[f.index], self.time)
        fail(phase.calls[f.index], f.status)


def _c_phase(phase, plan):
    """``(steppers, xfers, arrays to keep)`` of a phase for the C loop; None if some
    call of it is not a raw ctypes call the C loop makes."""
    steppers, xfers, keep = [], [], []
    addresses = {}  # the instances of one FMU share their entry points

    def _address(fn):
        key = id(fn)
        if key not in addresses:
            addresses[key] = (fn, _address_of(fn))
        return addresses[key][1]
    for s in phase.steps:
        addr = None if s.raw is None else _address(s.raw.do_step)
        if addr is None:
            return None
        steppers.append(_Stepper(addr, s.raw.instance.value, s.period,
                                 ctypes.addressof(s.raw.time)))
    for c in phase.calls:
        if isinstance(c, Loop) or c.raw is None:
            return None
        b = c.batch
        conv = None
        if isinstance(c, Get):
            addr, src, dst = _address(c.raw.get[b.type]), None, c.dst
            if dst is not None and b.values.dtype != np.intc:
                return None            # the C loop copies C ints only
        elif isinstance(c, Set) and b.type == "Real":
            addr, src, dst = _address(c.raw.set[b.type]), c.src, None
            conv = c.conversion
        else:
            return None                # a set of Integers or Booleans: cast in Python
        if addr is None:
            return None
        arrays = [None if a is None else np.ascontiguousarray(a, dtype=np.intp)
                  for a in (src, dst)]
        arrays += [None, None] if conv is None else [
            np.ascontiguousarray(a, dtype=np.float64) for a in (conv.factor, conv.offset)]
        keep += [a for a in arrays if a is not None]
        watch = None  # a checked Real get: its values' bytes of plan.watch
        if isinstance(c, Get) and c.check and dst is None:
            watch = plan.watch.ctypes.data + (b.values.ctypes.data - plan.y.ctypes.data) \
                // plan.y.itemsize
        xfers.append(_Xfer(addr, c.raw.instance.value, b.vrs.ctypes.data, len(b),
                           b.values.ctypes.data,
                           *(None if a is None else a.ctypes.data for a in arrays), watch))
    return steppers, xfers, keep
