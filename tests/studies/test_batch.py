"""sins-fmu batch on Dask (src/sins_fmu/studies/batch.py): local cluster and a separately started
scheduler + worker give the same numbers as montecarlo's serial runs in this process; resumption;
sweeps; interruption; errors.

Short runs (2 .. 10 s of the loop scenario) keep the whole file to about a minute.
"""
import json
import os
import platform
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from repo_paths import SRC
from sins_fmu import cli
from sins_fmu.fmubuild.build import build_fmus
from sins_fmu.fmubuild.project import build_all
from sins_fmu.ssp import write_ssv
from sins_fmu.studies import batch as B
from sins_fmu.studies import montecarlo as M

KEYS = M.ERROR_KEYS


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _serial(ssp, seeds, out, stop, runner="direct", sets=()) -> dict:
    """montecarlo's runs in this process, one after the other (``jobs=1``): {seed: summary}."""
    M.monte_carlo(ssp, seeds, out, stop_time=stop, sets=sets, jobs=1, runner=runner, progress=False,
                  output_interval_s=B.DEFAULT_OUTPUT_INTERVAL_S)
    return {k: json.loads((out / "runs" / f"seed_{k}" / "summary.json").read_text()) for k in seeds}


def _finals(out: Path, point: str = "") -> dict:
    base = out / "points" / point if point else out
    return {int(d.name.split("_")[1]): json.loads((d / "summary.json").read_text())["final"]
            for d in sorted((base / "runs").glob("seed_*"))}


@pytest.fixture(scope="module")
def loop_ssp(tmp_path_factory):
    """ssp/loop.ssp built here from FMUs built here from the current sources (not the shared
    fmus/ folder, which another test run of the same tree may rebuild meanwhile); conftest has
    imported this process's sins_core first (bundle check)."""
    root = tmp_path_factory.mktemp("batch_project")
    fmus = build_fmus(dest=root / "fmus", force=True)
    build_all(root=root, fmus=fmus)
    return root / "ssp" / "loop.ssp"


@pytest.fixture(scope="module")
def client():
    """One LocalCluster of 2 worker processes for the in-process batches (the CLI tests start
    their own): the batch's own cluster, ``B.dask_client(workers=2)``."""
    with B.dask_client(workers=2) as c:
        yield c


@pytest.fixture(scope="module")
def local_direct(loop_ssp, tmp_path_factory, client):
    out = tmp_path_factory.mktemp("batch") / "direct"
    s = B.batch(loop_ssp, [1, 2, 3], out, runner="direct", stop_time=10.0, progress=False, client=client)
    return out, s


@pytest.fixture(scope="module")
def local_fmu(loop_ssp, tmp_path_factory, client):
    out = tmp_path_factory.mktemp("batch") / "fmu"
    s = B.batch(loop_ssp, [1, 2], out, runner="fmu", stop_time=5.0, progress=False, client=client)
    return out, s


def test_sweep_points_product_and_names():
    pts = B.sweep_points(["Ins.align_end_s=100:300:3", "Imu.gyro_bias_x_radps=0:1e-7:2"])
    assert len(pts) == 6
    assert pts[0].name == "Ins.align_end_s=100+Imu.gyro_bias_x_radps=0"
    assert pts[-1].name == "Ins.align_end_s=300+Imu.gyro_bias_x_radps=1e-07"
    assert [dict(p.values)["Ins.align_end_s"] for p in pts] == [100.0, 100.0, 200.0, 200.0, 300.0, 300.0]
    assert B.parse_sweep("Ins.align_end_s=7:9:1") == ("Ins.align_end_s", [7.0])
    assert B.sweep_points([]) == [B.Point()]


def test_local_batch_equals_serial_montecarlo_direct(local_direct, loop_ssp, tmp_path):
    out, s = local_direct
    assert s["ok"] == s["runs"] == 3 and sorted(s["computed"]) == ["seed_1", "seed_2", "seed_3"]
    assert s["workers"] == 2
    finals = _finals(out)
    serial = _serial(loop_ssp, [1, 2, 3], tmp_path / "serial", 10.0)
    for k in (1, 2, 3):
        assert finals[k] == serial[k]["final"], k                     # bit for bit
        assert serial[k]["batch"]["worker"] == f"{platform.node()}:{os.getpid()}"   # really in-process
        h = np.load(out / "runs" / f"seed_{k}" / "errors.npz")
        ref = np.load(tmp_path / "serial" / "runs" / f"seed_{k}" / "errors.npz")
        assert np.array_equal(h["time"], ref["time"]) and np.array_equal(h["err_north_m"], ref["err_north_m"])
    # the aggregate is montecarlo's over the same runs
    agg = M.aggregate(serial, tmp_path / "agg", "loop", M.DEFAULT_PSI_STD_RAD, M.DEFAULT_TILT_STD_RAD)
    mine = json.loads((out / "mc_summary.json").read_text())
    assert mine["final"] == agg["final"] and mine["ok"] == 3
    assert (out / "mc_envelopes.png").is_file() and (out / "mc_table.md").is_file()
    top = json.loads((out / "batch_summary.json").read_text())
    assert top["points"][0]["final"] == agg["final"]


