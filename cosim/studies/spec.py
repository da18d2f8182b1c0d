"""The study file: what to run, over which cases, and what to compute from each run.

A study is a TOML file (or the same keys as a dict from Python)::

    name = "lqr_tradeoff"
    system = "../quarter_car_lqr.ssd"     # relative to the study file
    stop = 5.0                             # s; step, algorithm, record, timeout optional

    [params]                               # the same in every case
    "road.kind" = "iso8608"

    [grid]                                 # a full factorial, first key slowest
    "lqr.rho1" = [1e3, 1e4, 1e5]

    [sample]                               # crossed with the grid (the same n points
    method = "lhs"                         # for every grid point: common random numbers)
    n = 16                                 # lhs | sobol | halton | random
    seed = 0
    [sample.params]
    "lqr.rho3" = {low = 1e3, high = 1e6, log = true}
    "road.seed" = {low = 0, high = 999999, int = true}
    "car.Ms" = {dist = "norm", loc = 2305.0, scale = 100.0}   # any scipy.stats

    [optimize]                             # instead of grid/sample: Optuna
    sampler = "nsga2"                      # nsga2 | tpe | random
    trials = 64                            # enqueue = [{...}]: tried first
    [optimize.params]
    "lqr.rho1" = {low = 1e2, high = 1e8, log = true}

    [kpis.a_w]                             # a named callable over the run's columns
    function = "models.metrics:kpi_weighted_rms"
    args = {column = "car.a_s"}
    unit = "m/s2"
    description = "ISO 2631-1 Wk-weighted RMS body acceleration"

    [objectives]                           # KPI = "minimize" | "maximize"
    a_w = "minimize"

Every error names the file and the key (``lqr.toml: sample.params."lqr.rho3": high
must be above low``); nothing here loads an FMU.
"""
from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import StudyError

METHODS = ("lhs", "sobol", "halton", "random")
SAMPLERS = ("nsga2", "tpe", "random")
DIRECTIONS = ("minimize", "maximize")
_TOP = ("name", "description", "system", "stop", "step", "algorithm", "record", "timeout",
        "params", "grid", "sample", "optimize", "kpis", "objectives", "plot")


@dataclass(frozen=True)
class Factor:
    """One varied parameter of a sampled or optimised design.

    Exactly one of: a range ``low``..``high`` (``log`` spaced, ``integer`` valued,
    both ends included for integers), a list of ``values`` (categorical), or a
    scipy.stats distribution ``dist`` with its keyword arguments ``dist_args``.
    """

    name: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    values: tuple = ()
    dist: str | None = None
    dist_args: dict = field(default_factory=dict)

    def from_unit(self, u):
        """The factor's values at points ``u`` of [0, 1) (inverse-CDF mapping)."""
        import numpy as np

        u = np.asarray(u, dtype=float)
        if self.values:
            idx = np.minimum((u * len(self.values)).astype(np.int64), len(self.values) - 1)
            return [self.values[i] for i in idx]
        if self.dist is not None:
            from scipy import stats

            x = getattr(stats, self.dist)(**self.dist_args).ppf(u)
            return [int(v) for v in x] if self.integer else [float(v) for v in x]
        if self.integer:
            lo, hi = int(self.low), int(self.high)
            if self.log:
                x = np.floor(np.exp(math.log(lo) + u * (math.log(hi + 1) - math.log(lo))))
            else:
                x = lo + np.floor(u * (hi - lo + 1))
            return [int(v) for v in np.clip(x, lo, hi)]
        if self.log:
            x = np.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        else:
            x = self.low + u * (self.high - self.low)
        return [float(v) for v in x]


@dataclass(frozen=True)
class Sample:
    method: str
    n: int
    seed: int | None
    factors: tuple[Factor, ...]
    scramble: bool = True


@dataclass(frozen=True)
class Optimize:
    sampler: str
    trials: int
    seed: int | None
    factors: tuple[Factor, ...]
    population: int | None = None
    #: trials in flight at once (default: the cluster's worker threads)
    parallel: int | None = None
    #: parameter sets tried first (a known design, to compare the search with)
    enqueue: tuple = ()


@dataclass(frozen=True)
class Kpi:
    name: str
    function: str  # "module:function"
    args: dict = field(default_factory=dict)
    unit: str = ""
    description: str = ""


