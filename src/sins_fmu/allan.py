"""Allan-deviation analysis of recorded IMU channels and the fit of the noise coefficients.

``allan_deviation(x, rate, taus)``  overlapping Allan deviation (``allantools.oadev``, rate data)
                                    with the number of clusters and the 1-sigma error per tau
``fit_allan(taus, adev, err, ...)`` weighted least-squares fit of the Allan-variance model of
                                    ``sins_core.noise`` (N, B with t_c, K, Q; q fixed) and the
                                    per-tau noise-/motion-dominated classification
``tilt_coherence(record, taus)``    per tau, the share of each horizontal channel's Allan
                                    variance that is a tilt seen alike by gyros and, through
                                    gravity, accelerometers (motion)
``analyse_record(record, ...)``     all of it for every channel of an ``ImuRecord``
``imu_parameters`` / ``write_imu_ssv`` / ``read_imu_ssv``  the Imu FMU's noise parameters
                                    (re-exported from ``allan_ssv``)

**Error bars** (IEEE Std 952, Allan 1966): ``err = adev / sqrt(2 (n_clusters - 1))`` with
``n_clusters = floor(n_samples / m)`` non-overlapping clusters of m samples (tau = m / rate);
conservative for the overlapping estimator.  A tau needs ``MIN_CLUSTERS`` clusters, else the
record is too short for it (``InputError``).

**Fit.**  The model Allan variance ``N^2/tau + sigma_b(B)^2 g(tau/t_c)/(tau/t_c)^2 + K^2 tau/3 +
3 Q^2/tau^2 + q^2/(4 tau^2)`` (``sins_core.noise.allan_variance_model``) is linear in (N^2, B^2,
K^2, Q^2, q^2) for a given t_c.  For each t_c we solve the weighted least-squares problem with
non-negative squares (Lawson-Hanson NNLS) under the noise ceiling below, and iterate the weights
on the model (3 passes); the residual of point i is ``(model_i - avar_i) / (2 r_i model_i)`` with the
relative adev error ``r_i = sqrt((err_i/adev_i)^2 + ERR_FLOOR^2)`` (the floor stands for the
model's own error and keeps the many precise short-tau points from outweighing the rest).  t_c is
fitted (a log grid from tau_lo/4 to tau_hi, then golden-section refinement) unless fixed; if the
fit puts B at 0, t_c is meaningless and reported as the default with no uncertainty.  Any
coefficient can be fixed (``fix={"q": 4.8e-7}``).  Q (white angle / velocity noise, the IEEE 952
"quantization noise" coefficient) and q (the readout's count) have the same ``tau^-2`` Allan
shape, so only one of them can be fitted: ``analyse_record`` fixes q to the record's known LSB
(PSINS) and fits Q on top of it; without a known LSB q is fixed at 0 and Q takes the whole
``tau^-2`` term (``--fit-q``: fit q, Q fixed at 0).  A fitted Q far above the LSB's own
``q / sqrt(12)`` is noted: it is not quantization but readout (dither) noise or bounded angular
motion, which the Allan curve alone cannot tell apart.

**Uncertainties**: from the covariance ``s^2 (J^T J)^-1`` of the weighted fit at the optimum
(J over the squared linear coefficients and ln t_c; ``s^2 = max(1, chi^2 / dof)``), mapped to the
coefficients (``sigma_N = sigma_{N^2} / (2 N)``).  For a term fitted as 0 the entry is the 1-sigma
upper limit ``sqrt(sigma_{c})``.  Neighbouring overlapping Allan points are correlated, which this
ignores: read the numbers as formal (optimistic) uncertainties.

**Agreement.**  The model (or a signal synthesized from it) *reproduces* the record at tau where
``|model / record - 1| <= tol``, ``tol = max(AGREE_TOL, AGREE_SIGMAS r)`` with the record's own
relative 1-sigma ``r = err / adev``: 25 %, widened to 2 sigma where that exceeds 12.5 % (taus
with fewer than ~33 clusters).  ``agreement_tolerance``; ``FitResult.agree``.

**Noise- or motion-dominated** (per tau; ``FitResult.reason``).  Motion (rocking, sway,
vibration, a manoeuvre) is independent of the sensor noise, so it only ever *adds* Allan
variance: the noise model must lie on or below the record.  A tau is motion-dominated if
1. ``'shape'`` (model-free, not fitted): no sum of the noise terms has that shape.  Every term
   has a log-log Allan-deviation slope in [-1, +1/2] (white angle -1, white rate -1/2, bias
   instability 0, Gauss-Markov between -1/2 and +1/2, rate random walk +1/2), and so does any
   sum of them; a baseline of a factor ``SLOPE_BASELINE`` in tau whose slope leaves the band by
   more than ``3 sigma_slope + SLOPE_MARGIN`` marks its taus.  (If Q and q are both fixed and
   explain less than ``QUANT_SHARE`` of the Allan variance the band is [-1/2, +1/2].)  The
   curve of any sum of noise terms also bends down (concave, in log-log) at most as fast as a
   lone Gauss-Markov term, ``d(slope)/d(ln tau) >= CURVATURE_MIN = -0.335``; a sharper bend
   (the peak of a rocking hump) beyond ``3 sigma + CURVATURE_MARGIN`` marks its three taus,
   and over baselines of a factor ``SLOPE_BASELINE`` on either side of a tau all the taus of
   that span;
2. ``'tilt'`` (physical, needs all six channels, see ``tilt_coherence``): at least
   ``TILT_SHARE`` (half) of the channel's Allan variance is a tilt that the gyros and, through
   gravity, the accelerometers see alike, by ``TILT_SIGMAS`` (2) sigma of a circular-shift null;
   such taus stay in the fit -- the model then describes the record *empirically*;
3. ``'excess'``: the record is above the fitted model beyond the tolerance ``tol``.
``'below'`` (first in precedence) marks a tau where the record is below the model beyond
``tol``: the model overestimates the noise there, which sensor noise cannot do (only possible
with ``noise_ceiling=False``); ``''`` a noise-dominated tau (no motion found, and the model
reproduces the record).

The result says, per tau, one of (``FitResult`` ranges, the CLI's lines):

- *noise-dominated* (``noise_ranges()``): no motion test fires and the model reproduces the
  record: the fitted terms are the sensor's noise there (or motion indistinguishable from it,
  see the end);
- *fitted empirically, motion-dominated* (``empirical_ranges()``): the model reproduces the
  record, but a motion test fires (mostly ``'tilt'``): the coefficients describe the record
  there, motion included, and bound the sensor noise from above;
- *motion-dominated, not reproduced* (``unreproduced_motion_ranges()``): ``'shape'`` or
  ``'excess'``, the record is above anything noise under the record can produce;
- *model above the record* (``'below'``, only without the noise ceiling).

``agreement_ranges()`` are the taus the model reproduces (the first two kinds).
The fit starts on the longest run of consecutive taus (within [tau_min, tau_max]) passing the
shape test and, while any of its taus is off the model by more than ``tol`` on either side,
drops the tau lying highest above the model (motion only adds) and refits.

**Noise ceiling** (default).  For the same reason the model must stay below the record at
*every* tau, fitted or not: ``model <= record (1 + max(ERR_FLOOR, CEIL_SIGMAS r))`` (at most
one standard deviation, 5 % at least, above it).  The
least-squares problem is solved under these linear constraints (an active set of ceiling rows
held at their bound).  This matters for the white angle noise: its ``tau^-1`` Allan deviation
is largest at the shortest taus, so a Q that would explain a steep fall at seconds to minutes
is capped by the record at one or two samples; a fall steeper than white rate noise that Q
cannot explain under the cap (the tail of a vibration hump, a sway) is left as ``'excess'``
motion.  ``noise_ceiling=False`` (CLI ``--empirical``) fits the chosen taus only and may put
the model far above the record elsewhere (flagged ``'below'``).

**Stated range** (``fit_range=(lo, hi)``, CLI ``--fit-range LO:HI``).  The user states the
taus the model must reproduce: every tau in [lo, hi] is fitted (no shape selection, no
longest run, no dropping) and the noise ceiling is off.  The fit is the weighted least squares
above; if that leaves a tau of the range outside the agreement tolerance ``tol`` (a record
whose few, imprecise long-tau points the many precise short-tau ones outweigh), the
coefficients are instead the *minimax* fit: the smallest ``lam`` such that some non-negative
squares keep the model within ``lam`` times the tolerance band at every tau of the range
(a linear programme in the squares for each t_c, ``_minimax_linear``; t_c searched as above).
``lam <= 1`` is possible exactly when some sum of the noise terms reproduces the whole range;
if not, no sum of them can (for the t_c searched), the result says by how much and why (e.g. a
fall faster than ``1/tau`` beyond the tolerances between two taus: no noise term falls faster)
and fits the longest run of consecutive taus that one can reproduce (``FitResult.reached``).
``FitResult.estimator`` ('wls' / 'minimax') and ``max_dev`` (largest ``|model/record - 1| / tol``
over the fitted taus) say which.  The per-tau classification is unchanged, so the result still
says where the record is motion-dominated; the coefficients are then an *empirical description*
of the record over the range (motion included), not a noise specification, and the notes say
so.  A minimax fit leaves the model near the tolerance at its binding taus: compare it with
enough synthesized realizations (their mean scatters by about ``r / sqrt(reps)``, 5 % at 90 s
for 16; the README figure averages 64).

**Tilt coherence.**  For a small tilt theta (rad, body axes) the specific force changes by
``df = fbar x theta`` (fbar the mean specific force, i.e. -gravity).  Gyro channel j: the
phase (angle) ``theta_j`` integrated from its rate and the accelerometer-derived angle
``theta_perp = -(fbar x df) / |fbar|^2``, both at sample centres; accelerometer channel i: its
specific force and the gyro-predicted ``(fbar x theta)_i``.  The share is the overlapping cross
Allan variance of channel and proxy divided by the channel's Allan variance: it estimates the
fraction of the channel's Allan variance that is the common motion (independent sensor noises
average out; the gain is fixed by physics).  Values above 1 mean the proxy also carries linear
acceleration coherent with the tilt (sway about a point away from the IMU): still motion.  Its
1-sigma is the spread over ``TILT_SHIFTS`` circular shifts of the proxy (a null without common
motion; formal for non-stationary records).  Applied to channels within 30 deg of horizontal
(``|fbar_axis| <= TILT_AXIS_MAX |fbar|``) when ``|fbar|`` is within 10 % of 9.8 m/s^2 (the
record is at rest on average); the vertical channels (and any record at other attitudes or in
manoeuvres) get no tilt test, and ``FitResult.notes`` says so.

What this can and cannot tell: motion whose Allan curve looks like noise and which is not a
tilt seen by both sensor types (e.g. a yaw sway, or vertical vibration) passes all the tests; the
result then describes sensor noise plus that motion, an upper bound of the sensor noise.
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
AGREE_TOL, AGREE_SIGMAS, CEIL_SIGMAS = 0.25, 2.0, 1.0
TILT_SHARE, TILT_SIGMAS, TILT_SHIFTS, TILT_AXIS_MAX = 0.5, 2.0, 16, 0.5
G_NOMINAL, G_RTOL = 9.8, 0.1
QN_NOTE_FACTOR = 3.0
MIN_FIT_POINTS = 4
TERMS = ("N", "B", "K", "Q", "q")
PARAMS = ("N", "B", "t_c", "K", "Q", "q")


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
    the fitted model at ``curve.taus``; per tau: ``motion`` (motion-dominated), ``reason``
    ('' noise-dominated, 'shape' / 'tilt' / 'excess' motion-dominated, 'below' the model above
    the record; see the module docstring), ``fitted`` (used in the fit), ``tol`` (agreement
    tolerance, relative), ``agree`` (the model reproduces the record within ``tol``),
    ``tilt_share`` / ``tilt_sigma`` (tilt-coherence share and its 1-sigma; NaN where not
    tested); ``chi2_red``: reduced chi^2 of the fit; ``notes``: remarks for the user;
    ``consistent``: False if no noise model fits ``MIN_FIT_POINTS`` taus within the tolerances.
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
    tol: np.ndarray | None = None
    agree: np.ndarray | None = None
    tilt_share: np.ndarray | None = None
    tilt_sigma: np.ndarray | None = None
    estimator: str = "wls"
    fit_range: tuple | None = None
    reached: tuple | None = None
    max_dev: float = math.nan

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
        """All motion-dominated taus (reproduced by the model or not)."""
        return self.ranges(self.motion)

    @property
    def noise(self) -> np.ndarray:
        """Per tau: noise-dominated (no motion found and the model reproduces the record)."""
        return self.reason == ""

    def noise_ranges(self):
        return self.ranges(self.noise)

    @property
    def empirical(self) -> np.ndarray:
        """Per tau: fitted empirically, motion-dominated (motion, yet reproduced by the model)."""
        return self.motion & self.agree

    def empirical_ranges(self):
        return self.ranges(self.empirical)

    @property
    def unreproduced(self) -> np.ndarray:
        """Per tau: motion-dominated, the record above the model beyond ``tol``."""
        return self.motion & ~self.agree & (self.reason != "below")

    def unreproduced_motion_ranges(self):
        """Motion-dominated taus that the model does not reproduce (record above it)."""
        return self.ranges(self.unreproduced)

    def agreement_ranges(self):
        """Taus where the model reproduces the record within ``tol``."""
        return self.ranges(self.agree)

    def fitted_range(self) -> tuple[float, float]:
        t = self.curve.taus[self.fitted]
        return float(t[0]), float(t[-1])


def agreement_tolerance(adev, err, reps: int | None = None) -> np.ndarray:
    """Relative tolerance per tau for comparing a curve with the record (module docstring):
    ``max(AGREE_TOL, AGREE_SIGMAS r)``, ``r = err / adev``; for the mean of ``reps`` synthesized
    realizations as long as the record, r grows by ``sqrt(1 + 1 / reps)`` (their own scatter)."""
    r = np.asarray(err, dtype=float) / np.asarray(adev, dtype=float)
    if reps is not None:
        r = r * math.sqrt(1.0 + 1.0 / reps)
    return np.maximum(AGREE_TOL, AGREE_SIGMAS * r)


def _basis(taus: np.ndarray, t_c: float) -> np.ndarray:
    """Allan variance per unit of (N^2, B^2, K^2, q^2) at taus, columns in TERMS order."""
    unit = AllanCoefficients(N=1.0, B=1.0, t_c=t_c, K=1.0, Q=1.0, q=1.0)
    terms = allan_variance_terms(unit, taus)
    return np.column_stack([terms[k] for k in TERMS])


def _nnls_small(A: np.ndarray, y: np.ndarray) -> np.ndarray:
    """min |A c - y| subject to c >= 0 (Lawson-Hanson, columns scaled to unit norm)."""
    from scipy.optimize import nnls

    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    c, _ = nnls(A / scale, y, maxiter=50 * A.shape[1])
    return c / scale


_CEIL_WEIGHT = 1e-3   # relative sigma of a ceiling row held active (an equality, in effect)


def _solve_linear(taus, avar, rel, t_c, fixed, ceiling=None):
    """Fit the free squares of ``TERMS`` at a given t_c -> (c, chi2, model avar): weighted least
    squares with sigma_i = 2 rel_i model_i (3 passes, the first weighted on the record).

    ``ceiling = (ceil_taus, ceil_avar)``: the model must stay at or below ``ceil_avar`` at
    ``ceil_taus`` (motion only adds: the noise is below the record everywhere); enforced by an
    active set of ceiling rows held at their bound."""
    A = _basis(taus, t_c)
    free = [j for j, k in enumerate(TERMS) if k not in fixed]
    cvec = np.array([fixed[k] ** 2 if k in fixed else 0.0 for k in TERMS])
    known = A @ cvec
    if ceiling is not None:
        Ac = _basis(ceiling[0], t_c)
        cmax = ceiling[1]
        known_c = Ac @ cvec
    c = cvec.copy()
    ref = avar
    model = A @ c
    for _ in range(3):
        sig = 2.0 * rel * ref
        if free:
            rows, rhs = A[:, free] / sig[:, None], (avar - known) / sig
            active = np.zeros(0, dtype=int)
            for _ in range(12):
                if len(active):
                    w = _CEIL_WEIGHT * cmax[active]
                    M = np.vstack([rows, Ac[active][:, free] / w[:, None]])
                    b = np.concatenate([rhs, (cmax[active] - known_c[active]) / w])
                else:
                    M, b = rows, rhs
                sol = _nnls_small(M, b)
                if ceiling is None:
                    break
                over = Ac[:, free] @ sol + known_c - cmax * (1.0 + 10 * _CEIL_WEIGHT)
                new = np.setdiff1d(np.flatnonzero(over > 0), active)
                if not len(new):
                    break
                active = np.union1d(active, new[np.argsort(-over[new])][:1])
            c[free] = sol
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


def _fit_set(taus, avar, rel, fixed, ceiling=None):
    """Best (c, t_c, chi2, model) over t_c for the points given (t_c fixed if given or if B
    is fixed at 0); ``ceiling`` as for ``_solve_linear``."""
    if "t_c" in fixed or fixed.get("B", None) == 0.0:
        t_c = fixed.get("t_c", AllanCoefficients().t_c)
        c, chi2, model = _solve_linear(taus, avar, rel, t_c, fixed, ceiling)
        return c, t_c, chi2, model
    first = taus[0] if ceiling is None else min(taus[0], ceiling[0][0])
    lo, hi = math.log(first / 4.0), math.log(taus[-1])
    grid = np.linspace(lo, hi, 41)

    def loss(lt):
        return _solve_linear(taus, avar, rel, math.exp(lt), fixed, ceiling)[1]

    chis = [loss(g) for g in grid]
    k = int(np.argmin(chis))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    g = _golden_min(loss, a, b)
    if loss(g) > chis[k]:
        g = grid[k]
    t_c = math.exp(g)
    c, chi2, model = _solve_linear(taus, avar, rel, t_c, fixed, ceiling)
    return c, t_c, chi2, model


def _band(tol: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Relative Allan-variance band (up, dn) of an Allan-deviation tolerance ``tol``:
    ``adev (1 - tol) <= model <= adev (1 + tol)`` is ``avar (1 - dn) <= model <= avar (1 + up)``."""
    return (1.0 + tol) ** 2 - 1.0, 1.0 - np.maximum(1.0 - tol, 0.0) ** 2


