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

The schedule is data: :func:`cosim.plan.build` makes the :class:`~cosim.plan.Plan`
of a run once (who steps at each micro-tick, the gets and sets in order), and an
executor (:mod:`cosim.executor`: in C where it can, else in Python) runs its
micro-ticks. The algorithm keeps the clock (which ticks run, the shortened last step
to the stop time), initialization, and what happens on a failure (the samples made
are kept, the error goes on). It uses the slaves only through
:class:`cosim.slave.Slave`, and never knows who records: it exposes :attr:`columns`
and :meth:`sample`.

A run can be repeated with the same slaves: :meth:`FixedStepAlgorithm.reset` resets
every one (fmi2Reset), then :meth:`~FixedStepAlgorithm.initialize` starts the next run,
which equals the first to the last bit.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import fastloop
from . import plan as planmod
from .executor import Executor, PythonExecutor, flat, non_finite
from .errors import SimulationError, SystemDescriptionError
from .slave import Slave

#: the master algorithms, the default first
ALGORITHMS = ("gauss-seidel", "jacobi")


class NotTaken(NamedTuple):
    """A value set before initialization that the FMU does not hold after it."""

    component: str
    variable: str
    wanted: object
    actual: object

    def __str__(self) -> str:
        return (f"component {self.component!r}: {self.variable} was set to "
                f"{self.wanted!r}, but the FMU holds {self.actual!r} after initialization "
                "(it did not take the value)")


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
    fast : bool
        Run the micro-ticks in C where the plan allows it (:mod:`cosim.fastloop`).
    allow_nonfinite : bool
        Go on when an output read is NaN or infinite; by default the run stops there
        with :class:`~cosim.errors.NonFiniteOutput` (checked in the executor, right
        after each ``fmi2GetReal``; after initialization and the last exchange here).
    """

    def __init__(self, slaves, models, connections, step, *, rates=None,
                 algorithm="gauss-seidel", record=None, rtol=1e-10, atol=1e-12, max_iter=100,
                 fast=True, allow_nonfinite=False):
        if algorithm not in ALGORITHMS:
            raise SystemDescriptionError(f"algorithm {algorithm!r}: expected one of {', '.join(ALGORITHMS)}")
        if not step > 0:
            raise SystemDescriptionError(f"step {step!r}: must be positive")
        _check_slaves(slaves)
        self.slaves, self.models, self.algorithm = slaves, models, algorithm
        self.step_size = float(step)
        self._connections = [c for c in connections if c.start[0] and c.end[0]]
        #: the run's schedule as data (:mod:`cosim.plan`)
        self.plan = planmod.build(slaves, models, self._connections, self.step_size,
                                  rates=rates, jacobi=algorithm == "jacobi", record=record,
                                  rtol=rtol, atol=atol, max_iter=max_iter,
                                  check_finite=not allow_nonfinite)
        self.allow_nonfinite = allow_nonfinite
        self.record = list(self.plan.record)
        self.ticks_per_step, self.period = self.plan.ticks_per_step, self.plan.period
        #: what runs the plan (:func:`executor_for`): kind "C" or "Python"
        self.executor = executor_for(self.plan, fast)
        self.time = 0.0
        self.done = False
        #: after :meth:`initialize`: the values read back, and those not taken
        self.read_back, self.not_taken = {}, []

    # -- run -------------------------------------------------------------------------
    def initialize(self, start, stop, parameters=None):
        """Set up the experiment, set parameters, enter initialization, propagate in
        dependency order, exit it; then read every parameter back (:attr:`read_back`).

        ``parameters`` maps component -> {variable: typed value}. They are set after
        ``fmi2SetupExperiment``, as fmpy and libcosim do: some exporters (20-sim) put
        their parameters back to their start values there. Called again after
        :meth:`reset`, it starts the same run again.
        """
        if not stop > start:
            raise SystemDescriptionError(f"stop time {stop!r}: must be after the start time {start!r}")
        self.start, self.stop, self.time = float(start), float(stop), float(start)
        plan, ex = self.plan, self.executor
        self._delta = plan.delta
        self._ticks = _whole_ticks(self.start, self.stop, self._delta)
        self._tick = 0
        plan.y[:] = 0.0  # an earlier run's values would seed an algebraic loop otherwise
        ex.begin(self.start)
        for name, slave in self.slaves.items():
            slave.setup_experiment(self.start, self.stop)
            self._set_parameters(name, slave, (parameters or {}).get(name, {}))
        try:
            for slave in self.slaves.values():
                slave.enter_initialization_mode()
            ex.run_calls(plan.initial, self.start)
            for slave in self.slaves.values():
                slave.exit_initialization_mode()
            ex.run_calls(plan.initial, self.start)  # outputs may change on leaving it
        except SimulationError as exc:  # a NaN fed in is the cause to name, if there is one
            self._refuse_non_finite_inputs(f"; then {exc}")
            raise
        if not self.allow_nonfinite:
            self._refuse_non_finite_inputs()
            self._watch_outputs()
        self._read_back(parameters or {})
        self.done = False

    def _read_back(self, parameters):
        """Read every value set back from its FMU after initialization (``fmi2Get*``):
        :attr:`read_back` ``{component: {variable: value held}}`` and :attr:`not_taken`,
        the :class:`NotTaken` where an FMU holds another value than it was given
        (an FMU that resets or clamps what it is given, and says fmi2OK). An input that
        is also connected is left out: its connection sets it at every step."""
        connected = {c.end for c in self._connections}
        self.read_back, self.not_taken = {}, []
        for name, values in parameters.items():
            md, slave, held = self.models[name], self.slaves[name], {}
            for var, wanted in values.items():
                if (name, var) in connected:
                    continue
                v = md.variables[var]
                if v.type == "String":
                    actual = slave.get_string([v.value_reference])[0]
                else:
                    batch = slave.batch(v.type, [v.value_reference])
                    slave.get(batch)
                    actual = batch.values[0].item()
                    actual = bool(actual) if v.type == "Boolean" else actual
                held[var] = actual
                if actual != wanted:
                    self.not_taken.append(NotTaken(name, var, wanted, actual))
            self.read_back[name] = held

    def reset(self):
        """``fmi2Reset`` every slave, so that :meth:`initialize` can start a new run
        with them: the same parameters give the same results to the last bit."""
        for slave in self.slaves.values():
            slave.reset()
        self.done = False

    def _refuse_non_finite_inputs(self, then=""):
        """An exchanged value that is NaN or infinite in initialization stops the run
        there, naming its source, instead of surfacing as another unit's error (``then``:
        that error, appended). Slots not read yet hold 0.0, so only values read count."""
        y, slot = self.plan.y, self.plan.slot
        bad = [c for c in self._connections
               if c.start in slot and not math.isfinite(y[slot[c.start]])]
        if bad:
            c = bad[0]
            what = "after initialization" if not then else "in initialization"
            more = f" (and {len(bad) - 1} more connections)" if len(bad) > 1 else ""
            raise SimulationError(
                f"{what}, output {'.'.join(c.start)} = {y[slot[c.start]]} "
                f"feeds {'.'.join(c.end)}{more}: an FMU gave a value that is not a finite "
                f"number{then}")

    def _watch_outputs(self):
        """After initialization: watch every output read (:attr:`cosim.plan.Plan.watch`)
        but those without a finite value from the start (nobody reads them: a NaN fed
        on was refused just before), so that an output that *turns* NaN or infinite
        stops the run; an output that has none from the start (a table's column it has
        no data for) is recorded as it is."""
        plan = self.plan
        plan.watch[:] = 1
        plan.watch[~np.isfinite(plan.y)] = 0

    def _refuse_non_finite_outputs(self, time):
        """Every watched Real output read that is NaN or infinite stops the run, as it
        does in the micro-ticks, where the executor checks it."""
        for call in flat(self.plan.initial):
            if isinstance(call, planmod.Get) and call.check and call.dst is None:
                non_finite(self.plan, call, time)

    def _set_parameters(self, name, slave, values):
        """Set ``values`` (variable -> value): one batch per FMI type, in the order
        given within it; Strings one by one."""
        md = self.models[name]
        by_type: dict[str, tuple[list, list]] = {}
        for var, value in values.items():
            v = md.variable(var, name)
            if v.type == "String":
                slave.set_string([v.value_reference], [str(value)])
                continue
            vrs, vals = by_type.setdefault(v.type, ([], []))
            vrs.append(v.value_reference)
            vals.append(value)
        for type_, (vrs, vals) in by_type.items():
            batch = slave.batch(type_, vrs)
            batch.values[:] = vals
            slave.set(batch)

    def _run(self, run, first, *args):
        """``run(first, *args)`` of the executor; the clock follows it, also when a
        call fails (then it stands at the failing micro-tick, as the error says)."""
        ex = self.executor
        try:
            run(first, *args)
        finally:
            self._tick, self.time = ex.tick, ex.time

    def step(self) -> float:
        """Advance to the next base communication point (or the stop time); return it."""
        if self.done:
            raise SimulationError(f"the run already reached its stop time {self.stop:.9g} s")
        if self._tick == self._ticks:  # only the shortened last step is left
            self._finish()
            return self.time
        end = min((self._tick // self.ticks_per_step + 1) * self.ticks_per_step, self._ticks)
        self._run(self.executor.run_ticks, self._tick, end)
        # at the stop time: bring slower components up to it now. Short of it: the last
        # full communication point is returned (and recorded) on its own, and the
        # shortened step to the stop time is the next call
        if (self._tick == self._ticks
                and self.stop - self.time <= _tolerance(self.start, self.stop, self._delta)):
            self._finish()
        return self.time

    def advance(self, times, rows, deadline=None):
        """Up to ``len(times)`` calls of :meth:`step`, each sampled into ``times[k]`` and
        ``rows[k]`` (:meth:`sample`); return ``(k, error)``.

        ``k`` steps were made and sampled; ``error`` is None, or the exception the next
        step raised (a failure, a signal's KeyboardInterrupt), for the caller to raise
        once it has the ``k`` samples. Whole base steps but the run's last go to the
        executor in one call (the last, with whatever ends the run, is :meth:`step`'s);
        the results are those of calling :meth:`step` and :meth:`sample` in turn.
        ``deadline`` (``time.monotonic()`` seconds): return after the step that passes
        it, even if fewer than ``len(times)``.
        """
        k, n, tps = 0, len(times), self.ticks_per_step
        try:
            whole = min(n, (self._ticks - self._tick) // tps - 1)
            if not self.done and whole > 0 and self._tick % tps == 0:
                first = self._tick
                try:
                    self._run(self.executor.run_steps, first, times[:whole], rows[:whole],
                              deadline)
                finally:
                    k = (self._tick - first) // tps
                if k < whole:  # the deadline passed
                    return k, None
            while k < n and not self.done:
                times[k] = self.step()
                self.sample(rows[k])
                k += 1
        except BaseException as exc:  # noqa: BLE001 - the caller raises it, after the samples
            return k, exc
        return k, None

    def _finish(self):
        """Bring every component to exactly the stop time with one shortened step."""
        behind = [(self.slaves[c], last) for c, last in
                  _last_points(self.period, self._ticks, self.start, self.stop, self._delta)]
        self.time = self.stop
        for slave, last in behind:
            slave.do_step(last, self.stop - last)
        if behind:
            self.executor.run_calls(self.plan.full, self.stop)
            if not self.allow_nonfinite:
                self._refuse_non_finite_outputs(self.stop)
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

    def sample(self, out):
        """The recorded variables' current values, into ``out``."""
        return self.plan.y.take(self.plan.record_idx, out=out)

    def terminate(self):
        for slave in self.slaves.values():
            slave.terminate()


def executor_for(plan, fast: bool = True) -> Executor:
    """The C executor where it can run ``plan`` (and ``fast``), else the Python one."""
    c = fastloop.CExecutor.of(plan) if fast else None
    return PythonExecutor(plan) if c is None else c


def _check_slaves(slaves: dict) -> None:
    """Every slave must offer what :class:`cosim.slave.Slave` declares (a TypeError,
    naming what it lacks: a bug of the host that made it, not the user's). Checked once
    per class (a Protocol's isinstance is slow: 10,000 slaves)."""
    good = set()
    for name, slave in slaves.items():
        if type(slave) in good:
            continue
        if isinstance(slave, Slave):
            good.add(type(slave))
        else:
            lacks = sorted(m for m in (*Slave.__abstractmethods__, "name")
                           if not hasattr(slave, m))
            raise TypeError(f"slave {name!r}: a {type(slave).__name__} is not a "
                            f"cosim.slave.Slave (it lacks {', '.join(lacks)})")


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
    ticks_per_step, period = planmod.periods(rates)
    delta = step / ticks_per_step
    return dict(_last_points(period, _whole_ticks(start, stop, delta), start, stop, delta))
