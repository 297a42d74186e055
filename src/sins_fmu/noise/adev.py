"""Overlapping Allan deviation of a rate signal, with the number of clusters and error bars.

``allan_deviation(x, rate, taus)``  overlapping Allan deviation (``allantools.oadev``, rate data)
                                    with the number of clusters and the 1-sigma error per tau
``default_taus(n, rate)``           log-spaced taus of whole samples up to the record's reach

**Error bars** (IEEE Std 952, Allan 1966): ``err = adev / sqrt(2 (n_clusters - 1))`` with
``n_clusters = floor(n_samples / m)`` non-overlapping clusters of m samples (tau = m / rate);
conservative for the overlapping estimator.  A tau needs ``MIN_CLUSTERS`` clusters, else the
record is too short for it (``InputError``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import InputError

MIN_CLUSTERS = 8
TAUS_PER_DECADE = 10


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
        raise InputError(f"{source}: sampling rate {float(rate)!r} Hz must be finite and > 0")
    n = len(x)
    if taus is None:
        taus = default_taus(n, rate)
        if len(taus) == 0:
            raise InputError(f"{source}: {n} samples are too few for an Allan deviation "
                             f"(at least {MIN_CLUSTERS} needed)")
    m = np.unique(np.round(np.asarray(taus, dtype=float) * rate).astype(int))
    if len(m) == 0 or m[0] < 1:
        raise InputError(f"{source}: taus {np.asarray(taus, float).tolist()} must be at least one sample "
                         f"(1/{rate:g} s)")
    if n // m[-1] < MIN_CLUSTERS:
        raise InputError(f"{source}: {n} samples ({n / rate:g} s) are too few for tau = "
                         f"{m[-1] / rate:g} s: {MIN_CLUSTERS} clusters "
                         f"({MIN_CLUSTERS * m[-1] / rate:g} s) are needed")
    import allantools  # noqa: PLC0415 - loads SciPy (seconds): only when a curve is computed

    t_out, adev, _, _ = allantools.oadev(x, rate=rate, data_type="freq", taus=m / rate)
    m_out = np.round(np.asarray(t_out) * rate).astype(int)
    if not np.array_equal(m_out, m):  # pragma: no cover - allantools dropped a tau
        raise InputError(f"{source}: allantools returned taus {np.asarray(t_out, float).tolist()} for "
                         f"{(m / rate).tolist()}")
    nc = n // m
    return AllanCurve(m / rate, np.asarray(adev, float), nc, adev / np.sqrt(2.0 * (nc - 1)))
