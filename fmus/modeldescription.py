"""Build time: write an FMI 2.0 modelDescription.xml from a unit's declarations.

PythonFMU's own writer gives no units, ranges or InitialUnknowns and a random GUID and
timestamp per build; this writer is deterministic (same declarations, same bytes) and
states only what is true of our slaves: every output's same-instant dependencies, the
initial unknowns with what they depend on, and the capability flags of
:class:`fmus.base.UnitSlave`. Where a unit's model holds (its largest communication
step, the ranges of its variables) and which variables are a run's results go into
FMI 2.0 vendor annotations of the tool ``pneusim`` (docs/interfaces.md), which any
tool may read and every other tool ignores.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

from models.units import free_air_l_per_min

# SI base-unit exponents of every unit our variables use (FMI 2.0 §2.2.2).
UNIT_DEFINITIONS = {
    "1": {},
    "s": {"s": 1},
    "s-1": {"s": -1},
    "Hz": {"s": -1},
    "s2": {"s": 2},
    "N-2": {"kg": -2, "m": -2, "s": 4},
    "s-2": {"s": -2},
    "s-4": {"s": -4},
    "m": {"m": 1},
    "m2": {"m": 2},
    "m3": {"m": 3},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "kg/s": {"kg": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N/rad": {"kg": 1, "m": 1, "s": -2, "rad": -1},
    "N.s/rad": {"kg": 1, "m": 1, "s": -1, "rad": -1},
    "N/m2": {"kg": 1, "m": -1, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "Pa/V": {"kg": 1, "m": -3, "s": 1, "A": 1},
    "Pa/s": {"kg": 1, "m": -1, "s": -3},
    "K": {"K": 1},
    "J/(kg.K)": {"m": 2, "s": -2, "K": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "rad.s2/m": {"rad": 1, "s": 2, "m": -1},
    "s2/(kg2.m2)": {"kg": -2, "m": -2, "s": 2},
    "km/h": {"m": 1, "s": -1, "factor": 1 / 3.6},
    "m/cycle": {"m": 1},
    "cycle/m": {"m": -1},
}
_BASE_ORDER = ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor")

#: FMI 2.0 DisplayUnits (``value_display = factor * value``) of a unit: how a tool may
#: show its values. An air mass flow also as the volume flow of free air (1.013 bar,
#: 20 °C) in which compressors are rated (:func:`models.units.free_air_l_per_min`).
DISPLAY_UNITS = {
    "kg/s": (("g/s", 1000.0), ("L/min", free_air_l_per_min(1.0))),
}

#: CoSimulation capability flags, true of every UnitSlave (see fmus/base.py).
COSIMULATION_FLAGS = {
    # PythonFMU needs a Python interpreter with numpy and scipy on the host.
    "needsExecutionTool": "true",
    "canHandleVariableCommunicationStepSize": "true",
    "canInterpolateInputs": "false",
    "maxOutputDerivativeOrder": "0",
    "canRunAsynchronuously": "false",
    "canBeInstantiatedOnlyOncePerProcess": "false",
    "canNotUseMemoryManagementFunctions": "true",
    "canGetAndSetFMUstate": "true",
    "canSerializeFMUstate": "true",   # pickle of the whole instance
    "providesDirectionalDerivative": "false",
}

#: Name of the Tool of our vendor annotations (docs/interfaces.md).
TOOL = "pneusim"

_LOG_CATEGORIES = (
    ("logStatusWarning", "Log messages with fmi2Warning status."),
    ("logStatusDiscard", "Log messages with fmi2Discard status."),
    ("logStatusError", "Log messages with fmi2Error status."),
    ("logStatusFatal", "Log messages with fmi2Fatal status."),
    ("logAll", "Log all messages."),
)


def _fmt(value, type_):
    """FMI literal of a start/min/max value (shortest exact repr for Reals)."""
    if type_ == "Boolean":
        return "true" if value else "false"
    if type_ == "Real":
        return repr(float(value))
    return str(int(value)) if type_ == "Integer" else str(value)


def _annotations(parent, v, cls):
    """The ``pneusim`` annotations of variable ``v``: its check range, if a result (and
    the words for its special values), the values a String parameter may take."""
    check, summary = cls.CHECKS.get(v.name), v.name in cls.SUMMARY
    allowed = cls.ALLOWED.get(v.name)
    if check is None and not summary and allowed is None:
        return
    tool = ET.SubElement(ET.SubElement(parent, "Annotations"), "Tool", {"name": TOOL})
    if check is not None:
        lo, hi, why = check
        attrib = {k: repr(float(x)) for k, x in (("min", lo), ("max", hi)) if x is not None}
        ET.SubElement(tool, "Check", {**attrib, "reason": why})
    if summary:
        node = ET.SubElement(tool, "Summary")
        for value, text in cls.LABELS.get(v.name, {}).items():
            ET.SubElement(node, "Label", {"value": repr(float(value)), "text": text})
    if allowed is not None:
        values, ignore_case = allowed
        node = ET.SubElement(tool, "Allowed", {"ignoreCase": "true"} if ignore_case else {})
        for value in values:
            ET.SubElement(node, "Item", {"value": value})


def _vendor_annotations(parent, cls):
    """The model's ``pneusim`` annotation: its largest communication step."""
    max_step = cls.MAX_STEP() if callable(cls.MAX_STEP) else cls.MAX_STEP
    if max_step is None:
        return
    value, why = max_step
    tool = ET.SubElement(ET.SubElement(parent, "VendorAnnotations"), "Tool", {"name": TOOL})
    ET.SubElement(tool, "MaxStep", {"value": repr(float(value)), "reason": why})


