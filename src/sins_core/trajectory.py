"""The reference ("true") motion: analytic kinematics of the paper's two scenarios.

The object moves along a great circle (the track) through the start point in the direction
``azimuth0`` (the paper's angle convention: counter-clockwise from north about the up axis, so 0 is
north). Along the track the central angle ``sigma(t)`` advances with the speed profile; the track
frame T = (forward, up, right) is carried with it and is smooth through the poles, which is why the
pole crossing needs no special case here. The body attitude is the track frame turned by the
Euler-Krylov angles (rocking + the loop's pitch):

    C_b^T = R2(psi_r) R3(theta_r + chi) R1(gamma_r)

- speed: 0 until ``accel_start_s``; then the acceleration is a smooth trapezoid (half-cosine ramps of
  ``accel_ramp_s``, plateau ``accel_mps2``) ending exactly at ``cruise_speed_mps``;
- rocking: sinusoids in psi, theta, gamma from ``rock_start_s`` with amplitudes faded in over
  ``rock_ramp_s`` (a half-cosine window, so rates and accelerations stay continuous);
- loop: from ``loop_start_s`` the flight-path angle chi runs 0 -> 2 pi in ``loop_duration_s`` with a
  smooth-trapezoid rate (ramps ``loop_ramp_s``) at constant speed; altitude and track angle are the
  integrals of ``V sin chi`` and ``V cos chi / (R + h)``, represented by Chebyshev interpolants
  that are exact to rounding (their convergence is tested against adaptive quadrature).

On WGS84 (``earth_model``) the track's up axis is the ellipsoid normal moving along the same
great circle, the point lies at the geodetic height h on that normal, and the gravity is the
normal gravity (trajectory_kernels.wgs84_motion; docs/conventions.md, "Earth models").

Everything is vectorised over time; :func:`truth` returns the position, velocity, attitude,
``omega_ib_b`` and ``f_b`` at any times, :func:`increments` the exact integrals of ``omega_ib_b``
and ``f_b`` over communication steps (Gauss-Legendre, split at every breakpoint of the profiles, so
each piece is analytic and the quadrature converges to rounding), :func:`truth_rows` both as the
Trajectory FMU's output rows. Where numba runs they are computed per point by the compiled
:mod:`sins_core.trajectory_kernels` (the numpy forms here stay the reference and the fallback).
"""
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import Chebyshev
from numpy.polynomial.legendre import leggauss

from . import earth, jit
from . import trajectory_kernels as TK
from .rotations import quat_axis, quat_conj, quat_mul, quat_to_dcm, quat_to_euler_krylov


@dataclass(frozen=True)
class TrajectoryParams:
    earth_radius_m: float = earth.EARTH_RADIUS_M
    earth_rate_radps: float = earth.EARTH_RATE_RADPS
    g0_mps2: float = earth.G0_MPS2
    lat0_rad: float = math.radians(68.0)
    lon0_rad: float = math.radians(30.0)
    alt0_m: float = 100.0
    azimuth0_rad: float = 0.0
    accel_start_s: float = 1000.0
    accel_mps2: float = 0.5
    cruise_speed_mps: float = 1000.0 / 3.6
    accel_ramp_s: float = 10.0
    rock_start_s: float = 1000.0
    rock_ramp_s: float = 60.0
    rock_psi_amp_rad: float = math.radians(2.0)
    rock_psi_period_s: float = 12.0
    rock_theta_amp_rad: float = math.radians(1.5)
    rock_theta_period_s: float = 8.0
    rock_gamma_amp_rad: float = math.radians(3.0)
    rock_gamma_period_s: float = 10.0
    loop_start_s: float = 1.0e12
    loop_duration_s: float = 30.0
    loop_ramp_s: float = 3.0
    earth_model: str = "sphere"
    earth_model_id: int = 0


def params_from_values(value) -> TrajectoryParams:
    """TrajectoryParams from parameter values, ``value(name)`` for every field: the one mapping
    of the Trajectory FMU and the direct runner."""
    return TrajectoryParams(**{name: value(name) for name in TrajectoryParams.__dataclass_fields__})


