"""Executors: what runs a :class:`~cosim.plan.Plan`, in Python or in C.

An executor makes the calls of a plan, in its order, with its arithmetic for the
times, and nothing else: the algorithm (:mod:`cosim.algorithm`) decides which
micro-ticks run, ends the run at the stop time and keeps the samples. Two executors
run every plan the same to the last bit (``tests/test_fastloop.py``):

- :class:`PythonExecutor` runs any plan: loops, conversions, slaves without raw
  calls (another process's), raw calls that are Python callables;
- :class:`cosim.fastloop.CExecutor` runs the micro-ticks in C where every call of
  every phase is a raw ctypes call (FMUs loaded in this process) and none is a set
  of Integers or Booleans, and inherits the rest from :class:`PythonExecutor`.

:func:`cosim.algorithm.executor_for` gives the C one where it can run the plan, else
the Python one.

The interface: :meth:`~Executor.begin` a run at ``t0``; :meth:`~Executor.run_calls`
(initialization, the last exchange); :meth:`~Executor.run_ticks` (micro-ticks ``first
.. last - 1``); :meth:`~Executor.run_steps` (whole base steps, each sampled). A call
that fails raises the slave's own :class:`~cosim.errors.SimulationError`; then
:attr:`~Executor.tick` is the failing micro-tick and :attr:`~Executor.time` its end.
Micro-tick ``m`` ends at ``t0 + (m + 1)·δ``; a step there starts at ``t0 + (m + 1 -
p)·δ`` and is ``p·δ`` long (``p`` the component's period).
"""
from __future__ import annotations

import ctypes
import time

import numpy as np

from .errors import NonFiniteOutput, SimulationError
from .plan import Get, Loop, Plan, Set, Step
from .slave import WARNING


class Executor:
    """The interface of the executors (:class:`PythonExecutor` implements it all)."""

    #: "Python" or "C": which loop runs the micro-ticks
    kind: str
    plan: Plan
    #: after a run: the next micro-tick to run; after a failure, the failing one
    tick: int
    #: the end of the micro-tick last run or failed (``t0 + (tick + 1)·δ`` on failure)
    time: float

    def begin(self, t0: float) -> None:
        """Start a run whose micro-tick 0 starts at ``t0``."""
        raise NotImplementedError

    def run_calls(self, calls, time: float) -> None:
        """Run ``calls`` (records of the plan, e.g. ``plan.initial``) once; ``time``
        is the instant they belong to (for a loop's error message)."""
        raise NotImplementedError

    def run_ticks(self, first: int, last: int) -> None:
        """Run micro-ticks ``first .. last - 1``: each one's steps, then its calls."""
        raise NotImplementedError

    def run_steps(self, first: int, times: np.ndarray, rows: np.ndarray,
                  deadline: float | None = None) -> None:
        """Run ``len(times)`` whole base steps from micro-tick ``first`` (a base-step
        boundary), each sampled: ``times[k]`` its end, ``rows[k]`` the recorded
        values then (``y[plan.record_idx]``); fewer if ``time.monotonic()`` passes
        ``deadline``, checked after each step. The samples of the steps made,
        ``(tick - first) // ticks_per_step`` of them, are in place, also after a
        failure."""
        raise NotImplementedError


_double = ctypes.c_double