def _minimax_linear(taus, avar, tol, t_c, fixed):
    """Smallest ``lam`` for which some non-negative free squares give
    ``avar (1 - lam dn) <= model <= avar (1 + lam up)`` at every tau (``_band``; ``lam <= 1``:
    the model reproduces every tau within ``tol``) -> (lam, c).  A linear programme (HiGHS)."""
    from scipy.optimize import linprog

    A = _basis(taus, t_c) / avar[:, None]
    free = [j for j, k in enumerate(TERMS) if k not in fixed]
    cvec = np.array([fixed[k] ** 2 if k in fixed else 0.0 for k in TERMS])
    known = A @ cvec
    up, dn = _band(tol)
    if not free:
        lam = float(np.max(np.maximum((known - 1.0) / up, (1.0 - known) / dn)))
        return max(lam, 0.0), cvec
    Af = A[:, free]
    scale = np.abs(Af).max(axis=0)
    scale[scale == 0] = 1.0
    Af = Af / scale
    rows = np.vstack([np.column_stack([Af, -up]), np.column_stack([-Af, -dn])])
    rhs = np.concatenate([1.0 - known, known - 1.0])
    cost = np.zeros(len(free) + 1)
    cost[-1] = 1.0
    res = linprog(cost, A_ub=rows, b_ub=rhs, bounds=[(0, None)] * (len(free) + 1),
                  method="highs")
    if res.status != 0:  # pragma: no cover - the LP is always feasible (lam large enough)
        raise InputError(f"minimax fit failed: {res.message}")
    c = cvec.copy()
    c[free] = np.maximum(res.x[:-1], 0.0) / scale
    share = (_basis(taus, t_c) * c / avar[:, None]).max(axis=0)
    c[[j for j in free if share[j] < 1e-6]] = 0.0    # LP round-off, no term
    return float(res.x[-1]), c


