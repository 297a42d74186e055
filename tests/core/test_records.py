"""sins_core.records: readers, checks, axis mapping, conservative resampling (no FMI)."""
import json
import math
import re

import numpy as np
import pytest

from repo_paths import LASERGYRO, MEMS
from sins_core import records
from sins_core.records import RecordError, Resampler


def _rec(t, rate=None, incr=None, **kw):
    t = np.asarray(t, float)
    return records.check_nodes(records.Record("test", "csv", t, np.arange(1, len(t) + 1),
                                              rate=rate, incr=incr, **kw))


def _signal(t):
    """A smooth test signal: rate and its exact integral, 6 channels."""
    w = np.array([0.7, 1.3, 2.1, 0.5, 1.7, 2.9])
    ph = np.array([0.1, 0.4, 0.9, 1.3, 2.0, 2.5])
    t = np.asarray(t, float)[:, None]
    return np.sin(w * t + ph), (np.cos(ph) - np.cos(w * t + ph)) / w


# ---- formats -------------------------------------------------------------------------------

def test_csv_and_npz_round_trip_exact(tmp_path):
    rng = np.random.default_rng(1)
    t = np.arange(50) * 0.01
    rate, incr = rng.normal(size=(50, 6)), rng.normal(size=(50, 6)) * 1e-3
    cols = {"alt_aid_m": rng.normal(size=50), "truth_lat_rad": rng.normal(size=50)}
    for write, read in ((records.write_csv, records.read_record), (records.write_npz, records.read_record)):
        f = write(tmp_path / ("r.csv" if write is records.write_csv else "r.npz"), t, rate, incr,
                  cols, {"axes": "x,y,z"})
        rec = read(f)
        assert rec.kind == "both"
        assert np.array_equal(rec.t, t) and np.array_equal(rec.rate, rate)
        assert np.array_equal(rec.incr, incr)
        assert np.array_equal(rec.columns["alt_aid_m"], cols["alt_aid_m"])
        assert np.array_equal(rec.columns["truth_lat_rad"], cols["truth_lat_rad"])


def test_csv_units_and_generic_columns(tmp_path):
    f = tmp_path / "u.csv"
    rows = "\n".join(f"{k * 0.1},1,2,3,1,1,1" for k in range(6))
    f.write_text("# kind = rate\nt[s],g_x,g_y,g_z,a_x[g],a_y[g],a_z[g]\n" + rows + "\n")
    with pytest.raises(RecordError, match=r"u.csv: line 2, column 'g_x'.*no unit"):
        records.read_csv(f)
    rec = records.read_csv(f, gyro_unit="deg/h")
    assert rec.kind == "rate"
    assert rec.rate[0, 0] == pytest.approx(math.radians(1) / 3600)
    assert rec.rate[0, 2] == pytest.approx(math.radians(3) / 3600)
    assert rec.rate[0, 3] == pytest.approx(9.80665)
    with pytest.raises(RecordError, match="kind parameter"):
        records.read_csv(f, kind="increment", gyro_unit="deg/h")
    with pytest.raises(RecordError, match=r"line 2, column 'a_x'.*declares unit 'g'.*'m/s2'"):
        records.read_csv(f, gyro_unit="deg/h", accel_unit="m/s2")


@pytest.mark.parametrize("body, match", [
    ("0,1,1,1,1,1,1\n0.01,1,1,nan,1,1,1\n0.02,1,1,1,1,1,1\n0.03,1,1,1,1,1,1\n",
     r"line 4, column 'gyro_z\[rad/s\]': value 'nan' is not finite"),
    ("0,1,1,1,1,1,1\n0.01,1,1,1,1,1,1\n0.01,1,1,1,1,1,1\n0.03,1,1,1,1,1,1\n",
     r"line 5, column 't': time stamp 0.01 s is duplicated"),
    ("0,1,1,1,1,1,1\n0.02,1,1,1,1,1,1\n0.01,1,1,1,1,1,1\n0.03,1,1,1,1,1,1\n",
     r"line 5, column 't': time stamp 0.01 s is decreasing"),
    ("0,1,1,1,1,1,1\n0.01,1,1,1,1,1,1\n", r"too short: 2 sample\(s\)"),
    ("0,1,1,1,1,1,1\n0.01,1,1,1,1,1\n", r"line 4: 6 fields, the header has 7"),
    ("0,1,1,1,1,1,1\n0.01,1,x,1,1,1,1\n", r"line 4, column 'gyro_y\[rad/s\]': 'x' is not a number"),
])
def test_malformed_csv_names_file_line_column(tmp_path, body, match):
    f = tmp_path / "bad.csv"
    f.write_text("# comment\nt[s],gyro_x[rad/s],gyro_y[rad/s],gyro_z[rad/s],accel_x[m/s2],"
                 "accel_y[m/s2],accel_z[m/s2]\n" + body)
    with pytest.raises(RecordError, match=match) as e:
        records.read_record(f)
    assert str(f) in str(e.value)


