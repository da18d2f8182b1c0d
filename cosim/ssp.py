"""Read SSP 1.0 system descriptions (.ssd, .ssp archives, .ssv parameter sets).

Every file is validated against the normative SSP 1.0 XSDs shipped with fmpy before it
is interpreted, so a malformed file is refused with one line naming the file and the
line the schema objects to. Writing is in :mod:`cosim.sspwrite`; :func:`write` is
re-exported here so that ``cosim.ssp.read``/``cosim.ssp.write`` are the API. The
namespaces and the validation both use are in :mod:`cosim.sspxml` (re-exported here).

SSP 1.0 has no communication step. This project stores it in an annotation
(``ssc:Annotation type="org.pneusim.cosim"``, namespace :data:`PC_NS`), which other
tools ignore::

    <ssd:DefaultExperiment startTime="0" stopTime="3">
      <ssd:Annotations>
        <ssc:Annotation type="org.pneusim.cosim">
          <pc:Experiment stepSize="0.001"/>          <!-- base step, s -->
        </ssc:Annotation>
      </ssd:Annotations>
    </ssd:DefaultExperiment>
    ...
    <ssd:Component name="actuator" source="../build/fmus/PneumaticActuator.fmu">
      ...
      <ssd:Annotations>
        <ssc:Annotation type="org.pneusim.cosim">
          <pc:Component rate="1/4"/>   <!-- step = rate x base step: 4 sub-steps -->
          <!-- isolate="true": the FMU runs in a process of its own (cosim.isolate) -->
        </ssc:Annotation>
      </ssd:Annotations>
    </ssd:Component>

Without these, the Open Simulation Platform's annotation (type
``com.opensimulationplatform``: ``osp:FixedStepAlgorithm baseStepSize`` in the default
experiment, ``osp:StepSizeHint value`` on a component) is read instead, so systems
written for libcosim keep their steps.
"""
from __future__ import annotations

import dataclasses
import difflib
import hashlib
import math
import zipfile
from fractions import Fraction
from pathlib import Path

from lxml import etree

from . import cache
from .errors import SystemDescriptionError
from .sspxml import (FMU_TYPE, NS, OSP_NS, OSP_TYPE, PC_NS, PC_TYPE, SSC_NS,  # noqa: F401
                     SSD_IN_SSP, SSD_NS, SSM_NS, SSV_NS, validate)
from .system import (BASE_UNITS, BindingSource, Component, Connection, Connector,
                     EnumerationItem, LinearTransformation, System, Unit)

TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")


def read(path: str | Path, parameter_sets=()) -> System:
    """Read a system from an .ssd file or an .ssp archive.

    Parameters
    ----------
    path : str or Path
        ``.ssd`` (components resolved relative to it) or ``.ssp`` (extracted once to a
        cache directory keyed by its content; its ``SystemStructure.ssd`` is read).
    parameter_sets : iterable of str or Path
        Extra ``.ssv`` files applied after the SSD's own bindings, with system-level
        names ``component.variable`` (later files win).

    Raises
    ------
    SystemDescriptionError
        A malformed or unsupported file, naming it and the offending line.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".ssd", ".ssp"):
        what = "an FMU" if suffix == ".fmu" else f"a {suffix or 'suffix-less'} file"
        raise SystemDescriptionError(
            f"{path}: {what}, not a system: run, check and export need an .ssd or .ssp "
            f"system; `cosim info {path if suffix == '.fmu' else 'FILE.fmu'}` describes an FMU")
    if not path.is_file():
        raise SystemDescriptionError(f"{path}: system description not found")
    if suffix == ".ssp":
        system = _read_archive(path)
    else:
        system = _system(_parse(path, "SystemStructureDescription.xsd"), path.resolve())
    for ssv in parameter_sets:
        _apply_system_parameters(system, _ssv_bindings(ssv))
    return system


def _read_archive(archive: Path) -> System:
    """The system of an .ssp; messages name the archive and the file inside it
    (``q.ssp/SystemStructure.ssd:12``), not the cache directory it is extracted to."""
    target = _extract(archive)

    def named(text: str) -> str:
        for extracted in {str(target.resolve()), str(target)}:
            text = text.replace(extracted, str(archive))
        return text

    try:
        path = target / SSD_IN_SSP
        system = _system(_parse(path, "SystemStructureDescription.xsd"), path.resolve())
    except SystemDescriptionError as exc:
        raise SystemDescriptionError(named(str(exc))) from None
    for comp in system.components.values():   # the check's messages name them later
        for name, source in comp.parameter_sources.items():
            comp.parameter_sources[name] = dataclasses.replace(source, where=named(source.where))
    system.archive = archive.resolve()
    return system


def write(system: System, path: str | Path, **kw) -> Path:
    """Write ``system`` as .ssd or, by suffix, as an .ssp archive with its FMUs inside
    (:func:`cosim.sspwrite.write`)."""
    from .sspwrite import write as _write

    return _write(system, path, **kw)


def read_ssv(path: str | Path) -> dict[str, tuple[object, str | None]]:
    """Parameters of an .ssv file: ``{name: (typed value, unit or None)}``."""
    return {name: (value, unit) for name, value, unit, _ in _ssv_bindings(path)}


def _ssv_bindings(path) -> list:
    """An .ssv file's parameters as bindings ``(name, value, unit, BindingSource)``."""
    path = Path(path)
    if not path.is_file():
        raise SystemDescriptionError(f"{path}: parameter set not found")
    root = _parse(path, "SystemStructureParameterValues.xsd")
    return [(name, value, unit, BindingSource(f"{path}:{line}", root.get("name")))
            for name, (value, unit, line) in _parameter_set(root, path).items()]


