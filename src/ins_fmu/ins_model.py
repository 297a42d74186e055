"""INS FMU: the paper's switching strapdown mechanization (sins_core.ins) as a thin adapter.

Inputs are the IMU's samples at t + h and increments over [t, t + h] (docs/architecture.md) and
the altitude aid. The samples at the start time are taken from the inputs set before
exitInitializationMode (masters propagate connections during initialization).

The model class; the FMU's pythonfmu entry point is the thin ``ins_slave.py``, which imports it
after the bundle check (see fmu_adapter.slave_script.reexecuted_by_pythonfmu).
"""
import math

import numpy as np

from fmu_adapter import SpecSlave, Var
from sins_core import dopri, earth, ins  # imported by ins_slave after its bundle check

_D = ins.InsParams()
_PARAMS = (
    ("earth_radius_m", "m", None, "radius of the spherical Earth (wgs84: in the loop gains only)",
     1.0, None),
    ("earth_rate_radps", "rad/s", "deg/h", "Earth rotation rate U", None, None),
    ("g0_mps2", "m/s2", None, "gravitation at the sphere's surface (wgs84: in the loop gains only)", 1e-6, None),
    ("lat0_rad", "rad", "deg", "initial latitude (known during alignment)", -math.pi / 2, math.pi / 2),
    ("lon0_rad", "rad", "deg", "initial longitude", -4 * math.pi, 4 * math.pi),
    ("alt0_m", "m", None, "initial altitude", -1.0e5, 1.0e7),
    ("psi0_rad", "rad", "deg", "initial heading estimate (Euler-Krylov, counter-clockwise from north)", None, None),
    ("theta0_rad", "rad", "deg", "initial pitch estimate", -math.pi / 2, math.pi / 2),
    ("gamma0_rad", "rad", "deg", "initial roll estimate", None, None),
    ("v_north0_mps", "m/s", None, "initial north velocity (navigation from a moving start, align_end_s = 0)",
     -1.0e4, 1.0e4),
    ("v_east0_mps", "m/s", None, "initial east velocity", -1.0e4, 1.0e4),
    ("v_up0_mps", "m/s", None, "initial vertical velocity", -1.0e4, 1.0e4),
    ("align_end_s", "s", None, "end of the initial alignment (object stationary before it); 0: start in navigation",
     0.0, None),
    ("align_level_s", "s", None, "end of the levelling phase of the alignment (gyrocompassing after it)", 0.0, None),
    ("level_time_constant_s", "s", None, "time constant of the levelling loops (phase 1)", 1e-3, None),
    ("align_time_constant_s", "s", None, "time constant of the gyrocompass loop (phase 2)", 1e-3, None),
    ("lat_to_quat_rad", "rad", "deg", "|latitude| above which the quaternion algorithm is used", 0.0, math.pi / 2),
    ("lat_vertical_switch_rad", "rad", "deg", "|latitude| above which the polar vertical correction (eq. 4) is used",
     0.0, math.pi / 2),
    ("pitch_to_quat_rad", "rad", "deg", "|pitch| above which the quaternion algorithm is used", 0.0, math.pi / 2),
    ("switch_hysteresis_rad", "rad", "deg", "hysteresis of every switch back", 1e-9, 0.2),
    ("euler_pitch_limit_rad", "rad", "deg", "Euler-only algorithm: |pitch| at which it stops as singular",
     0.0, math.pi / 2),
    ("euler_lat_limit_rad", "rad", "deg", "Euler-only algorithm: |latitude| at which it stops as singular",
     0.0, math.pi / 2),
    ("polar_veast_gain", "1", None, "weight of the v_zeta3 term in the polar form of eq. 4 (paper: v_zeta3 = 0)",
     0.0, 1.0),
    ("alt_loop_time_constant_s", "s", None, "time constant of the altitude-aided vertical channel", 1e-3, None),
    ("rtol", "1", None, "Dormand-Prince relative tolerance", 1e-16, 1e-2),
    ("atol", "rad", None, "Dormand-Prince absolute tolerance of the angle/quaternion states", 1e-18, 1e-2),
    ("atol_vel_mps", "m/s", None, "Dormand-Prince absolute tolerance of velocity and altitude states", 1e-16, 1.0),
    ("max_step_s", "s", None, "largest Dormand-Prince step", 1e-9, 10.0),
)
_EARTH_MODEL_DESC = ("Earth model: sphere (default: radius earth_radius_m, gravitation g0_mps2 falling off as "
                     "1/r^2) or wgs84 (ellipsoid, geodetic latitude and height, Somigliana normal gravity); "
                     "wgs84 if either this or earth_model_id selects it")
