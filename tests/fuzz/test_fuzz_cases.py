"""Fixed regression examples of the fuzz campaign: each case is made here from a valid file.

Readers (CSV, npz, PSINS text, .mat), ``allan fit``, SSV/SSD/SSP parsing, bounded extraction
(zip bombs), SSV units, the truth of playback records, temporary folders after errors and
signals. Each case must give the module's own error with a message that names the file and
what is wrong (exit code 2 at the CLI), never a library's exception, a NaN or an "ok".
"""

from __future__ import annotations

import json
import math
import os
import signal
import struct
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fuzz_inputs import N, deflate, raw_zip, valid_csv, valid_mat, valid_npz, valid_psins, valid_ssv, zero_deflate

from repo_paths import SRC
from sins_core import records
from sins_core.record_guard import MAX_RATIO
from sins_core.records import RecordError
from sins_fmu import cli, tempdirs
from sins_fmu.cosim.setup import prepare
from sins_fmu.exceptions import InputError
from sins_fmu.playback.recorder import truth_of
from sins_fmu.ssp import SspError, extract_ssp, read_ssv
from sins_fmu.ssp.units import convert


def _raises(path, *words):
    with pytest.raises(RecordError) as e:
        records.read_record(path)
    msg = str(e.value)
    assert Path(path).name in msg and "\n" not in msg
    for w in words:
        assert w in msg, msg
    return msg


# --------------------------------------------------------------------------------------------
# CSV


def test_csv_not_utf8(tmp_path):
    src = valid_csv(tmp_path / "ok.csv").read_bytes()
    lines = src.split(b"\n")
    k = len(lines) - 3
    (tmp_path / "flip.csv").write_bytes(b"\n".join(lines[:k] + [b"\xe9" + lines[k]] + lines[k + 1:]))
    _raises(tmp_path / "flip.csv", f"line {k + 1}", "not UTF-8")
    (tmp_path / "u16.csv").write_bytes(src.decode().encode("utf-16"))
    _raises(tmp_path / "u16.csv", "UTF-16")
    (tmp_path / "latin.csv").write_bytes(src.replace(b"sins-fmu IMU record", "r\u00e9cord".encode("latin-1")))
    _raises(tmp_path / "latin.csv", "line 1", "not UTF-8")


def test_csv_bom_is_skipped(tmp_path):
    src = valid_csv(tmp_path / "ok.csv")
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbf" + src.read_bytes())
    a, b = records.read_record(src), records.read_record(tmp_path / "bom.csv")
    assert np.array_equal(a.t, b.t) and np.array_equal(a.rate, b.rate)


def test_csv_full_width_digits_and_duplicated_axes(tmp_path):
    text = valid_csv(tmp_path / "ok.csv").read_text()
    lines = text.splitlines()
    k = len(lines) - 2
    lines[k] = lines[k].replace("0", "\uff10", 1)
    (tmp_path / "fw.csv").write_text("\n".join(lines) + "\n")
    _raises(tmp_path / "fw.csv", f"line {k + 1}", "not a number")
    (tmp_path / "axes.csv").write_text("# axes = y,z,x\n" + text)
    _raises(tmp_path / "axes.csv", "line 3", "'# axes = ...' appears twice (first on line 1)")


def test_csv_header_field_over_the_csv_limit(tmp_path):
    text = valid_csv(tmp_path / "ok.csv").read_text().splitlines()
    i = next(k for k, line in enumerate(text) if line.startswith("t[s]"))
    text[i] = '"' + "x" * 200_000 + '",' + text[i]
    (tmp_path / "long.csv").write_text("\n".join(text) + "\n")
    _raises(tmp_path / "long.csv", f"line {i + 1}")


# --------------------------------------------------------------------------------------------
# npz


def _npz(tmp_path, name, **arrays):
    t = 0.01 * np.arange(N)
    base = {"t_s": t, "rate": np.zeros((N, 6)), "meta": np.array("{}")}
    base.update(arrays)
    p = tmp_path / name
    with open(p, "wb") as f:
        np.savez(f, **{k: v for k, v in base.items() if v is not None})
    return p


