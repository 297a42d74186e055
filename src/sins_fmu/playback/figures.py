"""The figures of a playback run (``sins-fmu run`` of a system with an ImuPlayback component;
sins_fmu.playback.recorder).

Where the record carries truth (``truth_*`` columns: a record of ``sins-fmu record``) the run's
``err_*`` columns are drawn as for the scenarios (``errors.png``, ``errors_log.png``,
sins_fmu.plots); where it carries a reference trajectory -- the FOG reference ``fogavp`` of the
PSINS MATLAB car record -- the same figures against it (:func:`reference_errors`; the figures
only: ``result.csv`` and ``summary.json`` keep no reference errors); otherwise
``navigation.png`` (track, velocities, attitude). The titles name the playback system, the
record as the sensor set with the ImuPlayback's corrections, and the Earth models
(:func:`playback_description`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sins_core import earth, errors, records
from sins_core.earth import EARTH_RADIUS_M

from .. import plots as plots_mod
from ..cosim.results import load_result
from ..fileio import atomic_path
from ..plots import pyplot

INS = "Ins"


def reference_errors(result, rs, time_offset):
    """The navigation errors of a playback run against the record's reference trajectory, for
    the figures only (``result.csv`` and ``summary.json`` are not changed): the PSINS MATLAB
    record's FOG reference (``fogavp``: attitude, velocity, geodetic position at 10 Hz). A
    structured array ``time``, ``Ins.lat_rad`` and every ``err_*`` of ``sins_core.errors`` on
    WGS84 (the reference's positions are geodetic; the Ins's latitude, longitude and height are
    read as geodetic too, whatever its Earth model), in the grid of the reference's first
    sample with north along its meridian, at the result rows whose record time coincides with a
    reference sample (within 1e-6 s); None if the record has no reference or fewer than two
    rows coincide."""
    if rs.rec.meta.get("reference") != "fogavp":
        return None
    from sins_core.rotations import euler_krylov_to_quat, quat_mul  # noqa: PLC0415 - only for a reference

    from .cases import psins_to_euler_krylov  # noqa: PLC0415 - only for a reference

    try:
        ref = records.read_psins_reference(rs.rec.source)
    except (records.RecordError, OSError):
        return None
    t_ref = np.asarray(ref["t"], float)
    tau = np.asarray(result["time"], float) + time_offset
    order = np.argsort(t_ref, kind="stable")
    ts = t_ref[order]
    j = np.clip(np.searchsorted(ts, tau), 0, len(ts) - 1)
    jm = np.clip(j - 1, 0, len(ts) - 1)
    pick = np.where(np.abs(ts[jm] - tau) < np.abs(ts[j] - tau), jm, j)
    rows = np.flatnonzero(np.abs(ts[pick] - tau) <= 1e-6)
    if len(rows) < 2:
        return None
    k = order[pick[rows]]
    att = np.array([psins_to_euler_krylov(ref["pitch"][i], ref["roll"][i], ref["yaw"][i]) for i in k])
    lat, lon, h = ref["lat"][k], ref["lon"][k], ref["h"][k]
    q_t = quat_mul(earth.q_n_e(lat, lon), euler_krylov_to_quat(att[:, 0], att[:, 1], att[:, 2]))
    r_t = earth.ecef_from_geodetic(lat, lon, h)
    truth = {"lat_rad": lat, "lon_rad": lon, "alt_m": h, "psi_rad": att[:, 0], "theta_rad": att[:, 1],
             "gamma_rad": att[:, 2], **{f"r_e_{a}_m": r_t[:, i] for i, a in enumerate("xyz")},
             **{f"q_be_{i}": q_t[:, i] for i in range(4)}}
    ins = {n: np.asarray(result[f"{INS}.{n}"], float)[rows]
           for n in ("lat_rad", "lon_rad", "alt_m", "psi_rad", "theta_rad", "gamma_rad",
                     "q_be_0", "q_be_1", "q_be_2", "q_be_3")}
    r_i = earth.ecef_from_geodetic(ins["lat_rad"], ins["lon_rad"], ins["alt_m"])
    ins.update({f"r_e_{a}_m": r_i[:, i] for i, a in enumerate("xyz")})
    normal = errors.grid_normal_e(float(ref["lat"][k[0]]), float(ref["lon"][k[0]]), 0.0)
    with np.errstate(all="ignore"):
        err = errors.navigation_errors(truth, ins, normal, earth.WGS84)
    out = np.zeros(len(rows), dtype=[("time", float), (f"{INS}.lat_rad", float)]
                   + [(f"err_{key}", float) for key in errors.ERROR_KEYS])
    out["time"] = np.asarray(result["time"], float)[rows]
    out[f"{INS}.lat_rad"] = ins["lat_rad"]
    for key in errors.ERROR_KEYS:
        out[f"err_{key}"] = np.asarray(err[key], float)
    return out


def playback_description(summary, rs, vals, truth_model=None) -> str:
    """The run in the figures' titles: the playback system (and the recorded scenario), the
    record as the sensor set with the corrections the ImuPlayback applies, the Earth models
    (``truth_model``: that of the truth or reference, None without one)."""
    params = summary.get("parameters") or {}
    recorded = rs.rec.meta.get("scenario")
    what = f"{summary.get('scenario', 'playback')}" + (f" of {recorded}" if recorded else "")

    def nonzero(pattern):
        return any(float(vals.get(pattern.format(a), 0.0) or 0.0) != 0.0 for a in "xyz")

    corrections = [text for pattern, text in (("gyro_bias_{}_radps", "gyro"), ("accel_bias_{}_mps2", "accelerometer"))
                   if nonzero(pattern)]
    corrections = [" and ".join(corrections) + " biases removed"] if corrections else []
    if nonzero("mount_{}_rad"):
        corrections.append("mounting rotation applied")
    sensors = f"recorded IMU {Path(rs.rec.source).name}" + (f" ({', '.join(corrections)})" if corrections else "")
    return f"{what}, {sensors}, {plots_mod.earth_text(truth_model, plots_mod.earth_model_name(params, INS))}"


def plot_navigation(result, path, title=""):
    """Latitude/longitude track, velocities and attitude of a playback run without truth or
    reference (:func:`navigation_figure`), written to ``path``."""
    fig = navigation_figure(result, title)
    with atomic_path(path, suffix=".png") as tmp:  # --out never holds a half-written figure
        fig.savefig(tmp, dpi=110, format="png")
    pyplot().close(fig)
    return Path(path)


def navigation_figure(result, title=""):
    """The figure of navigation.png: track from the start, velocities, heading, pitch and roll
    (time in s under an hour, else in h)."""
    plt = pyplot()
    ts, _, tlabel = plots_mod.time_axis(np.asarray(result["time"], float))
    g = lambda n: np.asarray(result[f"{INS}.{n}"], float)  # noqa: E731
    R = EARTH_RADIUS_M
    lat, lon = g("lat_rad"), g("lon_rad")
    north = (lat - lat[0]) * R
    east = (lon - lon[0]) * R * np.cos(lat[0])
    fig, ax = plt.subplots(2, 2, figsize=(12, 8))
    ax[0, 0].plot(east, north)
    ax[0, 0].set_xlabel("east (m)")
    ax[0, 0].set_ylabel("north (m)")
    ax[0, 0].set_title("track from the start")
    ax[0, 0].axis("equal")
    for n, lab in (("v_north_mps", "north"), ("v_east_mps", "east"), ("v_up_mps", "up")):
        ax[0, 1].plot(ts, g(n), label=lab)
    ax[0, 1].set_ylabel("velocity (m/s)")
    ax[0, 1].legend()
    ax[1, 0].plot(ts, np.degrees(g("psi_rad")))
    ax[1, 0].set_ylabel("heading psi (deg, ccw from north)")
    ax[1, 1].plot(ts, np.degrees(g("theta_rad")), label="pitch")
    ax[1, 1].plot(ts, np.degrees(g("gamma_rad")), label="roll")
    ax[1, 1].set_ylabel("deg")
    ax[1, 1].legend()
    for a in (ax[0, 1], ax[1, 0], ax[1, 1]):
        a.set_xlabel(tlabel)
        a.grid(True, alpha=0.3)
    ax[0, 0].grid(True, alpha=0.3)
    fig.suptitle(f"Playback navigation (no truth or reference in the record){': ' + title if title else ''}")
    fig.tight_layout()
    return fig


def playback_plots(out, summary, rs, vals, offset, has_truth):
    """errors.png / errors_log.png against the record's truth (its err_* columns) or its
    reference (:func:`reference_errors`), else navigation.png."""
    res = load_result(out / "result.csv")
    if has_truth:
        model = "WGS84" if rs.rec.meta.get("truth_earth_model") == "wgs84" else "sphere"
        plots_mod.plot_all(res, summary["events"], out, description=playback_description(summary, rs, vals, model),
                           reference=f"the recorded truth ({Path(rs.rec.source).name})")
        return
    ref = reference_errors(res, rs, offset)
    if ref is not None:
        plots_mod.plot_all(ref, summary["events"], out,
                           description=playback_description(summary, rs, vals, "WGS84"),
                           reference=f"the record's FOG reference ({rs.rec.meta['reference']})")
        return
    plot_navigation(res, out / "navigation.png", title=playback_description(summary, rs, vals))
