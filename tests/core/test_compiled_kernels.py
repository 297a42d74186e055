"""The compiled per-step kernels against their reference implementations (a second path each):
the INS step against the generic Dormand-Prince and the input reconstruction, the sensor triad
against the array formulas and noise.noise_step_discrete, and numba against plain Python."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from repo_paths import SRC
from sins_core import dopri, imu, ins, jit, noise, reconstruct
from sins_core import imu_kernels as IK
from sins_core import ins_kernels as K
from sins_core import trajectory as T
from sins_core import trajectory_kernels as TK
from sins_fmu.studies import direct as D

RNG = np.random.default_rng(7)


def _hist(have_prev, h_prev=0.01):
    hs = np.zeros(K.N_HIST)
    hs[K.H_WM:K.H_WM + 3], hs[K.H_FM:K.H_FM + 3], hs[K.H_HAM] = RNG.normal(size=3), RNG.normal(size=3), 101.0
    hs[K.H_DTHM:K.H_DTHM + 3], hs[K.H_DVM:K.H_DVM + 3] = RNG.normal(size=3) * 0.01, RNG.normal(size=3) * 0.01
    hs[K.H_HM], hs[K.H_HAVE] = h_prev, float(have_prev)
    hs[K.H_W0:K.H_W0 + 3], hs[K.H_F0:K.H_F0 + 3], hs[K.H_HA0] = RNG.normal(size=3), RNG.normal(size=3), 102.0
    return hs


@pytest.mark.parametrize("have_prev,h_prev,case", [(True, 0.01, K.CASE_QUINTIC), (True, 0.02, K.CASE_CUBIC),
                                                   (False, 0.01, K.CASE_CUBIC)])
def test_input_polynomials_match_reconstruct(have_prev, h_prev, case):
    h = 0.01
    hs = _hist(have_prev, h_prev)
    x = np.concatenate((RNG.normal(size=12) * [1, 1, 1, 1, 1, 1, .01, .01, .01, .01, .01, .01], [103.0]))
    coef, ch = np.zeros((5, 6)), np.zeros(3)
    assert K.input_polys(hs, x, h, coef, ch) == case
    g = slice(K.H_W0, K.H_W0 + 3)
    f = slice(K.H_F0, K.H_F0 + 3)
    if case == K.CASE_QUINTIC:
        cw = reconstruct.rate_poly_quintic(hs[K.H_DTHM:K.H_DTHM + 3], x[6:9], hs[K.H_WM:K.H_WM + 3], hs[g], x[0:3], h)
        cf = reconstruct.rate_poly_quintic(hs[K.H_DVM:K.H_DVM + 3], x[9:12], hs[K.H_FM:K.H_FM + 3], hs[f], x[3:6], h)
        cv = reconstruct.value_poly([hs[K.H_HAM]], [hs[K.H_HA0]], [x[12]], True)[:, 0]
    else:
        cw = reconstruct.rate_poly_cubic(x[6:9], hs[g], x[0:3], h)
        cf = reconstruct.rate_poly_cubic(x[9:12], hs[f], x[3:6], h)
        cv = reconstruct.value_poly(None, [hs[K.H_HA0]], [x[12]], False)[:, 0]
    np.testing.assert_allclose(coef, np.concatenate((cw, cf), axis=1), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(ch, cv, rtol=1e-15)


def test_missing_start_samples_give_constant_rates():
    hs = np.zeros(K.N_HIST)
    x = np.concatenate((np.ones(6), np.arange(1.0, 7.0) * 1e-2, [50.0]))
    coef, ch = np.zeros((5, 6)), np.zeros(3)
    assert K.input_polys(hs, x, 0.01, coef, ch) == K.CASE_MISSING
    np.testing.assert_array_equal(coef[0], x[6:12] / 0.01)
    assert not np.any(coef[1:]) and tuple(ch) == (50.0, 0.0, 0.0)


@pytest.mark.parametrize("earth_model", ["sphere", "wgs84"])
@pytest.mark.parametrize("form,align,vform", [(K.EULER, 1.0, 0), (K.EULER, 0.0, 0), (2, 1.0, 1), (2, 0.0, 1),
                                              (2, 0.0, 2)])
def test_integrate_kernel_matches_generic_dormand_prince(form, align, vform, earth_model):
    """One communication step of the INS ODE: the kernel and sins_core.dopri.integrate driven by
    the kernel's right-hand side agree to rounding, accepted-step counts included."""
    p = ins.InsParams(lat0_rad=math.radians(60.0), psi0_rad=0.3, theta0_rad=0.05, gamma0_rad=-0.02,
                      earth_model=earth_model)
    core = ins.InsCore(p)
    y = core.y.copy() if form == K.EULER else core.euler_to_quat_state(core.y, 0.0)
    y[-4:] = [30.0, -20.0, 100.0, 1.0]                     # moving
    prm = core.prm.copy()
    prm[K.P_ALIGN], prm[K.P_VFORM] = align, vform
    prm[K.P_KLEVEL], prm[K.P_KVEL], prm[K.P_KAZ] = 3.0, 0.1, 1e-4
    coef = RNG.normal(size=(5, 6)) * 0.1
    coef[0, 4] += 9.8
    ch = np.array([100.0, 0.1, 0.01])
    t0, t1 = 10.0, 10.5                                   # several internal steps
    atol = np.full(y.size, 1e-12)
    u, out = np.zeros(6), np.zeros(y.size)

    def f(t, yy):
        K.rhs(form, t, np.ascontiguousarray(yy), t0, 1 / 0.5, coef, ch, prm, u, out)
        return out.copy()

    y_ref, h_ref, n_ref = dopri.integrate(f, t0, y, t1, 0.01, 1e-10, atol, 0.2)
    yk = y.copy()
    h_k, n_k = K.integrate(form, yk, t0, t1, t0, 1 / 0.5, coef, ch, 0.01, 1e-10, atol, 0.2, 1e-10, prm,
                           np.zeros((7, 12)), np.zeros(12), np.zeros(6), np.zeros(4), np.zeros(0))
    assert n_k == n_ref > 2
    # the proposal follows e^-0.2 of an error estimate made of cancelling terms: rounding shows
    assert h_k == pytest.approx(h_ref, rel=1e-4)
    np.testing.assert_allclose(yk, y_ref, rtol=1e-13, atol=1e-15)