def _npy_header(shape, descr="<f8") -> bytes:
    head = repr({"descr": descr, "fortran_order": False, "shape": shape}).encode()
    head += b" " * (63 - (10 + len(head)) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(head)) + head


def _zip(path, members: dict):
    with zipfile.ZipFile(path, "w") as zf:
        for k, v in members.items():
            zf.writestr(k, v)
    return path


def test_npz_bad_crc(tmp_path):
    raw = bytearray(valid_npz(tmp_path / "ok.npz").read_bytes())
    i = raw.find(np.float64(0.01).tobytes())
    raw[i] ^= 0x55
    (tmp_path / "crc.npz").write_bytes(bytes(raw))
    _raises(tmp_path / "crc.npz", "member 't_s.npy'", "corrupt")


@pytest.mark.parametrize("meta, words", [
    ("not json", "not JSON"), ("[1, 2]", "JSON object"), ("[" * 100_000 + "]" * 100_000, "not JSON"),
    ('{"axes": ["y"]}', "meta 'axes'"),
])
def test_npz_meta(tmp_path, meta, words):
    _raises(_npz(tmp_path, "m.npz", meta=np.array(meta)), words)


@pytest.mark.parametrize("key, value, words", [
    ("rate", np.empty((N, 6), dtype=object), "Python objects"),
    ("rate", np.zeros((N, 6)) + 1j, "dtype <c16"),
    ("t_s", np.arange(N).astype("timedelta64[ms]"), "dtype <m8[ms]"),
    ("t_s", np.zeros((N, 1)), "'t_s' has shape (8, 1)"),
    ("t_s", np.array(1.0), "'t_s' has shape ()"),
    ("t_s", np.array([b"1", b"2"] * 4), "dtype |S1"),
])
def test_npz_arrays_refused(tmp_path, key, value, words):
    _raises(_npz(tmp_path, "a.npz", **{key: value}), words)


def test_npz_members_that_are_not_arrays(tmp_path):
    good = valid_npz(tmp_path / "ok.npz")
    with zipfile.ZipFile(good) as z:
        members = {n: z.read(n) for n in z.namelist()}
    _raises(_zip(tmp_path / "txt.npz", {**members, "notes.txt": b"hello"}), "'notes.txt'", "not a .npy")
    np.save(tmp_path / "plain.npy", np.zeros(3))
    os.replace(tmp_path / "plain.npy", tmp_path / "plain.npz")
    _raises(tmp_path / "plain.npz", "not a readable .npz")
    pickle = b"\x80\x04\x95" + b"\x00" * 40
    _raises(_zip(tmp_path / "pickle.npz", {**members, "rate.npy": pickle}), "'rate.npy'", "not a .npy")


@pytest.mark.parametrize("shape", [(2 ** 40, 6), (100_000_000,), (-6, 6)])
def test_npy_header_declaring_more_than_the_member_holds(tmp_path, shape):
    good = valid_npz(tmp_path / "ok.npz")
    with zipfile.ZipFile(good) as z:
        members = {n: z.read(n) for n in z.namelist()}
    members["rate.npy"] = _npy_header(shape) + b"\0" * 48
    _raises(_zip(tmp_path / "big.npz", members), "'rate.npy'")


def test_npz_bomb_refused_before_allocating(tmp_path):
    """A 256 MiB member in ~250 kB: refused by its compression ratio before it is read."""
    good = valid_npz(tmp_path / "ok.npz")
    with zipfile.ZipFile(good) as z:
        members = [(n, *deflate(z.read(n))) for n in z.namelist() if n != "rate.npy"]
    rows = (256 << 20) // 48
    head = _npy_header((rows, 6))
    path = tmp_path / "bomb.npz"
    raw_zip(path, members + [("rate.npy", *zero_deflate(head, 16))])
    assert path.stat().st_size < (256 << 20) / MAX_RATIO
    with zipfile.ZipFile(path) as z:  # an honest archive: zipfile lists it
        assert z.getinfo("rate.npy").file_size == len(head) + (256 << 20)
    _raises(path, "'rate.npy'", "a zip bomb")


# --------------------------------------------------------------------------------------------
# PSINS text and .mat