# -- XML and validation -------------------------------------------------------------

def _parse(path: Path, schema: str) -> etree._Element:
    try:
        tree = etree.parse(str(path))
    except etree.XMLSyntaxError as exc:
        line = exc.lineno or (exc.position[0] if exc.position else 0)
        raise SystemDescriptionError(f"{path}:{line}: not well-formed XML: {exc.msg}") from None
    validate(tree.getroot(), schema, path)
    return tree.getroot()


def _extract(archive: Path) -> Path:
    """Extract an .ssp once, into the cache (:func:`cosim.cache.directory`: used only
    where it is this user's alone, since the archive's FMU binaries get loaded) under
    a name made of its content hash, by :func:`cosim.cache.extract` (size-bounded;
    links, absolute and climbing entries refused)."""
    digest = hashlib.sha256(archive.read_bytes()).hexdigest()[:16]

    def fill(where: Path) -> None:
        try:
            with zipfile.ZipFile(archive) as zf:
                if SSD_IN_SSP not in zf.namelist():
                    raise SystemDescriptionError(f"{archive}: SSP archive has no {SSD_IN_SSP}")
        except zipfile.BadZipFile:
            raise SystemDescriptionError(f"{archive}: not an SSP archive (not a zip file)") from None
        # bounded, no link, no absolute or climbing entry; a failed fill is removed
        cache.extract(archive, where, error=SystemDescriptionError)

    return cache.directory("ssp", f"{archive.stem}-{digest}", fill,
                           complete=lambda path: (path / SSD_IN_SSP).is_file())


# -- SSD -> System ------------------------------------------------------------------

def _system(root: etree._Element, path: Path) -> System:
    sys_el = root.find("ssd:System", NS)
    system = System(root.get("name"), source_file=path,
                    description=root.get("description") or sys_el.get("description"))
    for unit_el in root.findall("ssd:Units/ssc:Unit", NS):
        unit = _unit(unit_el)
        system.units[unit.name] = unit
    for enum_el in root.findall("ssd:Enumerations/ssc:Enumeration", NS):
        system.enumerations[enum_el.get("name")] = {
            item.get("name"): int(item.get("value")) for item in enum_el.findall("ssc:Item", NS)}
    _default_experiment(root.find("ssd:DefaultExperiment", NS), system)
    for el in sys_el.findall("ssd:Elements/*", NS):
        if etree.QName(el).localname != "Component":
            raise SystemDescriptionError(
                f"{path}:{el.sourceline}: {etree.QName(el).localname} elements are not supported; "
                "flatten the system into FMU components")
        _component(el, system, path)
    for el in sys_el.findall("ssd:Connections/ssd:Connection", NS):
        system.connections.append(_connection(el))
    # System-level bindings take precedence over component-level ones (SSP 1.0).
    _apply_system_parameters(system, _bindings(sys_el, path))
    return system


def _number(el: etree._Element, attr: str, default=None, kind=float):
    """Attribute ``attr`` of ``el`` as a finite ``kind``, ``default`` if absent; the
    schema lets through text that is no number (``1e``) or none we can use (``INF``, or
    a step annotation it does not validate), so a bad one is refused here in one line."""
    text = el.get(attr)
    if text is None:
        return default
    try:
        value = kind(text)
        if kind is float and not math.isfinite(value):
            raise ValueError
    except ValueError:
        tag = etree.QName(el).localname
        raise SystemDescriptionError(
            f"{el.getroottree().docinfo.URL}:{el.sourceline}: {tag} {attr}={text!r} is not a "
            f"finite {'integer' if kind is int else 'number'}") from None
    return value


