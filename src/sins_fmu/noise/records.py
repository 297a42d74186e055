"""Recorded IMU signals for the Allan analysis: every record playback reads, as an ``ImuRecord``.

:func:`read_record` reads with the one reader of each format, ``sins_core.records`` (the CSV
dialect of docs/playback.md, also the old Allan dialect through the same reader, npz, PSINS
``.imu`` / ``.mat``, ROS bags), and converts the record with :func:`from_record`. The result is
an ``ImuRecord``: uniformly sampled channels in body axes (x forward, y up, z right;
docs/conventions.md), converted to SI *rates*: rad/s for gyros, m/s^2 for accelerometers, the
mean over each sample interval (an increment divided by the interval; a record of rate samples:
the samples).  Channel names are ``gyro_x, gyro_y, gyro_z, accel_x, accel_y, accel_z``; a CSV's
``# channels = gyro_x,...`` header line (which ``allan synth`` writes when it synthesizes only
some channels and fills the others with zeros, and which an old-dialect file's columns make)
keeps only the channels it names.  A PSINS record's LSBs become ``ImuRecord.quantization``
(rad, m/s per count, body axes); a recorder's record keeps its truth of the IMU's input
(``truth_omega_ib_b_*``, ``truth_f_b_*``) in ``ImuRecord.truth``, which says where it is static.

Every defect raises ``InputError`` (a ValueError) naming the file, the line and the value: the
reader's (``sins_core.records.RecordError``), and those of the analysis: a non-uniform sampling
step (more than ``STEP_RTOL`` from the median step), a sampling interval outside
``DT_RANGE_S``, fewer than ``MIN_SAMPLES`` samples.  Nothing is skipped silently.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from sins_core import records as playback_records
from sins_core.record_formats import OLD_DIALECT_NOTE, SENSOR_CHANNELS

from ..exceptions import InputError

CHANNELS = SENSOR_CHANNELS    # gyro_x, gyro_y, gyro_z, accel_x, accel_y, accel_z
STEP_RTOL = 1e-3
MIN_SAMPLES = 16
#: sampling intervals [s] of a record that ``allan fit`` analyses (a 1e308 ms or 1e-300 ms
#: PSINS interval gives taus that overflow or vanish)
DT_RANGE_S = (1e-9, 1e6)
FORMATS = ("csv", "npz", "psins", "mat", "bag")
#: the truth columns that hold the IMU's true input (a recorder's record): static where constant
TRUTH_INPUT_PREFIXES = ("truth_omega_ib_b_", "truth_f_b_")


@dataclass(frozen=True)
class ImuRecord:
    """Uniformly sampled IMU channels (SI rates, body axes), see the module docstring.

    ``t_s``: sample times (s, end of each interval); ``dt_s``: the sampling interval (s);
    ``channels``: ``{name: rates}``; ``quantization``: known count size per channel (rad or m/s;
    empty if unknown); ``first_line``: file line number of the first sample (for messages);
    ``truth``: ``{column: values at t_s}`` of the record's truth of the IMU's input (empty if
    it has none).
    """

    source: str
    t_s: np.ndarray
    dt_s: float
    channels: dict
    quantization: dict = field(default_factory=dict)
    first_line: int = 1
    truth: dict = field(default_factory=dict)

    @property
    def rate_hz(self) -> float:
        return 1.0 / self.dt_s

    @property
    def duration_s(self) -> float:
        return len(self.t_s) * self.dt_s

    @property
    def start_s(self) -> float:
        """Record time of the start of the first sample's interval [s]."""
        return float(self.t_s[0] - self.dt_s)

    def span_text(self) -> str:
        """``t = <start> to <end> s`` for messages and titles."""
        return f"t = {time_text(self.start_s, self.dt_s)} to {time_text(self.t_s[-1], self.dt_s)} s"

    def increments(self, name: str) -> np.ndarray:
        """Increments (rad or m/s) of channel ``name`` over each sample interval."""
        return self.channels[name] * self.dt_s

    def window(self, t_start: float | None = None, t_end: float | None = None) -> "ImuRecord":
        """The samples whose whole interval lies in [t_start, t_end] (s; None: the record's
        start or end)."""
        lo = -math.inf if t_start is None else float(t_start)
        hi = math.inf if t_end is None else float(t_end)
        start_s, end_s = self.start_s, float(self.t_s[-1])
        asked = (f"[{time_text(t_start if t_start is not None else start_s, self.dt_s)}, "
                 f"{time_text(t_end if t_end is not None else end_s, self.dt_s)}] s")
        if not lo < hi:
            raise InputError(f"{self.source}: empty time window {asked} (t_start must be below t_end)")
        eps = 1e-9 * self.dt_s
        keep = (self.t_s - self.dt_s >= lo - eps) & (self.t_s <= hi + eps)
        idx = np.flatnonzero(keep)
        if len(idx) < MIN_SAMPLES:
            raise InputError(f"{self.source}: time window {asked} holds {len(idx)} samples (the record spans "
                             f"{time_text(start_s, self.dt_s)} to {time_text(end_s, self.dt_s)} s); at least "
                             f"{MIN_SAMPLES} are needed")
        sl = slice(idx[0], idx[-1] + 1)
        return replace(self, t_s=self.t_s[sl], channels={k: v[sl] for k, v in self.channels.items()},
                       quantization=dict(self.quantization), first_line=self.first_line + int(idx[0]),
                       truth={k: v[sl] for k, v in self.truth.items()})


