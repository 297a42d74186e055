"""Inside an FMU: workarounds for the reference-count errors of pythonfmu 0.7.0's C++ wrapper.

Read from pythonfmu 0.7.0's ``PySlaveInstance.cpp`` and checked against the shipped
``libpythonfmu-export.so``:

* ``findClass`` runs on every fmi2Instantiate: it imports the slave module, then executes the
  script's text *again* (``Py_CompileString(text, moduleName)``, the module dict as globals, a
  fresh dict as locals), takes the type with the deepest MRO among the locals, leaks that MRO list
  and the reprs of its entries, looks the class up in the module by that type's name and
  ``Py_DECREF``\\ s the module dict, which it only borrowed (:func:`answer_reexecution`);
* ``handle_py_exception`` (any Python exception escaping a call) drops the references to the
  instance, its class and its log queue, yet the wrapper keeps using them and drops them again in
  ``fmi2FreeInstance`` (:func:`keep_alive_for_fatal_path`);
* the constructor inserts the resources folder at ``sys.path[0]`` as a new str it never releases
  (``PyList_Insert(path, 0, PyUnicode_FromString(...))``) (:func:`release_leaked_path_entry`);
* ``DeSerializeFMUstate`` calls the *class* attribute ``_fmu_state_from_bytes`` and keeps whatever
  it returns as the fmi2FMUstate; an exception takes the fatal path above, which a class-level
  hook cannot balance (it has no instance), and Python code cannot make fmi2Error at all. A
  refused state is therefore returned as a str (:func:`refused_state`), which the C bootstrap of
  sins-fmu FMUs recognises and turns into fmi2Error with the text logged
  (sins_fmu/fmubuild/bootstrap/fmu_bootstrap.c, fmi2DeSerializeFMUstate).

Each balancing function changes reference counts by hand, which is only right for exactly the
wrapper whose errors it balances, so it refuses any pythonfmu but 0.7.0. :func:`require_wrapper`
is called when a sins-fmu slave script is imported (fmu_adapter.bundle.check_bundle), i.e. in the
first fmi2Instantiate and in the FMU builder: another version fails the instantiation (fmi2Fatal,
the message logged) or the build, before any reference count was touched. The wrapper binary in
an FMU is the build-time pythonfmu's, which the build checks (:mod:`sins_compat.pythonfmu_binary`);
the run-time check reads the pythonfmu package the wrapper calls into, which must match it.

This module imports pythonfmu; ``sins_core`` never imports it.
"""
from __future__ import annotations

import ctypes
import sys
import threading
from pathlib import Path
from typing import Optional

from pythonfmu import Fmi2Slave

from . import versions

REEXECUTION = ("pythonfmu 0.7.0's re-execution of the slave script in findClass (an extra "
               "Py_DECREF of the module dict)")
FATAL_PATH = ("pythonfmu 0.7.0's fatal path (handle_py_exception drops the instance, its class "
              "and its log queue once too often)")
PATH_LEAK = "pythonfmu 0.7.0's leaked sys.path entry (one str per fmi2Instantiate)"
STATE_REFUSAL = ("pythonfmu 0.7.0's fmi2DeSerializeFMUstate (the hook's return value becomes the "
                 "fmi2FMUstate; an exception is fmi2Fatal on a path that drops references)")
WRAPPER = ("pythonfmu 0.7.0's reference-count errors (the re-execution of the slave script in "
           "findClass, the fatal path's extra Py_DECREFs, the leaked sys.path entry)")

try:  # the C API through ctypes: adding or dropping exactly the references the wrapper gets wrong
    _incref = ctypes.PYFUNCTYPE(None, ctypes.py_object)(("Py_IncRef", ctypes.pythonapi))
    _decref = ctypes.PYFUNCTYPE(None, ctypes.py_object)(("Py_DecRef", ctypes.pythonapi))
except Exception:  # pragma: no cover - embedded interpreter without exported symbols
    _incref = _decref = None

_REEXEC_REFS: list = []   # without Py_IncRef: the module dicts findClass over-releases, held here
#: thread -> the str pythonfmu inserted at sys.path[0] in the fmi2Instantiate running on it
_INSERTED_PATH: dict = {}


def require_wrapper() -> None:
    """Refuse (:class:`~sins_compat.versions.UnsupportedVersion`) unless pythonfmu 0.7.0 is
    installed; called at slave import, before any workaround of this module runs."""
    versions.require("pythonfmu", WRAPPER)


