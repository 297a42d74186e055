"""Size limits of the sources in src/: no function over 100 lines and no file over 600 lines; a
longer one is split into named steps.

A function is measured by ``ast``: ``end_lineno - lineno + 1`` of every ``FunctionDef`` and
``AsyncFunctionDef`` (methods and nested functions included, each on its own; its decorators not
counted), a file by its number of lines.
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import NamedTuple

import pytest

from repo_paths import SRC

MAX_FUNCTION_LINES = 100
MAX_FILE_LINES = 600

#: over the limits and being split by their owners, with their size now: while any is over, the
#: test is an expected failure naming them; one that grows beyond its size here fails, as does any
#: offender not listed. Drop an entry once its function is split.
BEING_SPLIT: dict = {}


class Offender(NamedTuple):
    path: str  # relative to src/
    name: str | None  # the function's qualified name; None: the file itself
    lines: int

    def __str__(self) -> str:
        what = f"{self.path}: {self.name}()" if self.name else self.path
        limit = MAX_FUNCTION_LINES if self.name else MAX_FILE_LINES
        return f"{what} {self.lines} lines (limit {limit})"


def offenders(text: str, path: str) -> list[Offender]:
    """The functions over MAX_FUNCTION_LINES of one source file, and the file if it is over
    MAX_FILE_LINES."""
    found = []
    n = len(text.splitlines())
    if n > MAX_FILE_LINES:
        found.append(Offender(path, None, n))

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                name = f"{prefix}{child.name}"
                lines = child.end_lineno - child.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    found.append(Offender(path, name, lines))
                visit(child, f"{name}.<locals>.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(ast.parse(text, filename=path), "")
    return found


def _sources() -> list[Path]:
    return sorted(p for p in SRC.rglob("*.py") if ".egg-info" not in p.as_posix())


def _function(name: str, lines: int, indent: str = "") -> str:
    """Source of a function of exactly ``lines`` lines."""
    body = [f"{indent}    x = {i}" for i in range(lines - 2)]
    return "\n".join([f"{indent}def {name}():", *body, f"{indent}    return x"]) + "\n"


def test_the_measure_finds_every_long_function_and_file():
    assert offenders(_function("ok", 100), "a.py") == []
    assert offenders(_function("long", 101), "a.py") == [Offender("a.py", "long", 101)]
    method = "class C:\n" + _function("m", 101, indent="    ")
    assert offenders(method, "b.py") == [Offender("b.py", "C.m", 101)]
    nested = "async def outer():\n" + _function("inner", 101, indent="    ")
    assert offenders(nested, "c.py") == [Offender("c.py", "outer", 102),
                                         Offender("c.py", "outer.<locals>.inner", 101)]
    decorated = "@property\n" * 5 + _function("d", 100)
    assert offenders(decorated, "d.py") == []
    assert offenders("x = 1\n" * 600, "e.py") == []
    assert offenders("x = 1\n" * 601, "e.py") == [Offender("e.py", None, 601)]
    assert "e.py 601 lines (limit 600)" == str(Offender("e.py", None, 601))


def test_no_function_over_100_lines_and_no_file_over_600_lines_in_src():
    sources = _sources()
    assert len(sources) > 50, SRC  # the sources, not an empty folder
    found = [o for p in sources for o in offenders(p.read_text(encoding="utf-8"), p.relative_to(SRC).as_posix())]
    unexpected = [o for o in found if o.lines > BEING_SPLIT.get((o.path, o.name), 0)]
    assert not unexpected, ("over the size limits, split them into named steps: "
                            + "; ".join(map(str, unexpected)))
    if found:
        pytest.xfail("still over the size limits, being split by their owners: " + "; ".join(map(str, found)))
