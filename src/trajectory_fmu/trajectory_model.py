"""Trajectory FMU: the exact reference motion of the paper's scenarios (sins_core.trajectory).

Outputs after each step describe the instant t + h and, for the increments, the step [t, t + h].
The truth is an explicit function of time, so it is computed in blocks of steps (one compiled call,
trajectory.truth_rows) and served from the block; steps are identified as t_k = k h, the master's
own time grid.

The model class; the FMU's pythonfmu entry point is the thin ``trajectory_slave.py``, which imports it
after the bundle check (see fmu_adapter.slave_script.reexecuted_by_pythonfmu).
"""
import math

import numpy as np

from fmu_adapter import SpecSlave, Var
from sins_core import earth, trajectory  # imported by trajectory_slave after its bundle check

_D = trajectory.TrajectoryParams()
_W = trajectory.ROW_WIDTH
_PARAMS = (
    ("earth_radius_m", "m", None, "radius of the spherical Earth (wgs84: the scale of the track angle only)",
     1.0, None),
    ("earth_rate_radps", "rad/s", "deg/h", "Earth rotation rate U", None, None),
    ("g0_mps2", "m/s2", None, "gravitation at the sphere's surface (falls off as 1/r^2; unused on wgs84)", 1e-6, None),
    ("lat0_rad", "rad", "deg", "start latitude", -math.pi / 2, math.pi / 2),
    ("lon0_rad", "rad", "deg", "start longitude", -4 * math.pi, 4 * math.pi),
    ("alt0_m", "m", None, "start (and cruise) altitude", -1.0e5, 1.0e7),
    ("azimuth0_rad", "rad", "deg", "track direction at the start, counter-clockwise from north (0 = north)",
     None, None),
    ("accel_start_s", "s", None, "start of the acceleration along the track", 0.0, None),
    ("accel_mps2", "m/s2", None, "plateau acceleration", 1e-6, None),
    ("cruise_speed_mps", "m/s", "km/h", "speed after the acceleration", 1e-6, None),
    ("accel_ramp_s", "s", None, "half-cosine ramp time of the acceleration", 1e-6, None),
    ("rock_start_s", "s", None, "start of the rocking", 0.0, None),
    ("rock_ramp_s", "s", None, "fade-in time of the rocking amplitudes", 1e-6, None),
    ("rock_psi_amp_rad", "rad", "deg", "heading rocking amplitude", None, None),
    ("rock_psi_period_s", "s", None, "heading rocking period", 1e-6, None),
    ("rock_theta_amp_rad", "rad", "deg", "pitch rocking amplitude", None, None),
    ("rock_theta_period_s", "s", None, "pitch rocking period", 1e-6, None),
    ("rock_gamma_amp_rad", "rad", "deg", "roll rocking amplitude", None, None),
    ("rock_gamma_period_s", "s", None, "roll rocking period", 1e-6, None),
    ("loop_start_s", "s", None, "start of the 360 deg pitch loop (>= 1e11 s: no loop)", 0.0, None),
    ("loop_duration_s", "s", None, "duration of the loop", 1e-6, None),
    ("loop_ramp_s", "s", None, "half-cosine ramp time of the loop's pitch rate", 1e-6, None),
)
_EARTH_MODEL_DESC = ("Earth model: sphere (default: radius earth_radius_m, gravitation g0_mps2 falling off as "
                     "1/r^2) or wgs84 (ellipsoid, geodetic latitude and height, Somigliana normal gravity); "
                     "wgs84 if either this or earth_model_id selects it")
_EARTH_MODEL_ID_DESC = 'Earth model as an Integer (for hosts that cannot set Strings): 0 sphere, 1 wgs84'
_XYZ = ("x", "y", "z")
_AX = {"x": "forward", "y": "up", "z": "right"}
_OUTS = (
    [("lat_rad", "rad", "deg", "latitude"), ("lon_rad", "rad", "deg", "longitude"), ("alt_m", "m", None, "altitude")]
    + [(f"r_e_{a}_m", "m", None, f"ECEF position, {a}") for a in _XYZ]
    + [(f"v_e_{a}_mps", "m/s", None, f"velocity relative to the Earth, ECEF {a}") for a in _XYZ]
    + [(f"q_be_{i}", "1", None, f"body-to-ECEF attitude quaternion, component {i} (scalar first)") for i in range(4)]
    + [("psi_rad", "rad", "deg", "heading psi (Euler-Krylov, counter-clockwise from north)"),
       ("theta_rad", "rad", "deg", "pitch theta (Euler-Krylov)"),
       ("gamma_rad", "rad", "deg", "roll gamma (Euler-Krylov)")]
    + [(f"omega_ib_b_{a}_radps", "rad/s", "deg/s", f"true angular rate vs inertial space, body {a} ({_AX[a]}), at t")
       for a in _XYZ]
    + [(f"f_b_{a}_mps2", "m/s2", None, f"true specific force, body {a} ({_AX[a]}), at t") for a in _XYZ]
    + [(f"dtheta_{a}_rad", "rad", None, f"integral of omega_ib_b {a} over the last step") for a in _XYZ]
    + [(f"dv_{a}_mps", "m/s", None, f"integral of f_b {a} over the last step") for a in _XYZ]
)


