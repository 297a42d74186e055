"""Atomic file writing: write to a temporary file in the target directory, then rename.

A reader never sees a half-written file: either the old file (or none) or the complete new one.
:func:`staging_dir` is the same for outputs made of several files or written by a library that
makes its own temporaries (a record and its parameter set): a folder beside the target, its
contents renamed into place when complete, the folder removed whatever happens. Temporary files
and folders carry the writer's pid and start time; the next write of the same target removes
those of writers that have ended (a SIGKILL leaves them).
"""

from __future__ import annotations

import contextlib
import glob
import os
import shutil
import tempfile
from pathlib import Path

from . import tempdirs

#: where the commands write when no --out is given (docs/cli.md, "Output folders")
RESULTS_DIR = Path("results")


def default_output_dir(name: str, reuse=None, root=None) -> Path:
    """The output folder of a command without ``--out``: ``results/<name>``, or, if that holds
    anything, the first free ``results/<name>-2``, ``-3``, ...: a default folder never replaces
    another run's results. ``reuse(folder)``: True for a folder the command may go on in (a batch
    resumes its own runs there). ``name`` comes from the command line (an SSP's file name), never
    from a file's contents."""
    root = RESULTS_DIR if root is None else Path(root)
    base = root / name
    for k in range(1, 10_000):
        folder = base if k == 1 else root / f"{name}-{k}"
        if not folder.exists() or (folder.is_dir() and not any(folder.iterdir())):
            return folder
        if reuse is not None and folder.is_dir() and reuse(folder):
            return folder
    raise ValueError(f"{root}: {name}-2 to {name}-9999 are all taken; give --out")


def contained(root, path) -> Path:
    """``path`` resolved, if it lies inside the resolved folder ``root`` (or is it); else
    ValueError. Every path derived from an archive's text goes through this before anything is
    read or written there (docs/hardening.md, "Trust model")."""
    root_r, path_r = Path(root).resolve(), Path(path).resolve()
    if path_r != root_r and root_r not in path_r.parents:
        raise ValueError(f"{path} leaves the folder {root}")
    return path_r


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _owner_tag() -> str:
    return f"{os.getpid()}-{tempdirs.start_time(os.getpid()) or 0}"


def sweep_stale_parts(path, suffix: str = ".part") -> list:
    """Remove the temporary files and staging folders of ``path``
    (``.<name>.<pid>-<start>.*<suffix>``) whose writer has ended: a SIGKILL leaves its half-written
    file, the next write of the same file removes it. Those of live writers are kept."""
    path = Path(path)
    removed = []
    for part in path.parent.glob(f".{glob.escape(path.name)}.*-*.*{suffix}"):
        owner = part.name[len(path.name) + 2:].split(".", 1)[0]
        pid, _, start = owner.partition("-")
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        if not tempdirs.process_alive(int(pid), "" if start == "0" else start):
            with contextlib.suppress(OSError):
                if part.is_dir() and not part.is_symlink():
                    shutil.rmtree(part)
                else:
                    part.unlink()
                removed.append(part)
    return removed


def new_part_file(path, suffix: str = ".part") -> tuple:
    """``(fd, path)`` of a new temporary file beside ``path`` named for this writer
    (``.<name>.<pid>-<start>.<random><suffix>``), after removing what killed writers left."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale_parts(path, suffix)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{_owner_tag()}.", suffix=suffix, dir=path.parent)
    return fd, Path(tmp)


@contextlib.contextmanager
def atomic_path(path, suffix: str = ".part"):
    """Yield a temporary path next to ``path``; rename it to ``path`` if the block succeeds.

    On an exception the temporary file is removed and ``path`` is left untouched. The temporary
    name carries the writer's pid and start time, so a later write of ``path`` removes what a
    killed writer left (:func:`sweep_stale_parts`).
    """
    fd, tmp = new_part_file(path, suffix)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the file the usual mode
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


@contextlib.contextmanager
def staging_dir(path, suffix: str = ".part"):
    """Yield a new folder beside ``path`` named for this writer (``.<name>.<pid>-<start>.<random>
    <suffix>``, after removing what killed writers left); the caller writes the output into it and
    renames it into place (same file system: atomic). The folder and whatever is still in it are
    removed at the end of the block, also on an exception or an interrupt."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale_parts(path, suffix)
    folder = Path(tempfile.mkdtemp(prefix=f".{path.name}.{_owner_tag()}.", suffix=suffix, dir=path.parent))
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    return Path(path)


def atomic_write_text(path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically and return the path."""
    return atomic_write_bytes(path, text.encode(encoding))
