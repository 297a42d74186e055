"""Navigation errors that stay well defined through the pole and the loop (docs/conventions.md).

Attitude: the error rotation ``delta`` (small rotation vector, ECEF axes) with
``C_b^e(ins) = exp([delta x]) C_b^e(true)``, computed from quaternions so that errors of 1e-12 rad
are resolved. It is split into
- heading_deg: the component about the true local vertical (positive = computed heading turned
  counter-clockwise seen from above, the paper's sign of psi);
- pitch_deg: the tilt component about the true body right axis projected on the horizontal
  (it stays horizontal through a pitch loop);
- roll_deg: the tilt component about the horizontal axis perpendicular to it (the body forward
  axis projected on the horizontal when the body is level).
The local vertical is the radial direction on the sphere and the ellipsoid normal on WGS84.
Position: the ECEF difference ``r_ins - r_true`` in the true local *grid* frame: grid east is the
horizontal part of the track's great-circle normal (constant in ECEF), grid north = up x east. At
the start of a northbound track grid north/east are geographic north/east; unlike geographic axes
the grid frame is continuous across the pole (past it, grid north points along the track, i.e.
geographic south). alt_m is the altitude difference.

Output-angle errors (the paper's delta theta, delta gamma, delta Psi): psi_output_deg,
pitch_output_deg and roll_output_deg are the differences of the *reported* Euler-Krylov angles
(true heading, pitch, roll w.r.t. the geographic trihedron at each one's own position; see
:func:`heading_output_error_deg`, :func:`output_angle_errors_deg`). They differ from the attitude
(psi-angle) errors above by the position error: the geographic trihedron at the computed position
is turned against the true one by the position error angles.

Near a pole the reported true heading is ill-conditioned: a horizontal position error dr across
the track at a distance d from the pole turns north by dr / d, so psi_output_deg there measures
the geometry, not the INS (it is undefined at the pole itself). grid_heading_output_deg is the
difference of the reported *grid* headings psi + lambda (northern hemisphere; psi - lambda in the
southern, by the true latitude's sign): grid north is the direction of the Greenwich meridian at
the pole, the convention of polar navigation, and it is continuous through the pole, so this
reported-angle error stays well defined there.
"""
import math

import numpy as np

from . import earth, units
from .rotations import quat_axis, quat_conj, quat_mul, quat_to_dcm, quat_to_rotvec

ERROR_KEYS = ("pitch_deg", "roll_deg", "heading_deg", "north_m", "east_m", "horizontal_m", "alt_m", "psi_output_deg",
              "pitch_output_deg", "roll_output_deg", "grid_heading_output_deg")


def grid_normal_e(lat0_rad, lon0_rad, azimuth0_rad):
    """Unit normal (ECEF) of the track's great circle = the track frame's right axis at the start."""
    q_te = quat_mul(earth.q_n_e(lat0_rad, lon0_rad), quat_axis(2, azimuth0_rad))
    return quat_to_dcm(q_te)[:, 2].copy()


def _stack(d, prefix, n):
    return np.stack([np.asarray(d[f"{prefix}{i}"], dtype=float) for i in n], axis=-1)


def navigation_errors(truth, ins, grid_normal, earth_model=earth.SPHERE):
    """Errors of ``ins`` against ``truth``: dicts of 1-D arrays keyed by FMU output names.

    Uses ``r_e_{x,y,z}_m``, ``q_be_{0..3}`` and ``alt_m`` of both (on WGS84 also the truth's
    ``lat_rad``, ``lon_rad``: the local vertical is the ellipsoid normal); returns a dict of
    arrays keyed by :data:`ERROR_KEYS`.
    """
    r_t = _stack(truth, "r_e_", ("x_m", "y_m", "z_m"))
    r_i = _stack(ins, "r_e_", ("x_m", "y_m", "z_m"))
    q_t = _stack(truth, "q_be_", "0123")
    q_i = _stack(ins, "q_be_", "0123")
    up = (earth.up_from_lat_lon(np.asarray(truth["lat_rad"], float), np.asarray(truth["lon_rad"], float))
          if earth_model == earth.WGS84 else None)
    out = errors_from_arrays(r_t, q_t, np.asarray(truth["alt_m"], float), r_i, q_i,
                             np.asarray(ins["alt_m"], float), grid_normal, up=up)
    out.update(output_angle_errors_deg(truth, ins))
    return out


