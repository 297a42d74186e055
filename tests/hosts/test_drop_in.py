"""The FMUs in plain third-party-style fmpy hosts (tests/fmpy_host.py): time accumulated as
``t += 0.01``, so that the run ends on a rounding sliver (1.7e-13 s at 10 s), Gauss-Seidel and
Jacobi. The full 600 s of the done-when criterion: docs/other_tools.md."""
import math
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.ssp.ssd import read_ssd
from lxml import etree

import fmpy_host
from repo_paths import ROOT
from sins_fmu.ssp import read_ssv

STOP = 10.0


@pytest.fixture(scope="module")
def loop_ssp(real_ssp):
    return real_ssp / "ssp" / "loop.ssp"


def _ins(run, name):
    return run.outputs[f"Ins.{name}"]


def test_accumulating_gauss_seidel_host_ends_on_a_sliver(loop_ssp):
    acc = fmpy_host.run(loop_ssp, STOP)
    grid = fmpy_host.run(loop_ssp, STOP, exact_grid=True)
    assert acc.steps == 1001 and acc.smallest_step < 1e-12 and acc.t == STOP
    assert grid.steps == 1000
    # the sliver and the grid drift of 1.7e-13 s change the solution only at rounding level
    for name in ("lat_rad", "lon_rad", "psi_rad", "theta_rad", "gamma_rad"):
        assert abs(_ins(acc, name) - _ins(grid, name)) < 1e-12, name
    for name in ("v_north_mps", "v_east_mps", "v_up_mps"):
        assert abs(_ins(acc, name) - _ins(grid, name)) < 1e-9, name


def test_accumulating_jacobi_host_ends_on_a_sliver(loop_ssp):
    """Jacobi: the Ins gets the IMU's increments two steps late, so in the sliver it integrates
    a whole 0.01 s step's increments (it used to refuse them: fmi2Discard). The velocity then
    differs from the grid run's by that one increment, at rest g * 0.01 s in the vertical."""
    acc = fmpy_host.run(loop_ssp, STOP, jacobi=True)
    grid = fmpy_host.run(loop_ssp, STOP, jacobi=True, exact_grid=True)
    assert acc.steps == 1001 and acc.t == STOP
    dv_up = _ins(acc, "v_up_mps") - _ins(grid, "v_up_mps")
    assert abs(dv_up) < 1e-3 + 9.81 * 0.01 * 1.01
    assert math.isfinite(_ins(acc, "lat_rad")) and abs(_ins(acc, "lat_rad") - _ins(grid, "lat_rad")) < 1e-9


# ------------------------------------------------------------------ SSPs for OMSimulator
OMS = "{https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd}"


@pytest.mark.parametrize("scenario, stop", [("loop", 2500.0), ("pole_crossing", 14000.0)])
def test_ssd_carries_openmodelica_and_osp_step_and_stop_time(real_ssp, scenario, stop):
    """OMSimulator aborts on an SSD without its system annotation and ignores the OSP one; fmpy
    reads the archive with schema validation."""
    path = real_ssp / "ssp" / f"{scenario}.ssp"
    read_ssd(str(path), validate=True)
    with zipfile.ZipFile(path) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    system = root.find("ssd:System", ns)
    ann = system.find("ssd:Annotations/ssc:Annotation[@type='org.openmodelica']", ns)
    master = ann.find(f"{OMS}Annotations/{OMS}SimulationInformation/{OMS}FixedStepMaster")
    assert float(master.get("stepSize")) == 0.01
    de = root.find("ssd:DefaultExperiment", ns)
    assert float(de.get("stopTime")) == stop and float(de.get("startTime")) == 0.0
    osp = de.find("ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']", ns)
    assert float(osp[0][0].get("baseStepSize")) == 0.01
    # OMSimulator records at the kit's output interval, not every step ("0": each step twice)
    info = de.find(f"ssd:Annotations/ssc:Annotation[@type='org.openmodelica']/{OMS}Annotations/"
                   f"{OMS}SimulationInformation", ns)
    assert float(info.get("loggingInterval")) == 1.0 and info.get("resultFile") == f"{scenario}_res.mat"
    comps = system.findall("ssd:Elements/ssd:Component", ns)
    assert {c.get("name") for c in comps} == {"Trajectory", "Imu", "Ins"}
    assert all(c.get("type") == "application/x-fmu-sharedlibrary" for c in comps)


