"""Sensor model between the true motion and the INS: deterministic errors and Allan-variance noise.

Per sensor triad (gyros: x = omega_ib_b [rad/s]; accelerometers: x = f_b [m/s^2]), body axes
x forward, y up, z right. The measured signal is

    x_m = (I + M) (x + sf * x + asym * |x| + k2 * x^2) + bias + noise

- ``bias``: adds to the measured value (gyro drift, accelerometer zero offset);
- ``sf``: scale-factor error, positive magnifies; ``asym``: scale-factor asymmetry, the slope
  is (1 + sf + asym) for positive and (1 + sf - asym) for negative inputs; ``k2``: quadratic
  nonlinearity [s/rad or s^2/m];
- ``M``: small misalignment / non-orthogonality, ``M[i, j]`` (i != j) the sensitivity of axis i
  to input j [rad]; the diagonal is unused;
- ``noise``: the Allan-variance process of :mod:`sins_core.noise` (N, B with t_c, K, Q, and the
  physical quantizer q on the increments with the remainder carried), sampled exactly for any
  step, so the statistics do not depend on the communication step.

The increments over a step apply the same terms to the integrals: the linear terms exactly;
``|x|`` and ``x^2`` are integrated over the straight line between the step's end samples
(second order in the step; these terms are of order 1e-6 of the signal, so the residual is far
below every other error). With every term zero the outputs equal the inputs bit for bit.
"""
import math
from dataclasses import dataclass, field, fields

import numpy as np

from . import imu_kernels as IK
from . import noise, units
from .workspace import WorkspaceViews

AXES = ("x", "y", "z")
MIS_PAIRS = ("xy", "xz", "yx", "yz", "zx", "zy")
_DEG_H = units.RAD_PER_DEG / 3600  # deg/h -> rad/s

# Parameters of the Imu FMU, one table per triad: (name pattern, "{}" for the axis; unit; display
# unit; description; default; min). Defaults are the paper's values (data/paper_results.json); the white noise
# sits inside its per-sample standard-deviation range at 100 Hz (gyro 4.5e-5 deg/s, accelerometer
# 4e-4 m/s^2). The paper gives no bias instability: 0.002 deg/h and 5e-6 m/s^2 with t_c = 300 s
# are ours (navigation grade). The rows follow PARAMETER_KEYS.
PARAMETER_KEYS = ("bias", "sf", "sf_asym", "nonlin", "N", "B", "t_c", "K", "Q", "q")
NOISE_KEYS = ("N", "B", "t_c", "K", "Q", "q")
GYRO_PARAMETERS = (
    ("gyro_bias_{}_radps", "rad/s", "deg/h", "gyro bias (drift) {}; adds to the measured rate", 0.005 * _DEG_H,
     None),
    ("gyro_sf_{}", "1", "ppm", "gyro scale-factor error {}; measured = (1 + sf) * true", 0.8e-4, None),
    ("gyro_sf_asym_{}", "1", "ppm", "gyro scale-factor asymmetry {}: slope 1 + sf +- asym for +- rates", 0.8e-6, None),
    ("gyro_nonlin_{}_sprad", "s/rad", None, "gyro quadratic nonlinearity {}: + k2 * rate^2", 0.0, None),
    ("gyro_arw_{}_radpsqrts", "rad/sqrt(s)", "deg/sqrt(h)", "gyro angle random walk N {} (white rate noise)",
     7.854e-8, 0.0),
    ("gyro_bi_{}_radps", "rad/s", "deg/h", "gyro bias instability B {} (Gauss-Markov, flicker-floor equivalent)",
     0.002 * _DEG_H, 0.0),
    ("gyro_bi_tc_{}_s", "s", None, "correlation time t_c of the gyro bias instability {}", 300.0, 1e-6),
    ("gyro_rrw_{}_radpspsqrts", "rad/s/sqrt(s)", None, "gyro rate random walk K {}", 0.0, 0.0),
    ("gyro_qn_{}_rad", "rad", None, "gyro angle white noise Q {} (IEEE 952 quantization noise)", 0.0, 0.0),
    ("gyro_quant_{}_rad", "rad", None, "gyro increment LSB {} (0: none; the remainder is carried)", 0.0, 0.0),
)
ACCEL_PARAMETERS = (
    ("accel_bias_{}_mps2", "m/s2", "mg", "accelerometer bias {}; adds to the measured f", 4e-4, None),
    ("accel_sf_{}", "1", "ppm", "accelerometer scale-factor error {}", 1e-4, None),
    ("accel_sf_asym_{}", "1", "ppm", "accelerometer scale-factor asymmetry {}", 0.0, None),
    ("accel_nonlin_{}_s2pm", "s2/m", None, "accelerometer quadratic nonlinearity {}: + k2 * f^2", 0.0, None),
    ("accel_vrw_{}_mpspsqrts", "m/s/sqrt(s)", None, "accelerometer velocity random walk N {}", 4.0e-5, 0.0),
    ("accel_bi_{}_mps2", "m/s2", "mg", "accelerometer bias instability B {}", 5.0e-6, 0.0),
    ("accel_bi_tc_{}_s", "s", None, "correlation time t_c of the accelerometer bias instability {}", 300.0, 1e-6),
    ("accel_rrw_{}_mps2psqrts", "m/s2/sqrt(s)", None, "accelerometer rate random walk K {}", 0.0, 0.0),
    ("accel_qn_{}_mps", "m/s", None, "accelerometer velocity white noise Q {}", 0.0, 0.0),
    ("accel_quant_{}_mps", "m/s", None, "accelerometer increment LSB {} (0: none)", 0.0, 0.0),
)


