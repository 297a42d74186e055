"""Property-based fuzzing of every reader and parser (Hypothesis).

Each property starts from a valid file made here, applies an arbitrary mutation (bytes flipped,
inserted, deleted, lines duplicated, digits made full-width, the file truncated, ...) and
requires either a valid result (finite values) or the module's own error type with a message:
no other exception, no NaN. ``make test`` runs a small budget (``SINS_FUZZ_EXAMPLES``, default
25 examples per property); ``make fuzz`` a large one.
"""

from __future__ import annotations

import ast
import math
import os
from pathlib import Path

import numpy as np
import pytest
from fuzz_inputs import (
    FUZZ,
    SSD_PATH,
    N,
    check_parameters,
    check_record,
    mutate,
    mutations,
    valid_arrays,
    valid_csv,
    valid_mat,
    valid_npz,
    valid_psins,
    valid_ssm_bytes,
    valid_ssp_bytes,
    valid_ssv,
)
from hypothesis import given
from hypothesis import strategies as st

from sins_fmu.ssp import Parameter, SspError, extract_ssp, read_ssv, read_system_structure
from sins_fmu.ssp.ssm import map_names, parse_mapping, transform
from sins_fmu.ssp.sspxml import parse_xml
from sins_fmu.ssp.units import convert

# --------------------------------------------------------------------------------------------
# mutations of a valid file










# --------------------------------------------------------------------------------------------
# valid files















# --------------------------------------------------------------------------------------------
# the record readers


@FUZZ
@given(ops=mutations)
def test_fuzz_csv(tmp_path_factory, ops):
    d = tmp_path_factory.mktemp("csv")
    src = valid_csv(d / "ok.csv")
    bad = d / "bad.csv"
    bad.write_bytes(mutate(src.read_bytes(), ops))
    check_record(bad)


@FUZZ
@given(ops=mutations)
def test_fuzz_psins(tmp_path_factory, ops):
    d = tmp_path_factory.mktemp("imu")
    src = valid_psins(d / "ok.imu")
    bad = d / "bad.imu"
    bad.write_bytes(mutate(src.read_bytes(), ops))
    check_record(bad)


@FUZZ
@given(ops=mutations)
def test_fuzz_npz_bytes(tmp_path_factory, ops):
    d = tmp_path_factory.mktemp("npz")
    src = valid_npz(d / "ok.npz")
    bad = d / "bad.npz"
    bad.write_bytes(mutate(src.read_bytes(), ops))
    check_record(bad)


_DTYPES = st.sampled_from(["<f8", ">f8", "<f4", "<i8", "u1", "<c16", "<m8[ms]", "<M8[s]", "S4", "U3", "?", "O"])
_SHAPES = st.sampled_from([(N,), (N, 6), (N, 1), (), (0,), (N, 6, 1), (N - 1, 6), (2 * N,)])
_KEYS = st.sampled_from(["t_s", "rate", "incr", "col_alt_aid_m", "col_truth_x", "meta", "other"])


@FUZZ
@given(members=st.dictionaries(_KEYS, st.tuples(_DTYPES, _SHAPES), min_size=1, max_size=5),
       meta=st.one_of(st.none(), st.sampled_from(['{"axes": "y,z,x"}', "[1, 2]", "not json", "[" * 5000,
                                                   '{"axes": 3}', '{"truth_grid": "nan,nan,nan"}'])))
def test_fuzz_npz_arrays(tmp_path_factory, members, meta):
    """Arrays of every dtype and shape (object arrays are pickled by savez: refused)."""
    d = tmp_path_factory.mktemp("npza")
    t, rate, incr, _ = valid_arrays()
    base = {"t_s": t, "rate": rate, "incr": incr}
    arrays = dict(base)
    for k, (dt, shape) in members.items():
        if dt == "O":
            a = np.empty(shape, dtype=object)
        else:
            a = np.zeros(shape, dtype=dt) if not shape or shape[0] != N else np.resize(base.get(k, t), shape).astype(dt)
        arrays[k] = a
    if meta is not None:
        arrays["meta"] = np.array(meta)
    path = d / "x.npz"
    with open(path, "wb") as f:
        np.savez(f, **arrays)
    check_record(path)


@FUZZ
@given(ops=mutations)
def test_fuzz_mat_bytes(tmp_path_factory, ops):
    d = tmp_path_factory.mktemp("mat")
    src = valid_mat(d / "ok.mat")
    bad = d / "bad.mat"
    bad.write_bytes(mutate(src.read_bytes(), ops))
    check_record(bad)


@FUZZ
@given(kind=st.sampled_from(["string", "cell", "struct", "complex", "wide", "huge", "nan", "1d", "int"]))
def test_fuzz_mat_variables(tmp_path_factory, kind):
    d = tmp_path_factory.mktemp("matv")
    t = 0.01 * np.arange(1, N + 1)
    good = np.column_stack([np.full((N, 6), 1e-5), t])
    mimu = {"string": "abc", "cell": np.array([[1.0], "x"], dtype=object),
            "struct": {"a": 1.0}, "complex": good + 1j, "wide": np.zeros((N, 9)),
            "huge": np.column_stack([np.full((N, 6), 1e308), t]), "nan": good * np.nan,
            "1d": t, "int": (good * 1000).astype(np.int32)}[kind]
    check_record(valid_mat(d / f"{kind}.mat", mimu))


