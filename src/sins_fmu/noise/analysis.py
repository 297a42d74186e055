"""The Allan analysis of a whole record: ``analyse_record(record, ...)`` -> ``{channel:
FitResult}``, the Allan curve (``adev``), tilt test (``tilt``) and fit (``fit``) of every channel
of an ``ImuRecord``.
"""

from __future__ import annotations

from dataclasses import replace

from ..exceptions import InputError
from .adev import MIN_CLUSTERS, allan_deviation, default_taus
from .fit import fit_allan
from .records import ImuRecord
from .result import FitResult
from .tilt import tilt_coherence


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
    ``noise_ceiling``: keep the model below the record at every tau (``fit.fit_allan``);
    ``fit_range = (lo, hi)`` (s): the stated-range mode of ``fit_allan`` (then ``tau_min``,
    ``tau_max`` and ``noise_ceiling`` are not used).
    """
    n = len(record.t_s)
    rate = record.rate_hz
    if tau_min is not None and tau_max is not None and not tau_min < tau_max:
        raise InputError(f"tau_min = {float(tau_min)!r} s must be below tau_max = {float(tau_max)!r} s")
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
    """``f`` with ``note`` added to its notes."""
    return replace(f, notes=f.notes + (note,))
