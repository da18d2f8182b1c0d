"""The public API: load a system, simulate it, get the results as NumPy arrays.

    import cosim
    res = cosim.simulate("examples/quarter_car_passive.ssd", stop=2.0)
    res["car.a_s"]          # the sprung acceleration at every communication point
    res.units["car.a_s"]    # "m/s2"

A system can be built in code with :class:`cosim.System` and written with
:func:`cosim.save` (``.ssd`` or, by suffix, ``.ssp`` with the FMUs inside).
"""
from __future__ import annotations

import copy
import hashlib
import math
import platform
import sys
import tempfile
import shutil
import warnings
from pathlib import Path

import numpy as np

from . import __version__, cache, interrupts, native
from .algorithm import FixedStepAlgorithm
from .errors import CosimError, CosimWarning, FmuLoadError, SystemDescriptionError, UsageError
from .execution import Execution
from .guards import Guards, step_limits, warning_text, watched
from .messages import MessageLog
from .observers import CsvRecorder, MemoryRecorder, ProgressBar, Subset
from .system import BindingSource, System, split_name


#: a run of more steps than this says how many before it starts
LONG_RUN = 1e8


class Results:
    """The samples of a run: ``data`` has fields ``time`` and ``component.variable``.

    A run written to a CSV (``out=``) keeps no copy of its samples in memory (unless
    ``memory=True``): ``data`` reads them back from that file the first time it is
    used. :attr:`samples` and :attr:`last_time` never need to read it.
    """

    def __init__(self, data: np.ndarray | None, units: dict[str, str], meta: dict | None = None,
                 *, csv: Path | None = None, columns=(), samples: int | None = None,
                 last_time: float | None = None):
        self._data, self.units, self.meta = data, units, dict(meta or {})
        self._csv, self._columns = csv, ("time", *columns)
        self._samples = samples if data is None else len(data)
        self._last = last_time if data is None or not len(data) else float(data["time"][-1])

    @property
    def data(self) -> np.ndarray:
        if self._data is None:
            from .observers import read_samples

            self._data = read_samples(self._csv, self._columns, self.meta.get("strings", ()))
        return self._data

    @property
    def samples(self) -> int:
        """How many samples (rows) the run made."""
        return self._samples

    @property
    def last_time(self) -> float | None:
        """The time of the last sample, s."""
        return self._last

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self.columns:
            raise KeyError(f"{name!r} was not recorded; recorded: {', '.join(self.columns)}")
        return self.data[name]

    @property
    def columns(self) -> tuple[str, ...]:
        return self._columns if self._data is None else self._data.dtype.names


def load(path: str | Path, parameter_sets=()) -> System:
    """Read a system from an ``.ssd`` or ``.ssp`` (with optional ``.ssv`` parameter sets)."""
    from . import ssp

    return ssp.read(path, parameter_sets)


def save(system: System | str | Path, path: str | Path) -> Path:
    """Write ``system`` as SSP 1.0: an ``.ssd`` (FMU sources relative to it) or, by
    suffix, an ``.ssp`` archive with the FMUs inside; validated against the SSP XSD.

    The inverse of :func:`load`. ``system`` may also be the path of an ``.ssd``/``.ssp``,
    which is loaded first (an ``.ssd`` to ``.ssp`` packs the FMUs). It writes the system
    as it is; ``cosim export`` (:func:`cosim.resolve.export_ssp`) also checks an ``.ssd``
    against its FMUs and declares every connected variable's type and unit, which some
    other tools need.
    """
    from . import ssp

    if isinstance(system, (str, Path)):
        system = load(system)
    elif not isinstance(system, System):
        raise UsageError(f"save: expected a cosim.System or the path of an .ssd/.ssp, "
                         f"not {type(system).__name__}")
    return ssp.write(system, path)


