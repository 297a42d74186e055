"""The ``sins-fmu`` command: one parser, one sub-command per job, exit codes in :mod:`.exits`.

``build``, ``run``, ``record``, ``montecarlo``: :mod:`.commands`; ``budget``: :mod:`.budget`;
``batch``: :mod:`.batch`; ``allan``: :mod:`.allan`; ``imu-spec``: :mod:`.imu_spec`. Each
sub-parser names the function that runs it (``set_defaults(func=...)``); the shared options are
declared once (:mod:`.options`).

Signals. Importing this package is cheap: the sub-command modules (NumPy, fmpy, ...: seconds)
are imported by :func:`main` after it has turned SIGINT and SIGTERM into a flag, so a Ctrl-C
while the command starts ends it with one line and exit code 130 (143 for SIGTERM), never a
traceback. Then SIGTERM ends any command like Ctrl-C (a run or a record inside it stops as
interrupted, exit 143). As the process's own command (``argv`` None: the ``sins-fmu`` script,
``python -m sins_fmu``) a signal that arrives once the command has returned is ignored: the exit
code is the command's.
"""

from __future__ import annotations

import importlib
import signal
import sys
import threading

from . import catalog
from .exits import EXIT_INPUT, EXIT_OK, EXIT_SIMULATION, PROG, Parser, report, run_command

__all__ = ["main", "EXIT_OK", "EXIT_INPUT", "EXIT_SIMULATION"]

_SUBCOMMANDS = ("allan", "batch", "budget", "commands", "imu_spec")


def __getattr__(name):  # ``cli.commands`` etc. without importing them with the package
    if name in _SUBCOMMANDS:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _chosen(argv) -> str | None:
    """The command named on the command line (its first word that is not an option)."""
    words = sys.argv[1:] if argv is None else list(argv)
    return next((w for w in words if not w.startswith("-")), None)


def _parser(argv=None) -> Parser:
    """The parser: the named command's full sub-parser (its module imported now, after main's
    signal handling), every other command as its name and help only (catalog), so that
    ``--help`` and a mistyped command line import none of the machinery."""
    from .. import __version__  # noqa: PLC0415 - light: the package imports nothing heavy

    p = Parser(prog=PROG, description="Strapdown INS co-simulation: build and run the "
               "Trajectory/Imu/Ins FMUs as an SSP.",
               epilog="sins-fmu COMMAND --help describes a command, with an example.")
    p.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    chosen = catalog.COMMANDS.get(_chosen(argv))
    for name, c in catalog.COMMANDS.items():
        if chosen is not None and c.module == chosen.module:
            if name == next(n for n, k in catalog.COMMANDS.items() if k.module == c.module):
                importlib.import_module(f"{__name__}.{c.module}").add_parsers(sub)
        else:
            sub.add_parser(name, help=c.help)
    return p


class Terminated(KeyboardInterrupt):
    """SIGTERM outside a run, raised like Ctrl-C so that the finally blocks remove temporary
    folders; ``signum`` for the exit code (128 + the signal's number)."""

    signum = signal.SIGTERM

    def __init__(self):
        super().__init__("interrupted by SIGTERM")


def _terminated(signum, frame):
    raise Terminated


class _Starting:
    """The signal handler while the command starts (imports, parsing): the first SIGINT or
    SIGTERM is kept in ``signum`` and ends the command once it has started; a second SIGINT
    raises KeyboardInterrupt at once."""

    def __init__(self):
        self.signum: int | None = None

    def __call__(self, signum, frame):
        if self.signum is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        if self.signum is None:
            self.signum = signum


def _interrupted(signum: int, when: str) -> int:
    return report(f"interrupted by {signal.Signals(signum).name} {when}", 128 + signum)


def main(argv=None) -> int:
    """``sins-fmu ...``: parse ``argv`` (default ``sys.argv[1:]``), run, return the exit code
    (module docstring: signals)."""
    if threading.current_thread() is not threading.main_thread():
        args = _parser(argv).parse_args(argv)
        return run_command(args.func, args)
    signals = (signal.SIGINT, signal.SIGTERM)
    old = {s: signal.getsignal(s) for s in signals}
    starting = _Starting()
    for s in signals:
        if old[s] is not signal.SIG_IGN:   # an ignored signal (a background job's SIGINT) stays so
            signal.signal(s, starting)
    try:
        try:
            args = _parser(argv).parse_args(argv)
        except KeyboardInterrupt:   # a second Ctrl-C while starting
            return _interrupted(signal.SIGINT, "while starting: nothing done")
        if starting.signum is not None:
            return _interrupted(starting.signum, "while starting: nothing done")
        sigint = old[signal.SIGINT]
        signal.signal(signal.SIGINT, sigint if sigint is not None else signal.default_int_handler)
        signal.signal(signal.SIGTERM, _terminated)
        code = None
        try:
            code = run_command(args.func, args)
        except KeyboardInterrupt as e:   # after the command's own handling, before it returned
            if code is None:
                signum = getattr(e, "signum", signal.SIGINT)
                code = report(str(e) or f"interrupted by {signal.Signals(signum).name}", 128 + signum)
        return code
    finally:
        for s in signals:
            if argv is None:     # the process's command: nothing after it changes the exit code
                signal.signal(s, signal.SIG_IGN)
            else:
                signal.signal(s, old[s] if old[s] is not None else signal.SIG_DFL)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