@pytest.mark.parametrize("header, match", [
    ("t[s],gyro_x[rad/s],foo[m]", "unknown column 'foo'"),
    ("t[s],gyro_x[furlong],gyro_y[rad/s]", "unit 'furlong' is not a gyro rate unit"),
    ("t[s],gyro_x[rad/s],gyro_y[rad/s]", "rate channels incomplete"),
    ("gyro_x[rad/s]", "no time column"),
])
def test_bad_csv_header(tmp_path, header, match):
    f = tmp_path / "h.csv"
    f.write_text(header + "\n0,1,1\n")
    with pytest.raises(RecordError, match=match):
        records.read_csv(f)



# ---- metadata and records of some channels ---------------------------------------------------

_HEAD6 = "t[s],gyro_x[rad/s],gyro_y[rad/s],gyro_z[rad/s],accel_x[m/s2],accel_y[m/s2],accel_z[m/s2]\n"
_ROWS6 = "".join(f"{k * 0.01!r},1,1,1,1,1,1\n" for k in range(6))


@pytest.mark.parametrize("value, words", [
    ("[" * 100000 + "]" * 100000, "line 2: metadata ins_parameters nests arrays and objects deeper than 32 levels"),
    ('{"a": ' + "[" * 33 + "]" * 33 + "}", "deeper than 32 levels"),
    ('{"Ins.seed": ' + "1" * 5000 + "}", "line 2: metadata ins_parameters holds an integer of 5000 digits "
                                         "(at most 20)"),
    ('{"Ins.seed": -' + "9" * 21 + "}", "an integer of 21 digits"),
    ('{"Ins.alt0_m": 1e999}', "holds the number 1e999 is beyond the range of a float"),
    ('{"Ins.alt0_m": NaN}', "holds NaN is not a JSON number"),
    ('{"Ins.alt0_m": -Infinity}', "holds -Infinity is not a JSON number"),
    ('{"s": "' + "x" * (1 << 20) + '"}', "characters, over the limit of 1048576"),
    ('{"Ins.alt0_m": 1', "metadata ins_parameters is not JSON"),
    ("[1, 2]", "metadata ins_parameters must be a JSON object, got list"),
])
def test_ins_parameters_metadata_is_bounded(tmp_path, value, words):
    """The JSON of '# ins_parameters' (and of the npz meta's ins_parameters) is checked by the
    reader: before, 100 000 brackets gave a RecursionError and 5000 digits a ValueError (Python's
    integer limit) where the playback parsed it."""
    f = tmp_path / "m.csv"
    f.write_text("# comment\n# ins_parameters = " + value + "\n" + _HEAD6 + _ROWS6)
    with pytest.raises(RecordError, match=re.escape(words)) as e:
        records.read_record(f)
    assert str(e.value).startswith(f"{f}: line 2: metadata ins_parameters") and "\n" not in str(e.value)
    n = records.write_npz(tmp_path / "m.npz", 0.01 * np.arange(6), rate=np.ones((6, 6)),
                          meta={"ins_parameters": value})
    with pytest.raises(RecordError, match=re.escape(words.replace("line 2", "member 'meta'"))):
        records.read_record(n)


