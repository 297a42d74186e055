"""ImuPlayback FMU, the playback SSP, the recorder and the real records (docs/playback.md)."""
import json
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from repo_paths import LASERGYRO, MEMS
from repo_paths import PSINS as DATA
from sins_core import records
from sins_core.rotations import euler_krylov_to_quat, quat_to_dcm
from sins_fmu import cli, navigation
from sins_fmu.cosim import fmulog
from sins_fmu.cosim.results import load_result
from sins_fmu.exceptions import InputError
from sins_fmu.playback import recorder
from sins_fmu.playback.cases import (
    P_BODY,
    P_NAV,
    lasergyro_parameters,
    mems_errors,
    mems_parameters,
    psins_cnb,
    psins_to_euler_krylov,
)
from sins_fmu.playback.recorder import record
from sins_fmu.ssp import add_resources, model_variables, read_ssv, read_system_structure

HEAD = ("t[s],gyro_x[rad/s],gyro_y[rad/s],gyro_z[rad/s],accel_x[m/s2],accel_y[m/s2],"
        "accel_z[m/s2],alt_aid[m]\n")


def _run(ssp, out, **kw):
    kw.setdefault("progress", False)
    kw.setdefault("plots", False)
    return navigation.run(ssp, out_dir=out, **kw)


def _static_csv(path, n=200, dt=0.01, nan_at=None, dup_at=None, gap_at=None):
    lines = [HEAD]
    t = 0.0
    for k in range(n):
        t = k * dt + (0.5 if gap_at is not None and k >= gap_at else 0.0)
        if dup_at == k:
            t = (k - 1) * dt
        g = "nan" if nan_at == k else "1e-5"
        lines.append(f"{t!r},{g},5e-5,0.0,0.0,9.8,0.0,100.0\n")
    path.write_text("".join(lines))
    return path


def test_playback_fmu_validates(real_fmus):
    assert validate_fmu(str(real_fmus["ImuPlayback"])) == []


def test_same_ports_as_imu(real_fmus):
    imu = {n: v for n, v in model_variables(real_fmus["Imu"]).items() if v.causality == "output"}
    pb = model_variables(real_fmus["ImuPlayback"])
    for n, v in imu.items():
        assert pb[n].causality == "output" and pb[n].unit == v.unit if hasattr(v, "unit") else True
        assert getattr(pb[n], "declaredType", None) == getattr(v, "declaredType", None)


def test_ssd_swap_changes_only_the_component(real_ssp):
    sys_ = read_system_structure(real_ssp / "ssp" / "system.ssd")
    pb = read_system_structure(real_ssp / "ssp" / "playback.ssd")
    to_ins = {(c.start_connector, c.end_connector) for c in sys_.connections
              if c.end_element == "Ins"}
    from_pb = {(c.start_connector, c.end_connector) for c in pb.connections}
    assert {c.start_element for c in pb.connections} == {"ImuPlayback"}
    # every Ins input is fed by the same connector name; only the altitude aid's source moves
    assert to_ins - {("alt_m", "alt_aid_m")} == from_pb - {("alt_aid_m", "alt_aid_m")}
    assert list(pb.components) == ["ImuPlayback", "Ins"]


@pytest.mark.parametrize("case", ["pole_crossing", "loop"])
@pytest.mark.parametrize("ext", [".csv", ".npz"])
def test_record_replay_reproduces_live_run(real_ssp, tmp_path, case, ext):
    """Recorder -> playback -> Ins is bit-identical to the live Trajectory -> Imu -> Ins run
    (sensor errors and noise on: the scenario SSP's defaults; 1.5 s, every step recorded)."""
    ssp = real_ssp / "ssp" / f"{case}.ssp"
    stop = 1.5
    sets = ["Imu.seed=7"]
    live = _run(ssp, tmp_path / "live", stop_time=stop, output_interval_s=0.01, sets=sets)
    assert live["status"] == "ok"
    rec = tmp_path / f"rec{ext}"
    info = record(ssp, rec, stop_time=stop, sets=sets)
    assert info["rows"] == 151
    replay = _run(real_ssp / "ssp" / "playback.ssp", tmp_path / "replay", stop_time=stop,
                  output_interval_s=0.01, ssv=[info["ins_ssv"]], sets=[f"ImuPlayback.file={rec}"])
    assert replay["status"] == "ok"
    a, b = load_result(tmp_path / "live" / "result.csv"), load_result(tmp_path / "replay" / "result.csv")
    cols = [n for n in b.dtype.names if n.startswith("Ins.")]
    assert len(cols) > 20 and len(a) == len(b) == 151
    for n in cols:
        assert np.array_equal(a[n], b[n]), n   # bit-identical (hence within 1e-12 relative)


