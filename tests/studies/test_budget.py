"""The error budget (sins_fmu.studies.budget): one sensor-error source at a time, on a short stationary case."""
import csv
import math

import numpy as np
import pytest

from sins_core import imu, noise, scenarios
from sins_core import ins as I
from sins_core import simulate as S
from sins_core import trajectory as T
from sins_fmu.cli import main
from sins_fmu.exceptions import InputError
from sins_fmu.studies import budget
from sins_fmu.studies import budget as B

CASE = "pole_crossing"
STOP, STEP = 600.0, 0.1
# parked at 68 deg N for the whole run, navigation from t = 0 (10x faster steps: constant signals)
STATIONARY = {"Trajectory.accel_start_s": 1e12, "Trajectory.rock_start_s": 1e12, "Ins.align_end_s": 0.0,
              "Ins.max_step_s": 0.1}
SOURCES = ["gyro_bias", "accel_bias_x", "gyro_N"]


def _independent(imu_errors, seed=1):
    """A run of the same case with exactly the given sensor errors, outside the budget code."""
    p = {**scenarios.SCENARIOS[CASE], **STATIONARY}
    tp = T.TrajectoryParams(**{k[11:]: v for k, v in p.items() if k.startswith("Trajectory.")})
    ip = I.InsParams(**{k[4:]: v for k, v in p.items() if k.startswith("Ins.")})
    out, _ = S.run_direct(T.Track(tp), ip, STOP, step_s=STEP, imu_errors=imu_errors, seed=seed, record_every=6000)
    return {k: out["err_" + k][-1] for k in budget.BUDGET_KEYS}


def _default(table, key):
    return table[imu.PARAMETER_KEYS.index(key)][4]


def _ssp(root, case=CASE):
    """The scenario's SSP built for this test run (a fresh clone has no built ssp/)."""
    return root / "ssp" / f"{case}.ssp"


@pytest.fixture(scope="module")
def short_budget(tmp_path_factory, real_ssp):
    out = tmp_path_factory.mktemp("budget")
    return budget.error_budget(_ssp(real_ssp), sources=SOURCES, stop_time=STOP, step_s=STEP, overrides=STATIONARY,
                               out_dir=out, jobs=2), out


def test_zero_sources_give_zero_errors(real_ssp):
    res = budget.error_budget(_ssp(real_ssp), sources=[], stop_time=STOP, step_s=STEP, overrides=STATIONARY)
    assert res["rows"] == []
    every = res["totals"][0]
    assert every["source"] == "all sources"
    for k in ("pitch_deg", "roll_deg", "heading_deg"):
        assert abs(every[k]) < 1e-11, k
    for k in ("north_m", "east_m", "horizontal_m"):
        assert abs(every[k]) < 1e-6, k
    assert all(res["totals"][1][k] == 0.0 for k in budget.BUDGET_KEYS)     # RSS of nothing


def test_single_sources_equal_independent_runs(short_budget):
    res, _ = short_budget
    rows = {r["source"]: r for r in res["rows"]}
    b = _default(imu.GYRO_PARAMETERS, "bias")
    a = _default(imu.ACCEL_PARAMETERS, "bias")
    n = _default(imu.GYRO_PARAMETERS, "N")
    assert b > 0 and a > 0 and n > 0                      # paper defaults, taken from the tables
    assert rows["gyro_bias"]["value"] == b and rows["accel_bias_x"]["value"] == a
    expected = {
        "gyro_bias": imu.ImuErrors(gyro=imu.TriadErrors(bias=(b, b, b))),
        "accel_bias_x": imu.ImuErrors(accel=imu.TriadErrors(bias=(a, 0.0, 0.0))),
        "gyro_N": imu.ImuErrors(gyro=imu.TriadErrors(noise=(noise.AllanCoefficients(N=n),) * 3)),
    }
    for src, errs in expected.items():
        ref = _independent(errs)
        for k in budget.BUDGET_KEYS:
            assert rows[src][k] == pytest.approx(ref[k], rel=1e-12, abs=1e-15), (src, k)
        assert rows[src]["status"] == "ok" and rows[src]["origin"] == "default"
    # the sources do act: a 0.005 deg/h drift and a 40 micro-g bias over 600 s
    assert abs(rows["gyro_bias"]["heading_deg"]) > 1e-4
    assert rows["accel_bias_x"]["north_m"] > 10.0
    # all sources on together: one more run; small errors add linearly (the gyro noise has the
    # same realization in both, the accelerometers have none)
    gyro_n = (noise.AllanCoefficients(N=n),) * 3
    allr = _independent(imu.ImuErrors(gyro=imu.TriadErrors(bias=(b, b, b), noise=gyro_n),
                                      accel=imu.TriadErrors(bias=(a, 0.0, 0.0))))
    tot = {r["source"]: r for r in res["totals"]}
    for k in budget.BUDGET_KEYS:
        assert tot["all sources"][k] == pytest.approx(allr[k], rel=1e-12, abs=1e-15)
        assert tot["RSS"][k] == pytest.approx(math.sqrt(sum(rows[s][k] ** 2 for s in SOURCES)), rel=1e-12)
    for k in ("heading_deg", "north_m", "east_m"):
        assert tot["sum"][k] == pytest.approx(tot["all sources"][k], rel=1e-3), k


