"""Allan analysis: readers, fit (round trip and the real PSINS record), SSV, CLI, bad input."""

import math

import numpy as np
import pytest

from repo_paths import LASERGYRO
from sins_core.noise import AllanCoefficients, synthesize
from sins_fmu.cli import main
from sins_fmu.exceptions import InputError
from sins_fmu.noise.adev import allan_deviation, default_taus
from sins_fmu.noise.analysis import analyse_record
from sins_fmu.noise.fit import fit_allan
from sins_fmu.noise.imu_ssv import imu_parameters, read_imu_ssv, write_imu_ssv
from sins_fmu.noise.plots import plot_allan, plot_synth_vs_record
from sins_fmu.noise.records import ImuRecord, read_record
from sins_fmu.noise.result import agreement_tolerance
from sins_fmu.noise.synthesis import synthesized_curves
from sins_fmu.noise.tilt import tilt_coherence

QUIET = (600.0, 1500.0)


@pytest.fixture(scope="module")
def lasergyro():
    """The real record, read once for this module."""
    return read_record(LASERGYRO)


@pytest.fixture(scope="module")
def quiet_fits(lasergyro):
    return analyse_record(lasergyro.window(*QUIET))


# ---------------------------------------------------------------------------- round trip
def test_round_trip_recovers_coefficients():
    """Synthesize N, B (t_c 5 s), K, Q and the count q (fixed, as for a PSINS record) in 20
    realizations; the fit recovers N, K and Q within 10 %, B within 20 % (medians), and flags
    (almost) nothing as motion.  (With 10 realizations the median of K still moved by +-12 %
    from one seed to the next: K shows only at the last taus.)"""
    H, n, reps = 0.1, 40000, 20
    N, t_c = 1e-4, 5.0
    B = 3 * N / math.sqrt(1.89 * t_c) / 0.664       # GM peak 3x the white level there
    K = 0.664 * B * math.sqrt(3 / 40)               # RRW reaches the B level at 40 s
    Q = N * math.sqrt(1 / 3)                        # white angle = white rate at 1 s
    q = N * math.sqrt(H)                            # a count of one white-noise step
    truth = AllanCoefficients(N=N, B=B, t_c=t_c, K=K, Q=Q, q=q)
    x = synthesize([truth] * reps, np.random.default_rng(0), H, n) / H
    ratios, flagged, total = [], 0, 0
    for i in range(reps):
        cu = allan_deviation(x[:, i], 1 / H)
        f = fit_allan(cu.taus, cu.adev, cu.err, cu.n_clusters, fix={"q": q})
        ratios.append([f.coefs.N / N, f.coefs.B / B, f.coefs.K / K, f.coefs.Q / Q])
        flagged += int(f.motion.sum())
        total += len(cu.taus)
        assert f.coefs.q == q and not np.any(f.reason == "below")
    med = np.median(ratios, axis=0)
    print("round-trip medians N, B, K, Q:", med)
    assert np.all(np.abs(med[[0, 2, 3]] - 1) < 0.10) and abs(med[1] - 1) < 0.20
    assert flagged <= 0.05 * total


def test_white_angle_noise_is_capped_by_the_record_at_short_taus():
    """An Allan curve that falls as 1/tau only beyond 1 s (white rate noise below): white angle
    noise explaining the fall would exceed the record at the short taus, so under the noise
    ceiling Q stays small and the steep taus are motion the model does not reproduce (their
    shape, or the record in excess of the model); the empirical fit
    (no ceiling) takes them as Q and ends far above the record at 0.01 s ('below')."""
    taus = np.geomspace(0.01, 100, 41)
    N, Q = 1e-4, 3e-4
    avar = N ** 2 / taus + 3 * Q ** 2 / taus ** 2 * taus ** 4 / (1 + taus ** 4)
    adev = np.sqrt(avar)
    err = adev * 0.02
    phys = fit_allan(taus, adev, err, fix={"q": 0.0}, tau_min=1.0)
    emp = fit_allan(taus, adev, err, fix={"q": 0.0}, tau_min=1.0, noise_ceiling=False)
    assert np.all(phys.model_adev <= adev * 1.05 * 1.011)      # the ceiling: 5 %, 1 sigma
    assert phys.coefs.Q < 0.1 * Q
    steep = (taus > 3) & (taus < 15)
    assert np.all(phys.unreproduced[steep]) and "excess" in phys.reason[steep]
    assert emp.coefs.Q > 0.5 * Q and emp.agree[taus >= 1.5].all()
    assert emp.model_adev[0] > 10 * adev[0] and emp.reason[0] == "below"


