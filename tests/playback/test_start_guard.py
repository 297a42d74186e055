"""The Ins start of a playback run against the record's truth (docs/playback.md, "Initial
conditions"): every initial-state parameter the truth contradicts comes from the record's
``ins_parameters``, an --ssv or a --set, or the run stops with exit 2 naming it; the keys and
values of ``ins_parameters`` are checked like parameters."""
import json
import math

import numpy as np
import pytest

from sins_core import records
from sins_fmu import cli, navigation
from sins_fmu.cosim.results import load_result
from sins_fmu.exceptions import InputError
from sins_fmu.playback import initial, recorder

COMMON = ["--no-progress", "--no-plots", "--output-interval", "0.5"]
LAT, LON = math.radians(55.75), math.radians(37.6)      # the loop scenario's start


@pytest.fixture(scope="module")
def loop_record(real_ssp, tmp_path_factory):
    """A 1 s record of the loop scenario (npz, with its metadata) and its Ins parameters."""
    d = tmp_path_factory.mktemp("guard")
    info = recorder.record(real_ssp / "ssp" / "loop.ssp", d / "rec.npz", stop_time=1.0)
    raw = records.read_record(info["record"])
    return raw, json.loads(raw.meta["ins_parameters"])


def _variant(raw, path, params):
    """``raw`` with metadata ins_parameters = ``params`` (None: no such key) written to ``path``."""
    meta = {k: v for k, v in raw.meta.items() if k != "ins_parameters"}
    if params is not None:
        meta["ins_parameters"] = params if isinstance(params, str) else json.dumps(params)
    records.write_npz(path, raw.t, rate=raw.rate, incr=raw.incr, columns=raw.columns, meta=meta)
    return path


def _run(real_ssp, name, *extra):
    return cli.main(["run", str(real_ssp / "ssp" / "playback.ssp"), "--set", f"ImuPlayback.file={name}",
                     *extra, "--out", "out"] + COMMON)


def _one_line(capsys):
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err


@pytest.mark.parametrize("drop, missing", [
    (("Ins.lat0_rad", "Ins.lon0_rad"), ("Ins.lat0_rad", "Ins.lon0_rad")),   # 1405 km off before
    (("Ins.lon0_rad",), ("Ins.lon0_rad",)),                                 # lat only: 475 km off before
    ("all", ("Ins.lat0_rad", "Ins.lon0_rad")),                              # an empty object
])
def test_ins_parameters_lacking_the_start_are_refused(real_ssp, loop_record, tmp_path, monkeypatch,
                                                      capsys, drop, missing):
    """The FMU's default start (68 deg N, 30 deg E) is not the record's (55.75 deg N, 37.6 deg E):
    exit 2 naming exactly the keys the record lacks, with the Ins's and the truth's values."""
    monkeypatch.chdir(tmp_path)
    raw, full = loop_record
    params = {} if drop == "all" else {k: v for k, v in full.items() if k not in drop}
    _variant(raw, tmp_path / "part.npz", params)
    capsys.readouterr()
    assert _run(real_ssp, "part.npz") == 2
    err = _one_line(capsys)
    assert f"part.npz: metadata ins_parameters lacks {', '.join(missing)} and the Ins would start" in err
    truth = {f"Ins.{q}0_rad": float(raw.columns[f"truth_{q}_rad"][0]) for q in ("lat", "lon")}
    for key in missing:
        assert f"(truth {truth[key]!r})" in err
    for other in ("Ins.alt0_m", "Ins.psi0_rad", "Ins.v_north0_mps", "Ins.lat0_rad"):
        if other not in missing:     # the defaults agree with the truth there (100 m, level, at rest)
            assert f"{other} =" not in err
    assert "--ssv part.ins.ssv" in err and not (tmp_path / "out" / "result.csv").exists()


def test_missing_keys_from_the_user_run_as_the_live_run(real_ssp, loop_record, tmp_path, monkeypatch, capsys):
    """The same record with the missing start given by --set runs and navigates bit for bit as
    the live loop run; a key whose default agrees with the truth (alt0 = 100 m) may be missing."""
    monkeypatch.chdir(tmp_path)
    raw, full = loop_record
    _variant(raw, tmp_path / "part.npz",
             {k: v for k, v in full.items() if k not in ("Ins.lat0_rad", "Ins.lon0_rad", "Ins.alt0_m")})
    assert _run(real_ssp, "part.npz", f"Ins.lat0_rad={LAT!r}", f"Ins.lon0_rad={LON!r}") == 0
    live = navigation.run(real_ssp / "ssp" / "loop.ssp", stop_time=1.0, out_dir=tmp_path / "live",
                          output_interval_s=0.5, progress=False, plots=False)
    assert live["status"] == "ok"
    a, b = load_result(tmp_path / "live" / "result.csv"), load_result(tmp_path / "out" / "result.csv")
    cols = [n for n in b.dtype.names if n.startswith("Ins.")]
    assert len(cols) > 20 and len(a) == len(b) == 3
    for n in cols:
        assert np.array_equal(a[n], b[n]), n
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["final"]["horizontal_m"] < 1e-6