def test_table_has_one_row_per_source(short_budget):
    res, out = short_budget
    assert [r["source"] for r in res["rows"]] == SOURCES
    assert [r["source"] for r in res["totals"]] == ["all sources", "RSS", "sum"]
    with (out / "budget.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert [r["source"] for r in table] == SOURCES + ["all sources", "RSS", "sum"]
    assert float(table[0]["heading_deg"]) == res["rows"][0]["heading_deg"]
    assert table[0]["display_unit"] == "deg/h" and float(table[0]["display_value"]) == pytest.approx(0.005)
    md = (out / "budget.md").read_text().splitlines()
    body = [ln for ln in md if ln.startswith("| ") and not ln.startswith("| source")]
    assert len(body) == len(SOURCES) + 3
    assert body[0].startswith("| gyro_bias | 2.424e-08 rad/s (0.005 deg/h) | default |")


def test_sources_and_defaults_come_from_the_parameter_tables():
    names = budget.all_sources()
    assert len(names) == 2 * len(budget.TERMS) and "gyro_Q" in names and "accel_mis" in names
    st = budget.source_setting("accel_sf")
    assert st["value"] == _default(imu.ACCEL_PARAMETERS, "sf")
    assert sorted(st["parameters"]) == ["accel_sf_x", "accel_sf_y", "accel_sf_z"]
    assert list(budget.source_setting("gyro_mis_zx")["parameters"]) == ["gyro_mis_zx_rad"]
    # default-0 terms: a documented representative value, or reported as not run
    st = budget.source_setting("gyro_K")
    assert _default(imu.GYRO_PARAMETERS, "K") == 0.0
    assert st["origin"].startswith("representative")
    assert st["value"] == pytest.approx(_default(imu.GYRO_PARAMETERS, "B") / 60.0)
    off = budget.source_setting("gyro_K", representative=False)
    assert off["parameters"] == {} and off["origin"] == "default 0, not run"
    for bad in ("gyro", "gyro_foo", "mag_bias", "gyro_bias_w", "gyro_mis_xx", "accel_q"):
        with pytest.raises(InputError, match="unknown error source"):
            budget.parse_source(bad)


def test_default_zero_terms_not_run_and_bad_input(tmp_path, real_ssp):
    res = budget.error_budget(_ssp(real_ssp), sources=["accel_nonlin"], stop_time=10.0, step_s=STEP,
                              overrides=STATIONARY, representative=False, out_dir=tmp_path)
    row = res["rows"][0]
    assert row["status"] == "not run" and row["origin"] == "default 0, not run" and row["north_m"] is None
    assert "| accel_nonlin |" in (tmp_path / "budget.md").read_text()
    with pytest.raises(InputError, match="sensor errors itself"):
        budget.error_budget(_ssp(real_ssp), sources=[], stop_time=10.0, overrides={"Imu.gyro_bias_x_radps": 1e-9})
    with pytest.raises(InputError, match=r"nowhere.ssp is not built \(run 'sins-fmu build'\)"):
        budget.error_budget("nowhere", sources=[], stop_time=10.0)
    with pytest.raises(InputError, match="whole number of steps"):
        budget.error_budget(_ssp(real_ssp), sources=[], stop_time=10.05, step_s=0.1)
    with pytest.raises(InputError, match="loop_start_s"):
        budget.error_budget(_ssp(real_ssp, "loop"), sources=[], stop_time=10.0, overrides=STATIONARY)


def test_cli(tmp_path, capsys, real_ssp):
    out = tmp_path / "cli"
    sets = [f"{k}={v!r}" for k, v in STATIONARY.items()]
    assert main(["budget", str(_ssp(real_ssp)), "--stop-time", "60", "--step", "0.1", "--sources", "accel_bias_x",
                 "--out", str(out), "--set", *sets]) == 0
    text = capsys.readouterr().out
    assert "accel_bias_x" in text and "RSS" in text
    assert (out / "budget.csv").is_file() and (out / "budget.md").is_file()
    assert main(["budget", str(_ssp(real_ssp, "loop")), "--sources", "gyro_bogus", "--out", str(out)]) == 2
    assert "unknown error source 'gyro_bogus'" in capsys.readouterr().err


def test_fmu_runner_equals_direct(real_ssp, tmp_path):
    """runner="fmu": the SSP through sins_fmu.navigation gives the direct numbers (bit for bit here)."""
    kw = dict(sources=["gyro_bias_z"], stop_time=200.0, step_s=STEP, overrides=STATIONARY)
    f = budget.error_budget(real_ssp / "ssp" / f"{CASE}.ssp", runner="fmu", out_dir=tmp_path, **kw)
    d = budget.error_budget(_ssp(real_ssp), **kw)
    for a, b in zip(f["rows"] + f["totals"], d["rows"] + d["totals"]):
        for k in budget.BUDGET_KEYS:
            assert a[k] == pytest.approx(b[k], rel=1e-12, abs=1e-15), (a["source"], k)
    assert (tmp_path / "runs" / "gyro_bias_z" / "summary.json").is_file()
    assert np.isfinite(f["rows"][0]["pitch_deg"]) and f["rows"][0]["pitch_deg"] != 0.0


def test_markdown_rows_have_the_header_s_columns():
    """Every row of the budget table has as many cells as the header (one per tabulated error)."""
    row = {"source": "gyro_bias", "sensor": "gyro", "value": 1e-8, "unit": "rad/s", "display_unit": "deg/h",
           "origin": "default", **{k: 0.5 for k in B.BUDGET_KEYS}}
    skipped = {"source": "gyro_K", "sensor": "gyro", "status": "not run", "origin": "default 0"}
    total = {"source": "RSS", **{k: 1.0 for k in B.BUDGET_KEYS}}
    md = B.budget_markdown({"case": "loop", "runner": "direct", "stop_time_s": 10.0, "step_s": 0.01, "seed": 1,
                            "rows": [row, skipped], "totals": [total]})
    table = [ln for ln in md.splitlines() if ln.startswith("|")]
    assert len(table) == 5 and "reported heading [deg]" in table[0]
    assert {ln.count("|") for ln in table} == {len(B.BUDGET_KEYS) + 4}
