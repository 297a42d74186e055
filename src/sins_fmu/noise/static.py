"""Where a record is static: the window ``allan fit`` suggests when motion defeats the fit.

An Allan analysis needs the IMU at rest (its true input constant). ``static_stretch(record)``
finds the longest stretch of an ``ImuRecord`` where it is:

* from the record's **truth** of the IMU's input when it has one (a recorder's record:
  ``truth_omega_ib_b_*``, ``truth_f_b_*`` in ``ImuRecord.truth``): the longest run of samples
  over which those stay constant (to ``TRUTH_RTOL``);
* else from its **signals**: the means of every channel over blocks of ``BLOCK_S`` (at least
  ``MIN_BLOCK_SAMPLES`` samples) on a grid of whole blocks, and the longest run of whole blocks
  over which each channel's block means stay within a band of ``BAND_SIGMAS`` times the
  white-noise scatter of one block mean (estimated from the quietest blocks: the
  ``QUIET_QUANTILE`` of the within-block standard deviations, over the square root of the
  block's samples). Motion that changes the mean rate or specific force by more than the
  noise of a block mean ends a static stretch; a slow bias drift within the band does not.

A stretch shorter than ``MIN_STATIC_BLOCKS`` blocks or ``MIN_STATIC_SHARE`` of the record is
not reported (a few seconds near the turning point of a slow motion look static). The stretch is
returned on the grid of whole blocks (whole seconds for records of 10 Hz or more), inside the
static samples: ``StaticStretch(t_start_s, t_end_s, at_start, at_end, how)``.
It is advice for a message (``sins_fmu.noise.record_fit`` checks that the window fits before
it suggests it), not an input of any fit.
"""

from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple

import numpy as np

from .records import CHANNELS, TRUTH_INPUT_PREFIXES, ImuRecord

BLOCK_S = 1.0             # block length of the signal test [s] (longer for slow records)
MIN_BLOCK_SAMPLES = 10    # samples per block at least
BAND_SIGMAS = 10.0        # width of the band of a static stretch's block means, in block-mean sigmas
QUIET_QUANTILE = 10.0     # percentile of the within-block standard deviations taken as the noise
TRUTH_RTOL = 1e-12        # a truth value "constant" to this relative change between samples
MIN_STATIC_BLOCKS = 20    # the shortest static stretch reported, in blocks ...
MIN_STATIC_SHARE = 0.1    # ... and as a share of the record (shorter: no window worth an Allan fit)


class StaticStretch(NamedTuple):
    """A static window of a record: record time [s]; ``at_start`` / ``at_end``: it begins at
    the record's start / ends at its end; ``how``: ``truth`` or ``signals``."""

    t_start_s: float
    t_end_s: float
    at_start: bool
    at_end: bool
    how: str


def _grid_s(dt_s: float) -> float:
    """The block length: ``BLOCK_S``, or the power of ten holding ``MIN_BLOCK_SAMPLES`` samples."""
    need = MIN_BLOCK_SAMPLES * dt_s
    return BLOCK_S if need <= BLOCK_S else 10.0 ** math.ceil(math.log10(need))


def _truth_columns(rec: ImuRecord) -> list:
    """The record's truth of the IMU's input, when it has all six channels of it (else [])."""
    cols = [v for k, v in sorted(rec.truth.items()) if k.startswith(TRUTH_INPUT_PREFIXES)]
    return cols if len(cols) >= 6 else []


def _truth_stretch(rec: ImuRecord, grid: float) -> StaticStretch | None:
    x = np.column_stack(_truth_columns(rec))
    change = np.abs(np.diff(x, axis=0)) > TRUTH_RTOL * (1.0 + np.abs(x[:-1]))
    moving = np.concatenate(([True], np.any(change, axis=1), [True]))  # a change before sample k
    edges = np.flatnonzero(moving)
    k = int(np.argmax(np.diff(edges)))
    first, last = int(edges[k]), int(edges[k + 1]) - 1   # samples first..last: constant input
    if last - first + 1 < 2:
        return None
    return _on_grid(rec, float(rec.t_s[first] - rec.dt_s), float(rec.t_s[last]), grid, "truth")


