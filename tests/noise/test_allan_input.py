"""Bad input to ``sins-fmu allan synth`` (a synthesis too long to hold, coefficients and rates out
of their stated ranges, increments a record may not hold) and ``allan fit`` of a record of one
channel in the current CSV dialect."""
import json
import math
import time

import numpy as np
import pytest

from sins_core import records
from sins_core.noise import AllanCoefficients, synthesize
from sins_core.record_type import MAX_ABS_VALUE
from sins_fmu.cli import main
from sins_fmu.exceptions import InputError
from sins_fmu.noise.adev import allan_deviation
from sins_fmu.noise.imu_spec import Datasheet
from sins_fmu.noise.imu_ssv import COEF_RANGES, write_imu_ssv
from sins_fmu.noise.records import read_record
from sins_fmu.noise.synthesis import MAX_SYNTH_SAMPLES
from sins_fmu.ssp import write_ssv

DEG = math.pi / 180.0


def _synth(tmp_path, *args):
    return main(["allan", "synth", *args, "--out", str(tmp_path / "s.csv")])


def _one_error(capsys, *words):
    err = capsys.readouterr().err
    assert err.startswith("sins-fmu: error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)


def test_a_synthesis_too_long_to_hold_is_refused_up_front(tmp_path, capsys):
    """--duration 1e12 s at 100 Hz of the three gyros: 1e14 samples, 2.4e15 bytes of increments
    (it used to try to allocate them); refused at once with that size and the maximum."""
    t0 = time.perf_counter()
    assert _synth(tmp_path, "--coef", "gyro:N=1e-5", "--duration", "1e12", "--rate", "100") == 2
    assert time.perf_counter() - t0 < 1.0
    need = 1e14 * 3 * 8 / 2.0 ** 50   # PiB
    _one_error(capsys, "--duration 1000000000000.0 s at --rate 100.0 Hz is 1e+14 samples",
               f"{need:.3g} PiB", f"at most {MAX_SYNTH_SAMPLES} samples")
    assert not (tmp_path / "s.csv").exists()


@pytest.mark.parametrize("args, words", [
    (["--coef", "gyro:N=1e308"], "--coef 'gyro:N=1e308': gyro_x N = 1e+308 is out of range: 0 or from 1e-15 to 1 "
                                 "rad/sqrt(s)"),
    (["--coef", "accel_z:B=2e3"], "accel_z B = 2000.0 is out of range: 0 or from 1e-15 to 1000 m/s2"),
    (["--coef", "gyro:N=1e-320"], "gyro_x N = 1e-320 is out of range"),
    (["--coef", "gyro_y:B=1e-6,t_c=1e-9"], "gyro_y t_c = 1e-09 is out of range: from 1e-06 to 1e+09 s"),
    (["--coef", "gyro:K=2"], "gyro_x K = 2.0 is out of range: 0 or from 1e-15 to 1 rad/s/sqrt(s)"),
    (["--coef", "gyro:q=1e300"], "gyro_x q = 1e+300 is out of range"),
    (["--coef", "gyro:N=1e-5", "--rate", "1e10"], "--rate 10000000000.0 Hz must be from 1e-06 to 1e+09 Hz"),
    (["--coef", "gyro:N=1e-5", "--duration", "1e13"], "--duration 10000000000000.0 s must be > 0 and at most 1e+12"),
    (["--coef", "gyro:N=1e-5", "--duration", "nan"], "--duration nan s must be > 0"),
])
def test_coefficients_and_sampling_have_stated_ranges(tmp_path, capsys, args, words):
    """``--coef gyro:N=1e308`` used to exit 0 and write increments the kit's own readers refuse."""
    full = args + (["--duration", "10"] if "--duration" not in args else []) \
        + (["--rate", "100"] if "--rate" not in args else [])
    assert _synth(tmp_path, *full) == 2
    _one_error(capsys, words)
    assert not (tmp_path / "s.csv").exists()


def test_an_ssv_out_of_range_is_refused_naming_it(tmp_path, capsys):
    ssv = write_imu_ssv(tmp_path / "n.ssv", {"gyro_z": AllanCoefficients(N=1e-5, B=5.0, t_c=1e10)})
    assert main(["allan", "synth", "--ssv", str(ssv), "--duration", "10", "--rate", "100", "--out",
                 str(tmp_path / "s.csv")]) == 2
    _one_error(capsys, f"{ssv}: gyro_z t_c = 10000000000.0 is out of range: from 1e-06 to 1e+09 s")
    ssv = write_ssv(tmp_path / "b.ssv", {"Imu.gyro_arw_x_radpsqrts": True})   # a Boolean is not N = 1
    assert main(["allan", "synth", "--ssv", str(ssv), "--duration", "10", "--rate", "100", "--out",
                 str(tmp_path / "s.csv")]) == 2
    _one_error(capsys, f"{ssv}: gyro_arw_x_radpsqrts = True is not a number")
    assert not (tmp_path / "s.csv").exists()


def test_the_ends_of_the_ranges_write_records_the_readers_take(tmp_path, capsys):
    """The largest coefficients at the fastest rate: written, read back by the one record reader
    as the samples synthesized (the generator itself, same seed)."""
    coefs = {"gyro_x": AllanCoefficients(**{k: v[1] for k, v in COEF_RANGES["gyro"].items() if k != "t_c"},
                                         t_c=COEF_RANGES["gyro"]["t_c"][0]),
             "accel_y": AllanCoefficients(**{k: v[1] for k, v in COEF_RANGES["accel"].items() if k != "t_c"},
                                          t_c=COEF_RANGES["accel"]["t_c"][1])}
    ssv = write_imu_ssv(tmp_path / "max.ssv", coefs)
    out = tmp_path / "max.csv"
    assert main(["allan", "synth", "--ssv", str(ssv), "--duration", "4e-8", "--rate", "1e9", "--seed", "4",
                 "--out", str(out)]) == 0
    rec = read_record(out)
    chans = ["gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"]   # an SSV holds all six
    want = synthesize([coefs.get(c, AllanCoefficients()) for c in chans], np.random.default_rng(4), 1e-9, 40)
    assert list(rec.channels) == chans and len(rec.t_s) == 40
    for i, c in enumerate(chans):
        assert np.allclose(rec.channels[c] * 1e-9, want[:, i], rtol=1e-9, atol=0.0), c
    assert np.all(np.any(want[:, [0, 4]] != 0.0, axis=0))   # quantized to the 1 rad, 100 m/s counts
    capsys.readouterr()


def test_increments_a_record_may_not_hold_are_never_written(tmp_path, capsys):
    """A rate random walk of 100 m/s^2/sqrt(s) at one sample per 1e6 s grows past the readers'
    1e12 within 100 samples: refused before anything is written (an existing file stays)."""
    out = tmp_path / "s.csv"
    out.write_text("the user's file\n")
    assert _synth(tmp_path, "--coef", "accel_x:K=100", "--duration", "1e8", "--rate", "1e-6") == 2
    _one_error(capsys, f"beyond the +-{MAX_ABS_VALUE:g} a record may hold")
    assert out.read_text() == "the user's file\n"


def test_allan_fit_of_one_gyro_in_the_current_dialect(tmp_path, capsys):
    """One gyro on a rate table, '# channels = gyro_x' and its column alone (refused before as
    'rate channels incomplete'): the fit is the fit of the same samples written with all six
    columns (the others zero, as allan synth writes them), and its N the N synthesized."""
    n, rate, N = 40000, 100.0, 2e-4
    rng = np.random.default_rng(8)
    omega = 10.0 * DEG + N * math.sqrt(rate) * rng.normal(size=n)   # rad/s: 10 deg/s table + white noise
    t = np.arange(n) / rate
    one = tmp_path / "table.csv"
    one.write_text("# kind = rate\n# channels = gyro_x\nt[s],gyro_x[rad/s]\n"
                   + "".join(f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), omega.tolist())))
    six = tmp_path / "six.csv"
    r6 = np.zeros((n, 6))
    r6[:, 0] = omega
    records.write_csv(six, t, rate=r6, meta={"kind": "rate", "channels": "gyro_x"})
    docs = []
    for path in (one, six):
        assert main(["allan", "fit", str(path), "--no-plots", "--out", str(tmp_path / path.stem)]) == 0
        docs.append(json.loads((tmp_path / path.stem / "allan.json").read_text()))
    assert "analysing the channels its header holds (gyro_x)" in capsys.readouterr().out
    assert list(docs[0]["channels"]) == ["gyro_x"]
    assert docs[0]["channels"] == docs[1]["channels"]
    assert docs[0]["channels"]["gyro_x"]["readoff"]["N"] == pytest.approx(N, rel=0.05)
    assert docs[0]["channels"]["gyro_x"]["fit"]["N"] == pytest.approx(N, rel=0.10)


