"""The library Allan fit (``sins_fmu.allan_fit``, ``sins_fmu.noise.record_fit``): coefficients
recovered from a synthesized static record, the advice for a record that moves, the texts of the
figure and of the report."""
import json
import math

import allantools
import numpy as np
import pytest

import sins_fmu
from sins_core import records
from sins_core.noise import AllanCoefficients, allan_variance_model, synthesize
from sins_fmu.cli import main
from sins_fmu.exceptions import InputError
from sins_fmu.noise import record_fit
from sins_fmu.noise.plots import allan_figure
from sins_fmu.noise.readoff import datasheet_lines
from sins_fmu.noise.record_fit import fit_record

CHANNELS = ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")
RATE = 50.0
#: white rate noise and a rate random walk on the gyros, white noise and a Gauss-Markov bias on
#: the accelerometers (SI), each dominating a decade of taus of a 2000 s record
TRUE = {"gyro": AllanCoefficients(N=1e-4, K=1e-5), "accel": AllanCoefficients(N=1e-3, B=5e-4, t_c=20.0)}
AT_REST = np.array([0.0, 7e-5, 0.0, 0.0, 9.8, 0.0])   # the true input: Earth rate and gravity


def _static_record(path, seconds=2000.0, seed=1):
    """Increments of the Imu's own noise generator (``sins_core.noise.synthesize``) for the
    coefficients ``TRUE`` on top of a constant true input; -> (path, the noise rates)."""
    n = int(seconds * RATE)
    noise = synthesize([TRUE[c.split("_")[0]] for c in CHANNELS], np.random.default_rng(seed), 1.0 / RATE, n)
    incr = np.vstack([np.zeros((1, 6)), AT_REST / RATE + noise])
    records.write_csv(path, np.arange(n + 1) / RATE, incr=incr, meta={"kind": "increment"})
    return path, noise * RATE


def test_allan_fit_recovers_the_coefficients_of_a_synthesized_static_record(tmp_path):
    path, rates = _static_record(tmp_path / "static.csv")
    doc = sins_fmu.allan_fit(path, tmp_path / "out", plots=False)
    assert doc == json.loads((tmp_path / "out" / "allan.json").read_text())
    assert (tmp_path / "out" / "allan_static.csv").is_file()
    assert doc["rate_hz"] == pytest.approx(RATE) and doc["samples"] == 100_000
    assert list(doc["channels"]) == list(CHANNELS)
    for i, ch in enumerate(CHANNELS):
        true = TRUE[ch.split("_")[0]]
        fit, ro = doc["channels"][ch]["fit"], doc["channels"][ch]["readoff"]
        assert fit["N"] == pytest.approx(true.N, rel=0.05), ch
        if true.K:
            assert fit["K"] == pytest.approx(true.K, rel=0.25), ch
        if true.B:
            assert fit["B"] == pytest.approx(true.B, rel=0.25), ch
        # the read-off N: the overlapping ADEV at 1 s, as allantools computes it from the noise itself
        taus, adev, _, _ = allantools.oadev(rates[:, i], rate=RATE, data_type="freq", taus=[1.0])
        assert ro["N"] == pytest.approx(adev[0], rel=1e-9) and ro["N_tau_s"] == 1.0
        assert ro["N"] == pytest.approx(true.N, rel=0.05), ch
        # the fitted model against allantools's curve of the same noise, over two decades of taus
        taus, adev, _, _ = allantools.oadev(rates[:, i], rate=RATE, data_type="freq", taus=[0.1, 1.0, 10.0])
        fitted = AllanCoefficients(N=fit["N"], B=fit["B"], t_c=fit["t_c"], K=fit["K"], Q=fit["Q"])
        np.testing.assert_allclose(np.sqrt(allan_variance_model(fitted, taus)), adev, rtol=0.2, err_msg=ch)


# ---------------------------------------------------------------------------- a record that moves
def _moving_record(path, static_first: bool, truth: bool, seconds=(300.0, 200.0), seed=3):
    """A record static for ``seconds[0]`` and moving (sinusoids of 0.04 to 7 Hz, 0.02 rad/s and
    0.5 m/s^2 each) for ``seconds[1]``, the static part first or last; with ``truth`` the
    recorder's truth of the IMU's input (``truth_omega_ib_b_*``, ``truth_f_b_*``)."""
    n = int(sum(seconds) * RATE)
    t = np.arange(n + 1) / RATE
    moving = t[1:] > seconds[0] if static_first else t[1:] <= seconds[1]
    true = np.tile(AT_REST, (n, 1))
    for i in range(6):
        for k, f in enumerate((7.0, 1.3, 0.23, 0.041)):
            amp = 0.02 if i < 3 else 0.5
            true[moving, i] += amp * np.sin(2 * np.pi * f * (1 + 0.1 * i) * t[1:][moving] + k + i)
    noise = synthesize([AllanCoefficients(N=1e-4)] * 3 + [AllanCoefficients(N=1e-3)] * 3,
                       np.random.default_rng(seed), 1.0 / RATE, n)
    cols = {}
    if truth:
        at_nodes = np.vstack([true[:1], true])
        for i, a in enumerate("xyz"):
            cols[f"truth_omega_ib_b_{a}_radps"] = at_nodes[:, i]
            cols[f"truth_f_b_{a}_mps2"] = at_nodes[:, 3 + i]
    records.write_csv(path, t, incr=np.vstack([np.zeros((1, 6)), true / RATE + noise]), columns=cols)
    return path


