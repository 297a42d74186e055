"""Earth models, frames, position conversions, gravitation (conventions: docs/conventions.md).

Two models (``earth_model``): the paper's sphere (the functions without ``wgs84`` or ``geodetic``
in their names) and WGS84 (the ellipsoid, geodetic coordinates, Somigliana normal gravity; the
section at the end of this module).

Frames
- ``e``  ECEF: x in the equator at longitude 0, y at 90 deg E, z to the North Pole.
- ``X``  the paper's inertial frame: X1 along the polar axis, X2 and X3 in the equator, coinciding
  with ECEF x and y at t = 0 (so ``X = (z_e, x_e, y_e)`` at t = 0). Eq. (3) of the paper holds for
  the quaternion of a geographic trihedron relative to X.
- ``n``  geographic trihedron zeta: 1 north, 2 up, 3 east (right-handed).

``U`` is the Earth rate [rad/s], ``R`` the sphere radius [m], ``mu = g0 R^2`` the gravitational
parameter, so the gravitation at the surface is ``g0`` [m/s^2] and falls off as 1/r^2.
"""
import math

import numpy as np

from . import units
from .jit import njit
from .rotations import dcm_to_quat, qaxis_s, qmul_s, quat_axis, quat_mul

EARTH_RADIUS_M = 6371000.0
EARTH_RATE_RADPS = 7.292115e-5
G0_MPS2 = units.G0_MPS2  # standard gravity: the one definition, sins_core.units

# paper inertial X -> ECEF at t = 0: X1 = z_e, X2 = x_e, X3 = y_e (columns are X axes in e)
C_X0_E = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
Q_X0_E = dcm_to_quat(C_X0_E)


def gravitation_mps2(r_m, g0_mps2=G0_MPS2, radius_m=EARTH_RADIUS_M):
    """Magnitude of the gravitational attraction at geocentric distance ``r_m`` (points down)."""
    return g0_mps2 * (radius_m / r_m) ** 2


def c_n_e(lat_rad, lon_rad):
    """Geographic (N, U, E) -> ECEF matrix, columns are north, up, east in ECEF; shape (..., 3, 3)."""
    sl, cl = np.sin(lat_rad), np.cos(lat_rad)
    so, co = np.sin(lon_rad), np.cos(lon_rad)
    c = np.empty(np.shape(lat_rad) + (3, 3))
    c[..., 0, 0], c[..., 1, 0], c[..., 2, 0] = -sl * co, -sl * so, cl
    c[..., 0, 1], c[..., 1, 1], c[..., 2, 1] = cl * co, cl * so, sl
    c[..., 0, 2], c[..., 1, 2], c[..., 2, 2] = -so, co, 0.0
    return c


def q_n_e(lat_rad, lon_rad):
    """Quaternion of :func:`c_n_e`, built from axis rotations (no matrix-to-quaternion step).

    ``C_n^e = R3(lon) R2(-lat) C_n^e(0, 0)`` where at (0, 0) north = z_e, up = x_e, east = y_e.
    """
    return quat_mul(quat_mul(quat_axis(3, lon_rad), quat_axis(2, -np.asarray(lat_rad, float))), Q_X0_E)


_Q_X0_E_T = tuple(float(x) for x in Q_X0_E)


@njit
def q_n_e_s(lat_rad, lon_rad):
    """:func:`q_n_e` of one point as a 4-tuple, for the compiled kernels (same operations)."""
    return qmul_s(qmul_s(qaxis_s(3, lon_rad), qaxis_s(2, -lat_rad)), _Q_X0_E_T)


def ecef_from_geo(lat_rad, lon_rad, alt_m, radius_m=EARTH_RADIUS_M):
    """ECEF position [m] of latitude, longitude [rad], altitude [m] over the sphere."""
    r = radius_m + np.asarray(alt_m, dtype=float)
    cl = np.cos(lat_rad)
    return np.stack((r * cl * np.cos(lon_rad), r * cl * np.sin(lon_rad), r * np.sin(lat_rad)), axis=-1)


def geo_from_ecef(r_e_m, radius_m=EARTH_RADIUS_M):
    """(lat, lon, alt) from ECEF; atan2 forms, finite at the poles (longitude 0 on the axis)."""
    x, y, z = r_e_m[..., 0], r_e_m[..., 1], r_e_m[..., 2]
    rho = np.hypot(x, y)
    return np.arctan2(z, rho), np.arctan2(y, x), np.sqrt(rho * rho + z * z) - radius_m


def q_x_e(t_s, earth_rate_radps=EARTH_RATE_RADPS):
    """Quaternion of inertial X -> ECEF at time t: the Earth has turned by U t about z_e."""
    return quat_mul(quat_axis(3, -earth_rate_radps * np.asarray(t_s, dtype=float)), Q_X0_E)


def eq3_lat_lon(eps, t_s, earth_rate_radps=EARTH_RATE_RADPS):
    """The paper's eq. (3) for the navigation quaternion (geographic trihedron -> X), atan2 form.

    phi = asin(2(e1 e2 - e0 e3)); lambda = atan2(-2(e2 e3 - e0 e1), 2(e1 e3 + e0 e2)... ) - U t.
    The printed asin for lambda is ambiguous past 90 deg, so the cosine comes from the X2 component
    of the east axis's partner, the up axis, projected on the equator.
    """
    e0, e1, e2, e3 = eps[..., 0], eps[..., 1], eps[..., 2], eps[..., 3]
    lat = np.arcsin(np.clip(2.0 * (e1 * e2 - e0 * e3), -1.0, 1.0))
    # east axis in X: (C13?, C23, C33) -> sin(lambda_i) = -C[1,2], cos(lambda_i) = C[2,2]
    sin_li = -2.0 * (e2 * e3 - e0 * e1)
    cos_li = e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3
    lon = np.arctan2(sin_li, cos_li) - earth_rate_radps * np.asarray(t_s, dtype=float)
    return lat, wrap_pi(lon)