def test_q_and_Q_are_not_fitted_together():
    taus = np.geomspace(0.01, 10, 20)
    adev = np.sqrt(3 * 1e-6 ** 2 / taus ** 2 + 1e-5 ** 2 / taus)
    f = fit_allan(taus, adev, adev * 0.01)
    assert f.fixed["q"] == 0.0 and f.coefs.Q == pytest.approx(1e-6, rel=0.02)
    assert any("fitted as the white angle noise Q" in n for n in f.notes)
    g = fit_allan(taus, adev, adev * 0.01, fix={"Q": 0.0})
    assert g.coefs.Q == 0.0 and g.coefs.q == pytest.approx(math.sqrt(12) * 1e-6, rel=0.02)


# --------------------------------------------------------------------------- tilt coherence
def _tilting_record(tilt_amp, seed=0, n=60000, dt=0.01):
    """Six channels at rest (y up): white sensor noise plus a slow random tilt about x and z,
    seen by the gyros as its rate and by the accelerometers through gravity."""
    rng = np.random.default_rng(seed)
    k = np.exp(-np.arange(0, 2000) * dt / 5.0)         # 5-s smoothing of white noise
    theta = np.column_stack([np.convolve(rng.standard_normal(n + 2000), k, "valid")[:n + 1]
                             for _ in range(3)])
    theta *= tilt_amp / theta.std(axis=0)
    theta[:, 1] = 0.0
    g = np.array([0.0, 9.8, 0.0])
    rate = np.diff(theta, axis=0) / dt + 1e-5 / math.sqrt(dt) * rng.standard_normal((n, 3))
    mid = 0.5 * (theta[1:] + theta[:-1])
    force = g + np.cross(g, mid) + 1e-4 / math.sqrt(dt) * rng.standard_normal((n, 3))
    t = dt * np.arange(1, n + 1)
    chans = {f"gyro_{a}": rate[:, i] for i, a in enumerate("xyz")}
    chans.update({f"accel_{a}": force[:, i] for i, a in enumerate("xyz")})
    return ImuRecord("synthetic", t, dt, chans)


def test_tilt_coherence_finds_a_tilt_and_nothing_in_pure_noise():
    taus = default_taus(60000, 100.0, tau_min=1.0)
    tilted, why = tilt_coherence(_tilting_record(2e-4), taus)
    assert set(tilted) == {"gyro_x", "gyro_z", "accel_x", "accel_z"} and "gyro_y" in why
    span = taus <= 10.0
    for ch in ("gyro_x", "gyro_z", "accel_x", "accel_z"):
        share, sigma = tilted[ch]
        assert np.all(np.abs(share[span] - 1) < 0.15), (ch, share)
        assert np.all(share[span] - 2 * sigma[span] > 0.5), (ch, share, sigma)
    quiet, _ = tilt_coherence(_tilting_record(0.0), taus)
    for ch, (share, sigma) in quiet.items():
        assert not np.any(share - 2 * sigma >= 0.5), (ch, share, sigma)


# ----------------------------------------------------------------------------- real data
#: tau ranges (s) over which the fit of the quiet stretch reproduces the record with margin;
#: below them the record is motion that no noise model under the record reproduces
QUIET_AGREE = {"gyro_x": (36.1, 112.5), "gyro_y": (28.7, 112.5), "gyro_z": (45.3, 112.5),
               "accel_x": (1.49, 112.5), "accel_y": (11.6, 112.5), "accel_z": (0.95, 112.5)}