def test_integrate_kernel_reports_a_singular_step():
    """A right-hand side that is NaN everywhere drives the step below the minimum: failure code."""
    y = np.array([0.0, math.pi / 2, 0, 0, 0, 0, 0, 0, 0, 0])      # theta = 90 deg: eq. 1 divides by 0
    prm = ins.InsCore(ins.InsParams()).prm.copy()
    fail = np.zeros(4)
    coef = np.zeros((5, 6))
    coef[0, 2] = 1.0
    h, n = K.integrate(K.EULER, y, 0.0, 0.01, 0.0, 100.0, coef, np.zeros(3), 0.01, 1e-12,
                       np.full(10, 1e-14), 0.01, 1e-10, prm, np.zeros((7, 12)), np.zeros(12), np.zeros(6), fail,
                       np.zeros(0))
    assert n == -1 and fail[0] == 1.0 and h < 1e-10


def _triad_reference(tri, x0, x1, d, h, z, state):
    """What the kernel must compute, from the array formulas and noise_step_discrete."""
    s, inc = tri.sample(x1), tri.increment(x0, x1, d, h)
    if not tri.noisy:
        return s, inc

    class _Fixed:                   # replays the kernel's normals
        def standard_normal(self, shape):
            return z

    inc, sn = noise.noise_step_discrete(state, noise.discretize(list(tri.err.noise), h), _Fixed(), inc)
    return s + sn, inc


@pytest.mark.parametrize("kind", ["ideal", "deterministic", "noisy", "quantized", "all"])
def test_triad_kernel_matches_reference(kind):
    c = noise.AllanCoefficients(N=1e-3, B=2e-4, t_c=50.0, K=1e-5, Q=1e-5,
                                q=1e-4 if kind in ("quantized", "all") else 0.0)
    det = kind in ("deterministic", "all")
    err = imu.TriadErrors(bias=(1e-3, -2e-3, 3e-3) if det else (0.0,) * 3,
                          sf=(1e-3, 2e-4, -5e-4) if det else (0.0,) * 3,
                          sf_asym=(1e-4,) * 3 if det else (0.0,) * 3, nonlin=(1e-2,) * 3 if det else (0.0,) * 3,
                          mis=(1e-3, -2e-3, 5e-4, 1e-4, -3e-4, 2e-3) if det else (0.0,) * 6,
                          noise=(c,) * 3 if kind in ("noisy", "quantized", "all") else (noise.AllanCoefficients(),) * 3)
    tri = imu.Triad(err, np.random.default_rng(3))
    state = noise.NoiseState(gm=tri.st[IK.S_GM].copy(), rrw=tri.st[IK.S_RRW].copy(),
                             remainder=tri.st[IK.S_REM].copy(), w=tri.st[IK.S_W].copy())
    tri.x0[:] = [0.3, -0.2, 0.05]             # in place: x0 is a view of the kernel workspace
    h = 0.01
    zs = np.random.default_rng(100).standard_normal((tri.Z_BLOCK, 6, 3))

    class _Fixed:                   # the block of normals the triad draws
        def standard_normal(self, shape):
            assert shape == zs.shape
            return zs

    for k in range(50):
        x1 = np.array([0.3 - 0.02 * k, -0.2 + 0.01 * k, 0.05 * math.cos(k)])   # crosses zero
        d = 0.5 * (tri.x0 + x1) * h
        ref = _triad_reference(tri, tri.x0.copy(), x1, d, h, zs[k], state)
        z = tri.normals_for(h, _Fixed())
        assert IK.triad_step(tri.x0, x1, d, h, tri.cst, tri.flags, tri.st, z, tri.out)
        out = tri.out
        np.testing.assert_allclose(out[0:3], ref[0], rtol=1e-15, atol=1e-18)
        np.testing.assert_allclose(out[3:6], ref[1], rtol=1e-15, atol=1e-18)
        np.testing.assert_array_equal(tri.x0, x1)
    if tri.noisy:
        np.testing.assert_allclose(tri.st[IK.S_REM], state.remainder, atol=1e-18)
        np.testing.assert_allclose(tri.st[IK.S_GM], state.gm, rtol=1e-15)


