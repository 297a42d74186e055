"""Inputs of the fuzz harness: valid files of every format the readers and parsers take, the
mutations applied to them, and the check of a reader's result (finite values or its own error).
Shared by tests/fuzz/test_fuzz.py, tests/fuzz/test_fuzz_cases*.py and tests/fuzz/fuzz_cli.py;
the hand-made zip archives (``raw_zip``, ``deflate``, ``zero_deflate``) of the zip-bomb cases."""

from __future__ import annotations

import io
import os
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from repo_paths import ROOT
from sins_core import records
from sins_core.records import RecordError
from sins_fmu.ssp import write_ssv

EXAMPLES = int(os.environ.get("SINS_FUZZ_EXAMPLES", "25"))


FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=EXAMPLES <= 25,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                       HealthCheck.data_too_large])


OPS = ("flip", "insert", "delete", "dup_line", "drop_line", "fullwidth", "truncate", "replace_token")


TOKENS = [b"nan", b"inf", b"-1e308", b"1e308", b"1e-300", b"", b",", b"\xef\xbb\xbf", b"\xff\xfe",
           b"\x00", b"0x10", b"1_000", b"\xef\xbc\x91", b"# axes = y,z,x", b"# kind = rate", b"1.5",
           b"-0", b"9" * 400, b"\r", b"\"", b"]", b"[", b"<", b"&e;", b"&amp;", b"\n\n"]


mutation = st.tuples(st.sampled_from(OPS), st.integers(0, 1 << 30), st.integers(0, 1 << 30),
                     st.one_of(st.binary(max_size=6), st.sampled_from(TOKENS)))


mutations = st.lists(mutation, min_size=1, max_size=4)


def mutate(data: bytes, ops) -> bytes:
    b = bytearray(data)
    for op, i, j, extra in ops:
        n = len(b)
        if n == 0:
            b += extra
            continue
        i %= n
        if op == "flip":
            b[i] ^= 1 << (j % 8)
        elif op == "insert":
            b[i:i] = extra
        elif op == "delete":
            del b[i:i + 1 + j % 16]
        elif op == "truncate":
            del b[i:]
        elif op == "replace_token":
            k = i
            while k < n and chr(b[k]) not in " ,\n\t\"=":
                k += 1
            b[i:k] = extra
        else:
            lines = bytes(b).split(b"\n")
            k = i % len(lines)
            if op == "dup_line":
                lines.insert(k, lines[k])
            elif op == "drop_line":
                del lines[k]
            elif op == "fullwidth":  # the first ASCII digit of the line -> its full-width form
                line = lines[k]
                for p, c in enumerate(line):
                    if 48 <= c <= 57:
                        lines[k] = line[:p] + chr(0xFF10 + c - 48).encode() + line[p + 1:]
                        break
            b = bytearray(b"\n".join(lines))
    return bytes(b)


def finite(a) -> bool:
    return a is None or bool(np.all(np.isfinite(np.asarray(a, float))))


def check_record(path):
    """A record read, taken to body axes and resampled, or a RecordError with a message."""
    try:
        rec = records.read_record(path)
        body = records.to_body(rec)
        rs = records.Resampler(body)
    except RecordError as e:
        assert str(e).strip()
        return None
    assert finite(rec.t) and finite(rec.rate) and finite(rec.incr)
    assert all(finite(c) for c in rec.columns.values())
    assert finite(body.rate) and finite(body.incr)
    assert rs is not None
    return rec


N = 8


def valid_arrays():
    t = 0.01 * np.arange(N)
    rate = np.linspace(-1.0, 1.0, N * 6).reshape(N, 6)
    incr = rate * 0.01
    cols = {"alt_aid_m": np.full(N, 100.0), "truth_alt_m": np.linspace(0, 1, N)}
    return t, rate, incr, cols


def valid_csv(path):
    t, rate, incr, cols = valid_arrays()
    return records.write_csv(path, t, rate=rate, incr=incr, columns=cols,
                             meta={"axes": "x,y,z", "truth_grid": "0.1,0.2,0.3"})


def valid_npz(path, **override):
    t, rate, incr, cols = valid_arrays()
    return records.write_npz(path, t, rate=rate, incr=incr, columns=cols, meta={"axes": "x,y,z"})


PSINS_HEAD = ("% PSINS test record\n0.0 0.0 -90.6 0.0 0.0 0.0\n34.2 108.9 380.0 0.0 10.0 9.780327\n"
              "0.1 0.1 0.1 125.0 125.0 125.0\n")