def test_real_record_quiet_stretch_synthesis_matches(lasergyro, quiet_fits):
    """Synthesize from the fit of 600-1500 s (16 realizations, Allan variances averaged):
    over each channel's stated range the model and the synthesized Allan deviation agree with
    the record within +-25 %, 2 sigma where the record's 1-sigma exceeds 12.5 % (the
    synthesized curve's own scatter added); accel_z over 1-90 s."""
    rec = lasergyro.window(*QUIET)
    reps = 16
    synth = synthesized_curves(quiet_fits, rec.rate_hz, len(rec.t_s), reps=reps, seed=0)
    for ch, (lo, hi) in QUIET_AGREE.items():
        f = quiet_fits[ch]
        span = (f.curve.taus >= lo * 0.99) & (f.curve.taus <= hi * 1.01)
        ratio = synth[ch].adev / f.curve.adev
        tol = agreement_tolerance(f.curve.adev, f.curve.err, reps)
        print(ch, f.agreement_ranges(), np.round(ratio[span], 2).tolist())
        assert np.all(f.agree[span]), (ch, f.agreement_ranges())
        assert np.all(np.abs(ratio[span] - 1) <= tol[span]), (ch, ratio[span], tol[span])
        assert not np.any(f.reason == "below")          # the noise stays under the record
    span = (quiet_fits["accel_z"].curve.taus >= 1.0) & (quiet_fits["accel_z"].curve.taus <= 90)
    assert np.all(quiet_fits["accel_z"].agree[span])


def test_real_record_quiet_stretch_says_where_it_is_motion(quiet_fits):
    """The horizontal gyros and accelerometers see one tilt (through gravity) over seconds to
    minutes: motion-dominated, and where the model reproduces it 'fitted empirically'; the
    gyros' steep fall from 0.3 s to 20 s is motion no noise under the record explains; the
    gyros' vibration hump at 0.1-0.6 s is motion too."""
    for ch in ("gyro_x", "gyro_z"):
        f = quiet_fits[ch]
        span = (f.curve.taus >= 1.0) & (f.curve.taus <= 90.0)
        assert np.all(f.motion[span]) and np.all(f.reason[span] == "tilt"), f.reason[span]
        assert np.all(f.empirical[(f.curve.taus >= 45) & (f.curve.taus <= 90)])
    for ch in ("accel_x", "accel_z"):
        f = quiet_fits[ch]
        span = (f.curve.taus >= 3.0) & (f.curve.taus <= 23.0)
        assert np.all(f.reason[span] == "tilt") and np.all(f.empirical[span]), f.reason[span]
        assert np.all(f.noise[f.curve.taus >= 71.0])
    f = quiet_fits["gyro_y"]
    steep = (f.curve.taus >= 0.3) & (f.curve.taus <= 18.0)
    assert np.all(f.unreproduced[steep]), f.reason[steep]
    assert np.all(f.noise[(f.curve.taus >= 28.7) & (f.curve.taus <= 90.0)])
    assert f.coefs.Q < 1e-6                               # capped by the 10-20 ms record
    for ch in ("gyro_x", "gyro_y", "gyro_z"):
        f = quiet_fits[ch]
        span = (f.curve.taus >= 0.12) & (f.curve.taus <= 0.6)
        assert np.all(f.motion[span]), (ch, f.motion_ranges())


def test_real_record_empirical_q_overshoots_the_short_taus(lasergyro):
    """Without the noise ceiling, Q takes the gyros' steep fall and the model reproduces
    1-90 s, but lies 4 to 40 times above the record at 10-50 ms: no sensor noise can."""
    fits = analyse_record(lasergyro.window(*QUIET), noise_ceiling=False, tilt_test=False)
    for ch in ("gyro_x", "gyro_y", "gyro_z"):
        f = fits[ch]
        span = (f.curve.taus >= 1.0) & (f.curve.taus <= 90.0)
        short = f.curve.taus <= 0.05
        ratio = f.model_adev[short] / f.curve.adev[short]
        assert np.all(f.agree[span]), (ch, f.agreement_ranges())
        assert np.all(ratio > 4) and np.max(ratio) > 12, (ch, ratio)
        assert np.all(f.reason[short] == "below")