def test_psins_full_width_and_non_integer_counts(tmp_path):
    text = valid_psins(tmp_path / "ok.imu").read_text().splitlines()
    k = len(text) - 2
    fw = text[:k] + [text[k].replace("2", "\uff12", 1)] + text[k + 1:]
    (tmp_path / "fw.imu").write_text("\n".join(fw) + "\n")
    _raises(tmp_path / "fw.imu", f"line {k + 1}", "not an integer count")
    frac = text[:k] + [text[k].replace("80", "80.5", 1)] + text[k + 1:]
    (tmp_path / "frac.imu").write_text("\n".join(frac) + "\n")
    _raises(tmp_path / "frac.imu", f"line {k + 1}", "'80.5' is not an integer count", "dv_z")


@pytest.mark.parametrize("interval", ["1e308", "1e-300", "0", "-10"])
def test_psins_interval_bounds(tmp_path, interval):
    text = valid_psins(tmp_path / "ok.imu").read_text().replace(" 10.0 9.780327", f" {interval} 9.780327")
    (tmp_path / "dt.imu").write_text(text)
    _raises(tmp_path / "dt.imu", "line 3", "sampling interval")


@pytest.mark.parametrize("mimu, words", [
    ("abc", "mimu is a string"), ({"a": 1.0}, "mimu is a struct"),
    (np.array([[1.0], "x"], dtype=object), "mimu is a cell array"),
])
def test_mat_mimu_not_numeric(tmp_path, mimu, words):
    _raises(valid_mat(tmp_path / "m.mat", mimu), words)


def test_mat_values_beyond_the_bound(tmp_path):
    t = 0.01 * np.arange(1, N + 1)
    _raises(valid_mat(tmp_path / "big.mat", np.column_stack([np.full((N, 6), 1e308), t])), "beyond")


# --------------------------------------------------------------------------------------------
# allan fit through the CLI


def _allan(path, tmp_path, capsys):
    code = cli.main(["allan", "fit", str(path), "--out", str(tmp_path / "out"), "--no-plots"])
    err = capsys.readouterr().err
    return code, err


@pytest.mark.parametrize("interval", ["1e308", "1e-300"])
def test_allan_fit_psins_interval(tmp_path, capsys, interval):
    lines = valid_psins(tmp_path / "ok.imu").read_text().replace(" 10.0 9.780327", f" {interval} 9.780327")
    rows = "".join(f"{k % 3} {-k % 5} 2 0 {k % 2} 80\n" for k in range(400))
    (tmp_path / "dt.imu").write_text(lines + rows)
    code, err = _allan(tmp_path / "dt.imu", tmp_path, capsys)
    assert code == 2 and "dt.imu" in err and "Traceback" not in err, err


def test_allan_fit_line_over_the_csv_limit(tmp_path, capsys):
    p = tmp_path / "long.csv"
    p.write_text("t_s,dthx[rad]\n" + '"' + "1" * 200_000 + '",1\n')
    code, err = _allan(p, tmp_path, capsys)
    assert code == 2 and "long.csv" in err and err.count("\n") == 1, err


# --------------------------------------------------------------------------------------------
# SSV, SSD, SSP


def test_ssv_external_entity_as_text(tmp_path):
    text = valid_ssv(tmp_path / "ok.ssv").read_text()
    text = text.replace("<ssv:ParameterSet", '<!DOCTYPE r [<!ENTITY e SYSTEM "file:///etc/passwd">]>\n'
                        "<ssv:ParameterSet", 1)
    text = text.replace("<ssv:Real ", "&e;<ssv:Real ", 1)
    (tmp_path / "xxe.ssv").write_text(text.split("?>", 1)[1])
    with pytest.raises(SspError, match=r"xxe.ssv: line \d+: entity reference &e;"):
        read_ssv(tmp_path / "xxe.ssv")


def _ssd_bytes(components=("A",)) -> bytes:
    comps = "".join(f'<ssd:Component name="{c}" source="resources/{c}.fmu"/>' for c in components)
    return (b'<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/'
            b'SystemStructureDescription" version="1.0" name="s"><ssd:System name="s"><ssd:Elements>'
            + comps.encode() + b"</ssd:Elements></ssd:System></ssd:SystemStructureDescription>")


