"""The FMU instances of a run and the bare ctypes FMI calls of the stepping loop."""

from __future__ import annotations

import ctypes

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from sins_compat import pythonfmu_messages

from . import fmulog

CTYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}
VR = ctypes.c_uint


def _prototypes(functype) -> dict:
    """FMI 2.0 prototypes (fmi2FunctionTypes.h) of the calls made every communication step."""
    protos = {"fmi2DoStep": functype(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                     ctypes.c_int)}
    for t, c in CTYPES.items():
        protos[f"fmi2Get{t}"] = protos[f"fmi2Set{t}"] = functype(
            ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(VR), ctypes.c_size_t, ctypes.POINTER(c))
    return protos


#: calls that release the GIL (any FMU) and calls that keep it (an FMU that runs Python)
PROTOTYPES = {False: _prototypes(ctypes.CFUNCTYPE), True: _prototypes(ctypes.PYFUNCTYPE)}


def runs_python(md) -> bool:
    """True for an FMU built by PythonFMU: every call of its library runs the slave's Python code
    in this process's interpreter and takes the GIL first."""
    return str(getattr(md, "generationTool", "") or "").startswith("PythonFMU")


def raw(inst, function: str):
    """The FMU library's ``function`` as a bare ctypes function with its FMI 2.0 prototype.

    The stepping loop calls these directly and checks the returned status itself (> fmi2Warning
    fails, as fmpy's wrapper does): fmpy's Python wrapper around each call costs ~0.4 us, and a
    step makes seven. Everything else (set-up, parameters, recording, free) goes through fmpy.

    ctypes releases the GIL around a foreign call, and a PythonFMU takes it straight back to run
    its slave: for those FMUs the call keeps the GIL instead (ctypes.PYFUNCTYPE), which saves the
    hand-over, ~0.1-0.3 us per call. Any other FMU's calls release it, so that its native code
    never blocks this process's other threads (a Dask worker's heartbeat, the progress bar)."""
    return PROTOTYPES[runs_python(inst.info.md)][function]((function, inst.fmu.dll))


def vr_array(vrs):
    return (VR * len(vrs))(*vrs)


def checked(raw_call, function: str):
    """A bare call that raises fmpy's FMICallException on a status above fmi2Warning."""
    def call(*args):
        status = raw_call(*args)
        if status > 1:
            raise FMICallException(function, status)
        return status
    return call


class FmuCallFailed(Exception):
    """An FMI call raised: which component and at which communication point."""

    def __init__(self, exc, component: str | None, t: float | None):
        super().__init__(str(exc))
        self.exc, self.component, self.t = exc, component, t


def fmu_error_message(exc, comp: str | None, log) -> str:
    """One line: the failed call and the FMU's own reason, its last error or fatal message
    (of ``comp``, else of any instance) without pythonfmu's wrapper text; the whole log stays in
    the SimulationError and the summary."""
    msg = f"{comp}: {exc}" if comp else str(exc)
    errors = [r for r in log if r[1] >= 3]
    mine = [r for r in errors if r[0] == comp] or errors
    # the last message that says something (pythonfmu's fatal text may be just "unknown error")
    whys = [w for w in (pythonfmu_messages.reason(r[3]) for r in mine) if w and w != "unknown error"]
    if whys:
        msg = f"{msg.rstrip('.')}: {whys[-1]}"
    return msg


class Instance:
    """One FMU2Slave with its state, so that it can always be freed correctly."""

    def __init__(self, info):
        self.info = info
        self.name = info.name
        md = info.md
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(info.unzipdir),
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=info.name)
        self.instantiated = False
        self.failed = False  # an FMI call returned fmi2Error (or worse): no fmi2Terminate
        self.fatal = False  # fmi2Fatal: no FMI call at all any more (FMI 2.0, 2.1.3)

    def instantiate(self):
        self.fmu.instantiate(callbacks=fmulog.CALLBACKS, loggingOn=True)
        self.instantiated = True

    def mark_failed(self, status: int | None) -> None:
        self.failed = True
        if status is not None and status >= 4:
            self.fatal = True

    def free(self):
        """Terminate (unless failed) and free the instance, then unload the library.

        After fmi2Fatal nothing is called and the library stays loaded: the standard allows no
        further call, and pythonfmu's fatal path has already released the Python slave, so
        fmi2FreeInstance would release it a second time (a use-after-free that crashes the
        process later, in the garbage collector).
        """
        if self.fatal:
            self.instantiated = False
            return
        if self.instantiated:
            if not self.failed:
                try:
                    self.fmu.terminate()
                except Exception:
                    pass
            try:
                self.fmu.fmi2FreeInstance(self.fmu.component)
            except Exception:
                pass
            self.instantiated = False
        try:
            self.fmu.freeLibrary()
        except Exception:
            pass
        self.fatal = True  # freed: make a second free() a no-op
