"""Allan-deviation analysis of recorded IMU channels and the fit of the noise coefficients.

``allan_deviation(x, rate, taus)``  overlapping Allan deviation (``allantools.oadev``, rate data)
                                    with the number of clusters and the 1-sigma error per tau
``fit_allan(taus, adev, err, ...)`` weighted least-squares fit of the Allan-variance model of
                                    ``sins_core.noise`` (N, B with t_c, K, q) and the per-tau
                                    noise-/motion-dominated classification
``analyse_record(record, ...)``     both for every channel of an ``ImuRecord``
``imu_parameters`` / ``write_imu_ssv`` / ``read_imu_ssv``  the Imu FMU's noise parameters
                                    (re-exported from ``allan_ssv``)

**Error bars** (IEEE Std 952, Allan 1966): ``err = adev / sqrt(2 (n_clusters - 1))`` with
``n_clusters = floor(n_samples / m)`` non-overlapping clusters of m samples (tau = m / rate);
conservative for the overlapping estimator.  A tau needs ``MIN_CLUSTERS`` clusters, else the
record is too short for it (``InputError``).

**Fit.**  The model Allan variance ``N^2/tau + sigma_b(B)^2 g(tau/t_c)/(tau/t_c)^2 + K^2 tau/3 +
q^2/(4 tau^2)`` (``sins_core.noise.allan_variance_model``) is linear in (N^2, B^2, K^2, q^2) for
a given t_c.  For each t_c we solve the weighted least-squares problem with non-negative squares
exactly (all active sets of the four terms) and iterate the weights on the model (3 passes);
the residual of point i is ``(model_i - avar_i) / (2 r_i model_i)`` with the relative adev error
``r_i = sqrt((err_i/adev_i)^2 + ERR_FLOOR^2)`` (the floor stands for the model's own error and
keeps the many precise short-tau points from outweighing the rest).  t_c is fitted (a log grid
from tau_lo/4 to tau_hi, then golden-section refinement) unless fixed; if the fit puts B at 0,
t_c is meaningless and reported as the default with no uncertainty.  Any coefficient can be
fixed (``fix={"q": 4.8e-7}``); for a record whose quantization count is known (PSINS LSB),
``analyse_record`` fixes q to it: otherwise the -1 slope of bounded motion would be read as
quantization, which the synthesized (zero-motion) signal cannot reproduce.

**Uncertainties**: from the covariance ``s^2 (J^T J)^-1`` of the weighted fit at the optimum
(J over the squared linear coefficients and ln t_c; ``s^2 = max(1, chi^2 / dof)``), mapped to the
coefficients (``sigma_N = sigma_{N^2} / (2 N)``).  For a term fitted as 0 the entry is the 1-sigma
upper limit ``sqrt(sigma_{c})``.  Neighbouring overlapping Allan points are correlated, which this
ignores: read the numbers as formal (optimistic) uncertainties.

**Noise- or motion-dominated** (per tau).  Motion (rocking, vibration, a manoeuvre) is
independent of the sensor noise, so it only ever *adds* Allan variance: the noise model must lie
on or below the record, and the record is noise-dominated where the two agree.
1. *shape test* (model-free): every noise term has a log-log Allan-deviation slope in
   [-1, +1/2] (quantization -1, white -1/2, bias instability 0, Gauss-Markov between -1/2 and
   +1/2, rate random walk +1/2), and so does any sum of them; where the quantization count is
   known (fixed q) and explains less than ``QUANT_SHARE`` of the Allan variance the band is
   [-1/2, +1/2] (a steeper fall means a bounded, returning excursion: motion).  A baseline of a
   factor ``SLOPE_BASELINE`` in tau whose slope leaves the band by more than
   ``3 sigma_slope + SLOPE_MARGIN`` marks its taus motion-dominated.  Also the curve of any sum
   of noise terms bends down (concave, in log-log) at most as fast as a lone Gauss-Markov term,
   ``d(slope)/d(ln tau) >= CURVATURE_MIN = -0.335``; a sharper bend (the peak of a rocking
   hump) beyond ``3 sigma + CURVATURE_MARGIN`` marks its three taus;
2. *excess test*: a tau where the record exceeds the fitted model by more than the tolerance
   ``max(EXCESS_MIN, EXCESS_SIGMAS r_i)`` (relative) is motion-dominated.
The fit starts on the longest run of consecutive taus (within [tau_min, tau_max]) passing the
shape test and, while any of its taus is off the model by more than the tolerance on either
side, drops the tau lying highest above the model (motion only adds) and refits.  Result: per
tau ``''`` noise-dominated, ``'shape'`` / ``'excess'`` motion-dominated, or ``'below'`` (record
below the model beyond the tolerance, outside the fitted taus: the model overestimates there).

What this can and cannot tell: motion whose Allan curve looks like noise (e.g. slow random
tilting seen by an accelerometer through gravity) passes both tests; the result then describes
sensor noise plus that motion, an upper bound of the sensor noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sins_core.noise import AllanCoefficients, allan_variance_terms

from .allan_io import ImuRecord
from .allan_ssv import imu_parameters, parameter_name, read_imu_ssv, write_imu_ssv  # noqa: F401
from .errors import InputError

MIN_CLUSTERS = 8
TAUS_PER_DECADE = 10
ERR_FLOOR = 0.05
SLOPE_MIN, SLOPE_MAX, SLOPE_MARGIN = -1.0, 0.5, 0.1
SLOPE_WHITE, QUANT_SHARE, SLOPE_BASELINE = -0.5, 0.1, 2.0
CURVATURE_MIN, CURVATURE_MARGIN = -0.335, 0.2
EXCESS_MIN, EXCESS_SIGMAS, BELOW_SIGMAS = 0.25, 2.0, 1.0
MIN_FIT_POINTS = 4
TERMS = ("N", "B", "K", "q")
PARAMS = ("N", "B", "t_c", "K", "q")


# ------------------------------------------------------------------------------ Allan deviation
@dataclass(frozen=True)
class AllanCurve:
    """Overlapping Allan deviation of a rate signal: ``taus`` (s), ``adev`` (rad/s or m/s^2),
    ``n_clusters`` (non-overlapping clusters per tau), ``err`` (1-sigma of adev)."""

    taus: np.ndarray
    adev: np.ndarray
    n_clusters: np.ndarray
    err: np.ndarray


def default_taus(n_samples: int, rate: float, per_decade: int = TAUS_PER_DECADE,
                 tau_min: float | None = None, tau_max: float | None = None) -> np.ndarray:
    """Log-spaced taus (s) that are whole numbers of samples, from one sample (or tau_min) to
    ``n_samples / MIN_CLUSTERS`` samples (or tau_max)."""
    m_lo = 1 if tau_min is None else max(1, int(math.ceil(tau_min * rate - 1e-9)))
    m_hi = n_samples // MIN_CLUSTERS if tau_max is None else int(math.floor(tau_max * rate
                                                                           + 1e-9))
    if m_hi < m_lo:
        return np.array([])
    k = max(2, int(round(per_decade * math.log10(max(m_hi / m_lo, 1.0)))) + 1)
    m = np.unique(np.round(np.geomspace(m_lo, m_hi, k)).astype(int))
    return m / rate


def allan_deviation(x, rate: float, taus=None, source: str = "signal") -> AllanCurve:
    """Overlapping Allan deviation of rate samples ``x`` (each the mean over 1/rate s) at
    ``taus`` (s; rounded to whole samples; default ``default_taus``)."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or not np.all(np.isfinite(x)):
        raise InputError(f"{source}: the signal must be a finite 1-D array")
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"{source}: sampling rate {rate!r} Hz must be finite and > 0")
    n = len(x)
    if taus is None:
        taus = default_taus(n, rate)
        if len(taus) == 0:
            raise InputError(f"{source}: {n} samples are too few for an Allan deviation "
                             f"(at least {MIN_CLUSTERS} needed)")
    m = np.unique(np.round(np.asarray(taus, dtype=float) * rate).astype(int))
    if len(m) == 0 or m[0] < 1:
        raise InputError(f"{source}: taus {taus!r} must be at least one sample (1/{rate:g} s)")
    if n // m[-1] < MIN_CLUSTERS:
        raise InputError(f"{source}: {n} samples ({n / rate:g} s) are too few for tau = "
                         f"{m[-1] / rate:g} s: {MIN_CLUSTERS} clusters "
                         f"({MIN_CLUSTERS * m[-1] / rate:g} s) are needed")
    import allantools

    t_out, adev, _, _ = allantools.oadev(x, rate=rate, data_type="freq", taus=m / rate)
    m_out = np.round(np.asarray(t_out) * rate).astype(int)
    if not np.array_equal(m_out, m):  # pragma: no cover - allantools dropped a tau
        raise InputError(f"{source}: allantools returned taus {t_out!r} for {m / rate!r}")
    nc = n // m
    return AllanCurve(m / rate, np.asarray(adev, float), nc, adev / np.sqrt(2.0 * (nc - 1)))


