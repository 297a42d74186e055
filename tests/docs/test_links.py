"""Links and file paths of README.md and docs/*.md: every relative link (``[x](path#anchor)``,
images too) names a file of the repository and, into a markdown file, one of its headings (GitHub's
anchors); every repository path the prose names, in backticks or plain (``ssp/loop.ssp``,
``docs/img/x.png``, ``src/...``, ``tests/x.py::test_y``), exists. "Exists" is a file of a clean
clone (doc_blocks.repository_files), or an output of a documented command (``OUTPUTS``), or a
path of another project (``ELSEWHERE``): both lists are explicit, with the reason."""

from __future__ import annotations

import fnmatch
import posixpath
import re

import pytest
from doc_blocks import (
    anchors,
    code_spans,
    docs,
    expand_braces,
    links,
    repository_dirs,
    repository_files,
    top_level,
)

from repo_paths import ROOT

# outputs named in the docs -> the documented command that writes them
OUTPUTS = {
    "results": "every command's output folder (docs/cli.md, Output folders), make run",
    "results/*": "every command's output folder (docs/cli.md, Output folders), make run",
    "fmus": "sins-fmu build (make run, make build)",
    "fmus/*.fmu": "sins-fmu build (make run, make build)",
    "ssp/*.ssp": "sins-fmu build (make run, make build): the SSP archives; their sources are tracked",
    ".venv": "make run / make test",
    ".venv/*": "make run / make test",
    "host/build": "make host",
    "host/build/*": "make host",
}
# paths named in the docs that are another project's
ELSEWHERE = {
    "src/pythonfmu/PyState.hpp": "pythonfmu 0.7.0's source tree (docs/other_tools.md, Windows)",
}
_FIRST = {"results", "fmus", ".venv"}  # first segments of outputs, besides the repository's own
_PACKAGES = {p.name for p in (ROOT / "src").iterdir() if (p / "__init__.py").is_file()}
_PLAIN = re.compile(r"(?<![\w/.`~<-])((?:src|tests|docs|bench|tools|host|data|ssp)/[\w.*/-]*[\w*/])")


def _doc_ids():
    return [d.path for d in docs()]


def _exists(path: str) -> bool:
    """A repository file or folder (a glob matches one), an output or another project's path."""
    path = path.rstrip("/")
    if path in ELSEWHERE or any(fnmatch.fnmatchcase(path, p) for p in OUTPUTS):
        return True
    if any(c in path for c in "*?["):
        return any(fnmatch.fnmatchcase(f, path) for f in repository_files() | repository_dirs())
    return path in repository_files() or path in repository_dirs()


def _candidates(word: str) -> list:
    """The repository paths one word of the prose may name (none if it names none)."""
    word = word.strip("'\"()[],;:.").split("=")[-1]
    word = re.sub(r"<[^>/]*>", "*", word)
    if not word or word.startswith(("/", "~", "..", "./")) or "://" in word or "$" in word:
        return []
    out = []
    for path in expand_braces(word):
        first = path.split("/")[0]
        if "/" in path or "::" in path:
            if first in top_level() | _FIRST:
                out.append(path)
            elif first in _PACKAGES:
                out.append(f"src/{path}")
        elif path in top_level() and "." in path or path in ("Makefile", "LICENSE"):
            out.append(path)
    return out


def _missing(path: str) -> str | None:
    """Why ``path`` (``file::test`` too) does not exist, or None."""
    file, _, test = path.partition("::")
    if not _exists(file):
        return f"{file} does not exist"
    if test:
        name = test.split("[")[0].split("::")[-1]
        if not re.search(rf"^\s*(def|class) {re.escape(name)}\b", (ROOT / file).read_text(), re.M):
            return f"{file} has no {name}"
    return None


