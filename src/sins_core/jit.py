"""Optional compilation of the per-step kernels with numba.

``njit`` compiles a function with numba (``nopython``, ``cache=True``, no ``fastmath``: the
compiled kernel does the same IEEE double operations as the Python source) when numba is
importable and not disabled; otherwise it returns the function unchanged, so the same code runs
as plain Python, only slower. Disable compilation with the environment variable
``SINS_CORE_JIT=0`` (or numba's own ``NUMBA_DISABLE_JIT=1``); ``ENABLED`` says which one runs.

Compiled kernels are cached on disk keyed by the *content* of their source file, not its path:
every FMU carries its own copy of sins_core, extracted to a new temporary folder by each host, and
numba's default (path-keyed) cache would recompile in every process. The cache lives in
``$SINS_CORE_CACHE_DIR``, else ``$NUMBA_CACHE_DIR``, else the user cache folder
(``~/.cache/sins-fmu/numba`` on Linux); if it is not writable numba falls back to its own rules.
"""
import hashlib
import os

ENABLED = os.environ.get("SINS_CORE_JIT", "1").strip().lower() not in ("0", "false", "no", "off")
if ENABLED:
    try:
        import numba
    except ImportError:            # numba is a dependency, but a foreign host may lack it
        ENABLED = False
    else:
        ENABLED = not numba.config.DISABLE_JIT


def _cache_root():
    for var in ("SINS_CORE_CACHE_DIR", "NUMBA_CACHE_DIR"):
        if os.environ.get(var):
            return os.environ[var]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "sins-fmu", "numba")


def _install_content_locator():
    from numba.core import caching

    class ContentCacheLocator(caching.UserWideCacheLocator):
        """Cache folder named by the source file's name and content hash (sins_core files only)."""

        def __init__(self, py_func, py_file):
            super().__init__(py_func, py_file)
            with open(py_file, "rb") as f:
                digest = hashlib.sha256(f.read()).hexdigest()[:20]
            self._cache_path = os.path.join(_cache_root(), f"{os.path.basename(py_file)}-{digest}")

        @classmethod
        def from_function(cls, py_func, py_file):
            if os.path.basename(os.path.dirname(os.path.abspath(py_file))) != "sins_core":
                return None
            return super().from_function(py_func, py_file)

    classes = caching.CacheImpl._locator_classes
    if not any(c.__name__ == "ContentCacheLocator" for c in classes):
        classes.insert(0, ContentCacheLocator)


if ENABLED:
    _install_content_locator()


def njit(fn=None, **options):
    """``numba.njit(cache=True, **options)`` when compilation is enabled, else ``fn`` itself;
    as ``@njit`` or ``@njit(inline="always")``."""
    if fn is None:
        return lambda f: njit(f, **options)
    if not ENABLED:
        return fn
    return numba.njit(cache=True, **options)(fn)
