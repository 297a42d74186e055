"""Build the FMUs (``fmus/Trajectory.fmu``, ``fmus/Imu.fmu``, ``fmus/Ins.fmu``) with pythonfmu.

Each FMU bundles ``src/sins_core``, ``src/fmu_adapter`` (without ``__pycache__``), its model module
(``MODELS``: the slave script itself is thin, see :func:`fmu_adapter.slave_script.reexecuted_by_pythonfmu`)
and a generated ``<name>_bundle_id.py`` holding the content hash of those two packages (see
:mod:`fmu_adapter.bundle`); pythonfmu's Linux library gets the fix of its exit-time heap
corruption (:mod:`sins_compat.pythonfmu_binary`), and :mod:`.archive` adds the C bootstrap as the
Linux binary (:mod:`.native`; zero-setup loading), documentation/, licenses/ and the provenance.
An FMU is rebuilt only if it is missing or older than one of its sources (slave script, model
module, bundled packages, this file), or with ``force``. It is written to a temporary file,
validated with fmpy and only then renamed, so a failed build leaves the old FMU (or none) in
place.

``sins-fmu build`` is the command that runs it (the FMUs with the SSP files).
"""

from __future__ import annotations

import contextlib
import logging
import re
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Iterable, Optional

from fmpy import read_model_description
from fmpy.validation import validate_fmu
from pythonfmu.builder import FmuBuilder

from fmu_adapter import bundle
from sins_compat.pythonfmu_binary import PatchError, fix_exit_use_after_free
from sins_compat.versions import UnsupportedVersion

from ..fileio import atomic_path
from ..locations import default_root, source_dir
from ..ssp import GUID_FILE
from . import archive, native

SRC = source_dir()  # src/ of a checkout, site-packages when installed (sins_fmu.locations)

#: model class name (= FMU file name and modelIdentifier) -> slave script
SLAVES = {
    "Trajectory": SRC / "trajectory_fmu" / "trajectory_slave.py",
    "Imu": SRC / "imu_fmu" / "imu_slave.py",
    "Ins": SRC / "ins_fmu" / "ins_slave.py",
    "ImuPlayback": SRC / "imu_fmu" / "playback_slave.py",  # recorded data in place of Imu
}
#: model class name -> the module(s) next to the slave script that define the model class. Each
#: has a name of its own (pythonfmu's FMUs share sys.modules); not covered by the bundle hash.
MODELS = {
    "Trajectory": (SRC / "trajectory_fmu" / "trajectory_model.py",),
    "Imu": (SRC / "imu_fmu" / "imu_model.py",),
    "Ins": (SRC / "ins_fmu" / "ins_model.py",),
    # with its default record, a resource of the FMU (imu_fmu.playback_default)
    "ImuPlayback": (SRC / "imu_fmu" / "playback_model.py", SRC / "imu_fmu" / "playback_default.csv"),
}
PACKAGES = (SRC / "sins_core", SRC / "fmu_adapter", SRC / "sins_compat")

log = logging.getLogger(__name__)


def _ensure_src_on_path():
    if str(SRC) not in sys.path:  # src/ is not an installed package (the slaves import from it)
        sys.path.insert(0, str(SRC))


class BuildError(RuntimeError):
    """An FMU could not be built or does not validate."""


def _files(paths: Iterable[Path]):
    for p in paths:
        p = Path(p)
        if p.is_dir():
            yield from (f for f in p.rglob("*") if f.is_file() and "__pycache__" not in f.parts)
        else:
            yield p


def _needs_build(fmu: Path, sources: Iterable[Path]) -> bool:
    if not fmu.exists():
        return True
    built = fmu.stat().st_mtime
    return any(f.stat().st_mtime > built for f in _files(sources))


@contextlib.contextmanager
def _isolated_imports(extra_path: list, module_names: list, packages: list):
    """Let the builder import the slave (it imports it into this process), then undo: restore
    sys.path and drop the slave, the id module and the bundled packages if the build imported
    them, so that a later in-process FMU instance imports them from its own resources folder and
    a rebuild does not reuse a stale module."""
    saved_path, before = list(sys.path), set(sys.modules)
    for name in module_names:
        sys.modules.pop(name, None)
    sys.path[:0] = [str(p) for p in extra_path if str(p) not in sys.path]
    try:
        yield
    finally:
        sys.path[:] = saved_path
        for name in module_names:
            sys.modules.pop(name, None)
        for name in set(sys.modules) - before:
            if name.split(".")[0] in packages:
                del sys.modules[name]


def default_dest() -> Path:
    """``fmus/`` of the checkout, else of the working directory (sins_fmu.locations)."""
    return default_root() / "fmus"


