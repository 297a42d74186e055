"""The SSD (``SystemStructure.ssd``) of the Trajectory -> Imu -> Ins system: write, read, validate.

Writing: every connector the connections and parameter bindings need, each typed
(``ssc:Real unit=..`` / ``ssc:Integer`` / ``ssc:Boolean`` / ``ssc:String``: libcosim requires a
type element), ``ssd:Units``, the connections of docs/architecture.md, ``ssd:DefaultExperiment``
with the step size as a ``com.opensimulationplatform`` annotation (SSP 1.0 has no step size
element; libcosim reads this one) and, for OMSimulator, as an ``org.openmodelica`` annotation of
the system (``oms:FixedStepMaster``), and one component-level parameter binding per bound SSV.

Reading: our own lxml reader, because ``fmpy.ssp.ssd.read_ssd`` drops the connector types,
the DefaultExperiment and the annotation (it does keep String parameters, as strings).
"""

from __future__ import annotations

import math
import os
import re
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Iterable, Mapping, NamedTuple

from fmpy.ssp.ssd import read_ssd
from lxml import etree

from ..exceptions import SspError
from ..fileio import atomic_write_bytes, contained
from .modeldesc import SETTABLE_CAUSALITIES, model_variables, read_md, variable_type, variable_unit
from .ssm import read_mapping
from .sspxml import (
    NS,
    OMS_ANNOTATION_TYPE,
    OMS_NS,
    OSP_ANNOTATION_TYPE,
    OSP_NS,
    parse_xml,
    qname,
    to_bytes,
    units_element,
    validate_tree,
)
from .ssv import TYPES, Parameter, parse_parameter_set, read_ssv_units
from .units import ssv_unit_defs, with_ssd_units

SSD_FILE = "SystemStructure.ssd"
FMU_MIME = "application/x-fmu-sharedlibrary"
SSV_MIME = "application/x-ssp-parameter-set"
SYSTEM_NAME = "SINS"
DEFAULT_STEP_S = 0.01


class Connection(NamedTuple):
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str


def system_connections() -> list[Connection]:
    """The connections of docs/architecture.md (Trajectory -> Imu -> Ins, alt aid)."""
    signals = []
    for axis in "xyz":
        signals += [f"omega_ib_b_{axis}_radps", f"f_b_{axis}_mps2", f"dtheta_{axis}_rad",
                    f"dv_{axis}_mps"]
    cons = [Connection("Trajectory", s, "Imu", "in_" + s) for s in signals]
    cons += [Connection("Imu", s, "Ins", s) for s in signals]
    cons.append(Connection("Trajectory", "alt_m", "Ins", "alt_aid_m"))
    return cons


def playback_connections(playback: str = "ImuPlayback") -> list[Connection]:
    """The playback system (docs/playback.md): ``system_connections()`` with the component Imu
    replaced by ImuPlayback (same connector names) and without the Trajectory: the recorded
    signals feed the Ins, the altitude aid comes from the playback's ``alt_aid_m``."""
    cons = [Connection(playback, c.start_connector, c.end_element, c.end_connector)
            for c in system_connections() if c.start_element == "Imu"]
    cons.append(Connection(playback, "alt_aid_m", "Ins", "alt_aid_m"))
    return cons


def check_connections(connections: Iterable[Connection], variables: Mapping[str, Mapping],
                      what: str = "system") -> None:
    """Every connection must go from an existing output to an existing input of equal type,
    and no input may be fed twice."""
    fed = {}
    for c in connections:
        for el, con, want in ((c.start_element, c.start_connector, "output"),
                              (c.end_element, c.end_connector, "input")):
            if el not in variables:
                raise SspError(f"{what}: connection {_fmt_con(c)}: unknown component {el!r}")
            var = variables[el].get(con)
            if var is None:
                raise SspError(f"{what}: connection {_fmt_con(c)}: {el} has no variable {con!r}")
            if var.causality != want:
                raise SspError(f"{what}: connection {_fmt_con(c)}: {el}.{con} is "
                               f"{var.causality}, not {want}")
        t0 = variable_type(variables[c.start_element][c.start_connector])
        t1 = variable_type(variables[c.end_element][c.end_connector])
        if t0 != t1:
            raise SspError(f"{what}: connection {_fmt_con(c)}: type {t0} -> {t1}")
        key = (c.end_element, c.end_connector)
        if key in fed:
            raise SspError(f"{what}: input {c.end_element}.{c.end_connector} is connected twice")
        fed[key] = c