# ----------------------------------------------------------------------------------- the fit
@dataclass(frozen=True)
class FitResult:
    """Fit of one channel.

    ``coefs``: the fitted ``AllanCoefficients``; ``err``: 1-sigma per coefficient (``PARAMS``;
    for a term at 0 its 1-sigma upper limit; NaN for fixed ones and for t_c when B = 0);
    ``fixed``: the fixed coefficients; ``curve``: the record's Allan deviation; ``model_adev``:
    the fitted model at ``curve.taus``; ``motion``: per tau, motion-dominated; ``reason``: per
    tau '' (noise-dominated), 'shape' or 'excess' (motion-dominated) or 'below' (the record is
    below the model beyond the tolerance: the model overestimates the noise there, outside the
    fitted taus); ``fitted``: per tau, used in the fit;
    ``chi2_red``: reduced chi^2 of the fit; ``notes``: remarks for the user; ``consistent``:
    False if no noise model fits ``MIN_FIT_POINTS`` taus within the tolerances.
    """

    coefs: AllanCoefficients
    err: dict
    fixed: dict
    curve: AllanCurve
    model_adev: np.ndarray
    motion: np.ndarray
    reason: np.ndarray
    fitted: np.ndarray
    chi2_red: float
    channel: str = ""
    notes: tuple = field(default=())
    consistent: bool = True

    def ranges(self, mask) -> list[tuple[float, float]]:
        """Contiguous tau ranges (s) where ``mask`` holds, as (first tau, last tau)."""
        out, taus = [], self.curve.taus
        i = 0
        while i < len(taus):
            if mask[i]:
                j = i
                while j + 1 < len(taus) and mask[j + 1]:
                    j += 1
                out.append((float(taus[i]), float(taus[j])))
                i = j + 1
            else:
                i += 1
        return out

    def motion_ranges(self):
        return self.ranges(self.motion)

    @property
    def noise(self) -> np.ndarray:
        """Per tau: noise-dominated (passes the shape test, record within the tolerance of
        the fitted model on both sides)."""
        return self.reason == ""

    def noise_ranges(self):
        return self.ranges(self.noise)

    def fitted_range(self) -> tuple[float, float]:
        t = self.curve.taus[self.fitted]
        return float(t[0]), float(t[-1])


