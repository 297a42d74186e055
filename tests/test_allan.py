"""Allan analysis: readers, fit (round trip and the real PSINS record), SSV, CLI, bad input."""

import math
from pathlib import Path

import numpy as np
import pytest

from sins_core.noise import AllanCoefficients, synthesize
from sins_fmu.allan import allan_deviation, analyse_record, fit_allan
from sins_fmu.allan_cli import main
from sins_fmu.allan_io import ARCSEC, read_csv, read_psins
from sins_fmu.allan_ssv import imu_parameters, read_imu_ssv, write_imu_ssv
from sins_fmu.errors import InputError

LASERGYRO = Path(__file__).resolve().parents[2] / "shared" / "data" / "psins" / "lasergyro.imu"
QUIET = (600.0, 1500.0)


@pytest.fixture(scope="module")
def lasergyro():
    """The real record, read once for this module."""
    if not LASERGYRO.is_file():
        pytest.skip(f"real IMU record not found: {LASERGYRO}")
    return read_psins(LASERGYRO)


@pytest.fixture(scope="module")
def quiet_fits(lasergyro):
    return analyse_record(lasergyro.window(*QUIET))


# ---------------------------------------------------------------------------- round trip
def test_round_trip_recovers_coefficients():
    """Synthesize N, B (t_c 20 s), K, q over 10 seeds; the fit recovers N and K within 10 %,
    B within 20 % (medians), and flags (almost) nothing as motion."""
    H, n = 0.1, 40000
    N, t_c = 1e-4, 20.0
    B = 3 * N / math.sqrt(1.89 * t_c) / 0.664       # GM peak 3x the white level there
    K = 0.664 * B * math.sqrt(3 / 200)              # RRW reaches the B level at 200 s
    truth = AllanCoefficients(N=N, B=B, t_c=t_c, K=K, q=N * math.sqrt(H))
    ratios, flagged, total = [], 0, 0
    for seed in range(10):
        x = synthesize([truth], np.random.default_rng(seed), H, n)[:, 0] / H
        cu = allan_deviation(x, 1 / H)
        f = fit_allan(cu.taus, cu.adev, cu.err, cu.n_clusters)
        ratios.append([f.coefs.N / N, f.coefs.B / B, f.coefs.K / K])
        flagged += int(f.motion.sum())
        total += len(cu.taus)
    med = np.median(ratios, axis=0)
    print("round-trip medians N, B, K:", med)
    assert abs(med[0] - 1) < 0.10 and abs(med[2] - 1) < 0.10 and abs(med[1] - 1) < 0.20
    assert flagged <= 0.05 * total


# ----------------------------------------------------------------------------- real data
def test_real_record_quiet_stretch_synthesis_matches(lasergyro, quiet_fits):
    """Synthesize from the fit of 600-1500 s; over each channel's noise-dominated taus the
    synthesized Allan deviation (mean of 4 realizations) agrees with the record within 25 %
    where the record has >= 30 clusters (tau <= 30 s) and within max(25 %, 2 sigma) up to
    tau = 112 s (8 clusters).  The accelerometers' x and z are noise-dominated over 3-90 s."""
    rec = lasergyro.window(*QUIET)
    chans = list(quiet_fits)
    reps = 4
    coefs = [quiet_fits[c].coefs for c in chans] * reps
    x = synthesize(coefs, np.random.default_rng(0), rec.dt_s, len(rec.t_s)) / rec.dt_s
    for i, ch in enumerate(chans):
        f = quiet_fits[ch]
        avar = np.mean([allan_deviation(x[:, i + r * len(chans)], rec.rate_hz,
                                        f.curve.taus).adev ** 2 for r in range(reps)], axis=0)
        ratio = np.sqrt(avar) / f.curve.adev
        rel = 1 / np.sqrt(2 * (f.curve.n_clusters - 1))
        tol = np.where(f.curve.n_clusters >= 30, 0.25,
                       np.maximum(0.25, 2 * rel * math.sqrt(1 + 1 / reps)))
        sel = f.noise
        print(ch, "noise-dominated", f.noise_ranges(), "ratio",
              np.round(ratio[sel], 2).tolist())
        assert sel.sum() >= 4
        assert np.all(np.abs(ratio[sel] - 1) <= tol[sel]), (ch, ratio[sel], tol[sel])
    for ch in ("accel_x", "accel_z"):
        f = quiet_fits[ch]
        span = (f.curve.taus >= 3.0) & (f.curve.taus <= 90.0)
        assert np.all(f.noise[span]), (ch, f.noise_ranges())


