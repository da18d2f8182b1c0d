"""Check a system against its FMUs before it runs: `resolve` and the `CheckReport`.

Every connection is checked (components and variables exist, an output feeds an input,
types agree, units are compatible, one source per input) and *resolved* into a
:class:`~cosim.system.ResolvedConnection` carrying ``end = factor * start + offset``:
the unit conversion from the start unit to the end unit, then the SSP
LinearTransformation (SSP 1.0: "performed in addition to any unit conversions";
``suppressUnitConversion`` leaves only the transformation). The engine calls
:func:`resolve` before every run, so this is the one place conversions are decided.
The same module gives the texts of ``cosim info`` and ``cosim check`` and
``cosim export`` (:func:`export_ssp`).
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from . import modeldesc, units
from .errors import CosimError, FmuLoadError, IncompatibleConnectionError, SystemDescriptionError
from .system import (Component, Connection, Connector, EnumerationItem, ResolvedConnection,
                     System, source_scheme)

ALGORITHMS = ("gauss-seidel", "jacobi")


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
    for comp in system.components.values():
        md = _load(comp, system, report)
        if md is not None:
            report.models[comp.name] = md
            _check_connectors(comp, md, report)
            _check_parameters(comp, md, system, report)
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

def _load(comp: Component, system: System, report: CheckReport):
    """The component's model description, if its FMU can run here; else None, with
    the reason in the report (what the run would fail on when it loads the FMU)."""
    if comp.path is None and source_scheme(comp.source):
        report.error(FmuLoadError(_not_a_file(comp)))
        return None
    path = comp.path if comp.path is not None else Path(comp.source)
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


#: what a variable of each causality is, for a refusal to set it
_NOT_SETTABLE = {
    "output": "an output",
    "calculatedParameter": "a calculatedParameter, computed by the FMU from its parameters",
    "local": "a local variable",
    "independent": "the independent variable, time",
}


def settable_refusal(component: str, var, md) -> str | None:
    """Why ``var`` cannot be given a value by a parameter binding or override, or None.

    FMI 2.0 (§3.2.3, the state machine of a co-simulation slave) lets a master call
    ``fmi2Set*`` before ``fmi2ExitInitializationMode`` on variables with
    ``variability != constant`` and ``initial`` exact or approx, and on inputs; a binding
    (SSP 1.0 ``ssd:ParameterBinding``) or a ``--param`` is meant to *hold*, which is
    true of parameters (fixed or tunable, ``initial="exact"``) and inputs only. An output
    or local with ``initial`` exact/approx would take the value as a start or a guess
    that the FMU's own equations then replace (and FMUs built on PythonFMU here refuse
    it outright), a calculatedParameter or ``calculated`` variable is computed by the
    FMU, and a constant or the independent variable can never be set.
    """
    if var.causality in ("parameter", "input") and var.variability != "constant":
        return None
    what = "a constant" if var.variability == "constant" else \
        _NOT_SETTABLE.get(var.causality, f"a {var.causality} variable")
    settable = sorted((v.name for v in md.variables.values()
                       if v.causality in ("parameter", "input") and v.variability != "constant"),
                      key=str.lower)
    instead = f"; those of {component}: {modeldesc.listing(settable)}" if settable else \
        f"; {component} has none"
    detail = f'causality="{var.causality}" variability="{var.variability}"' + \
        (f' initial="{var.initial}"' if var.initial else "")
    return (f"{component}.{var.name} is {what} ({detail}): only parameters and inputs "
            f"can be given values{instead}")


def _ssv_type(value) -> str | None:
    """The SSV type of a bound value, by its Python type (:func:`cosim.ssp.read` gives
    ssv:Real a float, ssv:Integer an int, ssv:Boolean a bool, ssv:String a str,
    ssv:Enumeration an :class:`~cosim.system.EnumerationItem`)."""
    if isinstance(value, EnumerationItem):
        return "Enumeration"
    if isinstance(value, (bool, np.bool_)):
        return "Boolean"
    if isinstance(value, numbers.Integral):
        return "Integer"
    if isinstance(value, numbers.Real):
        return "Real"
    if isinstance(value, str):
        return "String"
    return None


def _ssv_text(value) -> str:
    """A bound value as SSV writes it: ``true``, ``1.5``, ``'bump'``."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    return repr(value) if isinstance(value, str) else str(value)


