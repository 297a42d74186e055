"""FMU state: fmi2Get/Set/Free/(De)SerializeFMUstate hold the *whole* internal
state of every FMU - INS integrator step proposal, alignment/navigation mode, active algorithm
and correction-loop gains, input history; IMU generators and noise-process states; the
trajectory's block cache.

Proof by rollback through the real FMUs in fmpy: save all three at t1, run to t2, restore, run to
t2 again -> outputs bit-identical to one uninterrupted run (np.array_equal on float64, every step,
every output). The scenario is chosen so that (t1, t2] crosses the end of levelling, the end of the
alignment and two algorithm switches (quaternion at |pitch| > 30 deg in a fast loop), with the
paper's IMU noise on. Sensitivity: rolling back only two of the three FMUs must give different
results (else the test would not see a missing piece of state).

The small Gauss-Seidel driver (``System``) is tests/fmu_harness.py's.
"""
from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from fmu_harness import K1, K2, ORDER, Component, H, System, forget_stale_submodules
from sins_fmu.cosim import fmulog


@pytest.fixture(scope="module", autouse=True)
def _consistent_modules(real_fmus):
    forget_stale_submodules()


@pytest.fixture(scope="module")
def reference(real_fmus):
    """One uninterrupted run to t2 (every output of all three FMUs at every step)."""
    s = System(real_fmus)
    try:
        ins_ints = []
        rows = []
        while s.k < K2:
            s.step()
            rows.append(s.outputs())
            ins_ints.append(s.c["Ins"].ints())
        return np.array(rows), ins_ints
    finally:
        s.free()


def test_model_descriptions_declare_fmu_state(real_fmus):
    for name in ORDER:
        cs = read_model_description(str(real_fmus[name])).coSimulation
        assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate, name


def test_scenario_crosses_mode_and_algorithm_switches(reference):
    _, ints = reference
    before, after = ints[K1 - 1], ints[K2 - 1]
    assert (before["mode"], before["algorithm_active"]) == (1, 1)  # alignment, Euler-Krylov
    assert (after["mode"], after["algorithm_active"], after["vertical_form"]) == (2, 2, 1)


def test_rollback_is_bit_identical(real_fmus, reference):
    ref, _ = reference
    s = System(real_fmus, prefix="rb_")
    try:
        first = s.run_to(K1)
        saved = s.get_state()
        blobs = {n: s.c[n].fmu.serializeFMUstate(st) for n, st in saved.items()}
        second = s.run_to(K2)                   # t1 -> t2, then go back to t1 twice
        s.set_state(saved, K1)
        third = s.run_to(K2)
        s.set_state(saved, K1)                  # the saved state is reusable
        fourth = s.run_to(K2)
        restored = {n: s.c[n].fmu.deSerializeFMUstate(b) for n, b in blobs.items()}
        s.set_state(restored, K1)               # and its serialized form restores the same
        fifth = s.run_to(K2)
        s.free_state(saved)
        s.free_state(restored)
    finally:
        s.free()
    assert np.array_equal(first, ref[:K1])
    for run in (second, third, fourth, fifth):
        assert run.shape == ref[K1:].shape
        assert np.array_equal(run, ref[K1:]), np.max(np.abs(run - ref[K1:]))


def test_serialized_state_continues_in_instances_never_initialized(real_fmus, reference):
    """fmi2DeSerializeFMUstate into other instances, only instantiated (on_initialize never ran
    there, so nothing derived from the state exists yet): they continue bit for bit."""
    ref, _ = reference
    a = System(real_fmus, prefix="ser_a_")
    try:
        a.run_to(K1)
        blobs = {n: a.c[n].fmu.serializeFMUstate(st) for n, st in a.get_state().items()}
    finally:
        a.free()
    b = System(real_fmus, prefix="ser_b_", initialize=False)
    try:
        states = {n: b.c[n].fmu.deSerializeFMUstate(blob) for n, blob in blobs.items()}
        b.set_state(states, K1)
        run = b.run_to(K2)
        b.free_state(states)
    finally:
        b.free()
    assert np.array_equal(run, ref[K1:]), np.max(np.abs(run - ref[K1:]))


@pytest.mark.parametrize("left_out", ["Imu", "Ins"])
def test_rollback_missing_one_component_differs(real_fmus, reference, left_out):
    """Control: the noise generators (Imu) and the integrator/mode state (Ins) really are part of
    the state - restoring the other two FMUs only does not reproduce the run."""
    ref, _ = reference
    s = System(real_fmus, prefix=f"ctl{left_out}_")
    try:
        s.run_to(K1)
        saved = s.get_state([n for n in ORDER if n != left_out])
        s.run_to(K2)
        s.set_state(saved, K1)
        again = s.run_to(K2)
        s.free_state(saved)
    finally:
        s.free()
    assert not np.array_equal(again, ref[K1:])


def _imu_alone(c: Component, n: int) -> np.ndarray:
    """Step an Imu with constant true inputs (1 g up, slow rate) and return its outputs."""
    vr = c.vr(["in_f_b_y_mps2", "in_omega_ib_b_z_radps", "in_dv_y_mps", "in_dtheta_z_rad"])
    rows = []
    for k in range(n):
        c.fmu.setReal(vr, [9.81, 1e-3, 9.81 * H, 1e-3 * H])
        c.fmu.doStep(k * H, H)
        rows.append(c.outputs())
    return np.array(rows)


def test_state_taken_before_initialization_restores(real_fmus):
    """A state saved right after instantiation (before on_initialize created the model) brings a
    used instance back to scratch: initialising it again and running repeats the first run."""
    c = Component(real_fmus["Imu"], "fresh")
    try:
        fresh = c.fmu.getFMUstate()
        c.initialize({"seed": 11})
        first = _imu_alone(c, 30)
        c.fmu.setFMUstate(fresh)
        c.initialize({"seed": 11})
        again = _imu_alone(c, 30)
        c.fmu.freeFMUstate(fresh)
    finally:
        c.free()
    assert np.array_equal(first, again) and np.std(first[:, 0]) > 0  # noisy, and repeated exactly


def test_garbage_serialized_state_is_a_clear_error(real_fmus):
    """Bytes that are no serialized state: fmi2DeSerializeFMUstate returns fmi2Error (not
    fmi2Fatal) with a message naming the problem; the host survives and the instance steps on."""
    c = Component(real_fmus["Ins"], "garbage")
    try:
        c.initialize({})
        with fmulog.collecting() as log, pytest.raises(FMICallException) as e:
            c.fmu.deSerializeFMUstate(b"not a state")
        assert e.value.status == 3  # fmi2Error
        text = fmulog.format_messages(log)
        assert "fmi2DeSerializeFMUstate" in text and "shorter than the 24-byte header" in text, text
        c.fmu.doStep(0.0, H)          # still usable
    finally:
        c.free()


def test_state_of_another_fmu_is_refused(real_fmus):
    a, b = Component(real_fmus["Imu"], "imu_a"), Component(real_fmus["Ins"], "ins_b")
    try:
        a.initialize({})
        b.initialize({})
        state = a.fmu.getFMUstate()
        blob = a.fmu.serializeFMUstate(state)
        a.fmu.freeFMUstate(state)
        with fmulog.collecting() as log, pytest.raises(FMICallException) as e:
            b.fmu.deSerializeFMUstate(blob)
        assert e.value.status == 3  # fmi2Error
        text = fmulog.format_messages(log)
        assert "cannot be restored into" in text and "imu_slave.Imu" in text, text
        b.fmu.doStep(0.0, H)
    finally:
        a.free()
        b.free()