@pytest.mark.parametrize("key", ["Imu.seed", "Ins.no_such_parameter", "lat0_rad"])
def test_unknown_key_in_ins_parameters_is_refused(real_ssp, loop_record, tmp_path, monkeypatch, capsys, key):
    monkeypatch.chdir(tmp_path)
    raw, full = loop_record
    _variant(raw, tmp_path / "odd.npz", {**full, key: 3})
    capsys.readouterr()
    assert _run(real_ssp, "odd.npz") == 2
    err = _one_line(capsys)
    assert f"odd.npz: metadata ins_parameters: unknown key {key!r}" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("value, what", [
    ('"north"', "not a Real number"), ("true", "not a Real number"), ("NaN", "not a finite number"),
    ("2.0", "above the maximum"), ("[1, 2]", "not a Real number"),
])
def test_bad_ins_parameter_values_name_the_record(real_ssp, loop_record, tmp_path, monkeypatch, capsys,
                                                  value, what):
    """A value of the wrong type, not finite or out of the variable's range: exit 2 naming the
    record, the key and the value (not the temporary parameter set the run makes from it)."""
    monkeypatch.chdir(tmp_path)
    raw, full = loop_record
    text = json.dumps({k: v for k, v in full.items() if k != "Ins.lat0_rad"})[:-1] + f', "Ins.lat0_rad": {value}}}'
    _variant(raw, tmp_path / "bad.npz", text)
    capsys.readouterr()
    assert _run(real_ssp, "bad.npz") == 2
    err = _one_line(capsys)
    if value == "NaN":   # the npz reader may refuse it first (not a JSON number): the same file, named
        assert "bad.npz" in err and "ins_parameters" in err and "NaN" in err
    else:
        assert "ImuPlayback.file: bad.npz: metadata ins_parameters: Ins.lat0_rad = " in err and what in err
    assert "sins_ins0_" not in err and "record_ins.ssv" not in err
    assert not (tmp_path / "out" / "result.csv").exists()


def test_a_non_finite_value_is_refused_naming_the_key():
    starts = {"lat0_rad": initial.InsStart(1.0, False, "Real")}
    with pytest.raises(InputError, match=r"rec.csv: metadata ins_parameters: Ins.lat0_rad = nan: not a finite"):
        initial.record_layer_values({"Ins.lat0_rad": float("nan")}, starts, "rec.csv")
    assert initial.record_layer_values({"Ins.lat0_rad": 1}, starts, "rec.csv") == {"Ins.lat0_rad": 1.0}


def test_velocity_and_attitude_are_checked_too(real_ssp, tmp_path, monkeypatch, capsys):
    """Played from record time 2 s of a run that accelerates north and rocks from 0 s: a record
    lacking Ins.v_north0_mps and Ins.psi0_rad is refused naming both, with the truth's north
    velocity (the speed: the vehicle heads north) and heading; the keys it has are not named."""
    monkeypatch.chdir(tmp_path)
    info = recorder.record(real_ssp / "ssp" / "loop.ssp", tmp_path / "move.npz", stop_time=3.0,
                           sets=["Trajectory.accel_start_s=0", "Trajectory.rock_start_s=0"])
    raw = records.read_record(info["record"])
    full = json.loads(raw.meta["ins_parameters"])
    assert {"Ins.v_north0_mps", "Ins.v_east0_mps", "Ins.v_up0_mps"} <= set(full)   # the recorder writes them
    _variant(raw, tmp_path / "part.npz", {k: v for k, v in full.items()
                                          if k not in ("Ins.v_north0_mps", "Ins.psi0_rad")})
    capsys.readouterr()
    assert _run(real_ssp, "part.npz", "ImuPlayback.time_offset_s=2.0") == 2
    err = _one_line(capsys)
    assert "lacks Ins.psi0_rad, Ins.v_north0_mps and the Ins would start" in err
    j = int(np.flatnonzero(raw.t == 2.0)[0])
    c = raw.columns
    speed = math.sqrt(sum(c[f"truth_v_e_{a}_mps"][j] ** 2 for a in "xyz"))
    assert speed > 0.01                       # moving: 1e4 x the 1e-6 m/s tolerance
    v_north = float(err.split("Ins.v_north0_mps = 0.0 (truth ")[1].split(")")[0])
    assert v_north == pytest.approx(speed, rel=1e-3)
    assert f"Ins.psi0_rad = 0.0 (truth {float(c['truth_psi_rad'][j])!r})" in err
    assert "Ins.lat0_rad" not in err and "Ins.v_east0_mps" not in err
    # given by the user, the run goes
    assert _run(real_ssp, "part.npz", "ImuPlayback.time_offset_s=2.0", f"Ins.v_north0_mps={v_north!r}",
                f"Ins.psi0_rad={float(c['truth_psi_rad'][j])!r}") == 0
