"""``--out ''`` is refused by every command that writes (an empty path is the working folder,
where results would land among the user's files), with one line and nothing written."""

from __future__ import annotations

import subprocess
import sys

import pytest

from repo_paths import ROOT
from sins_fmu import navigation
from sins_fmu.exceptions import InputError

COMMANDS = [
    ["run", "ssp/loop.ssp"],
    ["record", "ssp/loop.ssp", "--stop-time", "1"],
    ["montecarlo", "ssp/loop.ssp", "--seeds", "1"],
    ["batch", "ssp/loop.ssp", "--seeds", "1"],
    ["budget", "loop"],
    ["build"],
    ["allan", "fit", "data/psins/lasergyro.imu"],
    ["allan", "synth", "--duration", "10"],
    ["imu-spec", "make", "--arw", "0.1"],
]


@pytest.mark.parametrize("argv", COMMANDS, ids=lambda a: " ".join(a[:2]))
def test_empty_out_is_refused(tmp_path, argv):
    argv = [str(ROOT / a) if a.startswith(("ssp/", "data/")) else a for a in argv]
    r = subprocess.run([sys.executable, "-m", "sins_fmu", *argv, "--out", ""], cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "--out" in lines[0] and "empty" in lines[0], r.stderr
    assert list(tmp_path.iterdir()) == []


def test_empty_out_dir_is_refused_from_python(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match="out_dir is empty"):
        navigation.run(ROOT / "ssp" / "loop.ssp", out_dir="", stop_time=1.0)
    assert list(tmp_path.iterdir()) == []
