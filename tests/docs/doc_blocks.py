"""The documentation as data for the doc tests: the fenced code blocks of README.md and docs/*.md
with their doc-test markers, their headings' anchors, their links and the file paths they name.

A block is run by tests/docs/test_docs_run.py by its info string: ``sh``, ``bash``, ``shell`` and
``console`` (its ``$ `` lines only) with ``bash -e``, ``python`` with the venv's Python; any other
info string (``text``, ``diff``, ``allowed``, ...) marks a block that is not run. Every block has
an info string. An HTML comment on the line before the fence (blank lines between allowed) changes
how a runnable block is treated:

- ``<!-- doc-test: skip (reason) -->``: not run, skipped with the reason (a third-party host, a
  placeholder for the reader's own folder, the test suite itself);
- ``<!-- doc-test: xfail (reason) -->``: run, expected to fail for the reason (a known fault that
  someone is fixing; it is an error when the block passes, so that the marker goes);
- ``<!-- doc-test: bench (reason) -->``: a benchmark, run (in its shortened form) only with
  ``SINS_DOCS_BENCH=1``: it takes minutes and measures the machine, which no test may depend on;
- ``<!-- doc-test: installed -->``: run from a wheel of the repository installed into a fresh
  venv (tests/docs/test_docs_installed.py) instead of in a copy of the checkout.
"""

from __future__ import annotations

import itertools
import re
import subprocess
import unicodedata
from dataclasses import dataclass
from functools import cache

from repo_paths import ROOT

SHELL = frozenset({"sh", "bash", "shell", "console"})
PYTHON = frozenset({"python", "py", "python3"})
MARKERS = {"skip": True, "xfail": True, "bench": True, "installed": False}  # kind -> needs a reason

_FENCE = re.compile(r"^( {0,3})(`{3,}|~{3,})(.*)$")
_MARKER = re.compile(r"^<!--\s*doc-test:\s*(?P<kind>[a-z]+)\s*(?:\((?P<reason>.*)\))?\s*-->\s*$")
_ANY_MARKER = re.compile(r"<!--\s*doc-test")


@dataclass(frozen=True)
class Block:
    """One fenced code block: ``path`` relative to the repository, ``line`` of its opening fence
    (1-based), its info string and text, and its doc-test marker (``""`` if none)."""

    path: str
    line: int
    info: str
    text: str
    marker: str = ""
    reason: str = ""

    @property
    def lang(self) -> str:
        return self.info.split()[0] if self.info else ""

    @property
    def kind(self) -> str | None:
        """``"shell"``, ``"python"`` or None (not run)."""
        return "shell" if self.lang in SHELL else "python" if self.lang in PYTHON else None

    @property
    def id(self) -> str:
        return f"{self.path}:{self.line}"

    def commands(self) -> str:
        """The text to run: a console block's ``$ `` lines, else the whole block."""
        if self.lang != "console":
            return self.text
        return "".join(line[2:] + "\n" for line in self.text.splitlines() if line.startswith("$ "))


@dataclass(frozen=True)
class Doc:
    """A markdown file: its blocks, its prose lines (outside the blocks, with their numbers) and
    the problems found while reading it (a marker without a fence, an unclosed fence, ...)."""

    path: str
    blocks: tuple
    prose: tuple  # (line number, text) outside fenced blocks
    problems: tuple


def doc_paths() -> list:
    """README.md, then docs/*.md in name order, relative to the repository."""
    return ["README.md"] + sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").glob("*.md"))


def read_doc(path: str, text: str | None = None) -> Doc:
    """Split a markdown file into fenced blocks and prose (CommonMark fences: three or more
    backticks or tildes, indented at most three spaces, closed by a fence of the same character at
    least as long)."""
    if text is None:
        text = (ROOT / path).read_text(encoding="utf-8")
    lines = text.splitlines()
    blocks, prose, problems = [], [], []
    pending = None  # (line, kind, reason) of a marker waiting for its fence
    i = 0
    while i < len(lines):
        line = lines[i]
        m = _FENCE.match(line)
        if m and not (m.group(2)[0] == "`" and "`" in m.group(3)):
            indent, fence, info = len(m.group(1)), m.group(2), m.group(3).strip()
            body, j = [], i + 1
            while j < len(lines):
                c = _FENCE.match(lines[j])
                if c and c.group(2)[0] == fence[0] and len(c.group(2)) >= len(fence) and not c.group(3).strip():
                    break
                body.append(re.sub(rf"^ {{0,{indent}}}", "", lines[j]))
                j += 1
            else:
                problems.append(f"{path}:{i + 1}: the fence is never closed")
            kind, reason = (pending[1], pending[2]) if pending else ("", "")
            blocks.append(Block(path, i + 1, info, "".join(b + "\n" for b in body), kind, reason))
            pending = None
            i = j + 1
            continue
        prose.append((i + 1, line))
        mk = _MARKER.match(line.strip())
        if mk:
            if pending:
                problems.append(f"{path}:{pending[0]}: a doc-test marker without a code block after it")
            kind, reason = mk.group("kind"), (mk.group("reason") or "").strip()
            if kind not in MARKERS:
                problems.append(f"{path}:{i + 1}: unknown doc-test marker {kind!r} (known: {sorted(MARKERS)})")
            elif MARKERS[kind] and not reason:
                problems.append(f"{path}:{i + 1}: doc-test: {kind} needs a reason: <!-- doc-test: {kind} (why) -->")
            pending = (i + 1, kind, reason)
        elif _ANY_MARKER.search(re.sub(r"(`+).+?\1", "", line)):  # a marker named in a code span is prose
            problems.append(f"{path}:{i + 1}: malformed doc-test marker {line.strip()!r}")
        elif line.strip() and pending:
            problems.append(f"{path}:{pending[0]}: a doc-test marker must be just before a code block")
            pending = None
        i += 1
    if pending:
        problems.append(f"{path}:{pending[0]}: a doc-test marker without a code block after it")
    return Doc(path, tuple(blocks), tuple(prose), tuple(problems))


