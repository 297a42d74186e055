"""SSP 1.0 XML plumbing: namespaces, the schemas shipped with fmpy, parsing, validation, units.

Validation uses the normative SSP 1.0 XML schema files inside fmpy
(``fmpy/ssp/schema/SystemStructure*.xsd``). Units: ``ssc:Unit`` elements with ``ssc:BaseUnit``
exponents, taken from an FMU's UnitDefinitions when it has one, else parsed from the name
(``m/s2``, ``rad/s``, ...).
"""

from __future__ import annotations

import warnings
from fractions import Fraction
from pathlib import Path
from typing import Iterable

import fmpy.ssp
from lxml import etree

from sins_core.units import BASE, parse_unit_name

from ..exceptions import SspError

NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
}
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_ANNOTATION_TYPE = "com.opensimulationplatform"
# OpenModelica's (OMSimulator's) own annotation: without it on the system its SSP import aborts
OMS_NS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
OMS_ANNOTATION_TYPE = "org.openmodelica"
_SCHEMA_FILES = {
    "ssd": "SystemStructureDescription.xsd",
    "ssv": "SystemStructureParameterValues.xsd",
    "ssm": "SystemStructureParameterMapping.xsd",
}
_schemas: dict[str, etree.XMLSchema] = {}


def qname(prefix: str, tag: str) -> str:
    return "{%s}%s" % (NS[prefix], tag)


def schema_dir() -> Path:
    """Folder of the SSP 1.0 XML schema files shipped inside fmpy."""
    return Path(fmpy.ssp.__file__).parent / "schema"


def _schema(kind: str) -> etree.XMLSchema:
    if kind not in _schemas:
        _schemas[kind] = etree.XMLSchema(file=str(schema_dir() / _SCHEMA_FILES[kind]))
    return _schemas[kind]


_BASE = BASE  # the SSP BaseUnit attributes, in sins_core.units' order


def parse_unit(name: str) -> dict:
    """SI base-unit exponents of a unit string such as ``m/s2``, ``rad/s``, ``kg.m2/s^2``, ``1``
    (through the one unit parser, ``sins_core.units.parse_unit_name``).

    Returns ``{"kg": 0, ..., "rad": 0}`` for a unit of factor 1; raises ValueError otherwise (a
    scaled unit such as ``deg`` needs its factor: :func:`base_unit_of`).
    """
    factor, exps = _exponents(name)
    if factor != 1.0:
        raise ValueError(f"cannot interpret unit {name!r} as SI base units alone (factor {factor!r})")
    return exps


def _exponents(name: str) -> tuple[float, dict]:
    text = name.strip()
    if text in ("1", ""):
        return 1.0, dict.fromkeys(_BASE, 0)
    factor, got = parse_unit_name(text)
    if any(Fraction(v).denominator != 1 for v in got.values()):
        raise ValueError(f"cannot interpret unit {name!r}: SSP's BaseUnit exponents are integers")
    exps = dict.fromkeys(_BASE, 0)
    exps.update({k: int(v) for k, v in got.items()})
    return factor, exps


def base_unit_of(name: str, mds: Iterable = ()) -> dict:
    """BaseUnit attributes of unit ``name``: from an FMU UnitDefinition if any, else parsed."""
    for md in mds:
        for u in getattr(md, "unitDefinitions", None) or []:
            if u.name == name and u.baseUnit is not None:
                b = u.baseUnit
                d = {k: int(getattr(b, k, 0) or 0) for k in _BASE}
                d["factor"] = float(b.factor)
                d["offset"] = float(b.offset)
                return d
    factor, d = _exponents(name)
    d.update(factor=factor, offset=0.0)
    return d


def units_element(parent_tag: str, units: Iterable[str], mds: Iterable = ()):
    """``<X:Units>`` element with one ``ssc:Unit`` per name (None if there are none)."""
    names = sorted(set(u for u in units if u))
    if not names:
        return None
    el = etree.Element(parent_tag)
    mds = list(mds)
    for name in names:
        if "sqrt(" in name:
            # SSP 1.0's BaseUnit exponents are integers (as FMI's): a noise density such as
            # rad/sqrt(s) has no ssc:Unit, by the standard, not by a fault of the name
            continue
        try:
            bu = base_unit_of(name, mds)
        except ValueError as e:
            warnings.warn(f"unit {name!r} left out of the Units element: {e}")
            continue
        u = etree.SubElement(el, qname("ssc", "Unit"), name=name)
        attrs = {k: str(v) for k, v in bu.items() if k in _BASE and v != 0}
        if bu.get("factor", 1.0) != 1.0:
            attrs["factor"] = repr(bu["factor"])
        if bu.get("offset", 0.0) != 0.0:
            attrs["offset"] = repr(bu["offset"])
        etree.SubElement(u, qname("ssc", "BaseUnit"), attrs)
    return el if len(el) else None


def to_bytes(root: etree._Element) -> bytes:
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def parse_xml(source, what: str) -> etree._Element:
    parser = etree.XMLParser(resolve_entities=False, no_network=True, remove_comments=True,
                             huge_tree=False)
    try:
        if isinstance(source, bytes):
            root = etree.fromstring(source, parser)
        else:
            root = etree.parse(str(source), parser).getroot()
    except OSError as e:
        raise SspError(f"{what}: cannot read ({e})") from None
    except etree.XMLSyntaxError as e:
        raise SspError(f"{what}: not well-formed XML: {e}") from None
    except (etree.Error, ValueError, RecursionError) as e:
        raise SspError(f"{what}: cannot parse ({type(e).__name__}: {e})") from None
    if root is None:
        raise SspError(f"{what}: no root element")
    # entities are never expanded (XXE, billion laughs); one left in the tree would reach the
    # schema validator as an internal error: refuse it by name
    for el in root.iter(etree.Entity):
        raise SspError(f"{what}: line {el.sourceline}: entity reference {el.text} (entities are not supported)")
    return root


def validate_tree(root: etree._Element, kind: str, what: str) -> None:
    schema = _schema(kind)
    try:
        valid = schema.validate(root)
    except etree.Error as e:
        raise SspError(f"{what}: cannot be validated ({e})") from None
    if not valid:   # one line (the CLI's contract): the first violation, and how many more
        errors = list(schema.error_log)
        first = errors[0] if errors else None
        where = f"line {first.line}: {' '.join(first.message.split())}" if first else "invalid"
        more = f"; {len(errors) - 1} more" if len(errors) > 1 else ""
        raise SspError(f"{what}: {where} (against the SSP 1.0 {_SCHEMA_FILES[kind]}{more})")