def _fit_error(path, tmp_path, capsys, *options) -> str:
    assert main(["allan", "fit", str(path), "--no-plots", "--out", str(tmp_path / "out"), *options]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"sins-fmu: error: {path}: "), err
    assert "None" not in err[0], err[0]
    return err[0]


@pytest.mark.parametrize("static_first, truth, how, window", [
    (True, True, "truth", ["--t-end", "300"]),
    (False, False, "signals", ["--t-start", "200"]),
])
def test_a_moving_record_names_the_static_window_that_fits(tmp_path, capsys, static_first, truth, how, window):
    """Motion defeats the fit: one line naming the window where the record is static (from its
    truth, or from its signals without one), and that window fits."""
    path = _moving_record(tmp_path / "moving.csv", static_first, truth)
    err = _fit_error(path, tmp_path, capsys)
    assert "pass the shape test: the record is motion-dominated" in err
    assert f"it is static (by its {how})" in err and err.endswith(f"fits there: give {' '.join(window)}"), err
    assert main(["allan", "fit", str(path), "--no-plots", "--out", str(tmp_path / "ok"), *window]) == 0
    doc = json.loads((tmp_path / "ok" / "allan.json").read_text())
    assert doc["channels"]["gyro_x"]["readoff"]["N"] == pytest.approx(1e-4, rel=0.1)
    capsys.readouterr()
    # a bound given by the user is kept in the advice
    given, advice = (["--t-start", "0"], "--t-start 0 --t-end 300") if static_first else \
        (["--t-end", "500"], "--t-start 200 --t-end 500")
    assert _fit_error(path, tmp_path, capsys, *given).endswith(f"give {advice}")


def test_the_library_says_the_same(tmp_path):
    path = _moving_record(tmp_path / "moving.csv", True, True)
    with pytest.raises(InputError, match=r"moving.csv: gyro_\w: fewer than 4 taus of the curve \(0.02-62.5 s\) "
                                         r"pass the shape test.*static \(by its truth\) from its start to "
                                         r"t = 300 s and fits there: give --t-end 300$"):
        fit_record(path, tmp_path / "out", plots=False)


def test_a_record_moving_throughout_says_to_give_the_window(tmp_path, capsys):
    path = _moving_record(tmp_path / "moving.csv", True, False, seconds=(0.0, 400.0))
    err = _fit_error(path, tmp_path, capsys)
    assert err.endswith("give the window where the IMU was at rest with --t-start and --t-end"), err


# ---------------------------------------------------------------------------- figure and report text
def test_the_figure_names_the_record_and_the_channels_and_the_report_its_units(tmp_path):
    path, _ = _static_record(tmp_path / "quiet.csv", seconds=400.0)
    result = fit_record(path, tmp_path / "out", plots=True, reps=2)
    fig = allan_figure(result.fits, result.synth, title="quiet.csv: Allan deviation", reps=2)
    texts = [t.get_text() for t in fig.findobj(lambda a: hasattr(a, "get_text"))]
    assert "none s" not in " ".join(texts) and not any(t.endswith("none s") for t in texts)
    assert any(t == "motion-dominated: none" or t.endswith("\nmotion-dominated: none") for t in texts), texts
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in visible if ax.get_title()] == list(CHANNELS)
    ylabels = {ax.get_ylabel() for ax in visible} - {"ratio"}
    assert ylabels == {"Allan deviation (deg/h)", "Allan deviation (µg)"}
    # the saved figure of the fit is titled by the record's file name, not its stem
    assert result.files["allan_figure"].name == "allan_quiet.png"
    lines = datasheet_lines("gyro_x", result.fits["gyro_x"])
    assert lines[0].split() == ["datasheet", "units", "fit", "read-off", "unit"]
    n_row = lines[1].split()
    assert n_row[0] == "N" and n_row[-1] == "deg/sqrt(h)"
    # ARW in deg/sqrt(h) = N [rad/sqrt(s)] * 180 / pi * 60, independently of the parser
    assert float(n_row[1]) == pytest.approx(result.fits["gyro_x"].coefs.N * 180 / math.pi * 60, rel=1e-3)
    b_row = datasheet_lines("accel_x", result.fits["accel_x"])[2].split()
    assert b_row[0] == "B" and b_row[3] == "mg"


def test_the_fit_titles_its_figure_by_the_file_name(tmp_path, monkeypatch):
    path, _ = _static_record(tmp_path / "quiet.csv", seconds=400.0)
    titles = []
    real = record_fit.plot_allan

    def spy(fits, synth, out, title="", reps=None):
        titles.append(title)
        return real(fits, synth, out, title=title, reps=reps)

    monkeypatch.setattr(record_fit, "plot_allan", spy)
    fit_record(path, tmp_path / "out", plots=True, reps=2, t_end=300.0)
    assert titles == ["quiet.csv, t = 0 to 300 s: Allan deviation per channel, recorded and synthesized from the fit"]