def _fmt_con(c: Connection) -> str:
    return f"{c.start_element}.{c.start_connector} -> {c.end_element}.{c.end_connector}"


#: OMSimulator's result interval: the default --output-interval of ``sins-fmu run`` (its "0",
#: every step, wrote each step twice: 364 MB for the loop, about 2 GB for the pole crossing)
OMS_LOGGING_INTERVAL_S = 1.0


def make_ssd(name: str, fmus: Mapping[str, object], connections: Iterable[Connection] | None = None,
             bindings: Mapping[str, list[str]] | None = None,
             bound_parameters: Mapping[str, Iterable[str]] | None = None,
             start_time: float = 0.0, stop_time: float | None = None,
             step_size: float | None = DEFAULT_STEP_S) -> etree._Element:
    """``ssd:SystemStructureDescription`` element.

    fmus              ``{component: FMU path or fmpy ModelDescription}`` (order = SSD order)
    connections       default: ``system_connections()``
    bindings          ``{component: [ssv source URI, ...]}`` (e.g. ``resources/x.ssv``)
    bound_parameters  ``{component: [parameter names]}``: typed ``kind="parameter"`` connectors
    """
    default_system = connections is None
    connections = list(system_connections() if connections is None else connections)
    bindings = dict(bindings or {})
    bound_parameters = {k: list(v) for k, v in (bound_parameters or {}).items()}
    if default_system:  # only the default system's components (not e.g. an ImuPlayback FMU)
        used = {e for c in connections for e in (c.start_element, c.end_element)}
        fmus = {c: f for c, f in fmus.items() if c in used or c in bindings or c in bound_parameters}
    mds, variables = _ssd_models(name, fmus, connections, list(bindings) + list(bound_parameters))

    root = etree.Element(qname("ssd", "SystemStructureDescription"),
                         nsmap={"ssd": NS["ssd"], "ssc": NS["ssc"], "ssv": NS["ssv"]})
    root.set("version", "1.0")
    root.set("name", name)
    root.set("generationTool", "sins-fmu")
    system = etree.SubElement(root, qname("ssd", "System"), name=SYSTEM_NAME)
    elements = etree.SubElement(system, qname("ssd", "Elements"))
    units = []
    for comp, md in mds.items():
        needed = _needed_connectors(name, comp, variables[comp], connections, bound_parameters.get(comp, []))
        el = etree.SubElement(elements, qname("ssd", "Component"), name=comp,
                              type=FMU_MIME, source=f"resources/{comp}.fmu")
        if needed:
            units += _ssd_connectors(el, name, comp, md, needed)
        if bindings.get(comp):
            pbs = etree.SubElement(el, qname("ssd", "ParameterBindings"))
            for src in bindings[comp]:
                etree.SubElement(pbs, qname("ssd", "ParameterBinding"), type=SSV_MIME, source=src)

    if connections:
        cons_el = etree.SubElement(system, qname("ssd", "Connections"))
        for c in connections:
            etree.SubElement(cons_el, qname("ssd", "Connection"), startElement=c.start_element,
                             startConnector=c.start_connector, endElement=c.end_element,
                             endConnector=c.end_connector)

    if step_size is not None:
        _oms_annotation(etree.SubElement(system, qname("ssd", "Annotations")),
                        fixed_step_master=dict(description="oms-ma", stepSize=repr(float(step_size))))

    u = units_element(qname("ssd", "Units"), units, mds.values())
    if u is not None:
        root.append(u)
    _default_experiment(root, name, start_time, stop_time, step_size)
    validate_tree(root, "ssd", f"SSD {name!r}")
    return root


