"""Bad input to ``sins-fmu imu-spec``: a stranger's Kalibr ``imu.yaml`` (size, depth, aliases,
numbers), the stated range of every option, an SSV's parameters for ``show``, and the source
comment of ``make``: each refusal one line, exit 2, an existing file left as it was."""
import math
import subprocess
import sys
import time

import pytest
import yaml
from lxml import etree

from repo_paths import SRC
from sins_fmu.cli import main
from sins_fmu.exceptions import InputError
from sins_fmu.noise.imu_spec import FIGURE_RANGES, from_kalibr, preset_source
from sins_fmu.noise.imu_ssv import COEF_RANGES
from sins_fmu.noise.yaml_guard import MAX_YAML_BYTES, MAX_YAML_DEPTH
from sins_fmu.ssp import ssv_values, write_ssv

DEG = math.pi / 180.0
KALIBR = {"accelerometer_noise_density": "1.86e-03", "accelerometer_random_walk": "4.33e-04",
          "gyroscope_noise_density": "1.87e-04", "gyroscope_random_walk": "2.66e-05"}


def _kalibr(path, **values):
    doc = {**KALIBR, **values}
    path.write_text("".join(f"{k}: {v}\n" for k, v in doc.items()), encoding="utf-8")
    return path


def _one_error(capsys, *words):
    err = capsys.readouterr().err
    assert err.startswith("sins-fmu: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for w in words:
        assert w in err, (w, err)
    return err


def _make(tmp_path, *args):
    return main(["imu-spec", "make", *args, "--out", str(tmp_path / "out.ssv")])


BOMB = "".join(f"{b}: &{b} [{', '.join([f'*{a}'] * 9)}]\n" for a, b in zip("abcdefgh", "bcdefghi"))


@pytest.mark.parametrize("case, words", [
    ({"gyroscope_noise_density": "1" * 400}, ["line 3", "gyroscope_noise_density", "400 characters"]),
    ({"x": "[" * 100 + "]" * 100}, ["line 5", f"deeper than {MAX_YAML_DEPTH}"]),
    ({"gyroscope_noise_density": "[" * 20000 + "]" * 20000}, ["not a readable YAML file: line 3"]),
    ({"gyroscope_noise_density": "[" * 100000 + "]" * 100000}, [f"over {MAX_YAML_BYTES} bytes"]),
    ({"gyroscope_noise_density": "yes"}, ["line 3: gyroscope_noise_density = yes is a boolean"]),
    ({"accelerometer_random_walk": "true"}, ["line 2: accelerometer_random_walk = true is a boolean"]),
    ({"gyroscope_noise_density": "~"}, ["gyroscope_noise_density = ~ is empty"]),
    ({"gyroscope_noise_density": ".inf"}, ["gyroscope_noise_density = .inf is not finite"]),
    ({"gyroscope_noise_density": "1.0e999"}, ["gyroscope_noise_density = 1.0e999 is not finite"]),
    ({"gyroscope_noise_density": "0x10"}, ["gyroscope_noise_density = '0x10' is not a decimal number"]),
    ({"gyroscope_noise_density": "[1.0]"}, ["gyroscope_noise_density is a sequence"]),
    ({"gyroscope_noise_density": "1e308"}, ["gyroscope_noise_density = 1e+308 rad/s/sqrt(Hz) is out of range: 0 "
                                            "or from 2.90888e-10 to 0.290888 rad/s/sqrt(Hz)"]),
    ({"gyroscope_noise_density": "-1e-4"}, ["gyroscope_noise_density = -0.0001 rad/s/sqrt(Hz) is out of range"]),
    ({"update_rate": "0"}, ["update_rate = 0.0 Hz is out of range: from 0.001 to 1e+06 Hz"]),
    ({"x": "1\naccelerometer_random_walk: 1e-3"}, ["line 6: accelerometer_random_walk appears twice "
                                                    "(first on line 2)"]),
    ({"x": "&a [1, 2]\ny: *a"}, ["line 6: alias *a: aliases are refused"]),
    ({"x": "[a: [" * 3}, ["not a readable YAML file: line"]),
])
def test_kalibr_yaml_refused_in_one_line(tmp_path, capsys, case, words):
    path = _kalibr(tmp_path / "imu.yaml", **case)
    t0 = time.perf_counter()
    assert _make(tmp_path, "--kalibr", str(path)) == 2
    assert time.perf_counter() - t0 < 2.0
    _one_error(capsys, str(path), *words)
    assert not (tmp_path / "out.ssv").exists()


def test_a_billion_laughs_is_refused_at_once_not_expanded(tmp_path):
    """The alias bomb as the value of a key the import reads (before: it never returned)."""
    path = tmp_path / "bomb.yaml"
    path.write_text(BOMB + "".join(f"{k}: {'*i' if k == 'gyroscope_noise_density' else v}\n"
                                   for k, v in KALIBR.items()), encoding="utf-8")
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "sins_fmu", "imu-spec", "make", "--kalibr", str(path), "--out",
                        str(tmp_path / "out.ssv")], capture_output=True, text=True, timeout=60,
                       env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"})
    assert p.returncode == 2 and "alias *a: aliases are refused" in p.stderr and "Traceback" not in p.stderr
    assert time.perf_counter() - t0 < 30.0