def test_ssp_encrypted_member(tmp_path):
    path = _zip(tmp_path / "enc.ssp", {"SystemStructure.ssd": _ssd_bytes(), "resources/A.fmu": b"x" * 100})
    raw = bytearray(path.read_bytes())
    for sig, off in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):  # general purpose flag: bit 0 encrypted
        i = raw.find(sig)
        while i >= 0:
            raw[i + off] |= 1
            i = raw.find(sig, i + 4)
    path.write_bytes(bytes(raw))
    with pytest.raises(SspError, match="enc.ssp: member 'SystemStructure.ssd' is encrypted"):
        extract_ssp(path)


def test_ssp_one_gib_zip_bomb_refused_before_extraction(tmp_path):
    """1 GiB of zeros in ~1 MB, beside a valid SSD that never uses it: refused before anything
    is decompressed (the deflate stream is made once per 16 MiB block: no 1 GiB compression)."""
    raw_zip(tmp_path / "bomb.ssp", [("SystemStructure.ssd", *deflate(_ssd_bytes(()))),
                                     ("resources/bomb.bin", *zero_deflate(b"", 64))])
    assert (tmp_path / "bomb.ssp").stat().st_size < 2 << 20
    with zipfile.ZipFile(tmp_path / "bomb.ssp") as z:  # an honest archive: zipfile lists it
        assert z.getinfo("resources/bomb.bin").file_size == 1 << 30
    dest = tmp_path / "x"
    t = time.perf_counter()
    with pytest.raises(SspError, match=r"bomb.ssp: member 'resources/bomb.bin' (declares|expands)"):
        extract_ssp(tmp_path / "bomb.ssp", dest=dest)
    assert time.perf_counter() - t < 1.0
    assert not dest.exists() or not any(dest.rglob("*"))


def test_ssp_extracts_only_what_the_system_uses(tmp_path):
    path = _zip(tmp_path / "s.ssp", {"SystemStructure.ssd": _ssd_bytes(), "resources/A.fmu": b"fmu",
                                     "resources/unused.bin": b"\0" * 1000, "docs/readme.txt": b"hi"})
    out = extract_ssp(path, dest=tmp_path / "x")
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()) == [
        "SystemStructure.ssd", "resources/A.fmu"]


# --------------------------------------------------------------------------------------------
# SSV units


def test_units_convert_against_independent_factors():
    deg = math.pi / 180
    assert convert(0.005, "deg/h", "rad/s") == pytest.approx(0.005 * deg / 3600, rel=1e-15)
    assert convert(2.0, "deg", "rad") == pytest.approx(2 * deg, rel=1e-15)
    assert convert(80.0, "ppm", "1") == pytest.approx(80e-6, rel=1e-15)
    assert convert(0.4, "mg", "m/s2") == pytest.approx(0.4e-3 * 9.80665, rel=1e-15)
    assert convert(0.1, "deg/sqrt(h)", "rad/sqrt(s)") == pytest.approx(0.1 * deg / 60, rel=1e-15)
    for unit, target in (("furlong", "rad/s"), ("deg", "rad/s"), ("m", "1")):
        with pytest.raises(ValueError, match=rf"unit {unit!r}.*{target!r}"):
            convert(1.0, unit, target)


def _ssv_with_units(path, entries, units_xml=""):
    params = "".join(f'<ssv:Parameter name="{n}"><ssv:Real value="{v}" unit="{u}"/></ssv:Parameter>'
                     for n, v, u in entries)
    path.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/'
                    'SSP1/SystemStructureParameterValues" xmlns:ssc="http://ssp-standard.org/SSP1/'
                    f'SystemStructureCommon" version="1.0" name="u"><ssv:Parameters>{params}</ssv:Parameters>'
                    f"{units_xml}</ssv:ParameterSet>\n")
    return path


