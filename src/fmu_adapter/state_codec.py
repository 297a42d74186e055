"""The serialized FMU state: a data-only binary format (no pickle; nothing in it names code to run).

Layout (all integers little-endian)::

    fixed header, 24 bytes   magic b"SINSFMUS", u16 format version (1), u16 kind (0 a state,
                             1 a state that could not be encoded: the body is the reason, UTF-8),
                             u32 header length (= offset of the body), u64 body length
    header texts             class key, build id, bundle hash: each u16 length + UTF-8
    digest, 32 bytes         SHA-256 of everything else (the header before it, then the body)
    body                     one value (below); for kind 0 the dict of saved fields

header length + body length must be exactly the bytes given (no truncation, no trailing bytes);
the C bootstrap (sins_fmu/fmubuild/bootstrap/fmu_bootstrap.c) checks the fixed header too, so
that the commonest garbage is an fmi2Error before any Python runs. The digest catches any
byte changed, lost or added by accident (a state file is data a host stores and hands back); it
is no signature -- whoever writes a state can compute it -- so everything after it is checked
as if it came from a stranger.

A value is a one-byte tag and its data:

======  =====================================================================================
tag     data
======  =====================================================================================
N F T   None, False, True
I       int64;  J  a larger int: u8 byte count (<= 64) + signed bytes
D       float64
S       str: u32 byte count + UTF-8
L U     list, tuple: u32 count + the items
M       dict: u32 count + (key, value) pairs; keys are str or int
A       ndarray: u8 dtype code (:data:`DTYPES`, numeric and bool only), u8 ndim (<= 32),
        ndim x u64 dimensions, u64 byte count (= product of the dimensions x item size), the
        raw C-order bytes; read with ``numpy.frombuffer`` and copied (writable, owning)
Z       numpy scalar: u8 dtype code + its bytes
C       slice: three values (int or None)
O       object: S-encoded ``module:qualname`` of a class in an allowed package (see
        :func:`resolve_class`; the class is looked up in loaded modules, never imported) and
        its attribute dict (M); rebuilt with ``object.__new__`` and the dict (or the class's
        own ``__setstate__``), never by calling the class
G       numpy Generator: S bit-generator name (:data:`BIT_GENERATORS`), its ``state`` dict (M),
        its SeedSequence (None or M of entropy, spawn_key, pool_size, n_children_spawned)
P       numpy polynomial series: S class name (:data:`POLYNOMIALS`), M of coef, domain, window
        (arrays) and symbol (str); rebuilt by that numpy class, which checks them
R       a reference: u32 index of an earlier L, M, A, O, G or P value (shared objects stay shared)
X       the "attribute did not exist yet" marker of an FMU state taken before initialization
======  =====================================================================================

Everything is bounded by the bytes actually present before anything is allocated (a count
or length larger than what is left is refused), nesting by :data:`MAX_DEPTH`. Any defect is a
:class:`StateFormatError` naming the byte offset and what is wrong.
"""
from __future__ import annotations

import abc
import dataclasses
import hashlib
import math
import struct
import sys
import types
from typing import Iterable, Optional

import numpy as np

MAGIC = b"SINSFMUS"
VERSION = 1
KIND_STATE, KIND_ERROR = 0, 1
FIXED = struct.Struct("<8sHHIQ")          # magic, version, kind, header length, body length
assert FIXED.size == 24
MAX_HEADER_TEXT = 1024                     # bytes of each header text
MAX_DEPTH = 48                             # nesting of lists, dicts, objects
MAX_NDIM = 32
MAX_BIGINT_BYTES = 64

#: array dtypes a state may hold (code -> little-endian dtype); nothing else is written or read
DTYPES = {1: "<f8", 2: "<f4", 3: "<i8", 4: "<i4", 5: "<i2", 6: "|i1", 7: "<u8", 8: "<u4", 9: "<u2",
          10: "|u1", 11: "|b1"}
_CODE_OF = {np.dtype(v): k for k, v in DTYPES.items()}
#: numpy bit generators a state may hold
BIT_GENERATORS = {c.__name__: c for c in (np.random.PCG64, np.random.PCG64DXSM, np.random.MT19937,
                                          np.random.Philox, np.random.SFC64)}

#: numpy polynomial series a state may hold (the Trajectory's loop interpolants)
POLYNOMIALS = {c.__name__: c for c in (np.polynomial.Polynomial, np.polynomial.Chebyshev,
                                       np.polynomial.Legendre, np.polynomial.Laguerre,
                                       np.polynomial.Hermite, np.polynomial.HermiteE)}