def test_a_six_megabyte_yaml_is_refused_without_being_parsed(tmp_path, capsys):
    path = tmp_path / "big.yaml"
    path.write_text("".join(f"{k}: {v}\n" for k, v in KALIBR.items()) + "x: [" + "1.0, " * 1_500_000 + "]\n")
    assert path.stat().st_size > 6e6
    t0 = time.perf_counter()
    assert _make(tmp_path, "--kalibr", str(path)) == 2
    assert time.perf_counter() - t0 < 1.0
    _one_error(capsys, f"over {MAX_YAML_BYTES} bytes")


def test_kalibr_numbers_as_written(tmp_path):
    """A plain ``2e-3`` (a string to YAML 1.1), a quoted number and the range's own ends are read
    as the numbers written; Kalibr's densities are our SI N and K (by hand)."""
    lo, hi, _, _ = FIGURE_RANGES["arw"]
    ds = from_kalibr(_kalibr(tmp_path / "a.yaml", gyroscope_noise_density="2e-3",
                             accelerometer_noise_density='"3.5e-3"', update_rate="400"))
    assert ds.arw == pytest.approx(2e-3 * 60.0 / DEG, rel=1e-15)
    assert ds.vrw == pytest.approx(3.5e-3 * 60.0, rel=1e-15)
    assert ds.gyro_rrw == pytest.approx(2.66e-5 * 3600.0 * 60.0 / DEG, rel=1e-15) and ds.rate_hz == 400.0
    top = hi * DEG / 60.0                      # the largest gyroscope_noise_density: 1000 deg/sqrt(h)
    assert from_kalibr(_kalibr(tmp_path / "b.yaml", gyroscope_noise_density=repr(top))).arw == pytest.approx(hi)
    with pytest.raises(InputError, match="gyroscope_noise_density = .* is out of range"):
        from_kalibr(_kalibr(tmp_path / "c.yaml", gyroscope_noise_density=repr(top * 1.001)))
    with pytest.raises(InputError, match="a Kalibr imu.yaml needs .* \\(missing: gyroscope_random_walk\\)"):
        (tmp_path / "d.yaml").write_text("".join(f"{k}: {v}\n" for k, v in KALIBR.items()
                                                 if k != "gyroscope_random_walk"))
        from_kalibr(tmp_path / "d.yaml")


@pytest.mark.parametrize("option, value, words", [
    ("--arw", "1e308", "--arw 1e+308 deg/sqrt(h) is out of range: 0 or from 1e-06 to 1000 deg/sqrt(h)"),
    ("--gyro-bi", "1e308", "--gyro-bi 1e+308 deg/h is out of range: 0 or from 1e-06 to 100000 deg/h"),
    ("--accel-bi", "1e-320", "--accel-bi 1e-320 mg is out of range: 0 or from 1e-06 to 10000 mg"),
    ("--tc", "1e308", "--tc 1e+308 s is out of range: 0 (chosen) or from 1e-06 to 1e+09 s"),
    ("--accel-tc", "-1", "--accel-tc -1.0 s is out of range"),
    ("--vrw", "nan", "--vrw nan is not a finite number"),
    ("--gyro-rrw", "inf", "--gyro-rrw inf is not a finite number"),
    ("--gyro-sf", "2e6", "--gyro-sf 2000000.0 ppm is out of range: from -1e+06 to 1e+06 ppm"),
    ("--accel-mis", "-1e4", "--accel-mis -10000.0 mrad is out of range: from -1000 to 1000 mrad"),
    ("--accel-bias", "1e300", "--accel-bias 1e+300 mg is out of range"),
    ("--rate", "0", "--rate 0.0 Hz is out of range: from 0.001 to 1e+06 Hz"),
])
def test_every_option_has_a_stated_range(tmp_path, capsys, option, value, words):
    assert _make(tmp_path, "--arw", "0.15", "--gyro-bi", "2", f"{option}={value}") == 2
    _one_error(capsys, words)
    assert not (tmp_path / "out.ssv").exists()


def test_the_ends_of_the_ranges_give_finite_parameters(tmp_path, capsys):
    """The largest figures with the smallest correlation time that still fits, and the reverse:
    written, finite; a correlation time that would have to be chosen beyond its range is refused
    naming the options."""
    assert _make(tmp_path, "--arw", "1000", "--vrw", "1000", "--gyro-bi", "100000", "--accel-bi", "10000",
                 "--gyro-rrw", "1e6", "--accel-rrw", "1e5", "--gyro-sf=-1e6", "--gyro-mis", "1000",
                 "--gyro-bias", "1e6", "--rate", "1e6") == 0
    v = ssv_values(tmp_path / "out.ssv")
    assert all(math.isfinite(x) for x in v.values())
    assert v["Imu.gyro_arw_x_radpsqrts"] == pytest.approx(1000.0 * DEG / 60.0)
    capsys.readouterr()
    assert _make(tmp_path, "--arw", "1000", "--gyro-bi", "1e-6") == 2
    _one_error(capsys, "--gyro-bi 1e-06 deg/h against --arw 1000 deg/sqrt(h)", "would be 1.8",
               "outside 1e-06 to 1e+09 s")