def test_replay_at_another_step_is_conservative(real_ssp, tmp_path):
    """Recorded at 0.01 s, replayed at 0.02 s: the delivered increments are the pairwise sums of
    the recorded ones (conservative), and the navigation stays close to the live run."""
    ssp = real_ssp / "ssp" / "loop.ssp"
    rec = tmp_path / "rec.npz"
    info = record(ssp, rec, stop_time=2.0)
    res = _run(real_ssp / "ssp" / "playback.ssp", tmp_path / "r2", stop_time=2.0, step_s=0.02,
               output_interval_s=0.02, ssv=[info["ins_ssv"]], sets=[f"ImuPlayback.file={rec}"],
               record=["ImuPlayback.dtheta_x_rad", "ImuPlayback.dv_y_mps"])
    assert res["status"] == "ok"
    r = load_result(tmp_path / "r2" / "result.csv")
    raw = records.read_record(rec)
    sums = raw.incr[1::2, :] + raw.incr[2::2, :]
    assert np.allclose(r["ImuPlayback.dtheta_x_rad"][1:], sums[:, 0], rtol=1e-12, atol=1e-18)
    assert np.allclose(r["ImuPlayback.dv_y_mps"][1:], sums[:, 4], rtol=1e-12, atol=1e-18)
    live = _run(ssp, tmp_path / "live", stop_time=2.0, output_interval_s=0.02)
    assert live["status"] == "ok"
    a = load_result(tmp_path / "live" / "result.csv")
    assert abs(a["Ins.lat_rad"][-1] - r["Ins.lat_rad"][-1]) * 6.371e6 < 1e-3


@pytest.mark.parametrize("kw, match, when", [
    (dict(nan_at=120), r"bad.csv: line 122, column 'gyro_x\[rad/s\]': value 'nan' is not finite", "init"),
    (dict(dup_at=50), r"bad.csv: line 52, column 't': time stamp 0.49 s is duplicated", "init"),
    (dict(gap_at=100), r"bad.csv: line 102: gap of 0.51 s", "init"),
    (dict(n=3), r"bad.csv: too short: 3 sample\(s\)", "init"),
    (dict(n=100), r"bad.csv: line 101: the record ends at 0.99 s; data up to 1.5 s", "init"),
])
def test_malformed_record_is_one_clear_error(real_ssp, tmp_path, kw, match, when):
    f = _static_csv(tmp_path / "bad.csv", **kw)
    with pytest.raises(InputError, match=match) as e:
        _run(real_ssp / "ssp" / "playback.ssp", tmp_path / "out", stop_time=1.5,
             sets=[f"ImuPlayback.file={f}", "Ins.align_end_s=1.0"])
    assert "ImuPlayback" in str(e.value)
    assert not (tmp_path / "out" / "result.csv").exists()


