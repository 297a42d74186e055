"""The one place that depends on pythonfmu's and numba's internals, with the versions it was written for.

sins-fmu works around defects of pythonfmu 0.7.0 (its C++ wrapper's reference counting, its
library's exit-time use-after-free) and uses a private hook of numba's on-disk cache. A dependency
bump can turn any of these into silent heap corruption, so each workaround is a named function of
this package that first checks the installed version against :data:`versions.REQUIREMENTS` (the
pins of pyproject.toml) and refuses any other with a one-line :class:`versions.UnsupportedVersion`
naming the version found, the one expected and the workaround:

* :mod:`sins_compat.pythonfmu_binary` (build time): the ``ret`` patch of pythonfmu's Linux library,
  its name beside the C bootstrap and what the bootstrap relies on of it;
* :mod:`sins_compat.pythonfmu_wrapper` (inside an FMU): the slave-script re-execution, the extra
  Py_DECREFs of the fatal path and the leaked ``sys.path`` entry;
* :mod:`sins_compat.numba_cache` (``sins_core.jit``): the content-keyed kernel cache;
* :mod:`sins_compat.pythonfmu_messages` (the master): pythonfmu's text around an FMU's fatal
  message, taken off for a one-line error (no pythonfmu import).

Dependency direction: a leaf. It imports nothing of sins-fmu; ``sins_core.jit``,
``fmu_adapter.base``/``bundle`` and ``sins_fmu.fmubuild.build`` import it, and nothing else reaches into
pythonfmu's or numba's internals. It is bundled into every FMU next to ``sins_core`` and
``fmu_adapter``. This ``__init__`` imports no submodule: ``sins_core`` (no FMI) imports only
``numba_cache``, which must not pull in pythonfmu.
"""