_U8, _U16, _U32, _U64, _I64, _F64 = (struct.Struct(f) for f in ("<B", "<H", "<I", "<Q", "<q", "<d"))


class StateFormatError(ValueError):
    """The bytes are no valid serialized FMU state (or a state holds something unencodable)."""


class Absent:
    """Marks, in an FMU state, an attribute that did not exist yet (state taken before init)."""


# ---- classes ------------------------------------------------------------------------------------
def _custom(cls, name: str):
    """``cls``'s own ``name`` method if some class of its MRO other than object defines it."""
    for klass in cls.__mro__[:-1]:
        if name in vars(klass):
            return vars(klass)[name]
    return None


def class_problem(cls, packages: Iterable[str]) -> str:
    """Why ``cls`` may not appear in a state ("" if it may): a plain class with a ``__dict__``,
    defined in one of ``packages``, that neither makes its instances itself (``__new__``) nor
    pickles itself in its own way (``__reduce__``); a ``__getstate__``/``__setstate__`` pair
    must be its package's own code."""
    packages = tuple(packages)
    mod = getattr(cls, "__module__", "") or ""
    if not isinstance(cls, type) or mod.split(".")[0] not in packages:
        return f"{cls!r} is not a class of the packages {', '.join(packages)}"
    if issubclass(cls, (BaseException, type)) or type(cls) not in _PLAIN_METATYPES:
        return f"class {mod}.{cls.__qualname__} is an exception, a metaclass or has a metaclass of its own"
    if cls.__new__ is not object.__new__ or "__slots__" in vars(cls) or cls.__mro__[-1] is not object \
            or any(k.__flags__ & _TPFLAGS_HEAPTYPE == 0 for k in cls.__mro__[:-1]):
        return f"class {mod}.{cls.__qualname__} is not a plain Python class"
    for name in ("__reduce__", "__reduce_ex__"):
        if _custom(cls, name) is not None:
            return f"class {mod}.{cls.__qualname__} defines {name}"
    for name in ("__getstate__", "__setstate__"):
        f = _custom(cls, name)
        if f is not None and (getattr(f, "__module__", "") or "").split(".")[0] not in packages:
            return f"class {mod}.{cls.__qualname__}: its {name} is not code of {', '.join(packages)}"
    return ""


_TPFLAGS_HEAPTYPE = 1 << 9   # a class defined in Python (not in C)
_PLAIN_METATYPES = (type, abc.ABCMeta)


def loaded_modules(roots: Iterable, packages: Iterable[str]) -> dict:
    """``{name: module}`` of the modules of ``packages`` reachable from ``roots`` (modules or
    module namespaces) through module attributes (what a slave's model module imports, directly or not), then of
    ``sys.modules``. The slave's own come first: an in-process FMU build drops the submodules it
    imported from sys.modules while the FMUs that imported them still use them. Nothing is
    imported."""
    packages = tuple(packages)
    found = {}
    todo = [vars(m) if isinstance(m, types.ModuleType) else m for m in roots if isinstance(m, (types.ModuleType, dict))]
    while todo:
        for v in list(todo.pop().values()):
            if isinstance(v, types.ModuleType) and v.__name__.split(".")[0] in packages \
                    and v.__name__ not in found:
                found[v.__name__] = v
                todo.append(vars(v))
    for name, m in list(sys.modules.items()):
        if isinstance(m, types.ModuleType) and name.split(".")[0] in packages and getattr(m, "__name__", "") == name:
            found.setdefault(name, m)
    return found


def resolve_class(ref: str, packages: Iterable[str], modules: Optional[dict] = None):
    """The class named ``module:qualname`` if it may appear in a state; only the loaded modules
    ``modules`` (default: :func:`loaded_modules` of sys.modules) are searched, nothing is
    imported, only attributes of the module and of its classes are followed.
    :class:`StateFormatError` otherwise."""
    packages = tuple(packages)
    mod_name, sep, qual = ref.partition(":")
    if not sep or mod_name.split(".")[0] not in packages:
        raise StateFormatError(f"class {ref!r} is not of the packages {', '.join(packages)}")
    parts = qual.split(".")
    names = [*mod_name.split("."), *parts]
    if not all(p.isidentifier() and not p.startswith("__") for p in names):
        raise StateFormatError(f"class {ref!r} is not a class name")
    module = (loaded_modules((), packages) if modules is None else modules).get(mod_name)
    if module is None:
        raise StateFormatError(f"class {ref!r}: module {mod_name} is not loaded in this FMU")
    obj = module
    for p in parts:
        obj = vars(obj).get(p) if obj is module or isinstance(obj, type) else None
        if obj is None:
            raise StateFormatError(f"class {ref!r} does not exist in this FMU")
    problem = class_problem(obj, packages) if isinstance(obj, type) else f"{ref!r} is not a class"
    if problem or obj.__module__ != mod_name or obj.__qualname__ != qual:
        raise StateFormatError(problem or f"class {ref!r} is not defined under that name")
    return obj


