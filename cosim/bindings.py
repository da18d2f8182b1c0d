"""What a parameter binding or override may set, and with what value (FMI 2.0 §3.2.3,
SSP 1.0 ``ssd:ParameterBinding``): the refusals, the SSV types each FMU type takes,
and the values in the FMU variable's type and unit, for :func:`cosim.resolve.resolve`."""
from __future__ import annotations

import dataclasses
import difflib
import math
import numbers

import numpy as np

from . import modeldesc, units
from .errors import CosimError, SystemDescriptionError
from .system import Component, EnumerationItem, System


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


def check_parameters(comp: Component, md, system: System, report) -> None:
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
    _check_allowed(comp.name, var, value, md)
    return value


def _check_allowed(component: str, var, value, md) -> None:
    """Refuse a String value the FMU does not take, where it lists those it does (an
    ``Allowed`` annotation, :mod:`cosim.modeldesc`), with them and the closest."""
    allowed = md.allowed.get(var.name)
    if allowed is None or not isinstance(value, str) or allowed.admits(value):
        return
    close = difflib.get_close_matches(value, list(allowed.values), n=3, cutoff=0.6)
    hint = f"; closest: {', '.join(map(repr, close))}" if close else ""
    raise SystemDescriptionError(
        f"{component}.{var.name} = {value!r} is not one of the values FMU {md.path.name} "
        f"takes: {', '.join(allowed.values)}{hint}")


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