def test_run_past_the_end_fails_in_the_step_without_stop_time(real_fmus, tmp_path):
    """A master that does not give the stop time: the step past the end fails (fmi2Discard +
    an error-category message naming the file and line), the outputs keep their last valid,
    finite values; with hold_at_end the last rates are held."""


    f = _static_csv(tmp_path / "short.csv", n=50)
    path = real_fmus["ImuPlayback"]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    for hold in (False, True):
        d = extract(str(path))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="ImuPlayback",
                        instanceName="pb")
        with fmulog.collecting() as log:
            fmu.instantiate(callbacks=fmulog.CALLBACKS, loggingOn=True)
            fmu.setupExperiment(startTime=0.0)   # no stop time
            fmu.enterInitializationMode()
            fmu.setString([vr["file"]], [str(f)])
            fmu.setBoolean([vr["hold_at_end"]], [hold])
            fmu.exitInitializationMode()
            failed = None
            for k in range(100):
                try:
                    fmu.doStep(currentCommunicationPoint=k * 0.01, communicationStepSize=0.01)
                except FMICallException as e:
                    failed = (k, e.status)
                    break
            out = fmu.getReal([vr["dv_y_mps"], vr["omega_ib_b_x_radps"]])
            msgs = [r[3] for r in log if r[1] >= 3]
        if hold:
            assert failed is None and out[0] == pytest.approx(9.8 * 0.01)
        else:
            assert failed == (49, 2)  # fmi2Discard at the step [0.49, 0.50]
            assert any("short.csv: line 51: the record ends at 0.49 s" in m for m in msgs), msgs
            assert all(math.isfinite(x) for x in out)
        fmu.terminate()
        fmu.freeInstance()


def test_record_inside_the_ssp_and_cli(real_ssp, tmp_path, monkeypatch, capsys):
    """`sins-fmu record` then `sins-fmu run ssp/playback.ssp --set ImuPlayback.file=resources/...`
    with the record carried in the archive; the truth columns give the error columns."""

    monkeypatch.chdir(tmp_path)
    assert cli.main(["record", str(real_ssp / "ssp" / "loop.ssp"), "--out", "rec.csv",
                     "--stop-time", "1.0", "--no-progress"]) == 0
    ssp = tmp_path / "pb.ssp"
    shutil.copy(real_ssp / "ssp" / "playback.ssp", ssp)
    add_resources(ssp, [tmp_path / "rec.csv"])
    tmpd = tmp_path / "tmpd"
    tmpd.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmpd))
    assert cli.main(["run", str(ssp), "--ssv", "rec.ins.ssv", "--set",
                     "ImuPlayback.file=resources/rec.csv", "--out", "out", "--no-progress",
                     "--output-interval", "0.5"]) == 0
    assert not list(tmpd.glob("sins_rec_*"))              # the record's copy is removed after the run
    out = capsys.readouterr().out
    assert "playback: " in out and "recorded values pass through" in out
    r = load_result(tmp_path / "out" / "result.csv")
    assert "err_heading_deg" in r.dtype.names and len(r) == 3
    assert (tmp_path / "out" / "errors.png").is_file()
    live = _run(real_ssp / "ssp" / "loop.ssp", tmp_path / "live", stop_time=1.0, output_interval_s=0.5)
    assert live["final"]["heading_deg"] == pytest.approx(r["err_heading_deg"][-1], rel=1e-12, abs=0)


# ---- the real records (small slices) -------------------------------------------------------

def _psins_slice(tmp_path, first_row, n):
    lines = LASERGYRO.read_text().splitlines()
    head = [ln for ln in lines if ln.startswith("%") or not ln.strip()]
    data = [ln for ln in lines if ln.strip() and not ln.startswith("%")]
    f = tmp_path / "slice.imu"
    f.write_text("\n".join(head + data[:3] + data[3 + first_row:3 + first_row + n]) + "\n")
    return f


