"""The master's schedule as data: a :class:`Plan` of named records, built once.

:func:`build` turns what the algorithm is given (slaves, model descriptions, resolved
connections, rates, Gauss–Seidel or Jacobi) into everything a run executes:

- the value vector ``y``, one slot per variable read (a get batch's Reals contiguous,
  so that an ``fmi2GetReal`` writes straight into ``y``), and the recorded slots;
- for every phase of the multi-rate cycle (micro-tick ``m`` runs phase ``m % cycle``),
  the :class:`Step` of each component due at its end, then the exchanges in schedule
  order: a :class:`Get` of outputs into ``y``, a :class:`Set` of inputs from ``y``
  (with its :class:`Conversion` where the connection has a unit conversion, a
  transformation or a non-Real type), a :class:`Loop` around an algebraic loop's;
- every exchange once in Gauss–Seidel order (initialization) and once in the
  algorithm's order (after the shortened last step).

This is where the order of :func:`cosim.graph.schedule` (variables in dependency
order, grouped by component) becomes calls: per phase, the operations of the
components due (:func:`_calls`), one batch per FMI type, in Jacobi mode every get
before every set. The executors (:mod:`cosim.executor`, :mod:`cosim.fastloop`) run a
plan; they make no decisions of their own about what is called in which order.

Every batch and slot is made here once; the records hold the slave's
:class:`~cosim.slave.RawCalls` (or None) so that an executor never asks a slave again.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import NamedTuple, Union

import numpy as np

from . import graph as graphmod
from .errors import SystemDescriptionError
from .slave import DTYPES, Batch, RawCalls, Slave


class Step(NamedTuple):
    """``fmi2DoStep`` of one slave at the micro-ticks ``m`` of its phase: from
    ``t0 + (m + 1 - period)·δ`` by ``period·δ``, ending at the tick's end."""

    component: str
    slave: Slave
    #: the component's step in micro-ticks
    period: int
    raw: RawCalls | None


class Get(NamedTuple):
    """``fmi2Get<type>`` of one batch of one slave's outputs into their slots of ``y``."""

    component: str
    slave: Slave
    #: a Real batch's values are its (contiguous) slots of ``y``: got in place
    batch: Batch
    #: the slots a non-Real batch's values are copied to after the call; None for Reals
    dst: np.ndarray | None
    raw: RawCalls | None
    #: a Real batch: a value that is not a finite number stops the run
    #: (:class:`~cosim.errors.NonFiniteOutput`) in the micro-ticks (the executors
    #: check it right after the call, before any set hands it on)
    check: bool = False


class Conversion(NamedTuple):
    """What a set does to the values it takes from ``y``: ``u = factor·y + offset``
    (the connections' unit conversions and LinearTransformations), then the cast to
    the batch's type: Boolean ``u != 0``, Integer and Enumeration ``u`` rounded half
    to even; a String batch takes the texts of the codes in ``y`` (:class:`Texts`)."""

    factor: np.ndarray
    offset: np.ndarray
    #: an Enumeration batch: per value, ``(variable, {item: value})`` of its type where
    #: the FMU lists the items (else None): a value that is none of them is an error
    items: tuple | None = None


class Texts:
    """The String values of a run, each kept once: the slot of ``y`` of a String
    variable holds its code, the index of its text in :attr:`values` (0: ``""``), so
    that Strings move through ``y``, the recorded rows and algebraic loops as numbers
    do (the same text, the same code)."""

    def __init__(self):
        self.values = [""]
        self._codes = {"": 0}

    def code(self, text: str) -> int:
        code = self._codes.get(text)
        if code is None:
            code = self._codes[text] = len(self.values)
            self.values.append(text)
        return code


class Set(NamedTuple):
    """``fmi2Set<type>`` of one batch of one slave's inputs from slots of ``y``."""

    component: str
    slave: Slave
    batch: Batch
    #: the slots of ``y`` (the connected outputs) the batch's values come from
    src: np.ndarray
    #: None: Reals taken as they are (factor 1, offset 0)
    conversion: Conversion | None
    raw: RawCalls | None


class Loop(NamedTuple):
    """An algebraic loop: ``calls`` repeated until every watched slot of ``y`` changes
    by at most ``atol + rtol·|y|`` from one sweep to the next (at most ``max_iter``
    sweeps, else the run fails naming ``names``)."""

    calls: tuple  # of Get | Set
    watch: np.ndarray
    names: tuple[str, ...]
    rtol: float
    atol: float
    max_iter: int


Call = Union[Get, Set, Loop]


class Phase(NamedTuple):
    """What micro-tick ``m`` with ``m % cycle == index`` does: the steps, then the calls."""

    steps: tuple[Step, ...]
    calls: tuple[Call, ...]


