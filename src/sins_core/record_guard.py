"""Guards of the record readers against broken or hostile files (docs/hardening.md; NumPy, stdlib).

* :func:`decode_text`   the bytes of a text record as UTF-8 (a UTF-8 byte-order mark is skipped;
  UTF-16 and bytes that are not UTF-8 are refused naming the line);
* :func:`parse_number`  a decimal number in ASCII (``float`` alone would take full-width digits
  ``１２３`` and ``1_000``);
* :func:`zip_problem`   the declared sizes of a zip archive's members against :data:`MAX_MEMBER_BYTES`,
  :data:`MAX_TOTAL_BYTES` and :data:`MAX_RATIO`, checked before anything is decompressed;
* :func:`load_npz`      the arrays of an ``.npz`` without NumPy's loader: every member must be a
  ``.npy`` whose header (read first) declares a plain numeric or text dtype and a shape whose
  size is exactly the member's declared size; no pickles, objects, complex, dates, bytes.

Every problem raises :class:`~sins_core.record_type.RecordError` naming the file and the member.
"""
from __future__ import annotations

import json
import math
import re
import zipfile
import zlib

import numpy as np

from .record_type import RecordError

MAX_MEMBER_BYTES = 1 << 30   # uncompressed bytes of one zip member (npz array, SSP resource)
MAX_TOTAL_BYTES = 2 << 30    # uncompressed bytes of all members of one archive
MAX_RATIO = 200              # uncompressed / compressed size of a member above RATIO_FLOOR
RATIO_FLOOR = 1 << 20        # members smaller than this are not ratio-checked
MAX_META_CHARS = 1 << 20     # the JSON text of an npz ``meta``
NUMERIC_KINDS = "fiu"        # float, signed and unsigned integer dtypes
_UTF16_BOMS = (b"\xff\xfe", b"\xfe\xff")
_UTF8_BOM = b"\xef\xbb\xbf"


def decode_text(data: bytes, source: str) -> str:
    """UTF-8 text of a record file; a leading UTF-8 BOM is dropped, anything else not UTF-8 refused."""
    if data.startswith(_UTF8_BOM):
        data = data[len(_UTF8_BOM):]
    elif data.startswith(_UTF16_BOMS):
        raise RecordError(f"{source}: the file is UTF-16 text; records are UTF-8 (or ASCII) text")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise RecordError(f"{source}: line {line}: byte 0x{data[e.start]:02x} is not UTF-8 "
                          "(records are UTF-8 or ASCII text)") from None


_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?:inf|infinity|nan)\Z",
                     re.IGNORECASE)


def parse_number(text: str) -> float:
    """``float`` of an ASCII decimal number (surrounding blanks allowed); ValueError otherwise."""
    s = text.strip(" \t\r\n")
    if not _NUMBER.fullmatch(s):
        raise ValueError(f"{text!r} is not a number")
    return float(s)


def zip_problem(infos, max_member: int = MAX_MEMBER_BYTES, max_total: int = MAX_TOTAL_BYTES,
                max_ratio: float = MAX_RATIO) -> str | None:
    """What is wrong with the declared members of a zip (None: nothing): encryption, a member or
    a total over the size limits, a compression ratio over ``max_ratio`` (a zip bomb), a name
    that appears twice (zip readers disagree on which copy counts: Python's the last, others the first)."""
    total = 0
    seen = set()
    for info in infos:
        name = info.filename.rstrip("/")
        if name in seen:
            return f"member {info.filename!r} appears twice"
        seen.add(name)
        if info.flag_bits & 0x1:
            return f"member {info.filename!r} is encrypted"
        if info.file_size > max_member:
            return (f"member {info.filename!r} declares {info.file_size} bytes uncompressed, "
                    f"over the limit of {max_member} bytes")
        if info.file_size > RATIO_FLOOR and info.file_size > max_ratio * max(info.compress_size, 1):
            return (f"member {info.filename!r} expands {info.file_size / max(info.compress_size, 1):.0f}"
                    f"-fold ({info.compress_size} -> {info.file_size} bytes), over the limit of "
                    f"{max_ratio:g} (a zip bomb?)")
        total += info.file_size
    if total > max_total:
        return f"members declare {total} bytes uncompressed in all, over the limit of {max_total} bytes"
    return None


_ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, NotImplementedError,
               RuntimeError, zipfile.LargeZipFile)


def _read_npy(zf: zipfile.ZipFile, info: zipfile.ZipInfo, where: str) -> np.ndarray:
    with zf.open(info) as f:
        try:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
            elif version in ((2, 0), (3, 0)):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
            else:
                raise ValueError(f"unknown .npy version {version}")
        except (ValueError, SyntaxError, TypeError, EOFError) as e:
            raise RecordError(f"{where}: not a .npy array ({e})") from None
        if dtype.hasobject:
            raise RecordError(f"{where}: holds Python objects (a pickle); only numeric arrays are read")
        if dtype.kind not in NUMERIC_KINDS + "U" or dtype.fields is not None or dtype.subdtype is not None:
            raise RecordError(f"{where}: dtype {dtype.str} is not a real number type "
                              "(complex, dates, times, bytes and records are refused)")
        if not all(isinstance(d, int) and d >= 0 for d in shape):
            raise RecordError(f"{where}: bad shape {shape}")
        nbytes = math.prod(shape) * dtype.itemsize
        if nbytes != info.file_size - f.tell():
            raise RecordError(f"{where}: header declares shape {shape} of {dtype.str} "
                              f"({nbytes} bytes) but the member holds {info.file_size - f.tell()} bytes")
        data = f.read(nbytes)
    a = np.frombuffer(data, dtype=dtype)
    return a.reshape(shape, order="F" if fortran else "C")


def load_npz(path, source: str) -> dict:
    """``{name: array}`` of an ``.npz`` (module docstring); RecordError on any defect."""
    try:
        zf = zipfile.ZipFile(path)
    except _ZIP_ERRORS as e:
        raise RecordError(f"{source}: not a readable .npz (zip) file ({e})") from None
    out = {}
    with zf:
        infos = zf.infolist()
        problem = zip_problem(infos)
        if problem:
            raise RecordError(f"{source}: {problem}")
        for info in infos:
            name = info.filename
            where = f"{source}: member {name!r}"
            if not name.endswith(".npy") or info.is_dir():
                raise RecordError(f"{where}: not a .npy array (an .npz holds only .npy members)")
            key = name[:-4]
            if key in out:
                raise RecordError(f"{where}: appears twice")
            try:
                out[key] = _read_npy(zf, info, where)
            except _ZIP_ERRORS as e:
                raise RecordError(f"{where}: corrupt ({e})") from None
    return out


def npz_meta(arrays: dict, source: str) -> dict:
    """The JSON object of an npz ``meta`` array ({} without one)."""
    if "meta" not in arrays:
        return {}
    m = arrays["meta"]
    if m.dtype.kind != "U" or m.shape != ():
        raise RecordError(f"{source}: array 'meta' must be one text (a JSON object), "
                          f"got dtype {m.dtype.str} shape {m.shape}")
    text = str(m)
    if len(text) > MAX_META_CHARS:
        raise RecordError(f"{source}: array 'meta' is {len(text)} characters, over the limit of {MAX_META_CHARS}")
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError) as e:
        raise RecordError(f"{source}: array 'meta' is not JSON ({str(e)[:100]})") from None
    if not isinstance(meta, dict):
        raise RecordError(f"{source}: array 'meta' must be a JSON object, got {type(meta).__name__}")
    for k, v in meta.items():
        if not isinstance(v, (str, int, float, bool)) and v is not None:
            raise RecordError(f"{source}: meta {k!r}: a {type(v).__name__}; meta values are texts or numbers")
    return meta