_EARTH_MODEL_ID_DESC = 'Earth model as an Integer (for hosts that cannot set Strings): 0 sphere, 1 wgs84'
_XYZ = ("x", "y", "z")
_INS = ([(f"omega_ib_b_{a}_radps", "rad/s", "deg/s", f"measured angular rate, body {a}, at t + h") for a in _XYZ]
        + [(f"f_b_{a}_mps2", "m/s2", None, f"measured specific force, body {a}, at t + h") for a in _XYZ]
        + [(f"dtheta_{a}_rad", "rad", None, f"angle increment over [t, t + h], body {a}") for a in _XYZ]
        + [(f"dv_{a}_mps", "m/s", None, f"velocity increment over [t, t + h], body {a}") for a in _XYZ]
        + [("alt_aid_m", "m", None, "altitude aid (barometric) holding the vertical channel")])
_OUTS = (
    [("lat_rad", "rad", "deg", "latitude"), ("lon_rad", "rad", "deg", "longitude"), ("alt_m", "m", None, "altitude")]
    + [(f"r_e_{a}_m", "m", None, f"ECEF position, {a}") for a in _XYZ]
    + [(f"v_e_{a}_mps", "m/s", None, f"velocity relative to the Earth, ECEF {a}") for a in _XYZ]
    + [("v_north_mps", "m/s", None, "north velocity"), ("v_up_mps", "m/s", None, "vertical velocity"),
       ("v_east_mps", "m/s", None, "east velocity")]
    + [(f"q_be_{i}", "1", None, f"body-to-ECEF attitude quaternion, component {i} (scalar first)") for i in range(4)]
    + [("psi_rad", "rad", "deg", "true heading psi (Euler-Krylov, counter-clockwise from north)"),
       ("theta_rad", "rad", "deg", "pitch theta"), ("gamma_rad", "rad", "deg", "roll gamma"),
       ("psi_free_rad", "rad", "deg", "heading relative to the computing trihedron (free azimuth in the Euler form)")]
)
_INT_OUTS = (("algorithm_active", 1, "active algorithm: 1 Euler-Krylov, 2 quaternion"),
             ("mode", 1, "mode: 1 initial alignment, 2 navigation"),
             ("vertical_form", 0, "vertical correction (eq. 4): 0 n/a (Euler form), 1 first form, 2 polar form"),
             ("status", 0, "0 ok; 1 the Euler-Krylov-only algorithm reached its singularity"),
             ("substeps", 0, "Dormand-Prince steps taken in the last communication step"))