def _basis(taus: np.ndarray, t_c: float) -> np.ndarray:
    """Allan variance per unit of (N^2, B^2, K^2, q^2) at taus, columns in TERMS order."""
    unit = AllanCoefficients(N=1.0, B=1.0, t_c=t_c, K=1.0, q=1.0)
    terms = allan_variance_terms(unit, taus)
    return np.column_stack([terms[k] for k in TERMS])


def _nnls_small(A: np.ndarray, y: np.ndarray) -> np.ndarray:
    """min |A c - y| subject to c >= 0 for a few columns, by trying every active set."""
    ncol = A.shape[1]
    best, best_c = math.inf, np.zeros(ncol)
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    As = A / scale
    for mask in range(1, 2 ** ncol):
        cols = [j for j in range(ncol) if mask >> j & 1]
        sol, *_ = np.linalg.lstsq(As[:, cols], y, rcond=None)
        if np.any(sol < 0):
            continue
        c = np.zeros(ncol)
        c[cols] = sol
        r = float(np.sum((As @ c - y) ** 2))
        if r < best:
            best, best_c = r, c
    if not math.isfinite(best):
        best_c = np.zeros(ncol)
    return best_c / scale


def _solve_linear(taus, avar, rel, t_c, fixed):
    """Fit (N^2, B^2, K^2, q^2) at a given t_c -> (c, chi2, model avar): weighted least squares
    with sigma_i = 2 rel_i model_i (3 passes, the first weighted on the record)."""
    A = _basis(taus, t_c)
    free = [j for j, k in enumerate(TERMS) if k not in fixed]
    known = sum((fixed[k] ** 2 * A[:, j] for j, k in enumerate(TERMS) if k in fixed),
                np.zeros(len(taus)))
    c = np.array([fixed[k] ** 2 if k in fixed else 0.0 for k in TERMS])
    ref = avar
    model = A @ c
    for _ in range(3):
        sig = 2.0 * rel * ref
        if free:
            c[free] = _nnls_small(A[:, free] / sig[:, None], (avar - known) / sig)
        model = A @ c
        ref = np.where(model > 0, model, avar)
    chi2 = float(np.sum(((avar - ref) / (2.0 * rel * ref)) ** 2))
    return c, chi2, model