@pytest.mark.parametrize("name, value, words", [
    ("Imu.gyro_bi_tc_x_s", 1e308, "gyro_bi_tc_x_s = 1e+308 is out of range: from 1e-06 to 1e+09 s"),
    ("Imu.gyro_bi_tc_y_s", 1e-320, "gyro_bi_tc_y_s = 1e-320 is out of range"),
    ("Imu.accel_rrw_z_mps2psqrts", 1e300, "accel_rrw_z_mps2psqrts = 1e+300 is out of range: 0 or from 1e-15 to 100"),
    ("Imu.gyro_arw_x_radpsqrts", -1e-5, "gyro_arw_x_radpsqrts = -1e-05 is out of range"),
    ("Imu.gyro_bi_x_radps", 1e-320, "gyro_bi_x_radps = 1e-320 is out of range"),
    ("Imu.gyro_arw_x_radpsqrts", True, "Imu.gyro_arw_x_radpsqrts = True is not a number"),
    ("Imu.accel_sf_y", "large", "Imu.accel_sf_y = 'large' is not a number"),
])
def test_show_refuses_parameters_out_of_range(tmp_path, capsys, name, value, words):
    ssv = write_ssv(tmp_path / "s.ssv", {"Imu.gyro_arw_x_radpsqrts": 1e-5, "Imu.gyro_bi_x_radps": 1e-6,
                                        name: value})
    assert main(["imu-spec", "show", str(ssv)]) == 2
    _one_error(capsys, str(ssv), words)


def test_show_at_the_ends_of_the_coefficient_ranges(tmp_path, capsys):
    for kind, names in (("gyro", ("arw_x_radpsqrts", "bi_x_radps", "bi_tc_x_s", "rrw_x_radpspsqrts")),
                        ("accel", ("vrw_x_mpspsqrts", "bi_x_mps2", "bi_tc_x_s", "rrw_x_mps2psqrts"))):
        r = COEF_RANGES[kind]
        for end in (0, 1):
            values = {f"Imu.{kind}_{n}": r[c][end] for n, c in zip(names, ("N", "B", "t_c", "K"))}
            ssv = write_ssv(tmp_path / f"{kind}{end}.ssv", values)
            assert main(["imu-spec", "show", str(ssv), "--kalibr", str(tmp_path / "k.yaml")]) == 0
            doc = yaml.safe_load((tmp_path / "k.yaml").read_text())
            assert all(math.isfinite(v) for k, v in doc.items() if k != "rostopic")
    capsys.readouterr()


@pytest.mark.parametrize("source", ["a---b", "--->", "-", "x--", "&amp; & &#45; -- <!-- -->", "ünïcødé — ok"])
def test_source_comment_round_trips_as_valid_xml(tmp_path, capsys, source):
    out = tmp_path / "out.ssv"
    assert _make(tmp_path, "--arw", "0.15", f"--source={source}") == 0
    etree.fromstring(out.read_bytes())            # a valid XML document (a comment holds no "--")
    assert "--" not in out.read_text().split("<!-- source: ")[1].split(" -->")[0]
    assert preset_source(out) == source
    capsys.readouterr()
    assert main(["imu-spec", "show", str(out)]) == 0
    assert f"(source: {source})" in capsys.readouterr().out


@pytest.mark.parametrize("args, words", [
    (["--arw", "0.15", "--source=a\x01b"], "--source 'a\\x01b': character 2 (U+0001) is a control character"),
    (["--arw", "0.15", "--source=two\nlines"], "character 4 (U+000A)"),
    (["--arw", "0.15", "--source=\udcff"], "(U+DCFF)"),
    (["--arw", "0.15", "--source=\ufffe"], "(U+FFFE)"),
    (["--arw", "1e308", "--source=fine"], "--arw 1e+308"),
    (["--kalibr", "missing.yaml"], "missing.yaml"),
])
def test_a_refused_make_leaves_the_existing_file(tmp_path, capsys, args, words):
    out = tmp_path / "out.ssv"
    assert _make(tmp_path, "--arw", "0.15", "--source", "the user's own") == 0
    before = out.read_bytes()
    capsys.readouterr()
    assert _make(tmp_path, *args) == 2
    _one_error(capsys, words)
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.ssv"]   # no temporary file left


def test_the_default_source_of_a_kalibr_file_with_an_odd_name(tmp_path, capsys):
    """The source written for ``--kalibr`` is its file name: a line break in it becomes '?', its
    '--' is kept (escaped in the comment), and the SSV is valid XML."""
    path = _kalibr(tmp_path / "we\nird--.yaml")
    assert _make(tmp_path, "--kalibr", str(path)) == 0
    etree.fromstring((tmp_path / "out.ssv").read_bytes())
    assert preset_source(tmp_path / "out.ssv") == f"Kalibr {tmp_path}/we?ird--.yaml"
    capsys.readouterr()
