"""The kit works installed, not only in its checkout: a wheel built from the sdist, installed
(non-editable) into a fresh virtual environment, builds its FMUs and SSPs into an empty folder
and runs the loop from another empty folder; the wheel holds every source file."""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from repo_paths import ROOT


def _sources(root: Path) -> set:
    """Every file the wheel must hold: the Python and C sources under src/, the shipped SSD/SSV with
    the presets, and the real records of data/psins."""
    src = {p.relative_to(root / "src").as_posix() for p in (root / "src").rglob("*")
           if p.suffix in (".py", ".c")
           and "__pycache__" not in p.parts and ".egg-info" not in p.as_posix()}
    ssp = {f"sins_fmu/ssp_files/{p.relative_to(root / 'ssp').as_posix()}"
           for p in [*(root / "ssp").glob("*.ss[dv]"), *(root / "ssp").glob("imu/*.ssv")]}
    records = {f"sins_fmu/psins_data/{p.name}" for p in (root / "data" / "psins").iterdir() if p.is_file()}
    return src | ssp | records


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """sdist -> wheel with ``python -m build`` (the wheel is built from the unpacked sdist)."""
    out = tmp_path_factory.mktemp("dist")
    egg_info = ROOT / "src" / "sins_fmu.egg-info"     # setuptools writes it while making the sdist
    had_egg_info = egg_info.exists()
    p = subprocess.run([sys.executable, "-m", "build", "--outdir", str(out), str(ROOT)],
                       capture_output=True, text=True, timeout=600)
    if not had_egg_info:
        shutil.rmtree(egg_info, ignore_errors=True)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    wheels = list(out.glob("*.whl"))
    assert len(wheels) == 1 and list(out.glob("*.tar.gz")), sorted(out.iterdir())
    return wheels[0]


def test_wheel_holds_every_source_file(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = sorted(_sources(ROOT) - names)
    assert not missing, missing


def test_wheel_version_and_licence_are_the_packages(wheel):
    """One version (``sins_fmu.__version__``) and one licence text (``LICENSE``) for the wheel's
    metadata and the package."""
    import sins_fmu  # noqa: PLC0415 - the checkout's package, after conftest put src/ first

    z = zipfile.ZipFile(wheel)
    meta = next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))
    assert f"Version: {sins_fmu.__version__}" in z.read(meta).decode().splitlines()
    lic = [n for n in z.namelist() if ".dist-info/licenses/" in n]
    assert [z.read(n).decode() for n in lic] == [(ROOT / "LICENSE").read_text()]


def test_installed_kit_builds_and_runs_from_empty_folders(wheel, tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    py = venv / "bin" / "python"
    purelib = Path(subprocess.run([str(py), "-c", "import sysconfig; "
                                   "print(sysconfig.get_paths()['purelib'])"],
                                  capture_output=True, text=True, check=True).stdout.strip())
    # the wheel goes in with pip (no dependencies); the dependencies are this environment's,
    # appended after the new environment's own site-packages: the test is about our package,
    # not about PyPI. A .pth line adds a plain folder, so this environment's editable install
    # of the checkout (a .pth of its own there) is not processed.
    here = sysconfig.get_paths()["purelib"]
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--no-deps", "--no-index",
                    str(wheel)], check=True, timeout=300, env=env)
    (purelib / "zz_test_dependencies.pth").write_text(here + "\n")
    build_dir, work = tmp_path / "kit", tmp_path / "work"
    build_dir.mkdir()
    work.mkdir()

    where = subprocess.run([str(py), "-c", "import sins_fmu, sins_core; "
                            "print(sins_fmu.__file__); print(sins_core.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True)
    assert where.returncode == 0, where.stderr[-3000:]
    for line in where.stdout.split():
        assert Path(line).is_relative_to(purelib), where.stdout   # not the checkout's sources

    sins = [str(venv / "bin" / "sins-fmu")]                # the installed console script
    b = subprocess.run(sins + ["build", "--out", str(build_dir)], cwd=work, env=env,
                       capture_output=True, text=True, timeout=900)
    assert b.returncode == 0, b.stdout[-3000:] + b.stderr[-3000:]
    for name in ("Trajectory", "Imu", "Ins", "ImuPlayback"):
        assert (build_dir / "fmus" / f"{name}.fmu").is_file()
    shipped = {p.name for p in (ROOT / "ssp").glob("*.ss[dv]")}
    assert shipped <= {p.name for p in (build_dir / "ssp").iterdir()}
    for name in ("loop", "pole_crossing", "playback"):
        assert (build_dir / "ssp" / f"{name}.ssp").is_file()
    # the sensor presets and the real records the docs use, with their licence
    presets = {p.name for p in (ROOT / "ssp" / "imu").glob("*.ssv")}
    assert presets and presets == {p.name for p in (build_dir / "ssp" / "imu").glob("*.ssv")}
    for name in ("lasergyro.imu", "transfer_align_fog_mems.mat", "LICENSE", "README.md"):
        assert (build_dir / "data" / "psins" / name).read_bytes() == (ROOT / "data" / "psins" / name).read_bytes()
    assert not list(work.iterdir())                     # nothing written where it ran
    shown = subprocess.run(sins + ["imu-spec", "show", str(build_dir / "ssp" / "imu" / "adis16405.ssv")], cwd=work,
                           env=env, capture_output=True, text=True, timeout=600)
    assert shown.returncode == 0 and "ARW" in shown.stdout, shown.stdout + shown.stderr

    r = subprocess.run(sins + ["run", str(build_dir / "ssp" / "loop.ssp"), "--ssv",
                               str(build_dir / "ssp" / "ideal_sensors.ssv"), "--stop-time", "5",
                               "--no-progress", "--no-plots", "--out", "res"],
                       cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    s = json.loads((work / "res" / "summary.json").read_text())
    assert s["status"] == "ok" and s["steps"] == 500
    # ideal sensors, exact initial conditions, 5 s of alignment: the errors are rounding-level
    assert abs(s["max_abs"]["horizontal_m"]) < 1e-6 and abs(s["max_abs"]["pitch_deg"]) < 1e-9