@dataclass(frozen=True, eq=False)
class Plan:
    """Everything a run executes, built once by :func:`build` (the arrays are the
    run's state: ``y`` is written by the executors)."""

    #: the value vector: one slot per variable read
    y: np.ndarray
    #: (component, variable) -> its slot of ``y``
    slot: dict
    #: the recorded (component, variable) pairs and their slots
    record: tuple
    record_idx: np.ndarray
    #: the base step ``H`` and the micro-tick ``δ = H / ticks_per_step``, s
    step: float
    delta: float
    ticks_per_step: int
    #: component -> its step in micro-ticks; the phases repeat every ``cycle`` ticks
    period: dict
    cycle: int
    #: ``phases[m % cycle]`` runs at micro-tick ``m``
    phases: tuple[Phase, ...]
    #: every exchange in Gauss–Seidel order: initialization
    initial: tuple[Call, ...]
    #: every exchange in the algorithm's order: after the shortened last step
    full: tuple[Call, ...]
    #: the variable-level schedule (:func:`cosim.graph.schedule`) the calls come from
    schedule: tuple
    #: the texts of String variables, whose slots of ``y`` hold codes into it
    texts: Texts
    #: the recorded String variables, ``component.variable``
    string_columns: tuple = ()
    #: one byte per slot of ``y``: 1 where a checked get (:attr:`Get.check`) stops the
    #: run at a value that is not finite; the algorithm clears it, after
    #: initialization, for an output nobody reads that has no finite value from the
    #: start (a table's column it has no data for): what is checked is an output that
    #: turns NaN or infinite
    watch: np.ndarray = None


def periods(rates: dict) -> tuple[int, dict]:
    """Micro-ticks per base step and each component's period in micro-ticks."""
    r = {c: Fraction(rate) for c, rate in rates.items()}
    for c, rate in r.items():
        if rate <= 0 or (rate.numerator != 1 and rate.denominator != 1):
            raise SystemDescriptionError(f"component {c!r}: rate {rate} must be n or 1/n")
    ticks_per_step = math.lcm(*(q.denominator for q in r.values())) if r else 1
    return ticks_per_step, {c: int(q * ticks_per_step) for c, q in r.items()}


def build(slaves: dict, models: dict, connections, step: float, *, rates=None,
          jacobi: bool = False, record=None, rtol=1e-10, atol=1e-12,
          max_iter=100, check_finite: bool = True) -> Plan:
    """The plan of a run; see :class:`cosim.algorithm.FixedStepAlgorithm` for the
    arguments (``jacobi``: the Jacobi order instead of Gauss–Seidel; ``check_finite``:
    every Real get is a :attr:`Get.check`). Raises SystemDescriptionError for a rate
    that is neither n nor 1/n, or a variable of a type that cannot be exchanged."""
    return _Builder(slaves, models, connections, step, rates or {}, jacobi, record,
                    (rtol, atol, max_iter), check_finite).plan()