def _golden_min(f, a: float, b: float, iters: int = 30) -> float:
    r = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iters):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - r * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + r * (b - a)
            fd = f(d)
    return (a + b) / 2.0


def _fit_set(taus, avar, rel, fixed):
    """Best (c, t_c, chi2, model) over t_c for the points given (t_c fixed if given or if B
    is fixed at 0)."""
    if "t_c" in fixed or fixed.get("B", None) == 0.0:
        t_c = fixed.get("t_c", AllanCoefficients().t_c)
        c, chi2, model = _solve_linear(taus, avar, rel, t_c, fixed)
        return c, t_c, chi2, model
    lo, hi = math.log(taus[0] / 4.0), math.log(taus[-1])
    grid = np.linspace(lo, hi, 41)

    def loss(lt):
        return _solve_linear(taus, avar, rel, math.exp(lt), fixed)[1]

    chis = [loss(g) for g in grid]
    k = int(np.argmin(chis))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    g = _golden_min(loss, a, b)
    if loss(g) > chis[k]:
        g = grid[k]
    t_c = math.exp(g)
    c, chi2, model = _solve_linear(taus, avar, rel, t_c, fixed)
    return c, t_c, chi2, model


def _uncertainties(taus, avar, rel, c, t_c, model, fixed, chi2):
    """1-sigma of N, B, t_c, K, q (see the module docstring)."""
    sig = 2.0 * rel * model
    free = [j for j, k in enumerate(TERMS) if k not in fixed]
    cols = [_basis(taus, t_c)[:, j] / sig for j in free]
    with_tc = "t_c" not in fixed and c[1] > 0
    if with_tc:
        h = 1e-4
        up = _basis(taus, t_c * math.exp(h)) @ c
        dn = _basis(taus, t_c * math.exp(-h)) @ c
        cols.append((up - dn) / (2 * h) / sig)
    err = {k: math.nan for k in PARAMS}
    if not cols:
        return err
    J = np.column_stack(cols)
    dof = max(len(taus) - J.shape[1], 1)
    s2 = max(1.0, chi2 / dof)
    norm = np.linalg.norm(J, axis=0)
    norm[norm == 0] = 1.0
    Js = J / norm
    cov = np.linalg.pinv(Js.T @ Js) / np.outer(norm, norm) * s2
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    for i, j in enumerate(free):
        k = TERMS[j]
        err[k] = sd[i] / (2.0 * math.sqrt(c[j])) if c[j] > 0 else math.sqrt(sd[i])
    if with_tc:
        err["t_c"] = t_c * sd[-1]
    return err