def _fit_minimax(taus, avar, tol, fixed, grid_points: int = 41, refine: bool = True):
    """Minimax fit over t_c (``_minimax_linear``; the t_c search of ``_fit_set``) ->
    (lam, c, t_c)."""
    if "t_c" in fixed or fixed.get("B", None) == 0.0:
        t_c = fixed.get("t_c", AllanCoefficients().t_c)
        lam, c = _minimax_linear(taus, avar, tol, t_c, fixed)
        return lam, c, t_c
    grid = np.linspace(math.log(taus[0] / 4.0), math.log(taus[-1]), grid_points)

    def loss(lt):
        return _minimax_linear(taus, avar, tol, math.exp(lt), fixed)[0]

    lams = [loss(g) for g in grid]
    k = int(np.argmin(lams))
    g = grid[k]
    if refine:
        a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
        h = _golden_min(loss, a, b, iters=20)
        if loss(h) < lams[k]:
            g = h
    t_c = math.exp(g)
    lam, c = _minimax_linear(taus, avar, tol, t_c, fixed)
    return lam, c, t_c


def _slope_violation(taus, adev, tol):
    """The pair of taus (i < j) whose record changes faster than any sum of noise terms can,
    beyond the tolerances (log-log slope outside [SLOPE_MIN, SLOPE_MAX] even with the model at
    ``1 +- tol`` of the record at both) -> (i, j, excess factor) of the worst, or None."""
    lo, hi = adev * np.maximum(1.0 - tol, 1e-12), adev * (1.0 + tol)
    worst = None
    for i in range(len(taus) - 1):
        r = taus[i + 1:] / taus[i]
        fall = (hi[i + 1:] / lo[i]) / r ** SLOPE_MIN     # >= 1 needed: falls at most as 1/tau
        rise = r ** SLOPE_MAX / (lo[i + 1:] / hi[i])     # >= 1 needed: rises at most as tau^1/2
        for j, v in enumerate(np.minimum(fall, rise)):
            if v < 1.0 and (worst is None or v < worst[2]):
                worst = (i, i + 1 + j, float(v))
    return worst