def _unit(el: etree._Element) -> Unit:
    base = el.find("ssc:BaseUnit", NS)
    return Unit(el.get("name"), tuple(_number(base, k, 0, int) for k in BASE_UNITS),
                _number(base, "factor", 1.0), _number(base, "offset", 0.0))


def _default_experiment(el, system: System) -> None:
    if el is None:
        return
    system.start_time = _number(el, "startTime", 0.0)
    system.stop_time = _number(el, "stopTime") if el.get("stopTime") else None
    ours = _annotation(el, PC_TYPE, "pc:Experiment")
    if ours is not None and ours.get("stepSize"):
        system.step = _number(ours, "stepSize")
        return
    osp = _annotation(el, OSP_TYPE, "osp:Algorithm/osp:FixedStepAlgorithm")
    if osp is not None and osp.get("baseStepSize"):
        system.step = _number(osp, "baseStepSize")


def _annotation(el, type_: str, child: str):
    for ann in el.findall("ssd:Annotations/ssc:Annotation", NS):
        if ann.get("type") == type_:
            found = ann.find(child, NS)
            if found is not None:
                return found
    return None


def _component(el: etree._Element, system: System, path: Path) -> None:
    name, where = el.get("name"), f"{path}:{el.sourceline}"
    if el.get("type", FMU_TYPE) != FMU_TYPE:
        raise SystemDescriptionError(
            f"{where}: component {name!r} has type {el.get('type')!r}; only FMUs ({FMU_TYPE}) are supported")
    if name in system.components:
        raise SystemDescriptionError(f"{where}: component {name!r} appears twice")
    if "." in name:
        raise SystemDescriptionError(f"{where}: component name {name!r} must not contain a dot")
    comp = system.add_component(name, el.get("source"), rate=_rate(el, system, where))
    comp.isolate = _isolate(el, where)
    for c in el.findall("ssd:Connectors/ssd:Connector", NS):
        comp.connectors[c.get("name")] = _connector(c)
    for binding in _bindings(el, path, comp.path):
        _apply(comp, *binding)


def _rate(el, system: System, where: str) -> Fraction:
    ours = _annotation(el, PC_TYPE, "pc:Component")
    try:
        if ours is not None and ours.get("rate"):
            rate = Fraction(ours.get("rate"))
        else:
            hint = _annotation(el, OSP_TYPE, "osp:StepSizeHint")
            if hint is None or not system.step:
                return Fraction(1)
            rate = Fraction(_number(hint, "value") / system.step).limit_denominator(1000)
    except (ValueError, ZeroDivisionError, TypeError, OverflowError):
        raise SystemDescriptionError(f"{where}: component {el.get('name')!r}: bad rate annotation") from None
    if rate <= 0 or (rate.numerator != 1 and rate.denominator != 1):
        raise SystemDescriptionError(
            f"{where}: component {el.get('name')!r}: rate {rate} must be an integer n or 1/n")
    return rate


def _isolate(el, where: str) -> bool:
    """``<pc:Component isolate="true"/>``: the FMU runs in a process of its own."""
    ours = _annotation(el, PC_TYPE, "pc:Component")
    text = None if ours is None else ours.get("isolate")
    if text is None:
        return False
    if text not in ("true", "false", "1", "0"):
        raise SystemDescriptionError(f"{where}: component {el.get('name')!r}: isolate="
                                     f"{text!r} is not a boolean (true or false)")
    return text in ("true", "1")


def _connector(el: etree._Element) -> Connector:
    type_, unit, declared = None, None, None
    for t in TYPES:
        t_el = el.find(f"ssc:{t}", NS)
        if t_el is not None:
            type_, unit = t, t_el.get("unit")
            declared = t_el.get("name") if t == "Enumeration" else None
    return Connector(el.get("name"), el.get("kind"), type_, unit, declared)


