"""Read SSP 1.0 system descriptions (.ssd, .ssp archives, .ssv parameter sets).

Every file is validated against the normative SSP 1.0 XSDs shipped with fmpy before it
is interpreted, so a malformed file is refused with one line naming the file and the
line the schema objects to. Writing is in :mod:`cosim.sspwrite`; :func:`write` is
re-exported here so that ``cosim.ssp.read``/``cosim.ssp.write`` are the API.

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
        </ssc:Annotation>
      </ssd:Annotations>
    </ssd:Component>

Without these, the Open Simulation Platform's annotation (type
``com.opensimulationplatform``: ``osp:FixedStepAlgorithm baseStepSize`` in the default
experiment, ``osp:StepSizeHint value`` on a component) is read instead, so systems
written for libcosim keep their steps.
"""
from __future__ import annotations

import atexit
import hashlib
import math
import os
import shutil
import tempfile
import zipfile
from fractions import Fraction
from functools import lru_cache
from pathlib import Path

from lxml import etree

from .errors import SystemDescriptionError
from .fastloop import cache_dir, owned_privately
from .system import Component, Connection, Connector, LinearTransformation, System, Unit

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
PC_NS = "http://pneusim.org/SSP1/cosim"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
PC_TYPE = "org.pneusim.cosim"
OSP_TYPE = "com.opensimulationplatform"
NS = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "pc": PC_NS, "osp": OSP_NS}
FMU_TYPE = "application/x-fmu-sharedlibrary"
SSD_IN_SSP = "SystemStructure.ssd"
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_SCHEMA_DIR = Path(__import__("fmpy").__file__).parent / "ssp" / "schema"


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
        _apply_system_parameters(system, read_ssv(ssv), str(ssv))
    return system


def _read_archive(archive: Path) -> System:
    """The system of an .ssp; messages name the archive and the file inside it
    (``q.ssp/SystemStructure.ssd:12``), not the cache directory it is extracted to."""
    target = _extract(archive)
    try:
        path = target / SSD_IN_SSP
        system = _system(_parse(path, "SystemStructureDescription.xsd"), path.resolve())
    except SystemDescriptionError as exc:
        text = str(exc)
        for extracted in {str(target.resolve()), str(target)}:
            text = text.replace(extracted, str(archive))
        raise SystemDescriptionError(text) from None
    system.archive = archive.resolve()
    return system


def write(system: System, path: str | Path) -> Path:
    """Write ``system`` as .ssd or, by suffix, as an .ssp archive with its FMUs inside."""
    from .sspwrite import write as _write

    return _write(system, path)


def read_ssv(path: str | Path) -> dict[str, tuple[object, str | None]]:
    """Parameters of an .ssv file: ``{name: (typed value, unit or None)}``."""
    path = Path(path)
    if not path.is_file():
        raise SystemDescriptionError(f"{path}: parameter set not found")
    return _parameter_set(_parse(path, "SystemStructureParameterValues.xsd"), path)


# -- XML and validation -------------------------------------------------------------

@lru_cache(maxsize=None)
def _schema(name: str) -> etree.XMLSchema:
    return etree.XMLSchema(etree.parse(str(_SCHEMA_DIR / name)))


def _parse(path: Path, schema: str) -> etree._Element:
    try:
        tree = etree.parse(str(path))
    except etree.XMLSyntaxError as exc:
        line = exc.lineno or (exc.position[0] if exc.position else 0)
        raise SystemDescriptionError(f"{path}:{line}: not well-formed XML: {exc.msg}") from None
    validate(tree.getroot(), schema, path)
    return tree.getroot()


def validate(root: etree._Element, schema: str, path: Path | str) -> None:
    """Validate ``root`` against the SSP 1.0 XSD ``schema``; one-line error on failure."""
    xsd = _schema(schema)
    if not xsd.validate(root):
        err = xsd.error_log.filter_from_errors()[0]
        raise SystemDescriptionError(f"{path}:{err.line}: {_short(err.message)} ({schema})")


def _short(message: str) -> str:
    for prefix, uri in NS.items():
        message = message.replace("{%s}" % uri, prefix + ":")
    return " ".join(message.split())


