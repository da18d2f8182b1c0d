"""What the master needs to know of an FMU, read once from its modelDescription.xml.

A thin layer over :func:`fmpy.read_model_description` (as libcosim's
``model_description``): variables by name, their causality, type, unit and start,
the output → input direct-feedthrough dependencies of ``ModelStructure``, the unit
definitions and the co-simulation capability flags; and, from the FMI 2.0 vendor
annotations of the tool ``pneusim`` (docs/interfaces.md), where the FMU says its model
holds: its largest communication step and the ranges of its variables, which
variables are results of a run (and words for their special values), the values a
String parameter may take. Metadata any FMU may declare, read generically.
"""
from __future__ import annotations

import difflib
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from .errors import FmuLoadError
from .system import BASE_UNITS, Unit

#: The Tool of the vendor annotations read here (docs/interfaces.md).
VENDOR_TOOL = "pneusim"


@dataclass(frozen=True)
class MaxStep:
    """The largest communication step at which an FMU's model holds, s, and why."""

    value: float
    reason: str


@dataclass(frozen=True)
class Check:
    """The range of a variable where the FMU's model holds (None: no bound), and why."""

    min: float | None
    max: float | None
    reason: str

    def __str__(self) -> str:
        lo = "-inf" if self.min is None else f"{self.min:g}"
        hi = "inf" if self.max is None else f"{self.max:g}"
        return f"[{lo}, {hi}]"


@dataclass(frozen=True)
class Allowed:
    """The only values a String variable takes (an ``Allowed`` annotation)."""

    values: tuple[str, ...]
    ignore_case: bool = False

    def admits(self, value: str) -> bool:
        if self.ignore_case:
            return value.lower() in (v.lower() for v in self.values)
        return value in self.values


@dataclass(frozen=True)
class Variable:
    """One FMI scalar variable (FMI 2.0 names)."""

    name: str
    value_reference: int
    type: str  # Real | Integer | Boolean | String | Enumeration
    causality: str
    variability: str
    initial: str | None
    start: object
    unit: str | None
    description: str | None
    #: an Enumeration's items, ``{name: value}``, in the order declared (None: not an
    #: Enumeration, or its type lists none)
    items: dict[str, int] | None = None
    #: the name of its declared type (``declaredType``), if any
    declared: str | None = None


@dataclass
class ModelDescription:
    """The parts of an FMI 2.0 model description a master uses."""

    path: Path
    model_name: str
    model_identifier: str
    guid: str
    fmi_version: str
    variables: dict[str, Variable]
    units: dict[str, Unit]
    #: output name -> names of the inputs it depends on at the same instant
    feedthrough: dict[str, frozenset[str]]
    can_handle_variable_step: bool
    can_get_and_set_state: bool
    default_step: float | None
    default_stop: float | None
    fmpy: object = field(repr=False)  # the fmpy ModelDescription, for the slave layer
    #: the platforms (``binaries/<platform>/``) with a binary ``<modelIdentifier>.*``
    platforms: tuple[str, ...] = ()
    #: whether the FMU ships C sources (``sources/``)
    has_sources: bool = False
    #: from the ``pneusim`` vendor annotations: the largest step, the variables' ranges,
    #: the variables whose final values are results of a run
    max_step: MaxStep | None = None
    checks: dict[str, Check] = field(default_factory=dict)
    summary: tuple[str, ...] = ()
    #: result variable -> {special value: its words} (``{-1.0: "never"}``)
    labels: dict[str, dict[float, str]] = field(default_factory=dict)
    #: String parameter -> the values it takes (an ``Allowed`` annotation)
    allowed: dict[str, Allowed] = field(default_factory=dict)
    #: unit name -> its FMI DisplayUnits, ``(name, factor, offset)``:
    #: ``display = factor * value + offset``
    display_units: dict[str, tuple[tuple[str, float, float], ...]] = field(default_factory=dict)

    def by_causality(self, causality: str) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == causality]

    def variable(self, name: str, component: str = "", wanted=()) -> Variable:
        """The variable ``name``; a one-line error naming the component if there is none
        (with the closest names and the variables of the ``wanted`` causalities)."""
        try:
            return self.variables[name]
        except KeyError:
            where = f"component {component!r} ({self.path.name})" if component else str(self.path)
            raise FmuLoadError(f"{where} {self.no_variable(name, wanted)}") from None

    def no_variable(self, name: str, wanted=()) -> str:
        """Words for a missing variable, saying what to write instead.

        ``"has no variable 'deflx'; closest: 'defl', 'defl_rate'; its outputs: a_s, ..."``:
        the closest names (:func:`difflib.get_close_matches`) and the variables of the
        causalities the use needs (``wanted``, e.g. ``("output",)`` for a connection start).
        """
        text = f"has no variable {name!r}"
        close = difflib.get_close_matches(name, list(self.variables), n=3, cutoff=0.6)
        if close:
            text += "; closest: " + ", ".join(repr(c) for c in close)
        if wanted:
            label = " and ".join(f"{c}s" for c in wanted)
            names = sorted((v.name for v in self.variables.values() if v.causality in wanted),
                           key=str.lower)
            text += f"; its {label}: {listing(names)}" if names else f"; it has no {label}"
        return text


