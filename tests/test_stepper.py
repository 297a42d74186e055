"""The compiled communication step (sins_fmu.stepper) against the plan it was generated from.

Fake FMI functions record every call, so the generated straight-line code is checked against an
independent walk of the same plan: same calls, same order, same arguments, same times, and the
failure reports (component, time) the master relies on.
"""

import ctypes

import pytest
from fmpy.fmi1 import FMICallException

from sins_fmu import stepper


class Failed(Exception):
    def __init__(self, exc, component, t):
        super().__init__(str(exc))
        self.exc, self.component, self.t = exc, component, t


def _fake_plan(calls, status=None):
    """A -> B, A -> C and B -> C, C fed by both (a merged set with gather copies)."""
    status = status or {}

    def fn(label):
        def call(*args):
            calls.append((label,) + tuple(a if isinstance(a, (int, float)) else id(a) for a in args))
            return status.get((label, len(calls)), status.get(label, 0))
        return call

    a_buf = (ctypes.c_double * 3)(1.0, 2.0, 3.0)
    b_buf = (ctypes.c_double * 2)(4.0, 5.0)
    c_buf = (ctypes.c_double * 3)()
    copies = [(ctypes.addressof(c_buf), ctypes.addressof(b_buf), 16),
              (ctypes.addressof(c_buf) + 16, ctypes.addressof(a_buf) + 16, 8)]
    b_view = (ctypes.c_double * 2).from_buffer(a_buf)
    plan = [
        ("A", fn("doA"), "cA", [(fn("getA"), "cA", "vA", 3, a_buf,
                                 [(fn("setB"), "cB", "vB", 2, b_view, "B", "fmi2SetReal")], "fmi2GetReal", [])], []),
        ("B", fn("doB"), "cB", [(fn("getB"), "cB", "vB2", 2, b_buf, [], "fmi2GetReal", [])], []),
        ("C", fn("doC"), "cC", [], [(fn("setC"), "cC", "vC", 3, c_buf, copies, "fmi2SetReal")]),
    ]
    return plan, c_buf


def _walk(plan, t0, h, k0, k1, calls):
    """The plan walked by nested loops (the reference the generated code must reproduce)."""
    for k in range(k0, k1):
        t = t0 + k * h
        for _, do_step, c, transfers, merged in plan:
            for set_, c0, vrs0, m0, buf0, copies, _ in merged:
                for dst, src, n in copies:
                    ctypes.memmove(dst, src, n)
                set_(c0, vrs0, m0, buf0)
            do_step(c, t, h, 1)
            for get, c1, vrs, n, buf, sets, *_ in transfers:
                get(c1, vrs, n, buf)
                for set_, c2, vrs2, m, view, *_ in sets:
                    set_(c2, vrs2, m, view)


@pytest.mark.parametrize("t0, h, k0, k1", [(0.0, 0.01, 0, 5), (12.5, 0.01, 1000, 1003), (-3.0, 0.25, 7, 9)])
def test_same_calls_in_the_same_order(t0, h, k0, k1):
    ref_calls, new_calls = [], []
    ref_plan, _ = _fake_plan(ref_calls)
    plan, c_buf = _fake_plan(new_calls)
    _walk(ref_plan, t0, h, k0, k1, ref_calls)
    steps = stepper.compile_steps(plan, t0, h, [0], Failed)
    assert steps(k0, k1, False, 0) == k1
    # ids differ between the two fakes: compare labels and the numeric arguments only
    strip = [[x for x in c if isinstance(x, (str, float)) or type(x) is int and x < 1000] for c in ref_calls]
    got = [[x for x in c if isinstance(x, (str, float)) or type(x) is int and x < 1000] for c in new_calls]
    assert got == strip
    assert [c[2] for c in new_calls if c[0] == "doA"] == [t0 + k * h for k in range(k0, k1)]  # bits, not ~
    assert list(c_buf) == [4.0, 5.0, 3.0]          # the gather copies ran before C's set


def test_watch_returns_after_the_step_that_logged():
    calls, count = [], [0]
    plan, _ = _fake_plan(calls)
    plan[1] = (plan[1][0], lambda *a: count.__setitem__(0, count[0] + (a[1] == 0.03)) or 0) + plan[1][2:]
    steps = stepper.compile_steps(plan, 0.0, 0.01, count, Failed)
    assert steps(0, 10, True, 0) == 4              # B logged in step 3 (t = 0.03): stop after it
    assert steps(4, 10, True, count[0]) == 10
    assert steps(0, 10, False, 0) == 10            # not watching: runs through


@pytest.mark.parametrize("label, component, function", [
    ("doA", "A", "fmi2DoStep"), ("getA", "A", "fmi2GetReal"),
    ("setB", "B", "fmi2SetReal"),                  # a failed set names its destination
    ("setC", "C", "fmi2SetReal"), ("doC", "C", "fmi2DoStep")])
@pytest.mark.parametrize("status", [2, 3, 4])
def test_failure_names_component_function_and_step(label, component, function, status):
    calls = []
    n_per_step = 7
    fail_at = 2                                    # fail the call `label` in the third step only
    order = ["doA", "getA", "setB", "doB", "getB", "setC", "doC"]
    nth = fail_at * n_per_step + order.index(label) + 1
    plan, _ = _fake_plan(calls, {(label, nth): status})
    steps = stepper.compile_steps(plan, 1.0, 0.5, [0], Failed)
    with pytest.raises(Failed) as e:
        steps(0, 5, False, 0)
    assert e.value.component == component and e.value.t == 1.0 + fail_at * 0.5
    assert isinstance(e.value.exc, FMICallException) and e.value.exc.status == status
    assert function in str(e.value.exc)
    assert len(calls) == nth                       # nothing called after the failing call


def test_warning_status_does_not_fail():
    calls = []
    plan, _ = _fake_plan(calls, {"doB": 1, "setC": 1})
    assert stepper.compile_steps(plan, 0.0, 0.01, [0], Failed)(0, 3, False, 0) == 3
    assert len(calls) == 21


def test_an_exception_in_a_call_is_reported_not_raised_raw():
    calls = []
    plan, _ = _fake_plan(calls)

    def broken(*args):
        raise ctypes.ArgumentError("argument 2: wrong type")
    plan[1] = (plan[1][0], broken) + plan[1][2:]
    with pytest.raises(Failed) as e:
        stepper.compile_steps(plan, 0.0, 0.01, [0], Failed)(3, 6, False, 0)
    assert isinstance(e.value.exc, ctypes.ArgumentError) and e.value.component is None
    assert e.value.t == 0.03