#: the stated-range mode (``--fit-range 1:90``): taus (s) over which every channel's model and
#: synthesized curve reproduce the record; accel_y cannot below 2.95 s (see the test)
FIT_RANGE = (1.0, 90.0)
RANGE_AGREE = {"gyro_x": (1.19, 89.61), "gyro_y": (1.19, 89.61), "gyro_z": (1.19, 89.61),
               "accel_x": (1.19, 89.61), "accel_y": (2.95, 89.61), "accel_z": (1.19, 89.61)}
RANGE_REPS = 64


@pytest.fixture(scope="module")
def range_fits(lasergyro):
    return analyse_record(lasergyro.window(*QUIET), fit_range=FIT_RANGE)


def test_real_record_stated_range_synthesis_matches(lasergyro, range_fits):
    """Stated-range fit of 600-1500 s over 1-90 s, 64 synthesized realizations: model and
    synthesized Allan deviation agree with the record within +-25 % (2 sigma at long tau,
    ``agreement_tolerance``) at every tau of 1-90 s for five channels; accel_y, whose record
    falls faster than 1/tau from 2.35 s to 4.65 s, over 2.95-90 s, and the fit says why."""
    rec = lasergyro.window(*QUIET)
    synth = synthesized_curves(range_fits, rec.rate_hz, len(rec.t_s), reps=RANGE_REPS, seed=0)
    for ch, (lo, hi) in RANGE_AGREE.items():
        f = range_fits[ch]
        t = f.curve.taus
        span = (t >= lo * 0.999) & (t <= hi * 1.001)
        assert f.reached == pytest.approx((lo, hi), rel=1e-3), (ch, f.reached)
        assert np.array_equal(f.fitted, span), (ch, f.fitted_range())
        assert f.fit_range == FIT_RANGE and f.max_dev <= 1.0
        ratio = synth[ch].adev / f.curve.adev
        tol = agreement_tolerance(f.curve.adev, f.curve.err, RANGE_REPS)
        print(ch, f.estimator, round(f.max_dev, 2), np.round(ratio[span], 2).tolist())
        assert np.all(f.agree[span]), (ch, f.agreement_ranges())
        assert np.all(np.abs(ratio[span] - 1) <= tol[span]), (ch, ratio[span], tol[span])
        assert any("empirical description" in n for n in f.notes), f.notes
    whole = (range_fits["gyro_x"].curve.taus >= 1.0) & (range_fits["gyro_x"].curve.taus <= 90)
    assert all(np.all(range_fits[c].agree[whole]) for c in RANGE_AGREE if c != "accel_y")
    assert {range_fits[c].estimator for c in ("gyro_x", "gyro_z")} == {"minimax"}
    assert {range_fits[c].estimator for c in ("gyro_y", "accel_x", "accel_z")} == {"wls"}
    why = [n for n in range_fits["accel_y"].notes if n.startswith("no sum of the noise terms")]
    assert len(why) == 1 and "falls by a factor 3.50 from 2.35 s to 4.65 s" in why[0], why
    assert "a factor 1.98" in why[0] and "by 3.30 at most" in why[0] and "2.95-89.6 s" in why[0]


