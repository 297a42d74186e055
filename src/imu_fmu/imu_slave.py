"""pythonfmu entry point of the IMU FMU (``fmus/Imu.fmu``); the model is ``imu_model.Imu``.

Thin on purpose: pythonfmu 0.7.0 re-executes this file on every fmi2Instantiate and leaks what
the re-execution binds; re-executed, it binds no class (fmu_adapter.base.reexecuted_by_pythonfmu).
"""
from fmu_adapter.base import reexecuted_by_pythonfmu

if not reexecuted_by_pythonfmu(globals(), locals()):
    from fmu_adapter import check_bundle
    from imu_bundle_id import BUNDLE_HASH

    check_bundle(BUNDLE_HASH)
    from imu_model import Imu  # noqa: F401  (after the bundle check, on purpose)