def simulate(system_or_path, stop=None, step=None, params=None, record=None,
             algorithm="gauss-seidel", out=None, progress=False, *, start=None,
             observers=(), rtol=1e-10, atol=1e-12, max_iter=100, memory=None,
             isolate=None, step_timeout=None, strict=False, allow_nonfinite=False) -> Results:
    """Run a system with the fixed-step master and return its results.

    Parameters
    ----------
    system_or_path : System or str or Path
        A system built in code or the path of an ``.ssd``/``.ssp``.
    stop, step : float, optional
        Stop time and base communication step (s); default: the system's.
    params : dict or list of str, optional
        ``{"component.variable": value}`` overriding the system's parameter bindings,
        or ``["component.variable=value", ...]`` as on the command line; strings are
        converted to the variable's type (a bool is refused for a Real or an Integer).
    record : str or list of str, optional
        ``component.variable`` names to record (a str: one name); default every output
        but Strings (with a note naming them), which are recorded when named (their
        columns hold str; CSV-quoted in ``out``).
    algorithm : {"gauss-seidel", "jacobi"}
    out : str or Path, optional
        A CSV file written as the run goes, with a JSON sidecar of units and provenance,
        locked for this run (another run into it is refused, naming its pid).
    progress : bool
        A progress bar on stderr, shown only when stderr is a terminal.
    memory : bool, optional
        Keep every sample in memory as the run goes. Default: only when there is no
        ``out``; with one, the results read the samples back from it when asked for,
        so that a long run's memory does not grow with its length.
    isolate : "all" or str or list of str, optional
        Components whose FMUs run each in a process of its own (:mod:`cosim.isolate`),
        besides those the system marks so (``<pc:Component isolate="true"/>``): a name,
        ``"a,b"``, a list, or ``"all"``. Such an FMU's crash, exit or hang ends the run
        with :class:`~cosim.errors.SlaveLostError`, the samples so far kept.
    step_timeout : float, optional
        Seconds of wall time an isolated FMU may take to answer a call (a step); past
        it, its process is killed and the run fails naming it. Needs isolated
        components: an FMU in the master's process cannot be stopped within a call.
    strict : bool
        Refuse to run a component at a step above the largest its FMU declares
        (:func:`cosim.guards.step_limits`), and make a value an FMU did not take (it
        holds another one when read back after initialization) an error; else each
        is a warning.
    allow_nonfinite : bool
        Go on when an output turns NaN or infinite; by default the run stops there with
        one line naming the component, the variable and the time (the samples made so
        far kept, :class:`~cosim.errors.NonFiniteOutput`).

    Where the FMUs declare it (the ``pneusim`` annotations, :mod:`cosim.guards`), the
    run also watches their variables' ranges and keeps their declared results:
    ``Results.meta["warnings"]`` and ``["summary"]`` (in the sidecar too), and each
    excursion out of a range is a :class:`CosimWarning` at the end of the run.

    Called from the main thread, a SIGINT or SIGTERM stops the run as
    :class:`cosim.interrupts.Interrupted` (a KeyboardInterrupt), the CSV and the
    sidecar (``status`` ``interrupted``) kept as far as the run got.
    """
    if not isinstance(system_or_path, (System, str, Path)):
        raise UsageError(f"simulate: expected a cosim.System or the path of an .ssd/.ssp, "
                         f"not {type(system_or_path).__name__}")
    log = MessageLog()
    csv = None if out is None else CsvRecorder(out, messages=log)
    with interrupts.handling():
        if csv is not None:
            csv.check()  # the CSV and its sidecar: before the run, not after it
            csv.claim()
        try:
            return _simulate(system_or_path, stop, step, params, record, algorithm, csv,
                             progress, start, observers, (rtol, atol, max_iter),
                             out is None if memory is None else memory, log,
                             (isolate, step_timeout), strict, allow_nonfinite)
        except BaseException as exc:
            error = interrupts.attribute(exc)  # start-up cut short by a signal: the signal's
            if error is exc:
                raise
            raise error from None
        finally:
            if csv is not None:
                csv.release()


