"""SSP archives: build (atomically, validated) and extract (safely).

``build_ssp`` writes SystemStructure.ssd, ``resources/<Component>.fmu`` and the bound
``resources/*.ssv`` into a temporary file, validates it (schemas + ``fmpy.ssp.ssd.read_ssd``)
and only then renames it. ``extract_ssp`` refuses absolute paths, ``..``, symlinks, corrupt or
truncated zips and missing component / parameter-set resources, naming archive and entry.
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import zipfile
import zlib
from pathlib import Path, PurePosixPath
from typing import Iterable, Mapping

from sins_core.record_guard import zip_problem

from ..exceptions import SspError
from ..fileio import atomic_path, contained
from ..tempdirs import owned_tempdir, remove_tempdir
from .modeldesc import SETTABLE_CAUSALITIES, model_variables, variable_type
from .ssd import DEFAULT_STEP_S, SSD_FILE, Connection, make_ssd, resolve_relative, validate_ssd
from .sspxml import NS, parse_xml, to_bytes
from .ssv import read_ssv

_FIXED_DATE = (2000, 1, 1, 0, 0, 0)  # reproducible archives


def add_file(zf: zipfile.ZipFile, arcname: str, data: bytes, compress: bool) -> None:
    info = zipfile.ZipInfo(arcname, date_time=_FIXED_DATE)
    info.external_attr = (stat.S_IFREG | 0o644) << 16
    info.compress_type = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    zf.writestr(info, data)


def build_ssp(out_path, fmus: Mapping[str, object], ssv_files: Mapping[str, object],
              stop_time: float | None, step: float | None = DEFAULT_STEP_S,
              name: str | None = None, start_time: float = 0.0,
              connections: Iterable[Connection] | None = None) -> Path:
    """Build an SSP archive atomically and validate it; return its path.

    fmus       ``{component: FMU path}`` -> ``resources/<component>.fmu``
    ssv_files  ``{component: SSV path or [paths]}``: parameter sets bound to that component,
               names relative to the component -> ``resources/<file name>``
    The archive holds ``SystemStructure.ssd`` (DefaultExperiment start/stop, step size
    annotation, typed connectors, one binding per bound SSV).
    """
    out_path = Path(out_path)
    name = name or out_path.stem
    fmus = {c: Path(p) for c, p in fmus.items()}
    for comp, p in fmus.items():
        if not p.is_file():
            raise SspError(f"build_ssp {out_path}: FMU of {comp} not found: {p}")
    variables = {c: model_variables(p) for c, p in fmus.items()}

    resources: dict[str, Path] = {}
    bindings: dict[str, list[str]] = {}
    bound: dict[str, list[str]] = {}
    for comp, files in ssv_files.items():
        if comp not in fmus:
            raise SspError(f"build_ssp {out_path}: parameter set for unknown component {comp!r}")
        files = [files] if isinstance(files, (str, os.PathLike)) else list(files)
        for f in files:
            f = Path(f)
            arc = f"resources/{f.name}"
            if arc in resources and resources[arc] != f:
                raise SspError(f"build_ssp {out_path}: two parameter sets named {f.name!r}")
            params = read_ssv(f)
            for pname, p in params.items():
                var = variables[comp].get(pname)
                if var is None:
                    raise SspError(f"{f}: {comp} has no parameter {pname!r}")
                if var.causality not in SETTABLE_CAUSALITIES:
                    raise SspError(f"{f}: {comp}.{pname} is {var.causality}, not a parameter")
                if p.type != variable_type(var) and not (p.type == "Integer"
                                                         and variable_type(var) == "Real"):
                    raise SspError(f"{f}: {comp}.{pname} is {variable_type(var)}, "
                                   f"the set gives {p.type}")
                if pname not in bound.setdefault(comp, []):
                    bound[comp].append(pname)
            resources[arc] = f
            bindings.setdefault(comp, []).append(arc)

    ssd = make_ssd(name, fmus, connections=connections, bindings=bindings,
                   bound_parameters=bound, start_time=start_time, stop_time=stop_time,
                   step_size=step)
    with atomic_path(out_path) as tmp:
        with zipfile.ZipFile(tmp, "w") as zf:
            add_file(zf, SSD_FILE, to_bytes(ssd), True)
            for comp, p in fmus.items():
                add_file(zf, f"resources/{comp}.fmu", p.read_bytes(), False)
            for arc, f in resources.items():
                add_file(zf, arc, f.read_bytes(), True)
        validate_ssd(tmp)
    return out_path


def _check_member(archive: Path, info: zipfile.ZipInfo) -> None:
    n = info.filename
    if "\\" in n:
        raise SspError(f"{archive}: entry {n!r} contains a backslash")
    if n.startswith("/") or re.match(r"^[A-Za-z]:", n):
        raise SspError(f"{archive}: entry {n!r} is an absolute path")
    if ".." in PurePosixPath(n).parts:
        raise SspError(f"{archive}: entry {n!r} leaves the extraction folder ('..')")
    mode = info.external_attr >> 16
    if stat.S_ISLNK(mode):
        raise SspError(f"{archive}: entry {n!r} is a symbolic link")


def _open_zip(archive: Path) -> zipfile.ZipFile:
    if not archive.is_file():
        raise SspError(f"{archive}: no such file")
    try:
        return zipfile.ZipFile(archive)
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, OSError, NotImplementedError) as e:
        raise SspError(f"{archive}: not a valid zip archive ({e})") from None


def _check_members(archive: Path, infos) -> None:
    """Names (no absolute path, ``..``, symlink) and the declared sizes (sins_core.record_guard
    limits: a zip bomb is refused here, before anything is decompressed)."""
    for info in infos:
        _check_member(archive, info)
    problem = zip_problem(infos)
    if problem:
        raise SspError(f"{archive}: {problem}")


def _extract_members(archive: Path, zf: zipfile.ZipFile, infos, dest: Path) -> None:
    for info in infos:
        try:
            target = contained(dest, dest / info.filename)
        except ValueError:
            raise SspError(f"{archive}: entry {info.filename!r} leaves the extraction folder") from None
        if info.is_dir():
            target.mkdir(parents=True, exist_ok=True)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            with zf.open(info) as src, open(target, "wb") as dst:
                shutil.copyfileobj(src, dst, 1 << 20)
        except (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError, RuntimeError,
                ValueError) as e:
            raise SspError(f"{archive}: entry {info.filename!r} is corrupt ({e})") from None


def extract_zip_safely(archive, dest, root=None) -> Path:
    """Extract a zip into ``dest`` refusing absolute paths, ``..``, symlinks, corrupt data, and
    members over the size and compression-ratio limits (``sins_core.record_guard``). With
    ``root``, ``dest`` itself must lie inside ``root`` (checked before anything is created)."""
    archive = Path(archive)
    dest = Path(dest)
    if root is not None:
        try:
            contained(root, dest)
        except ValueError as e:
            raise SspError(f"{archive}: {e}") from None
    with _open_zip(archive) as zf:
        infos = zf.infolist()
        _check_members(archive, infos)
        _extract_members(archive, zf, infos, dest)
    return dest


def _referenced(path: Path, root) -> list[str]:
    """The archive members an SSD references: its components' FMUs, its bound SSVs and their
    parameter mappings (SSMs)."""
    out = []
    for c in root.iterfind(".//ssd:Component", NS):
        src = c.get("source") or ""
        out.append((f"component {c.get('name')!r}", resolve_relative(f"{path}: component {c.get('name')}", src),
                    src))
    for b in root.iterfind(".//ssd:ParameterBinding", NS):
        src = b.get("source")
        if src is not None:
            out.append(("parameter binding", resolve_relative(f"{path}: parameter binding", src), src))
    for m in root.iterfind(".//ssd:ParameterBinding/ssd:ParameterMapping", NS):
        src = m.get("source")
        if src is not None and m.get("sourceBase", "SSD") == "SSD":
            out.append(("parameter mapping", resolve_relative(f"{path}: parameter mapping", src), src))
    return out


def extract_named(path, dest, names) -> dict[str, Path]:
    """Extract the members of the SSP ``path`` that ``names`` name (e.g. the String parameters of
    a run: ImuPlayback.file = resources/<record>, added by add_resources) into ``dest``, with the
    checks of :func:`extract_ssp`; names that are not file members are skipped. Returns
    ``{name as given: its extracted file}`` for every name that is a file member (extracted now or
    before)."""
    path, dest = Path(path), Path(dest)
    with _open_zip(path) as zf:
        infos = zf.infolist()
        _check_members(path, infos)
        by_name = {i.filename: i for i in infos}
        wanted, found = [], {}
        for n in names:
            try:
                rel = resolve_relative(str(path), str(n))
            except SspError:
                continue
            info = by_name.get(rel)
            if info is None or info.is_dir():
                continue
            found[n] = contained(dest, dest / rel)
            if not (dest / rel).exists() and info not in wanted:
                wanted.append(info)
        _extract_members(path, zf, wanted, dest)
    return found


def extract_ssp(path, dest=None) -> Path:
    """Safely extract an SSP archive into ``dest`` (default: a new temporary folder, owned by this
    process: :mod:`sins_fmu.tempdirs`).

    Only the members the system uses are extracted: SystemStructure.ssd, the FMUs of its
    components, its bound SSVs and their SSMs (a member a String parameter names: :func:`extract_named`;
    anything else in the archive is never decompressed). Refuses
    entries with absolute paths or ``..``, symlinks, encrypted or corrupt/truncated zips,
    members over the size and ratio limits, a missing SystemStructure.ssd, and components or
    parameter bindings whose resource is missing — each with an SspError naming the archive
    and the entry. Returns the folder; on error the temporary folder is removed.
    """
    path = Path(path)
    made = dest is None
    dest = owned_tempdir("sins_ssp_") if made else Path(dest)
    try:
        with _open_zip(path) as zf:
            infos = zf.infolist()
            _check_members(path, infos)
            by_name = {i.filename: i for i in infos}
            if SSD_FILE not in by_name:
                raise SspError(f"{path}: archive has no {SSD_FILE}")
            _extract_members(path, zf, [by_name[SSD_FILE]], dest)
            root = parse_xml(dest / SSD_FILE, f"{path}:{SSD_FILE}")
            wanted = []
            for what, rel, src in _referenced(path, root):
                info = by_name.get(rel)
                if info is None or info.is_dir():
                    raise SspError(f"{path}: {what} needs resource {src!r}, which is not in the archive")
                if info not in wanted:
                    wanted.append(info)
            _extract_members(path, zf, wanted, dest)
    except BaseException:
        if made:
            remove_tempdir(dest)
        raise
    return dest


def add_resources(ssp_path, files) -> Path:
    """Copy ``files`` into the SSP archive ``ssp_path`` as ``resources/<name>`` (e.g. a record
    for ImuPlayback.file = resources/<name>), rewriting the archive atomically and validating it."""
    ssp_path = Path(ssp_path)
    with zipfile.ZipFile(ssp_path) as src:
        entries = [(i, src.read(i.filename)) for i in src.infolist()]
    names = {i.filename for i, _ in entries}
    with atomic_path(ssp_path) as tmp:
        with zipfile.ZipFile(tmp, "w") as zf:
            for info, data in entries:
                zf.writestr(info, data)
            for f in files:
                arc = f"resources/{Path(f).name}"
                if arc in names:
                    raise SspError(f"{ssp_path}: already holds {arc}")
                add_file(zf, arc, Path(f).read_bytes(), True)
        validate_ssd(tmp)
    return ssp_path
