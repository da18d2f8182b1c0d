"""The fixed-step master algorithm (libcosim's ``fixed_step_algorithm``).

Per base step ``H``: every component due steps (its inputs were set consistent at
``t``); then, in **Gauss–Seidel** mode, the schedule of :mod:`cosim.graph` runs at
``t + H``: outputs without feedthrough are read, and feedthrough is propagated in
dependency order (set inputs, get outputs), so a feedthrough output such as a tyre force
at ``t + H`` is computed from inputs at ``t + H`` and is what its consumer holds over the
next step. Algebraic loops are iterated to a fixed point. In **Jacobi** mode all outputs
are read after the steps and all inputs set from them, without propagation: a one-step
delay through every feedthrough (as ecos and libcosim do).

Multi-rate: a component of rate ``n`` steps every ``n`` base steps with ``n·H``, its
outputs held in between; one of rate ``1/n`` takes ``n`` sub-steps per base step and
exchanges values, at each sub-step, with the components due at that instant (those of
the same or a faster rate); the others' outputs are held. Internally time advances in
micro-ticks ``δ = H / L`` (``L`` the least common denominator of the rates) counted in
integers, so no time drifts; the last step is shortened to end exactly at the stop time.

The algorithm never knows who records: it exposes :attr:`columns` and :meth:`sample`.
"""
from __future__ import annotations

import ctypes
import math
from fractions import Fraction

import numpy as np

from . import fastloop
from . import graph as graphmod
from .errors import SimulationError, SystemDescriptionError
from .slave import DTYPES, WARNING as _WARNING

ALGORITHMS = ("gauss-seidel", "jacobi")


class _Set:
    """Set a batch of inputs of one slave from the value vector ``y`` (``u = f·y + o``)."""

    __slots__ = ("slave", "parts", "component")

    def __init__(self, slave, component, parts):
        self.slave, self.component, self.parts = slave, component, parts

    def run(self, y):
        for batch, src, fac, off, tmp, fn, args in self.parts:
            if tmp is None:  # Real without transformation: straight into the batch
                y.take(src, out=batch.values)  # the method: np.take costs 2.5x as much
            else:
                y.take(src, out=tmp)
                tmp *= fac
                tmp += off
                if batch.type == "Real":
                    batch.values[:] = tmp
                elif batch.type == "Boolean":
                    np.not_equal(tmp, 0.0, out=batch.values, casting="unsafe")
                else:
                    np.rint(tmp, out=tmp)
                    batch.values[:] = tmp
            if fn is None:
                self.slave.set(batch)
            else:  # the raw FMI call: one Python call level less per exchange
                status = fn(*args)
                if status > _WARNING:
                    batch.check(status, f"fmi2Set{batch.type}")


class _Get:
    """Get a batch of outputs of one slave into its slots of ``y``."""

    __slots__ = ("slave", "parts", "component")

    def __init__(self, slave, component, parts):
        self.slave, self.component, self.parts = slave, component, parts

    def run(self, y):
        for batch, dst, fn, args in self.parts:
            if fn is None:
                self.slave.get(batch)
            else:  # the raw FMI call: one Python call level less per exchange
                status = fn(*args)
                if status > _WARNING:
                    batch.check(status, f"fmi2Get{batch.type}")
            if dst is not None:  # non-Real: the batch has its own integer buffer
                y[dst] = batch.values


class _Loop:
    """Repeat a loop's set/get sweeps until its outputs change by less than the tolerance."""

    __slots__ = ("ops", "idx", "prev", "cur", "rtol", "atol", "max_iter", "names", "clock")

    def __init__(self, ops, idx, names, rtol, atol, max_iter, clock):
        self.ops, self.idx, self.names = ops, np.asarray(idx, dtype=np.intp), names
        self.prev, self.cur = np.zeros(len(idx)), np.zeros(len(idx))
        self.rtol, self.atol, self.max_iter, self.clock = rtol, atol, max_iter, clock

    def run(self, y):
        y.take(self.idx, out=self.prev)
        for _ in range(self.max_iter):
            for op in self.ops:
                op.run(y)
            y.take(self.idx, out=self.cur)
            err = np.abs(self.cur - self.prev) - self.atol - self.rtol * np.abs(self.cur)
            if np.all(err <= 0.0):  # NaN compares False: a diverged loop does not "converge"
                return
            self.prev[:] = self.cur
        raise SimulationError(
            f"algebraic loop {' <-> '.join(self.names)} did not converge in "
            f"{self.max_iter} iterations at t = {self.clock():.9g} s")


