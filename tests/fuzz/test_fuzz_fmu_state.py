"""Fuzz of fmi2DeSerializeFMUstate (fmu_adapter.state_codec, the C bootstrap's header check) on
the four real FMUs through fmpy, in this process: a crash fails the run.

Each property starts from a valid serialized state of an initialized FMU that has stepped, and
requires fmi2Error (never fmi2OK, fmi2Fatal or a crash) with one logged line naming
fmi2DeSerializeFMUstate, and afterwards the instance still restores the valid state and
continues bit for bit like the uninterrupted run:

* mutated bytes (fuzz_inputs.mutations: flips, insertions, deletions, truncation, tokens);
* defects behind a digest that fits (what a deliberate writer can make): a truncated or
  extended body, another format version, model, build or bundle hash, NaN or inf in a Real that
  must be finite, a store of the wrong length, a field of the wrong type, a wrong array size,
  an unknown tag, a wrong count.

    SINS_FUZZ_EXAMPLES=2000 python -m pytest tests/fuzz/test_fuzz_fmu_state.py
"""
from __future__ import annotations

import gc
import math
import struct

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fuzz_inputs import FUZZ, mutate, mutations
from hypothesis import assume, given
from hypothesis import strategies as st

from fmu_adapter.state_codec import decode, encode, pack, seal, unpack
from fmu_harness import Component, forget_stale_submodules
from sins_fmu.cosim import fmulog

NAMES = ("Trajectory", "Imu", "Ins", "ImuPlayback")
PKG = ("sins_core",)
ERROR = 3
H = 0.01
K0, N = 3, 5      # saved after K0 steps; the reference continues N steps


def _run(c: Component, k0: int, n: int) -> np.ndarray:
    rows = []
    for k in range(k0, k0 + n):
        c.fmu.doStep(k * H, H)
        rows.append(c.outputs())
    return np.array(rows)


def _namespaces(c: Component) -> list:
    """The code namespaces of the slave class running ``c`` (fmpy runs it in this process), for
    decoding its states here (fmu_adapter.state_codec.loaded_modules)."""
    found = {type(o) for o in gc.get_objects()
             if type(o).__name__ == c.md.coSimulation.modelIdentifier and getattr(o, "instance_name", None)
             == c.fmu.instanceName}
    assert len(found) == 1, found
    return found.pop()._code_namespaces()


@pytest.fixture(scope="module")
def fmus(real_fmus):
    """{name: (component, valid blob, the N rows after it, code namespaces)}: one initialized
    instance per FMU."""
    forget_stale_submodules()
    out, made = {}, []
    try:
        for name in NAMES:
            c = Component(real_fmus[name], f"fuzz_state_{name}")
            made.append(c)
            c.initialize({})
            _run(c, 0, K0)
            s = c.fmu.getFMUstate()
            blob = c.fmu.serializeFMUstate(s)
            c.fmu.freeFMUstate(s)
            out[name] = (c, blob, _run(c, K0, N), _namespaces(c))
        yield out
    finally:
        for c in made:
            c.free()


def _refused_and_usable(c: Component, bad: bytes, blob: bytes, ref: np.ndarray) -> None:
    with fmulog.collecting() as log, pytest.raises(FMICallException) as e:
        c.fmu.deSerializeFMUstate(bad)
    messages = [m for inst, status, cat, m in log if status == ERROR]
    assert e.value.status == ERROR, (e.value.status, fmulog.format_messages(log))
    assert len(messages) == 1 and "\n" not in messages[0].strip(), messages
    assert "fmi2DeSerializeFMUstate" in messages[0], messages
    s = c.fmu.deSerializeFMUstate(blob)          # the instance is still usable
    c.fmu.setFMUstate(s)
    c.fmu.freeFMUstate(s)
    assert np.array_equal(_run(c, K0, N), ref)