def triad_parameters(table, prefix):
    """Flattened (name, unit, display unit, description, default, min) rows incl. misalignments."""
    out = [(n.format(a), u, du, d.format(a), v, lo) for n, u, du, d, v, lo in table for a in AXES]
    out += [(f"{prefix}_mis_{ij}_rad", "rad", None,
             f"{prefix} misalignment: sensitivity of axis {ij[0]} to input {ij[1]}", 0.0, None) for ij in MIS_PAIRS]
    return out


PARAMETERS = triad_parameters(GYRO_PARAMETERS, "gyro") + triad_parameters(ACCEL_PARAMETERS, "accel")
DEFAULTS = {row[0]: row[4] for row in PARAMETERS}
DEFAULT_SEED = 1  # the Imu FMU's seed parameter by default
# every sensor-error parameter (the correlation times are not errors)
ERROR_PARAMETERS = tuple(row[0] for row in PARAMETERS if "_tc_" not in row[0])


@dataclass(frozen=True)
class TriadErrors:
    """Errors of three sensors of one kind (each field one value per axis, SI)."""
    bias: tuple = (0.0, 0.0, 0.0)
    sf: tuple = (0.0, 0.0, 0.0)
    sf_asym: tuple = (0.0, 0.0, 0.0)
    nonlin: tuple = (0.0, 0.0, 0.0)
    mis: tuple = (0.0,) * 6                       # in the order of MIS_PAIRS
    noise: tuple = field(default_factory=lambda: (noise.AllanCoefficients(),) * 3)

    def __post_init__(self):
        for f in fields(self):
            if f.name == "noise":
                continue
            v = np.asarray(getattr(self, f.name), dtype=float)
            if not np.all(np.isfinite(v)):
                raise ValueError(f"sensor error {f.name} = {tuple(v)} must be finite")
        if len(self.noise) != 3:
            raise ValueError("noise needs one AllanCoefficients per axis")

    def mis_matrix(self):
        m = np.zeros((3, 3))
        for (i, j), v in zip(((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)), self.mis):
            m[i, j] = v
        return m

    def deterministic_is_zero(self):
        return not any(np.any(np.asarray(getattr(self, n)) != 0.0) for n in ("bias", "sf", "sf_asym", "nonlin", "mis"))

    def noise_is_zero(self):
        return all(c == noise.AllanCoefficients(t_c=c.t_c) for c in self.noise)


@dataclass(frozen=True)
class ImuErrors:
    gyro: TriadErrors = TriadErrors()
    accel: TriadErrors = TriadErrors()

    def is_ideal(self):
        return all(t.deterministic_is_zero() and t.noise_is_zero() for t in (self.gyro, self.accel))


