"""Preparation of a run: everything that can be checked before an FMU runs.

``prepare(ssp_path, ...)`` extracts the SSP safely, reads its SSD with our own reader (fmpy's
drops String bindings and the DefaultExperiment), resolves every parameter assignment against
the model descriptions (SSD bindings < ``--ssv`` files < ``--set`` overrides) and checks the
time grid and the recorded variables; any problem -> ``InputError`` before anything is written.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterable, Sequence

from fmpy import read_model_description

from ..exceptions import InputError, SspError
from ..ssp import (
    DEFAULT_STEP_S,
    GUID_FILE,
    SSD_FILE,
    check_connections,
    extract_named,
    extract_ssp,
    extract_zip_safely,
    read_system_structure,
    variable_type,
)
from ..ssp import parameters as params_mod
from .fmi import CTYPES


@dataclass
class ComponentInfo:
    name: str
    fmu_path: Path
    unzipdir: Path
    md: object
    variables: dict


@dataclass
class Setup:
    ssp_path: Path
    workdir: Path
    scenario: str
    structure: object
    components: dict  # name -> ComponentInfo, in dependency (stepping) order
    assignments: list  # params_mod.Assignment, in application order
    t0: float
    stop_time: float
    step: float
    n_steps: int
    record_every: int  # steps between recorded rows
    record: list  # [(component, variable name)]
    output_interval: float

    def cleanup(self) -> None:
        shutil.rmtree(self.workdir, ignore_errors=True)


def _positive(value, what: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} = {value!r}: not a number") from None
    if not math.isfinite(x) or x <= 0.0:
        raise InputError(f"{what} = {value!r}: must be a finite number > 0")
    return x


#: the most steps one run may take (a sanity bound: 1e9 steps of the kit's 0.01 s are 116 days,
#: about 12 h of computing through the FMUs); more is refused before anything runs
MAX_STEPS = 10**9


def _whole(ratio: float) -> int | None:
    if not math.isfinite(ratio):
        return None
    n = round(ratio)
    return n if n >= 1 and abs(ratio - n) <= 1e-9 * max(1.0, abs(ratio)) else None


def step_count(t0: float, stop: float, h: float, stop_what: str = "--stop-time",
               step_what: str = "--step") -> int:
    """The number of steps of ``h`` from ``t0`` to ``stop``; InputError naming the options if it
    is not a whole number or over :data:`MAX_STEPS` (refused before anything is allocated)."""
    ratio = (stop - t0) / h
    if not ratio <= MAX_STEPS:
        raise InputError(f"{stop_what} = {stop!r} with {step_what} = {h!r} s from {t0!r} s: "
                         f"{ratio:.3g} steps, over the limit of {MAX_STEPS:.0e}")
    n_steps = _whole(ratio)
    if n_steps is None:
        raise InputError(f"{stop_what} = {stop!r}: not a whole number of steps of {h!r} s "
                         f"from {t0!r} s")
    return n_steps


def dependency_order(names: Sequence[str], connections) -> list[str]:
    """Components sorted so that every connection goes forward (stable w.r.t. ``names``);
    components in a cycle keep their SSD order."""
    deps = {n: set() for n in names}
    for c in connections:
        if c.start_element != c.end_element:
            deps[c.end_element].add(c.start_element)
    order, done = [], set()
    remaining = list(names)
    while remaining:
        ready = [n for n in remaining if deps[n] <= done]
        pick = ready[0] if ready else remaining[0]
        order.append(pick)
        done.add(pick)
        remaining.remove(pick)
    return order


def _default_record(components: dict, record_components: Sequence[str]) -> list:
    rec = []
    for comp in record_components:
        if comp in components:
            for v in components[comp].md.modelVariables:
                if v.causality == "output" and variable_type(v) in CTYPES:
                    rec.append((comp, v.name))
    if not rec:  # none of them in the system: record every output
        for comp, info in components.items():
            for v in info.md.modelVariables:
                if v.causality == "output" and variable_type(v) in CTYPES:
                    rec.append((comp, v.name))
    return rec


def _archive_files(ssp_path: Path, workdir: Path, assignments: list) -> list:
    """Extract the archive members that String parameters name (ImuPlayback.file =
    resources/<record>) and give the FMU a path parameter's member as its extracted file.

    A path parameter bound inside the SSP (its SSD or a bound SSV: untrusted) must name a file
    member of the archive, else SspError: an SSP never makes the kit read a host file. A path
    given on the command line (--ssv, --set) may name any file; it means the archive's member
    only where no such file exists relative to the working folder (the FMU's own lookup order).
    """
    named = [a.value for a in assignments if a.type == "String" and a.value]
    members = extract_named(ssp_path, workdir, named)
    effective = set(map(id, params_mod.effective(assignments).values()))
    out = []
    for a in assignments:
        if a.type == "String" and a.value and params_mod.is_path_parameter(a.name, a.type):
            member = members.get(a.value)
            # a value a later --ssv or --set replaces never reaches the FMU's reading
            if a.from_archive and member is None and id(a) in effective:
                shown = str(a.value) if len(str(a.value)) <= 80 else str(a.value)[:80] + "..."
                raise SspError(f"{a.origin}: {a.full_name} = {shown!r}: a path bound inside the SSP "
                               f"must name a file of the archive {ssp_path.name}; give a file outside "
                               f"it on the command line (--set {a.full_name}=PATH or --ssv)")
            if member is not None and (a.from_archive or not Path(a.value).exists()):
                a = replace(a, fmu_value=str(member))
        out.append(a)
    return out


def _not_an_archive(path: Path) -> None:
    """InputError saying what ``path`` is where an SSP archive (a zip) was expected: an SSV or SSD
    (XML) given in its place gets the option it belongs to."""
    with open(path, "rb") as f:
        head = f.read(4096)
    if head.startswith(b"PK"):
        return
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if b"ParameterSet" in text and text.startswith(b"<"):
        raise InputError(f"{path}: an SSV parameter set, not an SSP archive: give an SSP (e.g. "
                         f"ssp/loop.ssp) and this file with --ssv {path}")
    if b"SystemStructureDescription" in text and text.startswith(b"<"):
        raise InputError(f"{path}: an SSD (the XML of an SSP), not an SSP archive: give the .ssp "
                         "that holds it (sins-fmu build writes ssp/*.ssp)")
    raise InputError(f"{path}: not an SSP archive (an SSP is a zip file holding SystemStructure.ssd)")


def prepare(ssp_path, ssv: Iterable = (), sets: Iterable[str] = (), stop_time=None,
            step_s=None, output_interval_s=1.0, record: Iterable[str] | None = None,
            require_stop: bool = True, record_components: Sequence[str] = ()) -> Setup:
    """Extract and check the SSP and all options; raise InputError on any problem.

    ``record``: extra ``"Component.variable"`` names to record besides the default: all
    outputs of the ``record_components`` in the system, or of every component if none is. The caller
    owns the returned Setup and must call
    ``setup.cleanup()``.
    """
    ssp_path = Path(ssp_path)
    if not ssp_path.is_file():
        raise InputError(f"{ssp_path}: no such SSP file")
    _not_an_archive(ssp_path)
    workdir = extract_ssp(ssp_path)
    try:
        structure = read_system_structure(workdir / SSD_FILE)
        comps = {name: _component(ssp_path, workdir, index, name, comp)
                 for index, (name, comp) in enumerate(structure.components.items())}
        _check_system_connections(ssp_path, structure.connections, comps)
        assignments = _assignments(ssp_path, workdir, structure, comps, ssv, sets)
        t0, h, n_steps, every, interval = _time_grid(ssp_path, structure, stop_time, step_s,
                                                      output_interval_s, require_stop)
        order = dependency_order(list(comps), structure.connections)
        comps = {n: comps[n] for n in order}
        rec = _recorded(comps, record, record_components)
        scenario = structure.name or ssp_path.stem
        return Setup(ssp_path, workdir, scenario, structure, comps, assignments, t0,
                     t0 + n_steps * h, h, n_steps, every, rec, interval)
    except BaseException:
        shutil.rmtree(workdir, ignore_errors=True)
        raise


def _component(ssp_path: Path, workdir: Path, index: int, name: str, comp) -> ComponentInfo:
    """Extract component ``name`` (the ``index``-th of the SSD) and check its FMU and connectors."""
    fmu_path = workdir / comp.source
    # the folder is named by its index, never by the SSP's text
    unzipdir = workdir / "_fmus" / str(index)
    extract_zip_safely(fmu_path, unzipdir, root=workdir)
    md = _model_description(ssp_path, comp.source, fmu_path, unzipdir)
    variables = {v.name: v for v in md.modelVariables}
    for con in comp.connectors:
        var = variables.get(con.name)
        where = f"{ssp_path}: connector {name}.{con.name}"
        if var is None:
            raise SspError(f"{where}: the FMU has no such variable")
        kind_ok = (con.kind == var.causality or
                   (con.kind == "parameter" and var.causality in ("parameter", "input")))
        if not kind_ok:
            raise SspError(f"{where}: kind {con.kind} but the variable is {var.causality}")
        if con.type is not None and con.type != variable_type(var):
            raise SspError(f"{where}: type {con.type} but the variable is "
                           f"{variable_type(var)}")
    return ComponentInfo(name, fmu_path, unzipdir, md, variables)


def _model_description(ssp_path: Path, source: str, fmu_path: Path, unzipdir: Path):
    """The FMU's model description: FMI 2.0 co-simulation, of the build of its binary and resources."""
    try:
        md = read_model_description(str(fmu_path), validate=False)
    except Exception as e:
        raise SspError(f"{ssp_path}: {source}: cannot read the model "
                       f"description ({e})") from None
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise SspError(f"{ssp_path}: {source} is not an FMI 2.0 co-simulation FMU")
    built = unzipdir / "resources" / GUID_FILE
    built_guid = built.read_text().strip() if built.is_file() else md.guid
    if built_guid != md.guid:
        raise SspError(f"{ssp_path}: {source}: modelDescription.xml has guid {md.guid} but "
                       f"the FMU's binary and resources were built for {built_guid} "
                       f"(resources/{GUID_FILE}): a model description from another build")
    return md


def _check_system_connections(ssp_path: Path, connections, comps: dict) -> None:
    """Every connection joins existing variables of matching kinds and types, of a type the
    master copies (Real, Integer, Boolean)."""
    variables = {n: c.variables for n, c in comps.items()}
    check_connections(connections, variables, what=str(ssp_path))
    for c in connections:
        if variable_type(variables[c.start_element][c.start_connector]) not in CTYPES:
            raise SspError(f"{ssp_path}: connection of a "
                           f"{variable_type(variables[c.start_element][c.start_connector])} "
                           f"variable ({c.start_element}.{c.start_connector}) is not supported")


def _assignments(ssp_path: Path, workdir: Path, structure, comps: dict, ssv: Iterable,
                 sets: Iterable[str]) -> list:
    """The parameter assignments in application order: the SSD's bindings, each ``--ssv`` file,
    the ``--set`` options; path parameters given their archive members (``_archive_files``)."""
    variables = {n: c.variables for n, c in comps.items()}
    fmu_units = {n: c.md.unitDefinitions for n, c in comps.items()}  # SSV units -> variable units
    assignments = params_mod.from_bindings(structure, variables, str(ssp_path), fmu_units)
    for f in ssv:
        if not Path(f).is_file():
            raise InputError(f"--ssv {f}: no such file")
        assignments += params_mod.from_ssv_file(f, variables, fmu_units)
    assignments += params_mod.from_sets(sets, variables)
    return _archive_files(ssp_path, workdir, assignments)


def _time_grid(ssp_path: Path, structure, stop_time, step_s, output_interval_s,
               require_stop: bool) -> tuple[float, float, int, int, float]:
    """``(t0, step, steps, steps between recorded rows, output interval)`` from the options and
    the SSD's DefaultExperiment (the options first)."""
    if step_s is not None:
        h, step_what = _positive(step_s, "--step"), "--step"
    elif structure.step_size is not None:  # 0 is refused, not taken as "unset"
        step_what = f"{ssp_path}: baseStepSize"
        h = _positive(structure.step_size, step_what)
    else:
        h, step_what = DEFAULT_STEP_S, "the default step"
    if stop_time is None and structure.stop_time is None and not require_stop:
        stop_time = float(structure.start_time or 0.0) + h
    if stop_time is None:
        if structure.stop_time is None:
            raise InputError(f"{ssp_path}: no stop time (give --stop-time; the SSD has no "
                             "DefaultExperiment stopTime)")
        stop = float(structure.stop_time)
        stop_what = f"{ssp_path}: DefaultExperiment stopTime"
    else:
        stop = _positive(stop_time, "--stop-time")
        stop_what = "--stop-time"
    t0 = float(structure.start_time or 0.0)
    if not stop > t0:
        raise InputError(f"{stop_what} = {stop!r}: must be after the start time {t0!r}")
    n_steps = step_count(t0, stop, h, stop_what, step_what)
    interval = _positive(output_interval_s, "--output-interval")
    every = _whole(interval / h)
    if every is None:
        raise InputError(f"--output-interval = {interval!r}: not a whole number of steps "
                         f"of {h!r} s")
    return t0, h, n_steps, every, interval


def _recorded(comps: dict, record: Iterable[str] | None, record_components: Sequence[str]) -> list:
    """The recorded ``(component, variable)``: the default (``_default_record``), then ``record``."""
    rec = _default_record(comps, record_components)
    for full in record or ():
        c, dot, v = str(full).partition(".")
        if c not in comps or v not in comps[c].variables:
            raise InputError(f"record {full}: no such variable")
        if variable_type(comps[c].variables[v]) not in CTYPES:
            raise InputError(f"record {full}: only Real/Integer/Boolean can be recorded")
        if (c, v) not in rec:
            rec.append((c, v))
    return rec