def test_real_record_stated_range_still_says_where_it_is_motion(range_fits):
    """In the stated-range mode the per-tau classification stands: the horizontal channels'
    tilt over seconds to minutes is motion (fitted empirically), the gyros' vibration hump at
    0.1-0.6 s is motion, and the gyros' white angle noise Q that the 1-90 s fall takes puts the
    model far above the record at 10-50 ms (no sensor noise can)."""
    for ch in ("gyro_x", "gyro_z"):
        f = range_fits[ch]
        span = (f.curve.taus >= 1.0) & (f.curve.taus <= 90.0)
        assert np.all(f.reason[span] == "tilt") and np.all(f.empirical[span]), f.reason[span]
    for ch in ("accel_x", "accel_z"):
        f = range_fits[ch]
        span = (f.curve.taus >= 3.0) & (f.curve.taus <= 23.0)
        assert np.all(f.reason[span] == "tilt") and np.all(f.empirical[span]), f.reason[span]
    for ch in ("gyro_x", "gyro_y", "gyro_z"):
        f = range_fits[ch]
        span = (f.curve.taus >= 0.12) & (f.curve.taus <= 0.6)
        assert np.all(f.motion[span] | (f.reason[span] == "below")), (ch, f.reason[span])
    for ch in ("gyro_x", "gyro_y"):
        f = range_fits[ch]
        short = f.curve.taus <= 0.05
        assert np.all(f.reason[short] == "below"), (ch, f.reason[short])
        assert np.all(f.model_adev[short] / f.curve.adev[short] > 2), ch
    f = range_fits["accel_y"]
    assert np.any(f.reason[(f.curve.taus >= 1.0) & (f.curve.taus < 2.95)] == "shape")


def test_cli_fit_range(capsys, tmp_path):
    """``--fit-range 1:90`` prints the stated-range lines; combined with --tau-min: exit 2."""
    args = ["allan", "fit", str(LASERGYRO), "--t-start", "600", "--t-end", "1500",
            "--no-plots", "--out", str(tmp_path)]
    assert main(args + ["--fit-range", "1:90"]) == 0
    out = capsys.readouterr().out
    assert out.count("EMPIRICAL description") == 6
    assert "stated range 1-90 s: the model reproduces 1.19-89.6 s;" in out
    assert "stated range 1-90 s: the model reproduces 2.95-89.6 s only" in out
    assert "minimax" in out and "motion-dominated, not reproduced" in out
    assert main(args + ["--fit-range", "1:90", "--tau-min", "1"]) == 2
    assert "do not combine it" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(args + ["--fit-range", "90:1"])


def test_full_record_short_taus_flagged_as_motion(lasergyro):
    """Whole record (rocking in minutes 0-10, 16, 25-31): every channel is motion-dominated
    over 0.12-0.6 s; the horizontal accelerometers see the tilt over 3-60 s and are
    noise-dominated beyond 116 s."""
    fits = analyse_record(lasergyro)
    for ch, f in fits.items():
        short = (f.curve.taus >= 0.12) & (f.curve.taus <= 0.6)
        assert np.all(f.motion[short]), (ch, f.motion_ranges())
        assert f.coefs.q == lasergyro.quantization[ch]        # the LSB, fixed
    for ch in ("accel_x", "accel_z"):
        f = fits[ch]
        tilt = (f.curve.taus >= 3.0) & (f.curve.taus <= 60.0)
        assert np.all(f.reason[tilt] == "tilt"), (ch, f.reason[tilt])
        assert np.all(f.noise[f.curve.taus >= 116.0]), (ch, f.noise_ranges())


# ------------------------------------------------------------------------------- readers
RAD_PER_ARCSEC_REF = math.pi / 180.0 / 3600.0   # independent of sins_core.units


def _write(path, text):
    path.write_text(text)
    return path


def _csv(tmp_path, header, rows, name="rec.csv"):
    lines = [header] + [",".join(r) for r in rows]
    return _write(tmp_path / name, "\n".join(lines) + "\n")


