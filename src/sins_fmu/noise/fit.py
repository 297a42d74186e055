"""The fit of the noise model to one channel's Allan curve: ``fit_allan``.

``fit_allan(taus, adev, err, ...)`` -> ``FitResult`` (``sins_fmu.noise.result``): the
coefficients N, B with t_c, K, Q (q fixed) of ``sins_core.noise`` by the weighted least squares
of ``sins_fmu.noise.wls``, and per tau whether the record is noise- or motion-dominated.

**Fixed coefficients.**  Any coefficient can be fixed (``fix={"q": 4.8e-7}``).  Q (white angle /
velocity noise, the IEEE 952 "quantization noise" coefficient) and q (the readout's count) have
the same ``tau^-2`` Allan shape, so only one of them can be fitted: ``analyse_record``
(``sins_fmu.noise.analysis``) fixes q to the record's known LSB (PSINS) and fits Q on top of it;
without a known LSB q is fixed at 0 and Q takes the whole ``tau^-2`` term (``--fit-q``: fit q,
Q fixed at 0).  A fitted Q far above the LSB's own ``q / sqrt(12)`` is noted: it is not
quantization but readout (dither) noise or bounded angular motion, which the Allan curve alone
cannot tell apart.

**Taus fitted.**  Motion only ever *adds* Allan variance (``sins_fmu.noise.result``), so the
fit starts on the longest run of consecutive taus (within [tau_min, tau_max]) passing the shape
test (``sins_fmu.noise.shape``) and, while any of its taus is off the model by more than
``tol`` on either side, drops the tau lying highest above the model and refits.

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

**Stated range** (``fit_range=(lo, hi)``, CLI ``--fit-range LO:HI``): every tau in [lo, hi]
fitted, without the ceiling, by weighted least squares or the minimax fit
(``sins_fmu.noise.stated_range``).
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import InputError
from .adev import AllanCurve
from .bandwidth import bandwidth_limited
from .result import FitInputs, FitResult, agreement_tolerance, make_fit_result, span_text
from .shape import shape_flags
from .stated_range import fit_stated_range
from .wls import ERR_FLOOR, MIN_FIT_POINTS, PARAMS, fit_wls

CEIL_SIGMAS = 1.0


class MotionDominated(InputError):
    """Too few taus of a channel's Allan curve pass the shape test for a noise fit: the record
    moves (``sins_fmu.noise.record_fit`` then looks for the static part of the record)."""


def _taus_text(taus, tau_min, tau_max) -> str:
    """The taus a fit may use, for a message: the bounds given, else the curve's span."""
    if tau_min is None and tau_max is None:
        return f"of the curve ({taus[0]:.3g}-{taus[-1]:.3g} s)"
    lo = f"{float(tau_min):g}" if tau_min is not None else f"{taus[0]:.3g}"
    hi = f"{float(tau_max):g}" if tau_max is not None else f"{taus[-1]:.3g}"
    return f"in {lo}-{hi} s"


def _longest_run(mask: np.ndarray) -> np.ndarray:
    """The longest run of consecutive True in ``mask`` (the first of equal length)."""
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
    """The fixed coefficients checked: known names, finite values >= 0 (t_c > 0)."""
    out = {}
    for k, v in (fixed or {}).items():
        if k not in PARAMS:
            raise InputError(f"cannot fix unknown coefficient {k!r} (one of {PARAMS})")
        if v is None:
            continue
        x = float(v)
        if not math.isfinite(x) or x < 0 or (k == "t_c" and x == 0):
            raise InputError(f"fixed coefficient {k} = {x!r} must be finite and >= 0 "
                             f"(t_c > 0)")
        out[k] = x
    return out


def _per_tau(values, n: int, name: str, what: str):
    """``values`` as a float array of ``n`` (NaN if None)."""
    if values is None:
        return np.full(n, np.nan)
    a = np.asarray(values, dtype=float)
    if a.shape != (n,):
        raise InputError(f"{what}: {name} has shape {a.shape}, expected ({n},)")
    return a


def fit_allan(taus, adev, err, n_clusters=None, fix: dict | None = None,
              tau_min: float | None = None, tau_max: float | None = None,
              channel: str = "", tilt_share=None, tilt_sigma=None,
              noise_ceiling: bool = True, fit_range: tuple | None = None,
              bandwidth: bool = True) -> FitResult:
    """Fit the noise model to an Allan-deviation curve and classify each tau.

    ``taus`` (s), ``adev`` and its 1-sigma ``err`` (rad/s or m/s^2); ``n_clusters`` only kept in
    the result; ``fix``: ``{coefficient: value}`` held fixed (SI; if neither q nor Q is given q
    is fixed at 0); ``tau_min``/``tau_max`` (s) bound the taus used in the fit (the
    classification covers all); ``tilt_share``/``tilt_sigma``: per tau, from
    ``tilt.tilt_coherence`` (NaN: not tested); ``noise_ceiling``: the model must not exceed the
    record by more than ``max(ERR_FLOOR, CEIL_SIGMAS r)`` at any tau, fitted or not (False:
    an empirical fit of the fitted taus only); ``fit_range = (lo, hi)`` (s): the stated-range
    mode -- every tau in [lo, hi] fitted, no ceiling, weighted least squares or, if that leaves
    a tau outside the tolerance, the minimax fit; ``tau_min``/``tau_max``/``noise_ceiling``
    are then ignored; ``bandwidth`` (with the noise ceiling): leave the bandwidth-limited short
    taus (``sins_fmu.noise.bandwidth``) out of the fit and the ceiling.  See the module docstring.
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
    inp = FitInputs(taus, adev, err, curve, rel, tol, shape, share, share_sd, fixed, fix,
                    channel, what)
    if fit_range is not None:
        return fit_stated_range(inp, notes, fit_range)
    band = bandwidth_limited(taus, adev) if bandwidth and noise_ceiling else np.zeros(len(taus), dtype=bool)
    if np.any(band):
        notes.append(f"tau = {span_text(taus[band])} s is bandwidth-limited (the sensor's filter: the "
                     f"record sits below the white-noise line or falls faster than any noise term): "
                     f"left out of the fit and of the noise ceiling")
    candidates = in_range & ~shape & ~band
    if candidates.sum() < MIN_FIT_POINTS:
        raise MotionDominated(f"{what}: fewer than {MIN_FIT_POINTS} taus {_taus_text(taus, tau_min, tau_max)} "
                              f"pass the shape test: the record is motion-dominated there and no noise fit "
                              f"is possible")
    use = _longest_run(candidates)
    bound = (adev * (1.0 + np.maximum(ERR_FLOOR, CEIL_SIGMAS * err / adev))) ** 2
    ceiling = (taus[~band], bound[~band]) if noise_ceiling else None
    consistent = True
    while True:  # drop the tau highest above the model until the fit is consistent
        idx = np.flatnonzero(use)
        c, t_c, chi2, model = fit_wls(taus[idx], avar[idx], rel[idx], fixed, ceiling)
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
    return make_fit_result(inp, notes, use, c, t_c, chi2, model, ceiling, consistent, band=band)
