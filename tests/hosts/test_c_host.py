"""A non-Python host: host/sins_host.c, a plain-C FMI 2.0 co-simulation master,
loads the three FMUs of the built loop.ssp, connects and parameterises them as its SSD says and
steps them. FMUs built with the C bootstrap (sins_fmu.fmubuild.native) run in a clean environment
(``env -i``, nothing set); FMUs of the fallback build (pythonfmu's binary) get what they need from
host/pyembed.c (libsins_pyembed.so, preloaded: libpython, the interpreter started once) and
PYTHONHOME/PYTHONPATH (host/README.md). tests/hosts/test_strict_hosts.py has the strict modes.

* its final outputs equal our fmpy master's bit for bit (same Gauss-Seidel order and time grid),
  with one value per FMI call and with ``--batch`` (all connections of a pair in one call);
The soak tests (consecutive clean runs, 100 instantiate/free cycles without memory growth) run
once, with all four FMUs in the strict host under ``env -i`` (tests/hosts/test_strict_hosts.py).

Skipped only when there is no C compiler.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest

from repo_paths import ROOT
from sins_fmu import navigation
from sins_fmu.cosim.results import load_result
from sins_fmu.ssp import extract_zip_safely

HOST = ROOT / "host"
CC = os.environ.get("CC", "cc")


@pytest.fixture(scope="module")
def built():
    if shutil.which(CC) is None:
        pytest.skip(f"no C compiler ({CC!r} not found): the C host cannot be built")
    r = subprocess.run(["make", "-C", str(HOST), f"PY={sys.executable}", f"CC={CC}"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return HOST / "build" / "sins_host", HOST / "build" / "libsins_pyembed.so"


@pytest.fixture(scope="module")
def ssp_dir(real_ssp, tmp_path_factory):
    """loop.ssp extracted, each resources/X.fmu also extracted into resources/X."""
    d = tmp_path_factory.mktemp("c_host_ssp")
    extract_zip_safely(real_ssp / "ssp" / "loop.ssp", d)
    for f in (d / "resources").glob("*.fmu"):
        extract_zip_safely(f, f.with_suffix(""))
    return d


def host_env(preload: Path, ssp_dir: Path) -> dict:
    """What a non-Python host needs: nothing for FMUs with the bootstrap; else the preload
    library, the interpreter's prefix and the site-packages holding the FMUs' dependencies."""
    if all((d / "resources" / "python_interpreter.txt").is_file()
           for d in (ssp_dir / "resources").iterdir() if d.is_dir()):
        return {}
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "LD_PRELOAD"))}
    env.update(LD_PRELOAD=str(preload), PYTHONHOME=sys.base_prefix,
               PYTHONPATH=sysconfig.get_paths()["purelib"])
    return env


def run_host(built, ssp_dir, *args, timeout=120):
    exe, preload = built
    return subprocess.run([str(exe), *args, str(ssp_dir)], capture_output=True, text=True,
                          env=host_env(preload, ssp_dir), timeout=timeout)


@pytest.mark.parametrize("transfer", [(), ("--batch",)], ids=["one-value-per-call", "batch"])
def test_c_host_equals_our_master(built, ssp_dir, real_ssp, tmp_path, transfer):
    stop = 0.5
    r = run_host(built, ssp_dir, *transfer, "--stop", str(stop))
    assert r.returncode == 0, r.stderr[-3000:]
    values = {}
    for line in r.stdout.splitlines():
        name, _, v = line.partition(" = ")
        values[name] = float(v)
    out = tmp_path / "ours"
    navigation.run(real_ssp / "ssp" / "loop.ssp", stop_time=stop, out_dir=out, output_interval_s=stop,
                   progress=False, plots=False)
    ours = load_result(out / "result.csv")
    compared = 0
    for col in ours.dtype.names:
        if col in values:
            assert values[col] == float(ours[col][-1]), (col, values[col], ours[col][-1])
            compared += 1
    assert compared >= 40  # Trajectory and Ins outputs
    assert values["Ins.mode"] == 1 and np.isfinite(values["Ins.psi_rad"])
