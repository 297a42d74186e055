"""Allan deviation of noise synthesized from fitted coefficients, to compare with the record.

``synthesized_curves(fits, rate, n)``: ``reps`` realizations of ``sins_core.noise.synthesize``
as long as the record, their Allan variances averaged; compare them with the record within
``result.agreement_tolerance(adev, err, reps)``.

``synthesize_channels(coefs, rate, duration, seed)``: the increments of noise for zero motion per
channel (``allan synth``, and the signals figure of ``allan fit``), within the ranges a record
may hold; ``write_increments_csv(path, t, increments)`` writes them as a record.

``synthesize_vectorized(coefs, rng, H, n)``: the increments of ``sins_core.noise.synthesize``
(stationary start) computed over whole blocks of steps instead of step by step: the same draws
from ``rng`` in the same order, the same exact discretization (``sins_core.noise.discretize``)
and the same floating-point operations in the same order, so the same numbers (tested bit for
bit); the Gauss-Markov recursion ``b' = phi b + l11 z`` runs as a first-order filter
(``scipy.signal.lfilter``: ``z + phi b``, one rounding each, as the loop), the rate random walk
as a running sum.  About 100 times faster, for the long static records of the preset round trip
(``tests/noise/test_imu_spec.py``).  Quantization (a count ``q``) carries a remainder from step
to step and is not vectorized: ``q`` must be 0.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sins_core import records as playback_records
from sins_core.noise import discretize, new_state, synthesize
from sins_core.record_type import MAX_ABS_VALUE

from ..exceptions import InputError
from ..fileio import atomic_path
from .adev import AllanCurve, allan_deviation
from .records import CHANNELS, DT_RANGE_S

SYNTH_REPS = 16
#: the most samples ``allan synth`` makes (--duration x --rate): 10^7 samples of six channels are
#: 480 MB of increments and about 4 GB while the CSV is written; the synthesis takes ~30 us a step
MAX_SYNTH_SAMPLES = 10_000_000


def synthesized_curves(fits: dict, rate_hz: float, n_samples: int, reps: int = SYNTH_REPS,
                       seed: int = 0) -> dict[str, AllanCurve]:
    """Allan deviation of noise synthesized from each fit (``sins_core.noise.synthesize``,
    ``reps`` independent realizations as long as the record, Allan variances averaged) at
    the fit's taus -> ``{channel: AllanCurve}``; ``err`` is the 1-sigma of the mean."""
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


BLOCK = 65536   # steps drawn and filtered at once (memory: 6 x axes x BLOCK normals)


def synthesize_vectorized(coefs, rng: np.random.Generator, H: float, n_samples: int) -> np.ndarray:
    """``sins_core.noise.synthesize(coefs, rng, H, n_samples)`` (stationary start) block-wise
    (module docstring) -> increments (n_samples, n_axes)."""
    from scipy.signal import lfilter  # noqa: PLC0415 - SciPy loads in seconds: only when synthesizing

    coefs = list(coefs)
    if any(c.q != 0.0 for c in coefs):
        raise InputError("synthesize_vectorized: a quantization count q is carried step by step; use "
                         "sins_core.noise.synthesize")
    n = int(n_samples)
    if n < 1 or n != n_samples:
        raise InputError(f"n_samples = {n_samples} must be a positive integer")
    d = discretize(coefs, H)
    state = new_state(len(coefs), coefs, rng)
    b, x, w = state.gm.copy(), state.rrw.copy(), state.w.copy()
    out = np.empty((n, len(coefs)))
    for start in range(0, n, BLOCK):
        m = min(BLOCK, n - start)
        z = rng.standard_normal((m, 6, len(coefs)))
        drive = d.gm_l11 * z[:, 1]
        b_end = np.empty_like(drive)
        for j in range(len(coefs)):  # b_{k+1} = drive_k + phi b_k, per axis
            b_end[:, j], _ = lfilter([1.0], [1.0, -d.gm_phi[j]], drive[:, j], zi=[d.gm_phi[j] * b[j]])
        b0 = np.vstack([b[None, :], b_end[:-1]])
        x_end = np.cumsum(np.vstack([x[None, :], d.rrw_l11 * z[:, 3]]), axis=0)[1:]
        x0 = np.vstack([x[None, :], x_end[:-1]])
        w_prev = np.vstack([w[None, :], z[:-1, 5]])
        white = d.white * z[:, 0]
        angle = d.Q * (z[:, 5] - w_prev)
        gm_int = d.gm_gain * b0 + d.gm_l21 * z[:, 1] + d.gm_l22 * z[:, 2]
        rrw_int = x0 * d.H + d.rrw_l21 * z[:, 3] + d.rrw_l22 * z[:, 4]
        out[start:start + m] = 0.0 + white + angle + gm_int + rrw_int + 0.0
        b, x, w = b_end[-1], x_end[-1], z[-1, 5]
    return out