def _simulate(system_or_path, stop, step, params, record, algorithm, csv, progress, start,
              observers, tolerances, keep, log, isolation, strict=False,
              allow_nonfinite=False) -> Results:
    from .resolve import resolve, variable_step_needs

    system = (system_or_path if isinstance(system_or_path, System)
              else load(system_or_path))
    params = _param_dict(params)
    if isinstance(record, str):
        record = [record]
    identity = _identity(system_or_path, system)  # as given, before overrides and units
    system = copy.deepcopy(system)  # overrides must not leak into the caller's system
    resolve(system, algorithm).raise_if_errors()  # missing FMUs etc. first
    _apply_params(system, params)
    start, stop, step = _times(system, start, stop, step)
    steps = (stop - start) / step
    if steps > LONG_RUN:
        warnings.warn(f"system {system.name!r}: {steps:,.0f} steps of {step:g} s to "
                      f"t = {stop:g} s, more than {LONG_RUN:.0e}: this run is long "
                      "(SIGINT stops it, the rows so far kept)", CosimWarning, stacklevel=3)
    report = resolve(system, algorithm)  # again: the overrides count as bindings
    report.raise_if_errors()
    models = report.models
    limits = step_limits(system, models, step)
    if strict and limits:
        raise SystemDescriptionError(f"strict: {limits[0]}")
    for w in report.warnings + variable_step_needs(system, models, start, stop, step) + limits:
        warnings.warn(w, CosimWarning, stacklevel=3)
    parameters = {name: dict(comp.parameters) for name, comp in system.components.items()}
    recorded = _record_list(record, models)
    note = _strings_note(record, models)
    if note is not None:
        warnings.warn(note, CosimWarning, stacklevel=3)
    shown = None  # the user's columns, if the guards need more recorded
    if recorded is not None:
        extra = watched(models, [f"{c}.{v}" for c, v in recorded])
        if extra:
            shown, recorded = len(recorded), recorded + extra
    isolated, timeout = _isolation(system, *isolation)
    overrides = {name: system.components[c].parameters[v]
                 for name, (c, v) in ((n, split_name(n)) for n in params)}
    meta = _provenance(system, identity, models, start, stop, step, algorithm, parameters,
                       overrides)
    meta.update(isolated=sorted(isolated), step_timeout=timeout)
    memory = MemoryRecorder() if keep else None
    mine = [o for o in (memory, csv) if o is not None]
    if progress:
        mine.append(ProgressBar(stop, start))
    users = [*mine, *observers]
    if shown is not None:
        users = [Subset(o, shown) for o in users]
    guards = Guards(models)
    rtol, atol, max_iter = tolerances
    with _Slaves(system, models, log, isolated, timeout) as slaves:
        alg = FixedStepAlgorithm(slaves, models, report.connections, step,
                                 rates={n: c.rate for n, c in system.components.items()},
                                 algorithm=algorithm, record=recorded,
                                 rtol=rtol, atol=atol, max_iter=max_iter,
                                 allow_nonfinite=allow_nonfinite)
        execution = Execution(alg, [guards, *users], meta, strict=strict)
        execution.run(start, stop, parameters)
    meta = execution.meta  # with what the run added: parameters read back, warnings
    for w in guards.warnings:
        warnings.warn(warning_text(w), CosimWarning, stacklevel=3)
    columns = alg.columns if shown is None else alg.columns[:shown]
    known = alg.units  # a property that builds the dict: once, not per column
    units = {"time": "s", **{c: known[c] for c in columns if c in known}}
    if memory is not None:
        return Results(memory.data, units, meta)
    return Results(None, units, meta, csv=csv.path, columns=columns, samples=csv.rows,
                   last_time=csv.last_time)