#: FMU variable type -> the SSV value types a binding of it may have. FMI 2.0 sets each
#: type with its own fmi2Set* and converts nothing; an ssv:Integer on a Real is taken
#: as the same number (exact, as SSP 1.0's own Integer-to-Real connections are), and
#: an Enumeration is set with fmi2SetInteger, so an ssv:Integer binds it as well as an
#: ssv:Enumeration (an item name). Everything else, Real to Integer included (it would
#: have to round), is a mismatch.
BINDABLE = {"Real": ("Real", "Integer"), "Integer": ("Integer",),
            "Enumeration": ("Enumeration", "Integer"), "Boolean": ("Boolean",),
            "String": ("String",)}
#: the range of an fmi2Integer (a C int)
INT_MIN, INT_MAX = -2**31, 2**31 - 1


def binding_label(comp: Component, name: str, system: System) -> str:
    """How a message names the bound value ``comp.name``: ``parameter binding in
    FILE:LINE`` (its source), ``parameter override NAME=VALUE``, or, for a value set in
    code, ``parameter binding`` in the system's file if it has one."""
    source = comp.parameter_sources.get(name)
    if source is None:
        return "parameter binding" + (f" in {system.origin}" if system.origin else "")
    return f"parameter {'override' if source.override else 'binding in'} {source.where}"


def _check_parameters(comp: Component, md, system: System, report: CheckReport) -> None:
    for name in list(comp.parameters):
        label = binding_label(comp, name, system)
        var = md.variables.get(name)
        if var is None:
            report.error(SystemDescriptionError(
                f"{label}: {comp.name}.{name}: FMU {md.path.name} "
                f"{md.no_variable(name, ('parameter', 'input'))}"))
            continue
        refusal = settable_refusal(comp.name, var, md)
        if refusal is not None:
            report.error(SystemDescriptionError(f"{label}: {refusal}"))
            continue
        try:
            comp.parameters[name] = _bound_value(comp, name, var, md, system)
        except CosimError as exc:
            report.error(type(exc)(f"{label}: {exc}"))


def _bound_value(comp: Component, name: str, var, md, system: System):
    """The value bound to ``var`` as the FMU takes it: of its type, in its unit, the
    mapping's transformation applied, a finite number in range. The unit and the
    transformation are consumed (dropped from ``comp``), so a second check of the same
    system does not apply them again."""
    value = comp.parameters[name]
    given = _ssv_type(value)
    if given is not None and given not in BINDABLE.get(var.type, (given,)):
        raise SystemDescriptionError(
            f"{comp.name}.{name} is bound to ssv:{given} value {_ssv_text(value)}, but the "
            f"FMU variable ({md.path.name}) is of type {var.type}; bind it as "
            f"ssv:{BINDABLE[var.type][0]}")
    if given == "Enumeration":
        value = _item_value(comp.name, var, value)
    if given == "Integer" and var.type == "Real":
        value = float(value)
    source = comp.parameter_sources.get(name)
    unit = comp.parameter_units.pop(name, None)
    if unit and var.type == "Real" and not (source and source.suppress_unit_conversion):
        f, o = units.conversion(unit, units.lookup(unit, system.units, md.units),
                                var.unit, units.lookup(var.unit, system.units, md.units),
                                f"parameter {comp.name}.{name}")
        value = f * value + o
    if source is not None and source.transformation is not None:
        if var.type != "Real":
            raise SystemDescriptionError(
                f"{comp.name}.{name}: a LinearTransformation needs a Real variable, "
                f"not {var.type}")
        lt = source.transformation
        value = lt.factor * value + lt.offset
        comp.parameter_sources[name] = dataclasses.replace(source, transformation=None)
    _check_number(comp.name, var, value)
    return value


