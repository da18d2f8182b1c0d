"""Write a :class:`~cosim.system.System` as SSP 1.0: an .ssd file or an .ssp archive.

The output is plain SSP 1.0 and is validated against the XSD before it is written.
Steps go into optional annotations that other tools may ignore: this project's
(``org.pneusim.cosim``, see :mod:`cosim.ssp`) and the Open Simulation Platform's
(``com.opensimulationplatform``: base step and per-component step-size hints), so that
libcosim runs the same multi-rate schedule. An .ssp holds the FMUs as
``resources/<name>.fmu`` and ``SystemStructure.ssd`` pointing at them.
"""
from __future__ import annotations

import io
import os
import tempfile
import zipfile
from fractions import Fraction
from pathlib import Path

from lxml import etree

from .errors import SystemDescriptionError, check_writable, writing
from .sspxml import NS, OSP_NS, OSP_TYPE, PC_NS, PC_TYPE, SSD_IN_SSP, validate
from .system import BASE_UNITS, Component, Connector, EnumerationItem, System


def write(system: System, path: str | Path, *, parameter_set: str | None = None) -> Path:
    """Write ``system`` to ``path``: ``.ssd`` (sources relative to it) or ``.ssp``.

    Bound values are written inline, in sets of the names they were read from
    (:func:`parameter_sets`); ``parameter_set`` (:func:`common_parameter_set`) adds to
    every component a set of that name with all its values, for tools that apply only
    one named set.

    The file gets the mode of any newly created file (0666 less the umask), also when
    it replaces an older one. A path that cannot be written raises
    :class:`~cosim.errors.OutputError` naming it and the operating system's reason.
    A system read from an .ssp can be written as .ssp only: as .ssd, its sources
    would point into the temporary cache the archive was extracted to.
    """
    given, path = path, Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".ssd", ".ssp"):
        raise SystemDescriptionError(f"{path}: write a .ssd or a .ssp file")
    check_writable(given)  # before reading and packing the FMUs
    if suffix == ".ssd":
        _refuse_extracted(system, path)
        sources = {c.name: _relative(c, path.parent) for c in system.components.values()}
        data = to_bytes(system, sources, parameter_set)
    else:
        data = _archive(system, parameter_set)
    _atomic_write(given, data)
    return path


def _refuse_extracted(system: System, path: Path) -> None:
    """An .ssd must not point into the cache an .ssp was extracted to."""
    if system.archive is None or system.source_file is None:
        return
    cache = system.source_file.parent.resolve()
    for comp in system.components.values():
        if comp.path is not None and cache in comp.path.resolve().parents:
            raise SystemDescriptionError(
                f"{path}: component {comp.name!r} is {comp.source} inside the archive "
                f"{system.archive}; an .ssd would point into the temporary cache it is "
                f"extracted to: save the system as .ssp")


def _archive(system: System, parameter_set: str | None = None) -> bytes:
    """The .ssp archive of ``system``: the SSD and one copy of each FMU file."""
    resources = _resources(system)
    ssd = to_bytes(system, {name: arc for name, (arc, _) in resources.items()}, parameter_set)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(SSD_IN_SSP, ssd)
        for arc, fmu in {arc: fmu for arc, fmu in resources.values()}.items():
            zf.write(fmu, arc)
    return buffer.getvalue()


def to_bytes(system: System, sources: dict[str, str], parameter_set: str | None = None) -> bytes:
    """The SSD document of ``system`` with component ``sources`` (validated)."""
    root = _root(system, sources, parameter_set)
    validate(root, "SystemStructureDescription.xsd", f"<written {system.name}>")
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _relative(comp: Component, directory: Path) -> str:
    if comp.path is None:
        return comp.source
    return Path(os.path.relpath(comp.path.resolve(), directory.resolve())).as_posix()


def _resources(system: System) -> dict[str, tuple[str, Path]]:
    """component -> (archive name, FMU file); one copy per distinct FMU file."""
    by_file: dict[Path, str] = {}
    result = {}
    for comp in system.components.values():
        fmu = (comp.path or Path(comp.source)).resolve()
        if not fmu.is_file():
            raise SystemDescriptionError(f"component {comp.name!r}: FMU {fmu} not found; cannot pack it")
        if fmu not in by_file:
            arc, n = f"resources/{fmu.name}", 1
            while arc in by_file.values():
                n += 1
                arc = f"resources/{fmu.stem}_{n}{fmu.suffix}"
            by_file[fmu] = arc
        result[comp.name] = (by_file[fmu], fmu)
    return result


def _atomic_write(path, data: bytes) -> None:
    """Write ``data`` to a temporary file next to ``path``, then move it there: no
    half-written file, also when the run is interrupted. The one place where the
    output is written: an OSError is :class:`~cosim.errors.OutputError` naming ``path``
    as given."""
    target = Path(path)
    with writing(path):
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            _replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise


def _replace(tmp: str, path: Path) -> None:
    """Move the finished temporary file ``tmp`` onto ``path`` with the mode a plain
    ``open(path, "w")`` would give a new file: mkstemp makes it 0600, private."""
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, path)