def shape_flags(taus, adev, err, q: float | None = None) -> np.ndarray:
    """Per tau: motion-dominated by the shape test of the module docstring (slope outside
    [-1, 1/2] -- [-1/2, 1/2] where a known quantization ``q`` explains less than
    ``QUANT_SHARE`` of the Allan variance -- or a downward bend sharper than any Gauss-Markov
    hump, beyond the statistical tolerance)."""
    taus, adev, err = (np.asarray(a, dtype=float) for a in (taus, adev, err))
    flags = np.zeros(len(taus), dtype=bool)
    if len(taus) < 2:
        return flags
    rel = err / adev
    lt, la = np.log(taus), np.log(adev)
    share = np.zeros(len(taus)) if q is None else q ** 2 / (4.0 * taus ** 2) / adev ** 2
    for i in range(len(taus) - 1):
        j = int(np.searchsorted(lt, lt[i] + math.log(SLOPE_BASELINE) - 1e-9))
        if j >= len(taus):
            break
        dl = lt[j] - lt[i]
        slope = (la[j] - la[i]) / dl
        tol = 3.0 * math.hypot(rel[i], rel[j]) / dl + SLOPE_MARGIN
        lowest = SLOPE_WHITE if q is not None and max(share[i], share[j]) < QUANT_SHARE \
            else SLOPE_MIN
        if slope > SLOPE_MAX + tol or slope < lowest - tol:
            flags[i:j + 1] = True
    dl = np.diff(lt)
    slope = np.diff(la) / dl
    if len(taus) >= 3:
        half = 0.5 * (dl[1:] + dl[:-1])
        curv = np.diff(slope) / half
        sd = np.sqrt((rel[2:] / dl[1:]) ** 2 + (rel[1:-1] * (1 / dl[1:] + 1 / dl[:-1])) ** 2
                     + (rel[:-2] / dl[:-1]) ** 2) / half
        bent = curv < CURVATURE_MIN - (3.0 * sd + CURVATURE_MARGIN)
        flags[:-2] |= bent
        flags[1:-1] |= bent
        flags[2:] |= bent
    return flags


def _excess(adev, model_adev, rel):
    return adev > model_adev * (1.0 + np.maximum(EXCESS_MIN, EXCESS_SIGMAS * rel))


def _longest_run(mask: np.ndarray) -> np.ndarray:
    best, start, out = 0, None, np.zeros_like(mask)
    for i, v in enumerate(list(mask) + [False]):
        if v and start is None:
            start = i
        elif not v and start is not None:
            if i - start > best:
                best, out = i - start, np.zeros_like(mask)
                out[start:i] = True
            start = None
    return out


def _check_fixed(fixed) -> dict:
    out = {}
    for k, v in (fixed or {}).items():
        if k not in PARAMS:
            raise InputError(f"cannot fix unknown coefficient {k!r} (one of {PARAMS})")
        if v is None:
            continue
        x = float(v)
        if not math.isfinite(x) or x < 0 or (k == "t_c" and x == 0):
            raise InputError(f"fixed coefficient {k} = {v!r} must be finite and >= 0 "
                             f"(t_c > 0)")
        out[k] = x
    return out