def test_lasergyro_slice_alignment(real_ssp, tmp_path):
    """380 s of the quiet stretch (record 600-980 s), aligned from a heading 5 deg off the
    header's: the gyrocompass heading agrees with the header's yaw0 and with the analytic coarse
    alignment of the same data (mean specific force = up, mean rate x up = east) within what the
    parked vehicle's slow attitude creep allows (0.01 deg of tilt over the stretch is 0.1 deg/h of
    apparent rate against 12.4 deg/h of horizontal Earth rate); on WGS84 the levels agree with the
    mean specific force (the normal gravity is along the ellipsoid normal)."""
    f = _psins_slice(tmp_path, 60000, 38000)
    p = lasergyro_parameters(DATA, psi0_deg=-85.6)
    p.update({"ImuPlayback.file": str(f), "ImuPlayback.time_offset_s": 0.0, "Ins.align_end_s": 380.0})
    sets = [f"{k}={v}" for k, v in p.items()]
    _run(real_ssp / "ssp" / "playback.ssp", tmp_path / "lg", stop_time=380.0, sets=sets)
    r = load_result(tmp_path / "lg" / "result.csv")
    psi, theta, gamma = (math.degrees(r[f"Ins.{q}"][-1]) for q in ("psi_rad", "theta_rad", "gamma_rad"))
    body = records.to_body(records.read_record(f))
    w = body.incr[1:, :3].sum(0) / 380.0
    fm = body.incr[1:, 3:].sum(0) / 380.0
    up = fm / np.linalg.norm(fm)
    east = np.cross(w, up)
    east /= np.linalg.norm(east)
    north = np.cross(up, east)
    psi_ref = math.degrees(math.atan2(-east[0], north[0]))
    assert abs(psi - psi_ref) < 0.35, (psi, psi_ref)
    assert abs(psi - (-90.6)) < 0.2, psi
    assert abs(theta - math.degrees(math.asin(up[0]))) < 0.02
    # (on the sphere the level would differ by the centrifugal tilt, 0.092 deg for this east-facing
    # vehicle: U^2 R sin(phi) cos(phi) / g of roll)
    assert abs(gamma - math.degrees(math.asin(-up[2]))) < 0.01, gamma


def test_psins_attitude_conversion():
    """PSINS (pitch, roll, yaw) -> our Euler-Krylov angles through the DCMs: equal values for the
    PSINS ordering, and the body velocity of the moving car is forward."""

    for att in ((0.1, -0.2, 0.3), (-0.05, 0.02, -1.5), (0.3, 0.4, 2.9)):
        psi, theta, gamma = psins_to_euler_krylov(*att)
        c = P_NAV @ psins_cnb(*att) @ P_BODY.T
        assert np.allclose(quat_to_dcm(euler_krylov_to_quat(psi, theta, gamma)), c, atol=1e-14)
    assert psins_to_euler_krylov(0.0, 0.0, 0.3)[0] == pytest.approx(0.3)  # both ccw from north
    assert psins_to_euler_krylov(0.2, 0.0, 0.0)[1] == pytest.approx(0.2)  # nose up
    assert psins_to_euler_krylov(0.0, 0.2, 0.0)[2] == pytest.approx(0.2)  # right wing down
    if MEMS.is_file():
        from scipy.io import loadmat  # noqa: PLC0415 - scipy.io (0.8 s) only when a .mat file is read

        ref = loadmat(str(MEMS))["fogavp"][0]
        vb = psins_cnb(*ref[:3]).T @ ref[3:6]
        assert vb[1] > 10 * abs(vb[0]) and vb[1] > 10 * abs(vb[2])


def test_mems_parameters_read_by_our_mat_parser_are_loadmats():
    """mems_parameters reads the .mat with the project's parser (sins_core.record_mat, not
    scipy.io.loadmat): its values are those loadmat reads, bit for bit."""
    from scipy.io import loadmat  # noqa: PLC0415 - scipy.io (0.8 s) only when a .mat file is read

    m = loadmat(str(MEMS))
    pitch, roll, yaw, ve, vn, vu, lat, lon, h, t = m["fogavp"][0]
    d = mems_parameters(DATA, bias=True, mount=-1.0)
    assert (d["Ins.lat0_rad"], d["Ins.lon0_rad"], d["Ins.alt0_m"]) == (lat, lon, h)
    assert (d["Ins.v_north0_mps"], d["Ins.v_east0_mps"], d["Ins.v_up0_mps"]) == (vn, ve, vu)
    assert d["ImuPlayback.time_offset_s"] == t
    assert (d["Ins.psi0_rad"], d["Ins.theta0_rad"], d["Ins.gamma0_rad"]) == psins_to_euler_krylov(pitch, roll, yaw)
    eb, db, mu = (np.ravel(m[k]) for k in ("eb0", "db0", "mu0"))
    for i, a in enumerate("xyz"):
        assert d[f"ImuPlayback.gyro_bias_{a}_radps"] == eb[i] and d[f"ImuPlayback.accel_bias_{a}_mps2"] == db[i]
    assert [d[f"ImuPlayback.mount_{a}_rad"] for a in "xyz"] == [-mu[1], -mu[2], -mu[0]]   # PSINS y, z, x