def test_ssv_units_through_prepare(real_ssp, tmp_path):
    deg = math.pi / 180
    ssv = _ssv_with_units(tmp_path / "u.ssv", [
        ("Imu.gyro_bias_x_radps", 0.005, "deg/h"), ("Imu.gyro_mis_xy_rad", 0.01, "deg"),
        ("Imu.gyro_sf_x", 80, "ppm"), ("Imu.accel_bias_x_mps2", 0.4, "mg"),
        ("Imu.gyro_bias_y_radps", 2.0, "udeg/s")],
        '<ssv:Units><ssc:Unit name="udeg/s"><ssc:BaseUnit rad="1" s="-1" factor="'
        f'{deg * 1e-6!r}"/></ssc:Unit></ssv:Units>')
    setup = prepare(real_ssp / "ssp" / "loop.ssp", ssv=[ssv], require_stop=False)
    try:
        got = {a.full_name: a.value for a in setup.assignments if a.origin.endswith("u.ssv")}
    finally:
        setup.cleanup()
    assert got["Imu.gyro_bias_x_radps"] == pytest.approx(0.005 * deg / 3600, rel=1e-14)
    assert got["Imu.gyro_mis_xy_rad"] == pytest.approx(0.01 * deg, rel=1e-14)
    assert got["Imu.gyro_sf_x"] == pytest.approx(80e-6, rel=1e-14)
    assert got["Imu.accel_bias_x_mps2"] == pytest.approx(0.4e-3 * 9.80665, rel=1e-14)
    assert got["Imu.gyro_bias_y_radps"] == pytest.approx(2e-6 * deg, rel=1e-14)
    bad = _ssv_with_units(tmp_path / "bad.ssv", [("Imu.gyro_bias_x_radps", 0.005, "furlong")])
    with pytest.raises(InputError, match=r"bad.ssv: Imu.gyro_bias_x_radps = 0.005 furlong: unit 'furlong' "
                                         r"is not defined.*'rad/s'"):
        prepare(real_ssp / "ssp" / "loop.ssp", ssv=[bad], require_stop=False)


# --------------------------------------------------------------------------------------------
# the truth of playback records


class _Rs:
    def __init__(self, rec):
        self.rec = rec


def _truth_record(tmp_path, name, grid="0.1,0.2,0.3", drop=None):
    t = 0.01 * np.arange(N)
    cols = {f"truth_r_e_{a}_m": np.full(N, v) for a, v in zip("xyz", (6.4e6, 0.0, 0.0))}
    cols.update({f"truth_q_be_{i}": np.full(N, 1.0 if i == 0 else 0.0) for i in range(4)})
    cols.update(truth_alt_m=np.zeros(N), truth_psi_rad=np.zeros(N), truth_theta_rad=np.zeros(N),
                truth_gamma_rad=np.zeros(N))
    if drop:
        cols[drop.replace("q_be_3", "q_be_x")] = cols.pop(drop)
    meta = {"axes": "x,y,z"} if grid is None else {"axes": "x,y,z", "truth_grid": grid}
    write = records.write_npz if name.endswith(".npz") else records.write_csv
    rec = records.read_record(write(tmp_path / name, t, rate=np.zeros((N, 6)), columns=cols, meta=meta))
    return _Rs(rec), rec.columns


@pytest.mark.parametrize("name", ["t.csv", "t.npz"])
@pytest.mark.parametrize("grid, drop, words", [
    ("a,b", None, "truth_grid = 'a,b'"), ("1,2", None, "truth_grid = '1,2'"),
    ("nan,nan,nan", None, "three finite numbers"), ("0.1,0.2,0.3", "truth_q_be_3", "missing truth_q_be_3"),
])
def test_truth_refused(tmp_path, name, grid, drop, words):
    rs, cols = _truth_record(tmp_path, name, grid, drop)
    with pytest.raises(InputError, match=words):
        truth_of(rs, cols)


def test_truth_accepted(tmp_path):
    rs, cols = _truth_record(tmp_path, "ok.csv")
    truth, grid = truth_of(rs, cols)
    assert grid == [0.1, 0.2, 0.3] and set(truth) >= {"q_be_3", "psi_rad"}