class PythonExecutor(Executor):
    """Runs a plan in Python: each phase compiled once into flat tuples, one loop."""

    kind = "Python"

    def __init__(self, plan: Plan):
        self.plan = plan
        self.tick, self.time, self.t0 = 0, 0.0, 0.0
        self._phases = [(tuple(_stepper(s) for s in ph.steps), self._program(ph.calls))
                        for ph in plan.phases]
        self._runs = {}  # id of a tuple of calls -> (the tuple, its runners)
        # the slots of y the Real gets with Get.check fill, and plan.watch set, are
        # checked once per micro-tick: 0·NaN and 0·inf are NaN (see _watched)
        self._checked = [c for c in flat(plan.initial) if isinstance(c, Get) and c.check
                         and c.dst is None]
        self._watched = None

    def begin(self, t0: float) -> None:
        self.t0, self.tick, self.time = float(t0), 0, float(t0)
        self._watched = None  # plan.watch is set in initialization: taken at the 1st tick

    def _watch(self):
        """``(slots, buffer, zeros)`` of the watched slots of ``y``, or None."""
        if self._watched is None:
            plan = self.plan
            slots = [(c.batch.values.ctypes.data - plan.y.ctypes.data) // plan.y.itemsize + k
                     for c in self._checked for k in range(len(c.batch))]
            slots = np.array([s for s in slots if plan.watch[s]], dtype=np.intp)
            self._watched = (slots, np.zeros(len(slots)), np.zeros(len(slots))) \
                if len(slots) else ()
        return self._watched or None

    def run_calls(self, calls, time: float) -> None:
        self.time = time
        y = self.plan.y
        runs = self._runs.get(id(calls))
        if runs is None or runs[0] is not calls:  # made once per tuple of calls
            runs = self._runs[id(calls)] = (calls, [self._runner(c) for c in calls])
        for run in runs[1]:
            run(y)

    def run_ticks(self, first: int, last: int) -> None:
        y, t0, delta = self.plan.y, self.t0, self.plan.delta
        phases, cycle = self._phases, self.plan.cycle
        watched = self._watch()
        slots, buf, zero = watched if watched is not None else (None, None, None)
        take, double = y.take, _double
        for m in range(first, last):
            steppers, program = phases[m % cycle]
            now = t0 + (m + 1) * delta
            self.tick, self.time = m, now
            for fn, inst, cell, slave, p, step in steppers:
                t, h = t0 + (m + 1 - p) * delta, p * delta
                if fn is None:
                    slave.do_step(t, h)
                    continue
                status = fn(inst, double(t), double(h), 1)
                if status > WARNING:
                    fail(step, status, t, h)
                cell.value = now
            try:
                # one flat loop over every get and set of this tick (see _program)
                for src, dst, values, fn, args, call, run in program:
                    if run is not None:
                        run(y)
                        continue
                    if src is not None:
                        take(src, out=values)
                    status = fn(*args)
                    if status > WARNING:
                        fail(call, status)
                    if dst is not None:
                        y[dst] = values
            except SimulationError:  # a NaN read before it is the cause: name it
                if zero is not None:
                    self._non_finite(program)
                raise
            # the outputs read (Get.check), once per tick: 0·NaN and 0·inf are NaN
            if zero is not None and take(slots, out=buf).dot(zero) != 0.0:
                self._non_finite(program)
        self.tick = max(first, last)

    def run_steps(self, first: int, times: np.ndarray, rows: np.ndarray,
                  deadline: float | None = None) -> None:
        per_step, y, rec = self.plan.ticks_per_step, self.plan.y, self.plan.record_idx
        done, clock = first, time.monotonic
        try:
            for k in range(len(times)):
                self.run_ticks(done, done + per_step)
                times[k] = self.time
                y.take(rec, out=rows[k])
                done += per_step
                if deadline is not None and clock() >= deadline:
                    break
        except BaseException:
            # stepped but not sampled (a signal in between): not a step made
            self.tick = min(self.tick, done + per_step - 1)
            raise

    # -- the plan as flat tuples -----------------------------------------------------
    def _program(self, calls):
        """A phase's calls as ``(src, dst, values, fn, args, call, run)``: a raw get
        of one batch (``dst``: the slots a non-Real batch is copied to after the
        call), a raw set of Reals (``y.take(src, out=values)``, then the call), or,
        with ``run`` set, a call run by its function (a loop, a conversion, a slave
        without raw calls). The same calls in the same order, one Python call level
        less for each."""
        out = []
        for c in calls:
            raw = None if isinstance(c, Loop) else c.raw
            if raw is not None and isinstance(c, Get):
                out.append((None, c.dst, c.batch.values, raw.get[c.batch.type],
                            (raw.instance, *c.batch.c_args), c, None))
            elif raw is not None and isinstance(c, Set) and c.conversion is None:
                out.append((c.src, None, c.batch.values, raw.set[c.batch.type],
                            (raw.instance, *c.batch.c_args), c, None))
            else:
                out.append((None, None, None, None, None, c, self._runner(c)))
        return tuple(out)

    def _runner(self, call):
        """``run(y)`` making one call of the plan."""
        if isinstance(call, Loop):
            return self._loop(call)
        exchange = _exchange(call)
        if call.batch.type == "String":
            return self._text_runner(call, exchange)
        if isinstance(call, Get):
            dst, values = call.dst, call.batch.values

            def get(y):
                exchange()
                if dst is not None:  # non-Real: the batch has its own integer buffer
                    y[dst] = values
            return get
        fill = _filler(call)
        items = None if call.conversion is None else call.conversion.items
        if items is not None:
            def set_enumeration(y):
                fill(y)
                self._check_items(call, items)
                exchange()
            return set_enumeration

        def set_(y):
            fill(y)
            exchange()
        return set_

    def _non_finite(self, program):
        """Raise :class:`~cosim.errors.NonFiniteOutput` for the first checked get of
        a micro-tick's ``program``, in call order, that read a value that is no
        finite number (as the C loop stops right after that get), if there is one."""
        for call in flat(entry[5] for entry in program):
            if isinstance(call, Get) and call.check and call.dst is None:
                non_finite(self.plan, call, self.time)

    def _text_runner(self, call, exchange):
        """``run(y)`` of a String get or set: the texts move through ``y`` as their
        codes (:class:`cosim.plan.Texts`)."""
        texts, values = self.plan.texts, call.batch.values
        if isinstance(call, Get):
            dst, code = call.dst, texts.code

            def get_text(y):
                exchange()
                y[dst] = [code(v) for v in values]
            return get_text
        src, text = call.src, texts.values

        def set_text(y):
            values[:] = [text[int(c)] for c in y[src]]
            exchange()
        return set_text

    def _check_items(self, call, items):
        """An Enumeration input must be given one of its type's items (an Integer
        output connected to it may give any number)."""
        for k, known in enumerate(items):
            if known is not None and int(call.batch.values[k]) not in known[1].values():
                source = next(cv for cv, slot in self.plan.slot.items()
                              if slot == call.src[k])
                listed = ", ".join(f"{n}={v}" for n, v in known[1].items())
                raise SimulationError(
                    f"component {call.component!r}: input {known[0]} is given "
                    f"{int(call.batch.values[k])} by {'.'.join(source)} at t = "
                    f"{self.time:.9g} s, which is no item of its enumeration ({listed})")

    def _loop(self, loop):
        runs = [self._runner(c) for c in loop.calls]
        prev, cur = np.zeros(len(loop.watch)), np.zeros(len(loop.watch))
        watch, rtol, atol, max_iter = loop.watch, loop.rtol, loop.atol, loop.max_iter

        def iterate(y):
            y.take(watch, out=prev)
            for _ in range(max_iter):
                for run in runs:
                    run(y)
                y.take(watch, out=cur)
                err = np.abs(cur - prev) - atol - rtol * np.abs(cur)
                if np.all(err <= 0.0):  # NaN compares False: a diverged loop does not "converge"
                    return
                prev[:] = cur
            raise SimulationError(
                f"algebraic loop {' <-> '.join(loop.names)} did not converge in "
                f"{max_iter} iterations at t = {self.time:.9g} s")
        return iterate