class _Builder:
    def __init__(self, slaves, models, connections, step, rates, jacobi, record, tol,
                 check_finite=True):
        self.slaves, self.models, self.jacobi, self.tol = slaves, models, jacobi, tol
        self.check_finite = check_finite
        self.step = float(step)
        self.ticks_per_step, self.period = periods({c: rates.get(c, 1) for c in slaves})
        self.connections = [c for c in connections if c.start[0] and c.end[0]]
        if record is None:  # Strings only when asked for (default_record)
            record = default_record(models)
        self.record = tuple(record)
        ft = {c: md.feedthrough for c, md in models.items()}
        outs = [r for r in self.record if models[r[0]].variables[r[1]].causality == "output"]
        g = graphmod.build(ft, [(c.start, c.end) for c in self.connections], outs)
        self.schedule = tuple(graphmod.schedule(g, list(slaves)))
        self.raw = {c: s.raw_calls() for c, s in slaves.items()}
        self._allocate()
        self._made = {}  # (kind, component, variables) -> its records, made once

    def plan(self) -> Plan:
        cycle = math.lcm(*self.period.values()) if self.period else 1
        everyone = set(self.slaves)
        return Plan(
            y=self.y, slot=self.slot, record=self.record,
            record_idx=np.array([self.slot[r] for r in self.record], dtype=np.intp),
            step=self.step, delta=self.step / self.ticks_per_step,
            ticks_per_step=self.ticks_per_step, period=dict(self.period), cycle=cycle,
            phases=tuple(self._phase(r) for r in range(cycle)),
            initial=self._calls(everyone, jacobi=False),
            full=self._calls(everyone, jacobi=self.jacobi),
            schedule=self.schedule, texts=Texts(), watch=np.ones(len(self.y), dtype=np.uint8),
            string_columns=tuple(f"{c}.{v}" for c, v in self.record
                                 if self._type(c, v) == "String"))

    def _allocate(self):
        """Give every read variable a slot of ``y``; a get batch's Reals are contiguous."""
        self.slot = {}
        for op in _flatten(self.schedule):
            if op.kind == "get":
                for var in sorted(op.variables, key=lambda v: self._type(op.component, v) != "Real"):
                    self.slot[(op.component, var)] = len(self.slot)
        self.extra = {}  # recorded outputs nobody reads: got at the end of each phase
        for comp, var in self.record:
            if (comp, var) not in self.slot:
                self.extra.setdefault(comp, []).append(var)
                self.slot[(comp, var)] = len(self.slot)
        self.y = np.zeros(len(self.slot))
        self.source = {c.end: c for c in self.connections}

    def _type(self, comp, var):
        return self.models[comp].variables[var].type

    def _phase(self, r) -> Phase:
        """Micro-tick ``m`` with ``m % cycle == r``: those whose step ends there step."""
        due = [c for c, p in self.period.items() if (r + 1) % p == 0]
        steps = tuple(Step(c, self.slaves[c], self.period[c], self.raw[c]) for c in due)
        return Phase(steps, self._calls(set(due), self.jacobi))

    def _calls(self, active, jacobi) -> tuple:
        """The exchanges of the components in ``active``, in schedule order (Jacobi:
        every get first, then every set, loops not iterated)."""
        ops = self.schedule
        if jacobi:
            flat = [op for op in _flatten(ops) if op.component in active]
            ops = [op for op in flat if op.kind == "get"] + [op for op in flat if op.kind == "set"]
        out = []
        for op in ops:
            if isinstance(op, graphmod.Loop):
                sub = [o for o in op.ops if o.component in active]
                if sub:
                    gets = [(o.component, v) for o in sub if o.kind == "get" for v in o.variables]
                    calls = tuple(c for o in sub for c in self._records(o))
                    out.append(Loop(calls, np.array([self.slot[g] for g in gets], dtype=np.intp),
                                    op.variables, *self.tol))
            elif op.component in active:
                out += self._records(op)
        for comp, names in self.extra.items():
            if comp in active:
                out += self._records(graphmod.Op("get", comp, tuple(names)))
        return tuple(out)

    def _records(self, op) -> tuple:
        """The Get or Set records of one scheduled operation, one per FMI type (Real
        first); made once and shared by every phase that runs the operation."""
        key = (op.kind, op.component, op.variables)
        if key not in self._made:
            by_type = {}
            for var in op.variables:
                by_type.setdefault(self._type(op.component, var), []).append(var)
            self._made[key] = tuple(self._record(op, type_, names) for type_, names in
                                    sorted(by_type.items(), key=lambda kv: kv[0] != "Real"))
        return self._made[key]

    def _record(self, op, type_, names):
        comp = op.component
        if type_ not in DTYPES and type_ != "String":
            raise SystemDescriptionError(
                f"component {comp!r}: variable {names[0]!r} of type {type_} cannot be exchanged")
        md, slave, raw = self.models[comp], self.slaves[comp], self.raw[comp]
        if type_ == "String":
            raw = None  # fmi2GetString/fmi2SetString: through the slave, in Python
        vrs = [md.variables[v].value_reference for v in names]
        if op.kind == "get":
            idx = [self.slot[(comp, v)] for v in names]
            if type_ == "Real":
                return Get(comp, slave, slave.batch(type_, vrs, out=self.y[idx[0]:idx[-1] + 1]),
                           None, raw, self.check_finite)
            return Get(comp, slave, slave.batch(type_, vrs), np.array(idx, dtype=np.intp), raw)
        conns = [self.source[(comp, v)] for v in names]
        src = np.array([self.slot[c.start] for c in conns], dtype=np.intp)
        fac = np.array([c.factor for c in conns])
        off = np.array([c.offset for c in conns])
        plain = type_ in ("Real", "String") and np.all(fac == 1.0) and np.all(off == 0.0)
        items = None
        if type_ == "Enumeration" and any(md.variables[v].items for v in names):
            items = tuple((v, md.variables[v].items) if md.variables[v].items else None
                          for v in names)
        return Set(comp, slave, slave.batch(type_, vrs), src,
                   None if plain else Conversion(fac, off, items), raw)


def default_record(models: dict) -> list:
    """What a run records when not told: every output of every component but those of
    type String (text, recorded when named: :func:`unrecorded_strings` says which)."""
    return [(c, v.name) for c, md in models.items() for v in md.by_causality("output")
            if v.type != "String"]


def unrecorded_strings(models: dict) -> list[str]:
    """The String outputs :func:`default_record` leaves out, ``component.variable``."""
    return [f"{c}.{v.name}" for c, md in models.items() for v in md.by_causality("output")
            if v.type == "String"]


def _flatten(ops):
    for op in ops:
        if isinstance(op, graphmod.Loop):
            yield from op.ops
        else:
            yield op
