"""The two real records of ``data/psins`` replayed through ``ssp/playback.ssp``.

``write_ssvs(ssp_dir, data)``   writes ``lasergyro_playback.ssv``, ``mems_playback.ssv`` and
    ``mems_playback_bias.ssv`` (Ins initial conditions and ImuPlayback settings, derived from the
    files' headers / reference as documented below) into ``ssp_dir``;
``plot_lasergyro(runs, png)``, ``plot_mems(runs, png)``  the figures of docs/playback.md from the
    results of its ``sins-fmu run`` commands.

``python tools/playback_cases.py ssv|plots`` writes them into ``ssp/`` and ``docs/img/`` (nothing
in this module writes into the repository by itself). The records are read by the project's
readers (``sins_core.records``: the ``.mat`` by its own MATLAB parser, never scipy.io.loadmat).

Both run on WGS84 (``Ins.earth_model_id = 1``): the records come from the real Earth, and their
positions (the header's, the FOG reference's) are geodetic; the reference trajectory is compared
in the local north/east of the reference point through ECEF (``sins_core.earth``).

PSINS conventions (data/psins/README.md): navigation frame east-north-up, body x right, y forward, z up,
``Cnb = Rz(yaw) Rx(pitch) Ry(roll)`` (PSINS ``a2mat``), yaw counter-clockwise from north. Ours:
n = (north, up, east), b = (forward, up, right), Euler-Krylov angles (docs/conventions.md).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sins_core import earth, records
from sins_core.rotations import dcm_to_euler_krylov

from ..cosim.results import load_result
from ..locations import default_root
from ..plots import pyplot
from ..ssp import write_ssv

DATA = default_root() / "data" / "psins"  # the PSINS records shipped with the kit (data/psins/README.md)

# ENU -> (N, U, E) and PSINS body (R, F, U) -> ours (F, U, R)
P_NAV = np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]], float)
P_BODY = P_NAV  # the same cyclic permutation (y, z, x)


def psins_cnb(pitch, roll, yaw):
    """PSINS a2mat: body (x right, y forward, z up) -> ENU."""
    si, sj, sk = math.sin(pitch), math.sin(roll), math.sin(yaw)
    ci, cj, ck = math.cos(pitch), math.cos(roll), math.cos(yaw)
    return np.array([[cj * ck - si * sj * sk, -ci * sk, sj * ck + si * cj * sk],
                     [cj * sk + si * sj * ck, ci * ck, sj * sk - si * cj * ck],
                     [-ci * sj, si, ci * cj]])


def psins_to_euler_krylov(pitch, roll, yaw):
    """(psi, theta, gamma) of ours for a PSINS attitude (radians)."""
    c = P_NAV @ psins_cnb(pitch, roll, yaw) @ P_BODY.T
    return tuple(float(x) for x in dcm_to_euler_krylov(c))


def local_north_east(lat, lon, h, lat0, lon0, h0):
    """North and east [m] of geodetic points from a geodetic origin: their ECEF difference in the
    origin's local level frame (WGS84)."""
    dr = earth.ecef_from_geodetic(lat, lon, h) - earth.ecef_from_geodetic(lat0, lon0, h0)
    c = earth.c_n_e(lat0, lon0)          # columns north, up, east (ECEF)
    return dr @ c[..., 0], dr @ c[..., 2]