def _wls_or_minimax(taus, avar, rel, tol, fixed):
    """Fit over all the taus given: weighted least squares (``_fit_set``, no ceiling); if that
    leaves a tau outside ``tol``, the minimax fit (``_fit_minimax``) instead ->
    (c, t_c, estimator, lam) with ``lam`` the minimax level (NaN for a WLS fit)."""
    c, t_c, _, model = _fit_set(taus, avar, rel, fixed, None)
    ratio = np.sqrt(np.maximum(model, 1e-300) / avar)
    if np.all(np.abs(ratio - 1.0) <= tol):
        return c, t_c, "wls", math.nan
    lam, c2, t_c2 = _fit_minimax(taus, avar, tol, fixed)
    return c2, t_c2, "minimax", lam


def _longest_feasible(taus, adev, tol, fixed):
    """The longest run of consecutive taus (most taus; then the smallest minimax level) that
    some sum of the noise terms reproduces within ``tol`` -> (start, stop) slice bounds, or
    None if not even ``MIN_FIT_POINTS`` taus can be."""
    n = len(taus)
    avar = adev ** 2
    for length in range(n - 1, MIN_FIT_POINTS - 1, -1):
        best = None
        for a in range(0, n - length + 1):
            b = a + length
            if _slope_violation(taus[a:b], adev[a:b], tol[a:b]) is not None:
                continue
            lam = _fit_minimax(taus[a:b], avar[a:b], tol[a:b], fixed, grid_points=21,
                               refine=False)[0]
            if lam > 1.0:
                lam = _fit_minimax(taus[a:b], avar[a:b], tol[a:b], fixed)[0]
            if lam <= 1.0 and (best is None or lam < best[2]):
                best = (a, b, lam)
        if best is not None:
            return best[0], best[1]
    return None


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