def test_messages_print_plain_numbers(tmp_path):
    """Values that are numpy scalars print as plain numbers (numpy 2's repr is 'np.float64(0.02)')."""
    old = tmp_path / "old.csv"
    rows = [0.01 * k for k in range(20)]
    rows[7] = rows[6]
    old.write_text("t_s,gx[rad/s]\n" + "".join(f"{t!r},0.0\n" for t in rows))
    with pytest.raises(InputError) as e:
        read_record(old)
    assert str(e.value) == (f"{old}: line 9, column 't': time stamp 0.06 s is duplicated: the previous one "
                            "(line 8) is 0.06 s")
    rows = [0.01 * k for k in range(20)]
    rows[7] = 0.075
    old.write_text("t_s,gx[rad/s]\n" + "".join(f"{t!r},0.0\n" for t in rows))
    with pytest.raises(InputError, match=r"line 9: non-uniform sampling: step 0\.01\d* s to t = 0\.075 s ") as e:
        read_record(old)
    assert "np." not in str(e.value)
    for kw, words in (({"arw": np.float64("nan")}, "datasheet figure arw = nan is not a finite number"),
                      ({"vrw": np.float64(-1.0)}, "datasheet figure vrw = -1.0 must be >= 0"),
                      ({"t_c": np.float64(-2.0)}, "correlation times t_c = -2.0 s, accel_t_c = 0.0 s"),
                      ({"rate_hz": np.float64(0.0)}, "rate = 0.0 Hz must be > 0")):
        with pytest.raises(InputError) as e:
            Datasheet(**kw)
        assert words in str(e.value) and "np." not in str(e.value)
    with pytest.raises(InputError) as e:
        allan_deviation(np.zeros(100), np.float64("inf"))
    assert "sampling rate inf Hz" in str(e.value) and "np." not in str(e.value)
    with pytest.raises(InputError) as e:
        allan_deviation(np.zeros(100), 10.0, taus=np.array([0.01]))
    assert "taus [0.01] must be at least one sample" in str(e.value)


