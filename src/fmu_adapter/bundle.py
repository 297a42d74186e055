"""Bundle identity: an FMU runs on the copy of ``sins_core``/``fmu_adapter``/``sins_compat`` it was
built with.

pythonfmu puts every FMU's ``resources`` folder on ``sys.path`` and imports the bundled packages by
name, so all FMUs of one process share ``sys.modules``: the second FMU silently runs on the
*first* FMU's ``sins_core``, ``fmu_adapter`` and ``sins_compat``. ``sins_fmu.fmubuild.build``
therefore writes into each FMU a module with a unique name (``<fmu>_bundle_id.py``, holding
``BUNDLE_HASH``), and each slave script
calls ``check_bundle(BUNDLE_HASH)`` at import; it recomputes the hash of the packages that are
*actually* imported and raises ``ImportError`` if they differ. pythonfmu turns that ImportError into a
failed ``fmi2Instantiate`` (NULL component, message logged as fmi2Fatal when logging is on).
The same check refuses a pythonfmu other than the one sins_compat's workarounds of its wrapper
were written for (``sins_compat.pythonfmu_wrapper.require_wrapper``), before any of them runs.

When the hashes match, the FMU's own copy is also appended to the shared packages' ``__path__``,
so that submodules the first FMU never imported are still found after the first FMU's folder
was deleted (fmpy.simulate_fmu removes its extraction folder after each run).

Slave header (the ``except`` branch is for running from the source tree, e.g. unit tests;
``check_bundle(None)`` inside an FMU's resources folder is an error)::

    from fmu_adapter import check_bundle
    try:
        from trajectory_bundle_id import BUNDLE_HASH
    except ImportError:
        BUNDLE_HASH = None            # not running from a built FMU: nothing to check
    check_bundle(BUNDLE_HASH)

Not covered: two different builds of the *same* FMU in one process share the slave module and
its id module by name, so the first-loaded one runs for both.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import sys
from pathlib import Path
from typing import Iterable, Optional

from sins_compat import pythonfmu_wrapper

#: packages every sins-fmu FMU bundles (and checks); sins_fmu.fmubuild.build.PACKAGES names the same
BUNDLED_PACKAGES = ("sins_core", "fmu_adapter", "sins_compat")
#: in an FMU's resources folder: the GUID it was built with (written by sins_fmu.fmubuild.build,
#: which names it sins_fmu.ssp.GUID_FILE); the build id of its serialized FMU states
BUILD_ID_FILE = "fmu_guid.txt"

_dir_cache: dict = {}  # directory -> [(relative path, sha256 of bytes)], computed once per process


def _dir_entries(package_dir: Path) -> list:
    key = str(package_dir.resolve())
    entries = _dir_cache.get(key)
    if entries is None:
        root = Path(key)
        entries = []
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
            for fn in filenames:
                if fn.endswith(".py"):
                    f = Path(dirpath, fn)
                    rel = root.name + "/" + f.relative_to(root).as_posix()  # e.g. "sins_core/earth.py"
                    entries.append((rel, hashlib.sha256(f.read_bytes()).hexdigest()))
        _dir_cache[key] = entries
    return entries


def bundle_hash(package_dirs: Iterable) -> str:
    """sha256 over the sorted relative paths and contents of all ``.py`` files of the given package
    directories (``__pycache__`` ignored). Paths are relative to each directory's parent, so the
    hash does not depend on where the packages live. Cached per directory for the process."""
    entries = sorted(e for d in package_dirs for e in _dir_entries(Path(d)))
    h = hashlib.sha256()
    for rel, digest in entries:
        h.update(f"{rel}\0{digest}\n".encode())
    return h.hexdigest()


def clear_cache() -> None:
    """Forget cached directory hashes (only needed when sources change inside one process)."""
    _dir_cache.clear()


def check_bundle(expected_hash: Optional[str], packages: Iterable[str] = BUNDLED_PACKAGES) -> None:
    """Raise ``ImportError`` unless the imported ``packages`` hash to ``expected_hash`` and the
    installed pythonfmu is the one sins_compat's workarounds of its wrapper were written for.

    ``expected_hash=None`` means "not running from a built FMU" and checks nothing, unless the
    calling module does sit in an FMU's resources folder (its id module failed to import).
    """
    if expected_hash is None:
        caller = sys._getframe(1).f_globals.get("__file__")
        if caller and pythonfmu_wrapper.in_fmu_resources(caller):
            raise ImportError(f"{caller} runs inside an FMU but has no bundle hash; "
                              f"rebuild all FMUs with sins_fmu.fmubuild.build")
        return
    packages = list(packages)
    mods = [importlib.import_module(name) for name in packages]
    dirs = [Path(mod.__file__).parent for mod in mods]
    actual = bundle_hash(dirs)
    if actual != expected_hash:
        gone = [str(d) for d in dirs if not d.is_dir()]
        raise ImportError(
            f"this FMU was built with core {expected_hash[:16]} but the process already loaded "
            f"core {actual[:16]} from {', '.join(str(d) for d in dirs)}"
            + (f" (no longer exists: {', '.join(gone)})" if gone else "")
            + "; rebuild all FMUs with the same sins-fmu version")
    pythonfmu_wrapper.require_wrapper()
    _add_own_copy_to_path(mods, packages, expected_hash)


def _add_own_copy_to_path(mods, packages, expected_hash):
    """Let the shared packages also find not-yet-imported submodules in *this* FMU's copy.

    The loaded copy may come from another FMU whose folder is gone by now (fmpy.simulate_fmu
    deletes its extraction folder after each run), and then e.g. ``from sins_core import ins``
    fails. While pythonfmu imports a slave, sys.path[0] is that FMU's resources folder; its copy
    is appended to the package ``__path__`` after checking it has the same content.
    """
    resources = pythonfmu_wrapper.importing_resources()
    if resources is None:
        return
    own = [Path(resources, name) for name in packages]
    missing = [(m, str(d)) for m, d in zip(mods, own)
               if hasattr(m, "__path__") and str(d) not in m.__path__]
    if missing and all(d.is_dir() for d in own) and bundle_hash(own) == expected_hash:
        for m, d in missing:
            m.__path__.append(d)


def bundle_id_source(expected_hash: str, packages: Iterable[str] = BUNDLED_PACKAGES) -> str:
    """Text of the ``<fmu>_bundle_id.py`` module that ``sins_fmu.fmubuild.build`` writes into an FMU."""
    return (
        '"""Generated by sins_fmu.fmubuild.build: content hash of the bundled packages (see fmu_adapter.bundle)."""\n'
        f"BUNDLE_HASH = {expected_hash!r}\n"
        f"BUNDLE_PACKAGES = {tuple(packages)!r}\n"
    )
