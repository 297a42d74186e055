"""mc_envelopes.png (sins_fmu.studies.mcstats), tested through matplotlib's objects: the title
names scenario, sensor set, Earth model, seeds and sweep point; panels and time axis."""
import math

import numpy as np

from sins_fmu import plots
from sins_fmu.studies import mcstats

ERR = ("pitch_deg", "roll_deg", "heading_deg", "north_m", "east_m", "horizontal_m", "alt_m", "psi_output_deg",
       "pitch_output_deg", "roll_output_deg", "grid_heading_output_deg")
LOOP_EVENTS = [{"t_s": 100.0, "what": "alignment: gyrocompassing"},
               {"t_s": 500.0, "what": "navigation mode (alignment ended)"}]
POLE_EVENTS = LOOP_EVENTS + [{"t_s": 9689.25, "what": "vertical correction: polar form (eq. 4, |lat| > 89 deg)"}]


def _close(fig):
    plots.pyplot().close(fig)


def _mc_runs(tmp_path, stop=600.0, point="Ins.align_end_s=300", seeds=(1, 2, 3)):
    ok = {}
    t = np.arange(0.0, stop + 1.0, 10.0)
    for k in seeds:
        run = tmp_path / "runs" / f"seed_{k}"
        run.mkdir(parents=True)
        np.savez(run / "errors.npz", time=t, **{f"err_{e}": (k + i) * np.sin(t / stop) for i, e in enumerate(ERR)})
        ok[k] = {"status": "ok", "scenario": "loop", "stop_time_s": stop, "final": {e: 0.0 for e in ERR},
                 "events": LOOP_EVENTS, "parameters": {"Imu.seed": k, "Ins.align_end_s": 300.0},
                 "batch": {"point": point, "seed": k}}
    return ok


def test_mc_envelopes_title_names_scenario_sensors_and_sweep_point(tmp_path):
    ok = _mc_runs(tmp_path)
    title = mcstats.envelope_title(ok, "loop", math.radians(1.0), math.radians(0.1), len(ok))
    assert title == ("Monte Carlo error envelopes: loop, the paper's sensor errors, sphere\n3 runs (seeds 1-3), "
                     "initial errors heading N(0, 1 deg), tilt N(0, 0.1 deg); sweep point Ins.align_end_s=300")
    curves = [dict(np.load(tmp_path / "runs" / f"seed_{k}" / "errors.npz")) for k in ok]
    fig = mcstats.envelopes_figure(curves, title, ok[1]["events"])
    try:
        assert fig._suptitle.get_text() == title
        axes = np.array(fig.axes).reshape(3, 3)
        assert [a.get_title() for a in axes[0]] == ["output-angle errors", "attitude (psi-angle) errors",
                                                    "position errors"]
        for r, c, key in ((0, 0, "err_pitch_output_deg"), (2, 0, "err_psi_output_deg"), (0, 1, "err_pitch_deg"),
                          (2, 2, "err_horizontal_m")):
            (median,) = axes[r, c].get_lines()
            assert np.array_equal(median.get_ydata(), np.median([cv[key] for cv in curves], axis=0))
        assert all(a.get_xlabel() == "time (s)" for a in axes[-1])
        assert max(axes[0, 0].get_lines()[0].get_xdata()) == 600.0
    finally:
        _close(fig)
    # aggregate writes it; a batch without sweep names no point
    mcstats.aggregate(ok, tmp_path, "loop", math.radians(1.0), math.radians(0.1))
    assert (tmp_path / "mc_envelopes.png").is_file()
    assert "sweep point" not in mcstats.envelope_title(_mc_runs(tmp_path / "b", point=""), "loop", 0.1, 0.1, 3)


def test_mc_envelopes_over_the_pole_show_the_grid_heading(tmp_path):
    ok = _mc_runs(tmp_path, stop=14000.0, point="")
    for s in ok.values():
        s["events"] = POLE_EVENTS
    curves = [dict(np.load(tmp_path / "runs" / f"seed_{k}" / "errors.npz")) for k in ok]
    fig = mcstats.envelopes_figure(curves, "t", POLE_EVENTS)
    try:
        axes = np.array(fig.axes).reshape(3, 3)
        assert axes[2, 0].get_ylabel() == "grid heading (deg)" and axes[2, 0].get_xlabel() == "time (h)"
    finally:
        _close(fig)