def lasergyro_parameters(data=DATA, psi0_deg=None) -> dict:
    """Alignment on 600-980 s of the record (quiet, before the 990 s rocking), then navigation
    to the end; geodetic position, height and coarse yaw from the header; WGS84."""
    path = Path(data) / "lasergyro.imu"
    rec = records.read_psins(path)
    m = rec.meta
    lat, lon, h = math.radians(m["lat0_deg"]), math.radians(m["lon0_deg"]), m["h0_m"]
    yaw = m["yaw0_deg"] if psi0_deg is None else psi0_deg
    return {"ImuPlayback.file": str(path), "ImuPlayback.time_offset_s": 600.0,
            "ImuPlayback.alt_aid_code": 3,   # alt_aid = parameter, by its Integer twin (no String binding)
            "ImuPlayback.alt_aid_value_m": float(h), "Ins.earth_model_id": earth.WGS84,
            "Ins.lat0_rad": lat, "Ins.lon0_rad": lon, "Ins.alt0_m": float(h),
            "Ins.psi0_rad": math.radians(yaw),
            "Ins.theta0_rad": 0.0, "Ins.gamma0_rad": 0.0, "Ins.align_end_s": 380.0}


def mems_parameters(data=DATA, bias: bool = False, mount: float = 0.0) -> dict:
    """Navigation from the FOG reference at its first sample (t = 0.1 s -> simulation time 0):
    position, velocity, attitude; altitude aid from the reference height (record column).
    ``bias``: subtract the published eb0, db0; ``mount``: +1 / -1 applies +-mu0 as the mounting
    rotation (0: none)."""
    path = Path(data) / "transfer_align_fog_mems.mat"
    meta = records.read_mat(path).meta
    ref = records.read_psins_reference(path)
    pitch, roll, yaw, ve, vn, vu, lat, lon, h, t = (ref[k][0] for k in records.FOGAVP_COLUMNS)
    psi, theta, gamma = psins_to_euler_krylov(pitch, roll, yaw)
    d = {"ImuPlayback.file": str(path), "ImuPlayback.time_offset_s": float(t),
         "ImuPlayback.alt_aid_code": 2,      # alt_aid = record, by its Integer twin (no String binding)
         "Ins.earth_model_id": earth.WGS84,
         "Ins.lat0_rad": float(lat), "Ins.lon0_rad": float(lon), "Ins.alt0_m": float(h),
         "Ins.psi0_rad": psi, "Ins.theta0_rad": theta, "Ins.gamma0_rad": gamma,
         "Ins.v_north0_mps": float(vn), "Ins.v_east0_mps": float(ve), "Ins.v_up0_mps": float(vu),
         "Ins.align_end_s": 0.0}
    if bias:
        eb, db = _published(meta, path, "eb0"), _published(meta, path, "db0")
        for i, a in enumerate("xyz"):
            d[f"ImuPlayback.gyro_bias_{a}_radps"] = float(eb[i])
            d[f"ImuPlayback.accel_bias_{a}_mps2"] = float(db[i])
    if mount:
        mu = _published(meta, path, "mu0")
        for a, v in zip("xyz", (mu[1], mu[2], mu[0])):  # PSINS (x, y, z) -> ours (y, z, x)
            d[f"ImuPlayback.mount_{a}_rad"] = float(mount * v)
    return d


def _published(meta: dict, path, name: str) -> list:
    """The published estimate ``name`` (eb0, db0: biases; mu0: mounting angles; 3 values, PSINS
    axes) of the MATLAB record's metadata."""
    v = meta.get(name)
    if v is None or len(v) != 3:
        raise records.RecordError(f"{path}: no 3-vector {name!r} (the published estimate) in the record")
    return [float(x) for x in v]


def write_ssvs(ssp_dir, data=DATA) -> list:
    """The parameter sets of the two records (module docstring) written into ``ssp_dir``."""
    ssp_dir = Path(ssp_dir)
    out = []
    for name, params in (("lasergyro_playback", lasergyro_parameters(data)),
                         ("mems_playback", mems_parameters(data)),
                         ("mems_playback_bias", mems_parameters(data, bias=True))):
        params = dict(params)
        params.pop("ImuPlayback.file")  # given on the command line (--set ImuPlayback.file=...)
        out.append(write_ssv(ssp_dir / f"{name}.ssv", params, name=name))
    return out


# --------------------------------------------------------------------------------------------
# figures


