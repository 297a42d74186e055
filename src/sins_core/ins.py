"""Strapdown INS mechanization of the paper: Euler-Krylov and quaternion forms with switching.

Frames and signs: docs/conventions.md. Summary of the two forms (both Schuler-tuned, spherical
Earth, velocity relative to the Earth in the axes of the computing trihedron c):

Euler-Krylov form, state ``[psi_c, theta, gamma, phi, lam, kappa, v1, v3, h, v_up]``
  c is the horizontal trihedron *free in azimuth* (absolute vertical rate zero in navigation);
  (psi_c, theta, gamma) is the body attitude w.r.t. c, kappa the azimuth of c w.r.t. north
  (C_c^n = R2(kappa)), so the true heading is psi = psi_c + kappa. With w = omega_ib (c axes) +
  omega^k (the correction rates, omega^k = -omega_ic):
      gamma' = (w1 cos psi_c - w3 sin psi_c) / cos theta           (paper eq. 1)
      theta' = w1 sin psi_c + w3 cos psi_c,   psi_c' = w2 - gamma' sin theta
      lam'   = -omega^k_zeta1 / cos phi - U                         (paper eq. 2)
      phi'   = omega^k_zeta3,   kappa' = omega^k_zeta2 = omega^k_zeta1 tan phi   (eq. 4, first form)
  singular at theta = +-90 deg and at the poles.

Quaternion form, state ``[v0..v3, e0..e3, v1, v3, h, v_up]``
  v = q_bc (orientation quaternion), e = q_cX (navigation quaternion, c w.r.t. the inertial X);
  c is the geographic trihedron whose vertical correction rate follows eq. (4): first form for
  |phi| <= 89 deg (c stays north-pointing), polar form above (c then keeps its azimuth relative to
  the Earth, so nothing is singular at the pole); on leaving the polar cap c is turned back to
  north by an exact rotation. Latitude from e is eq. (3): sin phi = 2(e1 e2 - e0 e3).

Modes: alignment (t < align_end_s, object stationary at the known position): position is held,
the levelling ("radial") correction and gyrocompassing act on the attitude, the velocity error is
damped and the rotational (Coriolis) accelerations are compensated; navigation: Schuler-period
integral correction only (omega^k from the integrated velocity). The vertical channel is held by
the altitude aid through a second-order loop.

Everything here is plain Python over floats and NumPy arrays; the FMU adapter only moves numbers.
"""
import math
from dataclasses import dataclass, fields

import numpy as np

from . import dopri, earth, reconstruct
from .rotations import (dcm_s, euler_krylov_s, euler_krylov_to_q_s, euler_krylov_to_quat, qaxis_s, qconj_s,
                        qmul_s, quat_axis, quat_conj, quat_mul, quat_to_dcm, quat_to_euler_krylov)

EULER, QUATERNION = 1, 2
ALIGNMENT, NAVIGATION = 1, 2
ALGORITHMS = ("switching", "euler", "quaternion")


class InsSingularityError(RuntimeError):
    """The Euler-Krylov-only algorithm reached its singularity (pitch +-90 deg or a pole)."""


@dataclass(frozen=True)
class InsParams:
    algorithm: str = "switching"
    earth_radius_m: float = earth.EARTH_RADIUS_M
    earth_rate_radps: float = earth.EARTH_RATE_RADPS
    g0_mps2: float = earth.G0_MPS2
    lat0_rad: float = math.radians(68.0)
    lon0_rad: float = math.radians(30.0)
    alt0_m: float = 100.0
    psi0_rad: float = 0.0
    theta0_rad: float = 0.0
    gamma0_rad: float = 0.0
    v_north0_mps: float = 0.0
    v_east0_mps: float = 0.0
    v_up0_mps: float = 0.0
    align_end_s: float = 500.0
    align_level_s: float = 100.0
    level_time_constant_s: float = 10.0
    align_time_constant_s: float = 30.0
    lat_to_quat_rad: float = math.radians(87.0)
    lat_vertical_switch_rad: float = math.radians(89.0)
    pitch_to_quat_rad: float = math.radians(30.0)
    switch_hysteresis_rad: float = math.radians(0.5)
    euler_pitch_limit_rad: float = math.radians(88.0)
    euler_lat_limit_rad: float = math.radians(89.9)
    polar_veast_gain: float = 0.0
    alt_loop_time_constant_s: float = 20.0
    rtol: float = 1e-12
    atol: float = 1e-14
    atol_vel_mps: float = 1e-10
    max_step_s: float = 0.01


