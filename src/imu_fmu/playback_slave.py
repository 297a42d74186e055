"""pythonfmu entry point of the ImuPlayback FMU (``fmus/ImuPlayback.fmu``); the model is ``playback_model.ImuPlayback``.

Thin on purpose: pythonfmu 0.7.0 re-executes this file on every fmi2Instantiate and leaks what
the re-execution binds; re-executed, it binds no class (fmu_adapter.base.reexecuted_by_pythonfmu).
"""
from fmu_adapter.base import reexecuted_by_pythonfmu

if not reexecuted_by_pythonfmu(globals(), locals()):
    from fmu_adapter import check_bundle
    from imuplayback_bundle_id import BUNDLE_HASH

    check_bundle(BUNDLE_HASH)
    from playback_model import ImuPlayback  # noqa: F401  (after the bundle check, on purpose)