def _item_value(component: str, var, item: str) -> int:
    """The integer of the enumeration item named ``item`` in ``var``'s type."""
    items = var.items or {}
    if item in items:
        return items[item]
    close = difflib.get_close_matches(item, list(items), n=3, cutoff=0.6)
    known = ", ".join(f"{k}={v}" for k, v in items.items())
    hint = f"; closest: {', '.join(map(repr, close))}" if close else ""
    raise SystemDescriptionError(
        f"{component}.{var.name}: {item!r} is no item of its enumeration "
        f"({known or 'the FMU lists none'}){hint}")


def _check_number(component: str, var, value) -> None:
    """Refuse a value no FMU can take: a Real that is not finite (``1e400`` reads as
    inf), an Integer outside a C int, an Enumeration value that is no item."""
    if var.type == "Real" and not math.isfinite(value):
        raise SystemDescriptionError(f"{component}.{var.name} = {value!r} is not a finite "
                                     "number")
    if var.type in ("Integer", "Enumeration") and not INT_MIN <= value <= INT_MAX:
        raise SystemDescriptionError(f"{component}.{var.name} = {value} is out of the "
                                     f"range of an fmi2Integer ({INT_MIN}..{INT_MAX})")
    if var.type == "Enumeration" and var.items and value not in var.items.values():
        known = ", ".join(f"{k}={v}" for k, v in var.items.items())
        raise SystemDescriptionError(f"{component}.{var.name} = {value} is no item of its "
                                     f"enumeration ({known})")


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
    if a.type != b.type:
        raise IncompatibleConnectionError(
            f"connection {conn}: type mismatch, {a.type} to {b.type}")
    causalities = f"{a.causality} -> {b.causality}"
    unit_text = f"{a_unit or '-'} -> {b_unit or '-'}"
    if a.type != "Real":
        if conn.transformation is not None:
            raise IncompatibleConnectionError(
                f"connection {conn}: a LinearTransformation needs Real variables, not {a.type}")
        return (ResolvedConnection(conn.start, conn.end, a.type),
                (str(conn), causalities, a.type, unit_text, "none"))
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


# -- cosim info | check | export ---------------------------------------------------

def info_text(path: str | Path) -> str:
    """``cosim info``: an FMU's variables, or a system's components and connections."""
    path = Path(path)
    if path.suffix.lower() == ".fmu":
        return _fmu_info(modeldesc.read(path))
    from . import ssp

    system = ssp.read(path)
    lines = [f"system {system.name} ({path})",
             f"  start {system.start_time:g} s, stop {_opt(system.stop_time)} s, "
             f"base step {_opt(system.step)} s", "components:"]
    for c in system.components.values():
        params = ", ".join(f"{k}={v!r}" for k, v in c.parameters.items())
        lines.append(f"  {c.name:<14} {c.source}  rate {c.rate}" + (f"  [{params}]" if params else ""))
    lines.append("connections:")
    for conn in system.connections:
        extra = []
        if conn.transformation is not None:
            extra.append(f"x {conn.transformation.factor:g} {conn.transformation.offset:+g}")
        if conn.suppress_unit_conversion:
            extra.append("no unit conversion")
        lines.append(f"  {conn}" + (f"  ({', '.join(extra)})" if extra else ""))
    return "\n".join(lines)