def valid_psins(path):
    rows = "".join(f"{k % 3} {-k % 5} 2 0 {k % 2} 80\n" for k in range(N))
    path.write_text(PSINS_HEAD + rows)
    return path


def valid_mat(path, mimu=None):
    from scipy.io import savemat  # noqa: PLC0415 - scipy.io only for the .mat cases

    t = 0.01 * np.arange(1, N + 1)
    mimu = np.column_stack([np.full((N, 6), 1e-5), t]) if mimu is None else mimu
    savemat(str(path), {"mimu": mimu})
    return path


def valid_ssv(path):
    return write_ssv(path, {"Imu.gyro_bias_x_radps": 1e-6, "Imu.seed": 3, "Imu.enabled": True,
                            "Imu.model": "real"}, name="fuzz")


def check_parameters(params):
    for p in params.values():
        assert p.type in ("Real", "Integer", "Boolean", "String")
        if p.type == "Real":
            assert isinstance(p.value, float)


SSD_PATH = str(ROOT / "ssp" / "system.ssd")


def valid_ssp_bytes(ssd_bytes: bytes) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", ssd_bytes)
        for comp in ("Trajectory", "Imu", "Ins"):
            zf.writestr(f"resources/{comp}.fmu", b"PK not really an fmu " * 20)
        zf.writestr("resources/other.bin", b"\0" * 5000)
    return buf.getvalue()


SSM_NS = ('xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" '
          'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"')


def valid_ssm_bytes() -> bytes:
    """A parameter mapping with every kind of entry: a rename, a linear transformation with
    and without unit conversion, an Integer and an enumeration table."""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping {SSM_NS} version="1.0">
  <ssm:MappingEntry source="drift" target="gyro_bias_x_radps"/>
  <ssm:MappingEntry source="drift" target="gyro_bias_y_radps">
    <ssc:LinearTransformation factor="2.0" offset="1e-7"/>
  </ssm:MappingEntry>
  <ssm:MappingEntry source="raw" target="gyro_bias_z_radps" suppressUnitConversion="true">
    <ssc:LinearTransformation factor="1e-6"/>
  </ssm:MappingEntry>
  <ssm:MappingEntry source="instance" target="seed">
    <ssc:IntegerMappingTransformation>
      <ssc:MapEntry source="1" target="11"/><ssc:MapEntry source="7" target="42"/>
    </ssc:IntegerMappingTransformation>
  </ssm:MappingEntry>
  <ssm:MappingEntry source="mech" target="algorithm">
    <ssc:EnumerationMappingTransformation>
      <ssc:MapEntry source="quat" target="quaternion"/>
    </ssc:EnumerationMappingTransformation>
  </ssm:MappingEntry>
</ssm:ParameterMapping>
""".encode()


def raw_zip(path, members):
    """A zip written by hand: ``members`` = [(name, raw deflate data, crc, size)] (method 8)."""
    out, central = io.BytesIO(), []
    for name, data, crc, size in members:
        off = out.tell()
        n = name.encode()
        out.write(struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, 8, 0, 0x21, crc, len(data), size, len(n), 0))
        out.write(n + data)
        central.append(struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, 8, 0, 0x21, crc, len(data),
                                   size, len(n), 0, 0, 0, 0, 0o644 << 16, off) + n)
    start = out.tell()
    out.write(b"".join(central))
    out.write(struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(members), len(members), out.tell() - start,
                          start, 0))
    Path(path).write_bytes(out.getvalue())


def deflate(data: bytes) -> tuple:
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    return c.compress(data) + c.flush(), zlib.crc32(data), len(data)


def zero_deflate(prefix: bytes, chunks: int, chunk: int = 1 << 24) -> tuple:
    """``(raw deflate data, crc, size)`` of ``prefix`` + ``chunks`` x ``chunk`` zero bytes, made
    without compressing them all: after a full flush every block of zeros compresses alike."""
    zeros = bytes(chunk)
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    head = c.compress(prefix) + c.flush(zlib.Z_FULL_FLUSH)
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    block = c.compress(zeros) + c.flush(zlib.Z_FULL_FLUSH)
    crc = zlib.crc32(prefix)
    for _ in range(chunks):
        crc = zlib.crc32(zeros, crc)
    return head + block * chunks + zlib.compressobj(9, zlib.DEFLATED, -15).flush(), crc, len(prefix) + chunks * chunk