def check(system_or_path, step=None, params=None, algorithm="gauss-seidel", *,
          strict=False):
    """Check a system against its FMUs as :func:`simulate` would run it, without
    running it: the :class:`~cosim.resolve.CheckReport` of ``cosim check``.

    ``params`` are applied as :func:`simulate` applies them (a value the FMU does not
    take is an error of the report, or raised here if it names no variable); a
    component stepped above the largest step its FMU declares (at ``step``, default
    the system's) is a warning of the report, a :class:`CosimWarning` too, or with
    ``strict`` an error.
    """
    from .resolve import resolve

    system = load(system_or_path) if isinstance(system_or_path, (str, Path)) else \
        copy.deepcopy(system_or_path)
    params = _param_dict(params)
    if params:
        first = resolve(system, algorithm)
        if not first.ok:
            return first
        _apply_params(system, params)
    report = resolve(system, algorithm)
    step = system.step if step is None else float(step)
    for text in step_limits(system, report.models, step):
        if strict:
            report.error(SystemDescriptionError(f"strict: {text}"))
        else:
            report.warnings.append(text)
            warnings.warn(text, CosimWarning, stacklevel=2)
    return report


class Simulator:
    """One system's FMUs instantiated once and run again and again (a study's worker).

    The first :meth:`run` loads and instantiates the FMUs; every later one resets
    every slave (``fmi2Reset``, :meth:`cosim.algorithm.FixedStepAlgorithm.reset`) and
    initializes it with that run's parameters: a run equals a fresh
    :func:`simulate` with the same parameters to the last bit (the slave protocol's
    guarantee, tests/test_algorithm.py). A run that fails frees the instances; the
    next one starts afresh.

    Parameters
    ----------
    system : System or str or Path
    stop, step, start, record, algorithm, rtol, atol, max_iter, allow_nonfinite
        As for :func:`simulate`, the same for every run.
    """

    def __init__(self, system, stop=None, step=None, record=None, algorithm="gauss-seidel",
                 *, start=None, rtol=1e-10, atol=1e-12, max_iter=100,
                 allow_nonfinite=False):
        from .resolve import resolve

        given = system
        if isinstance(system, (str, Path)):
            system = load(system)
        elif not isinstance(system, System):
            raise UsageError(f"Simulator: expected a cosim.System or the path of an "
                             f".ssd/.ssp, not {type(system).__name__}")
        self.identity = _identity(given, system)
        self.base = copy.deepcopy(system)
        resolve(self.base, algorithm).raise_if_errors()
        self.start, self.stop, self.step = _times(self.base, start, stop, step)
        self.record = [record] if isinstance(record, str) else record
        self.algorithm = algorithm
        self.options = {"rtol": rtol, "atol": atol, "max_iter": max_iter,
                        "allow_nonfinite": allow_nonfinite}
        self.runs = 0  # runs on the current instances
        self._slaves = self._alg = None

    def run(self, params=None, observers=()) -> Results:
        """One run with ``params`` (as :func:`simulate` takes them)."""
        from .resolve import resolve

        params = _param_dict(params)
        system = copy.deepcopy(self.base)
        _apply_params(system, params)
        report = resolve(system, self.algorithm)
        report.raise_if_errors()
        parameters = {name: dict(comp.parameters) for name, comp in system.components.items()}
        overrides = {name: system.components[c].parameters[v]
                     for name, (c, v) in ((n, split_name(n)) for n in params)}
        meta = _provenance(system, self.identity, report.models, self.start, self.stop,
                           self.step, self.algorithm, parameters, overrides)
        if self._alg is None:
            self._open(system, report)
        else:
            self._alg.reset()
        memory = MemoryRecorder()
        execution = Execution(self._alg, [memory, *observers], meta, free_slaves=False)
        try:
            execution.run(self.start, self.stop, parameters)
        except BaseException:
            self.close()  # an instance after an error may not be reset: start afresh
            raise
        self.runs += 1
        # the provenance as the run left it: the parameters read back, who ended it
        return Results(memory.data, {"time": "s", **memory.units}, execution.meta)

    def _open(self, system, report) -> None:
        slaves = _Slaves(system, report.models)
        self._alg = FixedStepAlgorithm(
            slaves.__enter__(), report.models, report.connections, self.step,
            rates={n: c.rate for n, c in system.components.items()},
            algorithm=self.algorithm, record=_record_list(self.record, report.models),
            **self.options)
        self._slaves, self.runs = slaves, 0

    def close(self) -> None:
        """Free the instances (the next run instantiates again)."""
        slaves, self._slaves, self._alg = self._slaves, None, None
        if slaves is not None:
            slaves.__exit__(None, None, None)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _isolation(system, isolate, step_timeout) -> tuple[set, float | None]:
    """The components to isolate (those given and those the system marks) and the
    step timeout; a name that is no component, or a timeout with nothing isolated, is
    refused naming it."""
    names = list(system.components)
    if isolate is True or isolate == "all":
        chosen = set(names)
    elif isolate is None or isolate is False:
        chosen = set()
    else:
        given = isolate.split(",") if isinstance(isolate, str) else list(isolate)
        chosen = {str(n).strip() for n in given if str(n).strip()}
        unknown = sorted(chosen - set(names))
        if unknown:
            raise SystemDescriptionError(
                f"isolate {unknown[0]!r}: no component {unknown[0]!r} "
                f"(components: {', '.join(names)}, or all)")
    chosen |= {n for n, c in system.components.items() if c.isolate}
    if step_timeout is not None:
        try:
            step_timeout = float(step_timeout)
        except (TypeError, ValueError):
            raise UsageError(f"step_timeout {step_timeout!r}: expected seconds") from None
        if not step_timeout > 0 or not math.isfinite(step_timeout):
            raise SystemDescriptionError(f"step timeout {step_timeout!r}: must be a "
                                         "positive number of seconds")
        if not chosen:
            raise SystemDescriptionError(
                "a step timeout needs isolated FMUs (--isolate NAME or all): an FMU in "
                "the master's process cannot be stopped within a call")
    return chosen, step_timeout