def test_mems_slice_bias_removal(real_ssp, tmp_path):
    """10 s of the car record from the FOG reference: removing the published biases cuts the
    position error against the reference (accelerometer bias 0.07 m/s^2: 3.5 m in 10 s) by more
    than 4x."""
    from scipy.io import loadmat, savemat  # noqa: PLC0415 - scipy.io (0.8 s) only when a .mat file is read


    m = loadmat(str(MEMS))
    f = tmp_path / "mems10.mat"
    savemat(str(f), {k: m[k] for k in ("eb0", "db0", "mu0")} | {"mimu": m["mimu"][:1101],
                                                                   "fogavp": m["fogavp"][:110]})
    err = {}
    for bias in (False, True):
        p = mems_parameters(DATA, bias=bias)
        p["ImuPlayback.file"] = str(f)
        d = tmp_path / f"m{bias}"
        _run(real_ssp / "ssp" / "playback.ssp", d, stop_time=10.0, output_interval_s=0.1,
             sets=[f"{k}={v}" for k, v in p.items()])
        err[bias] = mems_errors(d, DATA)
    raw, fixed = err[False]["horizontal_m"][-1], err[True]["horizontal_m"][-1]
    assert raw > 4 * fixed and fixed < 1.0, (raw, fixed)
    assert abs(err[True]["heading_deg"][-1]) < abs(err[False]["heading_deg"][-1])


def test_playback_fmu_state_rollback(real_fmus, tmp_path):
    """ImuPlayback's FMU state: save at step 30, play to step 160 (across output blocks), restore,
    play again: every output bit-identical; the model description says canGetAndSetFMUstate."""


    rng = np.random.default_rng(3)
    rows = [HEAD] + [f"{k * 0.01!r}," + ",".join(repr(float(x)) for x in rng.normal(size=6)) + ",100.0\n"
                     for k in range(400)]
    f = tmp_path / "rand.csv"
    f.write_text("".join(rows))
    path = real_fmus["ImuPlayback"]
    md = read_model_description(str(path))
    assert md.coSimulation.canGetAndSetFMUstate
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="ImuPlayback",
                    instanceName="pb")
    with fmulog.collecting():
        fmu.instantiate(callbacks=fmulog.CALLBACKS, loggingOn=True)
        fmu.setupExperiment(startTime=0.0, stopTime=3.0)
        fmu.enterInitializationMode()
        fmu.setString([vr["file"]], [str(f)])
        fmu.exitInitializationMode()

        def play(k0, k1):
            rows = []
            for k in range(k0, k1):
                fmu.doStep(currentCommunicationPoint=k * 0.01, communicationStepSize=0.01)
                rows.append(fmu.getReal(outs))
            return np.array(rows)

        play(0, 30)
        state = fmu.getFMUstate()
        first = play(30, 160)
        fmu.setFMUstate(state)
        again = play(30, 160)
        fmu.freeFMUstate(state)
        fmu.terminate()
        fmu.freeInstance()
    assert np.all(np.isfinite(first)) and np.ptp(first[:, 0]) > 0
    np.testing.assert_array_equal(first, again)


# ---- the Ins initial conditions travel with the record (docs/playback.md) -------------------

def _record_loop(real_ssp, tmp_path, name, stop=1.0):
    return recorder.record(real_ssp / "ssp" / "loop.ssp", tmp_path / name, stop_time=stop)


