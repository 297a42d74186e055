"""Strapdown INS mechanization of the paper: Euler-Krylov and quaternion forms with switching.

Frames and signs: docs/conventions.md. Summary of the two forms (both Schuler-tuned, velocity
relative to the Earth in the axes of the computing trihedron c; written here for the sphere; on
WGS84 (``earth_model``) the transport rate divides by the radii of curvature instead of R and the
gravity is the normal gravity, ins_kernels._common_wgs84, docs/conventions.md "Earth models"):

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

The per-step numerics (right-hand sides, input polynomials, Dormand-Prince, outputs) are the
kernels of sins_core.ins_kernels, compiled with numba where available; this class keeps the modes,
switches and events. The FMU adapter only moves numbers.
"""
import math
from dataclasses import dataclass, fields

import numpy as np

from . import dopri, earth
from . import ins_kernels as K
from .rotations import euler_krylov_to_quat, quat_axis, quat_conj, quat_mul, quat_to_dcm, quat_to_euler_krylov
from .workspace import WorkspaceViews

EULER, QUATERNION = 1, 2
ALIGNMENT, NAVIGATION = 1, 2
_NO_SPLIT = -math.inf  # ins_kernels.step: no alignment end inside the step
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
    earth_model: str = "sphere"
    earth_model_id: int = 0


def params_from_values(value) -> InsParams:
    """InsParams from parameter values, ``value(name)`` for every field and ``algorithm_code``
    (the Integer twin of ``algorithm`` for hosts that cannot set Strings: 0 keeps the String, k
    selects ``ALGORITHMS[k - 1]``): the one mapping of the Ins FMU and the direct runner."""
    code = int(value("algorithm_code"))
    values = {f.name: value(f.name) for f in fields(InsParams) if f.name != "algorithm"}
    return InsParams(algorithm=ALGORITHMS[code - 1] if code else value("algorithm"), **values)


def validate(p):
    earth.earth_model_index(p.earth_model, p.earth_model_id)   # ValueError names the parameter
    for f in fields(p):
        v = getattr(p, f.name)
        if f.name == "algorithm":
            if v not in ALGORITHMS:
                raise ValueError(f"parameter algorithm = {v!r} must be one of {', '.join(ALGORITHMS)}")
        elif f.name in ("earth_model", "earth_model_id"):
            continue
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