def test_old_dialect_is_read_by_the_one_csv_reader(tmp_path):
    """An old-dialect Allan CSV (t_s, gx[deg/h], ay[m/s2]) goes through sins_core's CSV reader:
    the columns it has are its channels, in SI, with the deprecation note; its increments (dthy
    [arcsec], dvz) are the mean rates over each interval, the first row's interval unused."""
    n = 40
    rates = _csv(tmp_path, "t_s,gx[deg/h],ay[m/s2]", [[f"{0.01 * (k + 1):.2f}", "3600", "9.81"] for k in range(n)])
    notes = []
    rec = read_record(rates, notes=notes)
    assert rec.dt_s == pytest.approx(0.01) and len(rec.t_s) == n
    assert list(rec.channels) == ["gyro_x", "accel_y"]
    np.testing.assert_allclose(rec.channels["gyro_x"], math.radians(1.0), rtol=1e-15)
    np.testing.assert_allclose(rec.channels["accel_y"], 9.81, rtol=1e-15)
    assert any("deprecated" in x and str(rates) in x for x in notes)
    incr = _csv(tmp_path, "t_s,dthy[arcsec],dvz[m/s]", [[f"{0.01 * (k + 1):.2f}", "2", "0.0981"] for k in range(n)],
                name="incr.csv")
    rec = read_record(incr)
    assert list(rec.channels) == ["gyro_y", "accel_z"] and len(rec.t_s) == n - 1
    np.testing.assert_allclose(rec.channels["gyro_y"], 2 * RAD_PER_ARCSEC_REF / 0.01, rtol=1e-12)
    np.testing.assert_allclose(rec.channels["accel_z"], 9.81, rtol=1e-12)


PSINS_HEAD = """% PSINS-format SIMU log file
% comment
0 0 -90.6 0 0 0
34.2 108.9 380 0 10 9.780327
0.1 0.1 0.1 125 125 125
"""


def test_read_psins_axes_and_scales(tmp_path):
    rows = "\n".join("1 2 3 4 5 80" for _ in range(20))
    rec = read_record(_write(tmp_path / "s.imu", PSINS_HEAD + rows + "\n"))
    a = 0.1 * RAD_PER_ARCSEC_REF / 0.01
    v = 125e-6 * 9.780327 / 0.01
    # ours x = file y, ours y = file z, ours z = file x
    assert rec.channels["gyro_x"][0] == pytest.approx(2 * a)
    assert rec.channels["gyro_y"][0] == pytest.approx(3 * a)
    assert rec.channels["gyro_z"][0] == pytest.approx(1 * a)
    assert rec.channels["accel_x"][0] == pytest.approx(5 * v)
    assert rec.channels["accel_y"][0] == pytest.approx(80 * v)       # up: +g
    assert rec.channels["accel_z"][0] == pytest.approx(4 * v)
    assert rec.quantization["gyro_x"] == pytest.approx(0.1 * RAD_PER_ARCSEC_REF)
    assert rec.quantization["accel_y"] == pytest.approx(125e-6 * 9.780327)
    assert rec.t_s[0] == pytest.approx(0.01) and rec.first_line == 6


GOOD_ROWS = [[f"{0.01 * (k + 1):.2f}", "1e-5"] for k in range(40)]


def _bad(rows, k, value):
    rows = [list(r) for r in rows]
    rows[k] = value
    return rows


@pytest.mark.parametrize("header, rows, match", [
    ("t_s,gx[rad/s]", _bad(GOOD_ROWS, 5, ["0.06", "nan"]), r"line 7, column 'gx\[rad/s\]': value 'nan' is not finite"),
    ("t_s,gx[rad/s]", _bad(GOOD_ROWS, 5, ["0.06", "abc"]), r"line 7, column 'gx\[rad/s\]': 'abc' is not a number"),
    ("t_s,gx[rad/s]", _bad(GOOD_ROWS, 5, ["0.05", "1e-5"]), r"line 7, column 't': time stamp 0.05 s is duplicated"),
    ("t_s,gx[rad/s]", _bad(GOOD_ROWS, 5, ["0.04", "1e-5"]), r"line 7, column 't': .* is decreasing"),
    ("t_s,gx[rad/s]", _bad(GOOD_ROWS, 5, ["0.0605", "1e-5"]), r"line 7: non-uniform sampling"),
    ("t_s,gx[rad/s]", _bad(GOOD_ROWS, 5, ["0.06"]), r"line 7: 1 fields, the header has 2"),
    ("t_s,foo[rad/s]", GOOD_ROWS, r"line 1, column 'foo': unknown column 'foo' .*old Allan dialect: t_s, gx"),
    ("t_s,gx[furlong/s]", GOOD_ROWS, r"line 1, column 'gx': unit 'furlong/s' is not a gyro rate unit"),
    ("t_s,gx[m/s]", GOOD_ROWS, r"line 1, column 'gx': unit 'm/s' is not a gyro rate unit \(units of rad/s"),
    ("t_s,gx", GOOD_ROWS, r"line 1, column 'gx': column 'gx' has no unit"),
    ("t_s,gx[rad/s],gy[deg/s]", [r + ["1e-7"] for r in GOOD_ROWS[:3]], r"3 sample\(s\), at least 4"),
    ("t_s,gx[rad/s]", GOOD_ROWS[:5], r"5 samples; at least 16"),
])
def test_bad_csv_raises_naming_file_line_value(tmp_path, header, rows, match):
    path = _csv(tmp_path, header, rows)
    with pytest.raises(InputError, match=match) as e:
        read_record(path)
    assert str(e.value).startswith(f"{path}: ") and "\n" not in str(e.value)


