"""Check a system against its FMUs before it runs: `resolve` and the `CheckReport`.

Every connection is checked (components and variables exist, an output feeds an input,
types agree, units are compatible, one source per input) and *resolved* into a
:class:`~cosim.system.ResolvedConnection` carrying ``end = factor * start + offset``:
the unit conversion from the start unit to the end unit, then the SSP
LinearTransformation (SSP 1.0: "performed in addition to any unit conversions";
``suppressUnitConversion`` leaves only the transformation). The engine calls
:func:`resolve` before every run, so this is the one place conversions are decided.
What a parameter binding may set, and with what, is :mod:`cosim.bindings`;
:func:`export_ssp` (``cosim export``) writes a checked system with every connector
declared in full; the texts of ``cosim info`` and ``cosim check`` are :mod:`cosim.text`.
"""
from __future__ import annotations

import difflib
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from . import modeldesc, units
from .algorithm import ALGORITHMS
from .bindings import check_parameters
from .errors import CosimError, FmuLoadError, IncompatibleConnectionError, SystemDescriptionError
from .system import (Component, Connection, Connector, ResolvedConnection, System,
                     source_scheme)


@dataclass
class CheckReport:
    """The result of :func:`resolve`.

    ``connections`` are resolved in the system's order; ``rows`` hold one tuple per
    connection, ``(connection, causalities, type, units, applied)``, for printing;
    ``models`` maps each component whose FMU could be read to its ModelDescription.
    """

    system: System
    algorithm: str
    connections: list[ResolvedConnection] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    rows: list[tuple[str, str, str, str, str]] = field(default_factory=list)
    models: dict[str, modeldesc.ModelDescription] = field(default_factory=dict)
    _exceptions: list[CosimError] = field(default_factory=list, repr=False)

    @property
    def ok(self) -> bool:
        return not self.errors

    def error(self, exc: CosimError) -> None:
        self._exceptions.append(exc)
        self.errors.append(str(exc))

    def raise_if_errors(self) -> None:
        """Raise the first error found (a CosimError subclass), if any."""
        if self._exceptions:
            raise self._exceptions[0]


def resolve(system: System, algorithm: str = "gauss-seidel") -> CheckReport:
    """Check ``system`` against its FMUs and resolve every connection.

    Parameters
    ----------
    system : System
        As read by :func:`cosim.ssp.read` or built in code.
    algorithm : {"gauss-seidel", "jacobi"}
        Recorded in the report (the capability summary of ``cosim check`` depends on it).

    Returns
    -------
    CheckReport
        Never raises for a user error: call ``report.raise_if_errors()``. Parameter
        values given with a unit are converted in place into the FMU variable's unit.
    """
    if algorithm not in ALGORITHMS:
        raise SystemDescriptionError(f"unknown algorithm {algorithm!r}; use one of {', '.join(ALGORITHMS)}")
    report = CheckReport(system, algorithm)
    loaded = {}  # FMU path -> its model description: read once for all its components
    for comp in system.components.values():
        md = _load(comp, system, report, loaded)
        if md is not None:
            report.models[comp.name] = md
            _check_connectors(comp, md, report)
            check_parameters(comp, md, system, report)
    sources: dict[tuple[str, str], Connection] = {}
    unread = {name for name in system.components if name not in report.models}
    for conn in system.connections:
        if conn.start[0] in unread or conn.end[0] in unread:
            # its FMU's error is reported once, not again for each of its connections
            sources.setdefault(conn.end, conn)
            continue
        try:
            resolved, row = _resolve_one(conn, system, report.models)
        except CosimError as exc:
            report.error(exc)
            continue
        if conn.end in sources:
            report.error(IncompatibleConnectionError(
                f"{'.'.join(conn.end)} has two sources, {sources[conn.end]} and {conn}; "
                "remove one (an input takes one connection)"))
            continue
        sources[conn.end] = conn
        report.connections.append(resolved)
        report.rows.append(row)
    _warn_unconnected(system, report, sources)
    return report


# -- components ---------------------------------------------------------------------

def _load(comp: Component, system: System, report: CheckReport, loaded=None):
    """The component's model description, if its FMU can run here; else None, with
    the reason in the report (what the run would fail on when it loads the FMU).
    ``loaded``: the model descriptions of this check so far, by path."""
    if comp.path is None and source_scheme(comp.source):
        report.error(FmuLoadError(_not_a_file(comp)))
        return None
    path = comp.path if comp.path is not None else Path(comp.source)
    if loaded is not None and path in loaded:
        return loaded[path]
    md = _load_path(comp, path, system, report)
    if loaded is not None and md is not None:
        loaded[path] = md
    return md