def test_real_record_gyros_are_motion_dominated_below_a_second(quiet_fits):
    """The vibration / rocking hump at 0.1-1 s: all three gyros say motion, not noise."""
    for ch in ("gyro_x", "gyro_y", "gyro_z"):
        f = quiet_fits[ch]
        span = (f.curve.taus >= 0.12) & (f.curve.taus <= 0.6)
        assert np.all(f.motion[span]), (ch, f.motion_ranges())


def test_full_record_short_taus_flagged_as_motion(lasergyro):
    """Whole record (rocking in minutes 0-10, 16, 25-31): every channel is motion-dominated
    over 0.12-0.6 s; the accelerometers are noise-dominated beyond 30 s."""
    fits = analyse_record(lasergyro)
    for ch, f in fits.items():
        short = (f.curve.taus >= 0.12) & (f.curve.taus <= 0.6)
        assert np.all(f.motion[short]), (ch, f.motion_ranges())
        assert f.coefs.q == lasergyro.quantization[ch]        # the LSB, fixed
        if ch.startswith("accel"):
            long = (f.curve.taus >= 30.0) & (f.curve.taus <= 200.0)
            assert np.all(f.noise[long]), (ch, f.noise_ranges())


# ------------------------------------------------------------------------------- readers
def _write(path, text):
    path.write_text(text)
    return path


def _csv(tmp_path, header, rows, name="rec.csv"):
    lines = [header] + [",".join(r) for r in rows]
    return _write(tmp_path / name, "\n".join(lines) + "\n")


def test_read_csv_converts_units(tmp_path):
    n = 40
    rows = [[f"{0.01 * (k + 1):.2f}", "3600", "2", "9.81", "0.0981"] for k in range(n)]
    rec = read_csv(_csv(tmp_path, "t_s,gx[deg/h],dthy[arcsec],ay[m/s2],dvz[m/s]", rows))
    assert rec.dt_s == pytest.approx(0.01) and len(rec.t_s) == n
    assert list(rec.channels) == ["gyro_x", "gyro_y", "accel_y", "accel_z"]
    np.testing.assert_allclose(rec.channels["gyro_x"], math.radians(1.0))
    np.testing.assert_allclose(rec.channels["gyro_y"], 2 * ARCSEC / 0.01)
    np.testing.assert_allclose(rec.channels["accel_y"], 9.81)
    np.testing.assert_allclose(rec.channels["accel_z"], 9.81, rtol=1e-12)


PSINS_HEAD = """% PSINS-format SIMU log file
% comment
0 0 -90.6 0 0 0
34.2 108.9 380 0 10 9.780327
0.1 0.1 0.1 125 125 125
"""


def test_read_psins_axes_and_scales(tmp_path):
    rows = "\n".join("1 2 3 4 5 80" for _ in range(20))
    rec = read_psins(_write(tmp_path / "s.imu", PSINS_HEAD + rows + "\n"))
    a = 0.1 * ARCSEC / 0.01
    v = 125e-6 * 9.780327 / 0.01
    # ours x = file y, ours y = file z, ours z = file x
    assert rec.channels["gyro_x"][0] == pytest.approx(2 * a)
    assert rec.channels["gyro_y"][0] == pytest.approx(3 * a)
    assert rec.channels["gyro_z"][0] == pytest.approx(1 * a)
    assert rec.channels["accel_x"][0] == pytest.approx(5 * v)
    assert rec.channels["accel_y"][0] == pytest.approx(80 * v)       # up: +g
    assert rec.channels["accel_z"][0] == pytest.approx(4 * v)
    assert rec.quantization["gyro_x"] == pytest.approx(0.1 * ARCSEC)
    assert rec.t_s[0] == pytest.approx(0.01) and rec.first_line == 6