@FUZZ
@given(name=st.sampled_from(NAMES), ops=mutations)
def test_fuzz_mutated_states_are_refused(fmus, name, ops):
    c, blob, ref, _ = fmus[name]
    bad = mutate(blob, ops)
    assume(bad != blob)
    _refused_and_usable(c, bad, blob, ref)


KINDS = ("truncate", "extend", "version", "model", "build", "bundle", "non-finite", "store length",
         "field type", "array size", "tag", "count")


def _sealed_defect(blob: bytes, kind: str, n: int, text: str, roots) -> bytes:
    """``blob`` with the defect ``kind`` (of KINDS but non-finite), sealed: its digest fits."""
    fmt, (key, build, bhash), body = unpack(blob)
    body = bytes(body)
    values = decode(memoryview(body), PKG, roots=roots)
    if kind == "truncate":
        return pack(fmt, (key, build, bhash), body[:n % len(body)])
    if kind == "extend":
        return pack(fmt, (key, build, bhash), body + struct.pack("<Q", n)[:1 + n % 8])
    if kind == "version":
        return seal(blob[:8] + struct.pack("<H", 2 + n % 65534) + blob[10:])
    if kind in ("model", "build", "bundle"):
        texts = [key, build, bhash]
        i = ("model", "build", "bundle").index(kind)
        texts[i] = text if text != texts[i] else text + "x"
        return pack(fmt, tuple(texts), body)
    if kind == "store length":
        store = ("r", "i", "b", "s")[n % 4]
        v = values[store]
        values[store] = (np.append(v, 0.0) if store == "r" else v + [v[0] if v else 0]) if n % 8 < 4 \
            else (v[:-1] if len(v) else ([1] if store != "r" else np.zeros(1)))
        return pack(fmt, (key, build, bhash), encode(values, PKG))
    if kind == "field type":
        field = ("start_time", "stop_time", "_initialized", "last_error", "r", "i")[n % 6]
        values[field] = (text, float("nan"), 1, None, list(values["r"]), ("x",))[n % 6]
        return pack(fmt, (key, build, bhash), encode(values, PKG))
    if kind == "array size":
        r = bytes(values["r"].data)
        at = blob.index(r)
        bad = bytearray(blob)
        field = (at - 16, at - 8)[n % 2]            # its dimension, or its byte count
        old = struct.unpack_from("<Q", bad, field)[0]
        bad[field:field + 8] = struct.pack("<Q", old + 1 + n % (1 << 40))
        return seal(bytes(bad))
    if kind == "tag":
        tag = bytes([n % 256])
        assume(tag != b"M")
        return pack(fmt, (key, build, bhash), tag + body[1:])
    count = struct.unpack_from("<I", body, 1)[0]    # the saved fields' dict count
    return pack(fmt, (key, build, bhash), body[:1] + struct.pack("<I", (count + 1 + n) % (1 << 32)) + body[5:])


@FUZZ
@given(name=st.sampled_from(NAMES), kind=st.sampled_from(KINDS), n=st.integers(0, 1 << 40),
       x=st.sampled_from([math.nan, math.inf, -math.inf]),
       text=st.text(st.characters(blacklist_categories=("Cs",)), max_size=40))
def test_fuzz_sealed_defects_are_refused(fmus, name, kind, n, x, text):
    c, blob, ref, roots = fmus[name]
    if kind == "non-finite":   # where a non-finite value is refused: every Real but the inputs
        reals = [v for v in c.md.modelVariables if v.type == "Real"]
        finite = [k for k, v in enumerate(reals) if v.causality != "input"]
        values = decode(unpack(blob)[2], PKG, roots=roots)
        assume(np.isfinite(values["r"][finite]).all())
        r = values["r"]
        r[finite[n % len(finite)]] = x
        fmt, texts, _ = unpack(blob)
        bad = pack(fmt, texts, encode(values, PKG))
    else:
        bad = _sealed_defect(blob, kind, n, text, roots)
    assume(bad != blob)
    _refused_and_usable(c, bad, blob, ref)