def _connection(el: etree._Element) -> Connection:
    lt = el.find("ssc:LinearTransformation", NS)
    transformation = None
    if lt is not None:
        transformation = LinearTransformation(_number(lt, "factor", 1.0), _number(lt, "offset", 0.0))
    elif any(el.find(f"ssc:{t}MappingTransformation", NS) is not None
             for t in ("Boolean", "Integer", "Enumeration")):
        raise SystemDescriptionError(
            f"{el.getroottree().docinfo.URL}:{el.sourceline}: only LinearTransformation is supported on connections")
    return Connection((el.get("startElement", ""), el.get("startConnector")),
                      (el.get("endElement", ""), el.get("endConnector")), transformation,
                      el.get("suppressUnitConversion", "false") in ("true", "1"))


# -- parameter bindings ---------------------------------------------------------------

#: what a ParameterBinding and its ParameterMapping hold: (MIME type, inline element,
#: schema, what it is called)
_SOURCES = {
    "set": ("application/x-ssp-parameter-set", "ssd:ParameterValues/ssv:ParameterSet",
            "SystemStructureParameterValues.xsd", "parameter set"),
    "mapping": ("application/x-ssp-parameter-mapping", "ssm:ParameterMapping",
                "SystemStructureParameterMapping.xsd", "parameter mapping"),
}


def _bindings(el: etree._Element, path: Path, fmu: Path | None = None):
    """Yield ``(name, value, unit, BindingSource)`` for every parameter of every
    ``ssd:ParameterBinding`` of ``el``, in document order (a later one wins).

    The parameter source is inline (``ssd:ParameterValues``) or an .ssv file
    (``source``, relative to the SSD, or with ``sourceBase="component"`` a member of
    the component's FMU ``fmu``). Names get the binding's ``prefix``, then its
    ``ssd:ParameterMapping`` (inline or an .ssm) renames them and may transform the
    values (SSP 1.0: prefix first, then the mapping; an entry may name a parameter
    with or without the prefix).
    """
    for b in el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        where = f"{path}:{b.sourceline}"
        pset, shown = _binding_source(b, "set", path, fmu, where)
        if pset is None:
            continue
        prefix = b.get("prefix", "")
        params = {prefix + p: v for p, v in _parameter_set(pset, shown).items()}
        mapping = _mapping(b.find("ssd:ParameterMapping", NS), path, fmu, where)
        for entry in mapping.values():   # before any is applied: the file to fix first
            if entry.source not in params and prefix + entry.source not in params:
                raise SystemDescriptionError(
                    f"{entry.where}: mapping entry source {entry.source!r} is no parameter "
                    f"of {shown}; {_closest(entry.source, list(params), 'its parameters')}")
        for full, (value, unit, line) in params.items():
            origin = BindingSource(f"{shown}:{line}", pset.get("name"))
            entry = mapping.get(full) or mapping.get(full[len(prefix):])
            if entry is None:
                yield full, value, unit, origin
            else:
                yield entry.target, entry.map(value), unit, dataclasses.replace(
                    origin, where=f"{origin.where} via {entry.where}",
                    transformation=entry.transformation,
                    suppress_unit_conversion=entry.suppress_unit_conversion)


def _closest(name: str, names: list[str], label: str) -> str:
    """``closest: 'a', 'b'`` (difflib), else ``<label>: a, b, c``."""
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.6)
    if close:
        return "closest: " + ", ".join(map(repr, close))
    return f"{label}: {', '.join(names) or 'none'}"


def _binding_source(el, kind: str, path: Path, fmu, where: str):
    """The root element of a binding's parameter set or mapping (``kind``), inline or
    from its ``source``, and the name to give it in messages; ``(None, None)`` if it
    has none."""
    mime, inline, schema, what = _SOURCES[kind]
    if el.get("type", mime) != mime:
        raise SystemDescriptionError(f"{where}: {what} type {el.get('type')!r} is not "
                                     f"supported (only {mime})")
    source = el.get("source")
    if not source:
        root = el.find(inline, NS)
        if root is None:
            return None, None
        validate(root, schema, where)
        return root, path
    if el.get("sourceBase", "SSD") == "component":
        if fmu is None:
            raise SystemDescriptionError(f"{where}: sourceBase='component' on a system")
        return _parse_member(fmu, source, schema, where), f"{fmu}/{source}"
    file = (path.parent / source).resolve()
    if not file.is_file():
        raise SystemDescriptionError(f"{where}: {what} {source} not found ({file})")
    return _parse(file, schema), file