GOOD_ROWS = [[f"{0.01 * (k + 1):.2f}", "1e-5"] for k in range(40)]


def _bad(rows, k, value):
    rows = [list(r) for r in rows]
    rows[k] = value
    return rows


@pytest.mark.parametrize("header, rows, match", [
    ("t_s,gx[rad/s]", _bad(GOOD_ROWS, 5, ["0.06", "nan"]), r"line 7: column 'gx\[rad/s\]': "
                                                           r"value 'nan' is not finite"),
    ("t_s,gx[rad/s]", _bad(GOOD_ROWS, 5, ["0.06", "abc"]), r"line 7: .*'abc' is not a number"),
    ("t_s,gx[rad/s]", _bad(GOOD_ROWS, 5, ["0.05", "1e-5"]), r"line 7: duplicated time"),
    ("t_s,gx[rad/s]", _bad(GOOD_ROWS, 5, ["0.04", "1e-5"]), r"line 7: non-monotonic"),
    ("t_s,gx[rad/s]", _bad(GOOD_ROWS, 5, ["0.0605", "1e-5"]), r"line 7: non-uniform sampling"),
    ("t_s,gx[rad/s]", _bad(GOOD_ROWS, 5, ["0.06"]), r"line 7: 1 fields, the header has 2"),
    ("t_s,foo[rad/s]", GOOD_ROWS, r"line 1: unknown column 'foo'"),
    ("t_s,gx[furlong/s]", GOOD_ROWS, r"line 1: unknown unit 'furlong/s' for column 'gx'"),
    ("t_s,gx", GOOD_ROWS, r"line 1: column 'gx': expected name\[unit\]"),
    ("time,gx[rad/s]", GOOD_ROWS, r"line 1: no time column 't_s'"),
    ("t_s,gx[rad/s],dthx[rad]", [r + ["1e-7"] for r in GOOD_ROWS], r"same channel gyro_x"),
    ("t_s,gx[rad/s]", GOOD_ROWS[:5], r"5 samples; at least 16"),
])
def test_bad_csv_raises_naming_file_line_value(tmp_path, header, rows, match):
    path = _csv(tmp_path, header, rows)
    with pytest.raises(InputError, match=match) as e:
        read_csv(path)
    assert str(path) in str(e.value)


@pytest.mark.parametrize("body, match", [
    ("1 2 3 4 5\n", r"line 6: 5 fields, expected 6"),
    ("1 2 3 4 5 x\n", r"line 6: .*'x' is not a number"),
    ("1 2 nan 4 5 6\n", r"line 6: field 3: value 'nan' is not finite"),
])
def test_bad_psins_raises(tmp_path, body, match):
    path = _write(tmp_path / "bad.imu", PSINS_HEAD + body + "1 2 3 4 5 6\n" * 20)
    with pytest.raises(InputError, match=match) as e:
        read_psins(path)
    assert str(path) in str(e.value)


def test_bad_psins_header(tmp_path):
    head = PSINS_HEAD.replace("9.780327", "98.0")
    path = _write(tmp_path / "h.imu", head + "1 2 3 4 5 6\n" * 20)
    with pytest.raises(InputError, match=r"line 4: gravity 98.0"):
        read_psins(path)


def test_too_few_samples_for_tau_range(tmp_path):
    rows = [[f"{0.01 * (k + 1):.2f}", f"{1e-5 * ((k * 7919) % 13 - 6)}"] for k in range(400)]
    path = _csv(tmp_path, "t_s,gx[rad/s]", rows)
    rec = read_csv(path)
    with pytest.raises(InputError, match=r"rec.csv: 400 samples \(4 s\) are too few for "
                                         r"tau_max = 1 s: 8 clusters"):
        analyse_record(rec, tau_max=1.0)
    with pytest.raises(InputError, match=r"too few for tau = 2 s"):
        allan_deviation(rec.channels["gyro_x"], rec.rate_hz, [0.01, 2.0], source=str(path))
    with pytest.raises(InputError, match=r"time window \[10.0, 20.0\] s holds 0 samples"):
        rec.window(10.0, 20.0)