def output_angle_errors_deg(truth, ins):
    """The output-angle errors of ``ins`` against ``truth`` (dicts with ``psi_rad``,
    ``theta_rad``, ``gamma_rad``, and ``lon_rad`` or else ``r_e_{x,y,z}_m``): psi_output_deg,
    pitch_output_deg, roll_output_deg and grid_heading_output_deg, each the difference of the
    reported angles wrapped to +-180 deg."""
    # the hemisphere of the grid: the true latitude's sign, which is that of r_e_z on both models
    north = truth["lat_rad"] if "lat_rad" in truth else truth["r_e_z_m"]
    return {"psi_output_deg": heading_output_error_deg(truth["psi_rad"], ins["psi_rad"]),
            "pitch_output_deg": heading_output_error_deg(truth["theta_rad"], ins["theta_rad"]),
            "roll_output_deg": heading_output_error_deg(truth["gamma_rad"], ins["gamma_rad"]),
            "grid_heading_output_deg": heading_output_error_deg(grid_heading_rad(truth, north),
                                                                grid_heading_rad(ins, north))}


def grid_heading_rad(angles, hemisphere):
    """Grid heading psi + lambda (psi - lambda where ``hemisphere`` < 0), counter-clockwise like
    psi: the heading against grid north, the direction of the Greenwich meridian at the nearer
    pole. ``angles`` holds ``psi_rad`` and ``lon_rad`` (or ``r_e_{x,y}_m``)."""
    lon = (np.asarray(angles["lon_rad"], float) if "lon_rad" in angles
           else np.arctan2(np.asarray(angles["r_e_y_m"], float), np.asarray(angles["r_e_x_m"], float)))
    sign = np.where(np.asarray(hemisphere, float) < 0.0, -1.0, 1.0)
    return np.asarray(angles["psi_rad"], float) + sign * lon


def heading_output_error_deg(psi_true_rad, psi_ins_rad):
    """Difference of the *reported* true headings (the paper's delta Psi), wrapped to +-180 deg
    (also used for the reported pitch and roll).

    Unlike heading_deg it compares each heading with north at its own position, so near a pole
    it also contains the convergence of the meridians between the true and computed positions
    (delta lambda sin phi); it is undefined at the pole itself.
    """
    d = np.asarray(psi_ins_rad, float) - np.asarray(psi_true_rad, float)
    return np.degrees((d + math.pi) % (2 * math.pi) - math.pi)


def errors_from_arrays(r_t, q_t, alt_t, r_i, q_i, alt_i, grid_normal, up=None):
    """Same as :func:`navigation_errors` on (n, 3) / (n, 4) arrays; ``up`` the true local
    vertical (n, 3), by default the radial direction of ``r_t`` (the sphere's)."""
    if up is None:
        up = r_t / np.linalg.norm(r_t, axis=-1, keepdims=True)
    delta = quat_to_rotvec(quat_mul(q_i, quat_conj(q_t)))
    c_t = quat_to_dcm(q_t)
    right = c_t[..., :, 2]
    right_h = right - np.sum(right * up, axis=-1, keepdims=True) * up
    right_h /= np.linalg.norm(right_h, axis=-1, keepdims=True)
    fwd_h = np.cross(up, right_h)
    n = np.asarray(grid_normal, dtype=float)
    # an elementwise product and a 3-term sum, not a matmul: BLAS may round a row differently
    # depending on its place in the array, and each row's errors must not depend on the others
    east = n - np.sum(up * n, axis=-1, keepdims=True) * up
    east /= np.linalg.norm(east, axis=-1, keepdims=True)
    north = np.cross(up, east)
    dr = r_i - r_t
    de, dn = np.sum(dr * east, axis=-1), np.sum(dr * north, axis=-1)
    deg = units.DEG_PER_RAD
    return {"pitch_deg": np.sum(delta * right_h, axis=-1) * deg,
            "roll_deg": np.sum(delta * fwd_h, axis=-1) * deg,
            "heading_deg": np.sum(delta * up, axis=-1) * deg,
            "north_m": dn, "east_m": de, "horizontal_m": np.hypot(dn, de),
            "alt_m": alt_i - alt_t}