def _ssd_models(name: str, fmus: Mapping[str, object], connections: list[Connection],
                bound: list[str]) -> tuple[dict, dict]:
    """The model descriptions and variables of the SSD's components, after checking their names,
    the connections and that every bound component (``bound``) is one of them."""
    for comp in fmus:
        check_identifier(f"SSD {name!r}: component", comp)
    mds = {c: (read_md(f) if isinstance(f, (str, os.PathLike)) else f) for c, f in fmus.items()}
    variables = {c: model_variables(md) for c, md in mds.items()}
    check_connections(connections, variables, what=f"SSD {name!r}")
    for comp in bound:
        if comp not in variables:
            raise SspError(f"SSD {name!r}: binding for unknown component {comp!r}")
    return mds, variables


def _needed_connectors(name: str, comp: str, vars_: Mapping, connections: list[Connection],
                       bound_parameters: list[str]) -> set:
    """The variables of ``comp`` that need a connector: its connected ones and its bound
    parameters (each checked to be a settable variable)."""
    needed = set()
    for c in connections:
        if c.start_element == comp:
            needed.add(c.start_connector)
        if c.end_element == comp:
            needed.add(c.end_connector)
    for pname in bound_parameters:
        var = vars_.get(pname)
        if var is None:
            raise SspError(f"SSD {name!r}: {comp} has no variable {pname!r}")
        if var.causality not in SETTABLE_CAUSALITIES:
            raise SspError(f"SSD {name!r}: {comp}.{pname} is {var.causality}, not a parameter")
        needed.add(pname)
    return needed


def _ssd_connectors(el: etree._Element, name: str, comp: str, md, needed: set) -> list[str]:
    """``ssd:Connectors`` of the component element ``el``, typed; returns the units they use."""
    units = []
    cons = etree.SubElement(el, qname("ssd", "Connectors"))
    # inputs, outputs, parameters, each in model description order
    order = {"input": 0, "output": 1, "parameter": 2}
    chosen = [v for v in md.modelVariables if v.name in needed]
    chosen.sort(key=lambda v: order.get(v.causality, 3))
    for v in chosen:
        kind = v.causality if v.causality in ("input", "output") else "parameter"
        ce = etree.SubElement(cons, qname("ssd", "Connector"), name=v.name, kind=kind)
        t = variable_type(v)
        if t not in TYPES:
            raise SspError(f"SSD {name!r}: {comp}.{v.name}: type {t} not supported")
        te = etree.SubElement(ce, qname("ssc", t))
        unit = variable_unit(v) if t == "Real" else None
        if unit:
            te.set("unit", unit)
            units.append(unit)
    return units


def _default_experiment(root: etree._Element, name: str, start_time: float, stop_time: float | None,
                        step_size: float | None) -> None:
    """``ssd:DefaultExperiment``: the times and, with a step, the OSP and OpenModelica annotations."""
    de = etree.SubElement(root, qname("ssd", "DefaultExperiment"), startTime=repr(float(start_time)))
    if stop_time is not None:
        de.set("stopTime", repr(float(stop_time)))
    if step_size is not None:
        anns = etree.SubElement(de, qname("ssd", "Annotations"))
        # xmlns:osp on the Annotation, not on osp:Algorithm: libcosim iterates the children of
        # osp:Algorithm (boost property tree) and rejects its "<xmlattr>" ("Unknown algorithm")
        ann = etree.SubElement(anns, qname("ssc", "Annotation"), type=OSP_ANNOTATION_TYPE,
                               nsmap={"osp": OSP_NS})
        alg = etree.SubElement(ann, "{%s}Algorithm" % OSP_NS)
        etree.SubElement(alg, "{%s}FixedStepAlgorithm" % OSP_NS,
                         baseStepSize=repr(float(step_size)))
        _oms_annotation(anns, resultFile=f"{name}_res.mat", loggingInterval=repr(OMS_LOGGING_INTERVAL_S))


