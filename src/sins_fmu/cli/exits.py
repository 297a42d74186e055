"""Exit codes and error reporting of the ``sins-fmu`` command, in one place.

| code | meaning |
|---|---|
| 0   | ok |
| 2   | bad input (files, options, parameter values, an unwritable ``--out``): one line |
|     | ``sins-fmu: error: ...`` on stderr, nothing written |
| 3   | a simulation failed (the summary says ``"status": "failed"`` and why) |
| 130 | interrupted by Ctrl-C (SIGINT; 143 for SIGTERM); the summary says ``"status": "interrupted"`` |
"""

from __future__ import annotations

import argparse
import difflib
import os
import re
import sys
from pathlib import Path

from ..exceptions import InputError, SimulationError

PROG = "sins-fmu"
EXIT_OK, EXIT_INPUT, EXIT_SIMULATION, EXIT_INTERRUPTED = 0, 2, 3, 130


def report(message: str, code: int) -> int:
    """Print ``sins-fmu: error: <first line>`` (and the rest of a multi-line message, e.g. an
    FMU log) to stderr; return ``code``."""
    first, _, rest = str(message).partition("\n")
    print(f"{PROG}: error: {first}", file=sys.stderr)
    if rest:
        print(rest, file=sys.stderr)
    return code


class Parser(argparse.ArgumentParser):
    """argparse with the CLI's format and exit code for usage errors (one line, exit 2)."""

    def error(self, message):
        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if m:   # a near miss of a command or a choice: say which was meant
            choices = re.findall(r"'([^']*)'", m.group(2))
            close = difflib.get_close_matches(m.group(1), choices, n=1, cutoff=0.6)
            if close:
                message = f"{message}; did you mean {close[0]!r}?"
        raise SystemExit(report(f"{message} (see {self.prog} --help)", EXIT_INPUT))


def writable_dir(option: str, path) -> Path:
    """``path`` as an output folder, checked without creating anything: it is a folder or can
    be created below its nearest existing ancestor, which must be a writable folder; else an
    ``InputError`` naming the option and the path."""
    path = Path(path)
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        what = "is not a folder" if probe == path else f"cannot be created: {probe} is not a folder"
        raise InputError(f"{option} {path}: {what}")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: cannot write into {probe} (permission denied)")
    return path


def writable_file(option: str, path) -> Path:
    """``path`` as an output file: not a folder, and its folder passes :func:`writable_dir`."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{option} {path}: is a folder, expected a file")
    writable_dir(option, path.parent)
    return path


def run_command(func, args) -> int:
    """Run ``func(args)``; return its exit code, or report the kit's errors and return theirs."""
    try:
        return func(args)
    except InputError as e:
        return report(str(e) or type(e).__name__, EXIT_INPUT)
    except SimulationError as e:
        return report(f"simulation failed at t = {e.t!r} s: {e.message}", EXIT_SIMULATION)
    except OSError as e:  # a file the kit could not read or write: name it, no traceback
        where = f"{e.filename}: " if e.filename else ""
        return report(f"{where}{e.strerror or e}", EXIT_INPUT)
    except KeyboardInterrupt as e:  # a run's Interrupted says when, and which signal (128 + its number)
        return report(str(e) or "interrupted", 128 + getattr(e, "signum", EXIT_INTERRUPTED - 128))