def _umask() -> int:
    """The process's umask (read by setting and restoring it: there is no getter)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _e(parent, tag: str, **attrs):
    prefix, _, local = tag.partition(":")
    el = etree.SubElement(parent, f"{{{NS[prefix]}}}{local}")
    for k, v in attrs.items():
        if v is not None:
            el.set(k, str(v))
    return el


def _root(system: System, sources: dict[str, str], parameter_set: str | None = None):
    # Annotation namespaces are declared on the root too: libcosim's parser reads an
    # xmlns attribute on osp:Algorithm as a child element ("Unknown algorithm").
    nsmap = {k: NS[k] for k in ("ssd", "ssc", "ssv")}
    nsmap.update(osp=OSP_NS, pc=PC_NS)
    root = etree.Element(f"{{{NS['ssd']}}}SystemStructureDescription", nsmap=nsmap)
    root.set("version", "1.0")
    root.set("name", system.name)
    if system.description:
        root.set("description", system.description)
    sys_el = _e(root, "ssd:System", name=system.name)
    elements = _e(sys_el, "ssd:Elements")
    base = _osp_base(system)
    multirate = base is not None and any(c.rate != 1 for c in system.components.values())
    ends = _connection_ends(system)
    enumerations = dict(system.enumerations)
    for comp in system.components.values():
        _component(elements, comp, sources[comp.name], system, base if multirate else None,
                   parameter_set, ends.get(comp.name, ()), enumerations)
    if not len(elements):
        sys_el.remove(elements)
    if system.connections:
        conns = _e(sys_el, "ssd:Connections")
        for c in system.connections:
            _connection(conns, c)
    if enumerations:
        enums = _e(root, "ssd:Enumerations")
        for name, items in enumerations.items():
            enum = _e(enums, "ssc:Enumeration", name=name)
            for item, value in items.items():
                _e(enum, "ssc:Item", name=item, value=str(value))
    if system.units:
        units = _e(root, "ssd:Units")
        for u in system.units.values():
            unit = _e(units, "ssc:Unit", name=u.name)
            attrs = {b: e for b, e in zip(BASE_UNITS, u.exponents) if e}
            if u.factor != 1.0:
                attrs["factor"] = repr(float(u.factor))
            if u.offset != 0.0:
                attrs["offset"] = repr(float(u.offset))
            _e(unit, "ssc:BaseUnit", **attrs)
    _default_experiment(root, system, base)
    return root


def _osp_base(system: System) -> float | None:
    """libcosim's base step: the fastest component's step (all others are multiples)."""
    if not system.step:
        return None
    rates = [c.rate for c in system.components.values()] or [Fraction(1)]
    return system.step * float(min(rates))


def _default_experiment(root, system: System, base: float | None) -> None:
    if system.start_time == 0.0 and system.stop_time is None and not system.step:
        return
    de = _e(root, "ssd:DefaultExperiment", startTime=repr(float(system.start_time)),
            stopTime=None if system.stop_time is None else repr(float(system.stop_time)))
    if system.step:
        anns = _e(de, "ssd:Annotations")
        ours = _e(anns, "ssc:Annotation", type=PC_TYPE)
        etree.SubElement(ours, f"{{{PC_NS}}}Experiment").set(
            "stepSize", repr(float(system.step)))
        osp = _e(anns, "ssc:Annotation", type=OSP_TYPE)
        alg = etree.SubElement(osp, f"{{{OSP_NS}}}Algorithm")
        _e(alg, "osp:FixedStepAlgorithm", baseStepSize=repr(base))


def _component(parent, comp: Component, source: str, system: System, base,
               common: str | None, ends=(), enumerations=None) -> None:
    """``base``: the OSP base step where the system is multi-rate (a step hint for each
    component), else None; ``ends``: the component's connection ends (``(name, kind)``);
    ``enumerations``: the SSD's enumeration types, which an Enumeration connector adds
    its type to."""
    enumerations = {} if enumerations is None else enumerations
    el = _e(parent, "ssd:Component", name=comp.name, type="application/x-fmu-sharedlibrary",
            source=source)
    connectors = _connectors(comp, ends)
    if connectors:
        cs = _e(el, "ssd:Connectors")
        for c in connectors:
            cel = _e(cs, "ssd:Connector", name=c.name, kind=c.kind)
            if c.type == "Enumeration":
                declared = _enumeration(comp, c, enumerations)
                if declared is not None:   # else untyped: SSP needs the type's name
                    _e(cel, "ssc:Enumeration", name=declared)
            elif c.type is not None:
                _e(cel, f"ssc:{c.type}", unit=c.unit if c.type == "Real" else None)
    _parameters(el, comp, system, common)
    if comp.rate != 1 or comp.isolate:
        anns = _e(el, "ssd:Annotations")
        ours = _e(anns, "ssc:Annotation", type=PC_TYPE)
        mine = etree.SubElement(ours, f"{{{PC_NS}}}Component")
        if comp.rate != 1:
            mine.set("rate", str(comp.rate))
        if comp.isolate:
            mine.set("isolate", "true")
    if base is not None:
        anns = el.find("ssd:Annotations", NS)
        anns = _e(el, "ssd:Annotations") if anns is None else anns
        osp = _e(anns, "ssc:Annotation", type=OSP_TYPE)
        etree.SubElement(osp, f"{{{OSP_NS}}}StepSizeHint").set(
            "value", repr(system.step * float(comp.rate)))


def _enumeration(comp: Component, c: Connector, enumerations: dict) -> str | None:
    """The name of an Enumeration connector's type, its items put into
    ``enumerations`` (the SSD's ``ssd:Enumerations``): the connector's own if the
    system defines it, else the FMU variable's declared type; None if neither is known
    (an FMU that cannot be read, a type with no items)."""
    if c.declared is not None and c.declared in enumerations:
        return c.declared
    from . import modeldesc
    from .errors import CosimError

    try:
        var = modeldesc.read(comp.path if comp.path is not None else comp.source) \
            .variables.get(c.name)
    except (CosimError, OSError):
        return None
    if var is None or var.declared is None or not var.items:
        return None
    name = var.declared
    if enumerations.get(name, var.items) != var.items:  # another type of the same name
        name = f"{comp.name}.{name}"
    enumerations[name] = dict(var.items)
    return name


def _connection_ends(system: System) -> dict[str, list[tuple[str, str]]]:
    """component -> ``(connector, kind)`` of every connection end at it, in order."""
    ends: dict[str, list] = {}
    for conn in system.connections:
        for (el, name), kind in ((conn.start, "output"), (conn.end, "input")):
            ends.setdefault(el, []).append((name, kind))
    return ends


def _connectors(comp: Component, ends) -> list[Connector]:
    """Declared connectors plus one for every connection end (SSP requires them)."""
    result = dict(comp.connectors)
    for name, kind in ends:
        if name not in result:
            result[name] = Connector(name, kind)
    return list(result.values())


def parameter_sets(comp: Component, system: System, common: str | None = None) -> list:
    """The inline ``ssv:ParameterSet``s to write for ``comp``: ``[(name, {variable:
    value})]``, its bound values grouped by the set each came from (values set in code
    or overridden are in a set named after the system), in the order first bound.

    ``common`` (:func:`common_parameter_set`, for other tools): one more set of that
    name last, with all of the component's values; the sets of no name go into it.
    """
    sets: dict[str, dict] = {}
    for name, value in comp.parameters.items():
        source = comp.parameter_sources.get(name)
        set_name = source.set_name if source is not None and source.set_name else None
        if common is not None and set_name is None:
            continue
        sets.setdefault(set_name or system.name, {})[name] = value
    if common is not None and comp.parameters:
        sets.pop(common, None)
        sets[common] = dict(comp.parameters)
    return list(sets.items())


def common_parameter_set(system: System) -> str | None:
    """The one ``ssv:ParameterSet`` name under which every bound value of the system is
    found, for a tool that applies only the set named on its command line (ecos's
    ``--parameterSet``): the sets' own name if they all have one, else the system's
    name (:func:`parameter_sets` then adds a set of that name to every component).
    None if nothing is bound."""
    names = {(s.set_name if (s := comp.parameter_sources.get(n)) and s.set_name else system.name)
             for comp in system.components.values() for n in comp.parameters}
    if not names:
        return None
    return names.pop() if len(names) == 1 else system.name


def _parameters(el, comp: Component, system: System, common: str | None) -> None:
    sets = parameter_sets(comp, system, common)
    if not sets:
        return
    bindings = _e(el, "ssd:ParameterBindings")
    for set_name, values in sets:
        pset = _e(_e(_e(bindings, "ssd:ParameterBinding"), "ssd:ParameterValues"),
                  "ssv:ParameterSet", version="1.0", name=set_name)
        params = _e(pset, "ssv:Parameters")
        for name, value in values.items():
            _parameter(_e(params, "ssv:Parameter", name=name), comp, name, value)


def _parameter(p, comp: Component, name: str, value) -> None:
    if isinstance(value, EnumerationItem):
        _e(p, "ssv:Enumeration", value=str(value))
    elif isinstance(value, bool):
        _e(p, "ssv:Boolean", value="true" if value else "false")
    elif isinstance(value, int):
        _e(p, "ssv:Integer", value=value)
    elif isinstance(value, float):
        _e(p, "ssv:Real", value=repr(value), unit=comp.parameter_units.get(name))
    elif isinstance(value, str):
        _e(p, "ssv:String", value=value)
    else:
        raise SystemDescriptionError(
            f"parameter {comp.name}.{name}: cannot write a {type(value).__name__} value")


def _connection(parent, conn) -> None:
    el = _e(parent, "ssd:Connection", startElement=conn.start[0] or None,
            startConnector=conn.start[1], endElement=conn.end[0] or None,
            endConnector=conn.end[1],
            suppressUnitConversion="true" if conn.suppress_unit_conversion else None)
    if conn.transformation is not None:
        _e(el, "ssc:LinearTransformation", factor=repr(float(conn.transformation.factor)),
           offset=repr(float(conn.transformation.offset)))
