"""Test hook of tests/fuzz/test_fuzz_record_signals.py: a child process with this folder on its
PYTHONPATH loads it at start-up (``sitecustomize``). When ``SINS_TEST_SIGNAL_AT`` names a point
of ``sins-fmu record``, the process stops there, prints ``@hook <point>`` on stderr and waits for
the signal the test sends; the signal then reaches the handler installed at that point, as if it
had arrived there. Points:

* ``imports``  while the command's modules are imported (at ``sins_fmu.cli.commands``);
* ``loading``  between the instantiation of the first and the second FMU;
* ``fmu-init`` inside the Imu FMU's initialization (its Python code, called by the FMU);
* ``stepping`` after step 50;
* ``fmu-step`` inside the Imu FMU's 50th doStep;
* ``writing``  after the record's file has been written, before it is in place;
* ``done``     after the command has returned, before the process exits.
"""

import importlib.abc
import os
import signal
import sys
import time

SIGNALS = (signal.SIGINT, signal.SIGTERM)


def wait_for_signal(point: str) -> None:
    """Print the marker and wait (at most 600 s) for SIGINT or SIGTERM; hand it to the handler
    that was installed here (a handler that raises raises here; SIG_DFL ends the process)."""
    got = []
    old = {s: signal.getsignal(s) for s in SIGNALS}

    def relay(signum, frame):
        for s, h in old.items():
            signal.signal(s, h)
        got.append(signum)
        h = old[signum]
        if callable(h):
            h(signum, frame)
        elif h in (signal.SIG_DFL, None):
            os.kill(os.getpid(), signum)

    for s in SIGNALS:
        signal.signal(s, relay)
    print(f"@hook {point}", file=sys.stderr, flush=True)
    deadline = time.monotonic() + 600.0
    while not got and time.monotonic() < deadline:
        time.sleep(0.05)   # a signal cuts the sleep short; this only bounds the latency


class _AtImport(importlib.abc.MetaPathFinder):
    def __init__(self, name):
        self.name = name

    def find_spec(self, fullname, path=None, target=None):
        if fullname == self.name:
            sys.meta_path.remove(self)
            wait_for_signal("imports")
        return None


def _after(owner, name, point, when=lambda *a, **k: True):
    real = getattr(owner, name)
    state = {"fired": False}

    def wrapped(*args, **kwargs):
        out = real(*args, **kwargs)
        if not state["fired"] and when(*args, **kwargs):
            state["fired"] = True
            wait_for_signal(point)
        return out
    setattr(owner, name, wrapped)


def install(point: str) -> None:
    if point == "imports":
        sys.meta_path.insert(0, _AtImport("sins_fmu.cli.commands"))
        return
    if point == "loading":
        from sins_fmu.cosim import fmi  # noqa: PLC0415 - only the point asked for is imported at start-up
        _after(fmi.Instance, "instantiate", point)
    elif point == "fmu-init":   # the FMUs use this process's sins_core (sins_fmu.navigation)
        from sins_core import imu  # noqa: PLC0415 - only the point asked for is imported at start-up
        _after(imu, "errors_from_parameters", point)
    elif point == "fmu-step":
        from sins_core import imu  # noqa: PLC0415 - only the point asked for is imported at start-up
        calls = {"n": 0}

        def fiftieth(*args, **kwargs):
            calls["n"] += 1
            return calls["n"] == 50
        _after(imu.ImuModel, "step_into", point, fiftieth)
    elif point == "stepping":
        from sins_fmu.cosim import master  # noqa: PLC0415 - only the point asked for is imported at start-up
        _after(master, "advance", point, lambda plan, t0, h, k0, k1: k0 >= 50)
    elif point == "writing":
        from sins_core import records  # noqa: PLC0415 - only the point asked for is imported at start-up
        _after(records, "write_npz", point)
    elif point == "done":
        import sins_fmu.cli as cli  # noqa: PLC0415 - only the point asked for is imported at start-up
        _after(cli, "run_command", point)
    else:
        raise SystemExit(f"SINS_TEST_SIGNAL_AT={point!r}: unknown point")


if os.environ.get("SINS_TEST_SIGNAL_AT"):
    install(os.environ["SINS_TEST_SIGNAL_AT"])