def listing(names, limit: int = 12) -> str:
    """``a, b, c`` or, past ``limit`` names, ``a, b, ... (n more)``: one line for a message."""
    names = list(names)
    head = ", ".join(names[:limit])
    return head + (f", ... ({len(names) - limit} more)" if len(names) > limit else "")


def read(path: str | Path) -> ModelDescription:
    """Read and summarise the model description of the FMU at ``path`` (cached by path+mtime)."""
    path = Path(path).resolve()
    if not path.exists():
        raise FmuLoadError(f"{path}: FMU not found")
    return _read(path, path.stat().st_mtime_ns)


@lru_cache(maxsize=128)
def _read(path: Path, _mtime: int) -> ModelDescription:
    import fmpy

    try:
        md = fmpy.read_model_description(str(path), validate=False)
    except (zipfile.BadZipFile, KeyError, OSError, ValueError, Exception) as exc:  # noqa: B014
        raise FmuLoadError(f"{path}: not a readable FMU ({exc.__class__.__name__}: {exc})") from None
    if md.fmiVersion != "2.0":
        raise FmuLoadError(f"{path}: an FMI {md.fmiVersion} FMU; this master runs FMI 2.0 "
                           "co-simulation FMUs only: export it as FMI 2.0 co-simulation")
    if md.coSimulation is None:
        raise FmuLoadError(f"{path}: a model-exchange FMU (FMI 2.0, no <CoSimulation>); "
                           "this master runs co-simulation FMUs only: export it for "
                           "co-simulation")
    platforms, has_sources = _contents(path, md.coSimulation.modelIdentifier)
    variables = {
        v.name: Variable(v.name, v.valueReference, v.type, v.causality, v.variability,
                         v.initial, v.start, _unit_name(v), v.description, _items(v),
                         getattr(getattr(v, "declaredType", None), "name", None))
        for v in md.modelVariables
    }
    cs = md.coSimulation
    de = md.defaultExperiment
    max_step, checks, summary, labels, allowed = _vendor(path)
    return ModelDescription(
        max_step=max_step, checks=checks, summary=summary, labels=labels, allowed=allowed,
        display_units={u.name: tuple((d.name, float(d.factor), float(d.offset))
                                     for d in u.displayUnits)
                       for u in md.unitDefinitions if u.displayUnits},
        path=path, model_name=md.modelName, model_identifier=cs.modelIdentifier,
        guid=md.guid, fmi_version=md.fmiVersion, variables=variables,
        units={u.name: _unit(u) for u in md.unitDefinitions},
        feedthrough=_feedthrough(md),
        can_handle_variable_step=bool(cs.canHandleVariableCommunicationStepSize),
        can_get_and_set_state=bool(cs.canGetAndSetFMUstate),
        default_step=float(de.stepSize) if de and de.stepSize else None,
        default_stop=float(de.stopTime) if de and de.stopTime else None,
        fmpy=md, platforms=platforms, has_sources=has_sources,
    )