def test_ins_parameters_metadata_as_the_recorder_writes_it(tmp_path):
    params = {"Ins.lat0_rad": 0.9, "Ins.seed": 12345678901234567890, "Ins.algorithm": "switching",
              "Ins.aid": True, "Ins.alt0_m": -1.5e-300, "Ins.nested": {"a": [[1, 2], {"b": "[[[{"}]}}
    text = json.dumps(params)
    for f in (records.write_csv(tmp_path / "r.csv", 0.01 * np.arange(6), rate=np.ones((6, 6)),
                                meta={"ins_parameters": text}),
              records.write_npz(tmp_path / "r.npz", 0.01 * np.arange(6), rate=np.ones((6, 6)),
                                meta={"ins_parameters": text})):
        rec = records.read_record(f)
        assert rec.meta["ins_parameters"] == text and json.loads(rec.meta["ins_parameters"]) == params


def test_csv_of_some_channels(tmp_path):
    """One gyro on a rate table: '# channels = gyro_x' and its column alone; the others read as
    zeros (as allan synth writes them).  Without the line, or naming a channel without a
    column, refused naming the line."""
    rows = "".join(f"{k * 0.01!r},{10.0 + k!r}\n" for k in range(6))
    f = tmp_path / "one.csv"
    f.write_text("# kind = rate\n# channels = gyro_x\nt[s],gyro_x[deg/s]\n" + rows)
    rec = records.read_record(f)
    assert rec.kind == "rate" and rec.rate.shape == (6, 6)
    assert np.array_equal(rec.rate[:, 0], (10.0 + np.arange(6)) * (math.pi / 180.0))
    assert np.array_equal(rec.rate[:, 1:], np.zeros((6, 5)))
    two = tmp_path / "two.csv"
    two.write_text("# channels = accel_z, gyro_y\nt[s],dv_z[m/s],dtheta_y[arcsec]\n"
                   + "".join(f"{k * 0.01!r},{k * 1e-3!r},{k!r}\n" for k in range(6)))
    rec = records.read_record(two)
    assert rec.kind == "increment"
    assert np.array_equal(rec.incr[:, 5], np.arange(6) * 1e-3)
    assert np.array_equal(rec.incr[:, 1], np.arange(6) * (math.pi / 180.0 / 3600.0))
    assert not rec.incr[:, [0, 2, 3, 4]].any()
    for meta, words in (("", "line 2: rate channels incomplete: missing gyro_y, gyro_z, accel_x, accel_y, "
                             "accel_z (a record of some channels names them in a '# channels"),
                        ("# channels = gyro_x,gyro_y\n", "line 2: '# channels = gyro_x,gyro_y' names gyro_y, for "
                                                         "which the header has no rate column"),
                        ("# channels = gyro_x,gyro_q\n", "line 2: '# channels = gyro_x,gyro_q' names 'gyro_q', "
                                                         "not one of gyro_x"),
                        ("# channels = gyro_x,gyro_x\n", "line 2: '# channels = gyro_x,gyro_x' names gyro_x twice")):
        bad = tmp_path / "bad.csv"
        bad.write_text("# kind = rate\n" + meta + "t[s],gyro_x[deg/s]\n" + rows)
        with pytest.raises(RecordError, match=re.escape(f"{bad}: {words}")):
            records.read_record(bad)

def _psins_slice(tmp_path, first=0, n=400):
    lines = LASERGYRO.read_text().splitlines()
    head = [ln for ln in lines if ln.startswith("%") or not ln.strip()]
    data = [ln for ln in lines if ln.strip() and not ln.startswith("%")]
    f = tmp_path / "slice.imu"
    f.write_text("\n".join(head + data[:3] + data[3 + first:3 + first + n]) + "\n")
    return f, data[3 + first:3 + first + n]


def test_psins_reader_scales_and_axes(tmp_path):
    f, rows = _psins_slice(tmp_path)
    rec = records.read_record(f)
    assert rec.format == "psins" and rec.kind == "increment" and len(rec.t) == len(rows) + 1
    assert rec.meta["lat0_deg"] == 34.246048 and rec.meta["yaw0_deg"] == -90.6
    counts = np.array([r.split() for r in rows], float)
    arcsec, ugs = math.pi / 180 / 3600, 1e-6 * 9.780327
    assert np.allclose(rec.incr[1:, :3], counts[:, :3] * 0.1 * arcsec, rtol=1e-15, atol=0)
    assert np.allclose(rec.incr[1:, 3:], counts[:, 3:] * 125 * ugs, rtol=1e-15, atol=0)
    body = records.to_body(rec)  # default y, z, x: ours (forward, up, right) = file (y, z, x)
    assert np.array_equal(body.incr[:, 0], rec.incr[:, 1]) and np.array_equal(body.incr[:, 1], rec.incr[:, 2])
    assert np.array_equal(body.incr[:, 2], rec.incr[:, 0]) and np.array_equal(body.incr[:, 4], rec.incr[:, 5])
    # gravity is along our body y (up): the mean specific force
    f_mean = body.incr[1:, 3:].sum(0) / (len(rows) * 0.01)
    assert f_mean[1] == pytest.approx(9.795, abs=0.01) and abs(f_mean[0]) < 0.3