def test_bad_truth_through_the_cli_is_exit_2_with_nothing_written(real_ssp, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["record", str(real_ssp / "ssp" / "loop.ssp"), "--out", "rec.csv", "--stop-time", "1.0",
                     "--no-progress"]) == 0
    text = (tmp_path / "rec.csv").read_text().replace("truth_q_be_3", "truth_q_be_x")
    (tmp_path / "bad.csv").write_text(text)
    capsys.readouterr()
    code = cli.main(["run", str(real_ssp / "ssp" / "playback.ssp"), "--ssv", "rec.ins.ssv", "--set",
                     "ImuPlayback.file=bad.csv", "--out", "out", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "bad.csv" in err and "missing truth_q_be_3" in err, err
    assert not (tmp_path / "out" / "summary.json").exists()


# --------------------------------------------------------------------------------------------
# temporary folders


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_sweep_removes_only_dead_owners(tmp_path):
    dead = tmp_path / "sins_ssp_dead"
    live = tmp_path / "sins_ssp_live"
    bare = tmp_path / "sins_ssp_bare"
    other = tmp_path / "someone_else"
    for d in (dead, live, bare, other):
        d.mkdir()
    (dead / tempdirs.OWNER_FILE).write_text(f"{_dead_pid()} 1\n")
    (live / tempdirs.OWNER_FILE).write_text(f"{os.getppid()} \n")
    (other / tempdirs.OWNER_FILE).write_text(f"{_dead_pid()} 1\n")
    new = tempdirs.owned_tempdir("sins_ssp_", dir=tmp_path)
    assert not dead.exists() and live.is_dir() and bare.is_dir() and other.is_dir() and new.is_dir()
    assert (new / tempdirs.OWNER_FILE).read_text().split()[0] == str(os.getpid())


_HOLD = """
import sys, time
sys.path.insert(0, {src!r})
from sins_fmu import cli
from sins_fmu.ssp import archive
real = archive._extract_members
def slow(*a):  # hold the extraction open so that the signal lands in it
    real(*a)
    print("extracting", flush=True)
    time.sleep(60)
archive._extract_members = slow
sys.exit(cli.main(["run", {ssp!r}, "--out", {out!r}, "--no-progress", "--stop-time", "1"]))
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_signals_leave_no_temp_folder_after_the_next_start(real_ssp, tmp_path, sig):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    code = _HOLD.format(src=str(SRC), ssp=str(real_ssp / "ssp" / "loop.ssp"), out=str(tmp_path / "out"))
    p = subprocess.Popen([sys.executable, "-c", code], env={**os.environ, "TMPDIR": str(tmp)},
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "extracting"
    assert list(tmp.glob("sins_ssp_*"))
    p.send_signal(sig)
    p.wait(timeout=60)
    # SIGTERM: 130, or 143 where the exit code is 128 + the signal's number
    assert p.returncode in ((-9,) if sig == signal.SIGKILL else (130, 128 + sig)), p.stderr.read()
    tempdirs.owned_tempdir("sins_ssp_", dir=tmp)  # the next start
    left = [d for d in tmp.glob("sins_ssp_*") if tempdirs.is_stale(d) or
            (d / tempdirs.OWNER_FILE).read_text().split()[0] != str(os.getpid())]
    assert left == []
    assert not (tmp_path / "out" / "summary.json").exists() or json.loads(
        (tmp_path / "out" / "summary.json").read_text())["status"] != "ok"


def test_mat_dimensions_beyond_the_data(tmp_path):
    """A matrix header declaring more values than its data holds (scipy.io.loadmat's compiled
    reader crashed the process on such fuzzed files; the reader of our own checks every size)."""
    from scipy.io import savemat  # noqa: PLC0415 - scipy.io only to write the valid file

    t = 0.01 * np.arange(1, N + 1)
    savemat(str(tmp_path / "ok.mat"), {"mimu": np.column_stack([np.full((N, 6), 1e-5), t])},
            do_compression=False)
    raw = bytearray((tmp_path / "ok.mat").read_bytes())
    i = raw.find(struct.pack("<ii", N, 7))
    raw[i:i + 8] = struct.pack("<ii", 1 << 30, 7)
    (tmp_path / "dims.mat").write_bytes(bytes(raw))
    _raises(tmp_path / "dims.mat", "'mimu' declares (1073741824, 7)")
    raw[i:i + 8] = struct.pack("<ii", -N, 7)
    (tmp_path / "neg.mat").write_bytes(bytes(raw))
    _raises(tmp_path / "neg.mat", "negative dimensions")