def shape_flags(taus, adev, err, q: float | None = None, Q: float | None = None) -> np.ndarray:
    """Per tau: motion-dominated by the shape test of the module docstring (slope outside
    [-1, 1/2] -- [-1/2, 1/2] where a known white angle noise (count ``q`` and coefficient ``Q``,
    both given) explains less than ``QUANT_SHARE`` of the Allan variance -- or a downward bend
    sharper than any Gauss-Markov hump, beyond the statistical tolerance)."""
    taus, adev, err = (np.asarray(a, dtype=float) for a in (taus, adev, err))
    flags = np.zeros(len(taus), dtype=bool)
    if len(taus) < 2:
        return flags
    rel = err / adev
    lt, la = np.log(taus), np.log(adev)
    known = q is not None and Q is not None
    share = (q ** 2 / 4.0 + 3.0 * Q ** 2) / taus ** 2 / adev ** 2 if known \
        else np.zeros(len(taus))
    for i in range(len(taus) - 1):
        j = int(np.searchsorted(lt, lt[i] + math.log(SLOPE_BASELINE) - 1e-9))
        if j >= len(taus):
            break
        dl = lt[j] - lt[i]
        slope = (la[j] - la[i]) / dl
        tol = 3.0 * math.hypot(rel[i], rel[j]) / dl + SLOPE_MARGIN
        lowest = SLOPE_WHITE if known and max(share[i], share[j]) < QUANT_SHARE else SLOPE_MIN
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
    base = math.log(SLOPE_BASELINE)
    for i in range(len(taus)):  # the same over baselines of a factor 2 on either side
        a = int(np.searchsorted(lt, lt[i] - base - 1e-9))
        b = int(np.searchsorted(lt, lt[i] + base - 1e-9))
        if b >= len(taus) or lt[i] - lt[a] < 0.8 * base or a == i:
            continue
        d1, d2 = lt[i] - lt[a], lt[b] - lt[i]
        half = 0.5 * (d1 + d2)
        curv = ((la[b] - la[i]) / d2 - (la[i] - la[a]) / d1) / half
        sd = math.sqrt((rel[a] / d1) ** 2 + (rel[i] * (1 / d1 + 1 / d2)) ** 2
                       + (rel[b] / d2) ** 2) / half
        if curv < CURVATURE_MIN - (3.0 * sd + CURVATURE_MARGIN):
            flags[a:b + 1] = True
    return flags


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


def _span_text(t) -> str:
    t = np.asarray(t, dtype=float)
    return ", ".join(f"{v:.3g}" for v in t) if len(t) <= 4 else \
        f"{len(t)} taus in {t[0]:.3g}-{t[-1]:.3g}"


def _per_tau(values, n: int, name: str, what: str):
    if values is None:
        return np.full(n, np.nan)
    a = np.asarray(values, dtype=float)
    if a.shape != (n,):
        raise InputError(f"{what}: {name} has shape {a.shape}, expected ({n},)")
    return a


