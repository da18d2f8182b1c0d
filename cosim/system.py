"""A co-simulation system in memory: components, connections, parameters, units.

This is the model that the SSP reader fills, the SSP writer writes and the algorithm
runs. Names follow SSP 1.0 (SystemStructureDescription): a *component* has *connectors*,
a *connection* joins ``startElement.startConnector`` to ``endElement.endConnector`` and
may carry a *LinearTransformation*. A system can also be built in code::

    sys = System("quarter_car")
    sys.add_component("road", "../build/fmus/Road.fmu", parameters={"kind": "bump"})
    sys.add_component("tyre", "../build/fmus/Tyre.fmu")
    sys.connect("road.z_r", "tyre.z_r")
"""
from __future__ import annotations

import urllib.parse
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

from .errors import SystemDescriptionError



@dataclass
class LinearTransformation:
    """SSP ``LinearTransformation``: ``end = factor * start + offset`` (after unit conversion)."""

    factor: float = 1.0
    offset: float = 0.0


#: the SI base units of SSP 1.0 and FMI 2.0 (``ssc:BaseUnit``, ``fmi2BaseUnit``
#: attributes), in the order of :attr:`Unit.exponents`
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass
class Unit:
    """An SSP/FMI unit: ``value_SI = factor * value + offset`` with SI base-unit exponents."""

    name: str
    exponents: tuple[int, int, int, int, int, int, int, int] = (0,) * 8  # BASE_UNITS
    factor: float = 1.0
    offset: float = 0.0


class EnumerationItem(str):
    """An ``ssv:Enumeration`` value: the NAME of an item of the target variable's
    enumeration type (SSV 1.0), set as the item's integer; the system check looks the
    name up in the FMU's type and puts the integer in its place."""

    __slots__ = ()


@dataclass(frozen=True)
class BindingSource:
    """Where a component's bound value came from, for messages and for writing it back.

    ``where`` is ``FILE:LINE`` of the parameter (in the .ssv, or the SSD holding the
    inline set), followed by ``via MAP.ssm:LINE`` when a mapping renamed it; or the
    override (``NAME=VALUE`` as given). ``set_name`` is the ``ssv:ParameterSet``'s name (None: set
    in code or overridden). ``transformation`` (of an ``ssm:MappingEntry``) is applied
    by the system check after the unit conversion, as SSP 1.0 orders them, unless
    ``suppress_unit_conversion``.
    """

    where: str
    set_name: str | None = None
    transformation: LinearTransformation | None = None
    suppress_unit_conversion: bool = False
    #: an override of the run (``--param``, ``params=``): ``where`` is ``NAME=VALUE``
    override: bool = False


@dataclass
class Connector:
    """A component's connector as declared in the SSD (SSP 1.0 ``ssd:Connector``)."""

    name: str
    kind: str  # input | output | parameter | calculatedParameter | inout
    #: Real | Integer | Boolean | String | Enumeration | None (unknown)
    type: str | None = None
    unit: str | None = None
    #: an Enumeration's type: the ``name`` of ``ssc:Enumeration``, which names one of
    #: the system's :attr:`System.enumerations` (SSP 1.0 requires it)
    declared: str | None = None


@dataclass
class Component:
    """One FMU in the system.

    ``source`` is as written in the SSD; ``path`` is the resolved FMU file.
    ``rate`` is the component's communication step as a multiple of the system's base
    step: 1 (the default), an integer n (steps every n base steps), or 1/n (n sub-steps
    per base step, exchanging values with the other components of the same rate).
    ``isolate``: run the FMU in a process of its own (:mod:`cosim.isolate`), so that
    its crash or hang ends the run cleanly instead of the master.
    """

    name: str
    source: str
    path: Path | None = None
    connectors: dict[str, Connector] = field(default_factory=dict)
    parameters: dict[str, object] = field(default_factory=dict)
    rate: Fraction = Fraction(1)
    isolate: bool = False
    #: units of parameter values given with one (SSV ``unit``); the system check
    #: converts such values into the FMU variable's unit and drops the entry
    parameter_units: dict[str, str] = field(default_factory=dict)
    #: where each bound value came from (:class:`BindingSource`); values set in code
    #: have none
    parameter_sources: dict[str, BindingSource] = field(default_factory=dict)