def _times(system, start, stop, step):
    start = system.start_time if start is None else float(start)
    stop = system.stop_time if stop is None else float(stop)
    step = system.step if step is None else float(step)
    if stop is None:
        raise SystemDescriptionError(f"system {system.name!r}: no stop time; give one (stop=, --stop)")
    if step is None:
        raise SystemDescriptionError(f"system {system.name!r}: no step; give one (step=, --step)")
    if not step > 0:
        raise SystemDescriptionError(f"step {step!r}: must be positive")
    if not stop > start:
        raise SystemDescriptionError(f"stop time {stop!r}: must be after the start time {start!r}")
    return start, stop, step


def _param_dict(params) -> dict:
    """``params`` as a dict: a dict, or ``"COMPONENT.VARIABLE=VALUE"`` strings (one, or
    a list of them, as ``--param`` takes them), or ``(name, value)`` pairs."""
    if params is None:
        return {}
    if isinstance(params, dict):
        return params
    if isinstance(params, str):
        params = [params]
    try:
        items = list(params)
    except TypeError:
        raise UsageError(f"params: expected a dict or a list of 'COMPONENT.VARIABLE=VALUE', "
                         f"not {type(params).__name__}") from None
    result = {}
    for item in items:
        if isinstance(item, str):
            name, eq, value = item.partition("=")
            if not eq or not name.strip() or not value.strip():
                raise SystemDescriptionError(f"params {item!r}: expected COMPONENT.VARIABLE=VALUE")
            result[name.strip()] = value.strip()
        elif isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str):
            result[item[0]] = item[1]
        else:
            raise UsageError(f"params {item!r}: expected 'COMPONENT.VARIABLE=VALUE' "
                             "or a (name, value) pair")
    return result


def _apply_params(system: System, params: dict) -> None:
    """Merge ``component.variable = value`` overrides, typed as the FMU variable.

    An override of a variable that cannot be set (an output, a calculatedParameter, a
    constant...; :func:`cosim.bindings.settable_refusal`) is refused here, before any FMU
    is instantiated, instead of failing inside the FMU's ``fmi2Set*``.
    """
    from . import modeldesc
    from .bindings import settable_refusal

    for name, value in params.items():
        comp_name, var = split_name(name)
        comp = system.components.get(comp_name)
        if comp is None:
            raise SystemDescriptionError(f"parameter {name!r}: no component {comp_name!r} "
                                         f"(components: {', '.join(system.components)})")
        md = modeldesc.read(comp.path if comp.path is not None else comp.source)
        variable = md.variable(var, comp_name, wanted=("parameter", "input"))
        refusal = settable_refusal(comp_name, variable, md)
        if refusal is not None:
            raise SystemDescriptionError(f"parameter override {name}={value}: {refusal}")
        comp.parameters[var] = _typed(variable, value, name)
        comp.parameter_units.pop(var, None)  # an override is in the FMU's unit
        comp.parameter_sources[var] = BindingSource(f"{name}={value}", override=True)


