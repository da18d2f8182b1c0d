"""Unit definitions and the conversion between two units (SSP 1.0 and FMI 2.0).

Both standards define a unit by its exponents of the SI base units
(kg, m, s, A, K, mol, cd, rad) and an affine map to them,
``value_SI = factor * value + offset`` (SSP 1.0 ``ssc:BaseUnit``, FMI 2.0 §2.2.2
``BaseUnit``). Two units convert into each other exactly when their exponent vectors
are equal. This module is the one place where unit conversion is computed; the system
check (:mod:`cosim.resolve`) composes it with a connection's LinearTransformation.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

from .errors import IncompatibleConnectionError
from .system import Unit

#: SI base units in the order of ``Unit.exponents``.
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def lookup(name: str | None, *tables: Mapping[str, Unit]) -> Unit | None:
    """The definition of unit ``name`` from the first table that has it.

    The system check passes the SSD's ``ssd:Units`` first, then the FMU's
    ``UnitDefinitions``, so a system can define a unit its FMU leaves undefined.
    ``None`` means "no unit" (``name`` is None) or "known by name only".
    """
    if not name:
        return None
    for table in tables:
        if name in table:
            return table[name]
    return None


def conversion(start: str | None, start_unit: Unit | None,
               end: str | None, end_unit: Unit | None, where: str = "") -> tuple[float, float]:
    """Factor and offset converting a value in unit ``start`` to unit ``end``.

    Parameters
    ----------
    start, end : str or None
        Unit names; None (no unit declared) converts as the identity, as SSP 1.0
        performs no conversion without unit information on both sides.
    start_unit, end_unit : Unit or None
        Their definitions (:func:`lookup`); None if known by name only.
    where : str
        Prefix for the error message (the connection, e.g. ``"road.z_r -> tyre.z_r"``).

    Returns
    -------
    (factor, offset) : tuple of float
        ``value_end = factor * value_start + offset``.

    Raises
    ------
    IncompatibleConnectionError
        Different exponent vectors, or different names of which one is undefined.
    """
    if not start or not end or start == end:
        return 1.0, 0.0
    prefix = f"{where}: " if where else ""
    for name, unit in ((start, start_unit), (end, end_unit)):
        if unit is None:
            raise IncompatibleConnectionError(
                f"{prefix}unit {name!r} has no definition, so it is compatible only with "
                f"itself, not with {(end if name == start else start)!r}; define it in "
                f"ssd:Units or set suppressUnitConversion")
        if not (unit.factor != 0.0 and math.isfinite(unit.factor)):
            raise IncompatibleConnectionError(
                f"{prefix}unit {name!r} has BaseUnit factor {unit.factor!r}: a unit must "
                f"scale to SI by a finite, non-zero factor")
    if tuple(start_unit.exponents) != tuple(end_unit.exponents):
        raise IncompatibleConnectionError(
            f"{prefix}incompatible units {start!r} [{dimension(start_unit)}] and "
            f"{end!r} [{dimension(end_unit)}]")
    # value_SI = fs*v + os = fe*w + oe  =>  w = (fs/fe) v + (os - oe)/fe
    factor = start_unit.factor / end_unit.factor
    offset = (start_unit.offset - end_unit.offset) / end_unit.factor
    return factor, offset


def dimension(unit: Unit) -> str:
    """The unit's SI dimension in words, e.g. ``"kg m s-2"`` (``"1"`` if dimensionless)."""
    parts = [b if e == 1 else f"{b}{e}" for b, e in zip(BASE_UNITS, unit.exponents) if e]
    return " ".join(parts) or "1"


def describe(factor: float, offset: float, start: str | None, end: str | None) -> str:
    """Words for a conversion, for the check report: ``"mm -> m: x 0.001"``."""
    if factor == 1.0 and offset == 0.0:
        return ""
    text = f"{start} -> {end}: x {factor:.10g}"
    return text + (f" {offset:+.10g}" if offset else "")