@pytest.mark.parametrize("ext", [".csv", ".npz"])
def test_record_carries_the_ins_parameters(real_ssp, tmp_path, ext):
    """The record's metadata holds the same Ins parameters as its <stem>.ins.ssv."""
    info = _record_loop(real_ssp, tmp_path, f"rec{ext}")
    meta = json.loads(records.read_record(info["record"]).meta["ins_parameters"])
    side = {k: p.value for k, p in read_ssv(info["ins_ssv"]).items()}
    assert meta == side
    assert meta["Ins.lat0_rad"] == math.radians(55.75) and meta["Ins.lon0_rad"] == math.radians(37.6)


def test_playback_without_ssv_applies_the_records_initial_state(real_ssp, tmp_path, monkeypatch, capsys):
    """`sins-fmu run ssp/playback.ssp --set ImuPlayback.file=rec.npz` (no --ssv) navigates as the
    live run (bit for bit: the record's Ins parameters are applied); --set Ins.lat0_rad still wins."""
    monkeypatch.chdir(tmp_path)
    _record_loop(real_ssp, tmp_path, "rec.npz")
    pb = str(real_ssp / "ssp" / "playback.ssp")
    common = ["--no-progress", "--no-plots", "--output-interval", "0.5"]
    assert cli.main(["run", pb, "--set", "ImuPlayback.file=rec.npz", "--out", "plain"] + common) == 0
    live = _run(real_ssp / "ssp" / "loop.ssp", tmp_path / "live", stop_time=1.0, output_interval_s=0.5)
    a, b = load_result(tmp_path / "live" / "result.csv"), load_result(tmp_path / "plain" / "result.csv")
    cols = [n for n in b.dtype.names if n.startswith("Ins.")]
    assert len(cols) > 20
    for n in cols:
        assert np.array_equal(a[n], b[n]), n
    assert abs(live["final"]["north_m"]) < 1e-6
    lat = math.radians(55.75) + 1e-4
    assert cli.main(["run", pb, "--set", "ImuPlayback.file=rec.npz", f"Ins.lat0_rad={lat!r}",
                     "--out", "moved"] + common) == 0
    m = load_result(tmp_path / "moved" / "result.csv")
    assert m["Ins.lat_rad"][0] == pytest.approx(lat, abs=1e-15)   # the explicit value, not the record's
    assert m["err_north_m"][0] == pytest.approx(1e-4 * (6.371e6 + 100.0), rel=1e-6)


def test_playback_of_a_record_without_initial_conditions_stops_with_exit_2(real_ssp, tmp_path,
                                                                            monkeypatch, capsys):
    """A record with truth but no Ins parameters, the Ins starting elsewhere: exit 2 naming the
    parameters and the --ssv file; with that --ssv (or the start --set) it runs."""
    monkeypatch.chdir(tmp_path)
    info = _record_loop(real_ssp, tmp_path, "rec.npz")
    raw = records.read_record("rec.npz")
    meta = {k: v for k, v in raw.meta.items() if k != "ins_parameters"}
    records.write_npz(tmp_path / "bare.npz", raw.t, rate=raw.rate, incr=raw.incr, columns=raw.columns, meta=meta)
    (tmp_path / "bare.ins.ssv").write_bytes(Path(info["ins_ssv"]).read_bytes())
    pb = str(real_ssp / "ssp" / "playback.ssp")
    common = ["--no-progress", "--no-plots", "--output-interval", "0.5"]
    capsys.readouterr()
    assert cli.main(["run", pb, "--set", "ImuPlayback.file=bare.npz", "--out", "bad"] + common) == 2
    err = capsys.readouterr().err
    assert "Ins.lat0_rad" in err and "Ins.lon0_rad" in err and "--ssv bare.ins.ssv" in err
    assert "Traceback" not in err and not (tmp_path / "bad" / "result.csv").exists()
    assert cli.main(["run", pb, "--ssv", "bare.ins.ssv", "--set", "ImuPlayback.file=bare.npz",
                     "--out", "good"] + common) == 0
    assert cli.main(["run", pb, "--set", "ImuPlayback.file=bare.npz", f"Ins.lat0_rad={math.radians(55.75)!r}",
                     f"Ins.lon0_rad={math.radians(37.6)!r}", "--out", "set"] + common) == 0