@dataclass
class Connection:
    """``start`` and ``end`` are ``(element, connector)``; element ``""`` is the system."""

    start: tuple[str, str]
    end: tuple[str, str]
    transformation: LinearTransformation | None = None
    suppress_unit_conversion: bool = False
    #: an override of the run (``--param``, ``params=``): ``where`` is ``NAME=VALUE``
    override: bool = False

    def __str__(self) -> str:
        return f"{'.'.join(filter(None, self.start))} -> {'.'.join(filter(None, self.end))}"


@dataclass
class System:
    """A system of FMU components (an SSP ``ssd:System``) with its default experiment."""

    name: str
    components: dict[str, Component] = field(default_factory=dict)
    connections: list[Connection] = field(default_factory=list)
    units: dict[str, Unit] = field(default_factory=dict)
    #: the enumeration types its connectors name (``ssd:Enumerations``):
    #: ``{name: {item: value}}``
    enumerations: dict[str, dict[str, int]] = field(default_factory=dict)
    start_time: float = 0.0
    stop_time: float | None = None
    step: float | None = None
    source_file: Path | None = None
    description: str | None = None
    #: the .ssp archive the system was read from (``source_file`` is then the
    #: ``SystemStructure.ssd`` extracted from it, a cache path the user never gave)
    archive: Path | None = None

    @property
    def origin(self) -> str | None:
        """The file to name in messages: the .ssd, or for an .ssp ``ARCHIVE/SystemStructure.ssd``."""
        if self.archive is not None and self.source_file is not None:
            return f"{self.archive}/{self.source_file.name}"
        return None if self.source_file is None else str(self.source_file)

    def add_component(self, name: str, source: str | Path, *, parameters: dict | None = None,
                      rate: Fraction | int | str = 1, isolate: bool = False) -> Component:
        """Add an FMU component; ``source`` is a path (relative to the SSD when written)."""
        if not name or "." in name:
            raise SystemDescriptionError(f"component name {name!r}: must be non-empty and contain no dot")
        if name in self.components:
            raise SystemDescriptionError(f"component {name!r} already exists")
        path = source_path(str(source))
        if path is not None and self.source_file is not None and not path.is_absolute():
            path = (self.source_file.parent / path).resolve()
        comp = Component(name, str(source), path, parameters=dict(parameters or {}),
                         rate=Fraction(rate), isolate=bool(isolate))
        self.components[name] = comp
        return comp

    def connect(self, start: str, end: str, *, factor: float | None = None,
                offset: float | None = None, suppress_unit_conversion: bool = False) -> Connection:
        """Connect ``"comp.var"`` to ``"comp.var"``; component names contain no dot."""
        transformation = None
        if factor is not None or offset is not None:
            transformation = LinearTransformation(1.0 if factor is None else factor,
                                                  0.0 if offset is None else offset)
        conn = Connection(split_name(start), split_name(end), transformation,
                          suppress_unit_conversion)
        self.connections.append(conn)
        return conn


def source_scheme(source: str) -> str | None:
    """The URI scheme of a component source (``proxyfmu``, ``file``), or None for a
    plain path (a one-letter "scheme" is a Windows drive, ``C:/x.fmu``)."""
    scheme = urllib.parse.urlsplit(source).scheme
    return scheme if len(scheme) > 1 else None


def source_path(source: str) -> Path | None:
    """The FMU file of an SSD component source (an URI, SSP 1.0): a path as written, or
    the path of a ``file:`` URI; None for a URL of another scheme (``proxyfmu://``),
    which names no file of ours (the system check says so)."""
    scheme = source_scheme(source)
    if scheme is None:
        return Path(source)
    if scheme == "file":
        return Path(urllib.parse.unquote(urllib.parse.urlsplit(source).path))
    return None


def split_name(qualified: str) -> tuple[str, str]:
    """``"tyre.hub.z"`` -> ``("tyre", "hub.z")``: component names contain no dot."""
    comp, dot, var = qualified.partition(".")
    if not dot or not comp or not var:
        raise SystemDescriptionError(f"{qualified!r}: expected COMPONENT.VARIABLE")
    return comp, var


@dataclass(frozen=True)
class ResolvedConnection:
    """A connection checked against the FMUs, ready for the algorithm.

    ``end = factor * start + offset``: the unit conversion (start unit → end unit) composed
    with the SSP LinearTransformation, in SSP's order (units first). For non-Real types
    ``factor`` is 1 and ``offset`` 0. ``note`` says in words what is applied.
    """

    start: tuple[str, str]
    end: tuple[str, str]
    type: str
    factor: float = 1.0
    offset: float = 0.0
    note: str = ""