@pytest.mark.parametrize("body, match", [
    ("1 2 3 4 5\n", r"line 6: 5 fields, expected 6"),
    ("1 2 3 4 5 x\n", r"line 6, column 'dv_z': 'x' is not an integer count"),
    ("1 2 nan 4 5 6\n", r"line 6, column 'dtheta_z': value 'nan' is not finite"),
])
def test_bad_psins_raises(tmp_path, body, match):
    path = _write(tmp_path / "bad.imu", PSINS_HEAD + body + "1 2 3 4 5 6\n" * 20)
    with pytest.raises(InputError, match=match) as e:
        read_record(path)
    assert str(path) in str(e.value)


def test_bad_psins_header(tmp_path):
    head = PSINS_HEAD.replace("10 9.780327", "0 9.780327")
    path = _write(tmp_path / "h.imu", head + "1 2 3 4 5 6\n" * 20)
    with pytest.raises(InputError, match=r"h.imu: line 4: sampling interval 0.0 ms must be between"):
        read_record(path)


def test_too_few_samples_for_tau_range(tmp_path):
    rows = [[f"{0.01 * (k + 1):.2f}", f"{1e-5 * ((k * 7919) % 13 - 6)}"] for k in range(400)]
    path = _csv(tmp_path, "t_s,gx[rad/s]", rows)
    rec = read_record(path)
    with pytest.raises(InputError, match=r"rec.csv: 400 samples \(4 s\) are too few for "
                                         r"tau_max = 1 s: 8 clusters"):
        analyse_record(rec, tau_max=1.0)
    with pytest.raises(InputError, match=r"too few for tau = 2 s"):
        allan_deviation(rec.channels["gyro_x"], rec.rate_hz, [0.01, 2.0], source=str(path))
    with pytest.raises(InputError, match=r"time window \[10, 20\] s holds 0 samples"):
        rec.window(10.0, 20.0)
    with pytest.raises(InputError, match=r"time window \[0, -5\] s holds 0 samples") as e:
        rec.window(None, -5.0)   # the record's own start for the bound not given
    assert "None" not in str(e.value)


def test_fit_rejects_bad_curves():
    taus = np.array([1.0, 2.0, 4.0, 8.0])
    with pytest.raises(InputError, match="finite and > 0"):
        fit_allan(taus, np.array([1.0, np.nan, 1.0, 1.0]), np.full(4, 0.1))
    with pytest.raises(InputError, match="cannot fix unknown coefficient 'X'"):
        fit_allan(taus, 1 / np.sqrt(taus), np.full(4, 0.01), fix={"X": 1.0})
    with pytest.raises(InputError, match="tilt_share has shape"):
        fit_allan(taus, 1 / np.sqrt(taus), np.full(4, 0.01), tilt_share=np.zeros(3))