def test_fmu_runner_in_dask_workers_equals_serial_montecarlo(local_fmu, loop_ssp, tmp_path):
    out, s = local_fmu
    assert s["ok"] == s["runs"] == 2, s
    finals = _finals(out)
    serial = _serial(loop_ssp, [1, 2], tmp_path / "serial", 5.0, runner="fmu")
    for k in (1, 2):
        assert finals[k] == serial[k]["final"], k                      # bit for bit
        assert (tmp_path / "serial" / "runs" / f"seed_{k}" / "result.csv").is_file()   # montecarlo keeps it
        summary = json.loads((out / "runs" / f"seed_{k}" / "summary.json").read_text())
        assert summary["runner"] == "fmu" and summary["batch"]["worker"] != f"{platform.node()}:{os.getpid()}"


def test_montecarlo_jobs_run_on_local_dask_workers_with_the_same_numbers(local_direct, loop_ssp, tmp_path, capsys):
    """``montecarlo --jobs 2`` is a batch on 2 local worker processes: the batch's numbers."""
    out = tmp_path / "mc"
    assert cli.main(["montecarlo", str(loop_ssp), "--runner", "direct", "--seeds", "3", "--stop-time", "10",
                     "--jobs", "2", "--out", str(out), "--no-progress"]) == 0
    assert "3 of 3 runs ok" in capsys.readouterr().out
    ref, _ = local_direct
    assert _finals(out) == _finals(ref)
    assert (out / "mc_summary.json").read_bytes() == (ref / "mc_summary.json").read_bytes()
    workers = {json.loads((out / "runs" / f"seed_{k}" / "summary.json").read_text())["batch"]["worker"]
               for k in (1, 2, 3)}
    assert f"{platform.node()}:{os.getpid()}" not in workers


def test_resume_recomputes_only_missing_and_partial_runs(local_direct, loop_ssp, tmp_path, client):
    src, _ = local_direct
    out = tmp_path / "resume"
    shutil.copytree(src, out)
    before = _finals(out)
    shutil.rmtree(out / "runs" / "seed_2")                     # lost
    (out / "runs" / "seed_3" / "summary.json").unlink()         # partial: no summary
    (out / "runs" / ".seed_1.abc.part").mkdir()                 # a temporary folder left behind
    s = B.batch(loop_ssp, [1, 2, 3], out, runner="direct", stop_time=10.0, progress=False, client=client)
    assert sorted(s["computed"]) == ["seed_2", "seed_3"] and s["reused"] == 1
    assert _finals(out) == before
    assert not (out / "runs" / ".seed_1.abc.part").exists()
    s = B.batch(loop_ssp, [1, 2, 3], out, runner="direct", stop_time=10.0, workers=1, progress=False)
    assert s["computed"] == [] and s["reused"] == 3 and s["workers"] == 0   # no cluster started
    # a folder of another run is never taken for this one, nor overwritten
    with pytest.raises(B.InputError, match="other settings"):
        B.plan_batch(loop_ssp, [1], out, runner="direct", stop_time=20.0)