def _fmu_info(md) -> str:
    lines = [f"FMU {md.model_name} ({md.path.name}), FMI {md.fmi_version} co-simulation",
             f"  canHandleVariableCommunicationStepSize: {_yn(md.can_handle_variable_step)}",
             f"  canGetAndSetFMUstate: {_yn(md.can_get_and_set_state)}",
             f"  default step {_opt(md.default_step)} s, stop {_opt(md.default_stop)} s",
             f"  {'variable':<24} {'causality':<20} {'type':<8} {'unit':<8} start"]
    for v in sorted(md.variables.values(), key=lambda v: (v.causality, v.name)):
        lines.append(f"  {v.name:<24} {v.causality:<20} {v.type:<8} {v.unit or '-':<8} "
                     f"{'-' if v.start is None else v.start}")
    return "\n".join(lines)


def check_text(report: CheckReport) -> str:
    """``cosim check``: every connection with causality, type, units and the conversion
    applied; the capability flags the algorithm needs; then warnings and errors."""
    head = ("connection", "causality", "type", "units", "applied")
    rows = [head] + report.rows
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = [f"system {report.system.name}: {len(report.connections)} connections, "
             f"algorithm {report.algorithm}"]
    lines += ["  " + "  ".join(r[i].ljust(widths[i]) for i in range(4)) + "  " + r[4] for r in rows]
    lines += _capabilities(report)
    lines += [f"warning: {w}" for w in report.warnings]
    lines += [f"error: {e}" for e in report.errors]
    lines.append("OK" if report.ok else f"{len(report.errors)} error(s)")
    return "\n".join(lines)


def variable_step_needs(system: System, models: dict, start=None, stop=None, step=None) -> list[str]:
    """Why a component would be stepped with a step it did not declare it can take.

    The fixed-step master steps every component at a constant step (its rate times the
    base step) except the last, which is shortened to end exactly at the stop time when
    the run (stop - start) is not a whole number of the component's steps: an FMU without
    ``canHandleVariableCommunicationStepSize`` would be asked for a variable step there.
    One message per such component, for the run from ``start`` to ``stop`` at ``step``
    (the system's DefaultExperiment where not given).
    """
    short = _shortened(system, start, stop, step)
    stop = system.stop_time if stop is None else stop
    step = system.step if step is None else step
    return [f"component {name!r}: FMU {models[name].path.name} does not declare "
            f"canHandleVariableCommunicationStepSize, but its last step, from {last:.9g} s, is "
            f"shortened to end at the stop time {stop:.9g} s; choose a stop time that is "
            f"start + a whole number of its steps ({float(system.components[name].rate) * step:.9g} s)"
            for name, last in short.items()
            if name in models and not models[name].can_handle_variable_step]


def _shortened(system: System, start=None, stop=None, step=None) -> dict:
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


def _capabilities(report: CheckReport) -> list[str]:
    """What the algorithm needs of each FMU, and what it does without it."""
    system = report.system
    short = _shortened(system)
    lines = ["capabilities:"]
    for name, md in report.models.items():
        rate = system.components[name].rate
        var = _yn(md.can_handle_variable_step)
        need = " (needed: its last step is shortened to the stop time)" \
            if name in short and var == "no" else ""
        lines.append(f"  {name:<14} rate {str(rate):<4} canHandleVariableCommunicationStepSize "
                     f"{var}{need}, canGetAndSetFMUstate {_yn(md.can_get_and_set_state)}")
    lines.append("  every step but a shortened last one is constant: "
                 "canHandleVariableCommunicationStepSize is needed only there")
    lines.append("  algebraic loops are solved at the communication point by repeated set/get "
                 "of their feedthrough outputs; no step is redone, so canGetAndSetFMUstate "
                 "is not needed")
    return lines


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
        comp.connectors[var_name] = Connector(var_name, var.causality, var.type,
                                              unit if var.type == "Real" else None)
        if unit and unit not in system.units and unit in md.units:
            system.units[unit] = md.units[unit]  # so the archive defines every unit it names
    common = common_parameter_set(system)
    return Exported(ssp.write(system, out_path, parameter_set=common), common)


def _yn(flag: bool) -> str:
    return "yes" if flag else "no"


def _opt(x) -> str:
    return "-" if x is None else f"{x:g}"