class Ins(SpecSlave):
    SLAVE_MODULE = "ins_slave"  # pythonfmu's entry point (FMU state key)
    DESCRIPTION = ("Strapdown INS switching between Euler-Krylov and quaternion algorithms "
                   "(pole crossing, loops); alignment by levelling and gyrocompassing; Schuler-tuned navigation")
    DEFAULT_EXPERIMENT = dict(start=0.0, stop=14000.0, step=0.01)
    CHECKED_OUTPUTS = True  # InsCore.step_packed raises on non-finite outputs (kernel-checked)
    STATE_ATTRS = ("core", "_in", "_out")  # FMU state: the whole InsCore, deep-copied (fmu_adapter.base)
    VARIABLES = tuple(
        [Var("algorithm", "String", "parameter", start="switching", choices=ins.ALGORITHMS,
             description="switching (default): Euler-Krylov with quaternions near the poles and at high pitch; "
                         "euler: Euler-Krylov only (stops at its singularity); quaternion: quaternion only")]
        + [Var(n, "Real", "parameter", start=getattr(_D, n), unit=u, display_unit=du, description=d, min=lo, max=hi)
           for n, u, du, d, lo, hi in _PARAMS]
        + [Var("earth_model", "String", "parameter", start="sphere", choices=earth.EARTH_MODELS,
               description=_EARTH_MODEL_DESC),
           Var("earth_model_id", "Integer", "parameter", start=0, min=0, max=1, description=_EARTH_MODEL_ID_DESC)]
        + [Var(n, "Real", "input", start=0.0, unit=u, display_unit=du, description=d) for n, u, du, d in _INS]
        + [Var(n, "Real", "output", start=0.0, unit=u, display_unit=du, description=d) for n, u, du, d in _OUTS]
        + [Var(n, "Integer", "output", start=s, description=d) for n, s, d in _INT_OUTS]
        # the Integer twin of the String ``algorithm``, for hosts that cannot set Strings
        # (OMSimulator); last, so that every other value reference stays as it was
        + [Var("algorithm_code", "Integer", "parameter", start=0, min=0, max=len(ins.ALGORITHMS),
               description="0 (default): as the String parameter algorithm; "
                           + "; ".join(f"{i}: {a}" for i, a in enumerate(ins.ALGORITHMS, 1)))]
    )

    @classmethod
    def check_restored_state(cls, values: dict) -> None:
        """A restored InsCore's integrator state must be one a run produces: a step proposal
        ``h_try`` finite, > 0 and at most ``max_step_s`` (0 makes the next doStep loop forever),
        its step constants those of its parameters, its state vector finite."""
        core = values.get("core")
        p = getattr(core, "p", None)
        if p is None:        # a state taken before initialisation holds no core
            return
        h = getattr(core, "h_try", None)
        if not (isinstance(h, float) and math.isfinite(h) and 0.0 < h <= p.max_step_s):
            raise ValueError(f"core.h_try = {h!r} s: an integrator step proposal must be finite, > 0 and at "
                             f"most max_step_s = {p.max_step_s!r} s")
        if tuple(core._step_consts) != (p.rtol, p.max_step_s, dopri.MIN_STEP_S):
            raise ValueError(f"core._step_consts = {tuple(core._step_consts)!r} do not match the core's parameters")
        y = getattr(core, "y", None)
        if not (isinstance(y, np.ndarray) and y.ndim == 1 and np.isfinite(y).all()):
            raise ValueError("core.y: the integrator state must be a finite vector")

    def on_initialize(self):
        p = ins.params_from_values(self.value)
        self.core = ins.InsCore(p, self.start_time)     # ValueError names the parameter
        self._in = self.span("omega_ib_b_x_radps", "alt_aid_m")
        self._out = self.span("lat_rad", "psi_free_rad")
        self.on_restore()
        x = self._x
        self.core.set_inputs0(x[0:3], x[3:6], x[12])
        self._write()

    def on_restore(self):
        self._x = self.r[self._in]  # a view of the store (see Imu.on_restore)

    def _write(self):
        core = self.core
        self.r[self._out] = core.outputs_array()
        self.i[self._INT] = (core.form, core.mode, core.vertical_form, core.status, core.substeps)

    def on_step(self, t, h):
        core = self.core
        try:
            core.step_packed(t, h, self._x)
        except BaseException:
            self.i[self._INT.start + 3] = core.status   # e.g. the Euler-only singularity
            raise
        if core.events:
            for te, what in core.pop_events():
                self.log(f"t = {te!r} s: {what}")
        self._write()
        return True  # step_packed raises on a non-finite state or output, before _write


# the Integer outputs, in the order _write writes them: one slice of the store
_first = Ins.IIDX[_INT_OUTS[0][0]]
Ins._INT = slice(_first, _first + len(_INT_OUTS))
if [Ins.IIDX[n] for n, *_ in _INT_OUTS] != list(range(_first, _first + len(_INT_OUTS))) or \
        [n for n, *_ in _INT_OUTS] != ["algorithm_active", "mode", "vertical_form", "status", "substeps"]:
    raise ImportError("Ins: the Integer outputs must be declared contiguously in _write's order")