def _bytes_text(n: float) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"):
        if n < 1024.0 or unit == "EiB":
            return f"{n:.3g} {unit}"
        n /= 1024.0
    return f"{n:.3g} EiB"  # pragma: no cover - the loop returns


def synthesize_channels(coefs: dict, rate_hz: float, duration_s: float, seed: int, record_range: bool = True):
    """-> (t_s, ``{channel: increments}``) of noise for zero motion (``sins_core.noise``).
    ``rate_hz`` within ``1 / DT_RANGE_S`` (the sampling intervals ``allan fit`` analyses),
    ``duration_s`` up to ``MAX_ABS_VALUE`` (the time stamps the record readers take), at most
    ``MAX_SYNTH_SAMPLES`` samples; with ``record_range`` the increments are checked against
    ``MAX_ABS_VALUE`` before they are returned (a record the kit's own readers would refuse is
    never written)."""
    if not (math.isfinite(rate_hz) and rate_hz > 0 and DT_RANGE_S[0] <= 1.0 / rate_hz <= DT_RANGE_S[1]):
        raise InputError(f"--rate {float(rate_hz)!r} Hz must be from {1.0 / DT_RANGE_S[1]:g} to "
                         f"{1.0 / DT_RANGE_S[0]:g} Hz")
    if not (math.isfinite(duration_s) and 0 < duration_s <= MAX_ABS_VALUE):
        raise InputError(f"--duration {float(duration_s)!r} s must be > 0 and at most {MAX_ABS_VALUE:g} s")
    samples = duration_s * rate_hz
    if samples > MAX_SYNTH_SAMPLES + 0.5:
        raise InputError(f"--duration {float(duration_s)!r} s at --rate {float(rate_hz)!r} Hz is {samples:.4g} "
                         f"samples, whose increments alone would need {_bytes_text(samples * len(coefs) * 8.0)}: "
                         f"at most {MAX_SYNTH_SAMPLES} samples (--duration x --rate)")
    n = int(round(samples))
    if n < 1:
        raise InputError(f"--duration {float(duration_s)!r} s at --rate {float(rate_hz)!r} Hz gives no sample")
    chans = list(coefs)
    x = synthesize([coefs[c] for c in chans], np.random.default_rng(seed), 1.0 / rate_hz, n)
    big = np.flatnonzero(~(np.abs(x) <= MAX_ABS_VALUE).all(axis=1)) if record_range else ()
    if len(big):
        k = int(big[0])
        raise InputError(f"the synthesized increments reach {float(np.max(np.abs(x[k]))):g} at sample {k + 1}, "
                         f"beyond the +-{MAX_ABS_VALUE:g} a record may hold: lower the coefficients or --duration")
    t = np.arange(1, n + 1) / rate_hz
    return t, {c: x[:, i] for i, c in enumerate(chans)}


def write_increments_csv(path, t, increments: dict, t0: float | None = None) -> Path:
    """The record of ``increments`` (``{channel: (n,) rad or m/s}`` over the intervals ending at
    ``t``, the first starting at ``t0``, default one interval before ``t[0]``) in the CSV dialect
    of docs/playback.md (``sins_core.records.write_csv``): ``# kind = increment``, a first node at
    ``t0`` whose increments are unused, the channels not given written as zeros and left out of
    the ``# channels =`` line."""
    t = np.asarray(t, float)
    if t0 is None:
        t0 = t[0] - (t[1] - t[0] if len(t) > 1 else t[0])
    incr = np.zeros((len(t) + 1, len(CHANNELS)))
    for i, ch in enumerate(CHANNELS):
        if ch in increments:
            incr[1:, i] = increments[ch]
    meta = {"kind": "increment", "source": "sins-fmu allan synth",
            "channels": ",".join(c for c in CHANNELS if c in increments)}
    path = Path(path)
    with atomic_path(path) as tmp:
        playback_records.write_csv(tmp, np.concatenate([[t0], t]), incr=incr, meta=meta)
    return path