def validate(p):
    for f in fields(p):
        v = getattr(p, f.name)
        if f.name == "algorithm":
            if v not in ALGORITHMS:
                raise ValueError(f"parameter algorithm = {v!r} must be one of {', '.join(ALGORITHMS)}")
        elif not math.isfinite(v):
            raise ValueError(f"parameter {f.name} = {v!r} must be finite")
    for name in ("earth_radius_m", "g0_mps2", "align_time_constant_s", "level_time_constant_s",
                 "alt_loop_time_constant_s",
                 "rtol", "atol", "atol_vel_mps", "max_step_s", "switch_hysteresis_rad"):
        if not getattr(p, name) > 0.0:
            raise ValueError(f"parameter {name} = {getattr(p, name)!r} must be > 0")
    if abs(p.lat0_rad) > math.pi / 2:
        raise ValueError(f"parameter lat0_rad = {p.lat0_rad!r} must lie in [-pi/2, pi/2]")
    if not 0.0 < p.lat_to_quat_rad < p.lat_vertical_switch_rad < math.pi / 2:
        raise ValueError("switch latitudes must satisfy 0 < lat_to_quat_rad < lat_vertical_switch_rad < pi/2, "
                         f"got {p.lat_to_quat_rad!r}, {p.lat_vertical_switch_rad!r}")
    if not 0.0 < p.pitch_to_quat_rad < p.euler_pitch_limit_rad < math.pi / 2:
        raise ValueError("pitch limits must satisfy 0 < pitch_to_quat_rad < euler_pitch_limit_rad < pi/2, "
                         f"got {p.pitch_to_quat_rad!r}, {p.euler_pitch_limit_rad!r}")


def _rot2(kappa, a1, a3):
    """Horizontal components rotated by R2(kappa): (x1, x3) -> R2(kappa) (x1, x3)."""
    c, s = math.cos(kappa), math.sin(kappa)
    return c * a1 + s * a3, -s * a1 + c * a3


