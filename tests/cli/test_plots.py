"""The figures of a run (sins_fmu.plots: errors.png, errors_log.png), tested through matplotlib's
objects: titles, labels, line data, text positions."""
import json

import numpy as np
import pytest

from repo_paths import ROOT
from sins_core import imu
from sins_fmu import plots
from sins_fmu.ssp import ssv_values, write_ssv

ERR = ("pitch_deg", "roll_deg", "heading_deg", "north_m", "east_m", "horizontal_m", "alt_m", "psi_output_deg",
       "pitch_output_deg", "roll_output_deg", "grid_heading_output_deg")
LOOP_EVENTS = [{"t_s": 100.00000000000001, "what": "alignment: gyrocompassing"},
               {"t_s": 500.0, "what": "navigation mode (alignment ended)"},
               {"t_s": 2003.73, "what": "switch to quaternion algorithm (|pitch| > 30 deg)"},
               {"t_s": 2012.8600000000001, "what": "switch to Euler-Krylov algorithm"},
               {"t_s": 2017.17, "what": "switch to quaternion algorithm (|pitch| > 30 deg)"},
               {"t_s": 2026.18, "what": "switch to Euler-Krylov algorithm"}]
POLE_EVENTS = [{"t_s": 100.0, "what": "alignment: gyrocompassing"},
               {"t_s": 500.0, "what": "navigation mode (alignment ended)"},
               {"t_s": 8888.64, "what": "switch to quaternion algorithm (|latitude| > 87 deg)"},
               {"t_s": 9689.25, "what": "vertical correction: polar form (eq. 4, |lat| > 89 deg)"},
               {"t_s": 10690.02, "what": "vertical correction: first form (eq. 4)"},
               {"t_s": 11490.64, "what": "switch to Euler-Krylov algorithm"}]


def _result(stop, lat_max_deg=55.75, n=None, **cols):
    """A result array: time, the true latitude rising to ``lat_max_deg``, every err_* column
    (distinct made-up signals unless given)."""
    n = n or int(stop) + 1
    t = np.linspace(0.0, stop, n)
    names = ["time", "Trajectory.lat_rad"] + [f"err_{k}" for k in ERR]
    out = np.zeros(n, dtype=[(c, float) for c in names])
    out["time"] = t
    out["Trajectory.lat_rad"] = np.radians(np.linspace(50.0, lat_max_deg, n))
    for i, k in enumerate(ERR):
        out[f"err_{k}"] = (i + 1) * 1e-9 * np.sin(t / stop * (i + 2)) + (i + 1) * 1e-10
    for k, v in cols.items():
        out[k] = v
    return out


def _panel(fig, r, c):
    (ax,) = [a for a in fig.axes if a.get_label() == f"panel {r},{c}"]
    return ax


def _strips(fig):
    return [a for a in fig.axes if a.get_label().startswith("events ")]


def _close(fig):
    plots.pyplot().close(fig)


def _ydata(ax):
    return [np.asarray(line.get_ydata(), float) for line in ax.get_lines() if len(line.get_ydata()) > 2]


def test_errors_png_output_angles_beside_attitude_and_position_errors():
    res = _result(2500.0)
    fig = plots.errors_figure(res, LOOP_EVENTS, "loop, ideal sensors, sphere")
    try:
        assert fig._suptitle.get_text() == "Navigation errors against the truth: loop, ideal sensors, sphere"
        columns = ((plots.OUTPUT_ANGLES, plots.OUTPUT_TITLE), (plots.ATTITUDE, plots.ATTITUDE_TITLE),
                   (plots.POSITION, plots.POSITION_TITLE))
        strips = _strips(fig)
        for c, (group, head) in enumerate(columns):
            assert strips[c].get_title() == head
            for r, (field, label) in enumerate(group):
                ax = _panel(fig, r, c)
                (y,) = _ydata(ax)
                assert np.array_equal(y, res[field])
                assert ax.get_ylabel().startswith(f"{label} error (")
        assert _panel(fig, 2, 0).get_ylabel() == "heading error (deg)"      # the reported heading
        assert np.array_equal(_ydata(_panel(fig, 2, 0))[0], res["err_psi_output_deg"])
        assert _panel(fig, 2, 1).get_ylabel() == "heading error (deg)"
        assert np.array_equal(_ydata(_panel(fig, 2, 1))[0], res["err_heading_deg"])
        assert _panel(fig, 2, 0).get_xlabel() == "time (s)"
    finally:
        _close(fig)