@dataclass
class Study:
    """A study as read and checked (see the module's docstring for the keys)."""

    name: str
    system: Path
    source: str  # the file (or "<study>") for messages
    stop: float | None = None
    step: float | None = None
    algorithm: str = "gauss-seidel"
    record: list | None = None
    timeout: float | None = None
    description: str = ""
    params: dict = field(default_factory=dict)
    grid: dict = field(default_factory=dict)
    sample: Sample | None = None
    optimize: Optimize | None = None
    kpis: dict = field(default_factory=dict)
    objectives: dict = field(default_factory=dict)
    plot: str | None = None
    base: Path = field(default_factory=Path)  # directory of the study file
    raw: dict = field(default_factory=dict, repr=False)

    @property
    def varied(self) -> list[str]:
        """The case parameters' names, in column order."""
        names = list(self.grid)
        for part in (self.sample, self.optimize):
            if part is not None:
                names += [f.name for f in part.factors]
        return names

    def digest(self, system_sha256: str | None) -> str:
        """sha256 of what decides the cases and their rows: a table written by a
        study of another digest cannot be resumed by this one."""
        keep = {k: v for k, v in self.raw.items() if k not in ("name", "description", "plot",
                                                               "timeout", "system")}
        blob = json.dumps([system_sha256, keep], sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()


def read(path) -> Study:
    """Read and check a study file (TOML)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyError(f"{path}: no such study file") from None
    except OSError as exc:
        raise StudyError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{path}: not valid TOML: {exc}") from None
    return from_dict(data, source=str(path), base=path.parent, default_name=path.stem)


def from_dict(data: dict, source: str = "<study>", base=None, default_name="study") -> Study:
    """Check a study given as a dict (the keys of a study file)."""
    base = Path.cwd() if base is None else Path(base)
    where = _Where(source)
    if not isinstance(data, dict):
        raise StudyError(f"{source}: a study is a table of keys, not {type(data).__name__}")
    for key in data:
        if key not in _TOP:
            raise StudyError(where(key, f"unknown key (known: {', '.join(_TOP)})"))
    if "system" not in data:
        raise StudyError(where("system", "missing: the .ssd or .ssp to run"))
    system = Path(_typed(data, "system", str, where))
    study = Study(
        name=_typed(data, "name", str, where, default_name),
        description=_typed(data, "description", str, where, ""),
        system=system if system.is_absolute() else base / system,
        source=source, base=base, raw=_jsonable(data),
        stop=_positive(data, "stop", where), step=_positive(data, "step", where),
        timeout=_positive(data, "timeout", where),
        algorithm=_typed(data, "algorithm", str, where, "gauss-seidel"),
        plot=_callable_name(data, "plot", where),
    )
    if study.algorithm not in ("gauss-seidel", "jacobi"):
        raise StudyError(where("algorithm", f"{study.algorithm!r}: expected gauss-seidel or jacobi"))
    if "record" in data:
        rec = data["record"]
        if not isinstance(rec, list) or not all(isinstance(r, str) for r in rec):
            raise StudyError(where("record", "expected a list of COMPONENT.VARIABLE names"))
        study.record = list(rec)
    study.params = _names(_table(data, "params", where), "params", where)
    grid = _names(_table(data, "grid", where), "grid", where)
    for name, values in grid.items():
        if not isinstance(values, list) or not values:
            raise StudyError(where(f"grid.{_q(name)}", "expected a non-empty list of values"))
    study.grid = grid
    if "sample" in data:
        study.sample = _sample(_table(data, "sample", where), where)
    if "optimize" in data:
        study.optimize = _optimize(_table(data, "optimize", where), where)
        if study.grid or study.sample:
            raise StudyError(where("optimize", "an optimisation chooses its own cases: "
                                   "leave out [grid] and [sample]"))
    study.kpis = _kpis(_table(data, "kpis", where), where)
    study.objectives = _objectives(_table(data, "objectives", where), study.kpis, where)
    if study.optimize is not None and not study.objectives:
        raise StudyError(where("objectives", "an optimisation needs at least one objective"))
    seen = {}
    for section, names in (("params", study.params), ("grid", study.grid),
                           ("sample.params", [f.name for f in study.sample.factors]
                            if study.sample else []),
                           ("optimize.params", [f.name for f in study.optimize.factors]
                            if study.optimize else [])):
        for name in names:
            if name in seen:
                raise StudyError(where(f"{section}.{_q(name)}", f"also set in [{seen[name]}]"))
            seen[name] = section
    return study


class _Where:
    def __init__(self, source):
        self.source = source

    def __call__(self, key, message):
        return f"{self.source}: {key}: {message}"


def _q(name: str) -> str:
    return f'"{name}"' if "." in name else name


def _jsonable(data):
    """The study as JSON-able data (TOML dates become strings), for its digest."""
    return json.loads(json.dumps(data, default=str))


def _typed(data, key, kind, where, default=None):
    if key not in data:
        return default
    value = data[key]
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        raise StudyError(where(key, f"expected a {kind.__name__}, not {value!r}"))
    return value


def _positive(data, key, where):
    if key not in data:
        return None
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not value > 0 or not math.isfinite(value):
        raise StudyError(where(key, f"expected a positive number, not {value!r}"))
    return float(value)


def _integer(table, key, where, section, minimum=1, default=None, required=False):
    if key not in table:
        if required:
            raise StudyError(where(f"{section}.{key}", "missing"))
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int) or (minimum is not None
                                                                 and value < minimum):
        raise StudyError(where(f"{section}.{key}",
                               f"expected an integer >= {minimum}, not {value!r}"))
    return value


def _table(data, key, where):
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise StudyError(where(key, f"expected a table, not {value!r}"))
    return value


def _names(table, section, where):
    for name in table:
        comp, dot, var = name.partition(".")
        if not dot or not comp or not var:
            raise StudyError(where(f"{section}.{_q(name)}", "expected COMPONENT.VARIABLE "
                                   '(quote it: "car.Ms" = ...)'))
    return dict(table)


def _callable_name(data, key, where):
    value = _typed(data, key, str, where)
    if value is not None:
        mod, colon, fn = value.partition(":")
        if not colon or not mod or not fn:
            raise StudyError(where(key, f"{value!r}: expected 'module:function'"))
    return value


def _factors(table, section, where, allow_dist=True):
    out = []
    if not table:
        raise StudyError(where(section, "no parameters to vary"))
    for name, spec in _names(table, section, where).items():
        key = f"{section}.{_q(name)}"
        if not isinstance(spec, dict):
            raise StudyError(where(key, "expected {low = .., high = ..}, {values = [..]} "
                                   "or {dist = .., ...}"))
        out.append(_factor(name, dict(spec), key, where, allow_dist))
    return tuple(out)


def _factor(name, spec, key, where, allow_dist):
    log = spec.pop("log", False)
    integer = spec.pop("int", False)
    if not isinstance(log, bool) or not isinstance(integer, bool):
        raise StudyError(where(key, "log and int are true or false"))
    if "values" in spec:
        values = spec.pop("values")
        if spec or log or integer:
            raise StudyError(where(key, "values = [..] takes no other key"))
        if not isinstance(values, list) or not values:
            raise StudyError(where(key, "values: expected a non-empty list"))
        return Factor(name, values=tuple(values))
    if "dist" in spec:
        if not allow_dist:
            raise StudyError(where(key, "an optimisation searches ranges: give low and high"))
        dist = spec.pop("dist")
        from scipy import stats

        rv = getattr(stats, str(dist), None)
        if not isinstance(rv, (stats.rv_continuous, stats.rv_discrete)) or log:
            raise StudyError(where(key, f"dist {dist!r}: not a scipy.stats distribution"))
        try:
            frozen = rv(**spec)
            frozen.ppf(0.5)
        except (TypeError, ValueError) as exc:
            raise StudyError(where(key, f"dist {dist!r}: {exc}")) from None
        integer = integer or isinstance(rv, stats.rv_discrete)
        return Factor(name, dist=dist, dist_args=spec, integer=integer)
    unknown = set(spec) - {"low", "high"}
    if unknown or "low" not in spec or "high" not in spec:
        raise StudyError(where(key, f"expected low and high (or values, or dist); "
                               f"got {', '.join(sorted(spec)) or 'nothing'}"))
    low, high = spec["low"], spec["high"]
    for v in (low, high):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise StudyError(where(key, f"low and high must be numbers, not {v!r}"))
    if integer and not (float(low).is_integer() and float(high).is_integer()):
        raise StudyError(where(key, "int = true: low and high must be integers"))
    if not high > low:
        raise StudyError(where(key, f"high ({high}) must be above low ({low})"))
    if log and not low > 0:
        raise StudyError(where(key, f"log = true needs low > 0, not {low}"))
    return Factor(name, low=low, high=high, log=log, integer=integer)


def _sample(table, where):
    for key in table:
        if key not in ("method", "n", "seed", "scramble", "params"):
            raise StudyError(where(f"sample.{key}", "unknown key (known: method, n, seed, "
                                   "scramble, params)"))
    method = table.get("method", "lhs")
    if method not in METHODS:
        raise StudyError(where("sample.method", f"{method!r}: expected one of {', '.join(METHODS)}"))
    scramble = table.get("scramble", True)
    if not isinstance(scramble, bool):
        raise StudyError(where("sample.scramble", "expected true or false"))
    n = _integer(table, "n", where, "sample", required=True)
    if method == "sobol" and n & (n - 1):
        raise StudyError(where("sample.n", f"{n}: a Sobol sequence keeps its balance only "
                               "for a power of 2 (e.g. 16, 32, 64)"))
    return Sample(method=method, n=n, seed=_integer(table, "seed", where, "sample", 0),
                  factors=_factors(_table(table, "params", lambda k, m: where(f"sample.{k}", m)),
                                   "sample.params", where),
                  scramble=scramble)


def _optimize(table, where):
    known = ("sampler", "trials", "seed", "population", "parallel", "enqueue", "params")
    for key in table:
        if key not in known:
            raise StudyError(where(f"optimize.{key}", f"unknown key (known: {', '.join(known)})"))
    sampler = table.get("sampler", "nsga2")
    if sampler not in SAMPLERS:
        raise StudyError(where("optimize.sampler",
                               f"{sampler!r}: expected one of {', '.join(SAMPLERS)}"))
    population = _integer(table, "population", where, "optimize", 2, None)
    factors = _factors(_table(table, "params", lambda k, m: where(f"optimize.{k}", m)),
                       "optimize.params", where, allow_dist=False)
    enqueue = table.get("enqueue", [])
    names = {f.name for f in factors}
    if not isinstance(enqueue, list) or not all(isinstance(e, dict) for e in enqueue):
        raise StudyError(where("optimize.enqueue", "expected a list of tables of parameters"))
    for e in enqueue:
        if set(e) != names:
            raise StudyError(where("optimize.enqueue", f"each entry sets exactly the varied "
                                   f"parameters ({', '.join(sorted(names))})"))
    return Optimize(sampler=sampler, enqueue=tuple(enqueue),
                    trials=_integer(table, "trials", where, "optimize", required=True),
                    seed=_integer(table, "seed", where, "optimize", 0),
                    population=population,
                    parallel=_integer(table, "parallel", where, "optimize", 1, None),
                    factors=factors)


def _kpis(table, where):
    out = {}
    for name, spec in table.items():
        key = f"kpis.{name}"
        if not name.replace("_", "").isalnum():
            raise StudyError(where(key, "a KPI's name is letters, digits and _"))
        if isinstance(spec, str):
            spec = {"function": spec}
        if not isinstance(spec, dict):
            raise StudyError(where(key, "expected 'module:function' or a table with function"))
        unknown = set(spec) - {"function", "args", "unit", "description"}
        if unknown:
            raise StudyError(where(f"{key}.{sorted(unknown)[0]}",
                                   "unknown key (known: function, args, unit, description)"))
        function = _callable_name(spec, "function", lambda k, m: where(f"{key}.{k}", m))
        if function is None:
            raise StudyError(where(f"{key}.function", "missing: 'module:function'"))
        args = spec.get("args", {})
        if not isinstance(args, dict):
            raise StudyError(where(f"{key}.args", "expected a table of keyword arguments"))
        out[name] = Kpi(name, function, args, str(spec.get("unit", "")),
                        str(spec.get("description", "")))
    return out


def _objectives(table, kpis, where):
    for name, direction in table.items():
        if name not in kpis:
            raise StudyError(where(f"objectives.{name}", f"no such KPI (KPIs: "
                                   f"{', '.join(kpis) or 'none'})"))
        if direction not in DIRECTIONS:
            raise StudyError(where(f"objectives.{name}",
                                   f"{direction!r}: expected minimize or maximize"))
    return dict(table)