def test_fit_rejects_bad_curves():
    taus = np.array([1.0, 2.0, 4.0, 8.0])
    with pytest.raises(InputError, match="finite and > 0"):
        fit_allan(taus, np.array([1.0, np.nan, 1.0, 1.0]), np.full(4, 0.1))
    with pytest.raises(InputError, match="cannot fix unknown coefficient 'Q'"):
        fit_allan(taus, 1 / np.sqrt(taus), np.full(4, 0.01), fix={"Q": 1.0})


# ------------------------------------------------------------------------------------ SSV
def test_imu_ssv_round_trip(tmp_path):
    coefs = {"gyro_x": AllanCoefficients(N=1e-6, B=2e-7, t_c=30.0, K=3e-9, q=4.8e-7),
             "accel_z": AllanCoefficients(N=1e-4, B=5e-5, t_c=60.0, K=1e-6, q=1.2e-3)}
    path = write_imu_ssv(tmp_path / "noise.ssv", coefs)
    back = read_imu_ssv(path)
    assert back["gyro_x"] == coefs["gyro_x"] and back["accel_z"] == coefs["accel_z"]
    assert back["gyro_y"] == AllanCoefficients()           # written as zero noise
    names = set(imu_parameters(coefs))
    assert len(names) == 30
    for axis in "xyz":
        assert {f"Imu.gyro_arw_{axis}_radpsqrts", f"Imu.gyro_bi_{axis}_radps",
                f"Imu.gyro_bi_tc_{axis}_s", f"Imu.gyro_rrw_{axis}_radpspsqrts",
                f"Imu.gyro_quant_{axis}_rad", f"Imu.accel_vrw_{axis}_mpspsqrts",
                f"Imu.accel_bi_{axis}_mps2", f"Imu.accel_bi_tc_{axis}_s",
                f"Imu.accel_rrw_{axis}_mps2psqrts", f"Imu.accel_quant_{axis}_mps"} <= names
    text = path.read_text()
    assert 'unit="rad/s"' in text and 'unit="m/s2"' in text


# ------------------------------------------------------------------------------------ CLI
def test_cli_synth_then_fit(tmp_path, capsys):
    csv = tmp_path / "synth.csv"
    assert main(["allan", "synth", "--coef", "gyro:N=1e-4,B=2e-5,t_c=5", "--coef",
                 "accel:N=1e-3", "--duration", "400", "--rate", "50", "--seed", "1",
                 "--out", str(csv)]) == 0
    rec = read_csv(csv)
    assert rec.rate_hz == pytest.approx(50) and len(rec.channels) == 6
    ssv, out = tmp_path / "fit.ssv", tmp_path / "plots"
    assert main(["allan", "fit", str(csv), "--ssv", str(ssv), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "gyro_x:" in text and "noise-dominated  tau (s)" in text
    assert (out / "allan_synth.png").stat().st_size > 10000
    assert (out / "synth_synth.png").stat().st_size > 10000
    assert (out / "allan_synth.csv").is_file()
    fitted = read_imu_ssv(ssv)
    assert fitted["gyro_x"].N == pytest.approx(1e-4, rel=0.2)
    assert fitted["accel_y"].N == pytest.approx(1e-3, rel=0.2)


def test_cli_bad_input_exit_2(tmp_path, capsys):
    bad = _csv(tmp_path, "t_s,gx[rad/s]", _bad(GOOD_ROWS, 3, ["0.04", "inf"]))
    assert main(["allan", "fit", str(bad), "--no-plots", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sins-fmu: error: ") and str(bad) in err[0]
    assert "line 5" in err[0] and "'inf'" in err[0]
    assert main(["allan", "synth", "--coef", "gyro_w:N=1", "--duration", "1", "--rate", "10",
                 "--out", str(tmp_path / "x.csv")]) == 2
    assert main(["allan", "synth", "--coef", "gyro:N=-1", "--duration", "1", "--rate", "10",
                 "--out", str(tmp_path / "x.csv")]) == 2
    assert "noise coefficient N = -1.0" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["allan", "synth", "--coef", "gyro:N=1", "--out", str(tmp_path / "x.csv")])
    assert e.value.code == 2