def _extract(archive: Path) -> Path:
    """Extract an .ssp once into a cache directory named by its content hash.

    The cache (``cosim.fastloop.cache_dir()``) is used only where it is this user's
    alone: an extraction others could have written holds FMU binaries anyone may have
    put there. Otherwise the archive is extracted into a new temporary directory.
    """
    digest = hashlib.sha256(archive.read_bytes()).hexdigest()[:16]
    cache = cache_dir()
    target = cache / "ssp" / f"{archive.stem}-{digest}"
    try:
        _mkdir(cache)
        private = owned_privately(cache) and owned_privately(_mkdir(cache / "ssp"))
    except OSError:
        private = False
    if not private:
        # a cache others can write to may hold FMUs anyone put there: extract afresh,
        # into a directory of this process, removed when it exits
        cache = Path(tempfile.mkdtemp(prefix="cosim-ssp-"))
        atexit.register(shutil.rmtree, cache, True)
        target = cache / "ssp" / f"{archive.stem}-{digest}"
    elif (target / SSD_IN_SSP).is_file() and owned_privately(target):
        return target
    try:
        with zipfile.ZipFile(archive) as zf:
            if SSD_IN_SSP not in zf.namelist():
                raise SystemDescriptionError(f"{archive}: SSP archive has no {SSD_IN_SSP}")
            tmp = Path(tempfile.mkdtemp(prefix=".extract-", dir=_mkdir(cache / "ssp")))
            zf.extractall(tmp)
    except zipfile.BadZipFile:
        raise SystemDescriptionError(f"{archive}: not an SSP archive (not a zip file)") from None
    try:
        tmp.rename(target)
    except OSError:
        if not ((target / SSD_IN_SSP).is_file() and owned_privately(target)):
            return tmp           # the cached copy cannot be trusted: use this one
        shutil.rmtree(tmp, ignore_errors=True)  # another process won the race: its copy
    return target


def _mkdir(path: Path) -> Path:
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    return path


# -- SSD -> System ------------------------------------------------------------------

def _system(root: etree._Element, path: Path) -> System:
    sys_el = root.find("ssd:System", NS)
    system = System(root.get("name"), source_file=path,
                    description=root.get("description") or sys_el.get("description"))
    for unit_el in root.findall("ssd:Units/ssc:Unit", NS):
        unit = _unit(unit_el)
        system.units[unit.name] = unit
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
    for params, where in _bindings(sys_el, path):
        _apply_system_parameters(system, params, where)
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
    return Unit(el.get("name"), tuple(_number(base, k, 0, int) for k in _BASE),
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
    for c in el.findall("ssd:Connectors/ssd:Connector", NS):
        comp.connectors[c.get("name")] = _connector(c)
    for params, src in _bindings(el, path):
        _apply(comp, params, src)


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


def _connector(el: etree._Element) -> Connector:
    type_, unit = None, None
    for t in TYPES:
        t_el = el.find(f"ssc:{t}", NS)
        if t_el is not None:
            type_, unit = t, t_el.get("unit")
    return Connector(el.get("name"), el.get("kind"), type_, unit)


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

def _bindings(el: etree._Element, path: Path):
    """Yield ``(parameters, where)`` for each ParameterBinding of ``el``, in order."""
    for b in el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        where = f"{path}:{b.sourceline}"
        if b.get("type", "application/x-ssp-parameter-set") != "application/x-ssp-parameter-set":
            raise SystemDescriptionError(f"{where}: parameter binding type {b.get('type')!r} is not supported")
        if b.get("sourceBase", "SSD") != "SSD":
            raise SystemDescriptionError(f"{where}: sourceBase='component' is not supported")
        if b.get("source"):
            ssv = (path.parent / b.get("source")).resolve()
            params = read_ssv(ssv)
        else:
            pset = b.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if pset is None:
                continue
            validate(pset, "SystemStructureParameterValues.xsd", where)
            params = _parameter_set(pset, path)
        prefix = b.get("prefix", "")
        yield {prefix + k: v for k, v in params.items()}, str(b.get("source") or where)


def _parameter_set(root: etree._Element, path: Path) -> dict[str, tuple[object, str | None]]:
    params = {}
    for p in root.findall("ssv:Parameters/ssv:Parameter", NS):
        for t in TYPES:
            v = p.find(f"ssv:{t}", NS)
            if v is not None:
                break
        if t in ("Enumeration", "Binary"):
            raise SystemDescriptionError(
                f"{path}:{p.sourceline}: parameter {p.get('name')!r}: {t} values are not supported")
        params[p.get("name")] = (_typed(t, v), v.get("unit"))
    return params


def _typed(type_: str, el: etree._Element):
    """The ``value`` of an ``ssv:<type_>`` element as that type."""
    if type_ in ("Real", "Integer"):
        return _number(el, "value", kind=float if type_ == "Real" else int)
    if type_ == "Boolean":
        return el.get("value").strip() in ("true", "1")
    return el.get("value")


def _apply(comp: Component, params: dict, where: str) -> None:
    for name, (value, unit) in params.items():
        comp.parameters[name] = value
        if unit:
            comp.parameter_units[name] = unit
        else:
            comp.parameter_units.pop(name, None)


def _apply_system_parameters(system: System, params: dict, where: str) -> None:
    """Apply system-level names ``component.variable`` (component names have no dot)."""
    for name, value in params.items():
        comp_name, dot, var = name.partition(".")
        if not dot or comp_name not in system.components:
            raise SystemDescriptionError(
                f"{where}: parameter {name!r} names no component of system {system.name!r}; "
                "use COMPONENT.VARIABLE or bind it on the component")
        _apply(system.components[comp_name], {var: value}, where)