def time_text(t_s: float, dt_s: float) -> str:
    """A time [s] for a message, without the rounding noise of sums of sampling intervals
    (``-8.7e-18`` is ``0``): to a millionth of ``dt_s``, six significant digits."""
    return f"{round(float(t_s) / dt_s, 6) * dt_s + 0.0:g}"


def _check_times(source: str, t: np.ndarray, first_line: int, word: str = "line") -> float:
    """The sampling interval of uniformly sampled times ``t`` (the first at ``first_line``)."""
    if len(t) < MIN_SAMPLES:
        raise InputError(f"{source}: {len(t)} samples; at least {MIN_SAMPLES} are needed")
    d = np.diff(t)
    step = float(np.median(d))
    off = np.flatnonzero(np.abs(d - step) > STEP_RTOL * step)
    if len(off):
        k = int(off[0]) + 1
        raise InputError(f"{source}: {word} {first_line + k}: non-uniform sampling: step {float(d[k - 1])!r} s "
                         f"to t = {float(t[k])!r} s differs from the median step {step!r} s by more than "
                         f"{STEP_RTOL:g} relative (the Allan analysis needs uniform samples)")
    # the range with the rounding of the time stamps (1e-9 s steps read back as 9.999999999999999e-10)
    if not DT_RANGE_S[0] * (1 - STEP_RTOL) <= step <= DT_RANGE_S[1] * (1 + STEP_RTOL):
        raise InputError(f"{source}: sampling interval {step!r} s is outside {DT_RANGE_S[0]:g} to "
                         f"{DT_RANGE_S[1]:g} s")
    return step


def from_record(rec: "playback_records.Record") -> ImuRecord:
    """A playback Record as an ``ImuRecord``: body axes by the format's default axis map, mean
    rates over each interval from the increments where the record has them (else the rate
    samples), uniform sampling checked; a PSINS record's LSBs as the quantization; the truth of
    the IMU's input (module docstring)."""
    try:
        body = playback_records.to_body(rec)
    except playback_records.RecordError as e:
        raise InputError(str(e)) from None
    rows = slice(1, None) if body.incr is not None else slice(0, None)
    t = np.asarray(body.t[rows], float)
    first = int(body.lines[rows][0]) if len(t) else 1
    dt = _check_times(body.source, t, first, body.index_word)
    values = body.incr[rows] / dt if body.incr is not None else body.rate
    quant = {}
    lsb = body.meta.get("lsb") if rec.format == "psins" else None
    if lsb is not None:
        perm, _ = playback_records.parse_axis_map(rec.default_axes)
        for i, ch in enumerate(CHANNELS):
            quant[ch] = float(lsb[perm[i % 3] + (3 if i >= 3 else 0)])
    truth = {k: np.asarray(v[rows], float) for k, v in body.columns.items() if k.startswith(TRUTH_INPUT_PREFIXES)}
    out = ImuRecord(body.source, t, dt, {c: values[:, i].copy() for i, c in enumerate(CHANNELS)}, quant,
                    first_line=first, truth=truth)
    for ch, v in out.channels.items():
        if not np.all(np.isfinite(v)) or not np.all(np.isfinite(v * dt)):
            raise InputError(f"{body.source}: channel {ch} holds a value that is not finite (NaN, inf or an overflow)")
    return out


def read_record(path, fmt: str | None = None, topic: str = "auto", stamp: str = "header",
                notes: list | None = None) -> ImuRecord:
    """Read ``path`` as ``fmt`` (one of :data:`FORMATS`; default: by the suffix, a rosbag2
    directory as a bag) with ``sins_core.records.read_record`` -> ``ImuRecord``; the notes for
    the user (an old-dialect CSV's deprecation, the channels a ``# channels`` line keeps) are
    appended to ``notes``.  Whatever a reader lets through (a csv field over the csv module's
    limit, a RecursionError, ...) is reported as bad input naming the file."""
    path = Path(path)
    if fmt not in (None, *FORMATS):
        raise InputError(f"unknown record format {fmt!r} ({', '.join(FORMATS)})")
    try:
        rec = playback_records.read_record(path, fmt or "auto", topic=topic, stamp=stamp)
        out = from_record(rec)
    except playback_records.RecordError as e:
        raise InputError(str(e)) from None
    except InputError:
        raise
    except (csv.Error, ValueError, ArithmeticError, RecursionError, MemoryError, UnicodeError) as e:
        raise InputError(f"{path}: not a readable record ({type(e).__name__}: {str(e)[:200]})") from None
    if notes is not None and OLD_DIALECT_NOTE in rec.notes:
        notes.append(f"{path}: {OLD_DIALECT_NOTE}")
    held = rec.meta.get("channels") if isinstance(rec.meta, dict) else None
    if isinstance(held, str) and held.strip():
        names = [c.strip() for c in held.split(",")]
        bad = [c for c in names if c not in CHANNELS]
        if bad:
            raise InputError(f"{path}: '# channels = {held}' names {', '.join(bad)}, not one of {', '.join(CHANNELS)}")
        if notes is not None and len(names) < len(CHANNELS):
            notes.append(f"{path}: analysing the channels its header holds ({', '.join(names)}); the others "
                         "are placeholders")
        out = replace(out, channels={c: v for c, v in out.channels.items() if c in names})
    return out