def validate(p):
    """Raise ValueError naming the parameter for physically impossible settings."""
    positive = ("earth_radius_m", "g0_mps2", "cruise_speed_mps", "accel_mps2", "accel_ramp_s",
                "rock_ramp_s", "rock_psi_period_s", "rock_theta_period_s", "rock_gamma_period_s",
                "loop_duration_s", "loop_ramp_s")
    for name in positive:
        v = getattr(p, name)
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"parameter {name} = {v!r} must be finite and > 0")
    earth.earth_model_index(p.earth_model, p.earth_model_id)   # ValueError names the parameter
    for name, v in p.__dict__.items():
        if name not in ("earth_model", "earth_model_id") and not math.isfinite(v):
            raise ValueError(f"parameter {name} = {v!r} must be finite")
    if abs(p.lat0_rad) > math.pi / 2:
        raise ValueError(f"parameter lat0_rad = {p.lat0_rad!r} must lie in [-pi/2, pi/2]")
    if p.alt0_m <= -p.earth_radius_m:
        raise ValueError(f"parameter alt0_m = {p.alt0_m!r} is inside the Earth's centre")
    if p.cruise_speed_mps / p.accel_mps2 < p.accel_ramp_s:
        raise ValueError(f"accel_ramp_s = {p.accel_ramp_s!r} is longer than the acceleration phase "
                         f"cruise_speed_mps / accel_mps2 = {p.cruise_speed_mps / p.accel_mps2!r} s")
    if 2.0 * p.loop_ramp_s > p.loop_duration_s:
        raise ValueError(f"loop_ramp_s = {p.loop_ramp_s!r} must be at most loop_duration_s / 2")
    accel_end = p.accel_start_s + p.cruise_speed_mps / p.accel_mps2 + p.accel_ramp_s
    if p.loop_start_s < 1.0e11 and p.loop_start_s < accel_end:
        raise ValueError(f"loop_start_s = {p.loop_start_s!r} must come after the acceleration ends "
                         f"at {accel_end!r} s (the loop is flown at cruise speed)")


# ---------------------------------------------------------------------------------------------
# smooth trapezoid: rate with half-cosine ramps; returns rate, its derivative and two integrals

def smooth_trapezoid(t, t0, ramp, plateau, peak):
    """Rate r(t) (0 -> peak over ``ramp`` s, ``plateau`` s at peak, back to 0), r', int r, int int r.

    All from t0; closed forms on each piece (checked against quadrature in the tests).
    """
    t = np.asarray(t, dtype=float)
    k, c2, half, i1, j1, i2, j2, i3, j3 = TK.trapezoid_constants(float(ramp), float(plateau), float(peak))
    u = t - t0
    w = u - ramp
    d = w - plateau
    a = d - ramp
    up, pl, dn, af = (u >= 0) & (u < ramp), (w >= 0) & (w < plateau), (d >= 0) & (d < ramp), a >= 0
    cu, su = np.cos(k * u), np.sin(k * u)
    cd, sd = np.cos(k * d), np.sin(k * d)
    r = np.where(up, half * (1 - cu), np.where(pl, peak, np.where(dn, half * (1 + cd), 0.0)))
    rd = np.where(up, half * k * su, np.where(dn, -half * k * sd, 0.0))
    i = np.where(up, half * (u - su / k), np.where(pl, i1 + peak * w,
                 np.where(dn, i2 + half * (d + sd / k), np.where(af, i3, 0.0))))
    j = np.where(up, half * (0.5 * u * u + c2 * (cu - 1)),
                 np.where(pl, j1 + i1 * w + 0.5 * peak * w * w,
                          np.where(dn, j2 + i2 * d + half * (0.5 * d * d - c2 * (cd - 1)),
                                   np.where(af, j3 + i3 * a, 0.0))))
    return r, rd, i, j


def fade_in(t, t0, ramp):
    """Window 0 -> 1 over ``ramp`` s from t0 (half cosine) and its derivative."""
    u = np.asarray(t, dtype=float) - t0
    x = np.clip(u / ramp, 0.0, 1.0)
    w = 0.5 * (1.0 - np.cos(math.pi * x))
    wd = np.where((u > 0) & (u < ramp), 0.5 * math.pi / ramp * np.sin(math.pi * x), 0.0)
    return w, wd