@pytest.mark.parametrize("doc", docs(), ids=_doc_ids())
def test_relative_links_and_their_anchors_exist(doc):
    by_path = {d.path: d for d in docs()}
    bad = []
    for line, target in links(doc):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # https:, mailto:, ...
            continue
        file, _, anchor = target.partition("#")
        path = posixpath.normpath(posixpath.join(posixpath.dirname(doc.path), file)) if file else doc.path
        if path.startswith("../") or not _exists(path):
            bad.append(f"{doc.path}:{line}: ({target}): {path} does not exist")
            continue
        if anchor and path.endswith(".md"):
            target_doc = by_path.get(path)
            known = anchors(target_doc) if target_doc else _file_anchors(path)
            if anchor not in known:
                bad.append(f"{doc.path}:{line}: ({target}): {path} has no heading #{anchor}")
    assert not bad, "\n".join(bad)


def _file_anchors(path: str) -> set:
    from doc_blocks import read_doc  # noqa: PLC0415 - a markdown file outside README.md and docs/

    return anchors(read_doc(path))


@pytest.mark.parametrize("doc", docs(), ids=_doc_ids())
def test_every_repository_path_named_exists(doc):
    bad = []
    spans = code_spans(doc)
    for line, text in spans:
        text = re.sub(r"\{[^{}]*\}", lambda m: m.group(0).replace(" ", ""), text)  # {a, b}: one word
        for word in text.split():
            for path in _candidates(word):
                why = _missing(path)
                if why:
                    bad.append(f"{doc.path}:{line}: `{text}`: {why}")
    span_free = [(n, re.sub(r"(`+).+?\1", " ", t)) for n, t in doc.prose]
    for line, text in span_free:
        text = re.sub(r"\]\([^)]*\)", "]", text)  # link targets: the other test
        for m in _PLAIN.finditer(text):
            for path in _candidates(m.group(1)):
                why = _missing(path)
                if why:
                    bad.append(f"{doc.path}:{line}: {m.group(1)}: {why}")
    assert not bad, "\n".join(bad)


def test_the_lists_name_no_repository_file():
    """An allowed output or another project's path that the repository now holds is stale."""
    stale = [p for p in ELSEWHERE if p in repository_files()]
    stale += [p for p in OUTPUTS if any(fnmatch.fnmatchcase(f, p) for f in repository_files())]
    assert not stale, stale


def test_headings_get_githubs_anchors():
    from doc_blocks import read_doc, slug  # noqa: PLC0415

    assert slug("Errors (`sins_core/errors.py`)") == "errors-sins_coreerrorspy"
    assert slug("Windows (win64): what a host needs (untested here)") == "windows-win64-what-a-host-needs-untested-here"
    assert slug("`sins-fmu imu-spec`: datasheet figures ↔ Imu parameter set") == \
        "sins-fmu-imu-spec-datasheet-figures--imu-parameter-set"
    assert anchors(read_doc("x.md", "# A\n## A\n```sh\n# not a heading\n```\n## A\n")) == {"a", "a-1", "a-2"}


def test_python_m_names_a_module_that_runs():
    """``python -m sins_fmu.x`` of a module without a ``__main__`` block imports it and exits 0
    having done nothing: every such command of the docs (blocks and prose) names one that runs."""
    from doc_blocks import all_blocks  # noqa: PLC0415

    texts = [(b.id, b.text) for b in all_blocks()] + [(f"{d.path}:{n}", t) for d in docs() for n, t in code_spans(d)]
    bad = []
    for where, text in texts:
        for module in re.findall(r"python3? -m ([\w.]+)", text):
            if module.split(".")[0] not in _PACKAGES:
                continue  # pip, venv, pytest, ...
            path = ROOT / "src" / module.replace(".", "/")
            main = path / "__main__.py" if path.is_dir() else path.with_suffix(".py")
            if not main.is_file() or (main.name != "__main__.py" and "__main__" not in main.read_text()):
                bad.append(f"{where}: python -m {module}: no such module with a __main__ block")
    assert not bad, "\n".join(bad)