def test_over_the_pole_the_heading_output_error_is_the_grid_headings():
    res = _result(14000.0, lat_max_deg=89.99)
    fig = plots.errors_figure(res, POLE_EVENTS, "pole_crossing, ideal sensors, sphere")
    try:
        ax = _panel(fig, 2, 0)
        assert ax.get_ylabel() == "grid heading error (deg)"
        assert np.array_equal(_ydata(ax)[0], res["err_grid_heading_output_deg"])
        assert ax.get_xlabel() == "time (h)" and max(_panel(fig, 0, 0).get_lines()[0].get_xdata()) == 14000 / 3600
    finally:
        _close(fig)
    fig = plots.errors_log_figure(res, POLE_EVENTS, "pole_crossing, ideal sensors, sphere")
    try:
        labels = [line.get_label() for line in _panel(fig, 0, 0).get_lines() if not line.get_label().startswith("_")]
        assert labels[2].startswith("grid heading")
        assert labels[3].startswith("heading (reported; undefined at the pole)")
    finally:
        _close(fig)
    # below 89 deg the reported heading, also when the run's events mention no pole
    assert plots.output_angle_panels(set(res.dtype.names), plots.polar(_result(100.0, 88.9))) == plots.OUTPUT_ANGLES
    assert plots.polar(None, POLE_EVENTS) and not plots.polar(None, LOOP_EVENTS)


def test_log_plot_marks_values_below_the_floor_and_never_draws_them_at_it():
    n = 400
    alt = np.full(n, 1.4e-11)                   # the pole's altitude error: all below 1e-10 m
    pitch = np.where(np.arange(n) % 2 == 0, 3e-15, 2e-12)  # every other row below 1e-14 deg
    pitch[:10] = 0.0
    res = _result(n - 1.0, n=n, err_alt_m=alt, err_pitch_deg=pitch, err_north_m=np.full(n, 1e-6))
    fig = plots.errors_log_figure(res, [], "x")
    try:
        att, pos = _panel(fig, 1, 0), _panel(fig, 2, 0)
        for ax, unit in ((_panel(fig, 0, 0), "deg"), (att, "deg"), (pos, "m")):
            floor = plots.LOG_FLOOR[unit]
            for line in ax.get_lines():
                y = np.asarray(line.get_ydata(), float)
                assert not np.any(y[np.isfinite(y)] < floor)
                assert not np.any(y == floor)                 # nothing drawn as a line at the floor
            (band,) = [p for p in ax.patches if p.get_gid() == "below floor"]
            ys = band.get_path().transformed(band.get_patch_transform()).vertices[:, 1]
            assert min(ys) == pytest.approx(ax.get_ylim()[0]) and max(ys) == pytest.approx(floor)
            (note,) = [t for t in ax.texts if t.get_gid() == "below floor note"]
            assert note.get_text() == f"below floor (< {floor:g} {unit}, rounding): not drawn"
            assert ax.get_ylim()[0] < floor and ax.get_yscale() == "log"
        legend = {t.get_text().split("\n")[0]: t.get_text() for t in pos.get_legend().get_texts()}
        assert legend["altitude"] == "altitude\n  below floor throughout"
        alt_lines = [line for line in pos.get_lines() if line.get_label().startswith("altitude")]
        assert all(len(line.get_xdata()) == 0 for line in alt_lines)      # not drawn at all
        (pitch_line,) = [line for line in att.get_lines() if line.get_label().startswith("pitch")]
        y = np.asarray(pitch_line.get_ydata(), float)
        assert np.all(np.isnan(y[::2])) and np.all(y[11::2] == 2e-12)
        assert pitch_line.get_label() == "pitch\n  205 of 400 rows below floor"   # zeros included
        # the isolated samples between the gaps are dots (a line would not show them)
        dots = [line for line in att.get_lines() if line.get_marker() == "." and line.get_color() == "tab:blue"]
        assert len(dots) == 1 and np.all(np.asarray(dots[0].get_ydata()) == 2e-12)
        assert legend["north"] == "north"          # nothing below the floor: the label alone
    finally:
        _close(fig)


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 - 0.5 and b.x0 < a.x1 - 0.5 and a.y0 < b.y1 - 0.5 and b.y0 < a.y1 - 0.5