def _parse_member(fmu: Path, member: str, schema: str, where: str) -> etree._Element:
    """A file inside an FMU (``sourceBase="component"``), parsed and validated."""
    shown = f"{fmu}/{member}"
    try:
        with zipfile.ZipFile(fmu) as zf:
            data = zf.read(member.lstrip("/"))
    except (OSError, KeyError, zipfile.BadZipFile) as exc:
        raise SystemDescriptionError(f"{where}: cannot read {shown} "
                                     f"({exc.__class__.__name__}: {exc})") from None
    try:
        root = etree.fromstring(data, base_url=shown)
    except etree.XMLSyntaxError as exc:
        raise SystemDescriptionError(f"{shown}:{exc.lineno}: not well-formed XML: {exc.msg}") from None
    validate(root, schema, shown)
    return root


class _MappingEntry:
    """An ``ssm:MappingEntry``: ``source`` (a name of the parameter set) is bound as
    ``target``; a LinearTransformation waits for the check (units first), a mapping
    table of Boolean, Integer or Enumeration values applies here."""

    def __init__(self, el, where: str):
        self.source, self.target, self.where = el.get("source"), el.get("target"), where
        self.suppress_unit_conversion = el.get("suppressUnitConversion", "false") in ("true", "1")
        self.transformation, self.table = None, None
        lt = el.find("ssc:LinearTransformation", NS)
        if lt is not None:
            self.transformation = LinearTransformation(_number(lt, "factor", 1.0),
                                                       _number(lt, "offset", 0.0))
        for kind, parse in (("Boolean", lambda t: t.strip() in ("true", "1")),
                            ("Integer", int), ("Enumeration", EnumerationItem)):
            table = el.find(f"ssc:{kind}MappingTransformation", NS)
            if table is not None:
                self.table = {parse(e.get("source")): parse(e.get("target"))
                              for e in table.findall("ssc:MapEntry", NS)}

    def map(self, value):
        """``value`` through the mapping table, if any: an entry of the value's own type
        (a Boolean table does not map the Integer 1); others pass unchanged."""
        for source, target in (self.table or {}).items():
            if type(source) is type(value) and source == value:
                return target
        return value


def _mapping(el, path: Path, fmu, where: str) -> dict:
    """A binding's ``ssd:ParameterMapping`` ``el`` as ``{source name: _MappingEntry}``."""
    root, shown = (None, None) if el is None else _binding_source(el, "mapping", path, fmu,
                                                                    where)
    entries = {}
    for e in ([] if root is None else root.findall("ssm:MappingEntry", NS)):
        entry = _MappingEntry(e, f"{shown}:{e.sourceline}")
        if entry.source in entries:
            raise SystemDescriptionError(f"{entry.where}: a second mapping entry for "
                                         f"{entry.source!r}")
        entries[entry.source] = entry
    return entries


def _parameter_set(root: etree._Element, path) -> dict[str, tuple[object, str | None, int]]:
    """``{name: (typed value, unit or None, line)}`` of an ``ssv:ParameterSet``."""
    params = {}
    for p in root.findall("ssv:Parameters/ssv:Parameter", NS):
        for t in TYPES:
            v = p.find(f"ssv:{t}", NS)
            if v is not None:
                break
        if t == "Binary":
            raise SystemDescriptionError(
                f"{path}:{p.sourceline}: parameter {p.get('name')!r}: Binary values are not supported")
        params[p.get("name")] = (_typed(t, v), v.get("unit"), p.sourceline)
    return params


def _typed(type_: str, el: etree._Element):
    """The ``value`` of an ``ssv:<type_>`` element as that type (an Enumeration's item
    name as :class:`EnumerationItem`, resolved against the FMU by the check)."""
    if type_ in ("Real", "Integer"):
        return _number(el, "value", kind=float if type_ == "Real" else int)
    if type_ == "Boolean":
        return el.get("value").strip() in ("true", "1")
    if type_ == "Enumeration":
        return EnumerationItem(el.get("value"))
    return el.get("value")


def _apply(comp: Component, name: str, value, unit, source: BindingSource) -> None:
    comp.parameters[name] = value
    comp.parameter_sources[name] = source
    if unit:
        comp.parameter_units[name] = unit
    else:
        comp.parameter_units.pop(name, None)


def _apply_system_parameters(system: System, bindings) -> None:
    """Apply system-level names ``component.variable`` (component names have no dot)."""
    for name, value, unit, source in bindings:
        comp_name, dot, var = name.partition(".")
        if not dot or comp_name not in system.components:
            hint = _closest(comp_name, list(system.components), "its components")
            raise SystemDescriptionError(
                f"{source.where}: parameter {name!r} names no component of system "
                f"{system.name!r}; use COMPONENT.VARIABLE ({hint}) or bind it on the "
                "component")
        _apply(system.components[comp_name], var, value, unit, source)
