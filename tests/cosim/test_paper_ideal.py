"""Ideal sensors: our errors at or below the paper's final values (data/paper_results.json),
like for like -- the paper's delta theta, delta gamma, delta Psi are differences of the reported
angles, our ``*_output_deg`` keys (docs/conventions.md).

Both runs are the FMUs' computation without FMI (sins_fmu.studies.direct, equal to the
co-simulation to rounding): the whole loop (2500 s), and the pole crossing to 3000 s (the full
1.4e4 s runs are in docs/results.md). 3000 s is enough to see a systematic drift: before the
Euler-Krylov state was summed compensated its north error grew by 2e-8 m/s from the start of the
motion (1000 s) and passed the paper's *final* 2e-5 m before 3000 s (2.96e-5 m).
"""
import pytest

from repo_paths import paper_results
from sins_core import scenarios
from sins_fmu.studies.direct import run_direct, scenario_values

LIKE_FOR_LIKE = {"pitch": "pitch_output_deg", "roll": "roll_output_deg", "heading": "psi_output_deg",
                 "north": "north_m", "east": "east_m"}


def _final(case, stop_s):
    run = run_direct(case, scenario_values(case, scenarios.IDEAL_SENSORS), stop_s, scenarios.STEP_S, 100.0)
    assert run.summary["status"] == "ok"
    return run.summary["final"]


@pytest.mark.parametrize("case, key, stop_s", [("loop", "loop", 2500.0), ("pole_crossing", "pole", 3000.0)])
def test_ideal_sensor_errors_at_or_below_the_papers(case, key, stop_s):
    paper = paper_results()["ideal"][key]
    final = _final(case, stop_s)
    over = {k: (final[ours], paper[k]) for k, ours in LIKE_FOR_LIKE.items() if not abs(final[ours]) <= paper[k]}
    assert not over, over
    if case == "pole_crossing":
        # the position error is the motion's first 2000 s share of the paper's final value at most
        # (measured: -3.8e-7 m north, 1.5e-7 m east; without compensated sums 2.96e-5 m north)
        assert abs(final["north_m"]) < paper["north"] * 2000.0 / 13000.0
