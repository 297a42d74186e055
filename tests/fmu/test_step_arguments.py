"""doStep arguments every FMU refuses (fmu_adapter.base.SpecSlave.do_step, one check for all):
a non-finite current time, a non-finite or non-positive step, a step that does not advance the
time, one beyond MAX_STEP_S, and for the Ins one needing more than MAX_SUBSTEPS internal steps of
its max_step_s (doStep(0, inf) and a 1e12 s step never returned; h < 0 and h = NaN were fmi2OK on
the Ins and the Trajectory).

Through fmpy, in a subprocess per FMU (a doStep that never returns fails by the timeout): every
refusal is fmi2Discard within a second with one logged line naming t and h; afterwards the
instance steps on, and its outputs equal those of an instance that never saw the bad calls.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from fmu_adapter import SpecSlave
from repo_paths import ROOT

NAMES = ("Trajectory", "Imu", "Ins", "ImuPlayback")
DISCARD = 2
BAD = [(0.0, -0.01), (0.0, float("nan")), (0.0, float("inf")), (0.0, 1e12), (0.0, 0.0), (0.0, -float("inf")),
       (float("inf"), 0.01), (float("nan"), 0.01), (-float("inf"), 0.01), (1e300, 0.01),
       (0.0, SpecSlave.MAX_STEP_S * 1.5)]

_CHILD = r'''
import json, math, sys, time
from fmpy.fmi1 import FMICallException
from fmu_harness import Component
from sins_fmu.cosim import fmulog
fmu, bad, params = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
c, ref = Component(fmu, "steps"), Component(fmu, "reference")
c.initialize(params)
ref.initialize(params)
report = []
for t, h in bad:
    with fmulog.collecting() as log:
        t0 = time.perf_counter()
        try:
            c.fmu.doStep(t, h)
            status = 0
        except FMICallException as e:
            status = e.status
        dt = time.perf_counter() - t0
    report.append([t, h, status, dt, [m for _, s, _, m in log if s >= 3]])
for k in range(3):                         # usable afterwards: the same as never refused
    c.fmu.doStep(k * 0.01, 0.01)
    ref.fmu.doStep(k * 0.01, 0.01)
same = list(c.outputs()) == list(ref.outputs())
c.free()
ref.free()
print(json.dumps({"report": report, "same": same}))
'''


def _child(fmu, bad, params=None, timeout=120):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(ROOT / "tests")])}
    r = subprocess.run([sys.executable, "-c", _CHILD, str(fmu), json.dumps(bad), json.dumps(params or {})],
                       capture_output=True, text=True, env=env, timeout=timeout)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def _fmt(x: float) -> str:
    return repr(float(x))


@pytest.mark.parametrize("name", NAMES)
def test_bad_step_arguments_are_refused_promptly(real_fmus, name):
    out = _child(real_fmus[name], BAD)
    assert out["same"], out
    for t, h, status, seconds, errors in out["report"]:
        assert status == DISCARD and seconds < 1.0, (t, h, status, seconds)
        assert len(errors) == 1 and "\n" not in errors[0], errors
        assert f"doStep(t = {_fmt(t)} s, h = {_fmt(h)} s) refused: " in errors[0], errors
    why = {(t, h): e[0].split(" refused: ")[1] for t, h, _, _, e in out["report"]}
    assert why[(0.0, 1e12)].startswith("h exceeds the largest step of this FMU")
    assert why[(float("inf"), 0.01)] == "the current time t must be finite"
    assert why[(0.0, -0.01)] == "the step h must be finite and > 0"
    assert why[(1e300, 0.01)].startswith("t + h must be finite and later than t")


def test_the_ins_refuses_steps_beyond_its_internal_step_count(real_fmus):
    """max_step_s = 1e-3 s: at most MAX_SUBSTEPS internal steps, a 1e3 s doStep; 2e3 s is refused,
    naming the bound, and 0.5 s (500 internal steps) is taken."""
    limit = SpecSlave.MAX_SUBSTEPS * 1e-3
    out = _child(real_fmus["Ins"], [(0.0, 2 * limit), (0.0, 0.5)], {"max_step_s": 1e-3})
    (_, _, status, seconds, errors), (_, _, ok, _, none) = out["report"]
    assert status == DISCARD and seconds < 1.0 and ok == 0 and not none, out
    assert (f"refused: h exceeds the largest step of this FMU, {limit!r} s: at most "
            f"{SpecSlave.MAX_SUBSTEPS:g} internal steps of max_step_s = 0.001 s per doStep") in errors[0], errors