# ---------------------------------------------------------------------------------------------

@dataclass
class Track:
    """Parameters plus everything derived from them once (start frame, loop interpolants)."""
    p: TrajectoryParams
    q_t0e: np.ndarray = None
    breakpoints: tuple = ()
    loop: list = field(default_factory=list)   # [(t_a, t_b, cheb_h, cheb_sigma)]
    loop_end_h: float = 0.0
    loop_end_sigma: float = 0.0
    loop_end_s_track: float = 0.0

    def __post_init__(self):
        p = self.p
        validate(p)
        self.earth_model = earth.earth_model_index(p.earth_model, p.earth_model_id)
        self.mu = p.g0_mps2 * p.earth_radius_m ** 2
        self.q_t0e = quat_mul(earth.q_n_e(p.lat0_rad, p.lon0_rad), quat_axis(2, p.azimuth0_rad))
        c = quat_to_dcm(self.q_t0e)
        self.d0, self.u0, self.n0 = c[:, 0].copy(), c[:, 1].copy(), c[:, 2].copy()
        self.acc_plateau = p.cruise_speed_mps / p.accel_mps2 - p.accel_ramp_s
        self.loop_peak = 2.0 * math.pi / (p.loop_duration_s - p.loop_ramp_s)
        self.loop_plateau = p.loop_duration_s - 2.0 * p.loop_ramp_s
        a0 = p.accel_start_s
        bps = [a0, a0 + p.accel_ramp_s, a0 + p.accel_ramp_s + self.acc_plateau,
               a0 + 2 * p.accel_ramp_s + self.acc_plateau, p.rock_start_s, p.rock_start_s + p.rock_ramp_s]
        self.has_loop = p.loop_start_s < 1.0e11
        if self.has_loop:
            l0 = p.loop_start_s
            segs = [l0, l0 + p.loop_ramp_s, l0 + p.loop_ramp_s + self.loop_plateau, l0 + p.loop_duration_s]
            bps += segs
            self._build_loop(segs)
        self.breakpoints = tuple(sorted(set(bps)))
        self.kernel_data = TK.pack(self)   # (prm, loop segments, Chebyshev coefficients)

    # -- loop: h and sigma as Chebyshev interpolants of their analytic rates, piece by piece
    def _build_loop(self, segs, degree=80):
        p = self.p
        v = p.cruise_speed_mps
        r0 = p.earth_radius_m
        h_start = p.alt0_m
        _, _, _, s_l0 = smooth_trapezoid(segs[0], p.accel_start_s, p.accel_ramp_s, self.acc_plateau, p.accel_mps2)
        sig_start = float(s_l0) / (r0 + p.alt0_m)
        self.loop = []
        for ta, tb in zip(segs[:-1], segs[1:]):
            def chi(t):
                return self._chi(t)[0]

            hdot = Chebyshev.interpolate(lambda t: v * np.sin(chi(t)), degree, domain=[ta, tb])
            h = hdot.integ(lbnd=ta, k=h_start)
            sdot = Chebyshev.interpolate(lambda t: v * np.cos(chi(t)) / (r0 + h(t)), degree, domain=[ta, tb])
            sig = sdot.integ(lbnd=ta, k=sig_start)
            self.loop.append((ta, tb, h, sig))
            h_start, sig_start = float(h(tb)), float(sig(tb))
        self.loop_end_h, self.loop_end_sigma = h_start, sig_start
        self.loop_end_s_track = float(smooth_trapezoid(segs[-1], p.accel_start_s, p.accel_ramp_s,
                                                       self.acc_plateau, p.accel_mps2)[3])

    def _chi(self, t):
        p = self.p
        if not self.has_loop:
            z = np.zeros_like(np.asarray(t, dtype=float))
            return z, z, z
        r, rd, i, _ = smooth_trapezoid(t, p.loop_start_s, p.loop_ramp_s, self.loop_plateau, self.loop_peak)
        return i, r, rd

    # -- path: (sigma, sigma', sigma'', h, h', h'') at times t
    def path(self, t):
        p = self.p
        t = np.asarray(t, dtype=float)
        a, _, v, s = smooth_trapezoid(t, p.accel_start_s, p.accel_ramp_s, self.acc_plateau, p.accel_mps2)
        rho0 = p.earth_radius_m + p.alt0_m
        sig, sd, sdd = s / rho0, v / rho0, a / rho0
        h, hd, hdd = np.full_like(t, p.alt0_m), np.zeros_like(t), np.zeros_like(t)
        if self.has_loop:
            end = self.loop[-1][1]
            after = t >= end
            rho_e = p.earth_radius_m + self.loop_end_h
            sig = np.where(after, self.loop_end_sigma + (s - self.loop_end_s_track) / rho_e, sig)
            sd = np.where(after, v / rho_e, sd)
            sdd = np.where(after, a / rho_e, sdd)
            h = np.where(after, self.loop_end_h, h)
            chi, chid, _ = self._chi(t)
            vc = p.cruise_speed_mps
            for ta, tb, hc, sc in self.loop:
                m = (t >= ta) & (t < tb)
                if not m.any():
                    continue
                tm = t[m]
                hm = hc(tm)
                sc_, cc_ = np.sin(chi[m]), np.cos(chi[m])
                rho = p.earth_radius_m + hm
                h[m], hd[m], hdd[m] = hm, vc * sc_, vc * cc_ * chid[m]
                sig[m] = sc(tm)
                sd[m] = vc * cc_ / rho
                sdd[m] = (-vc * sc_ * chid[m] * rho - vc * cc_ * hd[m]) / (rho * rho)
        return sig, sd, sdd, h, hd, hdd

    def rocking(self, t):
        """Euler-Krylov angles of the body in the track frame and their rates (rad, rad/s)."""
        p = self.p
        w, wd = fade_in(t, p.rock_start_s, p.rock_ramp_s)
        u = np.asarray(t, dtype=float) - p.rock_start_s
        out = []
        for amp, per in ((p.rock_psi_amp_rad, p.rock_psi_period_s), (p.rock_theta_amp_rad, p.rock_theta_period_s),
                         (p.rock_gamma_amp_rad, p.rock_gamma_period_s)):
            om = 2.0 * math.pi / per
            sn, cs = np.sin(om * u), np.cos(om * u)
            out.append((amp * w * sn, amp * (wd * sn + w * om * cs)))
        chi, chid, _ = self._chi(t)
        (psi, psid), (th, thd), (ga, gad) = out
        return psi, psid, th + chi, thd + chid, ga, gad


