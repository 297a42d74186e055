"""SSV parameter sets (``ssv:ParameterSet``, SSP 1.0) and typed values.

``write_ssv(path, {"Component.param": value})`` writes Real (``repr`` precision, unit from the
model description when known), Integer, Boolean and String parameters; ``read_ssv(path)`` reads
them back as ``{name: Parameter(name, type, value, unit)}`` with Python-typed values.
"""

from __future__ import annotations

import math
import numbers
import re
from pathlib import Path
from typing import Iterable, Mapping, NamedTuple

from lxml import etree

from ..exceptions import SspError
from ..fileio import atomic_write_bytes
from .modeldesc import variable_type, variable_unit
from .sspxml import NS, parse_xml, qname, to_bytes, units_element, validate_tree
from .units import ssv_unit_defs

TYPES = ("Real", "Integer", "Boolean", "String")


class Parameter(NamedTuple):
    """One SSV parameter: ``type`` is Real/Integer/Boolean/String, ``value`` the Python value."""

    name: str
    type: str
    value: object
    unit: str | None = None


def ssv_type_of(value) -> str:
    """SSV type element name for a Python value (bool before int: bool is an int subclass)."""
    if isinstance(value, (bool,)) or type(value).__name__ == "bool_":
        return "Boolean"
    if isinstance(value, numbers.Integral):
        return "Integer"
    if isinstance(value, numbers.Real):
        return "Real"
    if isinstance(value, str):
        return "String"
    raise TypeError(f"unsupported parameter value {value!r} of type {type(value).__name__}")


def coerce_value(value, type_: str):
    """Convert a Python value to the Python value of SSV/FMI type ``type_`` or raise ValueError.

    Integers are accepted for Reals, and Reals with an integral value (``3.0``) for Integers;
    Real values must be finite.
    """
    have = ssv_type_of(value)
    if type_ == "Real":
        if have not in ("Real", "Integer"):
            raise ValueError(f"{value!r} is not a Real")
        x = float(value)
        if not math.isfinite(x):
            raise ValueError(f"Real value {value!r} is not finite")
        return x
    if type_ in ("Integer", "Enumeration"):
        if have == "Real" and math.isfinite(value) and float(value).is_integer():
            value = int(value)
        elif have != "Integer":
            raise ValueError(f"{value!r} is not an Integer")
        x = int(value)
        if not -(2**31) <= x < 2**31:
            raise ValueError(f"Integer value {value!r} is out of the 32-bit range")
        return x
    if type_ == "Boolean":
        if have != "Boolean":
            raise ValueError(f"{value!r} is not a Boolean")
        return bool(value)
    if type_ == "String":
        if have != "String":
            raise ValueError(f"{value!r} is not a String")
        return str(value)
    raise ValueError(f"unsupported type {type_!r}")


def format_value(type_: str, value) -> str:
    """XML attribute text of a value (Real: repr, i.e. shortest round-trip form)."""
    if type_ == "Real":
        return repr(float(value))
    if type_ in ("Integer", "Enumeration"):
        return str(int(value))
    if type_ == "Boolean":
        return "true" if value else "false"
    return str(value)


_INT_RE = re.compile(r"[+-]?[0-9]+\Z")


def parse_value(type_: str, text: str):
    """Parse XML/CLI text as a value of type ``type_``; raise ValueError if it does not parse.

    Real accepts anything ``float()`` does (including ``nan``/``inf``: finiteness is checked
    by the caller so that it can name the parameter), Integer only decimal integers, Boolean
    ``true/false/1/0`` (any case), String anything.
    """
    s = text.strip() if type_ != "String" else text
    if type_ == "Real":
        try:
            return float(s)
        except ValueError:
            raise ValueError(f"{text!r} is not a Real number") from None
    if type_ in ("Integer", "Enumeration"):
        if not _INT_RE.match(s):
            raise ValueError(f"{text!r} is not an Integer")
        x = int(s)
        if not -(2**31) <= x < 2**31:
            raise ValueError(f"{text!r} is out of the 32-bit Integer range")
        return x
    if type_ == "Boolean":
        low = s.lower()
        if low in ("true", "1"):
            return True
        if low in ("false", "0"):
            return False
        raise ValueError(f"{text!r} is not a Boolean (true/false/1/0)")
    if type_ == "String":
        return text
    raise ValueError(f"unsupported type {type_!r}")


def typed_parameters(parameters: Mapping[str, object], variables: Mapping | None = None,
                     origin: str = "parameters") -> list[Parameter]:
    """Turn ``{name: value}`` into typed Parameters.

    ``variables`` maps the same names to fmpy ModelVariables (or objects with ``type`` and
    ``unit``); when given, a name must be known, the value is coerced to the variable's type
    (an int for a Real becomes a float) and the unit is taken from it.
    """
    out = []
    for name, value in parameters.items():
        if variables is not None:
            if name not in variables:
                raise SspError(f"{origin}: unknown parameter {name!r}")
            var = variables[name]
            type_ = variable_type(var)
            try:
                v = coerce_value(value, type_)
            except (ValueError, TypeError) as e:
                raise SspError(f"{origin}: parameter {name!r} = {value!r}: {e}") from None
            unit = variable_unit(var) if type_ == "Real" else None
        else:
            try:
                type_ = ssv_type_of(value)
                v = coerce_value(value, type_)
            except (ValueError, TypeError) as e:
                raise SspError(f"{origin}: parameter {name!r} = {value!r}: {e}") from None
            unit = None
        out.append(Parameter(name, type_, v, unit))
    return out