def test_interrupted_batch_resumes_without_recomputing(loop_ssp, tmp_path, client):
    out = tmp_path / "intr"
    # runs long enough (~0.5 s each with the compiled kernels) that the interrupt lands mid-batch
    cmd = [sys.executable, "-m", "sins_fmu", "batch", str(loop_ssp), "--runner", "direct", "--seeds", "6",
           "--stop-time", "200", "--workers", "1", "--out", str(out), "--no-progress"]
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    # SIGINT back to its default in the child: an ignored SIGINT (SIG_IGN, which earlier code in
    # this test process may have set) would be inherited, and Python would not raise KeyboardInterrupt
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        while not list(out.glob("runs/seed_*/summary.json")) and time.monotonic() < deadline:
            assert p.poll() is None, p.communicate()
            time.sleep(0.02)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 130, err
    done = [d for d in (out / "runs").iterdir()]
    assert all((d / "summary.json").is_file() for d in done if not d.name.startswith("."))
    n_done = len([d for d in done if not d.name.startswith(".")])
    assert 1 <= n_done < 6
    # the batch's summary says so and lists what is missing; the finished runs are aggregated
    top = json.loads((out / "batch_summary.json").read_text())
    assert top["status"] == "interrupted" and top["runs"] == 6
    assert top["ok"] == n_done and len(top["not_run"]) == 6 - n_done
    assert sorted(top["not_run"] + [d.name for d in done if not d.name.startswith(".")]) == \
        [f"seed_{k}" for k in range(1, 7)]
    assert json.loads((out / "mc_summary.json").read_text())["ok"] == n_done
    assert not [d for d in done if d.name.startswith(".")]             # no temporary folder left
    s = B.batch(loop_ssp, range(1, 7), out, runner="direct", stop_time=200.0, progress=False, client=client)
    assert len(s["computed"]) == 6 - n_done and s["reused"] == n_done and s["ok"] == 6
    top = json.loads((out / "batch_summary.json").read_text())
    assert top["status"] == "complete" and top["not_run"] == []


def test_interrupted_in_process_montecarlo_of_fmus_exits_130(loop_ssp, tmp_path):
    """Ctrl-C while FMUs run in this process (``--jobs 1``): the FMU's Python code turns the
    KeyboardInterrupt into a fatal FMU status; the run in flight is not taken for a failed run."""
    out = tmp_path / "intr_mc"
    cmd = [sys.executable, "-m", "sins_fmu", "montecarlo", str(loop_ssp), "--runner", "fmu", "--seeds", "4",
           "--stop-time", "100", "--jobs", "1", "--out", str(out), "--no-progress"]
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        while not list(out.glob("runs/seed_*/summary.json")) and time.monotonic() < deadline:
            assert p.poll() is None, p.communicate()
            time.sleep(0.02)
        time.sleep(0.3)                                               # into the next run
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 130, err
    top = json.loads((out / "batch_summary.json").read_text())
    done = sorted(d.name for d in (out / "runs").iterdir())
    assert top["status"] == "interrupted" and top["ok"] == len(done) and 1 <= len(done) < 4
    assert sorted(top["not_run"] + done) == [f"seed_{k}" for k in range(1, 5)]
    for d in done:
        assert json.loads((out / "runs" / d / "summary.json").read_text())["status"] == "ok"
        assert (out / "runs" / d / "result.csv").is_file()


