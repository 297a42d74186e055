"""SSP 1.0 parameter mappings (``ssm:ParameterMapping``): how the names and values of a bound
parameter set reach the component's parameters.

A ``ssd:ParameterBinding`` may hold an ``ssd:ParameterMapping``, inline (an
``ssm:ParameterMapping`` child) or as a file (``source="resources/x.ssm"``, extracted with the
SSD's other members), validated against the SSP 1.0 SystemStructureParameterMapping.xsd. Each
``ssm:MappingEntry source="a" target="b"`` takes the parameter set's ``a`` as the component's
``b`` (one source may feed several targets; two entries may not share a target), after:

* a unit conversion of a Real value with a ``unit`` to the target's unit, as for any bound
  value (:mod:`sins_fmu.ssp.units`), unless ``suppressUnitConversion="true"`` (then the value is
  taken as written in the target's unit);
* then its transformation, if any (SSP 1.0 ``GTransformationChoice``):
  ``ssc:LinearTransformation factor offset`` (target = factor * source + offset; Real targets),
  ``ssc:BooleanMappingTransformation`` / ``ssc:IntegerMappingTransformation`` (Integer and
  Enumeration targets) / ``ssc:EnumerationMappingTransformation`` tables of ``ssc:MapEntry
  source target`` (the enumeration table maps item names; it applies to String parameters, the
  form this project's FMUs give their choices). A value missing from its table is refused.

Names of the parameter set that no entry mentions are used as they are (SSP 1.0). The entry's
``source`` is a name as written in the parameter set (without the binding's ``prefix``), its
``target`` a name as the binding would otherwise resolve it. Every problem (an entry whose source
is not in the set, an unknown target, a transformation that does not fit the types, a value
without a table entry) names the file, the line and the entry.
"""

from __future__ import annotations

import math
from typing import Callable, Mapping, NamedTuple

from lxml import etree

from ..exceptions import SspError
from ..fileio import contained
from .sspxml import NS, parse_xml, qname, validate_tree
from .ssv import Parameter, parse_value
from .units import convert

SSM_MIME = "application/x-ssp-parameter-mapping"
#: the SSP 1.0 transformations: element name -> (kind, type of its table's values)
TRANSFORMATIONS = {
    "LinearTransformation": ("linear", None),
    "BooleanMappingTransformation": ("boolean", "Boolean"),
    "IntegerMappingTransformation": ("integer", "Integer"),
    "EnumerationMappingTransformation": ("enumeration", "String"),
}
#: the parameter types each kind applies to: (source types, target types)
APPLIES_TO = {
    "linear": (("Real", "Integer"), ("Real",)),
    "boolean": (("Boolean",), ("Boolean",)),
    "integer": (("Integer",), ("Integer", "Enumeration")),
    "enumeration": (("String",), ("String",)),
}


class Transformation(NamedTuple):
    kind: str  # a value of TRANSFORMATIONS: linear / boolean / integer / enumeration
    factor: float = 1.0
    offset: float = 0.0
    table: tuple = ()  # ((source value, target value), ...) of a mapping table


class MappingEntry(NamedTuple):
    source: str
    target: str
    suppress_unit_conversion: bool
    transformation: Transformation | None
    where: str  # "<file>: line N: mapping entry 'a' -> 'b'", for messages


def _transformation(entry: etree._Element, where: str) -> Transformation | None:
    el = next((c for c in entry if isinstance(c.tag, str)
               and etree.QName(c).localname in TRANSFORMATIONS), None)
    if el is None:
        return None
    kind, value_type = TRANSFORMATIONS[etree.QName(el).localname]
    if kind == "linear":
        try:
            factor, offset = (float(el.get(a, d)) for a, d in (("factor", "1"), ("offset", "0")))
        except ValueError:
            factor = offset = math.nan
        if not (math.isfinite(factor) and math.isfinite(offset)):
            raise SspError(f"{where}: LinearTransformation factor={el.get('factor')!r} "
                           f"offset={el.get('offset')!r}: not finite numbers")
        return Transformation(kind, factor, offset)
    table: dict = {}
    for me in el.iterfind("ssc:MapEntry", NS):
        try:
            src, dst = (parse_value(value_type, me.get(a)) for a in ("source", "target"))
        except ValueError as e:
            raise SspError(f"{where}: line {me.sourceline}: MapEntry: {e}") from None
        if src in table and table[src] != dst:
            raise SspError(f"{where}: line {me.sourceline}: MapEntry source {me.get('source')!r} "
                           "appears twice with different targets")
        table[src] = dst
    return Transformation(kind, table=tuple(table.items()))


