"""The figures of playback runs: errors.png / errors_log.png against the recorded truth and
against the MEMS record's FOG reference (figures only), navigation.png without either."""
import json

import numpy as np
import pytest

from repo_paths import MEMS, ROOT
from sins_fmu import cli, plots
from sins_fmu.cosim.results import load_result
from sins_fmu.playback import figures as playback_figures
from sins_fmu.playback import recorder
from sins_fmu.playback.cases import mems_errors


@pytest.fixture
def saved(monkeypatch):
    """What sins_fmu.plots saves, by file name: (suptitle, its lines joined by spaces; {axes label: axes})
    before the figure is closed."""
    seen = {}
    save = plots._save

    def keep(fig, path):
        seen[path.name] = (fig._suptitle.get_text().replace("\n", " "), {a.get_label(): a for a in fig.axes})
        return save(fig, path)

    monkeypatch.setattr(plots, "_save", keep)
    return seen


def _mems_slice(tmp_path, rows=1101):
    """The first 11 s of the car record, under the record's name in a folder of its own (a
    ``data`` folder for sins_fmu.playback.cases)."""
    from scipy.io import loadmat, savemat  # noqa: PLC0415 - scipy.io (0.8 s) only when a .mat file is read

    m = loadmat(str(MEMS))
    f = tmp_path / "slice" / MEMS.name
    f.parent.mkdir()
    savemat(str(f), {k: m[k] for k in ("eb0", "db0", "mu0")} | {"mimu": m["mimu"][:rows],
                                                                   "fogavp": m["fogavp"][:rows // 10]})
    return f


def test_mems_playback_plots_errors_against_the_fog_reference(real_ssp, tmp_path, saved):
    """The car record with its published biases removed: errors.png and errors_log.png against
    the FOG reference, equal to the reference comparison of sins_fmu.playback.cases; result.csv
    and summary.json hold no reference errors (as before: the system has no truth)."""
    rec = _mems_slice(tmp_path)
    out = tmp_path / "out"
    assert cli.main(["run", str(real_ssp / "ssp" / "playback.ssp"),
                     "--ssv", str(ROOT / "ssp" / "mems_playback_bias.ssv"), "--set", f"ImuPlayback.file={rec}",
                     "--out", str(out), "--output-interval", "0.1", "--no-progress"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["errors.png", "errors_log.png", "result.csv", "summary.json"]
    res = load_result(out / "result.csv")
    assert not [n for n in res.dtype.names if n.startswith("err_")]
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["final"].values()) == {None}
    title, axes = saved["errors.png"]
    assert title == ("Navigation errors against the record's FOG reference (fogavp): playback, recorded IMU "
                     "transfer_align_fog_mems.mat (gyro and accelerometer biases removed), WGS84")
    assert saved["errors_log.png"][0].startswith("|Navigation errors| against the record's FOG reference (fogavp)")
    # the plotted errors: the reference comparison of cases.mems_errors (its own frames and code)
    rs, _ = recorder.open_record({"_path": str(rec)})
    ref = playback_figures.reference_errors(res, rs, 0.1)
    assert ref["time"][0] == 0.0 and len(ref) >= len(res) - 1        # every row the reference covers
    heading = axes["panel 2,0"].get_lines()[0]
    assert np.array_equal(heading.get_ydata(), ref["err_psi_output_deg"])
    assert np.array_equal(heading.get_xdata(), ref["time"])
    assert np.array_equal(axes["panel 0,2"].get_lines()[0].get_ydata(), ref["err_north_m"])
    assert abs(ref["err_horizontal_m"][-1]) > 0.05      # 10 s of navigation leave a visible error


def test_reference_errors_agree_with_the_cases_comparison(real_ssp, tmp_path):
    """The errors against the FOG reference agree with sins_fmu.playback.cases's comparison
    (INS minus reference in the local frame of each reference point): attitude to 1e-9 deg,
    horizontal distance to 1e-9 m; raw sensors, so that they are metres after 10 s."""
    rec = _mems_slice(tmp_path)
    out = tmp_path / "out"
    assert cli.main(["run", str(real_ssp / "ssp" / "playback.ssp"), "--ssv", str(ROOT / "ssp" / "mems_playback.ssv"),
                     "--set", f"ImuPlayback.file={rec}", "--out", str(out), "--output-interval", "0.1",
                     "--no-progress", "--no-plots"]) == 0
    res = load_result(out / "result.csv")
    rs, _ = recorder.open_record({"_path": str(rec)})
    ref = playback_figures.reference_errors(res, rs, 0.1)
    m = mems_errors(out, rec.parent)
    n = len(ref)
    assert np.allclose(m["t"][:n], ref["time"], rtol=0, atol=1e-9)
    for ours, theirs in (("psi_output_deg", "heading_deg"), ("pitch_output_deg", "pitch_deg"),
                         ("roll_output_deg", "roll_deg")):
        assert np.allclose(ref[f"err_{ours}"], m[theirs][:n], rtol=0, atol=1e-9)
    assert np.allclose(ref["err_horizontal_m"], m["horizontal_m"][:n], rtol=1e-9, atol=1e-9)
    assert ref["err_horizontal_m"][-1] > 1.0             # raw sensors: metres after 10 s
    # a record without a reference, or rows that are not reference times: no reference errors
    shifted = res.copy()
    shifted["time"] = shifted["time"] + 0.05
    assert playback_figures.reference_errors(shifted, rs, 0.1) is None
    rs.rec.meta.pop("reference")
    assert playback_figures.reference_errors(res, rs, 0.1) is None


def test_recorded_truth_playback_plots_errors(real_ssp, tmp_path, monkeypatch, saved):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["record", str(real_ssp / "ssp" / "loop.ssp"), "--out", "rec.npz", "--stop-time", "2.0",
                     "--no-progress"]) == 0
    assert cli.main(["run", str(real_ssp / "ssp" / "playback.ssp"), "--ssv", "rec.ins.ssv", "--set",
                     "ImuPlayback.file=rec.npz", "--out", "out", "--no-progress", "--output-interval", "0.5"]) == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["errors.png", "errors_log.png", "result.csv",
                                                                      "summary.json"]
    title, axes = saved["errors.png"]
    assert title == ("Navigation errors against the recorded truth (rec.npz): playback of loop, recorded IMU "
                     "rec.npz, sphere")
    res = load_result(tmp_path / "out" / "result.csv")
    assert np.array_equal(axes["panel 0,0"].get_lines()[0].get_ydata(), res["err_pitch_output_deg"])
    assert axes["panel 2,0"].get_xlabel() == "time (s)"


def test_playback_without_truth_or_reference_draws_navigation(real_ssp, tmp_path, monkeypatch):
    f = tmp_path / "still.csv"
    f.write_text("t[s],gyro_x[rad/s],gyro_y[rad/s],gyro_z[rad/s],accel_x[m/s2],accel_y[m/s2],accel_z[m/s2]\n"
                 + "".join(f"{k * 0.01!r},0.0,5e-5,0.0,0.0,9.8,0.0\n" for k in range(300)))
    out = tmp_path / "out"
    drawn = []
    make = playback_figures.navigation_figure

    def keep(result, title=""):
        fig = make(result, title)
        drawn.append(fig)
        return fig

    monkeypatch.setattr(playback_figures, "navigation_figure", keep)
    assert cli.main(["run", str(real_ssp / "ssp" / "playback.ssp"), "--set", f"ImuPlayback.file={f}",
                     "--out", str(out), "--no-progress"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["navigation.png", "result.csv", "summary.json"]
    (fig,) = drawn
    assert fig._suptitle.get_text() == ("Playback navigation (no truth or reference in the record): playback, "
                                        "recorded IMU still.csv, Ins on sphere")
    assert [a.get_xlabel() for a in fig.axes[1:]] == ["time (s)"] * 3
