"""Fuzz family "signals in record": SIGINT, SIGTERM and SIGKILL at each point of a real
``python -m sins_fmu record`` (while its modules are imported, while the FMUs are loaded, inside
an FMU's initialization, between steps, inside an FMU's doStep, while the record is written,
after the command has returned).

The child stops at the point (tests/fuzz/record_signal_hook/sitecustomize.py, selected by the
environment variable ``SINS_TEST_SIGNAL_AT``) and prints ``@hook <point>``; the test sends the
signal when it reads that line, so the signal lands exactly there, at any machine speed. Then:
SIGINT exits 130, SIGTERM 143, with one line ``sins-fmu: error: interrupted ...`` and no
traceback; nothing at --out or beside it unless the record is complete (then the record and its
``.ins.ssv`` are both there and whole); no temporary file or folder left. After SIGKILL the next
``record`` of the same --out removes what the killed one left.
"""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from repo_paths import ROOT
from sins_core import records
from sins_fmu import cli

HOOK = Path(__file__).resolve().parent / "record_signal_hook"
POINTS = ("imports", "loading", "fmu-init", "stepping", "fmu-step", "writing", "done")
STOP = 1.0          # s of the loop scenario: 101 rows
TIMEOUT = 600.0     # a safety net only: a record of 1 s takes a few seconds


def _start(ssp, out, tmp, point):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HOOK), str(ROOT / "src")]),
           "TMPDIR": str(tmp), "SINS_TEST_SIGNAL_AT": point}
    return subprocess.Popen([sys.executable, "-m", "sins_fmu", "record", str(ssp), "--out", str(out),
                             "--stop-time", str(STOP), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_for_hook(p, point):
    """Read the child's stderr up to its ``@hook <point>`` line (the lines before it returned)."""
    sel = selectors.DefaultSelector()
    sel.register(p.stderr, selectors.EVENT_READ)
    deadline = time.monotonic() + TIMEOUT
    before = []
    while time.monotonic() < deadline:
        if not sel.select(timeout=deadline - time.monotonic()):
            break
        line = p.stderr.readline()
        if not line:   # the child ended before the point
            break
        if line.strip() == f"@hook {point}":
            return before
        before.append(line)
    p.kill()
    raise AssertionError(f"no @hook {point} line; stderr: {''.join(before)}{p.stderr.read()}")


def _left_beside(folder: Path) -> list:
    return sorted(q.name for q in folder.iterdir())


@pytest.mark.parametrize("point", POINTS)
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_in_record(real_ssp, tmp_path, sig, code, point):
    out_dir, tmp = tmp_path / "out", tmp_path / "tmp"
    out_dir.mkdir()
    tmp.mkdir()
    (out_dir / "mine.txt").write_text("a user's file\n")
    out = out_dir / "rec.npz"
    p = _start(real_ssp / "ssp" / "loop.ssp", out, tmp, point)
    before = _wait_for_hook(p, point)
    p.send_signal(sig)
    stdout, stderr = p.communicate(timeout=TIMEOUT)
    err = "".join(before) + stderr
    assert p.returncode == code, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"sins-fmu: error: interrupted by {sig.name}"), err
    assert list(tmp.iterdir()) == []                      # no temporary folder left
    if point == "done":   # the record was complete before the signal: it stays, whole
        assert _left_beside(out_dir) == ["mine.txt", "rec.ins.ssv", "rec.npz"]
        assert len(records.read_record(out).t) == round(STOP / 0.01) + 1
        assert "rec.npz" in stdout
    else:                 # nothing at --out, nothing beside it, no temporary file
        assert _left_beside(out_dir) == ["mine.txt"], stdout
        assert stdout == ""
    assert (out_dir / "mine.txt").read_text() == "a user's file\n"


@pytest.mark.parametrize("point", ["stepping", "writing"])
def test_sigkill_in_record_is_cleaned_by_the_next_record(real_ssp, tmp_path, point, monkeypatch, capsys):
    """SIGKILL cannot be handled: the killed record leaves its extracted SSP in TMPDIR and, while
    writing, its temporary record beside --out; the next record of the same --out (with the same
    TMPDIR) removes both, writes the record, and leaves nothing else."""
    out_dir, tmp = tmp_path / "out", tmp_path / "tmp"
    out_dir.mkdir()
    tmp.mkdir()
    out = out_dir / "rec.npz"
    p = _start(real_ssp / "ssp" / "loop.ssp", out, tmp, point)
    _wait_for_hook(p, point)
    p.send_signal(signal.SIGKILL)
    assert p.wait(timeout=TIMEOUT) == -signal.SIGKILL
    assert list(tmp.glob("sins_ssp_*"))                   # what a SIGKILL leaves behind
    if point == "writing":
        assert [q.name for q in out_dir.iterdir() if q.name.startswith(".rec.npz.")]
    assert not out.exists() and not (out_dir / "rec.ins.ssv").exists()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    assert cli.main(["record", str(real_ssp / "ssp" / "loop.ssp"), "--out", str(out), "--stop-time", str(STOP),
                     "--no-progress"]) == 0
    assert _left_beside(out_dir) == ["rec.ins.ssv", "rec.npz"]
    assert list(tmp.iterdir()) == []
    rec = records.read_record(out)
    assert np.array_equal(rec.t, 0.01 * np.arange(101))