def test_triad_kernel_rejects_non_finite_input():
    m = imu.ImuModel(imu.ImuErrors(), seed=1)
    m.start(np.zeros(3), np.zeros(3))
    x = np.zeros(12)
    x[4] = math.nan
    with pytest.raises(ValueError, match="not finite"):
        m.step_into(x, 0.01, np.zeros(12))
    m = imu.ImuModel(imu.errors_from_parameters(imu.DEFAULTS.__getitem__), seed=1)   # paper defaults: noisy
    m.start(np.zeros(3), np.zeros(3))
    x[4] = math.inf
    with pytest.raises(ValueError, match="accelerometer.*not finite"):
        m.step_into(x, 0.01, np.zeros(12))


_SCRIPT = """
import json, sys
import numpy as np
from sins_core import jit, simulate, trajectory, scenarios
from sins_fmu.studies import direct as D
sets = {"Trajectory.accel_start_s": 10.0, "Trajectory.accel_mps2": 10.0, "Trajectory.rock_start_s": 10.0,
        "Trajectory.rock_ramp_s": 20.0, "Trajectory.loop_start_s": 60.0, "Ins.align_end_s": 5.0,
        "Ins.align_level_s": 2.0}
tp, ip, errs, seed = D.direct_inputs(D.scenario_values("loop", sets))
rec, ev = simulate.run_direct(trajectory.Track(tp), ip, 110.0, imu_errors=errs, seed=seed, record_every=50)
print(json.dumps({"jit": jit.ENABLED, "events": ev,
                  **{k: rec[k].tolist() for k in ("ins_r_e", "ins_q_be", "ins_psi_rad", "ins_algorithm_active")}}))
"""


def _run_script(jit_flag):
    env = dict(os.environ, SINS_CORE_JIT=jit_flag, PYTHONPATH=str(SRC))
    out = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_compiled_and_plain_python_kernels_agree():
    """The same source, compiled by numba and interpreted (SINS_CORE_JIT=0), over a shortened loop
    with real sensor errors through alignment and both algorithm switches: identical to 1e-12."""
    pytest.importorskip("numba")
    a, b = _run_script("1"), _run_script("0")
    assert a["jit"] is True and b["jit"] is False
    assert 2 in a["ins_algorithm_active"] and a["ins_algorithm_active"] == b["ins_algorithm_active"]
    assert [e[1] for e in a["events"]] == [e[1] for e in b["events"]]
    for key in ("ins_r_e", "ins_q_be", "ins_psi_rad"):
        x, y = np.array(a[key]), np.array(b[key])
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12 * np.max(np.abs(x)))


def test_block_drawn_normals_are_the_per_step_stream():
    """Normals drawn 256 steps at a time give the per-step draws' outputs bit for bit (across a
    block boundary), so the block size is no part of the noise realization."""
    errs = imu.errors_from_parameters(imu.DEFAULTS.__getitem__)
    a, b = imu.ImuModel(errs, seed=5), imu.ImuModel(errs, seed=5)
    b.gyro.Z_BLOCK = b.accel.Z_BLOCK = 1
    x = np.array([0.01, -0.02, 0.03, 0.1, 9.8, -0.2, 1e-4, -2e-4, 3e-4, 1e-3, 0.098, -2e-3])
    for m in (a, b):
        m.start(x[0:3], x[3:6])
    oa, ob = np.zeros(12), np.zeros(12)
    for k in range(600):
        a.step_into(x, 0.01, oa)
        b.step_into(x, 0.01, ob)
        np.testing.assert_array_equal(oa, ob)


