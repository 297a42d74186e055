"""The FMI cross-check package (``sins-fmu build --cross-check DIR``): one folder per FMU, the
layout, CSV format, and fmpy's own ``simulate_fmu`` (an independent master) reproducing every
``_ref.csv`` from the ``_in.csv`` within 1e-6 of each signal's range; ImuPlayback's reference
against its default record read here as plain text."""
import csv
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.util import read_csv

from sins_fmu import cli
from sins_fmu.fmubuild.build import SLAVES
from sins_fmu.fmubuild.crosscheck import MODELS, write_cross_check

HAS_INPUTS = {"Trajectory": False, "Imu": True, "ImuPlayback": False, "Ins": True}
SPAN = {"ImuPlayback": (0.0, 10.0)}            # its default record spans 0 s to 100 s
DEFAULT_RECORD = Path(__file__).resolve().parents[2] / "src" / "imu_fmu" / "playback_default.csv"


@pytest.fixture(scope="module")
def package(real_fmus, tmp_path_factory):
    d = tmp_path_factory.mktemp("cross_check")
    write_cross_check(d, real_fmus)
    return d


def _opt(path):
    return {k.strip(): float(v) for k, v in (line.split(",") for line in path.read_text().splitlines())}


def test_one_package_per_built_fmu(package, real_fmus):
    assert set(real_fmus) == set(SLAVES) == set(MODELS)
    assert sorted(p.name for p in package.iterdir()) == sorted(SLAVES)


@pytest.mark.parametrize("model", MODELS)
def test_layout_and_csv_format(package, model):
    d = package / model
    names = {p.name for p in d.iterdir()}
    expected = {f"{model}.fmu", f"{model}_ref.csv", f"{model}_ref.opt", "ReadMe.txt"}
    assert names == expected | ({f"{model}_in.csv"} if HAS_INPUTS[model] else set())
    start, stop = SPAN.get(model, (1000.0, 1010.0))
    assert _opt(d / f"{model}_ref.opt") == {"StartTime": start, "StopTime": stop, "StepSize": 0.01,
                                            "RelTol": 1e-6}
    readme = (d / "ReadMe.txt").read_text()
    assert f"start_time={start:g}, stop_time={stop:g}" in readme
    assert ("An input row" in readme) == HAS_INPUTS[model]      # no input rules without inputs
    md = read_model_description(str(d / f"{model}.fmu"))
    for kind, causality in (("ref", "output"), ("in", "input")):
        if kind == "in" and not HAS_INPUTS[model]:
            continue
        first = (d / f"{model}_{kind}.csv").read_text().splitlines()[0]
        cols = first.split(",")
        assert all(c.startswith('"') and c.endswith('"') for c in cols)     # quoted names
        assert [c.strip('"') for c in cols] == ["time"] + [v.name for v in md.modelVariables
                                                          if v.causality == causality]
        with open(d / f"{model}_{kind}.csv", newline="") as f:
            rows = list(csv.reader(f))
        assert float(rows[1][0]) == start     # no units row: the second line is numbers
        assert len(rows) == 1 + 1001 and float(rows[-1][0]) == stop


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_simulate_fmu_reproduces_the_reference(package, model):
    d = package / model
    start, stop = SPAN.get(model, (1000.0, 1010.0))
    ref = read_csv(str(d / f"{model}_ref.csv"))
    inputs = read_csv(str(d / f"{model}_in.csv")) if HAS_INPUTS[model] else None
    res = fmpy.simulate_fmu(str(d / f"{model}.fmu"), start_time=start, stop_time=stop, step_size=0.01,
                            output_interval=0.01, input=inputs, output=list(ref.dtype.names[1:]))
    assert len(res) == len(ref)
    assert np.max(np.abs(res["time"] - ref["time"])) < 1e-9
    moving = 0
    for name in ref.dtype.names[1:]:
        a, b = np.asarray(res[name], float), np.asarray(ref[name], float)
        span = float(np.ptp(b))
        moving += span > 0.0
        peak = float(np.max(np.abs(b)))
        # the range, but not below rounding of the values (a signal constant up to 1e-16 relative)
        tol = 1e-6 * (max(span, 1e-9 * peak) if span > 0.0 else max(1.0, peak))
        assert np.max(np.abs(a - b)) <= tol, f"{model}.{name}: {np.max(np.abs(a - b)):.3g} > {tol:.3g}"
    if model != "ImuPlayback":   # its default record stands still (test_playback_reference_is_its_record)
        assert moving >= 10      # the scenario moves: most signals are not constant


def test_playback_reference_is_its_default_record(package):
    """ImuPlayback_ref.csv against the default record, parsed here with the csv module: the
    samples are the record's rates, the increments rate x 0.01 s (the record stands still: every
    node holds the same rates), alt_aid_m its altitude column."""
    with open(DEFAULT_RECORD, newline="") as f:
        rows = [r for r in csv.reader(line for line in f if not line.startswith("#"))]
    head, data = rows[0], np.array(rows[1:], float)
    col = {h.split("[")[0]: data[:, i] for i, h in enumerate(head)}
    assert np.ptp(col["t"]) == 100.0 and all(np.ptp(c) == 0.0 for k, c in col.items() if k != "t")
    ref = read_csv(str(package / "ImuPlayback" / "ImuPlayback_ref.csv"))
    assert ref["time"][0] == 0.0 and ref["time"][-1] == 10.0
    nodes = np.flatnonzero(np.isin(ref["time"], col["t"]))   # on a node the recorded value passes through
    assert ref["time"][nodes].tolist() == [float(k) for k in range(11)]
    for a in "xyz":
        w, f = col[f"gyro_{a}"][0], col[f"accel_{a}"][0]
        for name, rate in ((f"omega_ib_b_{a}_radps", w), (f"f_b_{a}_mps2", f)):
            assert np.array_equal(ref[name][nodes], np.full(len(nodes), rate)), name
            assert np.allclose(ref[name], rate, rtol=1e-12, atol=0.0), name
        for name, rate in ((f"dtheta_{a}_rad", w), (f"dv_{a}_mps", f)):
            assert ref[name][0] == 0.0              # no increment before the first step
            assert np.allclose(ref[name][1:], rate * 0.01, rtol=1e-9, atol=0.0), name
    alt = col["alt_aid"][0]
    assert np.array_equal(ref["alt_aid_m"][nodes], np.full(len(nodes), alt))
    assert np.allclose(ref["alt_aid_m"], alt, rtol=1e-12, atol=0.0)
    assert abs(col["gyro_y"][0]) > 1e-5 and abs(col["accel_y"][0]) > 9.0   # an Earth rate and gravity


def test_cross_check_dir_that_cannot_be_created_is_exit_2(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert cli.main(["build", "--out", str(tmp_path / "out"), "--cross-check", str(blocker / "x")]) == 2
    err = capsys.readouterr().err
    assert "--cross-check" in err and "is not a folder" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_build_cross_check_writes_a_package_per_fmu(tmp_path, capsys):
    assert cli.main(["build", "--out", str(tmp_path / "out"), "--cross-check", str(tmp_path / "cc")]) == 0
    out = capsys.readouterr().out
    checked = [line.split()[1] for line in out.splitlines() if line.startswith("check ")]
    assert sorted(checked) == sorted(SLAVES)
    for model in SLAVES:
        assert (tmp_path / "cc" / model / f"{model}_ref.csv").is_file()
        assert (tmp_path / "cc" / model / f"{model}.fmu").read_bytes() == \
            (tmp_path / "out" / "fmus" / f"{model}.fmu").read_bytes()