def _oms_annotation(anns: etree._Element, fixed_step_master: dict | None = None, **info: str) -> None:
    """OpenModelica's annotation (``oms:SimulationInformation``) into the ``ssd:Annotations``
    element ``anns``. On the system it carries the fixed step (``oms:FixedStepMaster stepSize``:
    OMSimulator's import aborts without it, ignores the OSP annotation and defaults to 1e-3 s),
    on the DefaultExperiment (after the OSP one) the result file and logging interval."""
    ann = etree.SubElement(anns, qname("ssc", "Annotation"), type=OMS_ANNOTATION_TYPE, nsmap={"oms": OMS_NS})
    oms = etree.SubElement(ann, "{%s}Annotations" % OMS_NS)
    sim = etree.SubElement(oms, "{%s}SimulationInformation" % OMS_NS, **info)
    if fixed_step_master is not None:
        etree.SubElement(sim, "{%s}FixedStepMaster" % OMS_NS, **fixed_step_master)


def write_ssd(path, fmus: Mapping[str, object], name: str | None = None, **kwargs) -> Path:
    """Write the SSD for ``fmus`` atomically (see ``make_ssd`` for the keyword arguments)."""
    path = Path(path)
    root = make_ssd(name or path.stem, fmus, **kwargs)
    return atomic_write_bytes(path, to_bytes(root))


@dataclass
class Connector:
    name: str
    kind: str
    type: str | None
    unit: str | None = None


@dataclass
class Binding:
    """A parameter binding: ``parameters`` are named as in the source, ``prefix`` applies."""

    origin: str
    source: str | None
    prefix: str
    parameters: dict[str, Parameter]
    # {name: units.UnitDef}: the bound SSV's Units over the SSD's (units.with_ssd_units)
    units: dict = field(default_factory=dict)
    mapping: tuple | None = None  # its ssm.MappingEntry's, None without a ParameterMapping


@dataclass
class Component:
    name: str
    source: str
    type: str
    connectors: list[Connector] = field(default_factory=list)
    bindings: list[Binding] = field(default_factory=list)


@dataclass
class SystemStructure:
    path: Path
    name: str
    system_name: str
    components: dict[str, Component]
    connections: list[Connection]
    system_bindings: list[Binding]
    start_time: float
    stop_time: float | None
    step_size: float | None


#: the longest component name accepted (it names an FMU instance)
MAX_NAME_CHARS = 64


def check_identifier(what: str, name) -> str:
    """``name`` if it is a valid element name (Unicode letters, digits and ``_``, not starting
    with a digit, at most :data:`MAX_NAME_CHARS`: what ``str.isidentifier`` accepts), else
    SspError naming it. Component names become FMU instance names and ``--set Component.param``
    prefixes: none may hold a path separator, ``..``, a dot, quotes, ``%`` or a control
    character."""
    if not isinstance(name, str) or not name.isidentifier() or len(name) > MAX_NAME_CHARS:
        shown = name if not isinstance(name, str) or len(name) <= MAX_NAME_CHARS else name[:MAX_NAME_CHARS] + "..."
        raise SspError(f"{what}: name {shown!r} is not a valid identifier (letters, digits and _, "
                       f"not starting with a digit, at most {MAX_NAME_CHARS} characters)")
    return name