# ---- encoding -----------------------------------------------------------------------------------
class _Encoder:
    def __init__(self, packages):
        self.packages = tuple(packages)
        self.out = bytearray()
        self.memo = {}       # id(obj) -> index
        self.keep = []       # the memoized objects, alive while encoding (ids stay unique)

    def _ref(self, obj) -> bool:
        k = self.memo.get(id(obj))
        if k is not None:
            self.out += b"R" + _U32.pack(k)
            return True
        self.memo[id(obj)] = len(self.keep)
        self.keep.append(obj)
        return False

    def _text(self, s: str):
        b = s.encode("utf-8")
        self.out += b"S" + _U32.pack(len(b)) + b

    def value(self, v, depth=0, where="state"):
        if depth > MAX_DEPTH:
            raise StateFormatError(f"{where}: nested deeper than {MAX_DEPTH}")
        out, t = self.out, type(v)
        if v is None:
            out += b"N"
        elif t is bool:
            out += b"T" if v else b"F"
        elif t is int:
            if -(1 << 63) <= v < (1 << 63):
                out += b"I" + _I64.pack(v)
            else:
                n = (v.bit_length() + 8) // 8
                if n > MAX_BIGINT_BYTES:
                    raise StateFormatError(f"{where}: an int of {n} bytes (at most {MAX_BIGINT_BYTES})")
                out += b"J" + _U8.pack(n) + v.to_bytes(n, "little", signed=True)
        elif t is float:
            out += b"D" + _F64.pack(v)
        elif t is str:
            self._text(v)
        elif t is tuple:
            out += b"U" + _U32.pack(len(v))
            for k, x in enumerate(v):
                self.value(x, depth + 1, f"{where}[{k}]")
        elif t is slice:
            out += b"C"
            for x in (v.start, v.stop, v.step):
                if x is not None and type(x) is not int:
                    raise StateFormatError(f"{where}: a slice of {type(x).__name__}")
                self.value(x, depth + 1, where)
        elif v is Absent:
            out += b"X"
        elif isinstance(v, np.generic) and not isinstance(v, np.ndarray):
            code = _CODE_OF.get(v.dtype)
            if code is None:
                raise StateFormatError(f"{where}: a numpy {v.dtype} scalar (not a state dtype)")
            out += b"Z" + _U8.pack(code) + np.asarray(v, dtype=DTYPES[code]).tobytes()
        elif self._ref(v):
            return
        elif t is list:
            out += b"L" + _U32.pack(len(v))
            for k, x in enumerate(v):
                self.value(x, depth + 1, f"{where}[{k}]")
        elif t is dict:
            out += b"M" + _U32.pack(len(v))
            for k, x in v.items():
                if type(k) not in (str, int):
                    raise StateFormatError(f"{where}: a dict key of type {type(k).__name__}")
                self.value(k, depth + 1, where)
                self.value(x, depth + 1, f"{where}[{k!r}]")
        elif t is np.ndarray:
            code = _CODE_OF.get(v.dtype.newbyteorder("<") if v.dtype.byteorder == ">" else v.dtype)
            if code is None or v.ndim > MAX_NDIM:
                raise StateFormatError(f"{where}: an array of dtype {v.dtype} and {v.ndim} dimensions "
                                       "(not a state dtype)")
            data = np.ascontiguousarray(v, dtype=DTYPES[code]).tobytes()
            out += b"A" + _U8.pack(code) + _U8.pack(v.ndim) + b"".join(_U64.pack(d) for d in v.shape)
            out += _U64.pack(len(data)) + data
        elif t is np.random.Generator:
            bg = v.bit_generator
            name = type(bg).__name__
            if BIT_GENERATORS.get(name) is not type(bg):
                raise StateFormatError(f"{where}: a Generator of {name}")
            out += b"G"
            self._text(name)
            self.value(bg.state, depth + 1, f"{where}.state")
            seq = getattr(bg, "seed_seq", None)
            if isinstance(seq, np.random.SeedSequence):
                self.value({k: (tuple(x) if isinstance(x, tuple) else x) for k, x in seq.state.items()},
                           depth + 1, f"{where}.seed_seq")
            else:
                self.value(None, depth + 1, where)
        elif POLYNOMIALS.get(t.__name__) is t:
            out += b"P"
            self._text(t.__name__)
            parts = {"coef": v.coef, "domain": v.domain, "window": v.window, "symbol": v.symbol}
            self.value(parts, depth + 1, where)
        else:
            problem = class_problem(t, self.packages)
            if problem:
                raise StateFormatError(f"{where}: {problem}")
            getstate = _custom(t, "__getstate__")
            attrs = getstate(v) if getstate is not None else dict(vars(v))
            if type(attrs) is not dict or not all(type(k) is str for k in attrs):
                raise StateFormatError(f"{where}: {t.__qualname__}.__getstate__ gave no dict of attributes")
            out += b"O"
            self._text(f"{t.__module__}:{t.__qualname__}")
            out += b"M" + _U32.pack(len(attrs))
            for k, x in attrs.items():
                self.value(k, depth + 1, where)
                self.value(x, depth + 1, f"{where}.{k}")


def encode(value, packages: Iterable[str]) -> bytes:
    """The body encoding of ``value``; :class:`StateFormatError` for anything not in the format."""
    enc = _Encoder(packages)
    enc.value(value)
    return bytes(enc.out)


def _text_bytes(s: str, what: str) -> bytes:
    b = s.encode("utf-8")
    if len(b) > MAX_HEADER_TEXT:
        raise StateFormatError(f"{what} is longer than {MAX_HEADER_TEXT} bytes")
    return _U16.pack(len(b)) + b


DIGEST = 32   # bytes of SHA-256


def pack(kind: int, texts: tuple, body: bytes) -> bytes:
    """Header + body: ``texts`` = (class key, build id, bundle hash)."""
    head = b"".join(_text_bytes(t, w) for t, w in zip(texts, ("class key", "build id", "bundle hash")))
    head = FIXED.pack(MAGIC, VERSION, kind, FIXED.size + len(head) + DIGEST, len(body)) + head
    return head + hashlib.sha256(head + body).digest() + body


def seal(data) -> bytes:
    """``data`` (a serialized state, maybe altered) with its digest recomputed: for tests that
    must get past the digest to the checks behind it."""
    data = bytes(data)
    _, _, head, _ = FIXED.unpack_from(data)[1:]
    end = head - DIGEST
    return data[:end] + hashlib.sha256(data[:end] + data[head:]).digest() + data[head:]


# ---- decoding -----------------------------------------------------------------------------------
def unpack(data) -> tuple:
    """``(kind, (class key, build id, bundle hash), body memoryview)`` of serialized bytes."""
    data = memoryview(data).cast("B")
    n = len(data)
    if n < FIXED.size:
        raise StateFormatError(f"{n} bytes: shorter than the {FIXED.size}-byte header of a sins-fmu FMU state")
    magic, version, kind, head, body = FIXED.unpack_from(data)
    if magic != MAGIC:
        raise StateFormatError(f"{n} bytes: not a sins-fmu FMU state (no {MAGIC.decode()} magic)")
    if version != VERSION:
        raise StateFormatError(f"FMU state format version {version}; this FMU reads version {VERSION}")
    if kind not in (KIND_STATE, KIND_ERROR):
        raise StateFormatError(f"FMU state of unknown kind {kind}")
    if not FIXED.size <= head <= n or body != n - head:
        raise StateFormatError(f"{n} bytes, but the header declares {head} + {body} (truncated, or trailing bytes)")
    texts, at = [], FIXED.size
    for what in ("class key", "build id", "bundle hash"):
        if at + 2 > head:
            raise StateFormatError(f"the header ends before its {what}")
        (m,) = _U16.unpack_from(data, at)
        if m > MAX_HEADER_TEXT or at + 2 + m > head:
            raise StateFormatError(f"the header's {what} ({m} bytes) does not fit in the header")
        try:
            texts.append(str(data[at + 2:at + 2 + m], "utf-8"))
        except UnicodeDecodeError:
            raise StateFormatError(f"the header's {what} is not UTF-8") from None
        at += 2 + m
    if at + DIGEST != head:
        raise StateFormatError(f"the header holds {head - at} bytes after its texts, not a {DIGEST}-byte digest")
    digest = hashlib.sha256(data[:at])
    digest.update(data[head:])
    if digest.digest() != bytes(data[at:head]):
        raise StateFormatError("the digest does not match the contents (the state was altered, truncated "
                               "or extended)")
    return kind, tuple(texts), data[head:]


