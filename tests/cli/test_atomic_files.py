"""Output files are written atomically, and what a killed writer left beside one is removed by
the next write of the same file; a live writer's temporary file is never touched."""

import os
import signal
import subprocess
import sys

from repo_paths import SRC
from sins_fmu.cosim.results import CsvRecorder
from sins_fmu.fileio import atomic_write_text, staging_dir

WRITER = """
import os, signal, sys, time
sys.path.insert(0, {src!r})
from sins_fmu.fileio import new_part_file
fd, part = new_part_file({target!r})
os.write(fd, b"half of a file")
print(part, flush=True)
if {die}:
    os.kill(os.getpid(), signal.SIGKILL)
time.sleep(60)
"""


def _child(script: str, target, die: bool):
    """``script`` (WRITER, STAGER) in a child process; ``(process, the path it printed)``."""
    p = subprocess.Popen([sys.executable, "-c", script.format(src=str(SRC), target=str(target), die=die)],
                         stdout=subprocess.PIPE, text=True)
    return p, p.stdout.readline().strip()


def _writer(target, die: bool):
    return _child(WRITER, target, die)


def test_a_killed_writers_part_file_goes_with_the_next_write_a_live_ones_stays(tmp_path):
    target = tmp_path / "summary.json"
    live, live_part = _writer(target, die=False)
    killed, dead_part = _writer(target, die=True)
    assert killed.wait(timeout=60) == -signal.SIGKILL
    try:
        assert os.path.exists(dead_part) and os.path.exists(live_part)
        atomic_write_text(target, "{}\n")
        assert target.read_text() == "{}\n"
        assert not os.path.exists(dead_part)          # the killed writer's half file is gone
        assert os.path.exists(live_part)              # the running writer's is kept
    finally:
        live.send_signal(signal.SIGKILL)
        live.wait(timeout=60)
    # and the streamed result file sweeps the same way
    csv = tmp_path / "result.csv"
    killed, dead_part = _writer(csv, die=True)
    killed.wait(timeout=60)
    rec = CsvRecorder(csv, ["time", "x"])
    assert not os.path.exists(dead_part)
    rec.write([0.0, 1.0])
    rec.close()
    assert csv.read_text() == "time,x\n0.0,1.0\n"
    atomic_write_text(target, "{}\n")                # the other writer has been killed too
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.csv", "summary.json"]


STAGER = """
import os, signal, sys, time
sys.path.insert(0, {src!r})
from sins_fmu.fileio import staging_dir
with staging_dir({target!r}) as d:
    (d / "rec.npz").write_bytes(b"half of a record")
    print(d, flush=True)
    if {die}:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(60)
"""


def _stager(target, die: bool):
    return _child(STAGER, target, die)


def test_a_killed_writers_staging_folder_goes_with_the_next_one_a_live_ones_stays(tmp_path):
    """Staging folders (a record and its .ins.ssv are built in one) sweep like part files: the
    next staging folder of the same target removes a killed writer's, keeps a live writer's, and
    is itself removed when its block ends, also by an exception."""
    target = tmp_path / "rec.npz"
    live, live_dir = _stager(target, die=False)
    killed, dead_dir = _stager(target, die=True)
    assert killed.wait(timeout=60) == -signal.SIGKILL
    try:
        assert os.path.isdir(dead_dir) and os.path.isdir(live_dir)
        try:
            with staging_dir(target) as mine:
                assert not os.path.exists(dead_dir) and os.path.isdir(live_dir)
                (mine / "x").write_text("partial")
                raise OSError("the writer failed")
        except OSError:
            pass
        assert not mine.exists()
    finally:
        live.send_signal(signal.SIGKILL)
        live.wait(timeout=60)
    with staging_dir(target) as mine:           # the live writer has been killed too
        pass
    assert list(tmp_path.iterdir()) == []