class InsCore:
    """One INS instance: state, mode flags and the integrator's step proposal; no globals."""

    def __init__(self, p, t0=0.0):
        validate(p)
        self.p = p
        self.t = float(t0)
        self.mu = p.g0_mps2 * p.earth_radius_m ** 2
        g = p.g0_mps2
        self.k_vel = self.k_level = self.k_az = 0.0
        self.align_phase = 0
        tau = p.alt_loop_time_constant_s
        self.k_h1 = 2.0 / tau
        self.k_h2 = 1.0 / (tau * tau) + 2.0 * g / p.earth_radius_m
        self.mode = ALIGNMENT if p.align_end_s > t0 else NAVIGATION
        self.status = 0
        self.vertical_form = 0
        self.h_try = p.max_step_s
        self.substeps = 0
        self.events = []            # (t, text) since the last call of pop_events
        self.prev = None            # inputs at t_{k-1}: (omega, f, h_aid, dtheta, dv, H)
        self.cur = None             # inputs at t_k: (omega, f, h_aid)
        # start in Euler form unless quaternion-only; attitude given w.r.t. the geographic frame
        self.form = QUATERNION if p.algorithm == "quaternion" else EULER
        # kappa = 0 at the start: the trihedron's axes 1, 2, 3 are north, up, east
        self.y = np.array([p.psi0_rad, p.theta0_rad, p.gamma0_rad, p.lat0_rad, p.lon0_rad, 0.0,
                           p.v_north0_mps, p.v_east0_mps, p.alt0_m, p.v_up0_mps])
        if self.form == QUATERNION:
            self.y = self.euler_to_quat_state(self.y, self.t)
            self.vertical_form = self._vertical_form_for(self._lat())
        self._set_atol()

    # ------------------------------------------------------------------ state conversions
    def euler_to_quat_state(self, y, t):
        psi_c, th, ga, phi, lam, kap, v1, v3, h, vu = y
        q_bn = quat_mul(quat_axis(2, kap), euler_krylov_to_quat(psi_c, th, ga))
        eps = quat_mul(quat_conj(earth.q_x_e(t, self.p.earth_rate_radps)), earth.q_n_e(phi, lam))
        vn, ve = _rot2(kap, v1, v3)
        return np.concatenate((q_bn, eps, [vn, ve, h, vu]))

    def quat_to_euler_state(self, y, t):
        """Exact inverse of :meth:`euler_to_quat_state` for a north-pointing trihedron (kappa = 0)."""
        psi, th, ga = quat_to_euler_krylov(y[0:4])
        phi, lam = self._lat_lon_from_eps(y[4:8], t)
        return np.array([psi, th, ga, phi, lam, 0.0, y[8], y[9], y[10], y[11]])

    def _lat_lon_from_eps(self, eps, t):
        c = quat_to_dcm(eps)
        up = c[:, 1]                        # up axis in X (X1 polar)
        phi = math.atan2(up[0], math.hypot(up[1], up[2]))
        lam = math.atan2(up[2], up[1]) - self.p.earth_rate_radps * t
        return phi, float(earth.wrap_pi(lam))

    def _azimuth_of_c(self, eps):
        """kappa of the quaternion form's trihedron w.r.t. north (C_c^n = R2(kappa)); needs |phi| < 90."""
        c = quat_to_dcm(eps)
        up, c1 = c[:, 1], c[:, 0]
        north = np.array([1.0, 0.0, 0.0]) - up[0] * up
        north /= np.linalg.norm(north)
        east = np.cross(north, up)
        return math.atan2(-(c1 @ east), c1 @ north)

    def _set_atol(self):
        a, av = self.p.atol, self.p.atol_vel_mps
        if self.form == EULER:
            self.atol_vec = np.array([a] * 6 + [av, av, av, av])
        else:
            self.atol_vec = np.array([a] * 8 + [av, av, av, av])

    # ------------------------------------------------------------------ flags
    def _lat(self):
        if self.form == EULER:
            return float(self.y[3])
        c = dcm_s(self.y[4:8].tolist())
        return math.atan2(c[1], math.hypot(c[4], c[7]))

    def _pitch(self):
        if self.form == EULER:
            return float(self.y[1])
        v = self.y[0:4]
        return math.asin(max(-1.0, min(1.0, 2.0 * (v[1] * v[2] + v[0] * v[3]))))

    def _vertical_form_for(self, lat):
        p = self.p
        if self.vertical_form == 2:
            return 1 if abs(lat) < p.lat_vertical_switch_rad - p.switch_hysteresis_rad else 2
        return 2 if abs(lat) > p.lat_vertical_switch_rad else 1

    def _event(self, what):
        self.events.append((self.t, what))

    def pop_events(self):
        ev, self.events = self.events, []
        return ev

    def _update_flags(self):
        """Algorithm / vertical-correction switches at a communication point (never inside a step)."""
        p = self.p
        lat, pitch = self._lat(), self._pitch()
        if self.form == EULER:
            if abs(pitch) > p.euler_pitch_limit_rad or abs(lat) > p.euler_lat_limit_rad:
                if p.algorithm == "euler":
                    self.status = 1
                    what = "pitch" if abs(pitch) > p.euler_pitch_limit_rad else "latitude"
                    raise InsSingularityError(
                        f"Euler-Krylov algorithm reached its singularity at t = {self.t:.2f} s: "
                        f"|{what}| = {math.degrees(max(abs(pitch), abs(lat)) if what == 'latitude' else abs(pitch)):.3f} deg "
                        f"(limit {math.degrees(p.euler_pitch_limit_rad if what == 'pitch' else p.euler_lat_limit_rad):.1f} deg); "
                        "use algorithm = 'switching' or 'quaternion'")
            if p.algorithm == "switching" and (abs(lat) > p.lat_to_quat_rad or abs(pitch) > p.pitch_to_quat_rad):
                self.y = self.euler_to_quat_state(self.y, self.t)
                self.form = QUATERNION
                self.vertical_form = 0
                self._set_atol()
                why = "latitude" if abs(lat) > p.lat_to_quat_rad else "pitch"
                self._event(f"switch to quaternion algorithm (|{why}| > "
                            f"{math.degrees(p.lat_to_quat_rad if why == 'latitude' else p.pitch_to_quat_rad):g} deg)")
        if self.form == QUATERNION:
            vf = self._vertical_form_for(lat)
            if vf != self.vertical_form:
                if self.vertical_form == 2 and vf == 1:
                    self._realign_north()
                if self.vertical_form != 0 or vf == 2:
                    self._event("vertical correction: polar form (eq. 4, |lat| > "
                                f"{math.degrees(p.lat_vertical_switch_rad):g} deg)" if vf == 2 else
                                "vertical correction: first form (eq. 4)")
                self.vertical_form = vf
            if (p.algorithm == "switching" and self.vertical_form == 1
                    and abs(lat) < p.lat_to_quat_rad - p.switch_hysteresis_rad
                    and abs(pitch) < p.pitch_to_quat_rad - p.switch_hysteresis_rad):
                self.y = self.quat_to_euler_state(self.y, self.t)
                self.form = EULER
                self.vertical_form = 0
                self._set_atol()
                self._event("switch to Euler-Krylov algorithm")

    def _realign_north(self):
        """Turn the quaternion form's trihedron back to north (exact rotation about the vertical)."""
        y = self.y
        kap = self._azimuth_of_c(y[4:8])
        y[4:8] = quat_mul(y[4:8], quat_axis(2, -kap))
        y[0:4] = quat_mul(quat_axis(2, kap), y[0:4])
        y[8], y[9] = _rot2(kap, y[8], y[9])

    # ------------------------------------------------------------------ stepping
    def set_inputs0(self, omega, f, h_aid):
        """Samples at the initial time (before the first step)."""
        self.cur = (np.asarray(omega, float).copy(), np.asarray(f, float).copy(), float(h_aid))
        self.prev = None

    def step(self, t0, h_step, omega1, f1, dtheta, dv, h_aid1):
        """Integrate over [t0, t0 + h_step] given the samples at t0 + h_step and the increments.

        The master's time t0 (= k h, never a running sum) is taken as given.
        """
        p = self.p
        t0 = float(t0)
        omega1 = np.asarray(omega1, float)
        f1 = np.asarray(f1, float)
        w0, f0, ha0 = self.cur
        missing_start = self.prev is None and not (np.any(w0) or np.any(f0))
        if self.prev is not None and abs(self.prev[5] - h_step) <= 1e-12 * h_step:
            wm, fm, ham, dthm, dvm, _ = self.prev
            cw = reconstruct.rate_poly_quintic(dthm, dtheta, wm, w0, omega1, h_step)
            cf = reconstruct.rate_poly_quintic(dvm, dv, fm, f0, f1, h_step)
            ch = reconstruct.value_poly([ham], [ha0], [h_aid1], True)
        elif missing_start:
            # no samples were given at the start (a master that does not propagate connections
            # during initialization): constant rates from the increments for this first step
            z = np.zeros((4, 3))
            cw = np.concatenate((np.asarray(dtheta, float)[None] / h_step, z))
            cf = np.concatenate((np.asarray(dv, float)[None] / h_step, z))
            ch = reconstruct.value_poly(None, [h_aid1], [h_aid1], False)
        else:
            cw = reconstruct.rate_poly_cubic(dtheta, w0, omega1, h_step)
            cf = reconstruct.rate_poly_cubic(dv, f0, f1, h_step)
            ch = reconstruct.value_poly(None, [ha0], [h_aid1], False)
        coef = np.concatenate((cw, cf), axis=1)          # (5, 6)
        ch = ch[:, 0]
        inv_h = 1.0 / h_step
        if self.mode == ALIGNMENT:
            self._set_alignment_phase(t0)
        rhs_core = self._rhs_euler if self.form == EULER else self._rhs_quat

        def rhs(t, y):
            s = (t - t0) * inv_h
            u = coef[4] * s + coef[3]
            u = ((u * s + coef[2]) * s + coef[1]) * s + coef[0]
            return rhs_core(y.tolist(), u.tolist(), ch[0] + s * (ch[1] + s * ch[2]))

        t1 = t0 + h_step
        if self.mode == ALIGNMENT and t0 < p.align_end_s < t1 - 1e-12:
            y, self.h_try, n1 = dopri.integrate(rhs, t0, self.y, p.align_end_s, self.h_try, p.rtol,
                                                self.atol_vec, p.max_step_s)
            self.y, self.t = y, p.align_end_s
            self._enter_navigation()
            rhs_core = self._rhs_euler if self.form == EULER else self._rhs_quat
            y, self.h_try, n2 = dopri.integrate(rhs, p.align_end_s, self.y, t1, self.h_try, p.rtol,
                                                self.atol_vec, p.max_step_s)
            n = n1 + n2
        else:
            y, self.h_try, n = dopri.integrate(rhs, t0, self.y, t1, self.h_try, p.rtol, self.atol_vec,
                                               p.max_step_s)
        self.y = y
        self.t = t1
        self.substeps = n
        if self.form == QUATERNION:
            # keep both quaternions unit: the ODE preserves the norm, the integrator only to tolerance
            self.y[0:4] /= math.sqrt(float(self.y[0:4] @ self.y[0:4]))
            self.y[4:8] /= math.sqrt(float(self.y[4:8] @ self.y[4:8]))
        # samples that were never given must not shape the next step's polynomials either
        self.prev = None if missing_start else (w0, f0, ha0, np.asarray(dtheta, float).copy(),
                                                 np.asarray(dv, float).copy(), h_step)
        self.cur = (omega1.copy(), f1.copy(), float(h_aid1))
        if self.mode == ALIGNMENT and self.t >= p.align_end_s - 1e-9:
            self._enter_navigation()
        self._update_flags()
        if not np.all(np.isfinite(self.y)):
            raise FloatingPointError(f"INS state became non-finite at t = {self.t:.6f} s")

    def _set_alignment_phase(self, t):
        """Levelling first, then gyrocompassing (docs/conventions.md, "Alignment").

        Phase 1 (t < align_level_s): second-order levelling, both poles at -1/T_level. Phase 2:
        third-order gyrocompass loop in the north channel (velocity damping, levelling and azimuth
        torque; all three poles at -1/T_align) and second-order levelling in the east channel.
        A tilt is indistinguishable from an azimuth error until the levels have settled, hence
        the sequence.
        """
        p = self.p
        phase = 1 if t < p.align_level_s else 2
        if phase == self.align_phase:
            return
        g, r = p.g0_mps2, p.earth_radius_m
        if phase == 1:
            sig = 1.0 / p.level_time_constant_s
            self.k_vel, self.k_level, self.k_az = 2.0 * sig, sig * sig * r / g - 1.0, 0.0
        else:
            sig = 1.0 / p.align_time_constant_s
            self.k_vel = 3.0 * sig
            self.k_level = 3.0 * sig * sig * r / g - 1.0
            self.k_az = sig ** 3 / (g * p.earth_rate_radps * max(math.cos(p.lat0_rad), 1e-3))
            if self.align_phase == 1:
                self._event("alignment: gyrocompassing")
        self.align_phase = phase

    def _enter_navigation(self):
        if self.mode != NAVIGATION:
            self.mode = NAVIGATION
            self._event("navigation mode (alignment ended)")

    # ------------------------------------------------------------------ right-hand sides
    def _common(self, c, uc1, uc2, uc3, v1, v3, h, vu, u, h_aid, w_ic2, align):
        """Shared part: relative body rate in c axes and velocity / vertical-channel derivatives.

        ``c`` = C_b^c as 9 floats row-major, u = (omega_b x3, f_b x3), w_ic2 the trihedron's
        absolute vertical rate. Returns (w1, w2, w3, dv1, dv3, dh, dvu, wic1, wic3).
        """
        p = self.p
        r = p.earth_radius_m + h
        # absolute rate of c: Earth rate + Schuler transport (+ levelling in alignment)
        k = (1.0 + self.k_level) / r if align else 1.0 / r
        wic1 = uc1 + k * v3
        wic3 = uc3 - k * v1
        wx, wy, wz, fx, fy, fz = u
        w1 = c[0] * wx + c[1] * wy + c[2] * wz - wic1
        w2 = c[3] * wx + c[4] * wy + c[5] * wz - w_ic2
        w3 = c[6] * wx + c[7] * wy + c[8] * wz - wic3
        f1 = c[0] * fx + c[1] * fy + c[2] * fz
        f2 = c[3] * fx + c[4] * fy + c[5] * fz
        f3 = c[6] * fx + c[7] * fy + c[8] * fz
        # Coriolis + transport: (U + omega_ic) x v, with the Schuler part only (not the levelling)
        o1 = uc1 + uc1 + v3 / r
        o3 = uc3 + uc3 - v1 / r
        o2 = uc2 + w_ic2
        cx = o2 * v3 - o3 * vu
        cy = o3 * v1 - o1 * v3
        cz = o1 * vu - o2 * v1
        # centrifugal -U x (U x r) = |U|^2 r - U (U . r) for r = (0, r, 0)
        ud = uc2 * r
        cen1 = -uc1 * ud
        cen2 = (uc1 * uc1 + uc2 * uc2 + uc3 * uc3) * r - uc2 * ud
        cen3 = -uc3 * ud
        g = self.mu / (r * r)
        dv1 = f1 - cx + cen1
        dv3 = f3 - cz + cen3
        dh_err = h_aid - h
        dvu = f2 - cy + cen2 - g + self.k_h2 * dh_err
        dh = vu + self.k_h1 * dh_err
        if align:
            dv1 -= self.k_vel * v1
            dv3 -= self.k_vel * v3
        return w1, w2, w3, dv1, dv3, dh, dvu, wic1, wic3

    def _rhs_euler(self, y, u, h_aid):
        p = self.p
        psi, th, ga, phi, lam, kap, v1, v3, h, vu = y
        sp, cp, st, ct = math.sin(psi), math.cos(psi), math.sin(th), math.cos(th)
        sg, cg = math.sin(ga), math.cos(ga)
        # C_b^c = R2(psi) R3(theta) R1(gamma)
        c = (cp * ct, -cp * st * cg + sp * sg, cp * st * sg + sp * cg,
             st, ct * cg, -ct * sg,
             -sp * ct, sp * st * cg + cp * sg, -sp * st * sg + cp * cg)
        U = p.earth_rate_radps
        sphi, cphi = math.sin(phi), math.cos(phi)
        sk, ck = math.sin(kap), math.cos(kap)
        uc1, uc2, uc3 = U * cphi * ck, U * sphi, U * cphi * sk
        align = self.mode == ALIGNMENT
        r = p.earth_radius_m + h
        if align:
            vn, _ = _rot2(kap, v1, v3)
            w_ic2 = uc2 + self.k_az * vn          # gyrocompassing: azimuth torque from the north channel
        else:
            w_ic2 = 0.0                          # free in azimuth
        w1, w2, w3, dv1, dv3, dh, dvu, wic1, wic3 = self._common(c, uc1, uc2, uc3, v1, v3, h, vu, u, h_aid,
                                                                  w_ic2, align)
        dga = (w1 * cp - w3 * sp) / ct          # eq. (1)
        dth = w1 * sp + w3 * cp
        dpsi = w2 - dga * st
        if align:
            dphi = dlam = dkap = 0.0
        else:
            # correction rates in geographic axes: omega^k_zeta = -R2(kappa) omega_ic (horizontal)
            wk1, wk3 = _rot2(kap, -wic1, -wic3)
            dlam = -wk1 / cphi - U               # eq. (2)
            dphi = wk3
            dkap = wk1 * sphi / cphi             # eq. (4), first form (c free: omega_ic2 = 0)
        return np.array((dpsi, dth, dga, dphi, dlam, dkap, dv1, dv3, dh, dvu))

    def _rhs_quat(self, y, u, h_aid):
        p = self.p
        q0, q1, q2, q3, e0, e1, e2, e3, v1, v3, h, vu = y
        c = (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2),
             2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1),
             2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3)
        U = p.earth_rate_radps
        # Earth rate in c axes = U * (first row of C_c^X): X1 is the polar axis
        uc1 = U * (e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3)
        s = 2.0 * (e1 * e2 - e0 * e3)            # sin(phi), eq. (3)
        uc2 = U * s
        uc3 = U * 2.0 * (e1 * e3 + e0 * e2)
        align = self.mode == ALIGNMENT
        r = p.earth_radius_m + h
        if align:
            w_ic2 = uc2 + self.k_az * v1
            w_nav2 = uc2
        else:
            cphi = math.sqrt(max(1.0 - s * s, 0.0))
            if self.vertical_form == 2:
                # eq. (4), polar form: omega^k_zeta2 = -U s - gain (v_zeta3 / R) s / sqrt(1 - s^2)
                w_ic2 = U * s + (p.polar_veast_gain * v3 / r * s / cphi if p.polar_veast_gain else 0.0)
            else:
                # eq. (4), first form: omega^k_zeta2 = omega^k_zeta1 s / sqrt(1 - s^2)
                w_ic2 = (uc1 + v3 / r) * s / cphi
            w_nav2 = w_ic2
        w1, w2, w3, dv1, dv3, dh, dvu, wic1, wic3 = self._common(c, uc1, uc2, uc3, v1, v3, h, vu, u, h_aid,
                                                                  w_ic2, align)
        wx, wy, wz = u[0], u[1], u[2]
        # v' = 1/2 v (x) omega_ib^b - 1/2 omega_ic^c (x) v
        a1, a2, a3 = c[0] * wx + c[1] * wy + c[2] * wz - w1, c[3] * wx + c[4] * wy + c[5] * wz - w2, \
            c[6] * wx + c[7] * wy + c[8] * wz - w3
        dq0 = 0.5 * (-q1 * wx - q2 * wy - q3 * wz + a1 * q1 + a2 * q2 + a3 * q3)
        dq1 = 0.5 * (q0 * wx + q2 * wz - q3 * wy - a1 * q0 - a2 * q3 + a3 * q2)
        dq2 = 0.5 * (q0 * wy - q1 * wz + q3 * wx - a2 * q0 - a3 * q1 + a1 * q3)
        dq3 = 0.5 * (q0 * wz + q1 * wy - q2 * wx - a3 * q0 - a1 * q2 + a2 * q1)
        # e' = 1/2 e (x) omega_ic^c ; in alignment the trihedron only follows the Earth (position held)
        if align:
            b1, b2, b3 = uc1, w_nav2, uc3
        else:
            b1, b2, b3 = wic1, w_nav2, wic3
        de0 = 0.5 * (-e1 * b1 - e2 * b2 - e3 * b3)
        de1 = 0.5 * (e0 * b1 + e2 * b3 - e3 * b2)
        de2 = 0.5 * (e0 * b2 - e1 * b3 + e3 * b1)
        de3 = 0.5 * (e0 * b3 + e1 * b2 - e2 * b1)
        return np.array((dq0, dq1, dq2, dq3, de0, de1, de2, de3, dv1, dv3, dh, dvu))

    # ------------------------------------------------------------------ outputs
    def outputs(self):
        """Navigation solution at self.t as a dict (names as the Ins FMU outputs); scalar maths."""
        p = self.p
        t = self.t
        U = p.earth_rate_radps
        y = self.y.tolist()
        if self.form == EULER:
            psi_c, th, ga, phi, lam, kap, v1, v3, h, vu = y
            q_bc = euler_krylov_to_q_s(psi_c, th, ga)
            q_ce = qmul_s(_q_ne_s(phi, lam), qaxis_s(2, kap))
            psi_free = psi_c
        else:
            q_bc = tuple(y[0:4])
            q_ce = qmul_s(qmul_s(qaxis_s(3, -U * t), _Q_X0_E), tuple(y[4:8]))
            v1, v3, h, vu = y[8:12]
            psi_free = euler_krylov_s(q_bc)[0]
        c = dcm_s(q_ce)
        r = p.earth_radius_m + h
        r_e = (r * c[1], r * c[4], r * c[7])
        v_e = (c[0] * v1 + c[1] * vu + c[2] * v3, c[3] * v1 + c[4] * vu + c[5] * v3,
               c[6] * v1 + c[7] * vu + c[8] * v3)
        lat = math.atan2(r_e[2], math.hypot(r_e[0], r_e[1]))
        lon = math.atan2(r_e[1], r_e[0])
        q_be = qmul_s(q_ce, q_bc)
        q_ne = _q_ne_s(lat, lon)
        psi, th, ga = euler_krylov_s(qmul_s(qconj_s(q_ne), q_be))
        n = dcm_s(q_ne)
        v_n = (n[0] * v_e[0] + n[3] * v_e[1] + n[6] * v_e[2], n[1] * v_e[0] + n[4] * v_e[1] + n[7] * v_e[2],
               n[2] * v_e[0] + n[5] * v_e[1] + n[8] * v_e[2])
        return {"lat_rad": lat, "lon_rad": lon, "alt_m": h, "r_e": np.array(r_e), "v_e": np.array(v_e),
                "v_north_mps": v_n[0], "v_up_mps": v_n[1], "v_east_mps": v_n[2],
                "q_be": np.array(q_be), "psi_rad": psi, "theta_rad": th, "gamma_rad": ga,
                "psi_free_rad": psi_free, "algorithm_active": self.form, "mode": self.mode,
                "vertical_form": self.vertical_form, "status": self.status, "substeps": self.substeps}


_Q_X0_E = tuple(earth.Q_X0_E.tolist())


def _q_ne_s(lat, lon):
    """Scalar :func:`sins_core.earth.q_n_e`."""
    return qmul_s(qmul_s(qaxis_s(3, lon), qaxis_s(2, -lat)), _Q_X0_E)