class Triad(WorkspaceViews):
    """One triad's model state: last true sample, noise state and its discretization.

    ImuModel.step_into runs the compiled kernel (sins_core.imu_kernels) on it; :meth:`sample`,
    :meth:`increment` and noise.noise_step_discrete are the reference it reproduces."""

    Z_BLOCK = 256

    def __init__(self, err, rng):
        self.err = err
        self.one_plus_m = np.eye(3) + err.mis_matrix()
        self.mis = bool(np.any(err.mis_matrix()))
        self.sf = 1.0 + np.asarray(err.sf, float)
        self.asym = np.asarray(err.sf_asym, float)
        self.k2 = np.asarray(err.nonlin, float)
        self.bias = np.asarray(err.bias, float)
        self.nonlinear = bool(np.any(self.asym) or np.any(self.k2))
        self.det = not err.deterministic_is_zero()
        self.noisy = not err.noise_is_zero()
        self.disc = None
        self.disc_h = None
        # kernel arrays, views of one workspace (imu_kernels.W_*): last true sample x0, constants
        # (imu_kernels.C_*), flags, packed noise state, outputs
        self.ws = np.zeros(IK.N_WS)
        self._bind_views()
        self.cst[IK.C_SF], self.cst[IK.C_ASYM], self.cst[IK.C_K2], self.cst[IK.C_BIAS] = (
            self.sf, self.asym, self.k2, self.bias)
        self.cst[IK.C_M0:IK.C_M0 + 3] = self.one_plus_m
        self.flags[:] = (self.det, self.nonlinear, self.mis, self.noisy)
        if self.noisy:
            state = noise.new_state(3, list(err.noise), rng)
            self.st[IK.S_GM], self.st[IK.S_RRW], self.st[IK.S_REM], self.st[IK.S_W] = (
                state.gm, state.rrw, state.remainder, state.w)
        self.zbuf, self.zi = _NO_Z_BLOCK, 1            # empty: the first step draws a block

    _VIEWS = ("x0", "cst", "flags", "st", "out")   # imu_kernels.views order (WorkspaceViews)
    _views_of = staticmethod(IK.views)

    def _shape(self, v):
        return self.one_plus_m @ v if self.mis else v

    def sample(self, x):
        if not self.det:
            return x
        y = self.sf * x
        if self.nonlinear:
            y = y + self.asym * np.abs(x) + self.k2 * x * x
        return self._shape(y) + self.bias

    def increment(self, x0, x1, d, h):
        if not self.det:
            return d
        y = self.sf * d
        if self.nonlinear:
            # integrals of |x| and x^2 along the straight line x0 -> x1 over the step
            a0, a1 = np.abs(x0), np.abs(x1)
            same = x0 * x1 >= 0.0
            with np.errstate(divide="ignore", invalid="ignore"):
                i_abs = np.where(same, 0.5 * (a0 + a1), (x0 * x0 + x1 * x1) / (2.0 * np.maximum(a0 + a1, 1e-300)))
            i_sq = (x0 * x0 + x0 * x1 + x1 * x1) / 3.0
            y = y + h * (self.asym * i_abs + self.k2 * i_sq)
        return self._shape(y) + self.bias * h

    def noise_now(self):
        """Noise of the sample at the start (the bias processes only; no white part yet)."""
        return self.st[IK.S_GM] + self.st[IK.S_RRW] if self.noisy else 0.0

    def _discretize(self, h):
        d = noise.discretize(list(self.err.noise), h)
        self.disc, self.disc_h = d, h
        for row, v in ((IK.C_WHITE, d.white), (IK.C_PHI, d.gm_phi), (IK.C_GAIN, d.gm_gain), (IK.C_L11, d.gm_l11),
                       (IK.C_L21, d.gm_l21), (IK.C_L22, d.gm_l22), (IK.C_RL11, d.rrw_l11), (IK.C_RL21, d.rrw_l21),
                       (IK.C_RL22, d.rrw_l22), (IK.C_Q, d.q), (IK.C_QW, d.Q)):
            self.cst[row] = v

    def next_normals(self, h, rng):
        """(block, index): the next step's 6 x 3 standard normals are ``block[index]``; they are
        drawn Z_BLOCK steps at a time (the generator fills arrays in order, so the stream is the
        one of per-step draws, bit for bit). Updates the discretization if h changed."""
        if not self.noisy:
            return _NO_Z_BLOCK, 0
        if self.disc_h != h:
            self._discretize(h)
        if self.zi >= len(self.zbuf):
            self.zbuf, self.zi = rng.standard_normal((self.Z_BLOCK, 6, 3)), 0
        self.zi += 1
        return self.zbuf, self.zi - 1

    def normals_for(self, h, rng):
        """The normals of the next step of length h (a 6 x 3 view of :meth:`next_normals`)."""
        block, k = self.next_normals(h, rng)
        return block[k]


_NO_Z_BLOCK = np.zeros((1, 6, 3))  # a noise-free triad's "normals" (never read)