def _kinematics(track, t):
    """Body rates and specific force at times ``t`` with the frames they come from:
    (h, q_te, q_bt, r_t, v_t, omega_ib_b, f_b). The increments need only omega and f."""
    p = track.p
    sig, sd, sdd, h, hd, hdd = track.path(t)
    psi, psid, th, thd, ga, gad = track.rocking(t)
    rho = p.earth_radius_m + h
    q_te = quat_mul(track.q_t0e, quat_axis(3, -sig))
    q_bt = quat_mul(quat_mul(quat_axis(2, psi), quat_axis(3, th)), quat_axis(1, ga))
    c_bt = quat_to_dcm(q_bt)
    U = p.earth_rate_radps
    # Earth rate in T axes: C_e^T (0, 0, U), the third row of C(q_te) (as quat_to_dcm forms it)
    q0, q1, q2, q3 = q_te[..., 0], q_te[..., 1], q_te[..., 2], q_te[..., 3]
    u_t = U * np.stack((2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3),
                       axis=-1)
    # relative rate body/T in T axes from the Euler-Krylov rates (docs/conventions.md)
    sp, cp, st, ct = np.sin(psi), np.cos(psi), np.sin(th), np.cos(th)
    w_tb = np.stack((thd * sp + gad * ct * cp, psid + gad * st, thd * cp - gad * ct * sp), axis=-1)
    w_et = np.stack((0 * sd, 0 * sd, -sd), axis=-1)
    omega_t = u_t + w_et + w_tb
    omega_b = _transpose_times(c_bt, omega_t)
    # kinematics in T axes (forward, up, right): r = rho u
    r_t = np.stack((0 * rho, rho, 0 * rho), axis=-1)
    v_t = np.stack((rho * sd, hd, 0 * rho), axis=-1)
    a_t = np.stack((2 * hd * sd + rho * sdd, hdd - rho * sd * sd, 0 * rho), axis=-1)
    if track.earth_model == earth.SPHERE:
        a_i = a_t + 2.0 * np.cross(u_t, v_t) + np.cross(u_t, np.cross(u_t, r_t))
        f_t = a_i + np.stack((0 * rho, track.mu / rho ** 2, 0 * rho), axis=-1)
    else:
        # WGS84 (trajectory_kernels.wgs84_motion): normal gravity along the ellipsoid normal
        m = TK.wgs84_motion_py(q0, q1, q2, q3, sd, sdd, h, hd, hdd)
        r_t, v_t, a_t = (np.stack(m[i:i + 3], axis=-1) for i in (0, 3, 6))
        f_t = a_t + 2.0 * np.cross(u_t, v_t)
        f_t[:, 1] += earth.normal_gravity(2.0 * (q2 * q3 + q0 * q1), h)
    f_b = _transpose_times(c_bt, f_t)
    return h, q_te, q_bt, r_t, v_t, omega_b, f_b


