"""IMU FMU: the sensor block between the trajectory and the INS (sins_core.imu).

Ports per axis (body x forward, y up, z right): the rate and specific-force samples at the
communication point and their integrals over the last step (angle and velocity increments).
Error terms and signs: sins_core/imu.py; defaults are the paper's values (data/paper_results.json), the noise
is set inside the paper's per-sample standard-deviation range at 100 Hz.

The model class; the FMU's pythonfmu entry point is the thin ``imu_slave.py``, which imports it
after the bundle check (see fmu_adapter.slave_script.reexecuted_by_pythonfmu).
"""

import numpy as np

from fmu_adapter import SpecSlave, Var
from sins_core import imu, units  # imported by imu_slave after its bundle check

_XYZ = imu.AXES
_SIG = ([("omega_ib_b_{}_radps", "rad/s", "deg/s", "angular rate vs inertial space, body {}")]
        + [("f_b_{}_mps2", "m/s2", None, "specific force, body {}")]
        + [("dtheta_{}_rad", "rad", None, "angle increment (integral of the rate) over the last step, body {}")]
        + [("dv_{}_mps", "m/s", None, "velocity increment (integral of f) over the last step, body {}")])
_PARAMS = imu.PARAMETERS


class Imu(SpecSlave):
    SLAVE_MODULE = "imu_slave"  # pythonfmu's entry point (FMU state key)
    DESCRIPTION = ("Strapdown IMU with deterministic sensor errors and Allan-variance noise: true rates, "
                   "specific forces and increments in, measured ones out")
    DEFAULT_EXPERIMENT = dict(start=0.0, stop=14000.0, step=0.01)
    CHECKED_OUTPUTS = True  # ImuModel.step_into writes only finite values
    STATE_ATTRS = ("model", "_in", "_out")  # FMU state: the whole ImuModel (generators, noise states)
    UNITS = {"rad/sqrt(s)": None, "m/s/sqrt(s)": None, "rad/s/sqrt(s)": None, "m/s2/sqrt(s)": None}
    DISPLAY_UNITS = {"deg/sqrt(h)": ("rad/sqrt(s)", units.DEG_PER_RAD * 60.0)}
    VARIABLES = tuple(
        [Var("seed", "Integer", "parameter", start=imu.DEFAULT_SEED, min=0, max=2 ** 31 - 1,
             description="seed of this instance's random generator: the same seed gives bit-identical noise")]
        + [Var(n, "Real", "parameter", start=v, unit=u, display_unit=du, description=d, min=lo)
           for n, u, du, d, v, lo in _PARAMS]
        + [Var("in_" + n.format(a), "Real", "input", start=0.0, unit=u, display_unit=du,
               description="true " + d.format(a)) for n, u, du, d in _SIG for a in _XYZ]
        + [Var(n.format(a), "Real", "output", start=0.0, unit=u, display_unit=du,
               description="measured " + d.format(a)) for n, u, du, d in _SIG for a in _XYZ]
    )

    def on_initialize(self):
        self.model = imu.ImuModel(imu.errors_from_parameters(self.value), self.value("seed"))
        self._in = self.span("in_omega_ib_b_x_radps", "in_dv_z_mps")
        self._out = self.span("omega_ib_b_x_radps", "dv_z_mps")
        self.on_restore()
        x = self.r[self._in]
        w, f = self.model.start(x[0:3], x[3:6])
        self.r[self._out] = np.concatenate((w, f, np.zeros(6)))

    def on_restore(self):
        # views of the store (restores write the store in place; this also serves an instance
        # that gets another one's state without having been initialized itself)
        self._x, self._y = self.r[self._in], self.r[self._out]

    def on_step(self, t, h):
        self.model.step_into(self._x, h, self._y)  # writes finite values or raises before writing
        return True
