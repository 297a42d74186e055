"""The options that several commands share, each declared once.

:func:`shared` returns a parent parser (``argparse`` ``parents=[...]``) holding the named ones:
``ssv``, ``set``, ``stop-time``, ``step``, ``out``, ``no-progress``, ``output-interval``.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def out_path(text: str) -> Path:
    """The ``type`` of every ``--out``: a path, never the empty text (``Path("")`` is the working
    folder, where a result would silently land beside the user's files)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("empty path: name the output (an empty one would write into "
                                         "the working folder)")
    return Path(text)


_OPTIONS = {
    "ssv": (("--ssv",), dict(action="extend", nargs="+", default=[], metavar="FILE", type=Path,
                             help="parameter set(s) with names Component.param, applied after "
                             "the SSD's bindings, in the order given (repeatable)")),
    "set": (("--set",), dict(action="extend", nargs="+", default=[], metavar="C.p=v",
                             dest="sets", help="parameter override(s), applied last, in order "
                             "(repeatable); the value is parsed by the variable's type")),
    "stop-time": (("--stop-time",), dict(type=float, default=None, metavar="T",
                                         help="stop time in s (default: the SSP's DefaultExperiment)")),
    "step": (("--step",), dict(type=float, default=None, metavar="H",
                               help="communication step in s (default: the SSD's, else 0.01)")),
    "out": (("--out",), dict(type=out_path, default=None, metavar="DIR",
                             help="output folder (default: results/<name>, or results/<name>-2, "
                             "-3, ... if that holds another run's results; docs/cli.md)")),
    "no-progress": (("--no-progress",), dict(action="store_true", help="no progress bar")),
    "output-interval": (("--output-interval",), dict(type=float, default=1.0, metavar="S",
                                                     help="recording interval in s "
                                                     "(default %(default)s)")),
}


def jobs_option(parser, default: int | None = 1) -> None:
    """``--jobs N`` (alias ``--workers``, batch's older name), the same in every command that runs
    in parallel: local worker processes; 1 runs in this process."""
    shown = "one per core" if default is None else str(default)
    parser.add_argument("--jobs", "--workers", type=int, default=default, metavar="N", dest="jobs",
                        help=f"local worker processes (default {shown}; 1: in this process)")


def shared(*names: str, **defaults) -> argparse.ArgumentParser:
    """A parent parser with the shared options ``names``; ``defaults`` overrides the default
    of an option by its ``dest`` (e.g. ``step=0.01``)."""
    parent = argparse.ArgumentParser(add_help=False)
    for name in names:
        flags, kwargs = _OPTIONS[name]
        dest = kwargs.get("dest", name.replace("-", "_"))
        if dest in defaults:
            kwargs = {**kwargs, "default": defaults.pop(dest)}
        parent.add_argument(*flags, **kwargs)
    if defaults:
        raise ValueError(f"defaults for options not asked for: {sorted(defaults)}")
    return parent
