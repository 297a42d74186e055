"""The documentation's commands for the installed kit: the blocks marked ``<!-- doc-test: installed
-->`` (README's "Install elsewhere": ``sins-fmu build --out ~/sins``, a run of the SSP it built,
``imu-spec show`` of a preset it wrote) run from a wheel of the repository installed into a fresh
venv, in an empty working folder, with ``HOME`` a temporary folder (so ``~/sins`` lands there).

The wheel is tests/cli/test_install.py's ``wheel`` fixture (sdist, then the wheel from it), and the
install is its approach: the wheel alone with pip, the dependencies this environment's through a
``.pth`` line, so that the test is about our package and needs no registry. ``pip install .`` of
the block is that install; the run is shortened as in test_docs_run.py (``INSTALLED_SHORTER``)."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from doc_blocks import Rule, all_blocks, apply_rules

from repo_paths import ROOT

_spec = importlib.util.spec_from_file_location("_test_install_fixtures", ROOT / "tests" / "cli" / "test_install.py")
_install = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_install)
wheel = _install.wheel  # the fixture: python -m build of the repository

TIMEOUT_S = 900  # a safety net only: the block takes ~15 s
INSTALLED_BLOCKS = [b for b in all_blocks() if b.marker == "installed"]
INSTALLED_SHORTER = (
    Rule(r"^pip install \.(\s|$)", line="", why="the fixture installed the repository's wheel into a fresh venv"),
    Rule(r"^sins-fmu run ", options=(("--stop-time", "60"),), why="the 2500 s loop: its first 60 s"),
)


@pytest.fixture(scope="module")
def kit(wheel, tmp_path_factory):
    """``(environment, working folder, python)``: a fresh venv with the wheel installed, its ``bin`` first
    on ``PATH``, ``HOME`` an empty temporary folder (the cache folder the user's), no ``PYTHONPATH``."""
    root = tmp_path_factory.mktemp("installed")
    venv, home, work = root / "venv", root / "home", root / "work"
    home.mkdir()
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    # a venv without pip of its own (ensurepip takes ~10 s): this environment's pip installs into it
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=300)
    py = venv / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--quiet", "--no-deps",
                    "--no-index", str(wheel)], check=True, timeout=300, env=env)
    purelib = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                  capture_output=True, text=True, check=True).stdout.strip())
    (purelib / "zz_test_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    # HOME is new, the caches are the user's (numba's compiled kernels: a minute to compile again)
    env.setdefault("XDG_CACHE_HOME", str(Path.home() / ".cache"))
    env.update(PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}", HOME=str(home))
    return env, work, py


@pytest.mark.slow
@pytest.mark.parametrize("block", INSTALLED_BLOCKS, ids=[b.id for b in INSTALLED_BLOCKS])
def test_installed_block_runs(block, kit):
    env, work, py = kit
    text, _ = apply_rules(block.commands(), INSTALLED_SHORTER)
    if block.kind == "shell":
        cmd = ["bash", "-e", "-o", "pipefail", "-c", text]
    else:
        cmd = [str(py), "-c", text]
    p = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=TIMEOUT_S,
                       stdin=subprocess.DEVNULL)
    assert p.returncode == 0, f"{block.id} exit {p.returncode}\n--- ran:\n{text}--- output (tail):\n" + \
        p.stdout[-3000:] + p.stderr[-4000:]
    where = subprocess.run([str(py), "-c", "import sins_fmu; print(sins_fmu.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True, check=True).stdout
    assert not Path(where.strip()).is_relative_to(ROOT), where  # the installed package, not the checkout's
    assert {p.name for p in work.iterdir()} <= {"results"}, sorted(work.iterdir())


def test_the_docs_mark_the_installed_kit_and_the_rules_apply():
    """At least the README's build --out, a run of the built SSP and imu-spec show of a preset."""
    text = "".join(b.commands() for b in INSTALLED_BLOCKS)
    for command in (r"^sins-fmu build --out \S+", r"^sins-fmu run \S+\.ssp", r"^sins-fmu imu-spec show \S+/ssp/imu/"):
        assert re.search(command, text, re.M), command
    _, used = apply_rules(text, INSTALLED_SHORTER)
    assert all(r in used for r in INSTALLED_SHORTER), [r.match for r in INSTALLED_SHORTER if r not in used]