def test_psins_malformed(tmp_path):
    f, rows = _psins_slice(tmp_path, n=20)
    text = f.read_text().splitlines()
    i = len(text) - 5
    bad = text[:i] + [text[i].replace(text[i].split()[2], "nan", 1)] + text[i + 1:]
    f.write_text("\n".join(bad) + "\n")
    with pytest.raises(RecordError, match=rf"slice.imu: line {i + 1}, column 'dtheta_z'.*not finite"):
        records.read_record(f)
    f.write_text("\n".join(text[:i] + ["1 2 3"] + text[i + 1:]) + "\n")
    with pytest.raises(RecordError, match=rf"line {i + 1}: 3 fields"):
        records.read_record(f)


def test_mat_reader_slice(tmp_path):
    from scipy.io import loadmat, savemat  # noqa: PLC0415 - scipy.io (0.8 s) only when a .mat file is read

    m = loadmat(str(MEMS))
    f = tmp_path / "s.mat"
    savemat(str(f), {"mimu": m["mimu"][:200], "fogavp": m["fogavp"][:20], "eb0": m["eb0"]})
    rec = records.read_record(f)
    assert rec.format == "mat" and rec.default_axes == "y,z,x"
    assert np.array_equal(rec.incr, m["mimu"][:200, :6]) and np.array_equal(rec.t, m["mimu"][:200, 6])
    ref = m["fogavp"][:20]
    assert rec.columns["alt_aid_m"][50] == pytest.approx(np.interp(rec.t[50], ref[:, 9], ref[:, 8]))
    bad = m["mimu"][:200].copy()
    bad[120, 3] = np.nan
    savemat(str(f), {"mimu": bad})
    with pytest.raises(RecordError, match=r"s.mat: line 121, column 'accel_x'"):
        records.read_record(f)


def test_axis_map():
    assert records.parse_axis_map("y,z,x") == ([1, 2, 0], [1.0, 1.0, 1.0])
    assert records.parse_axis_map("+x,-y,-z") == ([0, 1, 2], [1.0, -1.0, -1.0])
    with pytest.raises(RecordError, match="reflection"):
        records.parse_axis_map("x,z,y")
    with pytest.raises(RecordError, match="every sensor axis"):
        records.parse_axis_map("x,x,y")
    r = records.rotvec_matrix([0.0, 0.3, 0.0])  # about body y (up)
    assert np.allclose(r @ r.T, np.eye(3)) and r[0, 2] == pytest.approx(math.sin(0.3))


def test_bias_subtraction_on_rates_and_increments():
    t = np.arange(10) * 0.02
    rec = _rec(t, rate=np.ones((10, 6)), incr=np.full((10, 6), 0.02))
    b = records.to_body(rec, "x,y,z", gyro_bias=(0.5, 0, 0), accel_bias=(0, 0, 0.25))
    assert np.all(b.rate[:, 0] == 0.5) and np.all(b.rate[:, 5] == 0.75)
    assert np.allclose(b.incr[1:, 0], 0.01) and np.allclose(b.incr[1:, 5], 0.015)


# ---- resampling ----------------------------------------------------------------------------

def test_same_step_passes_recorded_values_through():
    rng = np.random.default_rng(2)
    t = 3.0 + np.arange(101) * 0.01
    rate, incr = rng.normal(size=(101, 6)), rng.normal(size=(101, 6))
    for rec in (_rec(t, rate=rate, incr=incr), _rec(t, incr=incr)):
        rs = Resampler(rec)
        k = np.arange(100)
        a, b = (0.0 + k * 0.01) + 3.0, (0.0 + (k + 1) * 0.01) + 3.0
        assert np.array_equal(rs.increments(a, b), incr[1:])
        if rec.rate is not None:
            assert np.array_equal(rs.rates(b), rate[1:])