class FixedStepAlgorithm:
    """Fixed-step co-simulation of slaves joined by resolved connections.

    Parameters
    ----------
    slaves : dict[str, cosim.slave.Slave]
        Instantiated slaves by component name.
    models : dict[str, cosim.modeldesc.ModelDescription]
        Their model descriptions.
    connections : list[cosim.system.ResolvedConnection]
        Output -> input connections with their factor and offset (``u = f·y + o``).
    step : float
        The base communication step ``H`` (s).
    rates : dict[str, Fraction]
        Component rates (1, n or 1/n); missing ones are 1.
    algorithm : {"gauss-seidel", "jacobi"}
    record : list of (component, variable)
        The variables to sample; default every output of every component.
    rtol, atol, max_iter : float, float, int
        Loop convergence: ``|Δy| ≤ atol + rtol·|y|`` for every loop output.
    """

    def __init__(self, slaves, models, connections, step, *, rates=None,
                 algorithm="gauss-seidel", record=None, rtol=1e-10, atol=1e-12, max_iter=100,
                 fast=True):
        if algorithm not in ALGORITHMS:
            raise SystemDescriptionError(f"algorithm {algorithm!r}: expected one of {', '.join(ALGORITHMS)}")
        if not step > 0:
            raise SystemDescriptionError(f"step {step!r}: must be positive")
        self.slaves, self.models, self.algorithm = slaves, models, algorithm
        #: run the micro-ticks in C where every call of a phase is a raw one (fastloop)
        self.fast = fast
        self.compiled = None
        self._times_after = None  # micro-ticks the C loop ran since the slaves' times
        self.step_size = float(step)
        self._tol = (rtol, atol, max_iter)
        self._connections = [c for c in connections if c.start[0] and c.end[0]]
        self._set_rates(rates or {})
        if record is None:
            record = [(c, v.name) for c, md in models.items() for v in md.by_causality("output")]
        self.record = list(record)
        ft = {c: md.feedthrough for c, md in models.items()}
        outs = [r for r in self.record if models[r[0]].variables[r[1]].causality == "output"]
        self.graph = graphmod.build(ft, [(c.start, c.end) for c in self._connections], outs)
        self.schedule = graphmod.schedule(self.graph, list(slaves))
        self._allocate()
        self.time = 0.0
        self.done = False

    # -- set-up ----------------------------------------------------------------------
    def _set_rates(self, rates):
        self.ticks_per_step, self.period = _periods({c: rates.get(c, 1) for c in self.slaves})
        self._cycle = math.lcm(*self.period.values()) if self.period else 1

    def _allocate(self):
        """Give every read variable a slot of ``y``; a get batch's Reals are contiguous."""
        self.slot: dict[tuple[str, str], int] = {}
        for op in _flatten(self.schedule):
            if op.kind == "get":
                for var in sorted(op.variables, key=lambda v: self._type(op.component, v) != "Real"):
                    self.slot[(op.component, var)] = len(self.slot)
        self._extra: dict[str, list[str]] = {}
        for comp, var in self.record:
            if (comp, var) not in self.slot:
                self._extra.setdefault(comp, []).append(var)
                self.slot[(comp, var)] = len(self.slot)
        self.y = np.zeros(len(self.slot))
        self._source = {c.end: c for c in self._connections}
        self._record_idx = np.array([self.slot[r] for r in self.record], dtype=np.intp)

    def _type(self, comp, var):
        return self.models[comp].variables[var].type

    def _vrs(self, comp, variables):
        md = self.models[comp]
        return [md.variables[v].value_reference for v in variables]

    def _compile_op(self, op):
        slave = self.slaves[op.component]
        parts, by_type = [], {}
        for var in op.variables:
            by_type.setdefault(self._type(op.component, var), []).append(var)
        for type_, names in sorted(by_type.items(), key=lambda kv: kv[0] != "Real"):
            if type_ not in DTYPES:
                raise SystemDescriptionError(
                    f"component {op.component!r}: variable {names[0]!r} of type {type_} cannot be exchanged")
            vrs = self._vrs(op.component, names)
            if op.kind == "get":
                idx = [self.slot[(op.component, v)] for v in names]
                if type_ == "Real":
                    b = slave.batch(type_, vrs, out=self.y[idx[0]:idx[-1] + 1])
                    parts.append((b, None) + _raw(b, 0))
                else:
                    b = slave.batch(type_, vrs)
                    parts.append((b, np.array(idx, dtype=np.intp)) + _raw(b, 0))
            else:
                conns = [self._source[(op.component, v)] for v in names]
                src = np.array([self.slot[c.start] for c in conns], dtype=np.intp)
                fac = np.array([c.factor for c in conns])
                off = np.array([c.offset for c in conns])
                plain = type_ == "Real" and np.all(fac == 1.0) and np.all(off == 0.0)
                tmp = None if plain else np.zeros(len(names))
                b = slave.batch(type_, vrs)
                parts.append((b, src, fac, off, tmp) + _raw(b, 1))
        return (_Get if op.kind == "get" else _Set)(slave, op.component, parts)

    def _compile(self, ops, active, jacobi):
        """Compiled operations for the components in ``active``, in schedule order."""
        out = []
        if jacobi:
            flat = [op for op in _flatten(ops) if op.component in active]
            ops = [op for op in flat if op.kind == "get"] + [op for op in flat if op.kind == "set"]
        for op in ops:
            if isinstance(op, graphmod.Loop):
                sub = [o for o in op.ops if o.component in active]
                gets = [(o.component, v) for o in sub if o.kind == "get" for v in o.variables]
                if sub:
                    out.append(_Loop([self._compile_op(o) for o in sub],
                                     [self.slot[g] for g in gets], op.variables,
                                     *self._tol, clock=lambda: self.time))
            elif op.component in active:
                out.append(self._compile_op(op))
        for comp, names in self._extra.items():
            if comp in active:
                out.append(self._compile_op(graphmod.Op("get", comp, tuple(names))))
        return out

    # -- run -------------------------------------------------------------------------
    def initialize(self, start, stop, parameters=None):
        """Set parameters, enter initialization, propagate in dependency order, exit it.

        ``parameters`` maps component -> {variable: typed value}.
        """
        if not stop > start:
            raise SystemDescriptionError(f"stop time {stop!r}: must be after the start time {start!r}")
        self.start, self.stop, self.time = float(start), float(stop), float(start)
        self._delta = self.step_size / self.ticks_per_step
        self._ticks = _whole_ticks(self.start, self.stop, self._delta)
        self._tick = 0
        full = self._compile(self.schedule, set(self.slaves), jacobi=False)
        for name, slave in self.slaves.items():
            self._set_parameters(name, slave, (parameters or {}).get(name, {}))
            slave.setup_experiment(self.start, self.stop)
        try:
            for slave in self.slaves.values():
                slave.enter_initialization_mode()
            for op in full:
                op.run(self.y)
            for slave in self.slaves.values():
                slave.exit_initialization_mode()
            for op in full:  # outputs may be recomputed on leaving initialization
                op.run(self.y)
        except SimulationError as exc:  # a NaN fed in is the cause to name, if there is one
            self._refuse_non_finite_inputs(f"; then {exc}")
            raise
        self._refuse_non_finite_inputs()
        self._full = self._compile(self.schedule, set(self.slaves), self.algorithm == "jacobi")
        self._phases = [self._phase(r) for r in range(self._cycle)]
        #: the phases in C (cosim.fastloop), or None: the Python loop of step() runs them
        self.compiled = fastloop.CompiledTicks.of(self._phases, self.y) if self.fast else None
        self.done = False

    def _refuse_non_finite_inputs(self, then=""):
        """An exchanged value that is NaN or infinite in initialization stops the run
        there, naming its source, instead of surfacing as another unit's error (``then``:
        that error, appended). Slots not read yet hold 0.0, so only values read count."""
        bad = [c for c in self._connections
               if c.start in self.slot and not math.isfinite(self.y[self.slot[c.start]])]
        if bad:
            c = bad[0]
            what = "after initialization" if not then else "in initialization"
            more = f" (and {len(bad) - 1} more connections)" if len(bad) > 1 else ""
            raise SimulationError(
                f"{what}, output {'.'.join(c.start)} = {self.y[self.slot[c.start]]} "
                f"feeds {'.'.join(c.end)}{more}: an FMU gave a value that is not a finite "
                f"number{then}")

    def _phase(self, r):
        """What happens at micro-tick ``m`` with ``m % cycle == r``: who steps, what runs.

        ``(steppers, program)``: ``steppers`` are ``(raw fn, instance, check, slave,
        period)`` (fn None: call ``slave.do_step``), ``program`` the flat form of the
        compiled operations (:func:`_program`).
        """
        due = [c for c, p in self.period.items() if (r + 1) % p == 0]
        steppers = []
        for c in due:
            slave = self.slaves[c]
            fn, inst, check = getattr(slave, "raw_step", None) or (None, None, None)
            steppers.append((fn, inst, check, slave, self.period[c]))
        return steppers, _program(self._compile(self.schedule, set(due),
                                                self.algorithm == "jacobi"))

    def _set_parameters(self, name, slave, values):
        md = self.models[name]
        for var, value in values.items():
            v = md.variable(var, name)
            if v.type == "String":
                slave.set_string([v.value_reference], [str(value)])
                continue
            batch = slave.batch(v.type, [v.value_reference])
            batch.values[0] = value
            slave.set(batch)

    def step(self) -> float:
        """Advance to the next base communication point (or the stop time); return it."""
        if self.done:
            raise SimulationError(f"the run already reached its stop time {self.stop:.9g} s")
        if self._tick == self._ticks:  # only the shortened last step is left
            self._finish()
            return self.time
        end = min((self._tick // self.ticks_per_step + 1) * self.ticks_per_step, self._ticks)
        y, delta, t0, phases, cycle = self.y, self._delta, self.start, self._phases, self._cycle
        if self.compiled is not None:
            self._tick, self.time, failure = self.compiled.run(self._tick, end, cycle, t0,
                                                               delta)
            if failure is not None:
                self._raise_failure(*failure)
            self._times_after = self._tick  # the slaves' times, told when needed
            end = self._tick  # nothing left for the loop below
        take, double = y.take, _double
        while self._tick < end:
            m = self._tick
            steppers, program = phases[m % cycle]
            self.time = t0 + (m + 1) * delta
            for fn, inst, check, slave, p in steppers:
                t, h = t0 + (m + 1 - p) * delta, p * delta
                if fn is None:
                    slave.do_step(t, h)
                    continue
                slave.time = t
                status = fn(inst, double(t), double(h), 1)
                if status > _WARNING:
                    check(status, h)
            # one flat loop over every get and set of this tick (see _program)
            for src, dst, values, fn, args, check, what, op in program:
                if op is not None:
                    op.run(y)
                    continue
                if src is not None:
                    take(src, out=values)
                status = fn(*args)
                if status > _WARNING:
                    check(status, what)
                if dst is not None:
                    y[dst] = values
            self._tick = m + 1
        # at the stop time: bring slower components up to it now. Short of it: the last
        # full communication point is returned (and recorded) on its own, and the
        # shortened step to the stop time is the next call
        if self._tick == self._ticks and self.stop - self.time <= _tolerance(t0, self.stop, delta):
            self._finish()
        return self.time

    def advance(self, times: np.ndarray, rows: np.ndarray):
        """Up to ``len(times)`` calls of :meth:`step`, each sampled into ``times[k]`` and
        ``rows[k]`` (:meth:`sample`); return ``(k, error)``.

        ``k`` steps were made and sampled; ``error`` is None, or the exception the next
        step raised, for the caller to raise once it has the ``k`` samples. Whole base
        steps but the run's last go to the C loop in one call when there is one (the
        last, with whatever ends the run, is :meth:`step`'s); the results are those of
        calling :meth:`step` and :meth:`sample` in turn.
        """
        k, n = 0, len(times)
        try:
            if self.compiled is not None and not self.done:
                tps = self.ticks_per_step
                whole = min(n, (self._ticks - self._tick) // tps - 1)
                if whole > 0 and self._tick % tps == 0:
                    self._tick, self.time, k, failure = self.compiled.run_steps(
                        self._tick, tps, self._cycle, self.start, self._delta,
                        self._record_idx, times[:whole], rows[:whole])
                    self._times_after = self._tick
                    if failure is not None:
                        self._raise_failure(*failure)
            while k < n and not self.done:
                times[k] = self.step()
                self.sample(rows[k])
                k += 1
        except SimulationError as exc:
            return k, exc
        return k, None

    def _raise_failure(self, tick, kind, index, status):
        """Raise what the Python loop would have raised for the call the C loop reports."""
        steppers, program = self._phases[tick % self._cycle]
        self.time = self.start + (tick + 1) * self._delta
        self._times_after = None
        self._tell_slave_times(tick + 1)  # the steps of the failing tick were made
        if kind == 1:
            _fn, _inst, check, slave, p = steppers[index]
            slave.time = self.start + (tick + 1 - p) * self._delta
            check(status, p * self._delta)
        else:
            _src, _dst, _values, _fn, _args, check, what, _op = program[index]
            check(status, what)
        raise SimulationError(f"an FMI call failed at t = {self.time:.9g} s (status {status})")

    def _tell_slave_times(self, done=None):
        """Each slave's last communication point after ``done`` micro-ticks (default:
        after the C loop's last run), as the Python loop leaves it: the time in an error
        message of a later call."""
        if done is None:
            done, self._times_after = self._times_after, None
            if done is None:
                return
        t0, delta = self.start, self._delta
        for c, p in self.period.items():
            k = (done // p) * p
            if k:
                self.slaves[c].time = t0 + (k - p) * delta

    def _behind(self):
        """(slave, last communication point) of the components not yet at the stop time."""
        return [(self.slaves[c], last) for c, last in
                _last_points(self.period, self._ticks, self.start, self.stop, self._delta)]

    def _finish(self):
        """Bring every component to exactly the stop time with one shortened step."""
        self._tell_slave_times()
        behind = self._behind()
        self.time = self.stop
        for slave, last in behind:
            slave.do_step(last, self.stop - last)
        if behind:
            for op in self._full:
                op.run(self.y)
        self.done = True

    @property
    def n_steps(self) -> int:
        """How many times :meth:`step` is called: the full base steps, then the shortened one."""
        full = -(-self._ticks // self.ticks_per_step)
        short = (self.stop - (self.start + self._ticks * self._delta)
                 > _tolerance(self.start, self.stop, self._delta))
        return max(1, full + short)

    # -- observation -----------------------------------------------------------------
    @property
    def columns(self) -> list[str]:
        return [f"{c}.{v}" for c, v in self.record]

    @property
    def units(self) -> dict[str, str]:
        return {f"{c}.{v}": self.models[c].variables[v].unit or "" for c, v in self.record}

    def sample(self, out: np.ndarray) -> np.ndarray:
        """The recorded variables' current values, into ``out``."""
        return self.y.take(self._record_idx, out=out)

    def terminate(self):
        self._tell_slave_times()
        for slave in self.slaves.values():
            slave.terminate()


def _program(ops):
    """The compiled operations of a tick as one flat list for :meth:`FixedStepAlgorithm.step`.

    Each entry is ``(src, dst, values, fn, args, check, what, op)``: a raw get of one
    batch (``src`` None; ``dst`` the slots of ``y`` a non-Real batch is copied to after
    the call, None for Reals, got straight into ``y``), a plain set of Reals
    (``y.take(src, out=values)``, then the call), or, with ``op`` set, an operation run
    as it is (a loop, a transformed or non-Real set, a slave without raw entry points).
    The same calls in the same order as running the operations, one Python call level
    less for each.
    """
    out = []
    for op in ops:
        parts = op.parts if isinstance(op, (_Get, _Set)) else None
        if isinstance(op, _Get) and all(fn is not None for _, _, fn, _ in parts):
            out += [(None, dst, b.values, fn, args, b.check, f"fmi2Get{b.type}", None)
                    for b, dst, fn, args in parts]
        elif isinstance(op, _Set) and all(fn is not None and tmp is None
                                          for _, _, _, _, tmp, fn, _ in parts):
            out += [(src, None, b.values, fn, args, b.check, f"fmi2Set{b.type}", None)
                    for b, src, _, _, _, fn, args in parts]
        else:
            out.append((None, None, None, None, None, None, None, op))
    return out


_double = ctypes.c_double


def _raw(batch, which):
    """``(fn, args)`` of the batch's raw get (0) or set (1) call, or ``(None, None)``."""
    raw = getattr(batch, "raw", None)
    return (None, None) if raw is None else (raw[which], raw[2])


def _flatten(ops):
    for op in ops:
        if isinstance(op, graphmod.Loop):
            yield from op.ops
        else:
            yield op


def _periods(rates: dict) -> tuple[int, dict]:
    """Micro-ticks per base step and each component's period in micro-ticks."""
    r = {c: Fraction(rate) for c, rate in rates.items()}
    for c, rate in r.items():
        if rate <= 0 or (rate.numerator != 1 and rate.denominator != 1):
            raise SystemDescriptionError(f"component {c!r}: rate {rate} must be n or 1/n")
    ticks_per_step = math.lcm(*(q.denominator for q in r.values())) if r else 1
    return ticks_per_step, {c: int(q * ticks_per_step) for c, q in r.items()}


def _tolerance(start: float, stop: float, delta: float) -> float:
    """How far apart two times from ``start`` to ``stop`` may be and still be one: 1e-9
    of the span (or of a micro-tick ``delta``, if longer), plus the rounding of times
    of that magnitude. One tolerance for the tick count and for the last step, so a
    stop time a rounding error past a whole number of steps adds no sliver of a step."""
    return 1e-9 * max(delta, stop - start) + 8 * math.ulp(max(abs(start), abs(stop)))


def _whole_ticks(start: float, stop: float, delta: float) -> int:
    """Whole micro-ticks from start to stop (a rounding error short of one counts)."""
    n = (stop - start) / delta
    k = round(n)
    return k if abs(stop - (start + k * delta)) <= _tolerance(start, stop, delta) else math.floor(n)


def _last_points(period: dict, ticks: int, start: float, stop: float, delta: float) -> list:
    """(component, last full communication point) of those whose last step is shortened."""
    out = []
    for c, p in period.items():
        last = start + (ticks // p) * p * delta
        if stop - last > _tolerance(start, stop, delta):
            out.append((c, last))
    return out


def shortened_last_step(rates: dict, start: float, stop: float, step: float) -> dict:
    """``{component: last full communication point}`` for the components whose last step
    is shortened to end exactly at ``stop`` (a variable communication step, which an FMU
    must declare it can handle: ``canHandleVariableCommunicationStepSize``).

    ``rates`` maps every component to its rate (1, n or 1/n of the base ``step``).
    """
    ticks_per_step, period = _periods(rates)
    delta = step / ticks_per_step
    return dict(_last_points(period, _whole_ticks(start, stop, delta), start, stop, delta))