def make_ssv(parameters: Iterable[Parameter], name: str, mds: Iterable = ()) -> etree._Element:
    """``ssv:ParameterSet`` element (SSP 1.0) for typed parameters."""
    root = etree.Element(qname("ssv", "ParameterSet"), nsmap={"ssv": NS["ssv"], "ssc": NS["ssc"]})
    root.set("version", "1.0")
    root.set("name", name)
    params_el = etree.SubElement(root, qname("ssv", "Parameters"))
    units = []
    for p in parameters:
        if p.type not in TYPES:
            raise SspError(f"parameter {p.name!r}: unsupported type {p.type!r}")
        if p.type == "Real" and not math.isfinite(float(p.value)):
            raise SspError(f"parameter {p.name!r}: Real value {p.value!r} is not finite")
        try:  # lxml refuses text XML cannot hold (control characters, NUL, lone surrogates)
            pel = etree.SubElement(params_el, qname("ssv", "Parameter"), name=p.name)
            vel = etree.SubElement(pel, qname("ssv", p.type), value=format_value(p.type, p.value))
        except ValueError:
            raise SspError(f"parameter {p.name!r} = {p.value!r}: XML cannot hold this text "
                           "(control characters or NUL)") from None
        if p.type == "Real" and p.unit:
            vel.set("unit", p.unit)
            units.append(p.unit)
    u = units_element(qname("ssv", "Units"), units, mds)
    if u is not None:
        root.append(u)
    return root


def write_ssv(path, parameters: Mapping[str, object], name: str | None = None,
              variables: Mapping | None = None, mds: Iterable = ()) -> Path:
    """Write an SSV parameter set atomically.

    ``parameters``: ``{"Component.param": value}`` (or bare names for a component binding).
    Types follow the Python values (bool -> Boolean, int -> Integer, float -> Real,
    str -> String) unless ``variables`` (same keys -> fmpy ModelVariables) gives them, in which
    case units of Reals are written too. The file is validated against the SSV schema.
    """
    path = Path(path)
    params = typed_parameters(parameters, variables, origin=str(path))
    root = make_ssv(params, name or path.stem, mds)
    validate_tree(root, "ssv", str(path))
    return atomic_write_bytes(path, to_bytes(root))


def parse_parameter_set(root: etree._Element, what: str) -> dict[str, Parameter]:
    out: dict[str, Parameter] = {}
    for p in root.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        child = next((c for c in p if isinstance(c.tag, str)), None)
        if child is None:
            raise SspError(f"{what}: parameter {name!r} has no value element")
        type_ = etree.QName(child).localname
        if type_ not in TYPES:
            raise SspError(f"{what}: parameter {name!r}: type {type_} is not supported")
        text = child.get("value")
        try:
            value = parse_value(type_, text)
        except ValueError as e:
            raise SspError(f"{what}: parameter {name!r}: {e}") from None
        if name in out:
            raise SspError(f"{what}: parameter {name!r} appears twice")
        out[name] = Parameter(name, type_, value, child.get("unit") if type_ == "Real" else None)
    return out


def read_ssv_units(source, what: str | None = None, validate: bool = True):
    """``(parameters, units)`` of an SSV: :func:`read_ssv`'s dict and the ``{name: UnitDef}`` of
    its ``ssv:Units`` (:mod:`sins_fmu.ssp.units`)."""
    what = what or str(source) if not isinstance(source, bytes) else (what or "<ssv>")
    root = parse_xml(source, what)
    if validate:
        validate_tree(root, "ssv", what)
    if root.tag != qname("ssv", "ParameterSet"):
        raise SspError(f"{what}: root element is not ssv:ParameterSet")
    return parse_parameter_set(root, what), ssv_unit_defs(root)


def read_ssv(source, what: str | None = None, validate: bool = True) -> dict[str, Parameter]:
    """Read an SSV (path or bytes) -> ``{name: Parameter}`` in file order, typed values."""
    return read_ssv_units(source, what, validate)[0]


def ssv_values(source) -> dict[str, object]:
    """``{name: value}`` of an SSV file."""
    return {n: p.value for n, p in read_ssv(source).items()}


def split_by_component(parameters: Mapping[str, object]) -> dict[str, dict[str, object]]:
    """``{"C.p": v}`` -> ``{"C": {"p": v}}`` (split at the first dot)."""
    out: dict[str, dict[str, object]] = {}
    for name, value in parameters.items():
        comp, sep, rest = name.partition(".")
        if not sep or not comp or not rest:
            raise SspError(f"parameter name {name!r} is not of the form Component.parameter")
        out.setdefault(comp, {})[rest] = value
    return out


def validate_ssv(path) -> None:
    """Raise SspError (file, line, message) unless ``path`` validates against the SSV schema."""
    validate_tree(parse_xml(path, str(path)), "ssv", str(path))