# ------------------------------------------------------------------------------------ SSV
def test_imu_ssv_round_trip(tmp_path):
    coefs = {"gyro_x": AllanCoefficients(N=1e-6, B=2e-7, t_c=30.0, K=3e-9, Q=2e-7, q=4.8e-7),
             "accel_z": AllanCoefficients(N=1e-4, B=5e-5, t_c=60.0, K=1e-6, Q=3e-4, q=1.2e-3)}
    path = write_imu_ssv(tmp_path / "noise.ssv", coefs)
    back = read_imu_ssv(path)
    assert back["gyro_x"] == coefs["gyro_x"] and back["accel_z"] == coefs["accel_z"]
    assert back["gyro_y"] == AllanCoefficients()           # written as zero noise
    names = set(imu_parameters(coefs))
    assert len(names) == 36
    for axis in "xyz":
        assert {f"Imu.gyro_arw_{axis}_radpsqrts", f"Imu.gyro_bi_{axis}_radps",
                f"Imu.gyro_bi_tc_{axis}_s", f"Imu.gyro_rrw_{axis}_radpspsqrts",
                f"Imu.gyro_qn_{axis}_rad", f"Imu.gyro_quant_{axis}_rad",
                f"Imu.accel_vrw_{axis}_mpspsqrts", f"Imu.accel_bi_{axis}_mps2",
                f"Imu.accel_bi_tc_{axis}_s", f"Imu.accel_rrw_{axis}_mps2psqrts",
                f"Imu.accel_qn_{axis}_mps", f"Imu.accel_quant_{axis}_mps"} <= names
    text = path.read_text()
    for unit in ("rad/s", "m/s2", "rad/sqrt(s)", "m/s/sqrt(s)", "rad/s/sqrt(s)", "m/s2/sqrt(s)"):
        assert f'unit="{unit}"' in text


# ------------------------------------------------------------------------------------ CLI
def test_cli_synth_then_fit(tmp_path, capsys):
    csv = tmp_path / "synth.csv"
    assert main(["allan", "synth", "--coef", "gyro:N=1e-4,B=2e-5,t_c=5", "--coef",
                 "accel:N=1e-3,Q=2e-4", "--duration", "400", "--rate", "50", "--seed", "1",
                 "--out", str(csv)]) == 0
    rec = read_record(csv)   # the playback dialect (test_allan_records: the synthesized samples themselves)
    assert rec.rate_hz == pytest.approx(50) and len(rec.channels) == 6
    ssv, out = tmp_path / "fit.ssv", tmp_path / "plots"
    assert main(["allan", "fit", str(csv), "--ssv", str(ssv), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "gyro_x:" in text and "noise-dominated " in text
    assert "fitted empirically, motion-dominated" in text and "synthesized from the fits" in text
    assert (out / "allan_synth.png").stat().st_size > 10000
    assert (out / "synth_synth.png").stat().st_size > 10000
    assert (out / "allan_synth.csv").is_file()
    fitted = read_imu_ssv(ssv)
    assert fitted["gyro_x"].N == pytest.approx(1e-4, rel=0.2)
    assert fitted["accel_y"].N == pytest.approx(1e-3, rel=0.2)
    assert fitted["accel_y"].Q == pytest.approx(2e-4, rel=0.3) and fitted["accel_y"].q == 0.0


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


def test_plots_write_readable_pngs(tmp_path):
    """Figure 3 (with the empirical fit's 'model above the record' shading) and figure 4."""
    taus = np.geomspace(0.01, 100, 41)
    adev = np.sqrt(1e-8 / taus + 3 * 9e-8 / taus ** 2 * taus ** 4 / (1 + taus ** 4))
    fits = {"gyro_x": fit_allan(taus, adev, adev * 0.02, tau_min=1.0, noise_ceiling=False),
            "accel_x": fit_allan(taus, adev, adev * 0.02)}
    png = plot_allan(fits, None, tmp_path / "fig3.png", title="test")
    assert png.stat().st_size > 20000
    t = 0.01 * np.arange(1, 3001)
    rng = np.random.default_rng(0)
    sig = {c: 1e-5 * rng.standard_normal(len(t)) for c in ("gyro_x", "gyro_y")}
    rec = {c: v + 1e-4 * (np.abs(t - 20) < 0.5) for c, v in sig.items()}
    png = plot_synth_vs_record(t, sig, rec, tmp_path / "fig4.png", window_s=5.0)
    assert png.stat().st_size > 20000