def _stepper(step: Step):
    """A step as ``(fn, instance, time cell, slave, period, step)``; fn None: do_step."""
    raw = step.raw
    if raw is None:
        return None, None, None, step.slave, step.period, step
    return raw.do_step, raw.instance, raw.time, step.slave, step.period, step


def _exchange(call):
    """``exchange()``: the fmi2Get or fmi2Set of a Get or Set record, through its raw
    call (status checked) or else the slave's method."""
    batch, raw, get = call.batch, call.raw, isinstance(call, Get)
    if raw is None:
        method = call.slave.get if get else call.slave.set
        return lambda: method(batch)
    fn, args = (raw.get if get else raw.set)[batch.type], (raw.instance, *batch.c_args)

    def exchange():
        status = fn(*args)
        if status > WARNING:
            fail(call, status)
    return exchange


def _filler(call: Set):
    """``fill(y)``: the set's values from ``y`` (through its conversion, if any)."""
    src, values, conv = call.src, call.batch.values, call.conversion
    if conv is None:
        return lambda y: y.take(src, out=values)  # the method: np.take costs 2.5x as much
    tmp, fac, off, type_ = np.zeros(len(src)), conv.factor, conv.offset, call.batch.type

    def fill(y):
        y.take(src, out=tmp)
        np.multiply(tmp, fac, out=tmp)
        np.add(tmp, off, out=tmp)
        if type_ == "Real":
            values[:] = tmp
        elif type_ == "Boolean":
            np.not_equal(tmp, 0.0, out=values, casting="unsafe")
        else:
            np.rint(tmp, out=tmp)
            values[:] = tmp
    return fill


def flat(calls):
    """The Get and Set records of ``calls``, those inside loops included."""
    for c in calls:
        if isinstance(c, Loop):
            yield from c.calls
        else:
            yield c


def non_finite(plan: Plan, call: Get, time: float):
    """Raise :class:`~cosim.errors.NonFiniteOutput` for the first value of the Real
    get ``call`` (its values are slots of ``plan.y``) that is not a finite number and
    is watched (:attr:`Plan.watch`); return if there is none."""
    values = call.batch.values
    first = (values.ctypes.data - plan.y.ctypes.data) // plan.y.itemsize
    bad = np.flatnonzero(~np.isfinite(values) & (plan.watch[first:first + len(values)] != 0))
    if not len(bad):
        return
    k = int(bad[0])
    name = next(cv for cv, slot in plan.slot.items() if slot == first + k)
    raise NonFiniteOutput(name[0], name[1], float(values[k]), time)


def fail(call, status: int, t: float | None = None, h: float | None = None):
    """Raise the slave's error for a raw call of ``call`` (a Step from ``t`` by
    ``h``, a Get or a Set) that returned ``status`` above fmi2Warning."""
    if isinstance(call, Step):
        call.raw.check_step(status, t, h)
        what = "fmi2DoStep"
    else:
        what = f"fmi2{'Get' if isinstance(call, Get) else 'Set'}{call.batch.type}"
        call.raw.check(status, what)
    raise SimulationError(f"component {call.component!r}: {what} returned status {status}")