def _scalar_variable(parent, v, vr, cls):
    attrib = {"name": v.name, "valueReference": str(vr), "description": v.description,
              "causality": v.causality, "variability": v.variability}
    if v.initial is not None:
        attrib["initial"] = v.initial
    sv = ET.SubElement(parent, "ScalarVariable", attrib)
    typed = {}
    if v.unit is not None:
        typed["unit"] = v.unit
    for key in ("min", "max"):
        if getattr(v, key) is not None:
            typed[key] = _fmt(getattr(v, key), v.type)
    if v.start is not None and v.initial != "calculated":
        typed["start"] = _fmt(v.start, v.type)
    ET.SubElement(sv, v.type, typed)
    _annotations(sv, v, cls)


def _unit_definitions(parent, variables):
    used = sorted({v.unit for v in variables if v.unit is not None})
    unknown = [u for u in used if u not in UNIT_DEFINITIONS]
    if unknown:
        raise KeyError(f"fmus.modeldescription: no definition for unit(s) {unknown}")
    if not used:
        return
    defs = ET.SubElement(parent, "UnitDefinitions")
    for name in used:
        exps = UNIT_DEFINITIONS[name]
        unit = ET.SubElement(defs, "Unit", {"name": name})
        ET.SubElement(unit, "BaseUnit", {k: (repr(exps[k]) if k == "factor" else str(exps[k]))
                                         for k in _BASE_ORDER if k in exps})
        for display, factor in DISPLAY_UNITS.get(name, ()):
            ET.SubElement(unit, "DisplayUnit", {"name": display, "factor": repr(float(factor))})


def _model_structure(parent, variables):
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    inputs = [v.name for v in variables if v.causality == "input"]
    knowns = [v.name for v in variables if v.causality == "parameter"]
    structure = ET.SubElement(parent, "ModelStructure")
    outputs = [v for v in variables if v.causality == "output"]
    if outputs:
        node = ET.SubElement(structure, "Outputs")
        for v in outputs:
            bad = [d for d in v.depends if d not in inputs]
            if bad:
                raise KeyError(f"output {v.name} depends on non-inputs {bad}")
            deps = sorted(index[d] for d in v.depends)
            ET.SubElement(node, "Unknown", {"index": str(index[v.name]),
                                            "dependencies": " ".join(map(str, deps))})
    initial = [v for v in variables
               if v.causality == "calculatedParameter"
               or (v.causality == "output" and v.initial == "calculated")]
    if initial:
        node = ET.SubElement(structure, "InitialUnknowns")
        for v in initial:
            # At initialization a calculated value may use every parameter, plus the
            # inputs it feeds through.
            deps = sorted(index[d] for d in set(knowns) | set(v.depends))
            ET.SubElement(node, "Unknown", {"index": str(index[v.name]),
                                            "dependencies": " ".join(map(str, deps))})


def model_description(cls, model_identifier, guid, generation_tool="pneusim fmus.build"):
    """Return the modelDescription.xml of a unit class as UTF-8 bytes.

    Parameters
    ----------
    cls : type
        A :class:`fmus.base.UnitSlave` subclass (``VARIABLES``, ``DESCRIPTION``,
        ``DEFAULT_EXPERIMENT``).
    model_identifier : str
        FMI model identifier (the binary's file name).
    guid : str
        The FMU's GUID (deterministic, from the build).
    """
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": cls.__name__, "guid": guid,
        "description": cls.DESCRIPTION, "generationTool": generation_tool,
        "variableNamingConvention": "structured",
        "numberOfEventIndicators": "0"})
    ET.SubElement(root, "CoSimulation",
                  {"modelIdentifier": model_identifier, **COSIMULATION_FLAGS})
    _unit_definitions(root, cls.VARIABLES)
    cats = ET.SubElement(root, "LogCategories")
    for name, text in _LOG_CATEGORIES:
        ET.SubElement(cats, "Category", {"name": name, "description": text})
    start, stop, step = cls.DEFAULT_EXPERIMENT
    ET.SubElement(root, "DefaultExperiment", {"startTime": repr(float(start)),
                                              "stopTime": repr(float(stop)),
                                              "stepSize": repr(float(step))})
    _vendor_annotations(root, cls)
    names = {v.name for v in cls.VARIABLES}
    unknown = sorted((set(cls.CHECKS) | set(cls.SUMMARY) | set(cls.ALLOWED)
                      | set(cls.LABELS)) - names)
    if unknown:
        raise KeyError(f"{cls.__name__}: CHECKS/SUMMARY/ALLOWED/LABELS name no variable: "
                       f"{unknown}")
    if set(cls.LABELS) - set(cls.SUMMARY):
        raise KeyError(f"{cls.__name__}: LABELS of variables not in SUMMARY: "
                       f"{sorted(set(cls.LABELS) - set(cls.SUMMARY))}")
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(cls.VARIABLES):
        _scalar_variable(mv, v, vr, cls)
    _model_structure(root, cls.VARIABLES)
    ET.indent(root, space="  ")
    text = ET.tostring(root, encoding="unicode")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + text + "\n").encode("utf-8")