@pytest.mark.parametrize("events, stop", [(LOOP_EVENTS, 2500.0), (POLE_EVENTS, 14000.0)])
@pytest.mark.parametrize("which", ["errors", "errors_log"])
def test_event_labels_do_not_overlap_each_other_the_curves_or_the_rows(events, stop, which):
    make = plots.errors_figure if which == "errors" else plots.errors_log_figure
    fig = make(_result(stop), events, "a run")
    try:
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        panels = [a for a in fig.axes if a.get_label().startswith("panel ")]
        strips = _strips(fig)
        assert len(strips) == (3 if which == "errors" else 1)
        for strip in strips:
            marks = [t for t in strip.texts if (t.get_gid() or "").startswith("event ")]
            assert [t.get_text() for t in marks] == [str(n) for n in range(1, len(events) + 1)]
            boxes = [t.get_bbox_patch().get_window_extent(r) for t in marks]
            for i, a in enumerate(boxes):
                for b in boxes[i + 1:]:
                    assert not _overlap(a, b)
                # inside the strip, on no panel (neither its curves nor another row)
                s = strip.get_window_extent(r)
                assert s.y0 - 0.5 <= a.y0 and a.y1 <= s.y1 + 0.5
                assert not any(_overlap(a, p.get_window_extent(r)) for p in panels)
            # each marker at its event's time
            for t, e in zip(marks, events):
                assert t.get_position()[0] == pytest.approx(e["t_s"] / plots.time_axis([0.0, stop])[1])
        legend = fig.legends[0]
        lb = legend.get_window_extent(r)
        assert all(not _overlap(lb, p.get_tightbbox(r)) for p in panels + strips)
        assert [t.get_text() for t in legend.get_texts()][:3] == [
            f"1  100 s  {events[0]['what']}", f"2  500 s  {events[1]['what']}",
            f"3  {events[2]['t_s']:g} s  {events[2]['what']}"]
        title = fig._suptitle.get_window_extent(r)
        assert all(not _overlap(title, a.get_tightbbox(r)) for a in panels + strips)
        for a in panels + strips:          # rows do not run into each other
            for b in panels + strips:
                if a is not b and a.get_label() != b.get_label():
                    assert not _overlap(a.get_window_extent(r), b.get_window_extent(r))
    finally:
        _close(fig)


def test_event_levels_stagger_close_events_only():
    # 1000 pt wide, 13 pt markers: 15 pt = 1.5 % of the span apart is one row
    assert plots.event_levels([0.0, 20.0, 40.0, 41.0, 42.0, 60.0], 0.0, 1000.0, 1000.0) == [0, 0, 0, 1, 2, 0]
    assert plots.event_levels([0.0, 14.0], 0.0, 1000.0, 1000.0) == [0, 1]
    assert plots.event_levels([], 0.0, 1.0, 100.0) == []


def test_more_events_than_numbers_are_lines_only():
    events = [{"t_s": 10.0 * k, "what": f"mode {k % 3}"} for k in range(1, 31)]
    fig = plots.errors_figure(_result(400.0), events, "x")
    try:
        (strip, *_) = _strips(fig)
        assert len([t for t in strip.texts if (t.get_gid() or "").startswith("event ")]) == plots.MAX_EVENTS
        legend = fig.legends[0]
        assert len(legend.get_texts()) == plots.MAX_EVENTS
        assert "6 later events drawn as lines only" in legend.get_title().get_text()
        assert len([ln for ln in _panel(fig, 0, 0).get_lines() if ln.get_linestyle() == "--"]) == 30
    finally:
        _close(fig)


def test_time_axes_in_seconds_under_an_hour():
    assert plots.time_axis([0.0, 600.0])[1:] == (1.0, "time (s)")
    assert plots.time_axis([0.0, 3599.0])[1:] == (1.0, "time (s)")
    assert plots.time_axis([0.0, 3600.0])[1:] == (3600.0, "time (h)")
    fig = plots.errors_log_figure(_result(600.0), LOOP_EVENTS[:2], "x")
    try:
        ax = _panel(fig, 2, 0)
        assert ax.get_xlabel() == "time (s)" and max(ax.get_lines()[0].get_xdata()) == 600.0
    finally:
        _close(fig)


def _imu(values) -> dict:
    return {f"Imu.{k}": v for k, v in values.items()}