def parse_mapping(root: etree._Element, what: str, validate: bool = True) -> tuple[MappingEntry, ...]:
    """The entries of an ``ssm:ParameterMapping`` element (``what``: its file, for messages)."""
    if root.tag != qname("ssm", "ParameterMapping"):
        raise SspError(f"{what}: line {root.sourceline}: expected ssm:ParameterMapping, "
                       f"found {etree.QName(root).localname}")
    if validate:
        validate_tree(root, "ssm", what)
    out, targets = [], {}
    for e in root.iterfind("ssm:MappingEntry", NS):
        src, dst = e.get("source"), e.get("target")
        where = f"{what}: line {e.sourceline}: mapping entry {src!r} -> {dst!r}"
        if not src or not dst:
            raise SspError(f"{where}: source and target must not be empty")
        if dst in targets:
            raise SspError(f"{where}: target {dst!r} is already mapped (line {targets[dst]})")
        targets[dst] = e.sourceline
        suppress = (e.get("suppressUnitConversion") or "false").strip() in ("true", "1")
        out.append(MappingEntry(src, dst, suppress, _transformation(e, where), where))
    return tuple(out)


def read_mapping(binding: etree._Element, base, what: str, resolve: Callable[[str, str], str],
                 validate: bool = True):
    """The entries of a ParameterBinding's ``ssd:ParameterMapping`` (None if it has none):
    inline or from its ``source`` file under ``base`` (``resolve``: the SSD's relative-URI
    check, ``ssd.resolve_relative``, which imports this module)."""
    pm = binding.find("ssd:ParameterMapping", NS)
    if pm is None:
        return None
    mtype = pm.get("type", SSM_MIME)
    if mtype != SSM_MIME:
        raise SspError(f"{what}: line {pm.sourceline}: parameter mapping of unsupported type {mtype!r}")
    if pm.get("sourceBase", "SSD") != "SSD":
        raise SspError(f"{what}: line {pm.sourceline}: parameter mapping with "
                       f"sourceBase={pm.get('sourceBase')!r} is not supported")
    src = pm.get("source")
    if src is not None:
        rel = resolve(what, src)
        try:
            f = contained(base, base / rel)
        except ValueError as e:
            raise SspError(f"{what}: {e}") from None
        if not f.is_file():
            raise SspError(f"{what}: parameter mapping {src!r} does not exist")
        return parse_mapping(parse_xml(f, rel), rel, validate)
    inline = [c for c in pm if isinstance(c.tag, str)]
    if len(inline) != 1:
        raise SspError(f"{what}: line {pm.sourceline}: an inline ParameterMapping holds one "
                       f"ssm:ParameterMapping (found {len(inline)} elements)")
    return parse_mapping(inline[0], f"{what} inline ParameterMapping", validate)


def map_names(parameters: Mapping[str, Parameter], entries) -> list:
    """``[(name, Parameter, entry or None)]``: the parameters under their target names (mapped
    ones in entry order, then the unmentioned ones as they are). SspError for an entry whose
    source is not in the set."""
    mapped = []
    for e in entries:
        if e.source not in parameters:
            known = ", ".join(sorted(parameters)) or "none"
            raise SspError(f"{e.where}: source {e.source!r} is not in the parameter set "
                           f"(its parameters: {known})")
        mapped.append((e.target, parameters[e.source], e))
    used = {e.source for e in entries}
    return mapped + [(n, p, None) for n, p in parameters.items() if n not in used]


def transform(entry: MappingEntry, param: Parameter, target_type: str, target_unit: str,
              units: Mapping, fmu_units) -> Parameter:
    """The Parameter that ``entry`` makes of ``param`` for a target of ``target_type`` /
    ``target_unit``: unit conversion (unless suppressed) then the transformation. A Real
    result has no unit any more (it is in the target's unit). ValueError says what is wrong."""
    tr = entry.transformation
    if tr is None:
        if entry.suppress_unit_conversion and param.unit:
            return param._replace(unit=None)
        return param
    sources, targets = APPLIES_TO[tr.kind]
    if param.type not in sources or target_type not in targets:
        raise ValueError(f"{tr.kind} transformation from type {param.type} to type {target_type} "
                         f"(it maps {'/'.join(sources)} to {'/'.join(targets)})")
    if tr.kind == "linear":
        x = float(param.value)
        if param.unit and not entry.suppress_unit_conversion:
            x = convert(x, param.unit, target_unit, units, fmu_units)
        y = tr.factor * x + tr.offset
        if not math.isfinite(y):
            raise ValueError(f"{tr.factor!r} * {x!r} + {tr.offset!r} is not finite")
        return Parameter(param.name, "Real", y, None)
    table = dict(tr.table)
    if param.value not in table:
        raise ValueError(f"value {param.value!r} has no MapEntry (sources: "
                         f"{', '.join(repr(k) for k, _ in tr.table)})")
    return Parameter(param.name, param.type, table[param.value], None)