def answer_reexecution(module_globals: dict, module_locals: dict, stacklevel: int = 1) -> bool:
    """True if pythonfmu's findClass is re-executing the slave script whose module-level code is
    the frame ``stacklevel`` (1: the caller, 2: its caller); then that re-execution is made harmless.

    Recognised by its fingerprint: locals that are not the globals, globals that are the dict of
    ``sys.modules[__name__]``, and code compiled under the file name ``__name__``; anything else
    (the import, the FMU builder's exec_module) returns False and changes nothing. On the
    re-execution, the model class (the Fmi2Slave subclass with the deepest MRO, as findClass and
    pythonfmu's builder pick it) is bound in the module under the name ``""`` -- with no type in
    the locals, that is the name findClass looks up, so it leaks no MRO list -- and the module dict
    gets the reference findClass is about to take away. The ``sys.path`` entry pythonfmu inserted
    just before is noted for :func:`release_leaked_path_entry`.

    Not version-checked here: a re-execution follows the import, where :func:`require_wrapper`
    already refused another pythonfmu, and raising inside findClass's PyEval_EvalCode would leave
    it calling on with an exception set.
    """
    name = module_globals.get("__name__")
    module = sys.modules.get(name) if isinstance(name, str) else None
    if (module_locals is module_globals or module is None or vars(module) is not module_globals
            or sys._getframe(stacklevel).f_code.co_filename != name):
        return False
    if "" not in module_globals:
        found = [v for v in module_globals.values()
                 if isinstance(v, type) and issubclass(v, Fmi2Slave)
                 and not getattr(v, "__abstractmethods__", None)]
        if found:
            module_globals[""] = max(found, key=lambda c: len(c.__mro__))
    if _incref is not None:
        _incref(module_globals)
    else:  # pragma: no cover
        _REEXEC_REFS.append(module_globals)
    if sys.path and isinstance(sys.path[0], str):
        _INSERTED_PATH[threading.get_ident()] = sys.path[0]
    return True


def refused_state(message: str) -> str:
    """What ``_fmu_state_from_bytes`` returns instead of a state it refuses (module docstring):
    a str, never a state, so fmi2SetFMUstate refuses it too where no bootstrap maps it (the
    fallback build with pythonfmu's own binary: fmi2Fatal there). Changes no reference count and
    raises nothing, so it needs no version check (a class-level hook must not raise)."""
    return str(message)


def original_during_reexecution(name: str, stacklevel: int = 1) -> Optional[object]:
    """While findClass re-executes a slave script that defines its class ``name`` (the nearest
    module-level frame from ``stacklevel`` on (1: the caller) has locals that are not its globals): the object the
    module bound to ``name`` at import, else None. Frames between (e.g. ABCMeta.__new__) are
    skipped. Changes no reference count, so it needs no version check."""
    frame = sys._getframe(stacklevel)
    while frame is not None and frame.f_code.co_name != "<module>":
        frame = frame.f_back
    if frame is None or frame.f_locals is frame.f_globals:
        return None
    return frame.f_globals.get(name)


def keep_alive_for_fatal_path(instance) -> None:
    """Add the references the wrapper's fatal path will wrongly drop: call right before raising
    out of a method the wrapper called (then the instance is freed normally by fmi2FreeInstance).
    Refuses another pythonfmu (the exception raised instead also becomes fmi2Fatal, naming it)."""
    versions.require("pythonfmu", FATAL_PATH)
    if _incref is not None:
        for obj in (instance, type(instance), instance.log_queue):
            _incref(obj)


def release_leaked_path_entry() -> None:
    """Undo the ``sys.path`` growth of this thread's fmi2Instantiate (call from the slave's
    ``__init__``): the str findClass's caller inserted at sys.path[0] is replaced by the older
    equal entry from further down and its leaked reference is dropped -- only if exactly that
    reference is left; then repeated entries are removed. Refuses another pythonfmu, whose
    wrapper might release the str itself later (a dropped reference too many)."""
    new = _INSERTED_PATH.pop(threading.get_ident(), None)
    if new is not None and sys.path and sys.path[0] is new and sys.path.count(new) > 1:
        versions.require("pythonfmu", PATH_LEAK)
        sys.path[0] = sys.path.pop(sys.path.index(new, 1))  # same order, the older object
        # references left: pythonfmu's leaked one, `new`, getrefcount's argument
        if _decref is not None and sys.getrefcount(new) == 3:
            _decref(new)
    del new
    while sys.path and sys.path.count(sys.path[0]) > 1:
        del sys.path[len(sys.path) - 1 - sys.path[::-1].index(sys.path[0])]


def in_fmu_resources(path: str) -> bool:
    """True if the file ``path`` sits in an extracted FMU's resources folder (pythonfmu writes
    ``slavemodule.txt``, the slave module's name, there)."""
    return (Path(path).parent / "slavemodule.txt").exists()


def importing_resources() -> Optional[str]:
    """While pythonfmu imports a slave script: the FMU's resources folder (it inserted it at
    ``sys.path[0]`` just before); None if sys.path is empty."""
    return sys.path[0] if sys.path else None
