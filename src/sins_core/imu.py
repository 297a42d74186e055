"""Sensor model between the true motion and the INS (error-free path + deterministic terms).

Per axis (body axes x forward, y up, z right), for the gyros and likewise the accelerometers:

    omega_meas = (1 + sf) * omega_true + bias
    dtheta_meas = (1 + sf) * dtheta_true + bias * H      (H: the communication step)

Signs: a positive bias adds to the measured rate / specific force; a positive scale-factor error
magnifies it. With every term zero the outputs equal the inputs bit for bit.
"""
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ImuErrors:
    gyro_bias_radps: tuple = (0.0, 0.0, 0.0)
    gyro_sf: tuple = (0.0, 0.0, 0.0)
    accel_bias_mps2: tuple = (0.0, 0.0, 0.0)
    accel_sf: tuple = (0.0, 0.0, 0.0)

    def is_ideal(self):
        return not any(np.any(np.asarray(v) != 0.0) for v in self.__dict__.values())


def measure(err, omega, f, dtheta, dv, h):
    """Measured (omega, f, dtheta, dv) from true ones (arrays (..., 3)); exact pass-through if ideal."""
    if err.is_ideal():
        return omega, f, dtheta, dv
    gs, gb = 1.0 + np.asarray(err.gyro_sf), np.asarray(err.gyro_bias_radps)
    as_, ab = 1.0 + np.asarray(err.accel_sf), np.asarray(err.accel_bias_mps2)
    return gs * omega + gb, as_ * f + ab, gs * dtheta + gb * h, as_ * dv + ab * h
