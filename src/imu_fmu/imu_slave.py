"""IMU FMU: the sensor block between the trajectory and the INS (sins_core.imu).

Ports per axis (body x forward, y up, z right): instantaneous rate and specific force at the
communication point, and their integrals over the last step (angle and velocity increments).
The INS reconstructs the signals inside a step from exactly these (sins_core.reconstruct).
"""
import numpy as np

from fmu_adapter import SpecSlave, Var, check_bundle
from imu_bundle_id import BUNDLE_HASH

check_bundle(BUNDLE_HASH)

from sins_core import imu  # noqa: E402

_XYZ = ("x", "y", "z")
_SIG = ([("omega_ib_b_{}_radps", "rad/s", "deg/s", "angular rate vs inertial space, body {}")]
        + [("f_b_{}_mps2", "m/s2", None, "specific force, body {}")]
        + [("dtheta_{}_rad", "rad", None, "angle increment (integral of the rate) over the last step, body {}")]
        + [("dv_{}_mps", "m/s", None, "velocity increment (integral of f) over the last step, body {}")])
_ERR = ([("gyro_bias_{}_radps", "rad/s", "deg/h", "gyro bias (drift), axis {}; adds to the measured rate")]
        + [("gyro_sf_{}", "1", None, "gyro scale-factor error, axis {}; measured = (1 + sf) * true")]
        + [("accel_bias_{}_mps2", "m/s2", None, "accelerometer bias, axis {}; adds to the measured f")]
        + [("accel_sf_{}", "1", None, "accelerometer scale-factor error, axis {}")])
# paper values (DIGEST.md): drift 0.005 deg/h, gyro SF 0.8e-4, accel bias 4e-4 m/s^2, accel SF 1e-4
_ERR_DEFAULT = {"gyro_bias": 0.005 * np.pi / 180 / 3600, "gyro_sf": 0.8e-4, "accel_bias": 4e-4, "accel_sf": 1e-4}


def _default(name):
    return next(v for k, v in _ERR_DEFAULT.items() if name.startswith(k))


class Imu(SpecSlave):
    DESCRIPTION = "Strapdown IMU: true rates, specific forces and their increments in, measured ones out"
    DEFAULT_EXPERIMENT = dict(start=0.0, stop=14000.0, step=0.01)
    VARIABLES = tuple(
        [Var("seed", "Integer", "parameter", start=1, min=0, max=2 ** 31 - 1,
             description="seed of this instance's random generator (noise terms)")]
        + [Var(n.format(a), "Real", "parameter", start=_default(n), unit=u, display_unit=du, description=d.format(a))
           for n, u, du, d in _ERR for a in _XYZ]
        + [Var("in_" + n.format(a), "Real", "input", start=0.0, unit=u, display_unit=du,
               description="true " + d.format(a)) for n, u, du, d in _SIG for a in _XYZ]
        + [Var(n.format(a), "Real", "output", start=0.0, unit=u, display_unit=du,
               description="measured " + d.format(a)) for n, u, du, d in _SIG for a in _XYZ]
    )

    def on_initialize(self):
        v = lambda base: tuple(self.value(base.format(a)) for a in _XYZ)
        self.err = imu.ImuErrors(v("gyro_bias_{}_radps"), v("gyro_sf_{}"), v("accel_bias_{}_mps2"), v("accel_sf_{}"))
        self._in = self.span("in_omega_ib_b_x_radps", "in_dv_z_mps")
        self._out = self.span("omega_ib_b_x_radps", "dv_z_mps")
        self._measure(0.0)

    def _measure(self, h):
        x = self.r[self._in]
        w, f, dth, dv = imu.measure(self.err, x[0:3], x[3:6], x[6:9], x[9:12], h)
        self.r[self._out] = np.concatenate((w, f, dth, dv))

    def on_step(self, t, h):
        self._measure(h)
