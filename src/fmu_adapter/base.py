"""Spec-driven pythonfmu base class: declare ``VARIABLES`` once, get storage, get/set, checks and XML.

A slave lists its variables as :class:`Var` entries and implements ``on_initialize`` / ``on_step``::

    class Trajectory(SpecSlave):
        DESCRIPTION = "truth trajectory"
        DEFAULT_EXPERIMENT = dict(start=0.0, stop=14000.0, step=0.01)
        VARIABLES = (Var("lat0_rad", "Real", "parameter", start=1.18, unit="rad", display_unit="deg",
                         description="initial latitude", min=-1.5708, max=1.5708), ...)
        def on_initialize(self): ...          # parameters are validated; may raise ValueError
        def on_step(self, t, h): ...          # read inputs, write outputs; may raise anything

Storage: all Real variables live in one float64 array ``self.r`` (VARIABLES order among the Reals,
``IDX[name]`` is the position), Integers in the list ``self.i`` (``IIDX``), Booleans in ``self.b``
(``BIDX``), Strings in ``self.s`` (``SIDX``). ``get_*``/``set_*`` work on them through a
valueReference table (valueReference = position in VARIABLES) cached per list of references.

How pythonfmu 0.7.0 reports errors (read from its C++ wrapper ``PySlaveInstance.cpp``/``fmi2.cpp``
and checked against the shipped ``libpythonfmu-export.so`` with fmpy 0.3.32):

* ``do_step`` returning False -> ``fmi2DoStep`` returns **fmi2Discard**, ``fmi2LastSuccessfulTime``
  is the start of the failed step and ``fmi2GetBooleanStatus(fmi2Terminated)`` becomes true. The
  instance stays usable. This is the only non-OK, non-fatal status Python code can produce.
* Any Python exception escaping a method called by the wrapper (``do_step``, ``set_real``,
  ``exit_initialization_mode``, ...) -> ``handle_py_exception`` -> **fmi2Fatal**, logged as
  ``"Fatal py exception encountered: [doStep] PyObject_CallMethod\n" + repr(exception)``.
  **fmi2Error is unreachable from Python** (only non-Python C++ exceptions map to it).
  Pitfalls: (1) before throwing, the wrapper DECREFs the instance, its class and its log queue,
  yet keeps using them and DECREFs them again in ``fmi2FreeInstance``: the refcounts end one too
  low (observed: the instance is never collected; a dangling log queue is a crash waiting to
  happen). :meth:`SpecSlave._to_wrapper` adds one reference to each before raising
  (``sins_compat.pythonfmu_wrapper.keep_alive_for_fatal_path``), after which the instance is freed
  normally. (2) Messages queued with ``self.log`` in the same call are flushed
  while the exception is pending, which wipes it (the fatal text then reads "unknown error"), so
  the fatal path puts the whole message into the exception and logs nothing itself.
* ``self.log(msg, status)`` messages are queued and flushed to the FMI logger callback after each
  call, **only if the FMU was instantiated with loggingOn=True** (pythonfmu drops every message,
  errors included, otherwise). The message is passed as the printf *format* argument, so '%' is
  escaped as '%%' here.
* fmpy's ``FMU2Slave`` raises ``FMICallException`` (attribute ``status``) for any status >
  fmi2Warning; the text only arrives through the logger callback
  (``instantiate(callbacks=..., loggingOn=True)`` or ``simulate_fmu(debug_logging=True, logger=...)``).
  But ``fmpy.simulate_fmu`` treats fmi2Discard + fmi2Terminated as a normal early end: it returns
  the result up to the failed step **without raising** (set ``STEP_ERRORS_FATAL = True`` if that
  matters more than keeping the instance usable).

Hence: a failing step (non-finite input, exception in on_step, non-finite output) logs the message
at fmi2Error status and returns **fmi2Discard**; invalid parameters, errors in on_initialize,
refused sets and type mismatches give **fmi2Fatal** with the message in the fatal log line; the
host process survives both and can still call ``fmi2Terminate``/``fmi2FreeInstance``.
``last_error`` always holds the latest message.
"""

