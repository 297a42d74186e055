"""CLI: exit codes 0 / 2 / 3, one-line errors, nothing written on bad input."""

import json
import os
import subprocess
import sys

import pytest

from repo_paths import ROOT
from sins_fmu import cli, navigation, ssp
from sins_fmu.fmubuild import project


def run_cli(argv, capsys):
    try:
        code = cli.main(argv)
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def pole(real_ssp):
    return real_ssp / "ssp" / "pole_crossing.ssp"


def test_run_ok(pole, tmp_path, capsys):
    out = tmp_path / "res"
    code, stdout, err = run_cli(["run", str(pole), "--stop-time", "2", "--out", str(out),
                                 "--no-progress", "--set", "Ins.align_end_s=1.0"], capsys)
    assert code == 0, err
    assert {p.name for p in out.iterdir()} == {"result.csv", "summary.json", "errors.png",
                                               "errors_log.png"}
    s = json.loads((out / "summary.json").read_text())
    assert s["steps"] == 200 and s["stop_time_s"] == 2.0
    assert "navigation mode" in stdout and "horizontal_m" in stdout


def test_run_default_out_dir_is_results_scenario(pole, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(["run", str(pole), "--stop-time", "0.5", "--no-progress",
                            "--no-plots"], capsys)
    assert code == 0, err
    assert (tmp_path / "results" / "pole_crossing" / "summary.json").is_file()


@pytest.mark.parametrize("extra, words", [
    (["--set", "Foo.bar=1"], ["unknown component 'Foo'"]),
    (["--set", "Ins.bogus=1"], ["no parameter 'bogus'"]),
    (["--set", "Ins.lat0_rad=nan"], ["Ins.lat0_rad=nan", "finite"]),
    (["--set", "Imu.seed=abc"], ["Imu.seed", "'abc'"]),
    (["--stop-time", "1.003"], ["whole number of steps"]),
    (["--output-interval", "0"], ["--output-interval"]),
    (["--ssv", "/nonexistent/x.ssv"], ["x.ssv", "no such file"]),
])
def test_bad_input_exit_2_one_line(pole, tmp_path, capsys, extra, words):
    out = tmp_path / "res"
    argv = ["run", str(pole), "--out", str(out), "--no-progress"]
    if "--stop-time" not in extra:
        argv += ["--stop-time", "1"]
    code, stdout, err = run_cli(argv + extra, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sins-fmu: error: ")
    for w in words:
        assert w in lines[0]
    assert not out.exists()


def test_missing_or_corrupt_ssp_exit_2(tmp_path, capsys):
    code, _, err = run_cli(["run", str(tmp_path / "nope.ssp")], capsys)
    assert code == 2 and err.startswith("sins-fmu: error: ") and "nope.ssp" in err
    bad = tmp_path / "bad.ssp"
    bad.write_bytes(b"PK\x03\x04 not really")
    code, _, err = run_cli(["run", str(bad), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "bad.ssp" in err and "zip" in err
    assert not (tmp_path / "o").exists()


def test_usage_error_exit_2(capsys):
    code, _, err = run_cli(["run"], capsys)
    assert code == 2 and err.startswith("sins-fmu: error: ") and len(err.splitlines()) == 1
    assert "sins-fmu run --help" in err
    code, _, err = run_cli(["fly"], capsys)
    assert code == 2 and len(err.splitlines()) == 1
    code, _, err = run_cli(["run", "x.ssp", "--stop-time", "soon"], capsys)
    assert code == 2 and "soon" in err


def test_several_values_per_option(pole, tmp_path, capsys):
    a = ssp.write_ssv(tmp_path / "a.ssv", {"Ins.align_end_s": 0.3})
    b = ssp.write_ssv(tmp_path / "b.ssv", {"Ins.align_end_s": 0.6})
    out = tmp_path / "res"
    code, _, err = run_cli(["run", str(pole), "--ssv", str(a), str(b), "--set",
                            "Imu.seed=5", "Ins.psi0_rad=0.0", "--stop-time", "1", "--out",
                            str(out), "--no-progress", "--no-plots"], capsys)
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())
    assert s["parameters"]["Ins.align_end_s"] == 0.6 and s["parameters"]["Imu.seed"] == 5
    nav = [e["t_s"] for e in s["events"] if e["what"].startswith("navigation mode")]
    assert len(nav) == 1 and 0.6 <= nav[0] <= 0.61


def test_simulation_failure_exit_3(stub_ssp, tmp_path, capsys, monkeypatch, fake_errors):
    real_run = navigation.run
    monkeypatch.setattr(navigation, "run", lambda *a, **k: real_run(*a, errors_module=fake_errors, **k))
    out = tmp_path / "res"
    code, _, err = run_cli(["run", str(stub_ssp), "--out", str(out), "--no-progress",
                            "--set", "Ins.fail_at_s=0.5"], capsys)
    assert code == 3
    first = err.splitlines()[0]
    assert first.startswith("sins-fmu: error: simulation failed at t = 0.49")
    assert "deliberate failure" in err  # the FMU's own message follows
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and "deliberate failure" in s["message"]


def test_build_command_calls_build_all(tmp_path, capsys, monkeypatch):
    seen = {}

    def fake_build_all(root=None, force=False):
        seen.update(root=root, force=force)
        return {"fmus": {"Ins": tmp_path / "Ins.fmu"}, "sources": [tmp_path / "loop.ssv"],
                "archives": {"loop": tmp_path / "loop.ssp"}}

    monkeypatch.setattr(project, "build_all", fake_build_all)   # imported by the command when it runs
    code, out, err = run_cli(["build", "--force", "--root", str(tmp_path)], capsys)
    assert code == 0, err
    assert seen == {"root": tmp_path, "force": True}
    assert "loop.ssp" in out


def test_python_dash_m(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    p = subprocess.run([sys.executable, "-m", "sins_fmu", "--help"], capture_output=True,
                       text=True, env=env, timeout=120)
    assert p.returncode == 0 and "run" in p.stdout and "build" in p.stdout
    p = subprocess.run([sys.executable, "-m", "sins_fmu", "run", str(tmp_path / "x.ssp")],
                       capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [f"sins-fmu: error: {tmp_path / 'x.ssp'}: no such "
                                             "SSP file"]


@pytest.mark.parametrize("command", [
    ["run", "{pole}", "--stop-time", "1", "--no-progress", "--out", "{out}"],
    ["build", "--out", "{out}"],
    ["montecarlo", "{pole}", "--seeds", "1", "--stop-time", "1", "--runner", "direct", "--out", "{out}"],
    ["batch", "{pole}", "--seeds", "1", "--stop-time", "1", "--runner", "direct", "--out", "{out}"],
    ["budget", "loop", "--stop-time", "1", "--out", "{out}"],
    ["allan", "fit", "{record}", "--no-plots", "--out", "{out}"],
    ["record", "{pole}", "--stop-time", "1", "--out", "{out}/rec.npz"],
])
@pytest.mark.parametrize("where", ["file", "below_file"])
def test_impossible_out_is_one_line_exit_2_naming_the_path(pole, tmp_path, capsys, command, where):
    """--out on (or below) a regular file: exit 2, one error line that names the path, nothing
    written."""
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder\n")
    out = blocker if where == "file" else blocker / "sub" / "dir"
    record = ROOT / "data" / "psins" / "lasergyro.imu"
    argv = [a.format(pole=pole, out=out, record=record) for a in command]
    code, stdout, err = run_cli(argv, capsys)
    assert code == 2, (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sins-fmu: error: ") and str(blocker) in lines[0], lines
    assert blocker.read_text() == "not a folder\n" and sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]
