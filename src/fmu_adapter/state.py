"""The FMU state of a :class:`~fmu_adapter.base.SpecSlave` (fmi2Get/SetFMUstate and
fmi2(De)SerializeFMUstate): the variable stores, the experiment/status fields and the slave's
``STATE_ATTRS`` objects, saved whole; a mixin of SpecSlave.

In memory (fmi2GetFMUstate / fmi2SetFMUstate) a state is a deep copy. Serialized, it is the
data-only format of :mod:`fmu_adapter.state_codec` (no pickle: the bytes of a state file may come
from a stranger, and unpickling runs whatever code they name). Its header names the model (the
class key), the build (the GUID of the FMU, ``resources/fmu_guid.txt``; empty outside a built FMU)
and the bundled code (the bundle hash, :mod:`fmu_adapter.bundle`); all three must be this FMU's
(two builds of one FMU in one process share its slave module, hence this class and its code: the
states of either are accepted). The body must hold exactly the fields this class saves, the
stores with this class's lengths and types, finite Reals where the state must be finite
(parameters, outputs, locals; inputs may be anything: do_step checks them after a restore),
finite times, and objects only of classes of :attr:`FmuStateMixin.STATE_CLASS_PACKAGES`; then
the model's own :meth:`FmuStateMixin.check_restored_state` runs.

A refused state never raises out of the class-level hook (pythonfmu's error path would drop
references of an instance it cannot reach): ``_fmu_state_from_bytes`` returns a ``str`` naming the
problem instead of a state (sins_compat.pythonfmu_wrapper.refused_state), which the C bootstrap
turns into fmi2Error with the message logged (with pythonfmu's own binary, the fallback build,
fmi2SetFMUstate then refuses it: fmi2Fatal).
"""

from __future__ import annotations

import copy
import importlib
import math
import sys
import types
from pathlib import Path

import numpy as np

from sins_compat import pythonfmu_wrapper

from . import bundle, state_codec
from .state_codec import Absent as _Absent
from .state_codec import StateFormatError


def _bundle_hash() -> str:
    """Hash of the bundled packages this process actually runs (cached per folder by bundle)."""
    mods = [sys.modules.get(n) or importlib.import_module(n) for n in bundle.BUNDLED_PACKAGES]
    return bundle.bundle_hash(Path(m.__file__).parent for m in mods)


def build_id_of(resources) -> str:
    """The FMU build's GUID from its resources folder ("" outside a built FMU)."""
    if not resources:
        return ""
    try:
        return Path(resources, bundle.BUILD_ID_FILE).read_text(encoding="utf-8").strip()[:200]
    except (OSError, UnicodeDecodeError, ValueError):
        return ""


