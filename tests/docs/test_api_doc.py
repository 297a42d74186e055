"""The public API: exported from sins_fmu, documented in docs/api.md from its docstrings (the
page and the docstrings cannot drift), and light to import."""

from __future__ import annotations

import importlib.util
import inspect
import subprocess
import sys

import sins_fmu
from repo_paths import ROOT
from sins_fmu import api


def _tool():
    spec = importlib.util.spec_from_file_location("api_doc", ROOT / "tools" / "api_doc.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_api_page_is_the_docstrings():
    tool = _tool()
    assert (ROOT / "docs" / "api.md").read_text() == tool.render(), "run python tools/api_doc.py"


def test_every_exported_function_has_a_numpydoc_docstring():
    for name in api.__all__:
        fn = getattr(sins_fmu, name)
        doc = inspect.getdoc(fn)
        assert "Parameters\n----------" in doc and "Returns\n-------" in doc, name
        documented = {p.strip() for line in doc.split("Parameters\n----------")[1].split("Returns")[0].splitlines()
                      if line and not line.startswith(" ") for p in line.split(":")[0].split(",")}
        params = set(inspect.signature(fn).parameters)
        assert params == documented, (name, params ^ documented)
    assert sins_fmu.Run.__name__ == "Run" and "Run" in sins_fmu.__all__


def test_importing_the_package_is_light():
    code = ("import sys, sins_fmu; heavy = [m for m in ('numba', 'scipy', 'dask', 'matplotlib', 'fmpy', "
            "'sins_core') if m in sys.modules]; print(heavy)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr
