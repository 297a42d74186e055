"""The serialized FMU state (fmu_adapter.state_codec, fmu_adapter.state): data only, no pickle.

* the codec against hand-built bytes of its documented layout, and round trips of every kind of
  value the slaves' STATE_ATTRS hold (arrays of every state dtype, shared objects, numpy
  generators continuing the same stream, Chebyshev series, sins_core dataclasses and workspace
  objects whose views are bound again);
* every defect refused with StateFormatError naming it: each prefix of a state, trailing bytes,
  magic, version, kind, lengths, digest, unknown tags, array sizes, absurd counts, nesting,
  classes outside sins_core or not loaded, reserved attribute names, bool bytes, duplicate keys;
* a pickle whose __reduce__ would create a file (bare, and inside a sealed header) is refused
  through fmpy with fmi2Error and the file is not created (before: pickle.loads ran it);
* through fmpy on each real FMU: wrong model, build (the header carries the GUID of the
  modelDescription), bundle hash, version; NaN in an output; a store of the wrong length;
  truncated and extended states: fmi2Error with the reason logged, and afterwards the valid state
  still restores and continues bit for bit like the uninterrupted instance;
* a state that cannot be encoded is fmi2Error at fmi2SerializeFMUstate (the bootstrap maps the
  format's "error" kind); a host buffer smaller than the state is fmi2Error, not an over-read.
"""
from __future__ import annotations

import ctypes
import gc
import hashlib
import math
import pickle
import struct
import uuid

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2FMUstate

from fmu_adapter import bundle, state_codec
from fmu_adapter.state_codec import StateFormatError, decode, encode, pack, seal, unpack
from fmu_harness import Component, forget_stale_submodules, unzipped
from sins_core import imu, noise, trajectory
from sins_fmu.cosim import fmulog
from sins_fmu.ssp import GUID_FILE
from trajectory_fmu.trajectory_model import Trajectory

PKG = ("sins_core",)
NAMES = ("Trajectory", "Imu", "Ins", "ImuPlayback")
ERROR = 3


@pytest.fixture(scope="module", autouse=True)
def _consistent_modules(real_fmus):
    forget_stale_submodules()


# ---- the codec ----------------------------------------------------------------------------------
def test_small_values_have_the_documented_layout():
    value = {"a": [None, True, False, -7, 2 ** 70, 2.5, "ü", (1,), slice(1, None, 2)],
             "r": np.array([1.0, -2.0])}
    def u32(n):
        return struct.pack("<I", n)

    def i64(n):
        return struct.pack("<q", n)

    def text(t):
        return b"S" + u32(len(t.encode())) + t.encode()

    big = (2 ** 70).to_bytes(9, "little", signed=True)
    expected = (b"M" + u32(2) + text("a") + b"L" + u32(9) + b"N" + b"T" + b"F" + b"I" + i64(-7)
                + b"J" + bytes([9]) + big + b"D" + struct.pack("<d", 2.5) + text("ü") + b"U" + u32(1) + b"I" + i64(1)
                + b"C" + b"I" + i64(1) + b"N" + b"I" + i64(2)
                + text("r") + b"A" + bytes([1, 1]) + struct.pack("<QQ", 2, 16) + struct.pack("<2d", 1.0, -2.0))
    assert encode(value, PKG) == expected
    back = decode(memoryview(expected), PKG)
    assert back["a"] == value["a"] and back["r"].dtype == np.float64 and np.array_equal(back["r"], value["r"])


def test_header_layout_and_digest():
    blob = pack(0, ("ins_slave.Ins", "guid-1", "hash"), b"N")
    magic, version, kind, head, body = struct.unpack_from("<8sHHIQ", blob)
    assert (magic, version, kind, body) == (b"SINSFMUS", 1, 0, 1) and head == len(blob) - 1
    texts = b"".join(struct.pack("<H", len(t)) + t for t in (b"ins_slave.Ins", b"guid-1", b"hash"))
    assert blob[24:24 + len(texts)] == texts
    assert blob[head - 32:head] == hashlib.sha256(blob[:head - 32] + blob[head:]).digest()
    assert unpack(blob)[:2] == (0, ("ins_slave.Ins", "guid-1", "hash"))


@pytest.mark.parametrize("code", sorted(state_codec.DTYPES))
def test_arrays_of_every_state_dtype_round_trip(code):
    dt = np.dtype(state_codec.DTYPES[code])
    rng = np.random.default_rng(code)
    for shape in [(0,), (5,), (2, 3, 4), (0, 3), ()]:
        a = np.array(rng.integers(0, 2, shape) if dt.kind == "b" else rng.normal(size=shape) * 100).astype(dt)
        b = decode(memoryview(encode(a, PKG)), PKG)
        assert b.dtype == dt and b.shape == a.shape and b.tobytes() == a.tobytes()
        assert b.flags.writeable and b.flags.owndata and b.flags.c_contiguous
    scalar = dt.type(1)
    assert decode(memoryview(encode(scalar, PKG)), PKG) == scalar
    assert type(decode(memoryview(encode(scalar, PKG)), PKG)) is dt.type


def test_objects_shared_values_generators_and_series():
    g = np.random.Generator(np.random.PCG64(np.random.SeedSequence(5).spawn(2)[1]))
    g.normal(size=7)
    arr = np.arange(4.0)
    series = np.polynomial.Chebyshev([1.0, -0.5, 0.25], domain=[2.0, 5.0])
    params = trajectory.TrajectoryParams(lat0_rad=0.3)
    noisy = imu.TriadErrors(bias=(1e-6, 0.0, 0.0), noise=(noise.AllanCoefficients(N=1e-5, K=1e-7),) * 3)
    model = imu.ImuModel(imu.ImuErrors(gyro=noisy, accel=noisy), seed=3)
    x, y = np.full(12, 0.01), np.zeros(12)
    for _ in range(5):
        model.step_into(x, 0.01, y)
    value = {"g": g, "again": g, "x": arr, "y": arr, "series": series, "p": params, "model": model}
    back = decode(memoryview(encode(value, PKG)), PKG, roots=[globals()])
    assert back["g"] is back["again"] and back["x"] is back["y"] and back["x"] is not arr
    assert np.array_equal(back["g"].normal(size=50), g.normal(size=50))         # the same stream
    assert back["g"].bit_generator.seed_seq.state == g.bit_generator.seed_seq.state
    t = np.linspace(2.0, 5.0, 11)
    assert np.array_equal(back["series"](t), series(t)) and type(back["series"]) is np.polynomial.Chebyshev
    assert back["p"] == params and type(back["p"]) is trajectory.TrajectoryParams
    m = back["model"]
    assert type(m) is imu.ImuModel and type(m.gyro) is imu.Triad and m.errors == model.errors
    assert np.shares_memory(m.gyro.cst, m.gyro.ws) and np.shares_memory(m.accel.st, m.accel.ws)
    rows = [[], []]
    for mod, out in ((model, rows[0]), (m, rows[1])):
        for _ in range(300):                    # across a new block of normals (Triad.Z_BLOCK)
            mod.step_into(x, 0.01, y)
            out.append(y.copy())
    assert np.array_equal(np.array(rows[0]), np.array(rows[1])) and np.std(np.array(rows[0])[:, 0]) > 0


def _valid() -> bytes:
    return pack(0, ("k", "b", "h"), encode({"a": [1, 2.0, "x"], "r": np.zeros(3), "g": (None,)}, PKG))


def _body(value_bytes: bytes) -> bytes:
    return seal(pack(0, ("k", "b", "h"), value_bytes))


def _decode_all(blob):
    kind, texts, body = unpack(blob)
    return decode(body, PKG, base=len(blob) - len(body))


def _s(text: str) -> bytes:
    b = text.encode()
    return b"S" + struct.pack("<I", len(b)) + b


def _obj(ref: str, attrs: bytes = b"M\0\0\0\0") -> bytes:
    return b"O" + _s(ref) + attrs


BAD_BODIES = {
    "unknown tag": (b"Q", "unknown tag"),
    "trailing": (b"NN", "trailing bytes"),
    "count beyond the bytes": (b"L" + struct.pack("<I", 2 ** 32 - 1), "entries, but only"),
    "dict count beyond": (b"M" + struct.pack("<I", 10 ** 9), "entries, but only"),
    "array bytes": (b"A\x01\x01" + struct.pack("<QQ", 3, 16) + b"\0" * 16, "declares 16 bytes"),
    "array absurd": (b"A\x01\x02" + struct.pack("<QQQ", 2 ** 40, 2 ** 40, 8), "declares 8 bytes"),
    "array dtype": (b"A\x63\x01" + struct.pack("<QQ", 1, 8) + b"\0" * 8, "unknown dtype code 99"),
    "array ndim": (b"A\x01\x40", "64 dimensions"),
    "bool bytes": (b"A\x0b\x01" + struct.pack("<QQ", 2, 2) + b"\x01\x02", "other than 0 and 1"),
    "text beyond": (b"S" + struct.pack("<I", 100) + b"abc", "100 bytes declared"),
    "text not UTF-8": (b"S" + struct.pack("<I", 2) + b"\xff\xfe", "not UTF-8"),
    "bigint": (b"J\x41" + b"\1" * 65, "an int of 65 bytes"),
    "forward reference": (b"L" + struct.pack("<I", 1) + b"R" + struct.pack("<I", 5), "a reference to value 5"),
    "duplicate key": (b"M" + struct.pack("<I", 2) + (_s("a") + b"N") * 2, "the dict key 'a' twice"),
    "key type": (b"M" + struct.pack("<I", 1) + b"D" + b"\0" * 8 + b"N", "a dict key of type float"),
    "deep": (b"L\1\0\0\0" * 60 + b"N", "nested deeper than"),
    "slice": (b"C" + b"D" + b"\0" * 8 + b"NN", "a slice of other than int"),
    "os.system": (_obj("os:system"), "not of the packages sins_core"),
    "builtins": (_obj("builtins:object"), "not of the packages sins_core"),
    "not loaded": (_obj("sins_core.nothing:X"), "is not loaded"),
    "no such class": (_obj("sins_core.imu:Nope"), "does not exist"),
    "a function": (_obj("sins_core.imu:errors_from_parameters"), "is not a class"),
    "a module": (_obj("sins_core.imu:np"), "is not a class"),
    "dunder path": (_obj("sins_core.imu:__class__"), "is not a class name"),
    "attribute name": (_obj("sins_core.trajectory:Track", b"M\1\0\0\0" + _s("a b") + b"N"), "attribute name 'a b'"),
    "dataclass field": (_obj("sins_core.trajectory:TrajectoryParams"), "no field"),
    "generator": (b"G" + _s("PCG64") + b"M\0\0\0\0" + b"N", "an invalid PCG64 state"),
    "bit generator": (b"G" + _s("Foo"), "unknown bit generator"),
    "series": (b"P" + _s("Chebyshev") + b"N", "without float coef"),
}


@pytest.mark.parametrize("case", sorted(BAD_BODIES))
def test_bad_bodies_are_refused_naming_the_defect(case):
    raw, message = BAD_BODIES[case]
    with pytest.raises(StateFormatError) as e:
        _decode_all(_body(raw))
    assert str(e.value).startswith("byte ") and message in str(e.value), str(e.value)


def test_every_truncation_and_extension_is_refused():
    blob = _valid()
    for n in range(len(blob)):
        with pytest.raises(StateFormatError):
            _decode_all(blob[:n])
        with pytest.raises(StateFormatError):
            _decode_all(seal(blob[:n]) if n > 60 else blob[:n])   # also with a digest that fits
    for extra in (b"\0", b"N", b"garbage"):
        with pytest.raises(StateFormatError, match="truncated, or trailing bytes"):
            _decode_all(blob + extra)
    assert _decode_all(blob)["a"] == [1, 2.0, "x"]


def test_header_defects_are_refused():
    blob = bytearray(_valid())
    cases = {"magic": (0, b"PICKLED!", "no SINSFMUS magic"), "version": (8, struct.pack("<H", 2), "version 2"),
             "kind": (10, struct.pack("<H", 9), "unknown kind 9"),
             "header length": (12, struct.pack("<I", 10 ** 6), "the header declares"),
             "body length": (16, struct.pack("<Q", 1), "the header declares")}
    for at, raw, message in cases.values():
        bad = bytearray(blob)
        bad[at:at + len(raw)] = raw
        with pytest.raises(StateFormatError, match=message):
            _decode_all(bytes(bad))
    flipped = bytearray(blob)
    flipped[-3] ^= 0x10
    with pytest.raises(StateFormatError, match="the digest does not match"):
        _decode_all(bytes(flipped))


# ---- pickles ------------------------------------------------------------------------------------
class _MakesFile:
    """A pickle payload: unpickling it calls open(path, 'w'), i.e. creates the file."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_a_pickle_is_refused_and_never_run(real_fmus, tmp_path):
    target = tmp_path / "created_by_the_pickle"
    payload = pickle.dumps(_MakesFile(target))
    wrapped = seal(pack(0, ("ins_slave.Ins", "", ""), payload))   # the same inside a valid-looking header
    c = Component(real_fmus["Ins"], "pickle")
    try:
        c.initialize({})
        for blob in (payload, pickle.dumps({"magic": "sins-fmu-state-1", "x": _MakesFile(target)}), wrapped):
            with fmulog.collecting() as log, pytest.raises(FMICallException) as e:
                c.fmu.deSerializeFMUstate(blob)
            assert e.value.status == ERROR, e.value
            assert "fmi2DeSerializeFMUstate" in fmulog.format_messages(log)
            assert not target.exists()
        c.fmu.doStep(0.0, 0.01)
    finally:
        c.free()
    assert not target.exists()


# ---- through fmpy on the real FMUs ----------------------------------------------------------------
def _instance_object(cls_name: str, instance_name: str):
    """The Python slave object pythonfmu made for ``instance_name`` (fmpy runs it in this process)."""
    found = [o for o in gc.get_objects()
             if type(o).__name__ == cls_name and getattr(o, "instance_name", None) == instance_name]
    assert len(found) == 1, found
    return found[0]


def _reencode(blob: bytes, cls, change=None, texts=None) -> bytes:
    """``blob`` decoded, its saved fields changed by ``change(values)``, encoded and sealed again."""
    kind, old_texts, body = unpack(blob)
    values = decode(body, PKG, roots=cls._code_namespaces())
    if change:
        change(values)
    return pack(kind, texts or old_texts, encode(values, PKG))


def _variants(blob: bytes, other_blob: bytes, cls) -> dict:
    """Bad states made from a valid one: (bytes, expected message fragment)."""
    kind, (key, build, bhash), body = unpack(blob)
    out_k = next(k for k, v in enumerate(v for v in cls.VARIABLES if v.type == "Real") if v.causality == "output")

    def nan_output(v):
        v["r"][out_k] = math.nan

    def short_i(v):
        v["i"].append(1)

    r_data = bytes(decode(body, PKG, roots=cls._code_namespaces())["r"].data)
    at = blob.index(r_data)
    bad_dims = bytearray(blob)   # before the data: tag, dtype code, ndim, its 1 dimension, byte count
    bad_dims[at - 16:at - 8] = struct.pack("<Q", 10 ** 6)
    return {
        "another model": (other_blob, "cannot be restored into"),
        "another build": (_reencode(blob, cls, texts=(key, str(uuid.uuid4()), bhash)), "FMU state of build"),
        "another bundle": (_reencode(blob, cls, texts=(key, build, "0" * 64)), "FMU state of bundled code"),
        "a build with a line break": (_reencode(blob, cls, texts=(key, "x\ny", bhash)), "FMU state of build 'x\\ny'"),
        "version": (seal(blob[:8] + struct.pack("<H", 7) + blob[10:]), "version 7"),
        "nan output": (_reencode(blob, cls, nan_output), "(must be finite)"),
        "store length": (_reencode(blob, cls, short_i), "field i"),
        "field missing": (_reencode(blob, cls, lambda v: v.pop("last_error")), "the saved fields are"),
        "truncated": (blob[:-1], "truncated, or trailing bytes"),
        "truncated and sealed": (pack(kind, (key, build, bhash), bytes(body)[:-5]), "refused: byte "),
        "trailing": (blob + b"N", "truncated, or trailing bytes"),
        "flipped": (blob[:-9] + bytes([blob[-9] ^ 4]) + blob[-8:], "the digest does not match"),
        "array size": (seal(bytes(bad_dims)), "declares"),
        "error kind": (pack(1, (key, build, bhash), b"it held a socket"),
                       "could not be serialized when it was saved: it held a socket"),
    }


def _run(c: Component, k0: int, n: int) -> np.ndarray:
    rows = []
    for k in range(k0, k0 + n):
        c.fmu.doStep(k * 0.01, 0.01)
        rows.append(c.outputs())
    return np.array(rows)


@pytest.mark.parametrize("name", NAMES)
def test_refusals_through_fmpy_leave_the_instance_usable(real_fmus, name):
    other = "Imu" if name != "Imu" else "Ins"
    a, b = Component(real_fmus[name], f"fmt_{name}"), Component(real_fmus[other], f"fmt_other_{name}")
    try:
        a.initialize({})
        b.initialize({})
        _run(a, 0, 3)
        st = a.fmu.getFMUstate()
        blob = a.fmu.serializeFMUstate(st)
        a.fmu.freeFMUstate(st)
        st = b.fmu.getFMUstate()
        other_blob = b.fmu.serializeFMUstate(st)
        b.fmu.freeFMUstate(st)
        # the build id is the GUID of the FMU this instance runs (its extracted modelDescription)
        assert unpack(blob)[1][1] == read_model_description(unzipped(real_fmus[name])).guid
        reference = _run(a, 3, 20)                      # the run from the saved state on
        cls = type(_instance_object(a.md.coSimulation.modelIdentifier, f"fmt_{name}"))
        variants = _variants(blob, other_blob, cls)
        if name == "Ins":   # well formed and sealed, but no run makes it: the next doStep would never end
            variants["a step proposal of 0"] = (_reencode(blob, cls, lambda v: setattr(v["core"], "h_try", 0.0)),
                                                "core.h_try = 0.0 s")
        for case, (bad, message) in variants.items():
            with fmulog.collecting() as log, pytest.raises(FMICallException) as e:
                a.fmu.deSerializeFMUstate(bad)
            text = fmulog.format_messages(log)
            assert e.value.status == ERROR and message in text, (case, e.value.status, text)
            errors = [m for _, status, _, m in log if status == ERROR]
            assert len(errors) == 1 and "\n" not in errors[0].strip(), (case, errors)   # one line
        good = a.fmu.deSerializeFMUstate(blob)
        a.fmu.setFMUstate(good)
        again = _run(a, 3, 20)
        a.fmu.freeFMUstate(good)
    finally:
        a.free()
        b.free()
    assert np.array_equal(again, reference)


def test_an_unencodable_state_is_an_error_at_serialization(real_fmus):
    c = Component(real_fmus["Ins"], "unencodable")
    try:
        c.initialize({})
        _instance_object("Ins", "unencodable").core.extra = {1, 2}    # a set: not in the format
        st = c.fmu.getFMUstate()
        with fmulog.collecting() as log, pytest.raises(FMICallException) as e:
            c.fmu.serializeFMUstate(st)
        assert e.value.status == ERROR
        text = fmulog.format_messages(log)
        assert "fmi2SerializeFMUstate: the FMU state could not be serialized" in text and "set" in text, text
        c.fmu.freeFMUstate(st)
        c.fmu.doStep(0.0, 0.01)
    finally:
        c.free()


def test_a_host_buffer_smaller_than_the_state_is_an_error(real_fmus):
    c = Component(real_fmus["Imu"], "small_buffer")
    try:
        c.initialize({})
        st = c.fmu.getFMUstate()
        n = ctypes.c_size_t()
        raw = c.fmu._functions
        assert raw["fmi2SerializedFMUstateSize"](c.fmu.component, st, ctypes.byref(n)) == 0
        buf = ctypes.create_string_buffer(n.value)
        with fmulog.collecting() as log:
            assert raw["fmi2SerializeFMUstate"](c.fmu.component, st, buf, n.value - 1) == ERROR
        assert f"a buffer of {n.value - 1} bytes; the state needs {n.value}" in fmulog.format_messages(log)
        assert raw["fmi2SerializeFMUstate"](c.fmu.component, st, buf, n.value) == 0
        assert buf.raw[:8] == b"SINSFMUS"
        got = fmi2FMUstate()
        assert raw["fmi2DeSerializeFMUstate"](c.fmu.component, buf, n.value, ctypes.byref(got)) == 0
        c.fmu.freeFMUstate(got)
        c.fmu.freeFMUstate(st)
    finally:
        c.free()


def test_the_build_id_file_is_the_one_the_builder_writes():
    assert bundle.BUILD_ID_FILE == GUID_FILE


def test_without_the_bootstrap_a_refusal_is_a_str_that_set_refuses():
    """pythonfmu's own binary (the fallback build) hands the hook's str on as the state:
    fmi2SetFMUstate then refuses it with the same message (fmi2Fatal there)."""
    s = Trajectory(instance_name="direct")
    got = Trajectory._fmu_state_from_bytes(b"junk")
    assert isinstance(got, str) and "4 bytes: shorter than the 24-byte header" in got, got
    with pytest.raises(Exception, match="shorter than the 24-byte header"):
        s._set_fmu_state(got)