@pytest.mark.parametrize("interp", ["cubic", "linear"])
def test_conservative_resampling_keeps_the_integral(interp):
    rng = np.random.default_rng(3)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.008, 0.012, 1000)])  # irregular 100 Hz
    incr = rng.normal(size=(1001, 6)) * 1e-3
    rs = Resampler(_rec(t, incr=incr), interp, max_gap_s=0.02)
    for h in (0.013, 0.0037, 0.05):
        n = int((t[-1] - t[0]) / h)
        edges = t[0] + np.arange(n + 1) * h
        d = rs.increments(edges[:-1], edges[1:])
        total = d.sum(axis=0)
        c_end = rs.cumulative(edges[-1:])[0][0]
        assert np.allclose(total, c_end, rtol=1e-12, atol=1e-15)
        # on a span that ends on nodes, the sum equals the record's own increments
        j = np.searchsorted(t, edges[-1]) - 1
        exact = incr[1:j + 1].sum(axis=0)
        part = rs.increments(edges[-1:], t[j:j + 1])[0]
        assert np.allclose(total + part, exact, rtol=1e-12, atol=1e-15)


def _order(errs, dts):
    return np.polyfit(np.log(dts), np.log(errs), 1)[0]


@pytest.mark.parametrize("interp, kind, p_incr, p_rate", [
    ("cubic", "increment", 3.0, 2.0), ("linear", "increment", 2.0, 2.0),
    ("cubic", "rate", 4.0, 3.0), ("linear", "rate", 2.0, 2.0)])
def test_interpolation_order_by_convergence(interp, kind, p_incr, p_rate):
    """Increments over off-node intervals and rates between nodes converge at the documented
    order (docs/playback.md) against the exact integral / rate of a smooth signal."""
    dts = np.array([0.04, 0.02, 0.01, 0.005])
    ei, er = [], []
    for dt in dts:
        t = np.arange(0.0, 10.0 + dt / 2, dt)
        r, c = _signal(t)
        incr = np.vstack((np.zeros((1, 6)), np.diff(c, axis=0)))
        rec = _rec(t, incr=incr) if kind == "increment" else _rec(t, rate=r)
        rs = Resampler(rec, interp)
        a = np.linspace(1.0, 8.9, 97) + 0.3 * dt   # never on a node
        b = a + 0.37 * dt + 0.011
        ra, ca = _signal(a)
        rb, cb = _signal(b)
        ei.append(np.max(np.abs(rs.increments(a, b) - (cb - ca))))
        er.append(np.max(np.abs(rs.rates(a) - ra)))
    assert _order(ei, dts) == pytest.approx(p_incr, abs=0.35), ei
    assert _order(er, dts) == pytest.approx(p_rate, abs=0.35), er


def test_gap_start_and_end_errors():
    t = np.r_[np.arange(20) * 0.01, 0.5 + np.arange(20) * 0.01]
    rec = _rec(t, incr=np.zeros((40, 6)))
    rs = Resampler(rec)
    rs.check_span(0.0, 0.15)   # before the gap: fine
    with pytest.raises(RecordError, match=r"test: line 21: gap of 0.31.* longer than max_gap_s = 0.015 s"):
        rs.check_span(0.1, 0.6)
    Resampler(rec, max_gap_s=0.4).check_span(0.1, 0.6)
    with pytest.raises(RecordError, match=r"line 40: the record ends at 0.69 s.*hold_at_end"):
        Resampler(rec, max_gap_s=0.4).check_span(0.1, 0.8)
    with pytest.raises(RecordError, match=r"line 1: the record starts at 0.0 s.*-0.1 s"):
        rs.check_span(-0.1, 0.1)
    held = Resampler(_rec(np.arange(10) * 0.01, rate=np.ones((10, 6))), hold_at_end=True)
    held.check_span(0.0, 1.0)
    assert np.all(held.rates([0.5]) == 1.0)
    assert np.allclose(held.increments([0.2], [0.3]), 0.1)