def _transpose_times(c, v):
    """C^T v per row (n, 3, 3) x (n, 3), summed in the order j = 0, 1, 2 (as einsum "nji,nj->ni")."""
    return c[:, 0, :] * v[:, 0:1] + c[:, 1, :] * v[:, 1:2] + c[:, 2, :] * v[:, 2:3]


# The Trajectory FMU's outputs in order: (name in the truth dict / increments, width); the
# columns of truth_rows and of trajectory_kernels.truth_block
ROW_LAYOUT = (("lat_rad", 1), ("lon_rad", 1), ("alt_m", 1), ("r_e", 3), ("v_e", 3), ("q_be", 4),
              ("psi_rad", 1), ("theta_rad", 1), ("gamma_rad", 1), ("omega_ib_b", 3), ("f_b", 3),
              ("dtheta", 3), ("dv", 3))


def _row_columns():
    """{name: column slice} of ROW_LAYOUT."""
    cols, j = {}, 0
    for name, w in ROW_LAYOUT:
        cols[name] = slice(j, j + w)
        j += w
    return cols


ROW_COLUMNS = _row_columns()
ROW_WIDTH = ROW_COLUMNS["dv"].stop              # 28
ROW_POINT = ROW_COLUMNS["dtheta"].start         # 22: the columns at the step's end come first


def truth(track, t):
    """Reference state at times ``t`` [s] (array): dict of arrays (names as the Trajectory FMU outputs).

    Compiled per point where numba runs (omega_ib_b, f_b, alt_m bit-identical to
    :func:`truth_vectorised`, the pose to rounding; tested), else vectorised.
    """
    if not jit.ENABLED:
        return truth_vectorised(track, t)
    t = np.ascontiguousarray(np.atleast_1d(np.asarray(t, dtype=float)))
    rows = np.empty((t.size, ROW_POINT))
    TK.truth_points(t, *track.kernel_data, rows)
    out = {"t": t}
    for name, w in ROW_LAYOUT[:-2]:
        c = rows[:, ROW_COLUMNS[name]]
        out[name] = c[:, 0].copy() if w == 1 else c.copy()   # contiguous, as the vectorised arrays
    return out


def truth_vectorised(track, t):
    """:func:`truth` computed with numpy over all times at once (the reference; no-numba path)."""
    p = track.p
    t = np.atleast_1d(np.asarray(t, dtype=float))
    h, q_te, q_bt, r_t, v_t, omega_b, f_b = _kinematics(track, t)
    c_te = quat_to_dcm(q_te)
    q_be = quat_mul(q_te, q_bt)
    r_e = np.einsum("nij,nj->ni", c_te, r_t)
    v_e = np.einsum("nij,nj->ni", c_te, v_t)
    if track.earth_model == earth.SPHERE:
        lat, lon, _ = earth.geo_from_ecef(r_e, p.earth_radius_m)
    else:   # geodetic: the latitude and longitude of the ellipsoid normal, the track's up axis
        up = c_te[:, :, 1]
        lat, lon = np.arctan2(up[:, 2], np.hypot(up[:, 0], up[:, 1])), np.arctan2(up[:, 1], up[:, 0])
    q_bn = quat_mul(quat_conj(earth.q_n_e(lat, lon)), q_be)
    e_psi, e_th, e_ga = quat_to_euler_krylov(q_bn)
    return {"t": t, "lat_rad": lat, "lon_rad": lon, "alt_m": h, "r_e": r_e, "v_e": v_e, "q_be": q_be,
            "psi_rad": e_psi, "theta_rad": e_th, "gamma_rad": e_ga, "omega_ib_b": omega_b, "f_b": f_b}