def _load_path(comp: Component, path: Path, system: System, report: CheckReport):
    if not path.is_file():
        report.error(FmuLoadError(_missing_fmu(comp, path, system)))
        return None
    try:
        md = modeldesc.read(path)
    except CosimError as exc:
        report.error(FmuLoadError(f"component {comp.name!r}: {exc}"))
        return None
    import fmpy

    if fmpy.platform not in md.platforms:   # binaries/linux64, win64, darwin64 (FMI 2.0)
        report.error(FmuLoadError(_no_binary(comp, md, fmpy.platform,
                                             fmpy.sharedLibraryExtension)))
        return None
    return md


def _no_binary(comp: Component, md, platform: str, suffix: str) -> str:
    has = f"it has binaries for {', '.join(md.platforms)} only" if md.platforms else \
        "it has no binaries"
    sources = "; it ships C sources (sources/), which `fmpy compile` may build" \
        if md.has_sources else ""
    return (f"component {comp.name!r}: FMU {md.path.name} has no binary for this platform "
            f"(binaries/{platform}/{md.model_identifier}{suffix}): {has}{sources}")


def _not_a_file(comp: Component) -> str:
    """A source URL of a scheme this master does not open (``proxyfmu://``, ``http://``)."""
    scheme = source_scheme(comp.source)
    text = (f"component {comp.name!r}: source {comp.source!r} is a {scheme}:// URL, a scheme "
            "this master does not open: it runs FMU files, given by a path relative to the "
            "SSD or a file: URI")
    if scheme == "proxyfmu":  # ecos/libcosim's FMU in a process of its own
        file = urllib.parse.parse_qs(urllib.parse.urlsplit(comp.source).query).get("file")
        text += ("; proxyfmu is the out-of-process FMU host of ecos and libcosim"
                 + (f": point the source at the FMU itself, {file[0]}" if file else ""))
    return text


def _missing_fmu(comp: Component, path: Path, system: System) -> str:
    """Why ``comp``'s FMU file is missing and what to do: the closest .fmu names where
    it was looked for (a misspelt source), ``pneusim build`` when our build directory
    holds no FMU at all, the archive's content for an FMU missing from an .ssp."""
    where = f"component {comp.name!r}" + (f" in {system.origin}" if system.origin else "")
    extracted = system.source_file.parent if system.archive is not None else None
    if extracted is not None and extracted in path.resolve().parents:
        inner = path.resolve().relative_to(extracted).as_posix()
        members = sorted(p.relative_to(extracted).as_posix() for p in extracted.rglob("*.fmu"))
        return (f"component {comp.name!r} in {system.archive}: FMU {inner} is not in the "
                f"archive; {_closest(inner, members, 'it holds', 'it holds no FMU')}")
    shown = Path(comp.source).parent.as_posix() if comp.source else str(path.parent)
    fmus = sorted(p.name for p in path.parent.glob("*.fmu")) if path.parent.is_dir() else []
    if fmus:
        return (f"{where}: FMU {comp.source} not found; "
                f"{_closest(path.name, fmus, f'{shown} has', closest=f'closest in {shown}')}")
    if "build/fmus" in path.as_posix():
        state = "does not exist" if not path.parent.is_dir() else "holds no FMU"
        return f"{where}: FMU {comp.source} not found ({path.parent} {state}): run `pneusim build` first"
    return f"{where}: FMU {comp.source} not found ({path}); fix its source"


def _closest(name: str, names: list[str], label: str, empty: str = "",
             closest: str = "closest") -> str:
    """``closest: 'Tyre.fmu'`` (difflib on the names without directory and suffix, so
    that a shared ``resources/`` or ``.fmu`` does not count), else ``<label>: a, b``."""
    stem = {n: Path(n).stem for n in names}
    close = difflib.get_close_matches(Path(name).stem, list(stem.values()), n=3, cutoff=0.6)
    matches = [n for c in close for n in names if stem[n] == c]
    if matches:
        return f"{closest}: " + ", ".join(repr(c) for c in dict.fromkeys(matches))
    return f"{label}: {modeldesc.listing(names)}" if names else empty