from __future__ import annotations

import math
import traceback
import weakref
from abc import abstractmethod
from functools import partial
from struct import pack_into
from typing import Optional
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import DefaultExperiment, Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability

from sins_compat import pythonfmu_wrapper

from .state import FmuStateMixin
from .step_arguments import StepArgumentsMixin
from .units import DISPLAY_UNITS, unit_exponents
from .variables import PYFMU_TYPES, STORE, TYPES, param_problem


def _selector(idx: list):
    """A slice when the indices are contiguous (a cheap view), else an index array."""
    if not idx:
        return slice(0, 0)
    if idx == list(range(idx[0], idx[0] + len(idx))):
        return slice(idx[0], idx[0] + len(idx))
    return np.array(idx, dtype=np.intp)


def _get_via(ref, name):
    return ref().value(name)


def _set_via(ref, name, value):
    ref()._set_value(name, value)


def _esc(msg: str) -> str:
    return msg.replace("%", "%%")  # the FMI logger treats the message as a printf format


class FmuError(Exception):
    """Raised towards the pythonfmu wrapper; repr() is the plain message because the wrapper logs
    ``repr(exception)``."""

    def __repr__(self):
        return _esc(str(self))


class FmuTypeError(FmuError, TypeError):
    """A get/set with a valueReference of another type."""