class _Decoder:
    def __init__(self, data: memoryview, packages, base: int, roots=()):
        self.d, self.at, self.base = data, 0, base
        self.packages = tuple(packages)
        self.memo = []
        self.roots = roots
        self.modules = None      # loaded_modules, found at the first object

    def fail(self, msg):
        raise StateFormatError(f"byte {self.base + self.at}: {msg}")

    def take(self, n: int) -> memoryview:
        if n > len(self.d) - self.at:
            self.fail(f"{n} bytes declared, {len(self.d) - self.at} left")
        b = self.d[self.at:self.at + n]
        self.at += n
        return b

    def num(self, s: struct.Struct):
        return s.unpack(self.take(s.size))[0]

    def count(self, min_bytes_each: int, what: str) -> int:
        n = self.num(_U32)
        if n * min_bytes_each > len(self.d) - self.at:
            self.fail(f"{what} of {n} entries, but only {len(self.d) - self.at} bytes left")
        return n

    def text(self) -> str:
        if bytes(self.take(1)) != b"S":
            self.fail("a text expected")
        return self._str()

    def _str(self) -> str:
        n = self.num(_U32)
        try:
            return str(self.take(n), "utf-8")
        except UnicodeDecodeError:
            self.fail("a text that is not UTF-8")

    def value(self, depth=0):
        if depth > MAX_DEPTH:
            self.fail(f"nested deeper than {MAX_DEPTH}")
        tag = bytes(self.take(1))
        if tag == b"N":
            return None
        if tag == b"F":
            return False
        if tag == b"T":
            return True
        if tag == b"I":
            return self.num(_I64)
        if tag == b"J":
            n = self.num(_U8)
            if not 0 < n <= MAX_BIGINT_BYTES:
                self.fail(f"an int of {n} bytes")
            return int.from_bytes(self.take(n), "little", signed=True)
        if tag == b"D":
            return self.num(_F64)
        if tag == b"S":
            return self._str()
        if tag == b"U":
            return tuple(self.value(depth + 1) for _ in range(self.count(1, "a tuple")))
        if tag == b"C":
            parts = [self.value(depth + 1) for _ in range(3)]
            if not all(p is None or type(p) is int for p in parts):
                self.fail("a slice of other than int or None")
            return slice(*parts)
        if tag == b"X":
            return Absent
        if tag == b"Z":
            dt = np.dtype(self._dtype())
            raw = self.take(dt.itemsize)
            if dt.kind == "b" and raw[0] > 1:
                self.fail("a bool scalar with a byte other than 0 and 1")
            return np.frombuffer(raw, dt)[0].copy()
        if tag == b"R":
            k = self.num(_U32)
            if k >= len(self.memo) or self.memo[k] is _PENDING:
                self.fail(f"a reference to value {k}, of {len(self.memo)} so far")
            return self.memo[k]
        if tag not in (b"L", b"M", b"A", b"O", b"G", b"P"):
            self.fail(f"unknown tag {tag!r}")
        slot = len(self.memo)
        self.memo.append(_PENDING)
        if tag == b"L":
            out = []
            self.memo[slot] = out
            out.extend(self.value(depth + 1) for _ in range(self.count(1, "a list")))
            return out
        if tag == b"M":
            out = {}
            self.memo[slot] = out
            self._items(out, depth, keys=(str, int))
            return out
        if tag == b"A":
            out = self._array()
        elif tag == b"G":
            out = self._generator(depth)
        elif tag == b"P":
            out = self._polynomial(depth)
        else:
            out = self._object(slot, depth)
        self.memo[slot] = out
        return out

    def _items(self, out: dict, depth, keys):
        for _ in range(self.count(2, "a dict")):
            k = self.value(depth + 1)
            if type(k) not in keys:
                self.fail(f"a dict key of type {type(k).__name__}")
            if k in out:
                self.fail(f"the dict key {k!r} twice")
            out[k] = self.value(depth + 1)

    def _dtype(self) -> str:
        code = self.num(_U8)
        if code not in DTYPES:
            self.fail(f"unknown dtype code {code}")
        return DTYPES[code]

    def _array(self) -> np.ndarray:
        dt = np.dtype(self._dtype())
        ndim = self.num(_U8)
        if ndim > MAX_NDIM:
            self.fail(f"an array of {ndim} dimensions")
        shape = tuple(self.num(_U64) for _ in range(ndim))
        size = math.prod(shape)
        nbytes = self.num(_U64)
        if any(d >= 1 << 62 for d in shape) or nbytes != size * dt.itemsize:
            self.fail(f"an array of shape {shape} and {dt} declares {nbytes} bytes")
        raw = self.take(nbytes)
        a = np.frombuffer(raw, dtype=dt, count=size).reshape(shape).copy()
        if dt.kind == "b" and size and np.frombuffer(raw, dtype=np.uint8).max() > 1:
            self.fail("a bool array with bytes other than 0 and 1")
        return a

    def _generator(self, depth):
        name = self.text()
        cls = BIT_GENERATORS.get(name)
        if cls is None:
            self.fail(f"unknown bit generator {name!r}")
        state, seq = self.value(depth + 1), self.value(depth + 1)
        if type(state) is not dict or not (seq is None or type(seq) is dict):
            self.fail("a generator without its state")
        try:
            bg = cls(None if seq is None else np.random.SeedSequence(
                seq["entropy"], spawn_key=tuple(seq["spawn_key"]), pool_size=seq["pool_size"],
                n_children_spawned=seq["n_children_spawned"]))
            bg.state = state
        except Exception as e:
            self.fail(f"an invalid {name} state ({type(e).__name__}: {e})")
        return np.random.Generator(bg)

    def _polynomial(self, depth):
        name = self.text()
        cls = POLYNOMIALS.get(name)
        parts = self.value(depth + 1)
        if cls is None:
            self.fail(f"unknown polynomial series {name!r}")
        if type(parts) is not dict or sorted(parts) != ["coef", "domain", "symbol", "window"] \
                or not all(type(parts[k]) is np.ndarray and parts[k].ndim == 1 and parts[k].dtype.kind == "f"
                           for k in ("coef", "domain", "window")) or type(parts["symbol"]) is not str:
            self.fail(f"a {name} series without float coef, domain, window and a symbol")
        try:
            return cls(parts["coef"], domain=parts["domain"], window=parts["window"], symbol=parts["symbol"])
        except Exception as e:
            self.fail(f"an invalid {name} series ({type(e).__name__}: {e})")

    def _object(self, slot, depth):
        ref = self.text()
        if self.modules is None:
            self.modules = loaded_modules(self.roots, self.packages)
        try:
            cls = resolve_class(ref, self.packages, self.modules)
        except StateFormatError as e:
            self.fail(str(e))
        obj = object.__new__(cls)
        self.memo[slot] = obj           # its attributes may refer back to it
        if bytes(self.take(1)) != b"M":
            self.fail(f"{ref}: no attribute dict")
        attrs = {}
        self._items(attrs, depth, keys=(str,))
        bad = [k for k in attrs if not k.isidentifier()]
        if bad:
            self.fail(f"{ref}: attribute name {bad[0]!r}")
        if dataclasses.is_dataclass(cls):
            missing = [f.name for f in dataclasses.fields(cls) if f.name not in attrs]
            if missing:
                self.fail(f"{ref}: no field {missing[0]!r}")
        setstate = _custom(cls, "__setstate__")
        try:
            if setstate is not None:
                setstate(obj, attrs)
            else:
                obj.__dict__.update(attrs)
        except Exception as e:
            self.fail(f"{ref}: its state does not fit ({type(e).__name__}: {e})")
        return obj


_PENDING = object()


def decode(body: memoryview, packages: Iterable[str], base: int = 0, roots=()):
    """The value encoded in ``body`` (all of it: trailing bytes are refused); ``base`` = the
    body's offset in the whole state, for the messages; ``roots``: the modules whose imports
    name the classes first (:func:`loaded_modules`)."""
    dec = _Decoder(body, packages, base, roots)
    try:
        v = dec.value()
    except RecursionError:
        dec.fail("nested too deeply")
    if dec.at != len(body):
        dec.fail(f"{len(body) - dec.at} trailing bytes after the state")
    return v
