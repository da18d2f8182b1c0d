"""The texts of ``cosim info`` and ``cosim check``: an FMU's or a system's description,
and a :class:`~cosim.resolve.CheckReport` with the capabilities the algorithm needs."""
from __future__ import annotations

import math
from pathlib import Path

from . import modeldesc
from .resolve import CheckReport, shortened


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
        params = ", ".join(f"{k}={_value(v)}" for k, v in c.parameters.items())
        lines.append(f"  {c.name:<14} {c.source}  rate {c.rate}" + (f"  [{params}]" if params else ""))
    lines.append("connections:")
    for conn in system.connections:
        extra = []
        if conn.transformation is not None:
            lt = conn.transformation
            extra.append(f"x {number(lt.factor)} {'-' if lt.offset < 0 else '+'}"
                         f"{number(abs(lt.offset))}")
        if conn.suppress_unit_conversion:
            extra.append("no unit conversion")
        lines.append(f"  {conn}" + (f"  ({', '.join(extra)})" if extra else ""))
    return "\n".join(lines)


def _fmu_info(md) -> str:
    lines = [f"FMU {md.model_name} ({md.path.name}), FMI {md.fmi_version} co-simulation",
             f"  canHandleVariableCommunicationStepSize: {_yn(md.can_handle_variable_step)}",
             f"  canGetAndSetFMUstate: {_yn(md.can_get_and_set_state)}",
             f"  default step {_opt(md.default_step)} s, stop {_opt(md.default_stop)} s"]
    if md.max_step is not None:
        lines.append(f"  largest step {md.max_step.value:.3g} s: {md.max_step.reason}")
    lines.append(f"  {'variable':<24} {'causality':<20} {'type':<8} {'unit':<8} start")
    for v in sorted(md.variables.values(), key=lambda v: (v.causality, v.name)):
        lines.append(f"  {v.name:<24} {v.causality:<20} {v.type:<8} {v.unit or '-':<8} "
                     f"{'-' if v.start is None else _value(v.start, quote=False)}")
    if md.checks:
        lines.append("  where the model holds:")
        lines += [f"    {name} in {c}: outside, {c.reason}" for name, c in md.checks.items()]
    if md.summary:
        lines.append(f"  results of a run: {', '.join(md.summary)}")
    for name, allowed in md.allowed.items():
        lines.append(f"  {name} takes: {', '.join(allowed.values)}"
                     + (" (any case)" if allowed.ignore_case else ""))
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


def _capabilities(report: CheckReport) -> list[str]:
    """What the algorithm needs of each FMU, and what it does without it."""
    system = report.system
    short = shortened(system)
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


def number(x, digits: int = 15) -> str:
    """``x`` as a person reads it: ``digits`` significant digits (15, what a double
    holds, so ``25800.3`` and not ``25800.300000000003``), fixed notation from 1e-4 to
    1e9 (``20129``, ``0.0165``), else ``%g`` (``1e-07``); no trailing zeros. For text
    only: a file that must give the value back writes ``repr``."""
    if x is None:
        return "-"
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return str(x)
    x = float(x)
    if not math.isfinite(x) or x == 0 or not 1e-4 <= abs(x) < 1e9:
        return f"{x:.{digits}g}"
    decimals = max(0, digits - 1 - math.floor(math.log10(abs(x))))
    text = f"{x:.{decimals}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text


def _value(v, quote: bool = True) -> str:
    """A parameter's value as ``cosim info`` prints it: a number by :func:`number`."""
    if isinstance(v, float):
        return number(v)
    if isinstance(v, str) and not quote:
        return v
    return repr(v)


def _yn(flag: bool) -> str:
    return "yes" if flag else "no"


def _opt(x) -> str:
    return "-" if x is None else f"{x:g}"