def _check_connectors(comp: Component, md, report: CheckReport) -> None:
    """SSD connectors must name FMU variables of the same causality and type."""
    for c in comp.connectors.values():
        where = f"connector {comp.name}.{c.name}"
        var = md.variables.get(c.name)
        if var is None:
            wanted = (c.kind,) if c.kind in ("input", "output", "parameter") else ()
            report.error(SystemDescriptionError(
                f"{where}: FMU {md.path.name} {md.no_variable(c.name, wanted)}"))
        elif c.kind in ("input", "output", "parameter", "calculatedParameter") and c.kind != var.causality:
            report.error(IncompatibleConnectionError(
                f"{where}: kind {c.kind!r} but the FMU variable's causality is {var.causality!r}"))
        elif c.type is not None and c.type != var.type:
            report.error(IncompatibleConnectionError(
                f"{where}: type {c.type} but the FMU variable is {var.type}"))
        elif c.unit and var.unit and c.unit != var.unit:
            report.error(IncompatibleConnectionError(
                f"{where}: unit {c.unit!r} but the FMU variable's unit is {var.unit!r}; "
                "make them equal or drop the connector's unit"))


# -- connections --------------------------------------------------------------------

def _endpoint(end: tuple[str, str], conn: Connection, system: System, models: dict,
              is_start: bool):
    comp_name, var_name = end
    if not comp_name:
        raise SystemDescriptionError(
            f"connection {conn}: connections to the system's own connectors are not supported")
    comp = system.components.get(comp_name)
    if comp is None:
        raise SystemDescriptionError(f"connection {conn}: unknown component {comp_name!r}")
    md = models.get(comp_name)
    if md is None:
        raise FmuLoadError(f"connection {conn}: FMU of component {comp_name!r} could not be read")
    var = md.variables.get(var_name)
    if var is None:
        wanted = ("output",) if is_start else ("input",)
        raise SystemDescriptionError(f"connection {conn}: component {comp_name!r} "
                                     f"({md.path.name}) {md.no_variable(var_name, wanted)}")
    declared = comp.connectors.get(var_name)
    unit = var.unit or (declared.unit if declared is not None else None)
    return var, unit, md


def _resolve_one(conn: Connection, system: System, models: dict):
    (a, a_unit, a_md), (b, b_unit, b_md) = (_endpoint(e, conn, system, models, e_start)
                                            for e, e_start in ((conn.start, True),
                                                               (conn.end, False)))
    if a.causality != "output" or b.causality != "input":
        raise IncompatibleConnectionError(
            f"connection {conn}: {_side(conn.start, a)} to {_side(conn.end, b)}; "
            "connect an output (start) to an input (end)")
    if a.type != b.type and {a.type, b.type} != WIRE_INTEGERS:
        raise IncompatibleConnectionError(
            f"connection {conn}: type mismatch, {a.type} to {b.type}")
    causalities = f"{a.causality} -> {b.causality}"
    unit_text = f"{a_unit or '-'} -> {b_unit or '-'}"
    if a.type != "Real":
        if conn.transformation is not None:
            raise IncompatibleConnectionError(
                f"connection {conn}: a LinearTransformation needs Real variables, not {a.type}")
        type_text = a.type if a.type == b.type else f"{a.type} -> {b.type}"
        return (ResolvedConnection(conn.start, conn.end, b.type),
                (str(conn), causalities, type_text, unit_text, _items_note(a, b)))
    notes, factor, offset = [], 1.0, 0.0
    if not conn.suppress_unit_conversion:
        factor, offset = units.conversion(
            a_unit, units.lookup(a_unit, system.units, a_md.units),
            b_unit, units.lookup(b_unit, system.units, b_md.units), f"connection {conn}")
        notes.append(units.describe(factor, offset, a_unit, b_unit))
    elif a_unit != b_unit:
        notes.append("unit conversion suppressed")
    if conn.transformation is not None:
        lt = conn.transformation
        # units first, then the transformation: end = k (f x + o) + c
        factor, offset = lt.factor * factor, lt.factor * offset + lt.offset
        notes.append(f"LinearTransformation x {lt.factor:.10g} {lt.offset:+.10g}")
    note = "; ".join(n for n in notes if n) or "none"
    resolved = ResolvedConnection(conn.start, conn.end, "Real", factor, offset,
                                  "" if note == "none" else note)
    return resolved, (str(conn), causalities, "Real", unit_text, note)


#: FMI 2.0 sets and gets an Enumeration with fmi2SetInteger/fmi2GetInteger: on the
#: wire both are an fmi2Integer, so they connect to each other
WIRE_INTEGERS = {"Integer", "Enumeration"}


def _items_note(a, b) -> str:
    """What a connection into an Enumeration checks: the values its start may give
    must be items of the end's type (checked at every set, where the FMU lists them)."""
    if b.type != "Enumeration" or not b.items:
        return "none"
    if a.type == "Enumeration" and a.items and set(a.items.values()) <= set(b.items.values()):
        return "none"
    return f"values checked against the items of {b.declared or 'its enumeration'}"