@pytest.mark.parametrize("args, words", [
    (["synth", "--coef", "gyro:N=1e-5", "--duration", "1", "--rate", "10", "--seed", "-1"],
     "argument --seed: '-1' must be a whole number from 0 to 2^63 - 1"),
    (["synth", "--coef", "gyro:N=1e-5", "--duration", "1", "--rate", "10", "--seed", "9" * 400],
     "argument --seed: '999999999999999999999999999999' must be a whole number"),
    (["synth", "--coef", "gyro:N=1e-5", "--duration", "1", "--rate", "10", "--seed", "\uff11\u00b2"],
     "argument --seed:"),
    (["fit", "REC", "--reps", "0"], "argument --reps: '0' must be from 1 to 1024"),
    (["fit", "REC", "--reps", "100000000"], "argument --reps: '100000000' must be from 1 to 1024"),
    (["fit", "REC", "--tau-min", "-1"], "argument --tau-min: '-1' must be > 0"),
    (["fit", "REC", "--tau-max", "nan"], "argument --tau-max: 'nan' is not a finite number"),
    (["fit", "REC", "--t-end", "inf"], "argument --t-end: 'inf' is not a finite number"),
])
def test_the_other_numeric_options_have_stated_ranges(tmp_path, capsys, args, words):
    """Before: a negative seed was a ValueError traceback from numpy, --tau-min -1 was taken."""
    rec = records.write_csv(tmp_path / "r.csv", 0.01 * np.arange(400), rate=np.zeros((400, 6)))
    argv = ["allan", *[str(rec) if a == "REC" else a for a in args], "--out", str(tmp_path / "out")]
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    _one_error(capsys, words)
