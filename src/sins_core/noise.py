"""Sensor noise from Allan-variance coefficients, sampled exactly at any step H.

One channel (a gyro or accelerometer axis) is the sum of three independent continuous-time
processes added to the true rate (rad/s) or specific force (m/s^2), a white noise on the sampled
angle (velocity), and the quantization of the delivered increments:

- white rate noise of two-sided PSD N^2 (angle / velocity random walk; N in rad/sqrt(s) or
  m/s/sqrt(s)); its integral over H is ``N sqrt(H) z``;
- bias instability: a first-order Gauss-Markov process ``b' = -b/t_c + sqrt(2/t_c) sigma_b w``
  with correlation time t_c (s) and stationary std sigma_b (rad/s or m/s^2);
- rate random walk ``x' = K w`` (K in rad/s/sqrt(s) or m/s^2/sqrt(s));
- white angle (velocity) noise Q (rad or m/s): the IEEE Std 952 "quantization noise"
  coefficient, Allan variance ``3 Q^2 / tau^2``;
- quantization of the delivered increments to a physical count q (rad or m/s per count, the
  readout's LSB), the remainder carried.

**B and sigma_b.**  The IEEE Std 952 bias-instability (flicker) floor is
``adev = sqrt(2 ln 2 / pi) B = 0.6643 B``.  A Gauss-Markov process has no floor but a peak,
``adev_max = GM_PEAK_ADEV * sigma_b = 0.61736 sigma_b`` at ``tau = GM_PEAK_X * t_c = 1.8926 t_c``.
We choose ``sigma_b = B sqrt(2 ln 2 / pi) / GM_PEAK_ADEV = 1.0760 B`` so that the GM peak equals the
flicker floor of the same B (``sigma_b_from_B``; tested).

**Exact discretization.**  Each process is a linear SDE; over one step its end value and its
integral over the step are jointly Gaussian given the start value.  We draw them with the exact
2x2 covariance (Cholesky factor), so the statistics of the increments do not depend on H: for
any tau that is a multiple of H the Allan variance of the delivered increments is exactly
``allan_variance_model`` (quantization: under dither, see below).

**White angle noise Q** is a white noise on the *sampled angle*: the angle (velocity) delivered at
sampling instant k is the true one plus ``Q w_k``, ``w_k ~ N(0, 1)`` independent, so the increment
of step k gets ``Q (w_{k+1} - w_k)`` (``w`` of the last instant is kept in ``NoiseState.w``).  Over
tau = m H its Allan variance is ``Q^2 E[(w_2m - 2 w_m + w_0)^2] / (2 tau^2) = 3 Q^2 / tau^2`` for
every m >= 1: exact and the same at every step H.  Q is the IEEE 952 coefficient of the tau^-1
Allan-deviation slope whatever causes it; ``q`` is the readout's actual count, which gives that
slope (``Q = q / sqrt(12)``) only under dither.

**Quantization** acts on the increment: ``total = increment + remainder``, the delivered value is
``q * round(total / q)`` and the new remainder ``total - delivered`` (``|remainder| <= q / 2``) is
carried to the next step, so the cumulative quantized angle never drifts from the unquantized
one by more than q/2.  With enough dither (noise per step of the order of q or more) the angle
error is white and uniform with variance q^2/12, giving the IEEE 952 term ``3 Q^2 / tau^2`` with
``Q = q / sqrt(12)``, i.e. ``q^2 / (4 tau^2)``.  (IEEE 952's Q is the *coefficient*, the field
``Q``; the field ``q`` is the *count size*.)

**Rate samples.**  A white rate has no finite instantaneous value.  The rate sample at t+H gets
``b(t+H) + x(t+H) + white_H / H`` where ``white_H`` is the white part of this step's increment:
the step average of the white noise, so the sample is consistent with the increment (the
variance of its white part, N^2 / H, necessarily depends on H); likewise the white-angle part
``Q (w_{k+1} - w_k) / H``.  Rate samples are not quantized.

**Random numbers.**  Every step draws exactly ``6 * n_axes`` standard normals from the given
generator (rows: white, GM state, GM integral, RRW state, RRW integral, white angle), and
``new_state`` with coefficients and generator ``2 * n_axes`` (GM start, first white angle),
whatever the coefficients, so switching one term on or off leaves the others' realizations
unchanged.
Pure functions: the only mutable object is the ``NoiseState`` passed in (updated in place).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

#: tau / t_c at the peak of a Gauss-Markov process's Allan deviation.
GM_PEAK_X = 1.8926178073412692
#: peak Allan deviation of a Gauss-Markov process divided by its stationary std.
GM_PEAK_ADEV = 0.6173642831444414
#: IEEE 952 flicker floor: adev = FLICKER_FLOOR * B.
FLICKER_FLOOR = math.sqrt(2.0 * math.log(2.0) / math.pi)

_FIELDS = ("N", "B", "t_c", "K", "q", "Q")


def sigma_b_from_B(B):
    """Stationary GM std (rad/s or m/s^2) whose Allan-deviation peak is the flicker floor of B."""
    return np.asarray(B, dtype=float) * (FLICKER_FLOOR / GM_PEAK_ADEV)


def B_from_sigma_b(sigma_b):
    """Inverse of ``sigma_b_from_B``."""
    return np.asarray(sigma_b, dtype=float) * (GM_PEAK_ADEV / FLICKER_FLOOR)


def _check_value(name: str, value, positive: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not a number") from None
    if not math.isfinite(x) or x < 0.0 or (positive and x == 0.0):
        need = "finite and > 0" if positive else "finite and >= 0"
        raise ValueError(f"{name} = {value!r} must be {need}")
    return x


@dataclass(frozen=True)
class AllanCoefficients:
    """Noise coefficients of one channel, SI.

    N   white rate noise (angle/velocity random walk): rad/sqrt(s) or m/s/sqrt(s)
    B   bias instability (IEEE 952 flicker-floor coefficient): rad/s or m/s^2
    t_c correlation time of the Gauss-Markov bias process: s (> 0)
    K   rate random walk: rad/s/sqrt(s) or m/s^2/sqrt(s)
    q   quantization count (LSB) of the increments: rad or m/s (0: no quantization)
    Q   white angle / velocity noise (IEEE 952 quantization-noise coefficient): rad or m/s
    """

    N: float = 0.0
    B: float = 0.0
    t_c: float = 100.0
    K: float = 0.0
    q: float = 0.0
    Q: float = 0.0

    def __post_init__(self):
        for name in _FIELDS:
            value = _check_value(f"noise coefficient {name}", getattr(self, name),
                                 positive=(name == "t_c"))
            object.__setattr__(self, name, value)

    @property
    def sigma_b(self) -> float:
        """Stationary std of the Gauss-Markov bias process (see module docstring)."""
        return float(sigma_b_from_B(self.B))


@dataclass
class NoiseState:
    """Per-axis state: GM bias value, RRW value (rad/s or m/s^2), quantization remainder
    (rad or m/s), the standard normal ``w`` of the white angle noise at the last instant."""

    gm: np.ndarray
    rrw: np.ndarray
    remainder: np.ndarray
    w: np.ndarray | None = None

    def __post_init__(self):
        if self.w is None:
            self.w = np.zeros(np.shape(self.gm))


def new_state(n_axes: int, coefs: Sequence[AllanCoefficients] | None = None,
              rng: np.random.Generator | None = None) -> NoiseState:
    """Initial state: all zero; with ``coefs`` and ``rng`` the GM bias starts stationary
    (``N(0, sigma_b^2)``) and the white angle noise at a fresh draw ``w_0`` (``2 n_axes``
    normals drawn, whatever the coefficients), the RRW and the remainder at 0."""
    n = int(n_axes)
    if n < 1 or n != n_axes:
        raise ValueError(f"n_axes = {n_axes!r} must be a positive integer")
    gm, w = np.zeros(n), np.zeros(n)
    if coefs is not None and rng is not None:
        sig = np.array([c.sigma_b for c in _check_coefs(coefs, n)])
        z = rng.standard_normal((2, n))
        gm, w = sig * z[0], z[1]
    return NoiseState(gm=gm, rrw=np.zeros(n), remainder=np.zeros(n), w=w)


def _check_coefs(coefs, n_axes: int) -> list:
    coefs = list(coefs)
    if len(coefs) != n_axes:
        raise ValueError(f"{len(coefs)} noise coefficient sets for {n_axes} axes")
    for i, c in enumerate(coefs):
        if not isinstance(c, AllanCoefficients):
            raise ValueError(f"axis {i}: {c!r} is not an AllanCoefficients")
    return coefs


def _gm_g(x):
    """``g(x) = 2x - 3 + 4 exp(-x) - exp(-2x)`` (x = H / t_c >= 0), by series for small x.

    ``sigma_b^2 t_c^2 g(x)`` is the variance of the GM integral over H given the start value,
    and ``sigma_b^2 g(x) / x^2`` the GM Allan variance at tau = x t_c.
    """
    x = np.asarray(x, dtype=float)
    small = x < 0.1
    xs = np.where(small, x, 0.0)
    # g = sum_{n>=3} (-1)^n (4 - 2^n) x^n / n!
    series = np.zeros_like(xs)
    term_fact = 1.0
    for n in range(3, 16):
        term_fact *= n if n > 3 else 6.0
        series = series + ((-1.0) ** n) * (4.0 - 2.0 ** n) * xs ** n / term_fact
    xl = np.where(small, 1.0, x)
    direct = 2.0 * xl - 3.0 + 4.0 * np.exp(-xl) - np.exp(-2.0 * xl)
    return np.where(small, series, direct)


@dataclass(frozen=True)
class Discretization:
    """Per-axis constants of one step H (arrays of length n_axes); see ``discretize``."""

    H: float
    white: np.ndarray       # N sqrt(H)
    gm_phi: np.ndarray      # exp(-H/t_c)
    gm_gain: np.ndarray     # t_c (1 - phi): integral of the decaying start value
    gm_l11: np.ndarray      # Cholesky factor of the (state, integral) innovation covariance
    gm_l21: np.ndarray
    gm_l22: np.ndarray
    rrw_l11: np.ndarray     # K sqrt(H)
    rrw_l21: np.ndarray     # K H^1.5 / 2
    rrw_l22: np.ndarray     # K H^1.5 / sqrt(12)
    q: np.ndarray
    Q: np.ndarray           # white angle noise (rad or m/s)


def discretize(coefs: Sequence[AllanCoefficients], H: float) -> Discretization:
    """Exact one-step constants for step ``H`` (s).

    GM with ``phi = exp(-x)``, ``x = H/t_c``: state innovation variance ``sigma^2 (1 - phi^2)``,
    integral innovation variance ``sigma^2 t_c^2 g(x)``, covariance ``sigma^2 t_c (1 - phi)^2``.
    RRW: ``K^2 [[H, H^2/2], [H^2/2, H^3/3]]``.  White angle noise: ``Q`` as is (no H).
    """
    h = _check_value("step H", H, positive=True)
    coefs = list(coefs)
    _check_coefs(coefs, len(coefs))
    if not coefs:
        raise ValueError("no noise coefficient sets given")
    N = np.array([c.N for c in coefs])
    sig = np.array([c.sigma_b for c in coefs])
    tc = np.array([c.t_c for c in coefs])
    K = np.array([c.K for c in coefs])
    x = h / tc
    one_m_phi = -np.expm1(-x)
    phi = 1.0 - one_m_phi
    l11 = sig * np.sqrt(one_m_phi * (1.0 + phi))
    l21 = sig * tc * one_m_phi ** 1.5 / np.sqrt(1.0 + phi)
    l22 = sig * tc * np.sqrt(np.maximum(_gm_g(x) - one_m_phi ** 3 / (1.0 + phi), 0.0))
    h15 = h ** 1.5
    return Discretization(H=h, white=N * math.sqrt(h), gm_phi=phi, gm_gain=tc * one_m_phi,
                          gm_l11=l11, gm_l21=l21, gm_l22=l22, rrw_l11=K * math.sqrt(h),
                          rrw_l21=K * h15 / 2.0, rrw_l22=K * h15 / math.sqrt(12.0),
                          q=np.array([c.q for c in coefs]), Q=np.array([c.Q for c in coefs]))


def noise_step_discrete(state: NoiseState, disc: Discretization, rng: np.random.Generator,
                        true_increment) -> tuple[np.ndarray, np.ndarray]:
    """``noise_step`` with precomputed ``discretize(coefs, H)`` (same numbers, bit for bit)."""
    d = np.asarray(true_increment, dtype=float)
    n = disc.white.shape[0]
    if state.gm.shape != (n,):
        raise ValueError(f"{n} noise coefficient sets for {state.gm.shape[0]} axes")
    if d.shape != (n,):
        raise ValueError(f"true_increment has shape {d.shape}, expected ({n},)")
    if not np.all(np.isfinite(d)):
        raise ValueError(f"true_increment {d.tolist()!r} is not finite")
    z = rng.standard_normal((6, n))
    white = disc.white * z[0]
    angle = disc.Q * (z[5] - state.w)
    b0, x0 = state.gm, state.rrw
    b1 = disc.gm_phi * b0 + disc.gm_l11 * z[1]
    gm_int = disc.gm_gain * b0 + disc.gm_l21 * z[1] + disc.gm_l22 * z[2]
    x1 = x0 + disc.rrw_l11 * z[3]
    rrw_int = x0 * disc.H + disc.rrw_l21 * z[3] + disc.rrw_l22 * z[4]
    total = d + white + angle + gm_int + rrw_int + state.remainder
    quantized = disc.q > 0.0
    qs = np.where(quantized, disc.q, 1.0)
    out = np.where(quantized, qs * np.round(total / qs), total)
    state.remainder = total - out
    state.gm, state.rrw, state.w = b1, x1, z[5]
    return out, b1 + x1 + (white + angle) / disc.H


def noise_step(state: NoiseState, coefs: Sequence[AllanCoefficients], rng: np.random.Generator,
               H: float, true_increment) -> tuple[np.ndarray, np.ndarray]:
    """Advance the noise over [t, t+H] (``state`` is updated in place).

    Returns ``(measured_increment, rate_sample_noise)``:
    ``measured_increment`` = quantize(true_increment + white + integral of (b + x) over the step
    + Q (w_{k+1} - w_k) + carried remainder) (rad or m/s per axis); ``rate_sample_noise`` = the
    noise to add to the rate sample at t+H, ``b(t+H) + x(t+H) + (white + Q (w_{k+1} - w_k)) / H``
    (rad/s or m/s^2).
    """
    return noise_step_discrete(state, discretize(coefs, H), rng, true_increment)


def allan_variance_terms(coef: AllanCoefficients, tau) -> dict[str, np.ndarray]:
    """Allan variance of each term at ``tau`` (s): keys ``N``, ``B`` (the GM), ``K``, ``Q``
    (white angle noise) and ``q`` (quantization count, under dither)."""
    tau = np.asarray(tau, dtype=float)
    if np.any(~np.isfinite(tau)) or np.any(tau <= 0.0):
        raise ValueError(f"tau must be finite and > 0, got {tau!r}")
    x = tau / coef.t_c
    return {"N": coef.N ** 2 / tau,
            "B": coef.sigma_b ** 2 * _gm_g(x) / x ** 2,
            "K": coef.K ** 2 * tau / 3.0,
            "Q": 3.0 * coef.Q ** 2 / tau ** 2,
            "q": coef.q ** 2 / (4.0 * tau ** 2)}


def allan_variance_model(coef: AllanCoefficients, tau) -> np.ndarray:
    """Allan variance (rad^2/s^2 or m^2/s^4) of a channel at averaging times ``tau`` (s):
    ``N^2/tau + sigma_b^2 g(x)/x^2 (x = tau/t_c) + K^2 tau/3 + 3 Q^2/tau^2
    + 3 (q/sqrt(12))^2/tau^2``."""
    return sum(allan_variance_terms(coef, tau).values())


def synthesize(coefs: Sequence[AllanCoefficients], rng: np.random.Generator, H: float,
               n_samples: int, stationary: bool = True) -> np.ndarray:
    """Noise increments (n_samples, n_axes) for zero true motion, from ``noise_step``.

    With ``stationary`` the GM bias starts from its stationary distribution (``new_state`` with
    coefs and rng), else from 0.  Divide by H for rate (specific-force) samples.
    """
    coefs = list(coefs)
    n = int(n_samples)
    if n < 1 or n != n_samples:
        raise ValueError(f"n_samples = {n_samples!r} must be a positive integer")
    disc = discretize(coefs, H)
    state = new_state(len(coefs), coefs, rng) if stationary else new_state(len(coefs))
    zero = np.zeros(len(coefs))
    out = np.empty((n, len(coefs)))
    for k in range(n):
        out[k] = noise_step_discrete(state, disc, rng, zero)[0]
    return out