def test_no_shipped_ssv_relies_on_a_string_other_than_the_default(real_fmus):
    """No shipped SSV binds a String at all (OMSimulator cannot import a String binding: it logs
    an error even for the default); the choices are made by the Integer twins (``<name>_code``),
    each a valid choice of its FMU."""
    choices = {}
    for comp, fmu in real_fmus.items():
        for v in read_model_description(str(fmu)).modelVariables:
            if v.name.endswith("_code") and v.type == "Integer":
                base = v.name[:-len("_code")]
                text = v.description.split("; ", 1)[1]
                choices[f"{comp}.{base}"] = {c.split(": ")[1]: int(c.split(": ")[0]) for c in text.split("; ")}
    twins = 0
    for ssv in sorted((ROOT / "ssp").glob("**/*.ssv")):
        for name, p in read_ssv(ssv).items():
            assert p.type != "String", f"{ssv.name}: {name} = {p.value!r} is a String binding"
            if name.endswith("_code") and name[:-len("_code")] in choices:
                twins += 1
                assert p.value in choices[name[:-len("_code")]].values(), f"{ssv.name}: {name} = {p.value}"
    assert twins >= 3       # the playback sets' alt_aid_code
    # the playback sets choose what their cases mean
    assert read_ssv(ROOT / "ssp" / "lasergyro_playback.ssv")["ImuPlayback.alt_aid_code"].value == \
        choices["ImuPlayback.alt_aid"]["parameter"]
    assert read_ssv(ROOT / "ssp" / "mems_playback.ssv")["ImuPlayback.alt_aid_code"].value == \
        choices["ImuPlayback.alt_aid"]["record"]


@pytest.mark.parametrize("code, active", [(0, 1), (3, 2), (1, 1)])
def test_ins_algorithm_code_selects_the_algorithm(real_fmus, code, active):
    res = fmpy.simulate_fmu(str(real_fmus["Ins"]), stop_time=0.05, step_size=0.01, output_interval=0.01,
                            start_values={"algorithm_code": code, "align_end_s": 0.0},
                            output=["algorithm_active"])
    assert set(res["algorithm_active"].tolist()) == {active}


# ------------------------------------------------------------------ defaults alone
@pytest.mark.parametrize("model", ["Trajectory", "Imu", "Ins", "ImuPlayback"])
def test_every_fmu_simulates_with_its_defaults_alone(real_fmus, model):
    """As a checker does (fmuCheck -h 0.01 -s 10 sets nothing): every output finite."""
    res = fmpy.simulate_fmu(str(real_fmus[model]), stop_time=10.0, step_size=0.01, output_interval=0.01)
    assert len(res) == 1001
    for name in res.dtype.names:
        assert np.all(np.isfinite(res[name])), f"{model}.{name}"


def test_imu_playback_default_record_is_the_resting_trajectory(real_fmus):
    """The default record is the exact resting signal of the Trajectory's defaults: played
    back, its rates equal the Trajectory FMU's and its increments are rate x step (to the
    rounding of the record's running integral)."""
    play = fmpy.simulate_fmu(str(real_fmus["ImuPlayback"]), stop_time=5.0, step_size=0.01, output_interval=0.01)
    traj = fmpy.simulate_fmu(str(real_fmus["Trajectory"]), stop_time=5.0, step_size=0.01, output_interval=0.01)
    for a in "xyz":
        for sig in (f"omega_ib_b_{a}_radps", f"f_b_{a}_mps2"):
            assert np.max(np.abs(play[sig] - traj[sig])) <= 1e-15 * max(1.0, np.max(np.abs(traj[sig]))), sig
        for inc, rate in ((f"dtheta_{a}_rad", f"omega_ib_b_{a}_radps"), (f"dv_{a}_mps", f"f_b_{a}_mps2")):
            # fmpy's last step is 5.0 - 4.99 = 0.01 + 6.8e-16 s, off the grid: left out
            ref = 0.01 * play[rate][1:-1]
            # increments are differences of the record's running integral: rounding 1e-11 of them
            assert np.max(np.abs(play[inc][1:-1] - ref)) <= 1e-10 * np.max(np.abs(ref)) + 1e-16, inc
    assert np.max(np.abs(play["alt_aid_m"] - 100.0)) <= 1e-12