class FmuStateMixin:
    # ---- FMU state ---------------------------------------------------------------------------
    # pythonfmu 0.7.0 (PySlaveInstance.cpp): fmi2GetFMUstate keeps the object returned by
    # _get_fmu_state as the fmi2FMUstate (a new reference, DECREF'd by fmi2FreeFMUstate);
    # fmi2SetFMUstate passes it to _set_fmu_state (it may be restored any number of times, so it is
    # never handed out or mutated); fmi2SerializedFMUstateSize / fmi2SerializeFMUstate /
    # fmi2DeSerializeFMUstate call the *class* attributes _fmu_state_to_bytes / _fmu_state_from_bytes.
    # pythonfmu's default saves only the registered variables through their getters; here the
    # variable stores, the experiment/status fields and the STATE_ATTRS objects are saved whole.
    _BASE_STATE = ("r", "i", "b", "s", "start_time", "stop_time", "tolerance", "_initialized",
                   "_step_failed", "last_error")
    _STATE_MAGIC = "sins-fmu-state-1"
    #: the packages whose classes may appear in a serialized state (a class of any other package is
    #: not written, and is refused when read)
    STATE_CLASS_PACKAGES: tuple = ("sins_core",)
    #: the builds (GUIDs) whose instances of this class were made in this process: usually one;
    #: two builds of one FMU share its slave module, and with it this class and its code
    _state_build_ids: frozenset = frozenset()

    def _note_build(self) -> None:
        """Called by SpecSlave.__init__: the build (GUID) this instance was made from."""
        cls = type(self)
        self._build_id = build_id_of(getattr(self, "resources", None))
        cls._state_build_ids = cls._state_build_ids | {self._build_id}

    def _state_key(self) -> str:
        return self._state_key_of(type(self))

    @staticmethod
    def _state_key_of(cls) -> str:
        return f"{cls.SLAVE_MODULE or cls.__module__}.{cls.__qualname__}"

    def _get_fmu_state(self):
        try:
            if self.STATE_ATTRS is None:
                raise NotImplementedError(f"{type(self).__name__} does not declare STATE_ATTRS: "
                                          "FMU state is not supported")
            names = self._BASE_STATE + tuple(self.STATE_ATTRS)
            values = copy.deepcopy({n: self.__dict__.get(n, _Absent) for n in names})
            return {"magic": self._STATE_MAGIC, "class": self._state_key(),
                    "build": self._build_id, "values": values,
                    "packages": tuple(self.STATE_CLASS_PACKAGES)}
        except Exception as e:
            self._to_wrapper(e, "fmi2GetFMUstate: ")

    def _set_fmu_state(self, state):
        try:
            if isinstance(state, str):  # a refused serialized state (fallback binary only)
                raise ValueError(state)
            if not (isinstance(state, dict) and state.get("magic") == self._STATE_MAGIC):
                raise ValueError("not an FMU state of a sins-fmu slave")
            if state.get("class") != self._state_key():
                raise ValueError(f"FMU state of {state.get('class')!r} cannot be restored into "
                                 f"{self._state_key()!r}")
            values = copy.deepcopy(state["values"])  # the saved state stays reusable
            for n, v in values.items():
                old = self.__dict__.get(n, _Absent)
                if v is _Absent:
                    self.__dict__.pop(n, None)
                elif (isinstance(v, np.ndarray) and isinstance(old, np.ndarray)
                      and old.shape == v.shape and old.dtype == v.dtype):
                    old[...] = v  # in place: views of the stores stay valid
                elif isinstance(v, list) and isinstance(old, list):
                    old[:] = v
                else:
                    self.__dict__[n] = v
            self._inputs_suspect = True
            self._set_memo = (None,)  # _initialized may have changed
            self._max_h = self._step_limit() if self._initialized else self.MAX_STEP_S
            if self._initialized:
                self.on_restore()
        except Exception as e:
            self._to_wrapper(e, "fmi2SetFMUstate: ")

    # The two class-level hooks never raise: pythonfmu's error path would drop references of an
    # instance they cannot reach (see the module docstring). A state that cannot be encoded is
    # written as an "error" state (kind 1), which the bootstrap reports at fmi2SerializeFMUstate
    # and which deserializes to a refusal.
    @classmethod
    def _fmu_state_to_bytes(cls, state) -> bytes:
        texts = ("", "", "")
        try:
            texts = (str(state["class"]), str(state["build"]), _bundle_hash())
            body = state_codec.encode(state["values"], state["packages"])
            return state_codec.pack(state_codec.KIND_STATE, texts, body)
        except Exception as e:
            why = f"the FMU state could not be serialized ({type(e).__name__}: {e})"
            try:
                return state_codec.pack(state_codec.KIND_ERROR, texts, why.encode("utf-8"))
            except Exception:
                return state_codec.pack(state_codec.KIND_ERROR, ("", "", ""), why.encode("utf-8"))

    @classmethod
    def _fmu_state_from_bytes(cls, data: bytes):
        """The state of a serialized state of this class and build, else a str naming the
        problem (module docstring)."""
        try:
            return cls._decode_state(data)
        except (StateFormatError, ValueError) as e:
            problem = str(e)
        except Exception as e:  # a defect the checks missed: still a refusal, never an exception
            problem = f"{type(e).__name__}: {e}"
        problem = " ".join(problem.split())   # one line, whatever the state's texts hold
        return pythonfmu_wrapper.refused_state(
            f"fmi2DeSerializeFMUstate: {cls.__name__}: {len(data)} bytes refused: {problem}")

    @classmethod
    def _decode_state(cls, data: bytes) -> dict:
        kind, (key, build, bundle_hash), body = state_codec.unpack(data)
        own_key = cls._state_key_of(cls)
        if kind == state_codec.KIND_ERROR:
            raise StateFormatError("the state could not be serialized when it was saved: "
                                   + str(body, "utf-8", "replace")[:2000])
        if key != own_key:
            raise StateFormatError(f"FMU state of {key!r} cannot be restored into {own_key!r}")
        if build not in cls._state_build_ids:
            own = ", ".join(sorted(repr(b) if b else "(none: not a built FMU)" for b in cls._state_build_ids))
            raise StateFormatError(f"FMU state of build {build!r}, this FMU is build {own}" if build else
                                   f"FMU state of no build (not made by a built FMU), this FMU is build {own}")
        own_hash = _bundle_hash()
        if bundle_hash != own_hash:
            raise StateFormatError(f"FMU state of bundled code {bundle_hash[:16]!r}, this FMU runs "
                                   f"{own_hash[:16]!r}")
        packages = tuple(cls.STATE_CLASS_PACKAGES)
        values = state_codec.decode(body, packages, base=len(data) - len(body), roots=cls._code_namespaces())
        cls._check_values(values)
        cls.check_restored_state(values)
        return {"magic": cls._STATE_MAGIC, "class": own_key, "build": build, "values": values,
                "packages": packages}

    @classmethod
    def _code_namespaces(cls) -> list:
        """The module namespaces of this class's code, whose imports name the classes of its
        states first (state_codec.loaded_modules; a module may be a copy sys.modules no longer
        holds)."""
        spaces = [f.__globals__ for k in cls.__mro__ for f in vars(k).values() if isinstance(f, types.FunctionType)]
        return list({id(g): g for g in spaces}.values())

    @classmethod
    def check_restored_state(cls, values: dict) -> None:
        """Hook for a model: raise ValueError naming the field if the saved fields ``values`` of a
        deserialized state (already checked for format, stores and types) break an invariant of
        the model that its compiled kernels rely on. The format cannot know them: a state written
        on purpose, with a digest that fits, may hold well-typed values that no run produces (an
        integrator step proposal of 0, a workspace of the wrong length). Default: no check."""

    @classmethod
    def _check_values(cls, values) -> None:
        """The saved fields of this class, with the stores' lengths and types and finite values
        where the state must be finite; StateFormatError naming the first field that is not."""
        if cls.STATE_ATTRS is None:
            raise StateFormatError(f"{cls.__name__} does not declare STATE_ATTRS: FMU state is not supported")
        names = cls._BASE_STATE + tuple(cls.STATE_ATTRS)
        if type(values) is not dict or list(values) != list(names):
            got = sorted(values) if type(values) is dict else type(values).__name__
            raise StateFormatError(f"the saved fields are {got}, expected {list(names)}")

        def bad(name, what):
            raise StateFormatError(f"field {name}: {what}")

        r = values["r"]
        if type(r) is not np.ndarray or r.dtype != np.float64 or r.shape != cls._R0.shape:
            bad("r", f"expected {cls._R0.size} float64 Reals, got "
                     f"{getattr(r, 'shape', type(r).__name__)} {getattr(r, 'dtype', '')}".rstrip())
        reals = [v for v in cls.VARIABLES if v.type == "Real"]
        for k in np.flatnonzero(~np.isfinite(r)):
            if reals[k].causality != "input":
                bad("r", f"{reals[k].causality} {reals[k].name} = {float(r[k])!r} (must be finite)")
        for name, typ, n, ok in (("i", "Integer", len(cls._I0), lambda x: type(x) is int and -2**31 <= x < 2**31),
                                 ("b", "Boolean", len(cls._B0), lambda x: type(x) is bool),
                                 ("s", "String", len(cls._S0), lambda x: type(x) is str)):
            v = values[name]
            if type(v) is not list or len(v) != n:
                bad(name, f"expected a list of {n} {typ}s")
            wrong = [x for x in v if not ok(x)]
            if wrong:
                bad(name, f"{wrong[0]!r} is no {typ} value")
        t0 = values["start_time"]
        if type(t0) not in (int, float) or not math.isfinite(t0):
            bad("start_time", f"{t0!r} (must be a finite number)")
        for name in ("stop_time", "tolerance"):
            v = values[name]
            if v is not None and (type(v) not in (int, float) or not math.isfinite(v)):
                bad(name, f"{v!r} (must be None or a finite number)")
        if type(values["_initialized"]) is not bool:
            bad("_initialized", "not a bool")
        for name in ("_step_failed", "last_error"):
            if type(values[name]) is not str:
                bad(name, "not a str")
