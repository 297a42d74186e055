"""Property-based fuzzing of every reader and parser (Hypothesis).

Each property starts from a valid file made here, applies an arbitrary mutation (bytes flipped,
inserted, deleted, lines duplicated, digits made full-width, the file truncated, ...) and
requires either a valid result (finite values) or the module's own error type with a message:
no other exception, no NaN. ``make test`` runs a small budget (``SINS_FUZZ_EXAMPLES``, default
25 examples per property); ``make fuzz`` a large one.
"""

from __future__ import annotations

import ast
import dataclasses
import math
import os
import re
import time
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
from hypothesis import event, given
from hypothesis import strategies as st

from sins_fmu.exceptions import InputError
from sins_fmu.noise.imu_spec import from_kalibr, to_parameters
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


# --------------------------------------------------------------------------------------------
# Kalibr imu.yaml (sins-fmu imu-spec make --kalibr)

_KALIBR_KEYS = ("accelerometer_noise_density", "accelerometer_random_walk", "gyroscope_noise_density",
                "gyroscope_random_walk", "update_rate", "rostopic")
_YAML_WORDS = st.sampled_from(["yes", "no", "true", "False", "on", "off", "~", "null", "", ".inf", "-.inf", ".nan",
                               "0x1F", "0o17", "1_000", "190:20:30", "2001-12-14", "'1e-3'", '"2e-3"', "1e-3",
                               "1.86e-03", "2.66e-05", "200.0", "-1e-4", "1e308", "4.9e-324", "/imu0", "&a 1.0",
                               "*a", "!!float 1", "!!python/object:os.system", "{a: 1}", "[1, 2]", "? x"])
_YAML_SCALAR = st.one_of(
    _YAML_WORDS,
    st.floats().map(repr),
    st.integers(-(10 ** 600), 10 ** 600).map(str),                               # big integers
    st.tuples(st.sampled_from("9a-. [{&*"), st.integers(1, 70_000)).map(lambda c: c[0] * c[1]),  # long scalars
)


@st.composite
def _yaml_value(draw):
    v = draw(_YAML_SCALAR)
    depth = draw(st.integers(0, 3) | st.integers(0, 40_000))                    # random nesting depth
    style = draw(st.sampled_from(["flow", "map", "block"]))
    if depth and style == "flow":
        return "[" * depth + v + "]" * depth
    if depth and style == "map":
        return "{a: " * depth + v + "}" * depth
    if depth:
        return "".join(f"\n{'  ' * (k + 1)}- " for k in range(min(depth, 300))) + v
    return v


@st.composite
def _kalibr_text(draw):
    lines = []
    if draw(st.integers(0, 5)) == 0:                      # an alias bomb of some levels, used as a value below
        levels = draw(st.integers(1, 9))
        names = [f"l{k}" for k in range(levels + 1)]
        lines.append(f"{names[0]}: &{names[0]} [lol, lol, lol, lol, lol, lol, lol, lol, lol]")
        lines += [f"{b}: &{b} [{', '.join([f'*{a}'] * 9)}]" for a, b in zip(names, names[1:])]
    doc = dict(zip(_KALIBR_KEYS, ("1.86e-03", "4.33e-04", "1.87e-04", "2.66e-05", "200.0", "/imu0")))
    for _ in range(max(0, draw(st.integers(0, 8)) - 4)):   # hostile values, none in half the documents
        k = draw(st.sampled_from(_KALIBR_KEYS + ("other", "other2")))
        doc[k] = draw(st.integers(0, 9).flatmap(lambda i: st.sampled_from(["*l0", "*l9"]) if i == 0 else _yaml_value()))
    if draw(st.integers(0, 9)) == 0:                      # a key missing
        doc.pop(draw(st.sampled_from(_KALIBR_KEYS)))
    lines += [f"{k}: {v}" for k, v in doc.items()]
    if draw(st.integers(0, 9)) == 0:                      # a key twice
        lines.insert(draw(st.integers(0, len(lines))), draw(st.sampled_from(_KALIBR_KEYS)) + ": 1.0e-3")
    return "\n".join(lines) + "\n"


@FUZZ
@given(text=_kalibr_text(), ops=st.integers(0, 3).flatmap(lambda i: mutations if i == 0 else st.none()))
def test_fuzz_kalibr_yaml(tmp_path_factory, text, ops):
    """A Kalibr imu.yaml of random nesting depth, aliases (bombs), long scalars, big integers and
    booleans where numbers are meant: a Datasheet of finite figures whose parameters are finite,
    or InputError with a one-line message; fast either way."""
    path = tmp_path_factory.mktemp("kalibr") / "imu.yaml"
    data = text.encode("utf-8")
    path.write_bytes(mutate(data, ops) if ops else data)
    t0 = time.perf_counter()
    try:
        ds = from_kalibr(path)
    except InputError as e:
        event("refused: " + re.sub(r"\S*imu.yaml: (line \d+: )?", "", str(e))[:50])
        assert str(e).strip() and "\n" not in str(e)
        assert time.perf_counter() - t0 < 2.0
        return
    event("read")
    assert time.perf_counter() - t0 < 2.0
    figures = dataclasses.asdict(ds)
    assert all(math.isfinite(v) and v >= 0 for k, v in figures.items() if k != "bi_convention")
    assert all(math.isfinite(v) for v in to_parameters(ds).values())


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