def wrap_pi(a):
    """Angle wrapped into [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


# ---------------------------------------------------------------------------------------------
# WGS84 (docs/conventions.md, "Earth models"). The ellipsoid and Somigliana's normal gravity of
# the level ellipsoid with the second-order height correction; gravity acts along the ellipsoid
# normal (no plumb-line deflection), and J2 enters only through Somigliana's closed form (the
# normal gravity field is that of the level ellipsoid), the same in the Trajectory and the Ins.
# The compiled kernels freeze these constants when they compile: changing them needs a cleared
# kernel cache (the cache is keyed by the calling files' content).
SPHERE, WGS84 = 0, 1
EARTH_MODELS = ("sphere", "wgs84")
WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
WGS84_GM_M3PS2 = 3.986004418e14
WGS84_RATE_RADPS = 7.292115e-5
WGS84_GAMMA_E_MPS2 = 9.7803253359
WGS84_GAMMA_P_MPS2 = 9.8321849378
_B_M = WGS84_A_M * (1.0 - WGS84_F)
WGS84_K = _B_M * WGS84_GAMMA_P_MPS2 / (WGS84_A_M * WGS84_GAMMA_E_MPS2) - 1.0
WGS84_M = WGS84_RATE_RADPS ** 2 * WGS84_A_M ** 2 * _B_M / WGS84_GM_M3PS2


def earth_model_index(name, model_id=0):
    """SPHERE or WGS84 from the ``earth_model`` String and its Integer twin ``earth_model_id``
    (0 sphere, 1 wgs84): the model is wgs84 if either selects it. ValueError names a bad value."""
    if name not in EARTH_MODELS:
        raise ValueError(f"parameter earth_model = {name!r} must be one of {', '.join(EARTH_MODELS)}")
    if model_id not in (SPHERE, WGS84):
        raise ValueError(f"parameter earth_model_id = {model_id!r} must be 0 (sphere) or 1 (wgs84)")
    return WGS84 if (name == "wgs84" or model_id == WGS84) else SPHERE


def normal_gravity(sin_lat, h_m):
    """WGS84 normal gravity [m/s^2] at geodetic latitude (its sine) and height ``h_m``: Somigliana
    on the ellipsoid times the second-order height correction (gravity = gravitation + centrifugal).
    Floats or arrays; :func:`normal_gravity_s` is the compiled form (the same operations)."""
    s2 = sin_lat * sin_lat
    g0 = WGS84_GAMMA_E_MPS2 * (1.0 + WGS84_K * s2) / np.sqrt(1.0 - WGS84_E2 * s2)
    a = WGS84_A_M
    return g0 * (1.0 - 2.0 / a * (1.0 + WGS84_F + WGS84_M - 2.0 * WGS84_F * s2) * h_m + 3.0 / (a * a) * h_m * h_m)


normal_gravity_s = njit(normal_gravity)


def normal_gravity_mps2(lat_rad, h_m):
    """:func:`normal_gravity` of the geodetic latitude [rad]."""
    return normal_gravity(np.sin(lat_rad), np.asarray(h_m, dtype=float))


def radii_of_curvature_m(lat_rad):
    """(meridian M, transverse N) radii of curvature of the WGS84 ellipsoid [m]."""
    w2 = 1.0 - WGS84_E2 * np.sin(lat_rad) ** 2
    n = WGS84_A_M / np.sqrt(w2)
    return n * (1.0 - WGS84_E2) / w2, n


def ecef_from_geodetic(lat_rad, lon_rad, h_m):
    """ECEF position [m] of geodetic latitude, longitude [rad] and height [m] over WGS84."""
    _, n = radii_of_curvature_m(lat_rad)
    h = np.asarray(h_m, dtype=float)
    cl = np.cos(lat_rad)
    return np.stack(((n + h) * cl * np.cos(lon_rad), (n + h) * cl * np.sin(lon_rad),
                     (n * (1.0 - WGS84_E2) + h) * np.sin(lat_rad)), axis=-1)


def geodetic_from_ecef(r_e_m, iterations=6):
    """(geodetic lat, lon, h) from ECEF over WGS84: fixed-point iteration on the latitude (converged
    to rounding in 5 iterations at aircraft heights), finite at the poles (longitude 0 on the axis)."""
    x, y, z = r_e_m[..., 0], r_e_m[..., 1], r_e_m[..., 2]
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1.0 - WGS84_E2))
    for _ in range(iterations):
        _, n = radii_of_curvature_m(lat)
        lat = np.arctan2(z + WGS84_E2 * n * np.sin(lat), p)
    _, n = radii_of_curvature_m(lat)
    s, c = np.sin(lat), np.cos(lat)
    # h along the normal: p cos + z sin - a W (well conditioned at every latitude)
    h = p * c + z * s - WGS84_A_M * np.sqrt(1.0 - WGS84_E2 * s * s)
    return lat, np.arctan2(y, x), h


def up_from_lat_lon(lat_rad, lon_rad):
    """Unit ellipsoid normal (geodetic up) in ECEF; on the sphere the radial direction."""
    cl = np.cos(lat_rad)
    return np.stack((cl * np.cos(lon_rad), cl * np.sin(lon_rad), np.sin(lat_rad)), axis=-1)
