"""Run the report's co-simulations on the study engine's worker processes.

The runs go to a local Dask cluster (:func:`cosim.studies.task_pool`, the engine of
``cosim study``): worker processes of one thread each, which run one co-simulation
after another (the FMUs of one run are freed before the next; our FMUs' bundled
packages have names unique to their build and unit, so runs in one interpreter do not
see each other's modules). At most two workers: the demo's machine has two cores. A
run may depend on another (the pressure replay of the paper replays the force demand
of the ideal-actuator run): it is submitted as soon as its parent has finished, so
independent runs keep both workers busy. A worker that dies is replaced and its run
given to the other.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from cosim import guards
from cosim.errors import CosimError


class PaperError(CosimError):
    """The report cannot run or a run failed; one line naming the run or file."""


@dataclass
class Run:
    """One co-simulation of the report.

    Attributes
    ----------
    name : str
        Key of the run in the report, e.g. ``"qc_step_lqr"``.
    system : str or object
        Path of an .ssd, or a ``cosim`` System built in code (picklable).
    stop, step : float
        Stop time and base communication step, s.
    params : dict
        ``{"component.variable": value}`` start values.
    record : list of str
        Variables to record, ``"component.variable"``.
    label : str
        One line for the progress output.
    after : str or None
        Name of a run that must finish first.
    prepare : callable or None
        ``prepare(parent_results) -> None``, called in the parent process once `after`
        has finished and before this run starts (e.g. writes the replay table).
    rename : dict
        Recorded name -> name in the results (e.g. a Table's ``y[1]`` -> ``road.z_r``).
    """

    name: str
    system: object
    stop: float
    step: float
    params: dict = field(default_factory=dict)
    record: list = field(default_factory=list)
    label: str = ""
    after: str | None = None
    prepare: Callable | None = None
    rename: dict = field(default_factory=dict)


def simulate_to_arrays(system, stop, step, params, record):
    """Worker body: one ``cosim.simulate`` call, returned as plain arrays (picklable).

    Returns
    -------
    dict
        ``"time"`` (s) and one array per recorded variable; ``"_units"`` maps names to
        units; ``"_wall"`` is the wall time of the simulation, s. A user error of the
        run (a ``CosimError``) comes back as ``{"_error": message}``.
    """
    import warnings

    import cosim  # imported in the worker: the parent never loads an FMU

    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", cosim.CosimWarning)
            res = cosim.simulate(system, stop=stop, step=step, params=params, record=record)
    except CosimError as exc:
        # Returned, not raised: the error is the run's, not the worker's, and a user
        # error's class need not unpickle on the other side.
        return {"_error": str(exc)}
    data = res.data
    out = {name: np.array(data[name]) for name in data.dtype.names}
    if "time" not in out:
        out["time"] = np.array(data[data.dtype.names[0]])
    out["_units"] = dict(getattr(res, "units", {}) or {})
    out["_wall"] = time.perf_counter() - t0
    # where the run left the units' declared ranges, and their declared results
    # (cosim.guards): said by the parent's log, not as warnings of a worker
    out["_outside"] = list(res.meta.get("warnings", []))
    out["_summary"] = dict(res.meta.get("summary", {}))
    guarded = {guards.warning_text(w) for w in out["_outside"]}
    out["_warnings"] = [str(w.message) for w in caught
                        if issubclass(w.category, cosim.CosimWarning)
                        and str(w.message) not in guarded]
    return out


def _submit(pool, run):
    pool.submit(run.name, simulate_to_arrays, run.system, run.stop, run.step,
                dict(run.params), list(run.record))


def run_all(runs, workers=2, log=None):
    """Run `runs` (respecting ``after``) on up to `workers` worker processes.

    Parameters
    ----------
    runs : list of Run
    workers : int
        Worker processes (the project's rule: at most 2).
    log : callable, optional
        ``log(str)`` for one progress line per finished run; default prints to stdout.

    Returns
    -------
    dict
        Run name -> result dict of :func:`simulate_to_arrays`.

    Raises
    ------
    PaperError
        If a run fails; one line naming the run, with the first line of its error.
    """
    from cosim.studies import task_pool

    log = log or (lambda s: print(s, flush=True))
    by_name = {r.name: r for r in runs}
    for r in runs:
        if r.after is not None and r.after not in by_name:
            raise PaperError(f"paper: run {r.name!r} waits for unknown run {r.after!r}")
    done, results = 0, {}
    waiting = [r for r in runs if r.after is not None]
    t_start = time.perf_counter()
    with task_pool(workers=max(1, min(workers, 2))) as pool:
        for r in runs:
            if r.after is None:
                _submit(pool, r)
        while len(pool):
            for out in pool.collect():
                r = by_name[out.key]
                error = out.error if not out.ok else out.value.get("_error")
                if error is not None:
                    first = (str(error).strip().splitlines() or ["failed"])[0]
                    raise PaperError(f"paper: run {r.name!r} failed: {first}")
                results[r.name] = {r.rename.get(k, k): v for k, v in out.value.items()}
                done += 1
                log(f"[{done:2d}/{len(runs)}] {r.label or r.name:<55s} "
                    f"{results[r.name]['_wall']:5.1f} s  (elapsed {time.perf_counter() - t_start:5.1f} s)")
                for line in outside_lines(results[r.name]):
                    log(line)
                for child in [c for c in waiting if c.after == r.name]:
                    waiting.remove(child)
                    if child.prepare is not None:
                        child.prepare(results[r.name])
                    _submit(pool, child)
    return results


def outside_lines(result, indent="        "):
    """The log's lines of a run's warnings: the ranges its units left (one line: what,
    for how long, from when) and any other warning of the master, one each."""
    outside = result.get("_outside") or []
    lines = [f"{indent}outside: " + "; ".join(
        f"{guards.describe(w)} {w['duration']:.3g} s from t = {w['first_time']:.6g} s"
        for w in outside)] if outside else []
    return lines + [f"{indent}warning: {text}" for text in result.get("_warnings") or []]


def ensure_dir(path):
    """Create `path` (and parents) and return it as a Path."""
    p = Path(path)
    p.mkdir(parents=True, exist_ok=True)
    return p