def _typed(variable, value, name):
    """``value`` (maybe a string from the command line) as the FMI variable's type.

    A bool is not a number here (Python's ``True == 1`` would set a Real to 1.0
    silently): it is refused for a Real, Integer or Enumeration.
    """
    if isinstance(value, (bool, np.bool_)) and variable.type in ("Real", "Integer", "Enumeration"):
        raise SystemDescriptionError(
            f"parameter {name!r}: {value!r} is a bool, not a valid {variable.type}")
    try:
        if variable.type == "Real":
            return float(value)
        if variable.type == "Enumeration" and isinstance(value, str) \
                and value.strip() in (variable.items or {}):
            return variable.items[value.strip()]  # an item by its name
        if variable.type in ("Integer", "Enumeration"):
            if isinstance(value, str):
                value = float(value)
            if float(value) != int(value):
                raise ValueError
            return int(value)
        if variable.type == "Boolean":
            if isinstance(value, str):
                low = value.strip().lower()
                if low not in ("true", "false", "1", "0"):
                    raise ValueError
                return low in ("true", "1")
            return bool(value)
        return str(value)
    except (TypeError, ValueError):
        raise SystemDescriptionError(
            f"parameter {name!r}: {value!r} is not a valid {variable.type}") from None


def _record_list(record, models):
    if record is None:
        return None
    out = []
    for name in record:
        comp, var = split_name(name)
        if comp not in models:
            raise SystemDescriptionError(f"record {name!r}: no component {comp!r}")
        models[comp].variable(var, comp, wanted=("output",))
        out.append((comp, var))
    return out


def _strings_note(record, models) -> str | None:
    """The note of a run that records by default while some outputs are Strings."""
    from .modeldesc import listing
    from .plan import unrecorded_strings

    left = unrecorded_strings(models) if record is None else []
    if not left:
        return None
    return (f"String outputs are not recorded unless named: {listing(left, 6)}; record "
            "them with --record COMPONENT.VARIABLE (record=[...])")


