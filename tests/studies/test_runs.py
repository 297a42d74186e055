"""The one run description (sins_fmu.runs): prepared once, read by every command; the direct
runner computes what the SSP says, whatever its file is called."""

from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import pytest

from sins_core import ins
from sins_fmu import ssp
from sins_fmu.exceptions import InputError
from sins_fmu.runs import prepare_run
from sins_fmu.studies import budget
from sins_fmu.studies import montecarlo as M
from sins_fmu.studies.direct import scenario_values


@pytest.mark.parametrize("scenario", ["loop", "pole_crossing"])
def test_the_ssps_values_are_the_cores_scenario(real_ssp, scenario):
    """The FMUs' variable tables (start values) with the SSP's bindings give exactly the core's
    defaults and scenario values: the two descriptions of a scenario cannot drift apart."""
    with prepare_run(real_ssp / "ssp" / f"{scenario}.ssp") as run:
        assert run.kind == "free"
        got = run.direct_values()
    want = scenario_values(scenario)
    assert set(got) == set(want)
    diff = {k: (got[k], want[k]) for k in got if got[k] != want[k]}
    assert not diff


def test_kinds_and_values(real_ssp):
    with prepare_run(real_ssp / "ssp" / "playback.ssp", require_stop=False) as run:
        assert run.kind == "playback" and run.models == {"ImuPlayback": "ImuPlayback", "Ins": "Ins"}
        with pytest.raises(InputError, match="computes only the system Trajectory -> Imu -> Ins"):
            run.direct_values()
    with prepare_run(real_ssp / "ssp" / "loop.ssp", sets=["Ins.align_end_s=12.5"]) as run:
        assert run.value("Ins.align_end_s") == 12.5
        # unassigned: the FMU's start value, which is the core's default
        assert run.value("Ins.align_level_s") == ins.InsParams().align_level_s
        assert [a.full_name for a in run.layer("set")] == ["Ins.align_end_s"]
        assert run.layer("ssp") and all(a.from_archive for a in run.layer("ssp"))


def _edited_copy(src: Path, dst: Path, edits: dict) -> Path:
    """``src`` with the values of ``edits`` ({"Component.param": value}) changed inside its bound
    parameter sets, written under another name."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename.endswith(".ssv"):
                tmp = dst.parent / Path(info.filename).name
                tmp.write_bytes(data)
                values = {n: p.value for n, p in ssp.read_ssv(tmp).items()}
                for full, v in edits.items():
                    comp, _, name = full.partition(".")
                    for key in (full, name):
                        if key in values and comp in info.filename:
                            values[key] = v
                data = ssp.write_ssv(tmp, values).read_bytes()
            zout.writestr(info, data)
    return dst


def test_an_edited_copy_under_another_name_runs_direct_as_through_the_fmus(real_ssp, tmp_path):
    """The direct runner reads the SSP's contents, not its file name: an edited loop.ssp saved as
    my_flight.ssp (alignment 10 s, cruise by 18 s, loop from 25 s) gives the FMUs' numbers through --runner direct."""
    loop = real_ssp / "ssp" / "loop.ssp"
    edits = {"Trajectory.loop_start_s": 25.0, "Trajectory.accel_start_s": 10.0, "Trajectory.accel_mps2": 50.0,
             "Trajectory.accel_ramp_s": 2.0, "Trajectory.rock_start_s": 10.0, "Ins.align_end_s": 10.0}
    mine = _edited_copy(loop, tmp_path / "my_flight.ssp", edits)
    with prepare_run(mine) as run:
        values = run.direct_values()
    assert all(values[k] == v for k, v in edits.items())

    def mc(runner):
        M.monte_carlo(mine, [3], tmp_path / runner, stop_time=70.0, output_interval_s=1.0, progress=False,
                      runner=runner)
        return json.loads((tmp_path / runner / "runs" / "seed_3" / "summary.json").read_text())

    fmu, direct = mc("fmu"), mc("direct")
    assert fmu["status"] == direct["status"] == "ok"
    # the loop between 25 s and 55 s: switches at |pitch| = 30 deg, in both
    assert sum("quaternion" in e["what"] for e in fmu["events"]) >= 2
    assert [round(e["t_s"], 6) for e in fmu["events"]] == [round(e["t_s"], 6) for e in direct["events"]]
    for k in fmu["final"]:
        assert fmu["final"][k] == pytest.approx(direct["final"][k], rel=1e-9, abs=1e-12), k
    # and the original's numbers differ: the edit was read
    M.monte_carlo(loop, [3], tmp_path / "orig", stop_time=70.0, output_interval_s=1.0, progress=False,
                  runner="direct")
    orig = json.loads((tmp_path / "orig" / "runs" / "seed_3" / "summary.json").read_text())
    assert orig["final"]["north_m"] != direct["final"]["north_m"]


def test_direct_runner_refuses_other_connections(real_ssp, tmp_path):
    loop = real_ssp / "ssp" / "loop.ssp"
    cut = tmp_path / "cut.ssp"
    with zipfile.ZipFile(loop) as zin, zipfile.ZipFile(cut, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == ssp.SSD_FILE:
                text = data.decode()
                a = text.index('<ssd:Connection startElement="Trajectory" startConnector="alt_m"')
                b = text.index("/>", a) + 2
                data = (text[:a] + text[b:]).encode()
            zout.writestr(info, data)
    with prepare_run(cut) as run:
        with pytest.raises(InputError, match="missing Trajectory.alt_m -> Ins.alt_aid_m"):
            run.direct_values()


def test_budget_reads_the_ssp_and_its_ssv(real_ssp, tmp_path):
    """The budget's direct runs start from the SSP's values and an --ssv file's, resolved as a run
    resolves them."""
    loop = real_ssp / "ssp" / "loop.ssp"
    shutil.copy(loop, tmp_path / "other.ssp")
    ssv = ssp.write_ssv(tmp_path / "x.ssv", {"Ins.align_end_s": 5.0})
    stationary = {"Trajectory.accel_start_s": 1e6, "Trajectory.rock_start_s": 1e6, "Trajectory.loop_start_s": 1e11}
    a = budget.error_budget(tmp_path / "other.ssp", sources=["accel_bias_x"], stop_time=20.0, step_s=0.1,
                            overrides=stationary, ssv=[ssv])
    b = budget.error_budget(tmp_path / "other.ssp", sources=["accel_bias_x"], stop_time=20.0, step_s=0.1,
                            overrides={**stationary, "Ins.align_end_s": 5.0})
    assert a["rows"][0]["north_m"] == b["rows"][0]["north_m"] != 0.0


def test_budget_fmu_runner_takes_the_ssv_too(real_ssp, tmp_path):
    ssv = ssp.write_ssv(tmp_path / "x.ssv", {"Ins.align_end_s": 5.0})
    stationary = {"Trajectory.accel_start_s": 1e6, "Trajectory.rock_start_s": 1e6, "Trajectory.loop_start_s": 1e11}
    kw = dict(sources=["accel_bias_x"], stop_time=20.0, step_s=0.1, overrides=stationary, ssv=[ssv])
    a = budget.error_budget(real_ssp / "ssp" / "loop.ssp", runner="fmu", **kw)
    b = budget.error_budget(real_ssp / "ssp" / "loop.ssp", runner="direct", **kw)
    assert a["rows"][0]["north_m"] == pytest.approx(b["rows"][0]["north_m"], rel=1e-9)
