"""Nothing is "ok" that is not: a non-finite value during a live run fails it.

The project's FMUs never emit a non-finite output (fmu_adapter fails the step instead), so the
master's own check is driven by the stub FMUs (tests/stubs, which check nothing): the stub Imu
with an absurd but accepted gyro bias and scale overflows to inf mid-run, in an output that is
connected but not recorded; and by an errors module whose errors come out NaN from finite
outputs. A real Ins driven to NaN by an absurd accelerometer bias fails inside the FMU.
Each case: exit 3 at the CLI, ``"status": "failed"`` naming the value, its component and the time,
the rows before it in result.csv, and no NaN or inf in any file.
"""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from sins_fmu import navigation
from sins_fmu.cli import main
from sins_fmu.cosim.finite import NonFinite, check_row, first_non_finite
from sins_fmu.cosim.results import load_result
from sins_fmu.exceptions import SimulationError

# stub Imu: omega_y = in_omega_y * (1 + sf) + bias with in_omega_y = 0.02 cos(t) (stub Trajectory);
# sf = -1e308 and bias = 1.79e308 overflow to +inf once -0.02 cos(t) * 1e308 > MAX - 1.79e308
SF, BIAS = -1e308, 1.79e308
OVERFLOW_SETS = [f"Imu.gyro_sf_y={SF!r}", f"Imu.gyro_bias_y_radps={BIAS!r}"]


def _first_overflow_time(times) -> float:
    """The first of ``times`` (output points) at which the stub Imu's omega_y is inf,
    computed independently of the FMUs with the same float arithmetic."""
    for t in times:
        if math.isinf(0.02 * math.cos(t) * (1.0 + SF) + BIAS):
            return t
    raise AssertionError("no overflow")


def _refuse(token):
    raise AssertionError(f"summary.json holds {token}")


def _no_non_finite_in_files(out):
    """No NaN/inf number in result.csv (read as numbers and as text) nor in summary.json (its
    messages may say "nan" in words: JSON's NaN/Infinity literals are what is refused)."""
    text = (out / "result.csv").read_text()
    assert not re.search(r"nan|inf", text, re.IGNORECASE)
    r = load_result(out / "result.csv")
    for name in r.dtype.names:
        assert np.all(np.isfinite(r[name])), name
    json.loads((out / "summary.json").read_text(), parse_constant=_refuse)


def test_first_non_finite_finds_overflow_and_nan():
    assert first_non_finite([0.0, 1, 2.5]) is None
    assert first_non_finite([1e308, 1e308]) is None  # the sum overflows, the values are finite
    assert first_non_finite([1.0, float("nan"), float("inf")]) == 1
    assert first_non_finite([1, 2, -math.inf]) == 2
    with pytest.raises(NonFinite, match=r"B\.y = inf .*finite at t = 1\.0 s"):
        check_row([2.0, 1.0, math.inf], ["time", "A.x", "B.y"], 1.0)


def test_stub_imu_overflow_fails_the_cli_run_at_its_output_point(stub_ssp, tmp_path, capsys):
    out = tmp_path / "ovf"
    code = main(["run", str(stub_ssp), "--out", str(out), "--output-interval", "0.01",
                 "--no-progress", "--no-plots"] + [a for s in OVERFLOW_SETS for a in ("--set", s)])
    err = capsys.readouterr().err
    assert code == 3, err
    t_bad = _first_overflow_time([k / 100 for k in range(301)])
    assert 1.9 < t_bad < 2.1
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["t_s"] == t_bad
    assert "Imu.omega_ib_b_y_radps = inf" in s["message"], s["message"]
    assert f"finite at t = {t_bad - 0.01!r} s" in s["message"]
    assert s["final"]["north_m"] is None and s["max_abs"]["north_m"] is None
    assert s["steps"] == round(t_bad * 100)
    r = load_result(out / "result.csv")
    assert s["rows"] == len(r) == round(t_bad * 100)  # t0 .. the output point before it
    assert r["time"][-1] == pytest.approx(t_bad - 0.01)
    assert "Imu.omega_ib_b_y_radps = inf" in err and f"t = {t_bad!r} s" in err
    _no_non_finite_in_files(out)