def test_sensor_set_and_earth_model_from_the_effective_parameters(tmp_path):
    ideal = {k: v for k, v in ssv_values(ROOT / "ssp" / "ideal_sensors.ssv").items()}
    assert plots.sensor_set(ideal) == "ideal sensors"
    assert plots.sensor_set({}) == "the paper's sensor errors, seed 1"
    assert plots.sensor_set({"Imu.seed": 3}) == "the paper's sensor errors, seed 3"
    assert plots.sensor_set({"Imu.seed": 3}, seed=False) == "the paper's sensor errors"
    assert plots.sensor_set(_imu(imu.DEFAULTS)) == "the paper's sensor errors, seed 1"
    preset = ssv_values(ROOT / "ssp" / "imu" / "adis16405.ssv")
    assert plots.sensor_set(preset, [ROOT / "ssp"]) == "sensor errors of preset adis16405, seed 1"
    mine = write_ssv(tmp_path / "my_imu.ssv", {"Imu.gyro_bias_x_radps": 1e-7, "Imu.gyro_sf_x": 3e-5,
                                                "Imu.accel_bias_y_mps2": 1e-3, "Imu.gyro_arw_x_radpsqrts": 0.0})
    assert plots.sensor_set(ssv_values(mine), [tmp_path]) == "sensor errors of my_imu.ssv, seed 1"
    assert plots.sensor_set(ssv_values(mine)) == ("sensor errors: 4 Imu parameters differ from the paper's, "
                                                  "seed 1")
    assert plots.sensor_set(dict(ideal, **{"Imu.gyro_bias_x_radps": 1e-7})) == \
        "ideal sensors but gyro_bias_x_radps = 1e-07"
    assert plots.sensor_set({"Imu.gyro_sf_x": 0.0}) == "the paper's sensor errors but gyro_sf_x = 0, seed 1"
    wgs = ssv_values(ROOT / "ssp" / "wgs84.ssv")
    assert plots.describe_run({"scenario": "loop", "parameters": dict(ideal, **wgs)}) == "loop, ideal sensors, WGS84"
    assert plots.describe_run({"scenario": "loop", "parameters": ideal}) == "loop, ideal sensors, sphere"
    assert plots.describe_run({"scenario": "loop", "parameters": dict(ideal, **{"Ins.earth_model": "wgs84"})}) == \
        "loop, ideal sensors, truth sphere, Ins WGS84"
    assert plots.earth_text(None, "WGS84") == "Ins on WGS84"


def test_plot_all_titles_name_scenario_sensors_and_earth(tmp_path, monkeypatch):
    ideal = ssv_values(ROOT / "ssp" / "ideal_sensors.ssv")
    (tmp_path / "summary.json").write_text(json.dumps({"scenario": "loop", "parameters": ideal,
                                                       "ssp": str(ROOT / "ssp" / "loop.ssp")}))
    titles = []
    save = plots._save

    def keep(fig, path):
        titles.append(fig._suptitle.get_text())
        return save(fig, path)

    monkeypatch.setattr(plots, "_save", keep)
    paths = plots.plot_all(_result(30.0), LOOP_EVENTS[:1], tmp_path, title="loop")
    assert [p.name for p in paths] == ["errors.png", "errors_log.png"] and all(p.is_file() for p in paths)
    assert titles == ["Navigation errors against the truth: loop, ideal sensors, sphere",
                      "|Navigation errors| against the truth (log scale): loop, ideal sensors, sphere"]
    # a summary.json of another run is not used
    assert plots._summary_description(tmp_path, "pole_crossing") == "pole_crossing"
    # no error columns: no figure
    bare = np.zeros(3, dtype=[("time", float)])
    assert plots.plot_all(bare, [], tmp_path / "none", description="x") == []
    assert not (tmp_path / "none").exists()


@pytest.mark.parametrize("which", ["errors", "errors_log"])
def test_a_long_title_wraps_inside_the_figure_above_the_panels(which):
    make = plots.errors_figure if which == "errors" else plots.errors_log_figure
    description = ("playback, recorded IMU transfer_align_fog_mems.mat (gyro and accelerometer biases removed), "
                   "WGS84, and a long tail to make it longer than any one line of the figure")
    fig = make(_result(100.0), [], description, reference="the record's FOG reference (fogavp)")
    try:
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        title = fig._suptitle.get_window_extent(r)
        box = fig.bbox
        assert "\n" in fig._suptitle.get_text() and fig._suptitle.get_text().replace("\n", " ").endswith(description)
        assert box.x0 <= title.x0 and title.x1 <= box.x1 and title.y1 <= box.y1
        assert all(not _overlap(title, a.get_tightbbox(r)) for a in fig.axes)
    finally:
        _close(fig)