@cache
def docs() -> tuple:
    return tuple(read_doc(p) for p in doc_paths())


def all_blocks() -> list:
    return [b for d in docs() for b in d.blocks]


# -- headings and their anchors (GitHub's rules) -------------------------------------------------

_HEADING = re.compile(r"^ {0,3}(#{1,6})\s+(.*?)\s*#*\s*$")


def _heading_text(raw: str) -> str:
    """A heading's text as rendered: links to their text, no code marks, emphasis or HTML."""
    t = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", raw)
    t = re.sub(r"<[^>]+>", "", t)
    return t.replace("`", "").replace("**", "").replace("*", "")


def slug(text: str) -> str:
    """GitHub's anchor of a heading: lower case; letters, digits, ``-`` and ``_`` kept, every
    other character dropped; each space a ``-``."""
    keep = (c for c in _heading_text(text).strip().lower()
            if c in "-_ " or unicodedata.category(c)[0] in "LNM")
    return "".join(keep).replace(" ", "-")


def anchors(doc: Doc) -> set:
    """The anchors of a document's headings; a repeated heading gets ``-1``, ``-2``, ..."""
    seen, out = {}, set()
    for _, line in doc.prose:
        m = _HEADING.match(line)
        if not m:
            continue
        s = slug(m.group(2))
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return out


# -- links and paths named in the prose ----------------------------------------------------------

_CODE_SPAN = re.compile(r"(`+)(.+?)\1")
_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*(<[^>]*>|[^)\s]+)(?:\s+\"[^\"]*\")?\s*\)")


def links(doc: Doc) -> list:
    """``(line, target)`` of every markdown link and image of the prose (not in code spans)."""
    out = []
    for n, line in doc.prose:
        bare = _CODE_SPAN.sub(lambda m: " " * len(m.group(0)), line)
        out += [(n, m.group(1).strip("<>")) for m in _LINK.finditer(bare)]
    return out


def code_spans(doc: Doc) -> list:
    """``(line, text)`` of every inline code span of the prose."""
    return [(n, m.group(2).strip()) for n, line in doc.prose for m in _CODE_SPAN.finditer(line)]


def expand_braces(text: str) -> list:
    """``a/{b,c}/{d,e}`` -> the four paths (shell brace expansion, no nesting)."""
    parts = re.split(r"(\{[^{}]*\})", text)
    options = [p[1:-1].split(",") if p.startswith("{") and "," in p else [p] for p in parts]
    return ["".join(c) for c in itertools.product(*options)]


@cache
def repository_files() -> frozenset:
    """The files a clean clone has: git's tracked files (with the work tree's files that git would
    track, so that a file another change is adding counts), as paths relative to the root."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                         cwd=ROOT, capture_output=True, check=True).stdout.decode()
    return frozenset(p for p in out.split("\0") if p and (ROOT / p).exists())


@cache
def repository_dirs() -> frozenset:
    return frozenset(p.rsplit("/", n)[0] for p in repository_files() for n in range(1, p.count("/") + 1))


@cache
def top_level() -> frozenset:
    """The first path segments of the repository's files (``src``, ``docs``, ``README.md``, ...)."""
    return frozenset(p.split("/")[0] for p in repository_files())


# -- shortened forms of long commands ------------------------------------------------------------

@dataclass(frozen=True)
class Rule:
    """How the doc tests run the command lines of one file that ``match`` (``re.search``) finds:
    each of ``options`` set on the line (its value replaced where the line has the option, else
    the option appended before the line's ``#`` comment), then each ``(old, new)`` of
    ``replace``; or ``line`` instead of the whole line (``""`` drops it). ``why`` says why."""

    match: str
    why: str
    options: tuple = ()
    replace: tuple = ()
    line: str | None = None


def split_comment(line: str) -> tuple:
    """``(command, comment)``: the comment from the first ``#`` after a space outside quotes."""
    quote = None
    for i, c in enumerate(line):
        if quote:
            quote = None if c == quote else quote
        elif c in "'\"":
            quote = c
        elif c == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip(), line[i:]
    return line.rstrip(), ""


def set_option(line: str, name: str, value: str) -> str:
    """``line`` with ``name value``: replaced where present, else appended before the comment."""
    command, comment = split_comment(line)
    pattern = re.compile(rf"(?<!\S){re.escape(name)}(=|\s+)\S+")
    if pattern.search(command):
        command = pattern.sub(lambda m: f"{name}{m.group(1)}{value}", command, count=1)
    else:
        command = f"{command} {name} {value}"
    return f"{command}  {comment.lstrip()}" if comment else command


def apply_rules(text: str, rules) -> tuple:
    """``(text, rules applied)``: every rule on every line it matches, in the table's order."""
    lines, used = text.splitlines(), []
    for rule in rules:
        out = []
        for line in lines:
            if not re.search(rule.match, line):
                out.append(line)
                continue
            used.append(rule)
            if rule.line is not None:
                out += rule.line.splitlines()
                continue
            assert not line.rstrip().endswith("\\"), f"rule {rule.match!r} on a continued line: {line!r}"
            for name, value in rule.options:
                line = set_option(line, name, value)
            for old, new in rule.replace:
                line = line.replace(old, new)
            out.append(line)
        lines = out
    return "".join(line + "\n" for line in lines), used
