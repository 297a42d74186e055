"""One command line: the same options for the same things in every command, help with a
description and an example, --version, a light --help, and one output-folder policy."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from repo_paths import ROOT, SRC
from sins_fmu import __version__, cli
from sins_fmu.cli import catalog, commands
from sins_fmu.fileio import default_output_dir

HEAVY = ("numba", "scipy", "dask", "matplotlib")
LIGHT_COMMANDS = tuple(catalog.COMMANDS)


def _modules_after(argv: list) -> list:
    code = ("import sys\nfrom sins_fmu import cli\ntry:\n    cli.main(%r)\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in %r if m in sys.modules))" % (argv, HEAVY))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1].replace("'", '"'))


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["nosuch"], ["run"], ["run", "--bogus", "x.ssp"],
                                  ["allan", "fit", "--help"], ["imu-spec", "make", "--help"], ["imu-spec", "nosuch"]]
                         + [[c, "--help"] for c in LIGHT_COMMANDS], ids=" ".join)
def test_help_and_argument_errors_import_none_of_the_machinery(argv):
    assert _modules_after(argv) == []


def _help(name: str) -> str:
    p = cli._parser([name])
    sub = next(a for a in p._actions if a.dest == "command")
    return sub.choices[name].format_help()


@pytest.mark.parametrize("name", list(catalog.COMMANDS))
def test_every_command_has_a_description_and_an_example(name):
    text = _help(name)
    assert catalog.COMMANDS[name].description.split()[0] in text
    assert f"example:\n  {catalog.COMMANDS[name].example}\n" in text
    assert catalog.COMMANDS[name].example.startswith(f"sins-fmu {name}")


def _options(name: str) -> set:
    p = cli._parser([name])
    sub = next(a for a in p._actions if a.dest == "command").choices[name]
    return {o for a in sub._actions for o in a.option_strings}


@pytest.mark.parametrize("name", ["run", "record", "montecarlo", "batch", "budget"])
def test_ssv_wherever_set_is(name):
    assert {"--set", "--ssv"} <= _options(name)


@pytest.mark.parametrize("name", ["montecarlo", "batch", "budget"])
def test_jobs_everywhere_with_workers_as_its_alias(name):
    opts = _options(name)
    assert {"--jobs", "--workers"} <= opts
    p = cli._parser([name])
    base = {"montecarlo": [name, "x.ssp"], "batch": [name, "x.ssp"], "budget": [name, "loop"]}[name]
    assert p.parse_args(base + ["--workers", "3"]).jobs == p.parse_args(base + ["--jobs", "3"]).jobs == 3


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        cli._parser(["--version"]).parse_args(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"sins-fmu {__version__}"


def test_times_print_as_people_write_them():
    assert commands._seconds(2008.0900000000001) == "2008.09" and commands._seconds(0.01) == "0.01"
    assert commands._seconds(14000.0) == "14000"


def test_record_formats_of_the_parser_are_the_recorders():
    from sins_fmu.playback.recorder import RECORD_FORMATS  # noqa: PLC0415 - heavy; the parser must not need it

    assert commands.RECORD_FORMATS == RECORD_FORMATS


# --------------------------------------------------------------------------------------------
# one output-folder policy


def test_default_folder_is_numbered_never_reused(tmp_path):
    root = tmp_path / "results"
    assert default_output_dir("loop", root=root) == root / "loop"
    (root / "loop").mkdir(parents=True)
    assert default_output_dir("loop", root=root) == root / "loop"     # empty: nothing to lose
    (root / "loop" / "summary.json").write_text("{}")
    assert default_output_dir("loop", root=root) == root / "loop-2"
    (root / "loop-2").mkdir()
    (root / "loop-2" / "x").write_text("")
    assert default_output_dir("loop", root=root) == root / "loop-3"
    assert default_output_dir("loop", root=root, reuse=lambda f: f.name == "loop-2") == root / "loop-2"


def _cli(tmp_path, *argv):
    return subprocess.run([sys.executable, "-m", "sins_fmu", *argv], cwd=tmp_path, capture_output=True,
                          text=True, timeout=900)


def test_run_without_out_never_overwrites_an_earlier_run(real_ssp, tmp_path):
    loop = str(real_ssp / "ssp" / "loop.ssp")
    for k in range(2):
        r = _cli(tmp_path, "run", loop, "--stop-time", "1", "--no-plots", "--no-progress")
        assert r.returncode == 0, r.stderr
    assert (tmp_path / "results" / "loop" / "summary.json").is_file()
    assert (tmp_path / "results" / "loop-2" / "summary.json").is_file()
    assert "-> results/loop-2" in r.stdout


def test_montecarlo_default_folder_resumes_its_own_runs_and_numbers_others(real_ssp, tmp_path):
    loop = str(real_ssp / "ssp" / "loop.ssp")
    common = ["montecarlo", loop, "--runner", "direct", "--seeds", "2", "--no-progress"]
    a = _cli(tmp_path, *common, "--stop-time", "2")
    b = _cli(tmp_path, *common, "--stop-time", "2")                  # the same: resumes, nothing computed
    c = _cli(tmp_path, *common, "--stop-time", "3")                  # other settings: a new folder
    assert a.returncode == b.returncode == c.returncode == 0, (a.stderr, b.stderr, c.stderr)
    assert "-> results/mc_loop\n" in a.stdout and "-> results/mc_loop\n" in b.stdout
    assert "-> results/mc_loop-2\n" in c.stdout
    summary = json.loads((tmp_path / "results" / "mc_loop-2" / "mc_summary.json").read_text())
    assert summary["ok"] == 2


def test_explicit_out_with_other_settings_needs_force(real_ssp, tmp_path):
    loop = str(real_ssp / "ssp" / "loop.ssp")
    common = ["batch", loop, "--runner", "direct", "--seeds", "1", "--no-progress", "--out", "b", "--jobs", "1"]
    assert _cli(tmp_path, *common, "--stop-time", "2").returncode == 0
    r = _cli(tmp_path, *common, "--stop-time", "3")
    assert r.returncode == 2 and "--force" in r.stderr and "other settings" in r.stderr
    r = _cli(tmp_path, *common, "--stop-time", "3", "--force")
    assert r.returncode == 0, r.stderr
    task = json.loads((tmp_path / "b" / "runs" / "seed_1" / "task.json").read_text())
    assert task["stop_time"] == 3.0


def test_budget_default_folder_is_numbered(real_ssp, tmp_path):
    loop = str(real_ssp / "ssp" / "loop.ssp")
    args = ["budget", loop, "--sources", "accel_bias_x", "--stop-time", "2", "--step", "0.1"]
    assert _cli(tmp_path, *args).returncode == 0
    r = _cli(tmp_path, *args)
    assert r.returncode == 0 and "-> results/budget/loop-2" in r.stdout, r.stdout + r.stderr


def test_docs_cli_states_the_policy():
    text = (ROOT / "docs" / "cli.md").read_text()
    assert "## Output folders" in text and "results/<name>-2" in text


def test_allan_fit_default_folder_is_numbered(tmp_path):
    rec = str(ROOT / "data" / "psins" / "lasergyro.imu")
    args = ["allan", "fit", rec, "--t-end", "300", "--no-plots"]
    for _ in range(2):
        r = _cli(tmp_path, *args)
        assert r.returncode == 0, r.stderr
    assert (tmp_path / "results" / "allan" / "lasergyro" / "allan.json").is_file()
    assert (tmp_path / "results" / "allan" / "lasergyro-2" / "allan.json").is_file()