def truth_rows(track, t_start, t_end, out=None):
    """The Trajectory FMU's output rows of the steps [t_start_i, t_end_i] [s]: (n, ROW_WIDTH) in the
    order of ROW_LAYOUT, the state at t_end_i and the increments over the step (:func:`increments`,
    bit for bit). ``out``, if given, is that array, filled in place and returned.
    """
    ta = np.ascontiguousarray(np.atleast_1d(np.asarray(t_start, dtype=float)))
    tb = np.ascontiguousarray(np.atleast_1d(np.asarray(t_end, dtype=float)))
    if out is None:
        out = np.empty((ta.size, ROW_WIDTH))
    if jit.ENABLED:
        TK.truth_block(ta, tb, GL_NODES, GL_WEIGHTS, np.array(track.breakpoints, dtype=float), *track.kernel_data, out)
        return out
    tr = truth_vectorised(track, tb)
    tr["dtheta"], tr["dv"] = increments(track, ta, tb)
    for name, _ in ROW_LAYOUT:
        out[:, ROW_COLUMNS[name]] = tr[name].reshape(ta.size, -1)
    return out


#: 8-point Gauss-Legendre nodes on [-1, 1] and their weights: the increments' quadrature
GL_NODES, GL_WEIGHTS = leggauss(8)


def gl_integrate(track, ta, tb):
    """Integrals of omega_ib_b and f_b over [ta, tb] (arrays) by 8-point Gauss-Legendre: the
    compiled per-point kernel where numba runs (bit-identical, tested), else vectorised."""
    if jit.ENABLED:
        n = len(ta)
        dth, dv = np.empty((n, 3)), np.empty((n, 3))
        TK.gl_increments(np.ascontiguousarray(ta, dtype=float), np.ascontiguousarray(tb, dtype=float), GL_NODES,
                         GL_WEIGHTS, *track.kernel_data, dth, dv)
        return dth, dv
    return gl_integrate_vectorised(track, ta, tb)


def gl_integrate_vectorised(track, ta, tb):
    """:func:`gl_integrate` computed with numpy over all intervals at once (the reference; no-numba path)."""
    half = 0.5 * (tb - ta)
    nodes = (0.5 * (ta + tb))[:, None] + half[:, None] * GL_NODES[None, :]
    *_, omega_b, f_b = _kinematics(track, nodes.ravel())
    n = len(ta)
    w = (half[:, None] * GL_WEIGHTS[None, :])[..., None]
    dth = (omega_b.reshape(n, len(GL_NODES), 3) * w).sum(axis=1)
    dv = (f_b.reshape(n, len(GL_NODES), 3) * w).sum(axis=1)
    return dth, dv


def increments(track, t_start, t_end):
    """Exact integrals of omega_ib_b [rad] and f_b [m/s] over each [t_start_i, t_end_i].

    Intervals that contain a breakpoint of the profiles are split there, so every quadrature
    sees an analytic integrand and the 8-point rule is exact to rounding (tested).
    """
    ta = np.atleast_1d(np.asarray(t_start, dtype=float))
    tb = np.atleast_1d(np.asarray(t_end, dtype=float))
    dth, dv = gl_integrate(track, ta, tb)
    for bp in track.breakpoints:
        inside = np.nonzero((ta < bp) & (bp < tb))[0]
        for i in inside:
            cuts = [ta[i]] + [b for b in track.breakpoints if ta[i] < b < tb[i]] + [tb[i]]
            a, b = np.array(cuts[:-1]), np.array(cuts[1:])
            d1, d2 = gl_integrate(track, a, b)
            dth[i], dv[i] = d1.sum(axis=0), d2.sum(axis=0)
    return dth, dv