def resolve_relative(what: str, uri: str) -> str:
    """A relative URI inside the SSP (no scheme, no absolute path, no ``..``) -> POSIX path."""
    if re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", uri) or uri.startswith("/") or "\\" in uri:
        raise SspError(f"{what}: source {uri!r} is not a relative path inside the SSP")
    parts = PurePosixPath(uri).parts
    if ".." in parts:
        raise SspError(f"{what}: source {uri!r} leaves the SSP folder ('..')")
    return str(PurePosixPath(*parts)) if parts else uri


def _inside(base: Path, rel: str, what: str) -> Path:
    """``base / rel`` checked to stay inside ``base`` (a symbolic link in the extracted folder
    could still lead out), else SspError."""
    try:
        return contained(base, base / rel)
    except ValueError as e:
        raise SspError(f"{what}: {e}") from None


def _read_bindings(el: etree._Element, base: Path, what: str, validate: bool,
                   ssd_units: Mapping) -> list[Binding]:
    """The bindings of a component or system ``el``; ``ssd_units``: the SSD's ``ssd:Units``,
    which the bound SSVs' values may use besides their own."""
    out = []
    for b in el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        btype = b.get("type", SSV_MIME)
        if btype != SSV_MIME:
            raise SspError(f"{what}: parameter binding of unsupported type {btype!r}")
        if b.get("sourceBase", "SSD") != "SSD":
            raise SspError(f"{what}: parameter binding with sourceBase={b.get('sourceBase')!r} "
                           "is not supported")
        mapping = read_mapping(b, base, what, resolve_relative, validate)
        prefix = b.get("prefix", "")
        src = b.get("source")
        if src is not None:
            rel = resolve_relative(what, src)
            f = _inside(base, rel, what)
            if not f.is_file():
                raise SspError(f"{what}: bound parameter set {src!r} does not exist")
            params, units = read_ssv_units(f, what=f"{base.name}/{rel}" if base.name else rel,
                                           validate=validate)
            out.append(Binding(f"{what} binding {src}", src, prefix, params,
                               with_ssd_units(units, ssd_units), mapping))
        else:
            ps = b.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if ps is not None:
                params = parse_parameter_set(ps, f"{what} inline ParameterValues")
                out.append(Binding(f"{what} inline ParameterValues", None, prefix, params,
                                   with_ssd_units(ssv_unit_defs(ps), ssd_units), mapping))
    return out


def _read_connectors(el: etree._Element) -> list[Connector]:
    out = []
    for c in el.findall("ssd:Connectors/ssd:Connector", NS):
        type_ = unit = None
        for t in ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary"):
            te = c.find("ssc:" + t, NS)
            if te is not None:
                type_ = t
                unit = te.get("unit")
                break
        out.append(Connector(c.get("name"), c.get("kind"), type_, unit))
    return out


def _float_attr(el, name, what):
    v = el.get(name)
    if v is None:
        return None
    try:
        x = float(v)
    except ValueError:
        raise SspError(f"{what}: {name}={v!r} is not a number") from None
    if not math.isfinite(x):
        raise SspError(f"{what}: {name}={v!r} is not finite")
    return x