def test_batch_on_separately_started_scheduler_and_worker(local_fmu, loop_ssp, tmp_path):
    """`dask scheduler` + `dask worker` on loopback, started and stopped here; the worker runs in
    another folder (the SSP is sent with the tasks) and gives the local run's numbers."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    wdir = tmp_path / "worker"
    wdir.mkdir()
    procs = []
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                                       "--port", str(port), "--no-dashboard"], env=env, cwd=wdir,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", addr, "--host", "127.0.0.1",
                                       "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                                       "--local-directory", str(wdir)], env=env, cwd=wdir,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        out = tmp_path / "remote"
        s = B.batch(loop_ssp, [1, 2], out, runner="fmu", stop_time=5.0, scheduler=addr, connect_timeout=60,
                    progress=False)
        assert s["ok"] == 2 and s["workers"] == 1 and s["scheduler"] == addr
        local_out, _ = local_fmu
        assert _finals(out) == _finals(local_out)
        for k in (1, 2):
            a = np.load(out / "runs" / f"seed_{k}" / "errors.npz")
            b = np.load(local_out / "runs" / f"seed_{k}" / "errors.npz")
            assert all(np.array_equal(a[n], b[n]) for n in b.files)
        assert json.loads((out / "mc_summary.json").read_text())["final"] == \
            json.loads((local_out / "mc_summary.json").read_text())["final"]
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_sweep_and_ssv_table_runs_per_point(loop_ssp, tmp_path, client):
    write_ssv(tmp_path / "early.ssv", {"Ins.align_end_s": 4.0})
    write_ssv(tmp_path / "late.ssv", {"Ins.align_end_s": 6.0})
    table = tmp_path / "table.txt"
    table.write_text("# the alignment end\nearly.ssv\n\nlate.ssv  # later\n")
    out = tmp_path / "sweep"
    s = B.batch(loop_ssp, [1, 2], out, runner="direct", ssv_table=table,
                sweeps=["Imu.gyro_bias_x_radps=0:1e-6:2"], stop_time=8.0, progress=False, client=client)
    names = ["ssv=early+Imu.gyro_bias_x_radps=0", "ssv=early+Imu.gyro_bias_x_radps=1e-06",
             "ssv=late+Imu.gyro_bias_x_radps=0", "ssv=late+Imu.gyro_bias_x_radps=1e-06"]
    assert [p["name"] for p in s["points"]] == names and s["runs"] == s["ok"] == 8
    for n in names:
        agg = json.loads((out / "points" / n / "mc_summary.json").read_text())
        assert agg["runs"] == agg["ok"] == 2 and (out / "points" / n / "mc_envelopes.png").is_file()
    # one point equals montecarlo's run with the same overrides
    ref = _serial(loop_ssp, [2], tmp_path / "ref", 8.0, sets=("Ins.align_end_s=6.0", "Imu.gyro_bias_x_radps=1e-06"))
    assert _finals(out, names[3])[2] == ref[2]["final"]
    assert _finals(out, names[0])[2] != ref[2]["final"]
    assert (out / "batch_table.md").read_text().count("ssv=late+") == 2 * len(KEYS)


@pytest.mark.parametrize("runner", ["direct", "fmu"])
def test_failed_run_is_recorded_batch_goes_on_and_exit_code_says_so(loop_ssp, tmp_path, capsys, runner, client):
    out = tmp_path / "fail"
    argv = ["batch", str(loop_ssp), "--runner", runner, "--seeds", "1", "--stop-time", "2",
            "--set", "Ins.algorithm=euler", "--sweep", "Ins.euler_lat_limit_rad=0.5:1.5:2",
            "--workers", "2", "--no-progress", "--out", str(out)]
    assert cli.main(argv) == 3
    text = capsys.readouterr().out
    assert "1 of 2 runs ok" in text and "singularity" in text
    bad = json.loads((out / "points" / "Ins.euler_lat_limit_rad=0.5" / "runs" / "seed_1" / "summary.json").read_text())
    assert bad["status"] == "failed" and "singularity" in bad["message"]
    top = json.loads((out / "batch_summary.json").read_text())
    assert top["failed"] == 1 and top["points"][1]["ok"] == 1
    # a failed run is tried again, a finished one is not
    s = B.batch(loop_ssp, [1], out, runner=runner, sets=["Ins.algorithm=euler"],
                sweeps=["Ins.euler_lat_limit_rad=0.5:1.5:2"], stop_time=2.0, progress=False, client=client)
    assert s["computed"] == ["Ins.euler_lat_limit_rad=0.5/seed_1"]


@pytest.mark.parametrize("extra, words", [
    (["--sweep", "Ins.align_end_s=1:2"], ["Ins.align_end_s=1:2", "a:b:n"]),
    (["--sweep", "Ins.align_end_s=x:2:3"], ["'x'"]),
    (["--sweep", "Ins.nope_s=1:2:3"], ["Ins.nope_s=1:2:3", "nope_s"]),
    (["--sweep", "Nav.x=1:2:3"], ["Nav"]),
    (["--sweep", "Ins.align_end_s=1:2:0"], ["Ins.align_end_s=1:2:0", "n = 0"]),
    (["--sweep", "Imu.seed=1:3:3"], ["Imu.seed", "--seeds"]),
    (["--sweep", "Ins.rtol=1:2:2"], ["Ins.rtol", "maximum"]),
    (["--ssv-table", "missing.txt"], ["missing.txt"]),
    (["--workers", "0"], ["--jobs 0"]),       # --workers: batch's older name of --jobs
    (["--jobs", "0"], ["--jobs 0"]),
    (["--seeds", "0"], ["--seeds 0"]),
])
def test_bad_input_one_clear_error_exit_2(loop_ssp, tmp_path, capsys, extra, words):
    out = tmp_path / "bad"
    assert cli.main(["batch", str(loop_ssp), "--runner", "direct", "--seeds", "2", "--stop-time", "2",
                     "--out", str(out), "--no-progress"] + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sins-fmu: error:"), err
    assert all(w in err[0] for w in words), err
    assert not out.exists()


def test_unreachable_scheduler_exit_2(loop_ssp, tmp_path, capsys):
    addr = f"tcp://127.0.0.1:{_free_port()}"
    out = tmp_path / "nosched"
    assert cli.main(["batch", str(loop_ssp), "--runner", "direct", "--seeds", "1", "--stop-time", "2",
                     "--scheduler", addr, "--connect-timeout", "2", "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and addr in err[0], err
    assert not out.exists()
