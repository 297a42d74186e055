"""A YAML mapping from a stranger's file, read within bounds (PyYAML, libyaml when present).

A Kalibr ``imu.yaml`` is a few hundred bytes of flat ``key: number`` lines, so
:func:`read_mapping` refuses, before anything is composed:

* a file over :data:`MAX_YAML_BYTES` (only that many bytes are ever read: PyYAML takes a minute
  over 6 MB);
* nesting deeper than :data:`MAX_YAML_DEPTH` (counted on the parser's event stream, which does
  not recurse: the composer does, and 100 000 nested brackets overflow it);
* any alias (``*name``): an alias bomb ("billion laughs") used as a value expands to 10^9
  nodes; a Kalibr file has no aliases;
* text that is not UTF-8, more than one document, a document that is not a mapping, a key
  given twice.

:func:`number` reads one value as a decimal number (ASCII, at most :data:`MAX_NUMBER_CHARS`
characters, e.g. ``1.86e-03`` or ``2e-3``, which YAML 1.1 reads as a string): a boolean
(``yes``, ``true``, ``on``: YAML 1.1 booleans), a null, a sequence, a mapping, a 400-digit
integer or a hexadecimal / sexagesimal / ``1_000`` YAML integer are refused.  Every refusal is an
``InputError`` of one line naming the file, the line and the key.
"""
from __future__ import annotations

import math
import re

import yaml

from ..exceptions import InputError

#: bytes of a YAML file read at most (a Kalibr imu.yaml is below 1 kB)
MAX_YAML_BYTES = 1 << 16
#: nesting of sequences and mappings (a Kalibr imu.yaml has 1: its top-level mapping)
MAX_YAML_DEPTH = 16
#: characters of one number (17 significant digits, a sign, a point and an exponent need 25)
MAX_NUMBER_CHARS = 40
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_SPECIAL = re.compile(r"[+-]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN)")
_NAMES = {"tag:yaml.org,2002:bool": "a boolean (YAML reads yes, no, true, false, on, off as booleans)",
          "tag:yaml.org,2002:null": "empty (null)", "tag:yaml.org,2002:timestamp": "a date"}


def _line(mark) -> str:
    return f"line {mark.line + 1}: " if mark is not None else ""


def _problem(e: yaml.YAMLError) -> str:
    """One line of a PyYAML error (their ``str`` spans several lines)."""
    if isinstance(e, yaml.MarkedYAMLError):
        mark = e.problem_mark or e.context_mark
        return f"{_line(mark)}{e.problem or e.context or type(e).__name__}"
    if isinstance(e, yaml.reader.ReaderError):
        return f"character {e.character!r} at position {e.position}: {e.reason}"
    return " ".join(str(e).split())[:200]


def _text(path) -> str:
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_YAML_BYTES + 1)
    except OSError as e:
        raise InputError(f"{path}: cannot read ({e.strerror or e})") from None
    if len(data) > MAX_YAML_BYTES:
        raise InputError(f"{path}: over {MAX_YAML_BYTES} bytes, the limit of a YAML file here "
                         "(a Kalibr imu.yaml is below 1 kB)")
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise InputError(f"{path}: line {line}: byte 0x{data[e.start]:02x} is not UTF-8") from None


def _check_events(path, text: str) -> None:
    """Depth and aliases on the event stream, before anything is composed."""
    depth = 0
    for ev in yaml.parse(text, Loader=_LOADER):
        if isinstance(ev, yaml.AliasEvent):
            raise InputError(f"{path}: {_line(ev.start_mark)}alias *{ev.anchor}: aliases are refused "
                             "(an alias bomb expands without bound; a Kalibr imu.yaml has none)")
        if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_YAML_DEPTH:
                raise InputError(f"{path}: {_line(ev.start_mark)}nesting deeper than {MAX_YAML_DEPTH} "
                                 "levels of sequences and mappings")
        elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1


def read_mapping(path, keys) -> dict:
    """``{key: value node}`` of the top-level mapping of the YAML file ``path`` for the ``keys``
    it holds (module docstring: the bounds, each refusal an ``InputError``)."""
    text = _text(path)
    try:
        _check_events(path, text)
        root = yaml.compose(text, Loader=_LOADER)
    except yaml.YAMLError as e:
        raise InputError(f"{path}: not a readable YAML file: {_problem(e)}") from None
    if not isinstance(root, yaml.MappingNode):
        what = "empty" if root is None else f"a {root.id}, not a mapping of keys"
        raise InputError(f"{path}: the YAML document is {what}")
    out, lines = {}, {}
    for k, v in root.value:
        if isinstance(k, yaml.ScalarNode) and k.value in keys:
            if k.value in out:
                raise InputError(f"{path}: {_line(k.start_mark)}{k.value} appears twice (first on line "
                                 f"{lines[k.value]})")
            out[k.value], lines[k.value] = v, k.start_mark.line + 1
    return out


def number(path, key: str, node) -> float:
    """The value ``node`` of ``key`` as a float (module docstring); not checked for range."""
    where = f"{path}: {_line(node.start_mark)}{key}"
    if not isinstance(node, yaml.ScalarNode):
        raise InputError(f"{where} is a {node.id}, not a number")
    text = node.value.strip()
    shown = text if len(text) <= MAX_NUMBER_CHARS else f"{text[:20]}... ({len(text)} characters)"
    if node.tag in _NAMES:
        raise InputError(f"{where} = {shown or '~'} is {_NAMES[node.tag]}, not a number")
    if len(text) > MAX_NUMBER_CHARS:
        raise InputError(f"{where} = {shown}: a number has at most {MAX_NUMBER_CHARS} characters")
    if _SPECIAL.fullmatch(text):
        raise InputError(f"{where} = {text} is not finite")
    if not _DECIMAL.fullmatch(text):
        raise InputError(f"{where} = {text!r} is not a decimal number")
    x = float(text)
    if not math.isfinite(x):
        raise InputError(f"{where} = {text} is not finite (beyond the range of a float)")
    return x