class SpecSlave(FmuStateMixin, StepArgumentsMixin, Fmi2Slave):
    """Base class of the sins-fmu slaves (see the module docstring)."""

    DESCRIPTION: str = ""
    DEFAULT_EXPERIMENT: Optional[dict] = None  # dict(start=, stop=, step=, tolerance=)
    VARIABLES: tuple = ()
    UNITS: dict = {}          # extra unit definitions, merged over the module table
    DISPLAY_UNITS: dict = {}  # extra display units, merged over the module table
    #: False: a failed step returns fmi2Discard (instance stays usable; fmpy.simulate_fmu then
    #: silently ends the run early!). True: fmi2Fatal, which every master reports as a failure.
    STEP_ERRORS_FATAL: bool = False
    #: True: on_step vouches for its outputs -- it returns True after writing only finite values,
    #: or raises before writing any (its kernels check them where that is cheap) -- so do_step
    #: neither backs up nor scans the outputs. False: do_step checks them after every step.
    CHECKED_OUTPUTS: bool = False
    #: FMU state (fmi2Get/SetFMUstate, fmi2(De)SerializeFMUstate): the instance attributes that hold
    #: the slave's *whole* internal state beyond the variable stores, e.g. ``("core",)``; they are
    #: deep-copied (serialized: fmu_adapter.state_codec) together with the stores in one go, so
    #: objects shared between them stay shared. None (the default): not declared,
    #: canGetAndSetFMUstate="false".
    STATE_ATTRS: Optional[tuple] = None
    #: the slave script (pythonfmu's entry module) that exposes this class, when the class itself
    #: lives in a model module of its own; names the class in FMU states (default: its module)
    SLAVE_MODULE: Optional[str] = None

    IDX: dict = {}
    IIDX: dict = {}
    BIDX: dict = {}
    SIDX: dict = {}

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        # pythonfmu 0.7.0 (findClass in PySlaveInstance.cpp) re-executes the slave script on
        # every fmi2Instantiate with a fresh locals dict, only to find the class name, and leaks
        # that copy of the class (its MRO list is never released): ~45 kB per instantiation.
        # The sins-fmu slave scripts are thin and define no class then (reexecuted_by_pythonfmu).
        # For a script that does define its class (test stubs, other slaves), the class it
        # instantiates is the module's own: a copy defined in such a re-execution
        # (module-level frame whose locals are not its globals) shares the original's data
        # (VARIABLES, compiled tables) instead of holding new ones; it stays usable for module
        # code after the class statement, and its functions keep the references to the module
        # dict that balance findClass's extra Py_DECREF of it.
        original = pythonfmu_wrapper.original_during_reexecution(cls.__name__, stacklevel=1)
        if isinstance(original, type) and issubclass(original, SpecSlave) and "_VR" in vars(original):
            for name, value in list(vars(original).items()):
                if not (name.startswith("__") or callable(value)
                        or isinstance(value, (staticmethod, classmethod, property))):
                    setattr(cls, name, value)
            cls._REEXEC_COPY = True
            return
        cls._compile_spec()

    @classmethod
    def _compile_spec(cls):
        """Per-class tables, computed once: indices, start values, valueReference map, caches."""
        spec, idx = {}, {t: {} for t in TYPES}
        cls._VR = []  # valueReference -> (type, index in its store, Var)
        for var in cls.VARIABLES:
            if var.name in spec:
                raise ValueError(f"{cls.__name__}: duplicate variable {var.name!r}")
            spec[var.name] = var
            k = len(idx[var.type])
            idx[var.type][var.name] = k
            cls._VR.append((var.type, k, var))
            if var.unit:
                unit_exponents(var.unit, cls.UNITS)  # fail at class definition, not at build
            if var.display_unit:
                du = {**DISPLAY_UNITS, **cls.DISPLAY_UNITS}.get(var.display_unit)
                if du is None or du[0] != var.unit:
                    raise ValueError(f"{cls.__name__}.{var.name}: display unit {var.display_unit!r} "
                                     f"is not defined for unit {var.unit!r}; add it to DISPLAY_UNITS")
        cls._SPEC = spec
        cls._VR_OF = {v.name: vr for vr, v in enumerate(cls.VARIABLES)}
        cls.IDX, cls.IIDX, cls.BIDX, cls.SIDX = (idx[t] for t in TYPES)
        reals = [v for v in cls.VARIABLES if v.type == "Real"]
        cls._R0 = np.array([v.start for v in reals], dtype=np.float64)
        cls._I0 = [v.start for v in cls.VARIABLES if v.type == "Integer"]
        cls._B0 = [v.start for v in cls.VARIABLES if v.type == "Boolean"]
        cls._S0 = [v.start for v in cls.VARIABLES if v.type == "String"]
        ins = [k for k, v in enumerate(reals) if v.causality == "input"]
        outs = [k for k, v in enumerate(reals) if v.causality == "output"]
        cls._IN, cls._IN_NAMES = _selector(ins), [reals[k].name for k in ins]
        cls._OUT, cls._OUT_NAMES = _selector(outs), [reals[k].name for k in outs]
        # caches: tuple(vrs) -> indices; set caches are separate before/after initialization
        cls._GET = {t: {} for t in TYPES}
        cls._SET = {t: ({}, {}) for t in TYPES}

    @classmethod
    def span(cls, first: str, last: str) -> slice:
        """Slice of ``self.r`` from Real ``first`` to ``last`` inclusive (declared contiguously)."""
        a, b = cls.IDX[first], cls.IDX[last]
        if b < a:
            raise ValueError(f"{last!r} is declared before {first!r}")
        return slice(a, b + 1)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        cls = type(self)
        pythonfmu_wrapper.release_leaked_path_entry()  # pythonfmu's sys.path entry of this instantiation
        self.description = cls.DESCRIPTION or None
        if cls.DEFAULT_EXPERIMENT:
            d = cls.DEFAULT_EXPERIMENT
            self.default_experiment = DefaultExperiment(
                d.get("start"), d.get("stop"), d.get("step"), d.get("tolerance"))
        self.r = cls._R0.copy()
        # byte and float64 views of the Real store for get/set of contiguous runs (struct and
        # memoryview copies are ~2x quicker than numpy's for a dozen values); the store is only
        # ever written in place (FMU-state restores too), so the views stay valid
        self._r_bytes, self._r_f64 = memoryview(self.r).cast("B"), memoryview(self.r)
        self._get_memo = self._set_memo = (None,)   # the last references: (vrs, ...)
        self.i = list(cls._I0)
        self.b = list(cls._B0)
        self.s = list(cls._S0)
        self.last_error = ""
        self.start_time, self.stop_time, self.tolerance = 0.0, None, None
        self._initialized = False
        self._step_failed = ""  # latched on_step failure: internal state may be inconsistent
        self._inputs_suspect = True  # an input may be non-finite: do_step checks them (set_real's hint)
        self._in_hook = False   # inside on_initialize/on_step (not directly called by the wrapper)
        self._note_build()      # the build id of serialized FMU states (fmu_adapter.state)
        self._max_h = cls.MAX_STEP_S   # the largest step accepted (_step_limit, after initialization)
        # pythonfmu's variable objects reach the instance through a weak reference: with bound
        # methods they would form a reference cycle per variable, and a freed instance would
        # wait for the cyclic GC (in a C host: RSS grew by ~1 MB per 20 cycles of three FMUs)
        me = weakref.ref(self)
        for vr, var in enumerate(cls.VARIABLES):
            sv = PYFMU_TYPES[var.type](
                var.name,
                causality=Fmi2Causality[var.causality],
                variability=Fmi2Variability[var.variability],
                initial=Fmi2Initial[var.initial] if var.initial else None,
                description=var.description or None,
                getter=partial(_get_via, me, var.name),
                setter=partial(_set_via, me, var.name),
            )
            self.register_variable(sv, nested=False)
            assert sv.value_reference == vr

    # ---- values by name ------------------------------------------------------------------------
    def value(self, name: str):
        """Current value of any variable (Python float/int/bool/str)."""
        typ, k, _ = self._VR[self._VR_OF[name]]
        v = getattr(self, STORE[typ])[k]
        return float(v) if typ == "Real" else v

    def _set_value(self, name: str, value):
        typ, k, _ = self._VR[self._VR_OF[name]]
        getattr(self, STORE[typ])[k] = value

    # ---- error plumbing ------------------------------------------------------------------------
    def _prefix(self) -> str:
        return f"{type(self).__name__} '{self.instance_name}'"

    def _fail(self, msg: str, kind=FmuError):
        """Raise ``kind`` with the message prefixed by class and instance name."""
        self.last_error = f"{self._prefix()}: {msg}"
        raise kind(self.last_error)

    def _to_wrapper(self, e: Exception, where: str = ""):
        """Raise ``e`` out of an FMI entry point (-> fmi2Fatal) as an FmuError carrying the whole
        message, first adding the references the wrapper will wrongly drop (module docstring)."""
        if not isinstance(e, FmuError):
            detail = str(e) if isinstance(e, ValueError) else self._describe(e)
            e = FmuError(f"{self._prefix()}: {where}{detail}")
        self.last_error = str(e)
        if not self._in_hook:  # nested in on_step: do_step handles it
            pythonfmu_wrapper.keep_alive_for_fatal_path(self)
        raise e

    def _step_error(self, msg: str) -> bool:
        """Log at fmi2Error and make fmi2DoStep return fmi2Discard (or raise: STEP_ERRORS_FATAL)."""
        if self.STEP_ERRORS_FATAL:
            self._fail(msg)
        self.last_error = f"{self._prefix()}: {msg}"
        self.log(_esc(self.last_error), Fmi2Status.error)
        return False

    def _nonfinite(self, sel, names) -> list:
        """[(name, value)] of non-finite entries of ``self.r[sel]`` (the per-step check is one
        sum in _do_step; this names the culprits)."""
        v = self.r[sel]
        return [(names[k], float(v[k])) for k in np.flatnonzero(~np.isfinite(v))]

    @staticmethod
    def _describe(e: BaseException) -> str:
        tb = traceback.extract_tb(e.__traceback__)
        where = f" (at {tb[-1].filename}:{tb[-1].lineno} in {tb[-1].name})" if tb else ""
        return f"{type(e).__name__}: {e}{where}"

    # ---- FMI entry points ----------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time, self.stop_time, self.tolerance = start_time, stop_time, tolerance

    def exit_initialization_mode(self):
        try:
            problems = [p for var in self.VARIABLES if var.causality == "parameter"
                        for p in [param_problem(var, self.value(var.name))] if p]
            if problems:
                raise ValueError("invalid parameter value(s): " + "; ".join(problems))
            self._in_hook = True
            try:
                self.on_initialize()
            finally:
                self._in_hook = False
            bad = self._nonfinite(self._OUT, self._OUT_NAMES)
            if bad:
                raise ValueError("on_initialize left non-finite outputs: "
                                 + ", ".join(f"{n} = {v!r}" for n, v in bad))
        except Exception as e:  # ValueError: a message for the user; anything else: say where
            self._to_wrapper(e, "exitInitializationMode: ")
        self._initialized = True
        self._set_memo = (None,)  # what may be set has changed
        self._max_h = self._step_limit()

    def do_step(self, current_time, step_size):
        # the per-step path: two flags, on_step, and the output check unless on_step vouches for
        # its outputs (returns True, see on_step); everything else only when something is wrong
        try:
            if not (0.0 < step_size <= self._max_h and -math.inf < current_time < math.inf) or \
                    current_time + step_size == current_time:   # NaN fails every comparison
                return self._step_error(self._step_arguments_refused(current_time, step_size))
            if self._step_failed or self._inputs_suspect:
                refused = self._refusal(current_time)
                if refused:  # nothing was computed: the master may fix the input and retry
                    return self._step_error(refused)
            out = self._OUT
            previous = None if self.CHECKED_OUTPUTS else self.r[out].copy()
            self._in_hook = True
            try:
                vouched = self.on_step(current_time, step_size)
            except Exception as e:
                return self._step_failed_with(current_time, e, previous)
            finally:
                self._in_hook = False
            if self.CHECKED_OUTPUTS:
                if vouched is True:
                    return True
                return self._step_failed_with(current_time, RuntimeError(
                    f"on_step returned {vouched!r}: a CHECKED_OUTPUTS model must return True"), None)
            if not math.isfinite(sum(self.r[out].tolist())):  # a hint (overflow too); then exactly
                bad = self._nonfinite(out, self._OUT_NAMES)
                if bad:
                    return self._step_failed_with(current_time, FloatingPointError(
                        "non-finite output " + ", ".join(f"{n} = {v!r}" for n, v in bad)), previous)
            return True
        except Exception as e:
            if self.STEP_ERRORS_FATAL:
                self._to_wrapper(e)
            # a bug in the checks themselves: still no exception towards the wrapper
            return self._step_error(f"t = {current_time!r} s: {self._describe(e)}")

    def _refusal(self, t) -> str:
        """Why the step from ``t`` is refused ("" if it is not): an earlier failed step, or a
        non-finite input (checked only after a set that may have stored one: set_real's hint)."""
        if self._step_failed:
            return f"t = {t!r} s: refusing to step after an earlier error: {self._step_failed}"
        bad = self._nonfinite(self._IN, self._IN_NAMES)
        if bad:
            return f"t = {t!r} s: non-finite input " + ", ".join(f"{n} = {v!r}" for n, v in bad)
        self._inputs_suspect = False
        return ""

    def _step_failed_with(self, t, e: Exception, previous) -> bool:
        """Latch a failure of on_step (or of its outputs): no NaN is ever left in the outputs.
        ``previous`` = the outputs before the step, restored; None for a CHECKED_OUTPUTS model,
        which writes no output before it raises."""
        if previous is not None:
            self.r[self._OUT] = previous
        self._step_failed = f"t = {t!r} s: on_step failed: {self._describe(e)}"
        return self._step_error(self._step_failed)

    # ---- hooks ---------------------------------------------------------------------------------
    def on_initialize(self):
        """Called once in exitInitializationMode after the parameters were validated."""

    def on_restore(self):
        """Called after an FMU state of an initialized instance was restored: re-make what is
        derived from the state (views of restored arrays). The state may come from another
        instance (fmi2DeSerializeFMUstate), which never ran on_initialize."""

    @abstractmethod
    def on_step(self, t: float, h: float):
        """Advance from ``t`` to ``t + h``: read inputs from the stores, write outputs. With
        CHECKED_OUTPUTS it must return True (its outputs are finite) or raise having written none."""

    # ---- get/set -------------------------------------------------------------------------------
    def _lookup(self, typ: str, vrs, setting: bool, values=None):
        """Slow path of get/set: validate the references, cache and return their indices."""
        out, tunable = [], False
        for vr in vrs:
            if not 0 <= vr < len(self._VR):
                self._fail(f"no variable with valueReference {vr}")
            vtyp, k, var = self._VR[vr]
            if vtyp != typ:
                self._fail(f"variable {var.name!r} (valueReference {vr}) is {vtyp}, not {typ}",
                           FmuTypeError)
            if setting:
                c = var.causality
                if c in ("output", "local"):
                    self._fail(f"cannot set {c} {var.name!r}")
                if c == "parameter" and self._initialized:
                    if var.variability != "tunable":
                        self._fail(f"cannot set parameter {var.name!r} after initialization "
                                    f"(variability {var.variability})")
                    tunable = True
            out.append(k)
        if tunable:  # tunable parameters are validated on every set, so never cached
            for vr, value in zip(vrs, values):
                var = self._VR[vr][2]
                problem = var.causality == "parameter" and param_problem(var, value)
                if problem:
                    self._fail(f"invalid parameter value: {problem}")
        idx = _selector(out) if typ == "Real" else out  # a slice when contiguous: cheaper copies
        cache = self._SET[typ][self._initialized] if setting else self._GET[typ]
        if not tunable and len(cache) < 1024:
            cache[tuple(vrs)] = idx
        return idx

    # The public get/set are entry points called by the wrapper: exceptions leave via _to_wrapper.
    # try costs nothing in Python >= 3.11 unless something is raised.
    def get_real(self, vrs):
        try:
            memo = self._get_memo       # a master asks for the same references every step
            if vrs != memo[0]:
                memo = self._real_memo(vrs, False)
            if memo[1]:
                return self._r_f64[memo[2]].tolist()  # the wrapper needs a list of Python floats
            return self.r[memo[2]].tolist()
        except Exception as e:
            self._to_wrapper(e)

    def set_real(self, vrs, values):
        try:
            memo = self._set_memo
            if vrs != memo[0]:
                memo = self._real_memo(vrs, True, values)
            if memo[1]:
                pack_into(memo[3], self._r_bytes, memo[4], *values)
            else:
                self.r[memo[2]] = values
            if not math.isfinite(sum(values)):  # a hint (overflow too): do_step checks exactly
                self._inputs_suspect = True
        except Exception as e:
            self._to_wrapper(e)

    def _real_memo(self, vrs, setting: bool, values=None) -> tuple:
        """``(vrs, contiguous, selector, struct format, byte offset)`` of Real references, kept
        as the last get (set) when the references may be cached (not tunable parameters)."""
        cache = self._SET["Real"][self._initialized] if setting else self._GET["Real"]
        key = tuple(vrs)
        sel = cache.get(key)
        if sel is None:
            sel = self._lookup("Real", vrs, setting, values)
        contiguous = isinstance(sel, slice)
        n = sel.stop - sel.start if contiguous else 0
        memo = (list(vrs), contiguous, sel, f"={n}d", 8 * sel.start if contiguous else 0)
        if key in cache:
            if setting:
                self._set_memo = memo
            else:
                self._get_memo = memo
        return memo

    def _get_list(self, typ, store, vrs):
        try:
            idx = self._GET[typ].get(tuple(vrs))
            if idx is None:
                idx = self._lookup(typ, vrs, False)
            return [store[k] for k in idx]
        except Exception as e:
            self._to_wrapper(e)

    def _set_list(self, typ, store, conv, vrs, values):
        try:
            idx = self._SET[typ][self._initialized].get(tuple(vrs))
            if idx is None:
                idx = self._lookup(typ, vrs, True, values)
            for k, v in zip(idx, values):
                store[k] = conv(v)
        except Exception as e:
            self._to_wrapper(e)

    def get_integer(self, vrs):
        return self._get_list("Integer", self.i, vrs)

    def get_boolean(self, vrs):
        return self._get_list("Boolean", self.b, vrs)

    def get_string(self, vrs):
        return self._get_list("String", self.s, vrs)

    def set_integer(self, vrs, values):
        self._set_list("Integer", self.i, int, vrs, values)

    def set_boolean(self, vrs, values):
        self._set_list("Boolean", self.b, bool, vrs, values)

    def set_string(self, vrs, values):
        self._set_list("String", self.s, str, vrs, values)

    # ---- modelDescription.xml ------------------------------------------------------------------
    _ORDER = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions", "LogCategories",
              "DefaultExperiment", "VendorAnnotations", "ModelVariables", "ModelStructure")

    def to_xml(self, model_options: Optional[dict] = None) -> Element:
        """pythonfmu's XML plus units, ranges, descriptions, a complete ModelStructure and the
        element order of the FMI 2.0 schema."""
        root = super().to_xml(model_options or {})
        cosim = root.find("CoSimulation")
        state = "false" if self.STATE_ATTRS is None else "true"
        cosim.set("canGetAndSetFMUstate", state)
        cosim.set("canSerializeFMUstate", state)

        used_units = set()
        for sv in root.find("ModelVariables"):
            var = self._SPEC[sv.get("name")]
            text = var.description
            if var.choices:
                text = f"{text} (one of: {', '.join(var.choices)})".strip()
            sv.set("description", text)
            sv.set("variability", var.variability)
            if var.initial:
                sv.set("initial", var.initial)
            elif "initial" in sv.attrib:
                del sv.attrib["initial"]
            el = sv[0]
            if var.type == "Real":
                if "start" in el.attrib:
                    el.set("start", repr(self.value(var.name)))  # repr round-trips, .16g does not
                if var.unit:
                    el.set("unit", var.unit)
                    used_units.add(var.unit)
                if var.display_unit:
                    el.set("displayUnit", var.display_unit)
            fmt = repr if var.type == "Real" else str
            conv = float if var.type == "Real" else int
            if var.min is not None:
                el.set("min", fmt(conv(var.min)))
            if var.max is not None:
                el.set("max", fmt(conv(var.max)))

        if used_units:
            display = {**DISPLAY_UNITS, **self.DISPLAY_UNITS}
            defs = SubElement(root, "UnitDefinitions")
            for unit in sorted(used_units):
                u = SubElement(defs, "Unit", name=unit)
                exps = unit_exponents(unit, self.UNITS)
                if exps is not None:
                    SubElement(u, "BaseUnit", {b: str(e) for b, e in exps.items()})
                for name, (du_unit, factor) in sorted(display.items()):
                    if du_unit == unit:
                        SubElement(u, "DisplayUnit", name=name, factor=repr(float(factor)))

        # ModelStructure: every output in Outputs; outputs with initial calculated/approx in
        # InitialUnknowns. No "dependencies" attribute = depends on all knowns (an empty one
        # would mean "depends on nothing").
        old = root.find("ModelStructure")
        if old is not None:
            root.remove(old)
        structure = SubElement(root, "ModelStructure")
        outputs = [(k + 1, v) for k, v in enumerate(self.VARIABLES) if v.causality == "output"]
        if outputs:
            node = SubElement(structure, "Outputs")
            for index, _ in outputs:
                SubElement(node, "Unknown", index=str(index))
            initial = [index for index, v in outputs if v.initial in ("calculated", "approx")]
            if initial:
                node = SubElement(structure, "InitialUnknowns")
                for index in initial:
                    SubElement(node, "Unknown", index=str(index))

        root[:] = sorted(root, key=lambda e: self._ORDER.index(e.tag))
        return root