# ---- one reader per format ---------------------------------------------------------------------

def test_csv_units_go_through_the_one_unit_parser(tmp_path):
    """Any unit of a column's quantity (mg, deg/min, mrad are in no table of the reader), with the
    factor of an independent computation; a unit of another quantity is refused naming the column."""
    f = tmp_path / "u.csv"
    head = "t[s],gyro_x[deg/min],gyro_y[deg/h],gyro_z[rad/s],accel_x[mg],accel_y[g],accel_z[m/s^2]\n"
    f.write_text(head + "".join(f"{k * 0.1!r},1,1,1,1,1,1\n" for k in range(6)))
    rate = records.read_record(f).rate[0]
    np.testing.assert_allclose(rate, [math.pi / 180 / 60, math.pi / 180 / 3600, 1.0, 9.80665e-3, 9.80665, 1.0],
                               rtol=1e-15)
    f.write_text(head.replace("deg/min", "m/s") + "0,1,1,1,1,1,1\n")
    with pytest.raises(RecordError, match=r"u.csv: line 1, column 'gyro_x': unit 'm/s' is not a gyro rate unit "
                                          r"\(units of rad/s"):
        records.read_record(f)


def test_the_old_allan_dialect_is_read_by_the_same_reader(tmp_path):
    """t_s, gx[...], dthx[...] through read_csv: renamed columns, the channels it has as its
    '# channels' line, a deprecation note; the values those of the same record in this dialect."""
    t = (0.01 * np.arange(1, 21)).tolist()
    old = tmp_path / "old.csv"
    old.write_text("t_s,dthx[arcsec],dvy[m/s]\n" + "".join(f"{v!r},2,0.5\n" for v in t))
    rec = records.read_record(old)
    assert rec.kind == "increment" and rec.meta["channels"] == "gyro_x,accel_y"
    assert any("deprecated" in n for n in rec.notes)
    np.testing.assert_array_equal(rec.t, t)
    np.testing.assert_allclose(rec.incr[:, 0], 2 * math.pi / 180 / 3600, rtol=1e-15)
    np.testing.assert_array_equal(rec.incr[:, 4], 0.5)
    np.testing.assert_array_equal(rec.incr[:, [1, 2, 3, 5]], 0.0)
    old.write_text("t_s,gx[rad/s],dthy\n" + "".join(f"{v!r},1,2\n" for v in t))
    with pytest.raises(RecordError, match=r"old.csv: line 1, column 'dthy': column 'dthy' has no unit"):
        records.read_record(old)


def test_no_source_reads_a_mat_file_with_scipy():
    """scipy.io.loadmat's compiled reader crashes the process on some corrupt files: no source
    imports scipy.io, every .mat goes through sins_core.record_mat (tests may still use loadmat as
    the independent reference)."""
    import ast  # noqa: PLC0415 - only this test parses the sources

    from repo_paths import SRC  # noqa: PLC0415 - only this test needs the source folder

    def scipy_io(node) -> bool:
        if isinstance(node, ast.Import):
            return any(a.name.startswith("scipy.io") for a in node.names)
        if isinstance(node, ast.ImportFrom) and node.module:
            return node.module.startswith("scipy.io") or (node.module == "scipy" and
                                                          any(a.name == "io" for a in node.names))
        return isinstance(node, ast.Attribute) and node.attr == "loadmat"

    users = sorted({p.relative_to(SRC).as_posix() for p in SRC.rglob("*.py")
                    for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))) if scipy_io(node)})
    assert users == [], users
    assert scipy_io(ast.parse("from scipy.io import loadmat").body[0])   # the test can fail
    assert scipy_io(ast.parse("from scipy import io").body[0]) and scipy_io(ast.parse("import scipy.io").body[0])


def test_psins_reference_columns_are_loadmats(tmp_path):
    from scipy.io import loadmat  # noqa: PLC0415 - scipy.io (0.8 s) only when a .mat file is read

    ref = records.read_psins_reference(MEMS)
    want = np.asarray(loadmat(str(MEMS))["fogavp"], float)
    assert tuple(ref) == records.FOGAVP_COLUMNS
    for i, k in enumerate(records.FOGAVP_COLUMNS):
        np.testing.assert_array_equal(ref[k], want[:, i])
