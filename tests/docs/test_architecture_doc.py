"""docs/architecture.md's import rules are the sources' imports: every import between the
project's packages (sins_fmu by subpackage) is listed in the document's ``allowed`` block."""

import ast
import re
from collections import defaultdict

from repo_paths import ROOT, SRC

OURS = ("sins_core", "sins_compat", "fmu_adapter", "imu_fmu", "ins_fmu", "trajectory_fmu", "sins_fmu")
BASE = ("exceptions", "fileio", "locations", "progress", "tempdirs")


def _unit(module: str) -> str:
    parts = module.split(".")
    if parts[0] == "sins_fmu" and len(parts) > 1:
        return "sins_fmu.base" if parts[1] in BASE else f"sins_fmu.{parts[1]}"
    return parts[0]


def _imports() -> dict:
    edges = defaultdict(set)
    for f in SRC.rglob("*.py"):
        rel = f.relative_to(SRC).with_suffix("")
        name = ".".join(rel.parts).removesuffix(".__init__")
        package = name if f.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    targets = [".".join(base + [node.module])] if node.module else \
                        [".".join(base + [a.name]) for a in node.names]
                else:
                    targets = [node.module]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            for t in targets:
                if t.split(".")[0] in OURS and _unit(t) != _unit(name):
                    edges[_unit(name)].add(_unit(t))
    return edges


def _allowed() -> dict:
    text = (ROOT / "docs" / "architecture.md").read_text()
    block = re.search(r"```allowed\n(.*?)```", text, re.S)
    assert block, "docs/architecture.md has no allowed block"
    rules = {}
    for line in block.group(1).strip().splitlines():
        src, _, dst = line.partition("->")
        rules[src.strip()] = {d.strip() for d in dst.split(",") if d.strip()}
    return rules


def test_every_import_between_packages_is_allowed_by_the_document():
    allowed = _allowed()
    extra = {src: sorted(dst - allowed.get(src, set())) for src, dst in _imports().items()
             if dst - allowed.get(src, set())}
    assert not extra, f"imports not in docs/architecture.md: {extra}"


def test_the_rules_have_no_cycle():
    allowed = _allowed()
    state = {}

    def visit(n, path):
        assert state.get(n) != "open", f"cycle: {' -> '.join(path + [n])}"
        if state.get(n) == "done":
            return
        state[n] = "open"
        for m in allowed.get(n, ()):
            visit(m, path + [n])
        state[n] = "done"

    for n in allowed:
        visit(n, [])