class ImuModel:
    """One IMU instance: its own random generator (seeded) and noise states; no globals."""

    def __init__(self, errors=ImuErrors(), seed=1):
        self.errors = errors
        self.ideal = errors.is_ideal()
        # one generator per triad, spawned from the seed: switching one triad's noise on or off
        # leaves the other's realization unchanged (and noise_step draws a fixed count per step)
        g_seq, a_seq = np.random.SeedSequence(int(seed)).spawn(2)
        self.rng_gyro = np.random.Generator(np.random.PCG64(g_seq))
        self.rng_accel = np.random.Generator(np.random.PCG64(a_seq))
        self.gyro = Triad(errors.gyro, self.rng_gyro)
        self.accel = Triad(errors.accel, self.rng_accel)

    def start(self, omega, f):
        """Measured samples at the start time (no increment yet)."""
        omega, f = np.asarray(omega, float), np.asarray(f, float)
        self.gyro.x0[:], self.accel.x0[:] = omega, f
        if self.ideal:
            return omega, f
        return self.gyro.sample(omega) + self.gyro.noise_now(), self.accel.sample(f) + self.accel.noise_now()

    def step(self, omega1, f1, dtheta, dv, h):
        """Measured (omega, f at t + h; dtheta, dv over [t, t + h]) from the true ones
        (:meth:`step_into` on packed copies)."""
        if self.ideal:
            return omega1, f1, dtheta, dv
        out = np.empty(12)
        self.step_into(np.concatenate((omega1, f1, dtheta, dv)).astype(float), h, out)
        return out[0:3], out[3:6], out[6:9], out[9:12]

    def step_into(self, x, h, out):
        """:meth:`step` on packed arrays: ``x`` = (omega, f, dtheta, dv) true (12), ``out`` the
        measured ones (12) in the same layout. Writes only finite values: a non-finite input
        (ValueError) or measurement (FloatingPointError) raises with ``out`` untouched."""
        if self.ideal:
            xs = x.tolist()
            # the sum is a cheap hint (numpy's all/isfinite cost ~3 us on 12 values); overflow
            # of a finite input falls through to the exact test
            if not math.isfinite(sum(xs)) and not all(map(math.isfinite, xs)):
                raise ValueError(f"input: true samples / increments {xs!r} are not finite")
            out[:] = x
            return
        g, a = self.gyro, self.accel
        ig, ia = g.zi, a.zi
        if g.disc_h == h and a.disc_h == h and ig < g.Z_BLOCK and ia < a.Z_BLOCK:
            zg, za = g.zbuf, a.zbuf               # the usual step: both triads noisy, same h
            g.zi, a.zi = ig + 1, ia + 1
        else:
            (zg, ig), (za, ia) = g.next_normals(h, self.rng_gyro), a.next_normals(h, self.rng_accel)
        bad = IK.imu_step(x, h, g.ws, zg, ig, a.ws, za, ia, out)
        if bad == 3:
            raise FloatingPointError(f"measured values are not finite for the true input {x.tolist()!r} "
                                     f"(gyro {g.out.tolist()!r}, accelerometer {a.out.tolist()!r})")
        if bad:
            what, sel = ("gyro", [0, 1, 2, 6, 7, 8]) if bad == 1 else ("accelerometer", [3, 4, 5, 9, 10, 11])
            raise ValueError(f"{what}: true sample / increment {x[sel].tolist()!r} is not finite")


def measure_block(model, omega, f, dtheta, dv, h):
    """Run ``model.step_into`` over rows of arrays (n, 3) (used by the direct, FMI-free path)."""
    if model.ideal:
        return omega, f, dtheta, dv
    x = np.concatenate([np.asarray(a, float) for a in (omega, f, dtheta, dv)], axis=1)
    out = np.empty_like(x)
    for j in range(len(x)):
        model.step_into(x[j], h, out[j])
    return out[:, 0:3], out[:, 3:6], out[:, 6:9], out[:, 9:12]


def errors_from_parameters(value):
    """ImuErrors from parameter values: ``value(name)`` for every name in PARAMETERS."""
    def triad(table, prefix):
        names = dict(zip(PARAMETER_KEYS, (row[0] for row in table)))

        def per_axis(key):
            return tuple(float(value(names[key].format(a))) for a in AXES)

        coefs = tuple(noise.AllanCoefficients(**{k: float(value(names[k].format(a))) for k in NOISE_KEYS})
                      for a in AXES)
        return TriadErrors(bias=per_axis("bias"), sf=per_axis("sf"), sf_asym=per_axis("sf_asym"),
                           nonlin=per_axis("nonlin"),
                           mis=tuple(float(value(f"{prefix}_mis_{ij}_rad")) for ij in MIS_PAIRS), noise=coefs)
    return ImuErrors(triad(GYRO_PARAMETERS, "gyro"), triad(ACCEL_PARAMETERS, "accel"))