def _load(d):
    return load_result(Path(d) / "result.csv")


def plot_lasergyro(runs: dict, out_png, align_end_s=380.0, header_yaw_deg=-90.6):
    """runs: {label: result dir} (alignment from different initial headings)."""
    plt = pyplot()
    fig, ax = plt.subplots(2, 2, figsize=(12, 8.5))
    for label, d in runs.items():
        r = _load(d)
        t = np.asarray(r["time"], float)
        lat, lon, h = (np.asarray(r[f"Ins.{q}"], float) for q in ("lat_rad", "lon_rad", "alt_m"))
        north, east = local_north_east(lat, lon, h, lat[0], lon[0], h[0])
        ax[0, 0].plot(t, np.degrees(r["Ins.psi_rad"]), label=label)
        ax[0, 1].plot(t, np.degrees(r["Ins.theta_rad"]), label=f"pitch, {label}")
        ax[0, 1].plot(t, np.degrees(r["Ins.gamma_rad"]), ls="--", label=f"roll, {label}")
        nav = t >= align_end_s
        ax[1, 0].plot(t[nav], north[nav], label=f"north, {label}")
        ax[1, 0].plot(t[nav], east[nav], ls="--", label=f"east, {label}")
        ax[1, 1].plot(t[nav], r["Ins.v_north_mps"][nav], label=f"v north, {label}")
        ax[1, 1].plot(t[nav], r["Ins.v_east_mps"][nav], ls="--", label=f"v east, {label}")
    ax[0, 0].axhline(header_yaw_deg, color="k", lw=0.7, ls=":", label=f"header yaw0 {header_yaw_deg}")
    ax[0, 0].set_ylim(header_yaw_deg - 1.5, header_yaw_deg + 11)
    ax[0, 0].set_ylabel("heading psi (deg, ccw from north)")
    ax[0, 1].set_ylabel("pitch / roll (deg)")
    ax[1, 0].set_ylabel("position drift (m)")
    ax[1, 1].set_ylabel("velocity drift (m/s)")
    for a in ax.ravel():
        a.axvline(align_end_s, color="0.5", lw=0.8)
        a.grid(True, alpha=0.3)
        a.set_xlabel("simulation time (s) = record time - 600 s")
        a.legend(fontsize=7)
    fig.suptitle("Laser-gyro record (parked, 34.246 deg N): alignment 0-380 s "
                 "(levelling 100 s, gyrocompass), then free navigation")
    fig.tight_layout()
    fig.savefig(out_png, dpi=100)
    plt.close(fig)
    return Path(out_png)


def mems_reference(data=DATA):
    """The FOG reference in our conventions: t (simulation time), psi, theta, gamma, v_n, v_e,
    v_u, north, east (m from the start, :func:`local_north_east`)."""
    ref = records.read_psins_reference(Path(data) / "transfer_align_fog_mems.mat")
    att = np.array([psins_to_euler_krylov(p, r, y) for p, r, y in zip(ref["pitch"], ref["roll"], ref["yaw"])])
    lat, lon, h = ref["lat"], ref["lon"], ref["h"]
    north, east = local_north_east(lat, lon, h, lat[0], lon[0], h[0])
    return {"t": ref["t"] - ref["t"][0], "psi": att[:, 0], "theta": att[:, 1], "gamma": att[:, 2],
            "v_n": ref["vn"], "v_e": ref["ve"], "v_u": ref["vu"], "north": north, "east": east,
            "lat": lat, "lon": lon, "h": h}