def _contents(path: Path, identifier: str) -> tuple[tuple[str, ...], bool]:
    """The platforms with a binary of ``identifier`` in the FMU, and whether it has sources."""
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
    platforms = sorted({parts[1] for parts in (n.split("/") for n in names)
                        if len(parts) == 3 and parts[0] == "binaries"
                        and parts[2].rsplit(".", 1)[0] == identifier})
    return tuple(platforms), any(n.startswith("sources/") and not n.endswith("/") for n in names)


def _vendor(path: Path):
    """``(MaxStep | None, {variable: Check}, (result variables), {variable: {value:
    words}}, {variable: Allowed})`` of the FMU's ``pneusim`` annotations; an FMU without
    them has none. A malformed annotation is the FMU's error, in one line."""
    try:
        if path.is_dir():
            text = (path / "modelDescription.xml").read_bytes()
        else:
            with zipfile.ZipFile(path) as z:
                text = z.read("modelDescription.xml")
        root = ET.fromstring(text)
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
        return None, {}, (), {}, {}     # fmpy has read it: nothing of ours to find
    tool = f"Tool[@name='{VENDOR_TOOL}']"
    try:
        node = root.find(f"VendorAnnotations/{tool}/MaxStep")
        max_step = None if node is None else MaxStep(float(node.get("value")),
                                                     node.get("reason", ""))
        checks, summary, labels, allowed = {}, [], {}, {}
        for sv in root.iterfind("ModelVariables/ScalarVariable"):
            ours = sv.find(f"Annotations/{tool}")
            if ours is None:
                continue
            name = sv.get("name")
            c = ours.find("Check")
            if c is not None:
                checks[name] = Check(*(None if c.get(k) is None else float(c.get(k))
                                       for k in ("min", "max")), c.get("reason", ""))
            s = ours.find("Summary")
            if s is not None:
                summary.append(name)
                words = {float(x.get("value")): x.get("text", "")
                         for x in s.iterfind("Label")}
                if words:
                    labels[name] = words
            a = ours.find("Allowed")
            if a is not None:
                values = tuple(i.get("value") for i in a.iterfind("Item"))
                if not values or None in values:
                    raise ValueError(f"Allowed of {name!r} lists no values")
                allowed[name] = Allowed(values, a.get("ignoreCase", "false") == "true")
    except (TypeError, ValueError) as exc:
        raise FmuLoadError(f"{path}: malformed {VENDOR_TOOL} annotation ({exc})") from None
    if max_step is not None and not max_step.value > 0:
        raise FmuLoadError(f"{path}: {VENDOR_TOOL} MaxStep must be > 0, got {max_step.value}")
    return max_step, checks, tuple(summary), labels, allowed


def _unit_name(v) -> str | None:
    if v.unit:
        return v.unit
    declared = getattr(v, "declaredType", None)
    return getattr(declared, "unit", None) or None


def _items(v) -> dict[str, int] | None:
    declared = getattr(v, "declaredType", None)
    items = getattr(declared, "items", None) if v.type == "Enumeration" else None
    return {i.name: int(i.value) for i in items} if items else None


def _unit(u) -> Unit:
    b = u.baseUnit
    if b is None:
        return Unit(u.name)
    return Unit(u.name, tuple(int(getattr(b, k)) for k in BASE_UNITS), float(b.factor), float(b.offset))


def _feedthrough(md) -> dict[str, frozenset[str]]:
    """Outputs' same-instant dependencies on inputs (FMI 2.0 §2.2.8).

    An output without a ``dependencies`` attribute depends on every input; dependencies
    on states, parameters or time are not feedthrough and are dropped.
    """
    inputs = frozenset(v.name for v in md.modelVariables if v.causality == "input")
    result = {}
    for unknown in md.outputs:
        deps = unknown.dependencies
        if deps is None:
            result[unknown.variable.name] = inputs
        else:
            result[unknown.variable.name] = frozenset(d.name for d in deps if d.name in inputs)
    return result