# 1500 steps of 0.01 s from k0: at rest, accelerating, rocking in, through each phase of the loop,
# over the end of the acceleration (breakpoints 1555.55... and 1565.55... inside steps) and at
# cruise near the pole
TRUTH_PHASES = [("loop", 0), ("loop", 199000), ("loop", 200500), ("loop", 202500), ("pole_crossing", 99990),
                ("pole_crossing", 155400), ("pole_crossing", 1000000),
                ("loop:wgs84", 0), ("loop:wgs84", 200500), ("pole_crossing:wgs84", 99990),
                ("pole_crossing:wgs84", 1000000)]


def _track(scenario):
    """The scenario's Track; ``name:wgs84`` on the WGS84 Earth model."""

    name, _, model = scenario.partition(":")
    tp, *_ = D.direct_inputs(D.scenario_values(name, {"Trajectory.earth_model": model} if model else {}))
    return T.Track(tp)


def _steps(k0, n=1500, h=0.01):
    ks = np.arange(k0, k0 + n)
    return ks * h, (ks + 1) * h


def _requires_numba():
    if not jit.ENABLED:
        pytest.skip("numba not active: the vectorised path is the only one")


@pytest.mark.parametrize("scenario,k0", TRUTH_PHASES)
def test_truth_increment_kernel_is_the_vectorised_computation(scenario, k0):
    """The compiled per-point kinematics (trajectory_kernels) give the vectorised numpy
    computation's Gauss-Legendre increments bit for bit."""
    track = _track(scenario)
    ta, tb = _steps(k0)
    ref = T.gl_integrate_vectorised(track, ta, tb)
    _requires_numba()
    got = T.gl_integrate(track, ta, tb)
    np.testing.assert_array_equal(got[0], ref[0])
    np.testing.assert_array_equal(got[1], ref[1])


# Pose tolerance: the pose is the same arithmetic in both paths but for numpy's vectorised atan2,
# hypot and arcsin (possibly SIMD, a few ulp) against libm's and einsum's order of summation, so it
# agrees to ~2 ulp: 4e-16 max(1, |x|), |x| the largest component of the vector (r_e ~ 6.4e6 m ->
# 2.6e-9 m). The Euler angles are ill-conditioned near theta = +-90 deg (the loop passes at
# cos theta = 5e-5), so their bound is divided by cos theta.
_POSE = (("lat_rad", 1), ("lon_rad", 1), ("r_e", 3), ("v_e", 3), ("q_be", 4))
_EULER = ("psi_rad", "theta_rad", "gamma_rad")


def _assert_pose_close(got, ref):
    """got, ref: truth dicts (or column views of truth rows)."""
    for name, w in _POSE:
        a, b = np.asarray(got[name]).reshape(-1, w), np.asarray(ref[name]).reshape(-1, w)
        scale = np.maximum(1.0, np.abs(b).max(axis=1, keepdims=True))
        assert np.all(np.abs(a - b) <= 4e-16 * scale), name
    cos_th = np.cos(np.asarray(ref["theta_rad"]))
    for name in _EULER:
        a, b = np.asarray(got[name]), np.asarray(ref[name])
        assert np.all(np.abs(a - b) <= 4e-16 * np.maximum(1.0, np.abs(b)) / cos_th), name


def _row_dict(rows):
    return {name: rows[:, T.ROW_COLUMNS[name].start] if w == 1 else rows[:, T.ROW_COLUMNS[name]]
            for name, w in T.ROW_LAYOUT}


@pytest.mark.parametrize("scenario,k0", TRUTH_PHASES)
def test_compiled_truth_is_the_vectorised_truth(scenario, k0):
    """trajectory.truth through the compiled kernel: omega_ib_b, f_b and the altitude (which drive
    the IMU and INS) bit for bit as the vectorised reference, the pose to rounding (_POSE)."""

    track = _track(scenario)
    _, tb = _steps(k0)
    ref = T.truth_vectorised(track, tb)
    _requires_numba()
    got = T.truth(track, tb)
    assert got.keys() == ref.keys()
    for name in ("t", "alt_m", "omega_ib_b", "f_b"):
        np.testing.assert_array_equal(got[name], ref[name])
    _assert_pose_close(got, ref)
    # body_rates, the per-point rates on their own
    rates = [TK.body_rates(t, *track.kernel_data) for t in tb[::50]]
    np.testing.assert_array_equal([r[0] for r in rates], ref["omega_ib_b"][::50])
    np.testing.assert_array_equal([r[1] for r in rates], ref["f_b"][::50])


