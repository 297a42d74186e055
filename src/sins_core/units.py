"""Physical constants and unit names, each defined once (stdlib only: every FMU imports this).

Constants: :data:`G0_MPS2` (standard gravity, the unit ``g``, and the paper's g0),
:data:`RAD_PER_DEG`, :data:`DEG_PER_RAD`, :data:`RAD_PER_ARCSEC`.

Unit names (:func:`parse_unit_name`): products of the SI base units (:data:`BASE`: ``kg m s A K
mol cd rad``) and the named units of :data:`ATOMS`, joined by ``.``/``*``/``·``, ``/`` (left to
right: ``m/s/s`` is ``m s^-2``), integer powers (``s2``, ``s^-1``) and ``sqrt(...)``:
``deg/h``, ``deg/sqrt(h)``, ``m/s^2``, ``mg``, ``ppm``, ``arcsec``. ``g`` / ``mg`` / ``ug`` are
standard gravity and its milli / micro (as IMU datasheets write them), not grams. The one parser
of the project: the FMUs' unit definitions (``fmu_adapter.units``), the SSV values
(``sins_fmu.ssp.units``), the record columns (``sins_core.record_formats``) and the datasheet
units of the Allan report (``sins_fmu.noise.readoff``) all go through it.
"""
from __future__ import annotations

import math
import re
from fractions import Fraction

G0_MPS2 = 9.80665                      # [m/s^2] standard gravity (CGPM 1901), the unit g
RAD_PER_DEG = math.pi / 180.0
DEG_PER_RAD = 180.0 / math.pi
RAD_PER_ARCSEC = math.pi / 648000.0    # = RAD_PER_DEG / 3600, bit for bit

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: named units beyond the SI base units: name -> (SI factor, {base unit: exponent})
ATOMS = {
    "deg": (RAD_PER_DEG, {"rad": 1}),
    "arcmin": (math.pi / 10800.0, {"rad": 1}),
    "arcsec": (RAD_PER_ARCSEC, {"rad": 1}),
    "h": (3600.0, {"s": 1}),
    "min": (60.0, {"s": 1}),
    "Hz": (1.0, {"s": -1}),
    "ppm": (1e-6, {}),
    "g": (G0_MPS2, {"m": 1, "s": -2}),
    "mg": (G0_MPS2 * 1e-3, {"m": 1, "s": -2}),
    "ug": (G0_MPS2 * 1e-6, {"m": 1, "s": -2}),
    "km": (1e3, {"m": 1}),
    "mm": (1e-3, {"m": 1}),
    "kn": (1852.0 / 3600.0, {"m": 1, "s": -1}),   # knot: a nautical mile an hour
    "mrad": (1e-3, {"rad": 1}),
}
#: the longest unit name parsed (a unit is a short text; a longer one is refused unread)
MAX_UNIT_CHARS = 100

_FACTOR = re.compile(r"([A-Za-z]+)(?:\^?([+-]?[0-9]+))?\Z")


def _parse_product(text: str, what: str):
    factor, exps = 1.0, {}
    for part in re.split(r"[.*·]", text):
        part = part.strip()
        if part in ("", "1"):
            continue
        m = re.fullmatch(r"sqrt\((.*)\)", part)
        if m:
            f, e = parse_unit_name(m.group(1))
            factor *= math.sqrt(f)
            for k, v in e.items():
                exps[k] = exps.get(k, 0) + Fraction(v) / 2
            continue
        m = _FACTOR.match(part)
        if not m:
            raise ValueError(f"cannot interpret unit {what!r} (factor {part!r})")
        name, power = m.group(1), int(m.group(2) or 1)
        if name in BASE:
            f, e = 1.0, {name: 1}
        elif name in ATOMS:
            f, e = ATOMS[name]
        else:
            raise ValueError(f"unknown unit {name!r} in {what!r}")
        factor *= f ** power
        for k, v in e.items():
            exps[k] = exps.get(k, 0) + Fraction(v) * power
    return factor, exps


def parse_unit_name(text: str):
    """``(SI factor, {base: exponent})`` of a unit name (module docstring; exponents are
    Fractions, in the order the base units first appear, zeros kept); ValueError otherwise."""
    if len(text) > MAX_UNIT_CHARS:
        raise ValueError(f"unit {text[:20]!r}... is longer than {MAX_UNIT_CHARS} characters")
    depth, parts, cur = 0, [], ""
    for ch in text.strip():  # split at the '/' outside parentheses
        depth += (ch == "(") - (ch == ")")
        if ch == "/" and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    factor, exps = 1.0, {}
    for i, part in enumerate(parts):
        f, e = _parse_product(part, text)
        factor = factor * f if i == 0 else factor / f
        for k, v in e.items():
            exps[k] = exps.get(k, 0) + (v if i == 0 else -v)
    return factor, exps


def dimension(exps) -> tuple:
    """The base-unit exponents of :func:`parse_unit_name` as a comparable key (zeros left out)."""
    return tuple(sorted((k, Fraction(v)) for k, v in dict(exps).items() if v))


def si_factor(unit: str, si_unit: str) -> float:
    """The factor from ``unit`` to ``si_unit`` (value_SI = factor * value): both parsed, of the
    same quantity; ValueError naming both otherwise (``"deg/h", "rad/s"`` -> pi / 648000)."""
    try:
        f, e = parse_unit_name(unit)
    except (ValueError, ZeroDivisionError, OverflowError) as err:
        raise ValueError(f"unit {unit!r} is not a unit name ({err})") from None
    f_si, e_si = parse_unit_name(si_unit)
    if dimension(e) != dimension(e_si):
        raise ValueError(f"unit {unit!r} is not a unit of the same quantity as {si_unit!r}")
    return f / f_si