def read_system_structure(ssd_path, validate: bool = True) -> SystemStructure:
    """Read an SSD file (in an extracted SSP folder) with its bound SSV files.

    Keeps what fmpy's reader drops: typed connectors with units, String parameters, the
    DefaultExperiment and the OSP step size annotation. Only a flat system of FMU components
    is supported (nested systems and signal dictionaries raise SspError).
    """
    ssd_path = Path(ssd_path)
    what = ssd_path.name
    root = parse_xml(ssd_path, what)
    if validate:
        validate_tree(root, "ssd", what)
    if root.tag != qname("ssd", "SystemStructureDescription"):
        raise SspError(f"{what}: root element is not ssd:SystemStructureDescription")
    base = ssd_path.parent
    system = root.find("ssd:System", NS)
    if system.find("ssd:Elements/ssd:System", NS) is not None:
        raise SspError(f"{what}: nested systems are not supported")
    if system.find("ssd:Elements/ssd:SignalDictionaryReference", NS) is not None:
        raise SspError(f"{what}: signal dictionaries are not supported")
    units_el = root.find("ssd:Units", NS)
    ssd_units = ssv_unit_defs(units_el) if units_el is not None else {}
    components: dict[str, Component] = {}
    for c in system.findall("ssd:Elements/ssd:Component", NS):
        name = check_identifier(f"{what}: component", c.get("name"))
        cwhat = f"{what}: component {name}"
        if name in components:
            raise SspError(f"{what}: component name {name!r} appears twice")
        ctype = c.get("type", FMU_MIME)
        if ctype != FMU_MIME:
            raise SspError(f"{cwhat}: type {ctype!r} is not supported (only FMUs)")
        src = resolve_relative(cwhat, c.get("source"))
        comp = Component(name, src, ctype, _read_connectors(c),
                         _read_bindings(c, base, cwhat, validate, ssd_units))
        components[name] = comp
    connections = []
    for c in system.findall("ssd:Connections/ssd:Connection", NS):
        con = Connection(c.get("startElement"), c.get("startConnector"),
                         c.get("endElement"), c.get("endConnector"))
        if con.start_element is None or con.end_element is None:
            raise SspError(f"{what}: connection {con} to the system boundary is not supported")
        if c.find("ssc:LinearTransformation", NS) is not None or len(
                [x for x in c if isinstance(x.tag, str) and etree.QName(x).localname.endswith(
                    "Transformation")]):
            raise SspError(f"{what}: connection transformations are not supported "
                           f"({_fmt_con(con)})")
        for el in (con.start_element, con.end_element):
            if el not in components:
                raise SspError(f"{what}: connection {_fmt_con(con)}: unknown element {el!r}")
        connections.append(con)
    system_bindings = _read_bindings(system, base, f"{what}: system {system.get('name')}",
                                     validate, ssd_units)
    start = 0.0
    stop = step = None
    de = root.find("ssd:DefaultExperiment", NS)
    if de is not None:
        start = _float_attr(de, "startTime", what) or 0.0
        stop = _float_attr(de, "stopTime", what)
        for fs in de.iterfind(".//{%s}FixedStepAlgorithm" % OSP_NS):
            step = _float_attr(fs, "baseStepSize", what)
    return SystemStructure(ssd_path, root.get("name"), system.get("name"), components,
                           connections, system_bindings, start, stop, step)


def validate_ssd(path) -> None:
    """Validate an ``.ssd`` file, or an ``.ssp`` archive, against the SSP 1.0 schemas.

    For an archive: its SystemStructure.ssd and every ``*.ssv`` and ``*.ssm`` inside are validated, and
    ``fmpy.ssp.ssd.read_ssd(path, validate=True)`` must load it. Raises SspError.
    """
    path = Path(path)
    if zipfile.is_zipfile(path):
        try:
            with zipfile.ZipFile(path) as zf:
                names = zf.namelist()
                if SSD_FILE not in names:
                    raise SspError(f"{path}: archive has no {SSD_FILE}")
                validate_tree(parse_xml(zf.read(SSD_FILE), f"{path}:{SSD_FILE}"), "ssd",
                               f"{path}:{SSD_FILE}")
                for n in names:
                    if n.endswith((".ssv", ".ssm")):
                        kind = n.rsplit(".", 1)[1]
                        validate_tree(parse_xml(zf.read(n), f"{path}:{n}"), kind, f"{path}:{n}")
        except (zipfile.BadZipFile, zlib.error, EOFError) as e:
            raise SspError(f"{path}: corrupt zip archive ({e})") from None

        try:
            read_ssd(str(path), validate=True)
        except Exception as e:  # fmpy raises plain Exception
            raise SspError(f"{path}: fmpy.ssp.ssd.read_ssd rejects the archive: {e}") from None
    else:
        validate_tree(parse_xml(path, str(path)), "ssd", str(path))