def _side(end: tuple[str, str], var) -> str:
    return f"{'.'.join(end)} is {'an' if var.causality[0] in 'aeiou' else 'a'} {var.causality}"


def _warn_unconnected(system: System, report: CheckReport, sources: dict) -> None:
    for name, md in report.models.items():
        params = system.components[name].parameters
        for var in md.by_causality("input"):
            if (name, var.name) not in sources and var.name not in params:
                report.warnings.append(
                    f"input {name}.{var.name} is not connected and not set by a parameter "
                    f"binding; its start value {var.start} is used")
            elif (name, var.name) in sources and var.name in params:
                report.warnings.append(
                    f"input {name}.{var.name} is bound to {params[var.name]!r} and also "
                    f"connected ({sources[(name, var.name)]}): the connection sets it")


# -- what a run needs of the FMUs, and the export ------------------------------------

def variable_step_needs(system: System, models: dict, start=None, stop=None, step=None) -> list[str]:
    """Why a component would be stepped with a step it did not declare it can take.

    The fixed-step master steps every component at a constant step (its rate times the
    base step) except the last, which is shortened to end exactly at the stop time when
    the run (stop - start) is not a whole number of the component's steps: an FMU without
    ``canHandleVariableCommunicationStepSize`` would be asked for a variable step there.
    One message per such component, for the run from ``start`` to ``stop`` at ``step``
    (the system's DefaultExperiment where not given).
    """
    short = shortened(system, start, stop, step)
    stop = system.stop_time if stop is None else stop
    step = system.step if step is None else step
    return [f"component {name!r}: FMU {models[name].path.name} does not declare "
            f"canHandleVariableCommunicationStepSize, but its last step, from {last:.9g} s, is "
            f"shortened to end at the stop time {stop:.9g} s; choose a stop time that is "
            f"start + a whole number of its steps ({float(system.components[name].rate) * step:.9g} s)"
            for name, last in short.items()
            if name in models and not models[name].can_handle_variable_step]


def shortened(system: System, start=None, stop=None, step=None) -> dict:
    """:func:`cosim.algorithm.shortened_last_step` of a run of ``system`` (its
    DefaultExperiment where not given); empty where the run is not defined."""
    from .algorithm import shortened_last_step

    start = system.start_time if start is None else start
    stop = system.stop_time if stop is None else stop
    step = system.step if step is None else step
    if stop is None or step is None or not stop > start or not step > 0:
        return {}
    return shortened_last_step({n: c.rate for n, c in system.components.items()},
                               start, stop, step)


class Exported(NamedTuple):
    """What ``cosim export`` wrote: the archive, and the name of the parameter set that
    holds every binding (for ecos's ``--parameterSet``; None if nothing is bound)."""

    path: Path
    parameter_set: str | None


def export_ssp(ssd_path: str | Path, out_path: str | Path) -> Exported:
    """``cosim export``: a standard SSP 1.0 archive with the FMUs inside.

    The system is checked first; every connected variable gets a connector with the
    FMU's type and unit, so tools that need connectors (libcosim, ecos) find them.
    Bindings are written inline, in their sets (names kept), in the FMU's units with
    every mapping and transformation applied; when they come from sets of more than one
    name, every component also gets a set named after the system holding all of its
    values, since ecos applies only the one set named on its command line and neither
    ecos nor libcosim reads system-level bindings (docs/interop.md).
    The step annotations are optional: any SSP 1.0 tool runs the archive unchanged.
    """
    from . import ssp
    from .sspwrite import common_parameter_set

    system = ssp.read(ssd_path)
    report = resolve(system)
    report.raise_if_errors()
    used = {e for c in system.connections for e in (c.start, c.end)}
    for comp_name, var_name in sorted(used):
        comp, md = system.components[comp_name], report.models[comp_name]
        var = md.variables[var_name]
        old = comp.connectors.get(var_name)
        unit = var.unit or (old.unit if old is not None else None)
        declared = None
        if var.items and var.declared:   # SSP names the type: ssc:Enumeration name=
            declared = var.declared
            if system.enumerations.get(declared, var.items) != var.items:
                declared = f"{comp_name}.{declared}"  # two FMUs' types of one name
            system.enumerations[declared] = dict(var.items)
        comp.connectors[var_name] = Connector(var_name, var.causality, var.type,
                                              unit if var.type == "Real" else None,
                                              declared)
        if unit and unit not in system.units and unit in md.units:
            system.units[unit] = md.units[unit]  # so the archive defines every unit it names
    common = common_parameter_set(system)
    return Exported(ssp.write(system, out_path, parameter_set=common), common)
