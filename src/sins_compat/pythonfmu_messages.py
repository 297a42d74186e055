"""The text pythonfmu 0.7.0 puts around a Python exception in an FMU's log, taken off so that a
master can report the FMU's own reason on one line.

Read from pythonfmu 0.7.0's ``PySlaveInstance.cpp``: ``handle_py_exception`` logs
``"Fatal py exception encountered: [<what>] <C API function>\\n" + <the exception>``, where the
exception is its ``repr`` (``ImportError('...')``) or, for the kit's FMUs
(``fmu_adapter.base.FmuError``), its text prefixed with ``"<Model> '<instance>': "``. This module
imports nothing of pythonfmu: the master uses it on the messages it received.
"""

from __future__ import annotations

import re

_FATAL = re.compile(r"\s*Fatal py exception encountered: \[[^\]]*\][^\n]*(\n|$)")
_PREFIX = re.compile(r"^\w+ '[^']*': ")
_REPR = re.compile(r"(\w+)\((['\"])(.*)\2\)", re.S)


def reason(message: str) -> str:
    """The FMU's own reason in ``message``, on one line (``message`` itself, folded, if it is not
    one of pythonfmu's fatal reports)."""
    text = _FATAL.sub("", str(message), count=1).strip()
    text = _PREFIX.sub("", text)
    m = _REPR.fullmatch(text)
    if m:
        text = f"{m.group(1)}: {m.group(3)}"
    return " ".join(text.split())
