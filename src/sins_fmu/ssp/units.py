"""Units of SSV values (SSP 1.0 section 5): a value written in one unit, converted to its variable's.

A Real value with a ``unit`` attribute other than its variable's unit is converted to the
variable's unit, by the first of:

1. a ``DisplayUnit`` of the variable's unit in the FMU's ``UnitDefinitions`` with that name
   (FMI 2.0: display = factor * value + offset), e.g. the Imu's ``deg/h`` of ``rad/s``;
2. both units as SI base-unit exponents with a factor and an offset (SI = factor * value +
   offset), each from, in this order: the SSV's ``ssv:Units`` (``ssc:Unit`` / ``ssc:BaseUnit``),
   for an SSV bound in an SSD (or inline in it) the SSD's ``ssd:Units`` (``with_ssd_units``),
   the FMU's ``UnitDefinitions`` (``BaseUnit``), or the unit's name parsed by the project's one
   unit parser, ``sins_core.units.parse_unit_name`` (the named units of its ``ATOMS`` and the SI
   base units ``kg m s A K mol cd rad``, joined by ``.``/``*``, ``/``, integer powers (``s2``,
   ``s^-1``) and ``sqrt(...)``: ``deg/h``, ``deg/sqrt(h)``, ``ppm``, ``mg/sqrt(Hz)``).

The two must have the same base-unit exponents; anything else (an unknown unit, a unit of
another quantity) is refused with a ValueError naming the unit and the expected one. A value
without a unit is in its variable's unit. ``g`` / ``mg`` / ``ug`` are standard gravity and its milli /
micro, as IMU datasheets write them; an SSV that means grams declares its own ssc:Unit.
"""

from __future__ import annotations

from typing import Iterable, Mapping, NamedTuple

from sins_core.units import ATOMS, BASE, dimension, parse_unit_name

from .sspxml import NS

__all__ = ["ATOMS", "BASE", "UnitDef", "convert", "parse_unit_name", "ssv_unit_defs", "unit_def", "with_ssd_units"]


class UnitDef(NamedTuple):
    """SI = factor * value + offset; ``exps``: base unit -> exponent (zeros left out)."""

    exps: tuple
    factor: float = 1.0
    offset: float = 0.0


def ssv_unit_defs(root) -> dict:
    """``{name: UnitDef}`` of the ``ssc:Unit`` elements in an SSV/SSD root's Units."""
    out = {}
    for u in root.iterfind(".//ssc:Unit", NS):
        b = u.find("ssc:BaseUnit", NS)
        name = u.get("name")
        if name is None or b is None:
            continue
        try:
            exps = {k: int(b.get(k, "0")) for k in BASE}
            out[name] = UnitDef(dimension(exps), float(b.get("factor", "1")), float(b.get("offset", "0")))
        except ValueError:
            continue  # a malformed definition: the unit counts as undefined
    return out


def with_ssd_units(ssv_units: Mapping, ssd_units: Mapping) -> dict:
    """The units an SSV bound in an SSD may use: the SSD's ``ssd:Units``, overridden by the
    SSV's own ``ssv:Units`` of the same name (the nearer definition wins)."""
    return {**ssd_units, **ssv_units}


def _fmu_def(name: str, fmu_units: Iterable):
    for u in fmu_units or ():
        if u.name == name and getattr(u, "baseUnit", None) is not None:
            b = u.baseUnit
            exps = {k: int(getattr(b, k, 0) or 0) for k in BASE}
            return UnitDef(dimension(exps), float(b.factor), float(b.offset))
    return None


def unit_def(name: str, ssv_units: Mapping, fmu_units: Iterable):
    """The UnitDef of a unit name (module docstring, step 2), or None if it is not defined."""
    if name in ssv_units:
        return ssv_units[name]
    d = _fmu_def(name, fmu_units)
    if d is not None:
        return d
    try:
        factor, exps = parse_unit_name(name)
    except (ValueError, ZeroDivisionError, OverflowError):
        return None
    return UnitDef(dimension(exps), factor, 0.0)


def convert(value: float, unit: str, target: str, ssv_units: Mapping = {}, fmu_units: Iterable = ()) -> float:
    """``value`` in ``unit`` expressed in ``target`` (module docstring); ValueError if it cannot be."""
    if not unit or unit == target:
        return value
    for u in fmu_units or ():
        if u.name == target:
            for du in getattr(u, "displayUnits", None) or ():
                if du.name == unit:
                    return (value - float(du.offset)) / float(du.factor)
    src = unit_def(unit, ssv_units, fmu_units)
    if src is None:
        raise ValueError(f"unit {unit!r} is not defined (no ssc:Unit in the SSV or its SSD, not a unit of the FMU, "
                         f"not a known name); the variable's unit is {target or '1'!r}")
    dst = unit_def(target or "1", {}, fmu_units)
    if dst is None:
        raise ValueError(f"unit {unit!r} cannot be converted to the variable's unit {target!r}, "
                         "which has no definition")
    if src.exps != dst.exps:
        raise ValueError(f"unit {unit!r} is not a unit of the same quantity as the variable's unit {target!r}")
    return ((src.factor * value + src.offset) - dst.offset) / dst.factor