class Trajectory(SpecSlave):
    SLAVE_MODULE = "trajectory_slave"  # pythonfmu's entry point (FMU state key)
    DESCRIPTION = ("Exact reference motion of the paper's scenarios: stationary alignment, rocking, "
                   "acceleration to cruise, pole crossing along a meridian, optional 360 deg pitch loop")
    DEFAULT_EXPERIMENT = dict(start=0.0, stop=14000.0, step=0.01)
    CHECKED_OUTPUTS = True  # rows are checked finite when computed (_finite)
    STATE_ATTRS = ("track", "_out", "_block_k0", "_block_h", "_block")  # FMU state (fmu_adapter.base)
    VARIABLES = tuple(
        [Var(n, "Real", "parameter", start=getattr(_D, n), unit=u, display_unit=du,
             description=d, min=lo, max=hi) for n, u, du, d, lo, hi in _PARAMS]
        + [Var("earth_model", "String", "parameter", start="sphere", choices=earth.EARTH_MODELS,
               description=_EARTH_MODEL_DESC),
           Var("earth_model_id", "Integer", "parameter", start=0, min=0, max=1, description=_EARTH_MODEL_ID_DESC)]
        + [Var(n, "Real", "output", start=0.0, unit=u, display_unit=du, description=d) for n, u, du, d in _OUTS]
    )
    BLOCK = 512

    def on_initialize(self):
        self.track = trajectory.Track(trajectory.params_from_values(self.value))  # ValueError names the parameter
        self._out = self.span("lat_rad", "dv_z_mps")
        self._block_k0, self._block_h = -1, 0.0
        self._block = np.empty((self.BLOCK, _W))   # refilled in place
        self.on_restore()
        row = trajectory.truth_rows(self.track, [self.start_time], [self.start_time])[0]
        row[trajectory.ROW_POINT:] = 0.0          # no step yet: zero increments (not -0.0)
        self.r[self._out] = row

    def on_restore(self):
        # flat float64 view of the block, for the row copies (a restore into this instance writes
        # the block in place, one into another instance brings a new block)
        self._block_f64 = memoryview(self._block.reshape(-1))

    def _fill_block(self, k0, h):
        """Rows of the steps [k h, (k + 1) h], k = k0 ... k0 + BLOCK - 1, into the block; checked
        finite here, once per block, so that serving a row needs no check (CHECKED_OUTPUTS)."""
        self._block_h = 0.0                      # no step has h = 0: invalid until filled and checked
        ks = np.arange(k0, k0 + self.BLOCK)
        _finite(trajectory.truth_rows(self.track, ks * h, (ks + 1) * h, out=self._block), k0 * h)
        self._block_k0, self._block_h = k0, h

    def on_step(self, t, h):
        k = round(t / h)
        if abs(k * h - t) > 1e-9 * h:            # off the master's grid t_k = k h: this step alone
            self.r[self._out] = _finite(trajectory.truth_rows(self.track, [t], [t + h]), t)[0]
            return True
        j = k - self._block_k0
        if not (self._block_h == h and 0 <= j < self.BLOCK):
            self._fill_block(k, h)
            j = 0
        a = j * _W
        self._r_f64[self._out] = self._block_f64[a:a + _W]   # a memcpy from the block
        return True


def _finite(rows, t):
    """``rows`` if all are finite, else FloatingPointError naming the first bad output."""
    if not np.isfinite(rows).all():
        i, j = np.argwhere(~np.isfinite(rows))[0]
        raise FloatingPointError(f"non-finite truth {_OUTS[j][0]} = {float(rows[i, j])!r} in the step {i} after "
                                 f"t = {t!r} s")
    return rows
