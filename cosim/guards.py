"""Where a run leaves the range in which its FMUs say their models hold, and the
results they declare: what the ``pneusim`` vendor annotations (docs/interfaces.md,
read by :mod:`cosim.modeldesc`) ask of a master, for any FMU that declares them.

- Before a run, :func:`step_limits`: every component stepped at more than the
  largest communication step its FMU declares (``MaxStep``), with the step given.
- During it, :class:`Guards`, an observer: every variable with a declared range
  (``Check``), tested per block of samples in NumPy (no work per step in the fast
  path): how often it left the range, when first, for how long in all, how far.
- After it, the final values of the variables the FMUs declare results of a run
  (``Summary``), in their unit and their unit's DisplayUnits, a special value
  (``Label``) in its words.
"""
from __future__ import annotations

import numpy as np

from .observers import Observer
from .text import number as _num


def step_limits(system, models, step) -> list[str]:
    """One message per component whose communication step (its rate times the base
    ``step``) exceeds the largest step its FMU declares; [] without a step."""
    if step is None or not step > 0:
        return []
    out = []
    for name, comp in system.components.items():
        md = models.get(name)
        if md is None or md.max_step is None:
            continue
        h = step * float(comp.rate)
        if h > md.max_step.value * (1 + 1e-12):
            given = f"step {_num(h)} s" if comp.rate == 1 else \
                f"step {_num(h)} s (rate {comp.rate} of the base step {_num(step)} s)"
            out.append(f"component {name!r} ({md.path.name}): {given} exceeds its largest "
                       f"step {md.max_step.value:.3g} s: {md.max_step.reason}")
    return out


def watched(models, columns=None) -> list[tuple[str, str]]:
    """``(component, variable)`` of every declared Check and Summary variable (those
    not among ``columns``, if given): what :class:`Guards` must see recorded."""
    have = set(columns or ())
    out = []
    for comp, md in models.items():
        for var in (*md.checks, *md.summary):
            name = f"{comp}.{var}"
            if name not in have and (comp, var) not in out and var in md.variables:
                out.append((comp, var))
    return out


class _Watch:
    """One side of one Check: samples below ``min`` (side "below") or above ``max``."""

    __slots__ = ("component", "variable", "column", "side", "limit", "reason", "boolean",
                 "count", "first", "duration", "extreme", "active")

    def __init__(self, component, variable, column, side, limit, reason, boolean=False):
        self.component, self.variable, self.column = component, variable, column
        self.boolean = boolean
        self.side, self.limit, self.reason = side, limit, reason
        self.count, self.first, self.duration = 0, None, 0.0
        self.extreme, self.active = None, False

    def take(self, times, x, dt, bad):
        """A block: ``x`` the samples at ``times``, ``bad`` those outside, ``dt`` the
        interval up to each sample."""
        starts = bad.copy()
        starts[1:] &= ~bad[:-1]
        starts[0] &= not self.active
        self.count += int(np.count_nonzero(starts))
        if self.first is None:
            self.first = float(times[int(np.argmax(bad))])
        self.duration += float(dt[bad].sum())
        worst = float(x[bad].min() if self.side == "below" else x[bad].max())
        if self.extreme is None:
            self.extreme = worst
        else:
            self.extreme = min(self.extreme, worst) if self.side == "below" else \
                max(self.extreme, worst)
        self.active = bool(bad[-1])

    def record(self) -> dict:
        return {"component": self.component, "variable": self.variable,
                "kind": f"{self.side} {'min' if self.side == 'below' else 'max'}",
                "first_time": self.first, "duration": self.duration, "count": self.count,
                "limit": self.limit, "extreme": self.extreme, "reason": self.reason,
                "boolean": self.boolean}