def fit_allan(taus, adev, err, n_clusters=None, fix: dict | None = None,
              tau_min: float | None = None, tau_max: float | None = None,
              channel: str = "", tilt_share=None, tilt_sigma=None,
              noise_ceiling: bool = True, fit_range: tuple | None = None) -> FitResult:
    """Fit the noise model to an Allan-deviation curve and classify each tau.

    ``taus`` (s), ``adev`` and its 1-sigma ``err`` (rad/s or m/s^2); ``n_clusters`` only kept in
    the result; ``fix``: ``{coefficient: value}`` held fixed (SI; if neither q nor Q is given q
    is fixed at 0); ``tau_min``/``tau_max`` (s) bound the taus used in the fit (the
    classification covers all); ``tilt_share``/``tilt_sigma``: per tau, from
    ``tilt_coherence`` (NaN: not tested); ``noise_ceiling``: the model must not exceed the
    record by more than ``max(ERR_FLOOR, CEIL_SIGMAS r)`` at any tau, fitted or not (False:
    an empirical fit of the fitted taus only); ``fit_range = (lo, hi)`` (s): the stated-range
    mode -- every tau in [lo, hi] fitted, no ceiling, weighted least squares or, if that leaves
    a tau outside the tolerance, the minimax fit; ``tau_min``/``tau_max``/``noise_ceiling``
    are then ignored.  See the module docstring.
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
    notes = []
    if "q" not in fixed and "Q" not in fixed:
        fixed["q"] = 0.0
    share = _per_tau(tilt_share, len(taus), "tilt_share", what)
    share_sd = _per_tau(tilt_sigma, len(taus), "tilt_sigma", what)
    nc = np.zeros(len(taus), int) if n_clusters is None else np.asarray(n_clusters, int)
    curve = AllanCurve(taus, adev, nc, err)
    rel = np.sqrt((err / adev) ** 2 + ERR_FLOOR ** 2)
    tol = agreement_tolerance(adev, err)
    avar = adev ** 2
    in_range = np.ones(len(taus), dtype=bool)
    if tau_min is not None:
        in_range &= taus >= tau_min * (1 - 1e-9)
    if tau_max is not None:
        in_range &= taus <= tau_max * (1 + 1e-9)
    shape = shape_flags(taus, adev, err, fixed.get("q"), fixed.get("Q"))
    if fit_range is not None:
        return _fit_stated_range(taus, adev, err, curve, rel, tol, shape, share, share_sd,
                                 fixed, fix, notes, channel, what, fit_range)
    candidates = in_range & ~shape
    if candidates.sum() < MIN_FIT_POINTS:
        raise InputError(f"{what}: fewer than {MIN_FIT_POINTS} taus in [{tau_min}, {tau_max}] "
                         f"s pass the shape test: the record is motion-dominated there and "
                         f"no noise fit is possible")
    use = _longest_run(candidates)
    ceiling = (taus, (adev * (1.0 + np.maximum(ERR_FLOOR, CEIL_SIGMAS * err / adev))) ** 2) \
        if noise_ceiling else None
    consistent = True
    while True:  # drop the tau highest above the model until the fit is consistent
        idx = np.flatnonzero(use)
        c, t_c, chi2, model = _fit_set(taus[idx], avar[idx], rel[idx], fixed, ceiling)
        ratio = np.sqrt(np.maximum(model, 1e-300)) / adev[idx]        # model / record
        if np.all(np.abs(ratio - 1.0) <= tol[idx]):
            break
        if len(idx) <= MIN_FIT_POINTS:
            consistent = False
            break
        worst = int(np.argmin(ratio))  # motion only adds: drop the tau highest above the model
        use[idx[worst]] = False
    if not consistent:
        notes.append(f"no noise model is consistent with {MIN_FIT_POINTS} or more taus of "
                     f"the longest run passing the shape test: the record is motion-dominated;"
                     f" the coefficients fit the last {int(use.sum())} taus and bound the noise"
                     f" from above")
    return _finish(taus, adev, curve, rel, tol, shape, share, share_sd, fixed, fix, notes,
                   channel, use, c, t_c, chi2, model, ceiling, consistent)


def _finish(taus, adev, curve, rel, tol, shape, share, share_sd, fixed, fix, notes, channel,
            use, c, t_c, chi2, model, ceiling, consistent, **extra) -> FitResult:
    """Coefficients, uncertainties, notes and the per-tau classification of a fit."""
    avar = adev ** 2
    full = _basis(taus, t_c) @ c
    idx = np.flatnonzero(use)
    errs = _uncertainties(taus[idx], avar[idx], rel[idx], c, t_c, model, fixed, chi2)
    vals = dict(zip(TERMS, np.sqrt(c)))
    if vals["B"] == 0.0:
        t_c = fixed.get("t_c", AllanCoefficients().t_c)
        errs["t_c"] = math.nan
        notes.append("no bias-instability term found: t_c is the default, not fitted")
    for k in fixed:
        errs[k] = math.nan
    coefs = AllanCoefficients(N=vals["N"], B=vals["B"], t_c=t_c, K=vals["K"], Q=vals["Q"],
                              q=vals["q"])
    if "Q" not in (fix or {}) and "q" not in (fix or {}):
        notes.append("the tau^-2 term is fitted as the white angle noise Q; the count q is "
                     "fixed at 0 (the two have the same Allan curve)")
    if fixed.get("q", 0.0) > 0.0 and coefs.Q > QN_NOTE_FACTOR * fixed["q"] / math.sqrt(12.0):
        notes.append(f"Q = {coefs.Q:.3g} is {coefs.Q / (fixed['q'] / math.sqrt(12.0)):.0f} "
                     f"times the LSB's quantization noise q/sqrt(12) = "
                     f"{fixed['q'] / math.sqrt(12.0):.3g}: not quantization, but readout "
                     f"(dither) noise or bounded motion -- the Allan curve cannot tell which")
    model_adev = np.sqrt(full)
    if ceiling is not None:
        touch = ~use & (full >= ceiling[1] * (1.0 - 0.02))
        if np.any(touch):
            terms = _basis(taus[touch], t_c) * c
            lead = sorted({TERMS[j] for j in np.argmax(terms, axis=1)})
            notes.append(f"the noise ceiling holds the model down at tau = "
                         f"{_span_text(taus[touch])} s, outside the fitted taus (there "
                         f"{', '.join(lead)} dominate{'s' if len(lead) == 1 else ''}); the "
                         f"uncertainties are formal and ignore this bound")
    ratio = model_adev / adev
    agree = np.abs(ratio - 1.0) <= tol
    excess = ratio < 1.0 - tol
    below = ratio > 1.0 + tol
    tilt = np.isfinite(share) & (share - TILT_SIGMAS * np.nan_to_num(share_sd) >= TILT_SHARE)
    reason = np.where(below, "below", np.where(shape, "shape", np.where(tilt, "tilt", np.where(
        excess, "excess", ""))))
    dof = max(len(idx) - len([k for k in TERMS if k not in fixed]), 1)
    return FitResult(coefs, errs, fixed, curve, model_adev, shape | tilt | excess, reason, use,
                     chi2 / dof, channel, tuple(notes), consistent, tol, agree, share,
                     share_sd, **extra)


def _fit_stated_range(taus, adev, err, curve, rel, tol, shape, share, share_sd, fixed, fix,
                      notes, channel, what, fit_range) -> FitResult:
    """``fit_allan`` in the stated-range mode (module docstring, "Stated range")."""
    lo, hi = (float(v) for v in fit_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise InputError(f"{what}: fit range {lo!r}:{hi!r} s must have 0 < lo < hi")
    avar = adev ** 2
    in_range = (taus >= lo * (1 - 1e-9)) & (taus <= hi * (1 + 1e-9))
    idx = np.flatnonzero(in_range)
    if len(idx) < MIN_FIT_POINTS:
        raise InputError(f"{what}: fewer than {MIN_FIT_POINTS} taus in the fit range "
                         f"{lo:g}-{hi:g} s")
    span = f"{taus[idx[0]]:.3g}-{taus[idx[-1]]:.3g} s"
    c, t_c, estimator, lam = _wls_or_minimax(taus[idx], avar[idx], rel[idx], tol[idx], fixed)
    consistent, reached = True, (float(taus[idx[0]]), float(taus[idx[-1]]))
    notes.append(f"stated-range fit over {span} (every tau in it, no noise ceiling): the "
                 f"coefficients are an empirical description of the record over that range, "
                 f"motion included where the ranges say motion-dominated, not a sensor-noise "
                 f"specification")
    if estimator == "minimax" and lam > 1.0:
        dev = np.abs(np.sqrt(_basis(taus[idx], t_c) @ c / avar[idx]) - 1.0) / tol[idx]
        bind = taus[idx][dev >= 0.98 * dev.max()]
        why = (f"no sum of the noise terms reproduces {span} within the tolerance: the best "
               f"one (minimax) is off by {dev.max():.2f} times it, at tau = {_span_text(bind)}"
               f" s")
        pair = _slope_violation(taus[idx], adev[idx], tol[idx])
        if pair is not None:
            i, j = idx[pair[0]], idx[pair[1]]
            r = taus[j] / taus[i]
            slope = math.log(adev[j] / adev[i]) / math.log(r)
            if slope < SLOPE_MIN:
                why += (f"; the record falls by a factor {adev[i] / adev[j]:.2f} from "
                        f"{taus[i]:.3g} s to {taus[j]:.3g} s (log-log slope {slope:.2f}), any "
                        f"sum of noise terms at most as 1/tau (a factor {r:.2f}), i.e. by "
                        f"{r * (1 + tol[j]) / (1 - tol[i]):.2f} at most with the model "
                        f"{100 * tol[i]:.0f} % below the record at {taus[i]:.3g} s and "
                        f"{100 * tol[j]:.0f} % above it at {taus[j]:.3g} s")
            else:
                why += (f"; the record rises by a factor {adev[j] / adev[i]:.2f} from "
                        f"{taus[i]:.3g} s to {taus[j]:.3g} s (log-log slope {slope:.2f}), any "
                        f"sum of noise terms at most as tau^1/2 (a factor {r ** 0.5:.2f}), i.e."
                        f" by {r ** 0.5 * (1 + tol[i]) / (1 - tol[j]):.2f} at most within the "
                        f"tolerances")
        sub = _longest_feasible(taus[idx], adev[idx], tol[idx], fixed)
        if sub is None:
            consistent = False
            notes.append(why + f"; not even {MIN_FIT_POINTS} consecutive taus can be: the "
                         f"coefficients are the minimax fit of the whole range")
        else:
            idx = idx[sub[0]:sub[1]]
            reached = (float(taus[idx[0]]), float(taus[idx[-1]]))
            c, t_c, estimator, lam = _wls_or_minimax(taus[idx], avar[idx], rel[idx],
                                                     tol[idx], fixed)
            notes.append(why + f"; fitted instead over the longest run that one can reproduce,"
                         f" {reached[0]:.3g}-{reached[1]:.3g} s")
    model = _basis(taus[idx], t_c) @ c
    dev = np.abs(np.sqrt(model / avar[idx]) - 1.0) / tol[idx]
    if estimator == "minimax":
        bind = taus[idx][dev >= 0.98 * dev.max()]
        notes.append(f"weighted least squares left taus outside the tolerance, so the "
                     f"coefficients are the minimax fit: the largest deviation from the record "
                     f"is {dev.max():.2f} of the tolerance (at tau = {_span_text(bind)} s); "
                     f"the uncertainties are the least-squares ones at that solution (formal)")
    chi2 = float(np.sum(((avar[idx] - model) / (2.0 * rel[idx] * model)) ** 2))
    use = np.zeros(len(taus), dtype=bool)
    use[idx] = True
    return _finish(taus, adev, curve, rel, tol, shape, share, share_sd, fixed, fix, notes,
                   channel, use, c, t_c, chi2, model, None, consistent, estimator=estimator,
                   fit_range=(lo, hi), reached=reached, max_dev=float(dev.max()))


# ------------------------------------------------------------------------- tilt coherence
def _second_differences(phase: np.ndarray, m: int, dt: float) -> np.ndarray:
    """Overlapping Allan differences of a rate from its phase (angle) samples."""
    return (phase[2 * m:] - 2.0 * phase[m:-m] + phase[:-2 * m]) / (m * dt)


def tilt_coherence(record: ImuRecord, taus, seed: int = 0) -> tuple[dict, str]:
    """Tilt-coherence share per tau (module docstring) -> ``({channel: (share, sigma)}, why)``
    for the channels within 30 deg of horizontal; ``why`` explains the channels left out."""
    need = [f"{k}_{a}" for k in ("gyro", "accel") for a in "xyz"]
    missing = [c for c in need if c not in record.channels]
    if missing:
        return {}, f"no tilt test: channel(s) {', '.join(missing)} missing"
    dt = record.dt_s
    w = np.column_stack([record.channels[f"gyro_{a}"] for a in "xyz"])
    f = np.column_stack([record.channels[f"accel_{a}"] for a in "xyz"])
    fbar = f.mean(axis=0)
    g = float(np.linalg.norm(fbar))
    if abs(g - G_NOMINAL) > G_RTOL * G_NOMINAL:
        return {}, (f"no tilt test: the mean specific force {g:.3g} m/s^2 is not gravity (the "
                    f"record is not at rest on average)")
    theta = np.vstack([np.zeros(3), np.cumsum(w - w.mean(axis=0), axis=0) * dt])
    theta = 0.5 * (theta[1:] + theta[:-1])                       # at the sample centres
    df = f - fbar
    theta_acc = -np.cross(fbar, df) / g ** 2                     # accelerometer-derived tilt
    f_pred = np.cross(fbar, theta)                                 # gyro-predicted df
    csum_f = np.vstack([np.zeros(3), np.cumsum(df, axis=0)])
    csum_p = np.vstack([np.zeros(3), np.cumsum(f_pred, axis=0)])
    n = len(f)
    shifts = np.random.default_rng(seed).integers(n // 8, n - n // 8, TILT_SHIFTS)
    m_all = np.unique(np.round(np.asarray(taus, dtype=float) / dt).astype(int))
    horizontal = np.abs(fbar) <= TILT_AXIS_MAX * g
    out = {}
    for kind in ("gyro", "accel"):
        for axis in np.flatnonzero(horizontal):
            share, sigma = np.full(len(m_all), np.nan), np.full(len(m_all), np.nan)
            for k, m in enumerate(m_all):
                if 2 * m >= n:
                    continue
                if kind == "gyro":
                    a = _second_differences(theta[:, axis], m, dt)
                    b = _second_differences(theta_acc[:, axis], m, dt)
                else:
                    ma = (csum_f[m:, axis] - csum_f[:-m, axis]) / m
                    mb = (csum_p[m:, axis] - csum_p[:-m, axis]) / m
                    a, b = ma[m:] - ma[:-m], mb[m:] - mb[:-m]
                aa = float(np.mean(a * a))
                if aa <= 0.0:
                    continue
                share[k] = float(np.mean(a * b)) / aa
                sigma[k] = float(np.std([np.mean(a * np.roll(b, s)) for s in shifts])) / aa
            out[f"{kind}_{'xyz'[axis]}"] = (share, sigma)
    vertical = [f"{k}_{'xyz'[a]}" for k in ("gyro", "accel") for a in np.flatnonzero(~horizontal)]
    why = (f"no tilt test for {', '.join(vertical)} (more than 30 deg from horizontal)"
           if vertical else "")
    return out, why


# ------------------------------------------------------------------- synthesized comparison
SYNTH_REPS = 16


def synthesized_curves(fits: dict, rate_hz: float, n_samples: int, reps: int = SYNTH_REPS,
                       seed: int = 0) -> dict[str, AllanCurve]:
    """Allan deviation of noise synthesized from each fit (``sins_core.noise.synthesize``,
    ``reps`` independent realizations as long as the record, Allan variances averaged) at
    the fit's taus -> ``{channel: AllanCurve}``; ``err`` is the 1-sigma of the mean."""
    from sins_core.noise import synthesize

    chans = list(fits)
    reps = int(reps)
    if reps < 1:
        raise InputError(f"reps = {reps!r} must be at least 1")
    x = synthesize([fits[c].coefs for c in chans] * reps, np.random.default_rng(seed),
                   1.0 / rate_hz, int(n_samples)) * rate_hz
    out = {}
    for i, ch in enumerate(chans):
        taus = fits[ch].curve.taus
        curves = [allan_deviation(x[:, i + r * len(chans)], rate_hz, taus) for r in range(reps)]
        adev = np.sqrt(np.mean([c.adev ** 2 for c in curves], axis=0))
        nc = curves[0].n_clusters
        out[ch] = AllanCurve(taus, adev, nc, adev / np.sqrt(2.0 * (nc - 1) * reps))
    return out