def mems_errors(result_dir, data=DATA) -> dict:
    """INS minus reference at the reference times (10 Hz): attitude (deg), velocity (m/s),
    position (m)."""
    ref = mems_reference(data)
    r = _load(result_dir)
    t = np.asarray(r["time"], float)
    keep = ref["t"] <= t[-1] + 1e-9
    tt = ref["t"][keep]

    def at(name):
        return np.interp(tt, t, np.asarray(r[f"Ins.{name}"], float))

    wrap = lambda a: (a + math.pi) % (2 * math.pi) - math.pi  # noqa: E731
    e = {"t": tt,
         "heading_deg": np.degrees(wrap(at("psi_rad") - ref["psi"][keep])),
         "pitch_deg": np.degrees(at("theta_rad") - ref["theta"][keep]),
         "roll_deg": np.degrees(at("gamma_rad") - ref["gamma"][keep]),
         "v_north_mps": at("v_north_mps") - ref["v_n"][keep],
         "v_east_mps": at("v_east_mps") - ref["v_e"][keep]}
    # INS minus reference position in the local level frame of each reference point (WGS84)
    lat_r, lon_r, h_r = ref["lat"][keep], ref["lon"][keep], ref["h"][keep]
    dr = (earth.ecef_from_geodetic(at("lat_rad"), at("lon_rad"), at("alt_m"))
          - earth.ecef_from_geodetic(lat_r, lon_r, h_r))
    c = earth.c_n_e(lat_r, lon_r)
    e["north_m"] = np.einsum("ni,ni->n", dr, c[:, :, 0])
    e["east_m"] = np.einsum("ni,ni->n", dr, c[:, :, 2])
    e["horizontal_m"] = np.hypot(e["north_m"], e["east_m"])
    return e


def plot_mems(runs: dict, out_png, data=DATA):
    plt = pyplot()
    ref = mems_reference(data)
    fig, ax = plt.subplots(2, 3, figsize=(15, 8.5))
    ax[0, 0].plot(ref["east"], ref["north"], "k", lw=2.5, alpha=0.4, label="FOG reference")
    for k, (q, lab) in enumerate((("psi", "heading psi"), ("theta", "pitch"), ("gamma", "roll"))):
        ax[1, k].plot(ref["t"], np.degrees(ref[q]), "k", lw=2.5, alpha=0.4, label="FOG reference")
        ax[1, k].set_ylabel(f"{lab} (deg)")
    ax[0, 1].plot(ref["t"], ref["v_n"], "k", lw=2.5, alpha=0.4, label="reference v north")
    ax[0, 1].plot(ref["t"], ref["v_e"], "0.5", lw=2.5, alpha=0.4, label="reference v east")
    for label, d in runs.items():
        r = _load(d)
        t = np.asarray(r["time"], float)
        n_i, e_i = local_north_east(*(np.asarray(r[f"Ins.{q}"], float) for q in ("lat_rad", "lon_rad", "alt_m")),
                                    ref["lat"][0], ref["lon"][0], ref["h"][0])
        ax[0, 0].plot(e_i, n_i, label=label)
        ax[0, 1].plot(t, r["Ins.v_north_mps"], label=f"v north, {label}")
        ax[0, 1].plot(t, r["Ins.v_east_mps"], ls="--", label=f"v east, {label}")
        e = mems_errors(d, data)
        ax[0, 2].semilogy(e["t"], np.maximum(e["horizontal_m"], 1e-3), label=label)
        for k, q in enumerate(("psi_rad", "theta_rad", "gamma_rad")):
            ax[1, k].plot(t, np.degrees(r[f"Ins.{q}"]), label=label)
    ax[0, 0].set_xlabel("east (m)")
    ax[0, 0].set_ylabel("north (m)")
    ax[0, 0].set_title("track")
    ax[0, 1].set_ylabel("velocity (m/s)")
    ax[0, 2].set_ylabel("horizontal position error vs reference (m)")
    for a in ax.ravel():
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
        if a is not ax[0, 0]:
            a.set_xlabel("time (s) from the first reference sample")
    fig.suptitle("MEMS record (moving car), INS started in navigation from the FOG reference")
    fig.tight_layout()
    fig.savefig(out_png, dpi=100)
    plt.close(fig)
    return Path(out_png)