# --------------------------------------------------------------------------------------------
# SSV, SSD, SSP






@FUZZ
@given(ops=mutations)
def test_fuzz_ssv(tmp_path_factory, ops):
    d = tmp_path_factory.mktemp("ssv")
    src = valid_ssv(d / "ok.ssv")
    data = mutate(src.read_bytes(), ops)
    try:
        check_parameters(read_ssv(data, what="bad.ssv"))
    except SspError as e:
        assert str(e).strip()




@FUZZ
@given(ops=mutations)
def test_fuzz_ssd(tmp_path_factory, ops):
    d = tmp_path_factory.mktemp("ssd")
    ssd = d / "SystemStructure.ssd"
    with open(SSD_PATH, "rb") as f:
        ssd.write_bytes(mutate(f.read(), ops))
    try:
        s = read_system_structure(ssd, validate=True)
    except SspError as e:
        assert str(e).strip()
        return
    assert s.stop_time is None or math.isfinite(s.stop_time)
    assert s.step_size is None or math.isfinite(s.step_size)




@FUZZ
@given(ops=mutations)
def test_fuzz_ssp(tmp_path_factory, ops):
    d = tmp_path_factory.mktemp("ssp")
    with open(SSD_PATH, "rb") as f:
        data = mutate(valid_ssp_bytes(f.read()), ops)
    path = d / "bad.ssp"
    path.write_bytes(data)
    before = set(os.listdir(d))
    try:
        out = extract_ssp(path, dest=d / "x")
    except SspError as e:
        assert str(e).strip()
        return
    assert (out / "SystemStructure.ssd").is_file()
    assert "other.bin" not in {p.name for p in out.rglob("*")}  # never referenced: never extracted
    assert before <= set(os.listdir(d))


#: the parameter set a mapping is applied to, and the types and units of its targets
SSM_SOURCES = {"drift": Parameter("drift", "Real", 0.01, "deg/h"), "raw": Parameter("raw", "Real", 3.0, "deg/h"),
               "instance": Parameter("instance", "Integer", 7), "mech": Parameter("mech", "String", "quat")}
SSM_TARGETS = {"gyro_bias_x_radps": ("Real", "rad/s"), "gyro_bias_y_radps": ("Real", "rad/s"),
               "gyro_bias_z_radps": ("Real", "rad/s"), "seed": ("Integer", ""), "algorithm": ("String", "")}


@FUZZ
@given(ops=mutations)
def test_fuzz_ssm(ops):
    """A mutated parameter mapping: validated and parsed, applied to a parameter set and
    transformed for its targets, gives finite values of the targets' types, or SspError /
    ValueError (what the parameter layer reports with the entry) with a message."""
    data = mutate(valid_ssm_bytes(), ops)
    try:
        entries = parse_mapping(parse_xml(data, "bad.ssm"), "bad.ssm")
        items = map_names(SSM_SOURCES, entries)
    except SspError as e:
        assert str(e).strip()
        return
    for name, p, entry in items:
        if entry is None or name not in SSM_TARGETS:
            continue  # unmapped, or a target the parameter layer refuses by name
        type_, unit = SSM_TARGETS[name]
        try:
            out = transform(entry, p, type_, unit, {}, ())
        except ValueError as e:
            assert str(e).strip()
            continue
        assert out.type in (type_, "Integer", "Real", "String", "Boolean")
        if out.type == "Real":
            assert math.isfinite(out.value)


_UNIT_ATOMS = st.sampled_from(["deg", "h", "s", "rad", "m", "ppm", "mg", "ug", "Hz", "furlong", "1",
                               "sqrt(h)", "sqrt(Hz)", "s2", "s^-1", "kg", "(", ")", "/", ".", "*", "^", "2", "-"])


@FUZZ
@given(unit=st.lists(_UNIT_ATOMS, min_size=1, max_size=6).map("".join),
       target=st.sampled_from(["rad/s", "rad", "1", "m/s2", "rad/sqrt(s)", "m/s/sqrt(s)", "s"]),
       value=st.floats(-1e6, 1e6))
def test_fuzz_units(unit, target, value):
    try:
        x = convert(value, unit, target)
    except ValueError as e:
        assert unit in str(e)
        return
    assert math.isfinite(x)


def test_no_fuzz_module_imports_a_test_module():
    """Shared helpers live in fuzz_inputs.py: importing a test module runs (and collects) its
    tests twice and ties one file's fixed cases to another's private names."""
    here = Path(__file__).parent
    found = []
    for path in sorted(here.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            found += [f"{path.name}: {n}" for n in names if n.split(".")[0].startswith("test_")]
    assert found == []


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(pytest.main([__file__, "-q"]))