def build_fmu(script, name: str, dest=None, packages: Iterable = PACKAGES,
              force: bool = False, modules: Optional[Iterable] = None) -> Path:
    """Build ``dest/<name>.fmu`` from ``script`` (whose model class must be ``name``), bundling the
    package directories ``packages``, the single-file ``modules`` the script imports (default:
    ``MODELS[name]``, none for other names) and ``<name.lower()>_bundle_id.py``; return its path."""
    _ensure_src_on_path()



    script, dest = Path(script).resolve(), Path(dest if dest is not None else default_dest())
    packages = [Path(p).resolve() for p in packages]
    modules = [Path(m).resolve() for m in (MODELS.get(name, ()) if modules is None else modules)]
    fmu = dest / f"{name}.fmu"
    for p in [script, *packages, *modules]:
        if not p.exists():
            raise BuildError(f"{name}: missing source {p}")
    if not force and not _needs_build(fmu, [script, *packages, *modules, Path(__file__), *_archive_sources()]):
        log.info("%s is up to date", fmu)
        return fmu

    id_module = f"{name.lower()}_bundle_id"
    if id_module not in script.read_text():  # else the bundle check would silently be skipped
        raise BuildError(f"{name}: {script} must import {id_module} and call check_bundle(BUNDLE_HASH)")
    bundle.clear_cache()  # sources may have changed since this process hashed them
    with tempfile.TemporaryDirectory(prefix="sins_fmu_build_") as tmp:
        tmp = Path(tmp)
        staged = [shutil.copytree(p, tmp / "pkgs" / p.name,
                                  ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
                  for p in packages]
        digest = bundle.bundle_hash(staged)  # hash exactly what goes into the FMU
        id_file = tmp / "id" / f"{id_module}.py"
        id_file.parent.mkdir()
        id_file.write_text(bundle.bundle_id_source(digest, [p.name for p in packages]))

        # the builder imports the slave here: it needs the packages' parents, the model modules
        # and the id module
        extra = [id_file.parent, *{p.parent for p in packages}, *{m.parent for m in modules}]
        with _isolated_imports(extra, [script.stem, id_module, *(m.stem for m in modules)],
                               [p.name for p in packages]), \
                atomic_path(fmu, suffix=".fmu") as part:
            try:
                FmuBuilder.build_FMU(script, dest=part, project_files=[*staged, id_file, *modules])
            except Exception as e:
                raise BuildError(f"{name}: pythonfmu failed to build {script}: {e}") from e
            patch_binaries(part, name)
            _finish(part, name)
            md = read_model_description(str(part))
            if md.coSimulation.modelIdentifier != name:
                raise BuildError(f"{name}: {script} defines model class "
                                 f"{md.coSimulation.modelIdentifier!r}, expected {name!r}")
            problems = validate_fmu(str(part))
            if problems:
                raise BuildError(f"{name}: the FMU does not validate:\n  " + "\n  ".join(problems))
    log.info("built %s (bundle %s)", fmu, digest[:16])
    return fmu


def patch_binaries(fmu_path: Path, name: str) -> None:
    """Rewrite the FMU zip with pythonfmu's exit-time use-after-free removed from its x86-64
    Linux binary (sins_compat.pythonfmu_binary) and ``resources/fmu_guid.txt`` added (the GUID it was built
    with, so that a model description from another build is detected: pythonfmu itself ignores
    the GUID a host passes); every other entry is copied unchanged."""
    target = f"binaries/linux64/{name}.so"
    tmp = fmu_path.with_name(fmu_path.name + ".patch")
    with zipfile.ZipFile(fmu_path) as zin:
        guid = re.search(rb'\sguid="([^"]+)"', zin.read("modelDescription.xml"))
        if guid is None:
            raise BuildError(f"{name}: modelDescription.xml has no guid")
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
            zout.writestr(f"resources/{GUID_FILE}", guid.group(1).decode() + "\n")
            for info in zin.infolist():
                data = zin.read(info)
                if info.filename == target:
                    try:
                        data = fix_exit_use_after_free(data)
                    except (PatchError, UnsupportedVersion) as e:
                        raise BuildError(f"{name}: cannot patch {target}: {e}") from e
                zout.writestr(info, data)
    tmp.replace(fmu_path)


def _archive_sources() -> list:
    """The build's own files that shape the archive beyond pythonfmu's (a change rebuilds)."""
    return [native.SOURCE, Path(native.__file__), Path(archive.__file__)]


def _finish(fmu_path: Path, name: str) -> None:
    """The bootstrap, documentation/, licenses/ and the provenance (:mod:`.archive`); a
    fallback to pythonfmu's binary is logged with its reason."""
    try:
        boot = archive.finish_archive(fmu_path, name)
    except archive.ArchiveError as e:
        raise BuildError(f"{name}: {e}") from e
    if boot.binary is None:
        log.warning("%s: no bootstrap (%s): the FMU carries pythonfmu's binary; hosts without Python "
                    "need the preload of host/ (host/README.md)", name, boot.reason)


def build_fmus(dest=None, only: Optional[Iterable[str]] = None,
               force: bool = False) -> dict:
    """Build the selected FMUs (default: all of ``SLAVES``; names are case-insensitive) into
    ``dest``; return ``{name: path}``."""
    by_lower = {n.lower(): n for n in SLAVES}
    names = list(SLAVES) if only is None else []
    for n in only or ():
        if n.lower() not in by_lower:
            raise BuildError(f"unknown FMU {n!r}; choose from {', '.join(SLAVES)}")
        names.append(by_lower[n.lower()])
    return {n: build_fmu(SLAVES[n], n, dest, PACKAGES, force) for n in names}