class Guards(Observer):
    """Watch the declared ranges and keep the declared results of a run.

    Put it first among the observers: at :meth:`finish` it adds ``warnings`` (list of
    ``{component, variable, kind, first_time, duration, count, limit, extreme,
    reason}``, by first time) and ``summary`` (``{component.variable: {value, unit,
    text, display}}``) to the run's ``meta``, which the CSV sidecar writes after it.
    A sample outside a range counts the interval up to it (one communication step) in
    ``duration``; ``count`` is the number of separate excursions.

    Parameters
    ----------
    models : dict[str, cosim.modeldesc.ModelDescription]
    """

    def __init__(self, models):
        self.models = models
        self.warnings: list[dict] = []
        self.summary: dict[str, dict] = {}

    def start(self, columns, units, meta):
        index = {c: i for i, c in enumerate(columns)}
        self._meta, self._units = meta, units
        self._watches = []
        for comp, md in self.models.items():
            for var, check in md.checks.items():
                i = index.get(f"{comp}.{var}")
                if i is None:
                    continue
                boolean = md.variables[var].type == "Boolean" if var in md.variables else False
                for side, limit in (("below", check.min), ("above", check.max)):
                    if limit is not None:
                        self._watches.append(_Watch(comp, var, i, side, limit, check.reason,
                                                    boolean))
        self._results = [(f"{comp}.{var}", index[f"{comp}.{var}"], md, var)
                         for comp, md in self.models.items() for var in md.summary
                         if f"{comp}.{var}" in index]
        w = self._watches
        self._columns = np.array([x.column for x in w], dtype=np.intp)
        self._limits = np.array([x.limit for x in w], dtype=float)
        # outside: (x - limit) * sign < 0, sign +1 below a min, -1 above a max
        self._signs = np.array([1.0 if x.side == "below" else -1.0 for x in w])
        self._last_t, self._last = None, None

    def observe(self, t, values):
        self.observe_block(np.array([t]), values[None, :])

    def observe_block(self, times, rows):
        """A few array operations per block for all the ranges at once; a range's
        own work only in a block where it was left (or ended outside)."""
        if not len(times):
            return
        if len(self._watches):
            x = rows[:, self._columns]
            bad = (x - self._limits) * self._signs < 0.0  # NaN: not outside
            hit = bad.any(axis=0)
            if hit.any():
                dt = np.diff(times, prepend=times[0] if self._last_t is None else self._last_t)
                for k in np.flatnonzero(hit):
                    self._watches[k].take(times, x[:, k], dt, bad[:, k])
            for k in np.flatnonzero(~hit):
                self._watches[k].active = False
        self._last_t = float(times[-1])
        self._last = rows[-1, [i for _, i, _, _ in self._results]].copy() \
            if self._results else None

    def finish(self, error):
        self.warnings = sorted((w.record() for w in self._watches if w.count),
                               key=lambda r: (r["first_time"], r["component"], r["variable"]))
        self.summary = {}   # none without a sample (a run that failed in initialization)
        for k, (name, _, md, var) in enumerate(self._results if self._last is not None else ()):
            self.summary[name] = result(md, var, float(self._last[k]))
        self._meta["warnings"] = self.warnings
        self._meta["summary"] = self.summary


def result(md, var: str, value: float) -> dict:
    """One declared result: its value and unit, its words (a Label's, else the value
    in its unit and in each DisplayUnit of the unit), and those DisplayUnit values."""
    v = md.variables[var]
    unit = v.unit or ""
    label = md.labels.get(var, {}).get(value)
    display = {name: f * value + o for name, f, o in md.display_units.get(unit, ())}
    if label is not None:
        text = label
    elif display:
        text = ", ".join(f"{_num(x, 4)} {n}" for n, x in display.items())
    else:
        text = f"{_num(value, 6)} {unit}".rstrip()
    return {"value": value, "unit": unit, "text": text, "display": display,
            "description": v.description or ""}


def describe(w: dict) -> str:
    """What a :class:`Guards` warning is about: ``actuator.T below 200``, or, for a
    Boolean, ``controller.saturated true``."""
    if w.get("boolean"):  # a flag: true (above 0) or false (below 1)
        what = "true" if w["kind"].startswith("above") else "false"
    else:
        what = f"{w['kind'].split()[0]} {_num(w['limit'])}"
    return f"{w['component']}.{w['variable']} {what}"


def warning_text(w: dict) -> str:
    """A :class:`Guards` warning as one line: what, when first, how often and long,
    how far, and the FMU's reason."""
    times = "once" if w["count"] == 1 else f"{w['count']} times"
    extreme = "" if w.get("boolean") else f" (extreme {_num(w['extreme'], 6)})"
    return (f"{describe(w)} from t = {_num(w['first_time'], 6)} s, {times}, "
            f"{_num(w['duration'], 4)} s in all{extreme}: {w['reason']}")
