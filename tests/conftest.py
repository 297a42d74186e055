"""Fixtures shared by the tests: the real FMUs and SSPs built once per test run, the stub FMUs."""

import sys
from pathlib import Path

# the checkout's src/ first (also without an install), and the stub FMUs' builder
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
sys.path.insert(0, str(Path(__file__).resolve().parent / "stubs"))

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from build_stubs import build_stub_fmus  # noqa: E402

import sins_core.errors  # noqa: E402, F401 - before any FMU: the FMUs share this process's sins_core
from sins_fmu.fmubuild.build import build_fmus
from sins_fmu.fmubuild.project import build_all
from sins_fmu.ssp import build_ssp, write_ssv

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def real_fmus():
    """``{component: path}`` of the real FMUs, built once per test run by build_fmus()."""
    return build_fmus()


@pytest.fixture(scope="session")
def real_ssp(real_fmus, tmp_path_factory):
    """A built project tree (ssp/*.ssv, ssp/system.ssd, ssp/*.ssp) from the real FMUs and the
    real scenarios, in a temporary root; returns that root."""
    root = tmp_path_factory.mktemp("project")
    build_all(root=root, fmus=real_fmus)
    return root


@pytest.fixture(scope="session")
def stub_fmus(tmp_path_factory):
    """Small test-only FMUs with the architecture's ports (tests/stubs); the Ins stub fails on
    purpose at ``fail_at_s`` and switches algorithm at ``switch_time_s``."""
    return build_stub_fmus(tmp_path_factory.mktemp("stub_fmus"))


@pytest.fixture(scope="session")
def stub_ssp(stub_fmus, tmp_path_factory):
    """An SSP of the stub FMUs with a bound parameter set per component (incl. a String)."""
    d = tmp_path_factory.mktemp("stub_ssp")
    files = {
        "Trajectory": write_ssv(d / "stub_Trajectory.ssv", {"lat0_rad": 0.7, "alt0_m": 50.0}),
        "Imu": write_ssv(d / "stub_Imu.ssv", {"seed": 3}),
        "Ins": write_ssv(d / "stub_Ins.ssv", {"algorithm": "switching", "lat0_rad": 0.7,
                                              "align_end_s": 0.5, "switch_time_s": 1.5}),
    }
    return build_ssp(d / "stub.ssp", stub_fmus, files, stop_time=3.0, step=0.01, name="stub")


class FakeErrors:
    """Stand-in for sins_core.errors on the stub FMUs: plain differences, same keys."""

    @staticmethod
    def grid_normal_e(lat0, lon0, az0):
        return np.array([np.cos(lat0) * np.cos(lon0), np.cos(lat0) * np.sin(lon0), np.sin(lat0)])

    @staticmethod
    def navigation_errors(truth, ins, grid_normal, earth_model=0):
        d = {k: np.asarray(ins[k]) - np.asarray(truth[k]) for k in
             ("r_e_x_m", "r_e_y_m", "r_e_z_m", "alt_m", "q_be_1", "q_be_2", "q_be_3")}
        return {"pitch_deg": np.degrees(d["q_be_1"]), "roll_deg": np.degrees(d["q_be_2"]),
                "heading_deg": np.degrees(d["q_be_3"]), "north_m": d["r_e_z_m"],
                "east_m": d["r_e_y_m"], "horizontal_m": np.hypot(d["r_e_z_m"], d["r_e_y_m"]),
                "alt_m": d["alt_m"], "psi_output_deg": d["q_be_3"] * 0.0,
                "pitch_output_deg": d["q_be_3"] * 0.0, "roll_output_deg": d["q_be_3"] * 0.0,
                "grid_heading_output_deg": d["q_be_3"] * 0.0}


@pytest.fixture
def fake_errors():
    return FakeErrors


_SLOW_LIST = Path(__file__).with_name("slow.txt")


def pytest_collection_modifyitems(config, items):
    """Mark the test functions of tests/slow.txt ``slow`` (make check leaves them out); a line that
    names no test fails the run when the whole suite is collected (the list cannot rot)."""
    slow = {line.strip() for line in _SLOW_LIST.read_text().splitlines()
            if line.strip() and not line.startswith("#")}
    seen = set()
    for item in items:
        base = item.nodeid.split("[")[0]
        if base in slow:
            item.add_marker(pytest.mark.slow)
            seen.add(base)
    whole = {Path(str(a)).resolve() for a in config.args} == {Path(__file__).resolve().parent} or not config.args
    if whole and slow - seen and not config.getoption("-k") and not config.getoption("-m"):
        raise pytest.UsageError(f"tests/slow.txt names no test: {sorted(slow - seen)[:5]}")