def _identity(given, system: System) -> dict:
    """Which system ran. Given a path: the file and the sha256 of its bytes (an .ssp:
    the archive). Given a System: the sha256 of its canonical SSD
    (:func:`cosim.sspwrite.to_bytes`, with the component sources as given), and the
    file it was read from as ``loaded_from`` (None if built in code): it may have been
    edited since, so the file is not what ran. The hash is None, and why, if the
    system cannot be written as SSD."""
    if not isinstance(given, System):
        path = Path(given).resolve()  # the .ssd, or the .ssp archive itself
        return {"file": str(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
                "sha256_of": "file"}
    from .sspwrite import to_bytes

    src = system.archive or system.source_file  # an .ssp: the archive, not its extraction
    ident = {"file": None, "loaded_from": None if src is None else str(src)}
    try:
        ssd = to_bytes(system, {c.name: c.source for c in system.components.values()})
    except Exception as exc:  # noqa: BLE001 - an unwritable system still runs
        return {**ident, "sha256": None,
                "sha256_of": f"none: not writable as SSD ({str(exc).splitlines()[0]})"}
    return {**ident, "sha256": hashlib.sha256(ssd).hexdigest(), "sha256_of": "ssd"}


def _version(dist: str) -> str | None:
    """The version of ``dist`` as imported, else as installed, else None (no import)."""
    version = getattr(sys.modules.get(dist), "__version__", None)
    if version is not None:
        return str(version)
    import importlib.metadata  # ~40 ms of start-up, so only for a package not imported

    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _provenance(system, identity, models, start, stop, step, algorithm, parameters,
                overrides) -> dict:
    """The run's description for the CSV sidecar: what ran, with what, on what.

    ``parameters`` are those IN EFFECT, per component: the SSD's bindings merged with the
    overrides, in the FMU variable's unit, as set before initialization; once the run
    has read them back from the FMUs after initialization, what the FMUs hold
    (``parameters_checked`` true; ``parameters_not_taken``: where that differs,
    ``{component: {variable: {"wanted", "actual"}}}``, see
    :meth:`cosim.execution.Execution.update_meta`). ``overrides`` are the ``params`` of
    the call (typed), a subset of them.
    """
    return {
        "system": {"name": system.name, **identity},
        "fmus": {n: {"path": str(md.path), "guid": md.guid} for n, md in models.items()},
        "rates": {n: str(c.rate) for n, c in system.components.items()},
        "start": start, "stop": stop, "step": step, "algorithm": algorithm,
        "parameters": parameters,
        "parameters_checked": False,
        "overrides": overrides,
        "versions": versions(),
    }


def versions(*extra: str) -> dict:
    """The versions a run's results depend on (and those of the ``extra``
    distributions): python, fmpy, numpy, scipy, lxml, pythonfmu, cosim."""
    return {"python": platform.python_version(),
            **{d: _version(d) for d in ("fmpy", "numpy", "scipy", "lxml", "pythonfmu", *extra)},
            "cosim": __version__}


def _needed_here(name: str) -> bool:
    """What of an FMU archive a run on this platform extracts: all but the binaries of
    other platforms and the documentation (a third of the bytes of our FMUs)."""
    import fmpy

    if name.startswith("binaries/"):
        return name.startswith(f"binaries/{fmpy.platform}/")
    return not name.startswith("documentation/")


class _Slaves:
    """Create one FmpySlave per component (each FMU file extracted once), its messages
    into ``log``, a fatal signal in its code named (:func:`cosim.native.guard`); free
    on exit."""

    def __init__(self, system, models, log=None, isolated=(), timeout=None):
        self.system, self.models, self.log = system, models, log
        self.isolated, self.timeout = set(isolated), timeout

    def __enter__(self):
        from .isolate import IsolatedSlave
        from .slave import FmpySlave

        self.dirs, self.slaves, self._guard = {}, {}, None
        try:
            for name in self.system.components:
                md = self.models[name]
                if md.path not in self.dirs:
                    with interrupts.deferred():  # made and noted, to be removed, at once
                        self.dirs[md.path] = tempfile.mkdtemp(prefix="cosim_")
                    cache.extract(md.path, Path(self.dirs[md.path]), include=_needed_here,
                                  error=FmuLoadError)
            users = {}
            for name in self.system.components:
                if name not in self.isolated:
                    users.setdefault(self.dirs[self.models[name].path], []).append(name)
            self._guard = native.guard(users)
            self._guard.__enter__()
            for name in self.system.components:  # every child process starts at once
                md = self.models[name]
                with interrupts.deferred():  # made and noted, to be freed, at once
                    self.slaves[name] = (
                        IsolatedSlave(name, md, self.dirs[md.path], self.log, self.timeout)
                        if name in self.isolated
                        else FmpySlave(name, md, self.dirs[md.path], self.log))
            for slave in self.slaves.values():  # an in-process one defers a signal
                slave.instantiate()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self.slaves

    def __exit__(self, *exc):
        with interrupts.deferred():  # every FMU freed, every directory removed
            for slave in self.slaves.values():
                try:
                    slave.free()
                except Exception:  # noqa: S110 - freeing the rest matters more
                    pass
            if self._guard is not None:
                self._guard.__exit__(None, None, None)
            for d in self.dirs.values():
                shutil.rmtree(d, ignore_errors=True)
        return False


__all__ = ["Results", "Simulator", "check", "load", "save", "simulate", "CosimWarning",
           "CosimError"]