def test_overflow_between_output_points_is_caught_at_the_next(stub_ssp, tmp_path, fake_errors):
    out = tmp_path / "ovf1"
    with pytest.raises(SimulationError) as e:
        navigation.run(stub_ssp, sets=OVERFLOW_SETS, out_dir=out, output_interval_s=0.5,
                       progress=False, plots=False, errors_module=fake_errors)
    assert e.value.t == 2.0  # first inf at ~1.97 s: seen at the output point 2.0 s
    assert "finite at t = 1.5 s" in e.value.message
    assert list(load_result(out / "result.csv")["time"]) == [0.0, 0.5, 1.0, 1.5]
    _no_non_finite_in_files(out)


class NanErrors:
    """The stub's errors (conftest.FakeErrors), NaN in ``north_m`` from the row where the truth's
    latitude passes ``LAT``: finite outputs, non-finite errors."""

    LAT = 0.7 + 1e-5 * 1.234  # stub Trajectory: lat = lat0 + 1e-5 t (lat0 = 0.7 in stub_ssp)

    def __init__(self, base):
        self.base = base

    def grid_normal_e(self, *a):
        return self.base.grid_normal_e(*a)

    def navigation_errors(self, truth, ins, grid_normal, earth_model=0):
        err = dict(self.base.navigation_errors(truth, ins, grid_normal, earth_model))
        err["north_m"] = np.where(np.asarray(truth["lat_rad"]) > self.LAT, np.nan, err["north_m"])
        return err


@pytest.mark.parametrize("interval", [0.01, 0.1])
def test_non_finite_error_columns_fail_the_run_with_the_rows_before(stub_ssp, tmp_path, fake_errors,
                                                                    interval):
    out = tmp_path / "nan_err"
    with pytest.raises(SimulationError) as e:
        navigation.run(stub_ssp, out_dir=out, output_interval_s=interval, progress=False,
                       plots=False, errors_module=NanErrors(fake_errors))
    times = [round(k * interval, 10) for k in range(round(3.0 / interval) + 1)]
    t_bad = next(t for t in times if 0.7 + 1e-5 * t > NanErrors.LAT)
    assert e.value.t == pytest.approx(t_bad, abs=1e-12)
    msg = e.value.message
    assert "err_north_m = nan" in msg and "navigation errors of Ins against Trajectory" in msg, msg
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["t_s"] == e.value.t and s["message"] == msg
    r = load_result(out / "result.csv")
    assert len(r) == s["rows"] == times.index(t_bad)
    assert r["time"][-1] == pytest.approx(t_bad - interval)
    # the rows kept carry their errors, equal to the independent reference
    ref = fake_errors.navigation_errors({k: r[f"Trajectory.{k}"] for k in ("r_e_x_m", "r_e_y_m", "r_e_z_m",
                                                                        "alt_m", "q_be_1", "q_be_2", "q_be_3")},
                                        {k: r[f"Ins.{k}"] for k in ("r_e_x_m", "r_e_y_m", "r_e_z_m", "alt_m",
                                                                    "q_be_1", "q_be_2", "q_be_3")}, None)
    np.testing.assert_array_equal(r["err_north_m"], ref["north_m"])
    _no_non_finite_in_files(out)


def test_an_ok_run_of_the_stubs_is_unchanged_by_the_check(stub_ssp, tmp_path, fake_errors):
    s = navigation.run(stub_ssp, out_dir=tmp_path / "ok", output_interval_s=0.01, progress=False,
                       plots=False, errors_module=fake_errors)
    assert s["status"] == "ok" and s["rows"] == 301
    _no_non_finite_in_files(tmp_path / "ok")


def test_a_real_ins_driven_to_nan_fails_inside_the_fmu(real_ssp, tmp_path, capsys):
    """The real Imu accepts any accelerometer bias; 1e100 m/s2 drives the real Ins's state to
    NaN in its first step, which the Ins reports (its step-size control sees a NaN error
    ratio) instead of emitting it."""
    out = tmp_path / "ins_nan"
    code = main(["run", str(real_ssp / "ssp" / "loop.ssp"), "--stop-time", "2", "--out", str(out),
                 "--no-progress", "--no-plots", "--set", "Imu.accel_bias_x_mps2=1e100"])
    err = capsys.readouterr().err
    assert code == 3, err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["t_s"] == 0.0
    assert s["message"].startswith("Ins: fmi2DoStep failed") and "error ratio nan" in s["message"]
    assert s["rows"] == 1 and len(load_result(out / "result.csv")) == 1
    _no_non_finite_in_files(out)