def _on_grid(rec: ImuRecord, lo: float, hi: float, grid: float, how: str) -> StaticStretch | None:
    """[lo, hi] rounded inwards to the grid (the record's own ends kept)."""
    start_s, end_s = rec.start_s, float(rec.t_s[-1])
    eps = 1e-9 * rec.dt_s
    at_start, at_end = lo <= start_s + eps, hi >= end_s - eps
    lo = start_s if at_start else math.ceil(lo / grid - 1e-9) * grid
    hi = end_s if at_end else math.floor(hi / grid + 1e-9) * grid
    return StaticStretch(lo, hi, at_start, at_end, how) if hi > lo else None


def _block_means(rec: ImuRecord, grid: float):
    """``(block index, means (blocks x channels), within-block sd)`` of the whole blocks."""
    m = max(1, int(round(grid / rec.dt_s)))
    idx = np.floor((rec.t_s - 0.5 * rec.dt_s) / grid).astype(np.int64)
    blocks, inverse, counts = np.unique(idx, return_inverse=True, return_counts=True)
    whole = counts >= max(1, int(0.9 * m))
    means, sds = [], []
    for ch in CHANNELS:
        if ch not in rec.channels:
            continue
        x = np.asarray(rec.channels[ch], float)
        x = x - np.median(x)  # centred: the sums of squares below lose nothing to a large mean
        s1 = np.bincount(inverse, x)
        s2 = np.bincount(inverse, x * x)
        mean = s1 / counts
        means.append(mean)
        sds.append(np.sqrt(np.maximum(s2 / counts - mean * mean, 0.0)))
    return blocks[whole], np.column_stack(means)[whole], np.column_stack(sds)[whole], counts[whole]


def _longest_band_run(means: np.ndarray, band: np.ndarray) -> tuple:
    """``(i, j)``: the longest run of rows ``i..j-1`` of ``means`` whose range in every column is
    at most that column's ``band`` (two pointers with monotone queues, linear time)."""
    n, nc = means.shape
    hi_q, lo_q = [deque() for _ in range(nc)], [deque() for _ in range(nc)]
    best, i = (0, 0), 0
    for j in range(n):
        for c in range(nc):
            while hi_q[c] and means[hi_q[c][-1], c] <= means[j, c]:
                hi_q[c].pop()
            hi_q[c].append(j)
            while lo_q[c] and means[lo_q[c][-1], c] >= means[j, c]:
                lo_q[c].pop()
            lo_q[c].append(j)
        while any(means[hi_q[c][0], c] - means[lo_q[c][0], c] > band[c] for c in range(nc)):
            i += 1
            for c in range(nc):
                for q in (hi_q[c], lo_q[c]):
                    while q and q[0] < i:
                        q.popleft()
        if j + 1 - i > best[1] - best[0]:
            best = (i, j + 1)
    return best


def _signal_stretch(rec: ImuRecord, grid: float) -> StaticStretch | None:
    blocks, means, sds, counts = _block_means(rec, grid)
    if len(blocks) < 2:
        return None
    sigma = np.percentile(sds, QUIET_QUANTILE, axis=0) / np.sqrt(np.median(counts))
    i, j = _longest_band_run(means, BAND_SIGMAS * sigma)
    if j - i < 2:
        return None
    lo = rec.start_s if i == 0 else float(blocks[i]) * grid   # the first or last
    hi = float(rec.t_s[-1]) if j == len(blocks) else float(blocks[j - 1] + 1) * grid   # whole block: the end
    return _on_grid(rec, lo, hi, grid, "signals")


def static_stretch(rec: ImuRecord) -> StaticStretch | None:
    """The longest static stretch of ``rec`` (module docstring), or None if none is found."""
    grid = _grid_s(rec.dt_s)
    found = _truth_stretch(rec, grid) if _truth_columns(rec) else _signal_stretch(rec, grid)
    shortest = max(MIN_STATIC_BLOCKS * grid, MIN_STATIC_SHARE * rec.duration_s)
    return found if found is not None and found.t_end_s - found.t_start_s >= shortest else None