# --------------------------------------------------------------------------- whole records
def analyse_record(record: ImuRecord, tau_min: float | None = None,
                   tau_max: float | None = None, taus=None, fix: dict | None = None,
                   fix_known_quantization: bool = True, tilt_test: bool = True,
                   noise_ceiling: bool = True, fit_range: tuple | None = None
                   ) -> dict[str, FitResult]:
    """Allan deviation, tilt coherence and fit of every channel of ``record`` ->
    ``{channel: FitResult}``.

    The Allan curve spans one sample to ``duration / MIN_CLUSTERS`` (or ``taus``); ``tau_min``
    and ``tau_max`` bound the fit (a ``tau_max`` beyond the record's reach is an error).  q is
    fixed to the record's known count (``record.quantization``) and Q fitted, unless
    ``fix_known_quantization`` is False (then q is fitted and Q fixed at 0) or ``fix`` says
    otherwise.  ``tilt_test``: run ``tilt_coherence`` (needs all six channels).
    ``noise_ceiling``: keep the model below the record at every tau (``fit_allan``);
    ``fit_range = (lo, hi)`` (s): the stated-range mode of ``fit_allan`` (then ``tau_min``,
    ``tau_max`` and ``noise_ceiling`` are not used).
    """
    n = len(record.t_s)
    rate = record.rate_hz
    if tau_min is not None and tau_max is not None and not tau_min < tau_max:
        raise InputError(f"tau_min = {tau_min!r} s must be below tau_max = {tau_max!r} s")
    if fit_range is not None:
        tau_min, tau_max = None, None
        hi = float(fit_range[1])
        if n // max(1, int(round(hi * rate))) < MIN_CLUSTERS:
            raise InputError(f"{record.source}: {n} samples ({n / rate:g} s) are too few for "
                             f"the fit range up to {hi:g} s: {MIN_CLUSTERS} clusters "
                             f"({MIN_CLUSTERS * hi:g} s) are needed")
    if tau_max is not None and n // max(1, int(round(tau_max * rate))) < MIN_CLUSTERS:
        raise InputError(f"{record.source}: {n} samples ({n / rate:g} s) are too few for "
                         f"tau_max = {tau_max:g} s: {MIN_CLUSTERS} clusters "
                         f"({MIN_CLUSTERS * tau_max:g} s) are needed")
    if taus is None:
        taus = default_taus(n, rate)
    tilt, why = tilt_coherence(record, taus) if tilt_test else ({}, "")
    out = {}
    for ch, x in record.channels.items():
        fx = dict(fix or {})
        if "q" not in fx and "Q" not in fx:
            if not fix_known_quantization:
                fx["Q"] = 0.0
            elif ch in record.quantization:
                fx["q"] = record.quantization[ch]
        curve = allan_deviation(x, rate, taus, source=f"{record.source} [{ch}]")
        share, sigma = tilt.get(ch, (None, None))
        f = fit_allan(curve.taus, curve.adev, curve.err, curve.n_clusters, fix=fx,
                      tau_min=tau_min, tau_max=tau_max, channel=ch, tilt_share=share,
                      tilt_sigma=sigma, noise_ceiling=noise_ceiling, fit_range=fit_range)
        if share is None and tilt_test:
            f = _with_note(f, why or "no tilt test for this channel")
        out[ch] = f
    return out


def _with_note(f: FitResult, note: str) -> FitResult:
    from dataclasses import replace

    return replace(f, notes=f.notes + (note,))