class InsCore(WorkspaceViews):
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
        # input history for the polynomials (layout: ins_kernels.H_*) and the kernels' work arrays,
        # all views of one workspace (ins_kernels.W_*)
        self._ws = np.zeros(K.N_WS)
        self._bind_views()
        self.prm[K.P_R], self.prm[K.P_U], self.prm[K.P_MU] = p.earth_radius_m, p.earth_rate_radps, self.mu
        self.prm[K.P_KH1], self.prm[K.P_KH2], self.prm[K.P_VEGAIN] = self.k_h1, self.k_h2, p.polar_veast_gain
        self.earth_model = earth.earth_model_index(p.earth_model, p.earth_model_id)
        self.prm[K.P_EM] = self.earth_model
        self._x = np.zeros(K.N_IN)
        self._step_consts = (p.rtol, p.max_step_s, dopri.MIN_STEP_S)
        self._out_valid = False     # _out holds the outputs of the current state (the step kernel's)
        # start in Euler form unless quaternion-only; attitude given w.r.t. the geographic frame
        self.form = QUATERNION if p.algorithm == "quaternion" else EULER
        # kappa = 0 at the start: the trihedron's axes 1, 2, 3 are north, up, east
        self.y = np.array([p.psi0_rad, p.theta0_rad, p.gamma0_rad, p.lat0_rad, p.lon0_rad, 0.0,
                           p.v_north0_mps, p.v_east0_mps, p.alt0_m, p.v_up0_mps])
        if self.form == QUATERNION:
            self.y = self.euler_to_quat_state(self.y, self.t)
            self.vertical_form = self._vertical_form_for(K.lat_pitch(self.form, self.y)[0])
        self._set_atol()
        self._sync_prm()
        # |lat|, |pitch| below which the Euler form has nothing to check (_switch): the switch to
        # quaternions (algorithm "switching") or the singularity limits (algorithm "euler")
        if p.algorithm == "euler":
            self._quiet_lat, self._quiet_pitch = p.euler_lat_limit_rad, p.euler_pitch_limit_rad
        elif p.algorithm == "switching":
            self._quiet_lat, self._quiet_pitch = p.lat_to_quat_rad, p.pitch_to_quat_rad
        else:
            self._quiet_lat = self._quiet_pitch = -1.0

    # ins_kernels.views order (WorkspaceViews: copies re-make these views of _ws)
    _VIEWS = ("hist", "prm", "_atol", "_coef", "_ch", "_k", "_ytmp", "_u", "_fail", "_out", "_ylo")
    _WS = "_ws"
    _views_of = staticmethod(K.views)

    @property
    def atol_vec(self):
        """Absolute tolerances of the current form's state (a view of the workspace)."""
        return self._atol[:self.y.size]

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
        n_ang = 6 if self.form == EULER else 8
        self._atol[:] = 0.0
        self._atol[:n_ang + 4] = [a] * n_ang + [av, av, av, av]

    # ------------------------------------------------------------------ flags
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

    def _update_flags(self, lat=None, pitch=None):
        """Algorithm / vertical-correction switches at a communication point (never inside a step);
        ``lat``/``pitch`` of the current state if the caller has them."""
        p = self.p
        if lat is None:
            lat, pitch = K.lat_pitch(self.form, self.y)
        before = (self.form, self.vertical_form)
        try:
            self._switch(p, lat, pitch)
        finally:
            if (self.form, self.vertical_form) != before:
                self._out_valid = False
                self._sync_prm()

    def _switch(self, p, lat, pitch):
        if self.form == EULER:
            if abs(pitch) > p.euler_pitch_limit_rad or abs(lat) > p.euler_lat_limit_rad:
                if p.algorithm == "euler":
                    self.status = 1
                    what = "pitch" if abs(pitch) > p.euler_pitch_limit_rad else "latitude"
                    angle = max(abs(pitch), abs(lat)) if what == "latitude" else abs(pitch)
                    limit = p.euler_pitch_limit_rad if what == "pitch" else p.euler_lat_limit_rad
                    raise InsSingularityError(
                        f"Euler-Krylov algorithm reached its singularity at t = {self.t:.2f} s: "
                        f"|{what}| = {math.degrees(angle):.3f} deg (limit {math.degrees(limit):.1f} deg); "
                        "use algorithm = 'switching' or 'quaternion'")
            if p.algorithm == "switching" and (abs(lat) > p.lat_to_quat_rad or abs(pitch) > p.pitch_to_quat_rad):
                # the Euler-Krylov state is y + its carried rounding error (ins_kernels.integrate)
                self.y = self.euler_to_quat_state(self.y + self._ylo[:self.y.size], self.t)
                self._ylo[:] = 0.0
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
                self._ylo[:] = 0.0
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
        hs = self.hist
        hs[:] = 0.0
        hs[K.H_W0:K.H_W0 + 3], hs[K.H_F0:K.H_F0 + 3], hs[K.H_HA0] = omega, f, h_aid

    def step(self, t0, h_step, omega1, f1, dtheta, dv, h_aid1):
        """Integrate over [t0, t0 + h_step] given the samples at t0 + h_step and the increments.

        The master's time t0 (= k h, never a running sum) is taken as given.
        """
        x = self._x
        x[0:3], x[3:6], x[6:9], x[9:12], x[12] = omega1, f1, dtheta, dv, h_aid1
        self.step_packed(t0, h_step, x)

    def step_packed(self, t0, h_step, x):
        """:meth:`step` with the inputs as one float64 array ``x`` (ins_kernels.N_IN):
        omega_ib_b (3), f_b (3) at t0 + h_step, dtheta (3), dv (3) over the step, altitude aid."""
        t0, h_step = float(t0), float(h_step)
        split = self._alignment_split(t0, h_step) if self.mode == ALIGNMENT else _NO_SPLIT
        h_next, n, finite, lat, pitch = K.step(self.form, self.y, x, self._ws, t0, h_step, split,
                                               *self._step_consts, self.h_try)
        if n < 0:
            self._step_size_failed()
        self.h_try = h_next
        if split > t0:
            self.t = split
            self._enter_navigation()
        self.t = t0 + h_step
        self.substeps = n
        self._out_valid = True                 # the kernel wrote the outputs at self.t
        if self.mode == ALIGNMENT and self.t >= self.p.align_end_s - 1e-9:
            self._enter_navigation()
        # the usual step: Euler-Krylov form well inside its switching thresholds, nothing to switch
        if not (self.form == EULER and abs(lat) < self._quiet_lat and abs(pitch) < self._quiet_pitch):
            self._update_flags(lat, pitch)
        if not finite:
            raise FloatingPointError(f"INS state or outputs became non-finite at t = {self.t:.6f} s")

    def _alignment_split(self, t0, h_step):
        """In the alignment mode, before a step: set the phase, and return align_end_s if the
        alignment ends inside the step (the kernel switches to navigation there), else _NO_SPLIT."""
        p = self.p
        self._set_alignment_phase(t0)
        return p.align_end_s if t0 < p.align_end_s < t0 + h_step - 1e-12 else _NO_SPLIT

    def _step_size_failed(self):
        self._out_valid = False
        _, t, h_try, e = self._fail
        raise dopri.StepSizeError(f"step size {h_try:.3g} s below the minimum {dopri.MIN_STEP_S:g} s "
                                  f"at t = {t:.6f} s (error ratio {e:.3g})")

    def _sync_prm(self):
        """The mode-dependent entries of the kernels' parameter vector."""
        prm = self.prm
        prm[K.P_ALIGN] = 1.0 if self.mode == ALIGNMENT else 0.0
        prm[K.P_VFORM] = self.vertical_form
        prm[K.P_KLEVEL], prm[K.P_KVEL], prm[K.P_KAZ] = self.k_level, self.k_vel, self.k_az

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
        self._sync_prm()

    def _enter_navigation(self):
        if self.mode != NAVIGATION:
            self.mode = NAVIGATION
            self._sync_prm()
            self._event("navigation mode (alignment ended)")

    # ------------------------------------------------------------------ outputs
    def outputs_array(self):
        """Navigation solution at self.t as a float64 array (ins_kernels.N_OUT: lat, lon, alt,
        r_e (3), v_e (3), v_north, v_up, v_east, q_be (4), psi, theta, gamma, psi_free); the
        array is reused by the next call."""
        if not self._out_valid:
            K.outputs(self.form, self.y, self.t, self.prm, self._out)
            self._out_valid = True
        return self._out

    def outputs(self):
        """Navigation solution at self.t as a dict (names as the Ins FMU outputs)."""
        o = self.outputs_array().tolist()
        return {"lat_rad": o[0], "lon_rad": o[1], "alt_m": o[2], "r_e": np.array(o[3:6]), "v_e": np.array(o[6:9]),
                "v_north_mps": o[9], "v_up_mps": o[10], "v_east_mps": o[11],
                "q_be": np.array(o[12:16]), "psi_rad": o[16], "theta_rad": o[17], "gamma_rad": o[18],
                "psi_free_rad": o[19], "algorithm_active": self.form, "mode": self.mode,
                "vertical_form": self.vertical_form, "status": self.status, "substeps": self.substeps}