def _vectorised_rows(track, ta, tb, monkeypatch):
    """truth_rows on the numpy path (what runs without numba): the reference rows."""
    with monkeypatch.context() as m:
        m.setattr(T.jit, "ENABLED", False)
        return T.truth_rows(track, ta, tb)


def _assert_rows_match(got, ref):
    """Rows: altitude, rates and increments bit for bit, the pose to rounding."""
    exact = [T.ROW_COLUMNS[n] for n in ("alt_m", "omega_ib_b", "f_b", "dtheta", "dv")]
    for c in exact:
        np.testing.assert_array_equal(got[:, c], ref[:, c])
    _assert_pose_close(_row_dict(got), _row_dict(ref))


@pytest.mark.parametrize("scenario,k0", TRUTH_PHASES)
def test_truth_rows_are_the_vectorised_truth_and_increments(scenario, k0, monkeypatch):
    """The compiled block (trajectory_kernels.truth_block, the Trajectory FMU's rows) against
    the vectorised truth and increments, breakpoints inside steps included (pole_crossing 155400)."""
    track = _track(scenario)
    ta, tb = _steps(k0)
    ref = _vectorised_rows(track, ta, tb, monkeypatch)
    _requires_numba()
    out = np.full((ta.size, T.ROW_WIDTH), np.nan)
    got = T.truth_rows(track, ta, tb, out=out)
    assert got is out
    _assert_rows_match(got, ref)


def test_steps_containing_breakpoints_are_split_as_increments_splits_them(monkeypatch):
    """Steps with one, two or several breakpoints inside, or one on an end (not split): the
    compiled increments equal trajectory.increments' sum over the pieces bit for bit."""
    track = _track("loop")
    ta = np.array([999.995, 999.5, 1555.55, 1999.9, 1996.0, 2000.0, 2026.99, 2029.0])
    tb = np.array([1000.005, 1010.5, 1555.56, 2003.1, 2031.0, 2000.01, 2027.0, 2030.01])
    inside = [sum(a < b < c for b in track.breakpoints) for a, c in zip(ta, tb)]
    assert inside == [1, 2, 1, 2, 4, 0, 0, 1]
    ref = _vectorised_rows(track, ta, tb, monkeypatch)
    _requires_numba()
    got = T.truth_rows(track, ta, tb)
    _assert_rows_match(got, ref)
    # the split matters: the unsplit rule differs where a breakpoint is inside
    dth, _ = T.gl_integrate(track, ta, tb)
    inc = T.ROW_COLUMNS["dtheta"]
    assert all(np.array_equal(dth[i], got[i, inc]) == (inside[i] == 0) for i in range(ta.size))


_ROWS_SCRIPT = """
import json, sys
import numpy as np
from sins_core import jit, trajectory, trajectory_kernels as TK
from sins_fmu.studies import direct as D
out = {"jit": jit.ENABLED}
for scenario, ta, tb in json.loads(sys.argv[1]):
    track = trajectory.Track(D.direct_inputs(D.scenario_values(scenario))[0])
    ta, tb = np.array(ta), np.array(tb)
    rows = np.empty((ta.size, trajectory.ROW_WIDTH))
    TK.truth_block(ta, tb, trajectory.GL_NODES, trajectory.GL_WEIGHTS, np.array(track.breakpoints),
                   *track.kernel_data, rows)
    out[scenario] = rows.tolist()
print(json.dumps(out))
"""


def test_plain_python_truth_block_is_the_compiled_one():
    """trajectory_kernels.truth_block interpreted (SINS_CORE_JIT=0) and compiled, through the
    loop's vertical and over the pole, with breakpoints inside steps: the same rows (the pose to
    rounding: Python's math.hypot is not libm's)."""
    _requires_numba()
    pa, pb = _steps(1008900, 300)
    cases = [("loop", *_steps(200800, 300)),     # the pole, after two steps with breakpoints inside
             ("pole_crossing", np.r_[1555.55, 1000.0, pa], np.r_[1555.56, 1560.0, pb])]
    env = dict(os.environ, SINS_CORE_JIT="0", PYTHONPATH=str(SRC))
    arg = json.dumps([(s, a.tolist(), b.tolist()) for s, a, b in cases])
    run = subprocess.run([sys.executable, "-c", _ROWS_SCRIPT, arg], env=env, capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr
    plain = json.loads(run.stdout)
    assert plain["jit"] is False
    for scenario, ta, tb in cases:
        _assert_rows_match(T.truth_rows(_track(scenario), ta, tb), np.array(plain[scenario]))