def fit_allan(taus, adev, err, n_clusters=None, fix: dict | None = None,
              tau_min: float | None = None, tau_max: float | None = None,
              channel: str = "") -> FitResult:
    """Fit the noise model to an Allan-deviation curve and classify each tau.

    ``taus`` (s), ``adev`` and its 1-sigma ``err`` (rad/s or m/s^2); ``n_clusters`` only kept in
    the result; ``fix``: ``{coefficient: value}`` held fixed (SI); ``tau_min``/``tau_max`` (s)
    bound the taus used in the fit (the classification covers all).  See the module docstring.
    """
    taus, adev, err = (np.asarray(a, dtype=float) for a in (taus, adev, err))
    what = channel or "Allan curve"
    if not (taus.shape == adev.shape == err.shape) or taus.ndim != 1:
        raise InputError(f"{what}: taus, adev and err must be 1-D arrays of one length")
    if not (np.all(np.isfinite(taus)) and np.all(np.isfinite(adev))
            and np.all(np.isfinite(err))) or np.any(taus <= 0) or np.any(adev <= 0) \
            or np.any(err < 0) or np.any(np.diff(taus) <= 0):
        raise InputError(f"{what}: taus must increase and taus, adev, err be finite and > 0 "
                         f"(a signal without noise has adev 0 and cannot be fitted)")
    fixed = _check_fixed(fix)
    nc = np.zeros(len(taus), int) if n_clusters is None else np.asarray(n_clusters, int)
    curve = AllanCurve(taus, adev, nc, err)
    rel = np.sqrt((err / adev) ** 2 + ERR_FLOOR ** 2)
    avar = adev ** 2
    in_range = np.ones(len(taus), dtype=bool)
    if tau_min is not None:
        in_range &= taus >= tau_min * (1 - 1e-9)
    if tau_max is not None:
        in_range &= taus <= tau_max * (1 + 1e-9)
    shape = shape_flags(taus, adev, err, fixed.get("q"))
    candidates = in_range & ~shape
    if candidates.sum() < MIN_FIT_POINTS:
        raise InputError(f"{what}: fewer than {MIN_FIT_POINTS} taus in [{tau_min}, {tau_max}] "
                         f"s pass the shape test: the record is motion-dominated there and "
                         f"no noise fit is possible")
    limit = 1.0 + np.maximum(EXCESS_MIN, EXCESS_SIGMAS * rel)
    low = 1.0 + np.maximum(EXCESS_MIN, BELOW_SIGMAS * rel)
    use = _longest_run(candidates)
    consistent = True
    while True:  # drop the tau highest above the model until the fit is consistent
        idx = np.flatnonzero(use)
        c, t_c, chi2, model = _fit_set(taus[idx], avar[idx], rel[idx], fixed)
        ratio = adev[idx] / np.sqrt(np.maximum(model, 1e-300))
        if np.all(ratio <= limit[idx]) and np.all(ratio * low[idx] >= 1.0):
            break
        if len(idx) <= MIN_FIT_POINTS:
            consistent = False
            break
        worst = int(np.argmax(ratio / limit[idx]))  # motion only adds: drop the highest
        use[idx[worst]] = False
    full = _basis(taus, t_c) @ c
    idx = np.flatnonzero(use)
    errs = _uncertainties(taus[idx], avar[idx], rel[idx], c, t_c, model, fixed, chi2)
    vals = dict(zip(TERMS, np.sqrt(c)))
    notes = []
    if not consistent:
        notes.append(f"no noise model is consistent with {MIN_FIT_POINTS} or more taus of "
                     f"the longest run passing the shape test: the record is motion-dominated;"
                     f" the coefficients fit the last {len(idx)} taus and bound the noise from"
                     f" above")
    if vals["B"] == 0.0:
        t_c = fixed.get("t_c", AllanCoefficients().t_c)
        errs["t_c"] = math.nan
        notes.append("no bias-instability term found: t_c is the default, not fitted")
    for k in fixed:
        errs[k] = math.nan
    coefs = AllanCoefficients(N=vals["N"], B=vals["B"], t_c=t_c, K=vals["K"], q=vals["q"])
    model_adev = np.sqrt(full)
    excess = _excess(adev, model_adev, rel)
    below = adev * low < model_adev
    reason = np.where(shape, "shape", np.where(excess, "excess", np.where(below, "below", "")))
    dof = max(len(idx) - len([k for k in TERMS if k not in fixed]), 1)
    return FitResult(coefs, errs, fixed, curve, model_adev, shape | excess, reason, use,
                     chi2 / dof, channel, tuple(notes), consistent)


# --------------------------------------------------------------------------- whole records
def analyse_record(record: ImuRecord, tau_min: float | None = None,
                   tau_max: float | None = None, taus=None, fix: dict | None = None,
                   fix_known_quantization: bool = True) -> dict[str, FitResult]:
    """Allan deviation and fit of every channel of ``record`` -> ``{channel: FitResult}``.

    The Allan curve spans one sample to ``duration / MIN_CLUSTERS`` (or ``taus``); ``tau_min``
    and ``tau_max`` bound the fit (a ``tau_max`` beyond the record's reach is an error).  q is
    fixed to the record's known count (``record.quantization``) unless
    ``fix_known_quantization`` is False or ``fix`` says otherwise.
    """
    n = len(record.t_s)
    rate = record.rate_hz
    if tau_min is not None and tau_max is not None and not tau_min < tau_max:
        raise InputError(f"tau_min = {tau_min!r} s must be below tau_max = {tau_max!r} s")
    if tau_max is not None and n // max(1, int(round(tau_max * rate))) < MIN_CLUSTERS:
        raise InputError(f"{record.source}: {n} samples ({n / rate:g} s) are too few for "
                         f"tau_max = {tau_max:g} s: {MIN_CLUSTERS} clusters "
                         f"({MIN_CLUSTERS * tau_max:g} s) are needed")
    if taus is None:
        taus = default_taus(n, rate)
    out = {}
    for ch, x in record.channels.items():
        fx = dict(fix or {})
        if fix_known_quantization and ch in record.quantization and "q" not in fx:
            fx["q"] = record.quantization[ch]
        curve = allan_deviation(x, rate, taus, source=f"{record.source} [{ch}]")
        out[ch] = fit_allan(curve.taus, curve.adev, curve.err, curve.n_clusters, fix=fx,
                            tau_min=tau_min, tau_max=tau_max, channel=ch)
    return out
