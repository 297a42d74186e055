"""Units of the FMU variables: the SI base-unit exponents of a unit name (for ``UnitDefinitions``)
and the display units the FMUs declare (``DISPLAY_UNITS``: name -> (unit, factor)).

Unit names are parsed by the project's one parser, ``sins_core.units.parse_unit_name``; the
constants (degrees, standard gravity) are ``sins_core.units``'s.
"""

from __future__ import annotations

from typing import Optional

from sins_core.units import DEG_PER_RAD, G0_MPS2, parse_unit_name

#: named units whose BaseUnit exponents cannot be parsed from the name (None: no BaseUnit element)
UNITS: dict = {"1": {}, "Hz": {"s": -1}}

#: display unit -> (unit, factor) with value_in_display_unit = factor * value_in_unit
DISPLAY_UNITS: dict = {
    "deg": ("rad", DEG_PER_RAD),
    "deg/s": ("rad/s", DEG_PER_RAD),
    "deg/h": ("rad/s", DEG_PER_RAD * 3600.0),
    "deg/s2": ("rad/s2", DEG_PER_RAD),
    "km": ("m", 1e-3),
    "km/h": ("m/s", 3.6),
    "kn": ("m/s", 3600.0 / 1852.0),
    "min": ("s", 1.0 / 60.0),
    "h": ("s", 1.0 / 3600.0),
    "mg": ("m/s2", 1e3 / G0_MPS2),  # milli-g (standard gravity)
    "ppm": ("1", 1e6),
}


def unit_exponents(unit: str, extra: Optional[dict] = None) -> Optional[dict]:
    """SI base-unit exponents of a unit name: ``"m/s2"`` -> ``{"m": 1, "s": -2}``; ``"1"`` -> ``{}``.

    Names are products of the SI base units (``m``, ``s2``, ``rad``, ...) with ``/``; others,
    whose BaseUnit would need a factor (``deg``) or a non-integer exponent (``sqrt(s)``), must be
    listed in ``UNITS`` or ``extra`` (value None: define the unit without a BaseUnit)."""
    table = {**UNITS, **(extra or {})}
    if unit in table:
        return table[unit]
    try:
        factor, exps = parse_unit_name(unit)
    except (ValueError, ZeroDivisionError, OverflowError) as e:
        problem = str(e)
    else:
        problem = None
        if factor != 1.0:
            problem = f"it is {factor!r} times a product of SI base units"
        elif any(e.denominator != 1 for e in exps.values()):
            problem = "not all its exponents are integers, as a BaseUnit's must be"
    if problem is not None:
        raise ValueError(f"unit {unit!r}: cannot derive SI base units ({problem}); "
                         f"add it to the class attribute UNITS, e.g. UNITS = {{{unit!r}: None}}")
    return {b: int(e) for b, e in exps.items() if e}
