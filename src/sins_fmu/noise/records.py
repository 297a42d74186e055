"""Recorded IMU signals for the Allan analysis: every record playback reads, as an ``ImuRecord``.

:func:`read_record` reads with the playback readers of ``sins_core.records`` (the CSV dialect of
docs/playback.md, npz, PSINS ``.imu`` / ``.mat``, ROS bags) and converts the record with
:func:`from_record`; a CSV in the older Allan dialect below (time column ``t_s``) is still read
by :func:`read_csv`, with a deprecation note. The result is an ``ImuRecord``: uniformly sampled
channels in body axes (x forward, y up, z right; docs/conventions.md), converted to SI *rates*:
rad/s for gyros, m/s^2 for accelerometers, the mean over each sample interval (an increment
divided by the interval; a record of rate samples: the samples).  Channel names are
``gyro_x, gyro_y, gyro_z, accel_x, accel_y, accel_z`` (any subset for CSV: an old-dialect file's
columns, or a playback CSV's ``# channels = gyro_x,...`` header line, which ``allan synth`` writes
when it synthesizes only some channels and fills the others with zeros).

Old Allan CSV (``read_csv``, deprecated: write the playback dialect): a header row, then one
row per sample, comma separated.  The header names the time column ``t_s`` (s; the end of each
sample interval) and channels as ``name[unit]``:

======================  ==================================  ===========================
name                    quantity                            units accepted
======================  ==================================  ===========================
``gx gy gz``            angular rate                        ``rad/s deg/s deg/h``
``dthx dthy dthz``      angle increment over the interval   ``rad deg arcsec``
``ax ay az``            specific force                      ``m/s2 m/s^2``
``dvx dvy dvz``         velocity increment                  ``m/s``
======================  ==================================  ===========================

PSINS (``read_psins``, e.g. ``lasergyro.imu``): ``%`` comment lines and blank lines, three header
rows (pitch0 roll0 yaw0 [deg] VE0 VN0 VU0 [m/s]; lat0 [deg] lon0 [deg] h0 [m] t0 [s] interval [ms]
g [m/s^2]; gyro LSB [arcsec] x3, accelerometer LSB [ug*s] x3), then rows of six numbers: the
increments dtheta_x..z, dv_x..z of each interval in LSB.  ``1 ug = 1e-6 g`` with the header's g.
Axes: file x right, y forward, z up -> ours x = file y, y = file z, z = file x.  The LSBs are
returned as ``ImuRecord.quantization`` (rad, m/s per count, our axes).

Every defect raises ``InputError`` (a ValueError) naming the file, the line and the value: a
non-numeric, NaN or infinite value, a wrong number of fields, a duplicated or decreasing time, a
non-uniform sampling step (more than ``STEP_RTOL`` from the median step), an unknown column or
unit, a repeated channel, fewer than ``MIN_SAMPLES`` samples.  Nothing is skipped silently.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from sins_core import records as playback_records

from ..exceptions import InputError

ARCSEC = math.pi / (180.0 * 3600.0)
CHANNELS = ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")
STEP_RTOL = 1e-3
MIN_SAMPLES = 16

_DEG = math.pi / 180.0
_RATE_UNITS = {"gyro": {"rad/s": 1.0, "deg/s": _DEG, "deg/h": _DEG / 3600.0},
               "accel": {"m/s2": 1.0, "m/s^2": 1.0}}
_INCR_UNITS = {"gyro": {"rad": 1.0, "deg": _DEG, "arcsec": ARCSEC},
               "accel": {"m/s": 1.0}}
# CSV column name -> (channel, is_increment)
_CSV_NAMES = {**{f"g{a}": (f"gyro_{a}", False) for a in "xyz"},
              **{f"dth{a}": (f"gyro_{a}", True) for a in "xyz"},
              **{f"a{a}": (f"accel_{a}", False) for a in "xyz"},
              **{f"dv{a}": (f"accel_{a}", True) for a in "xyz"}}
# PSINS column (0..5 = file dtheta x y z, dv x y z) feeding our channel
_PSINS_COLUMNS = {"gyro_x": 1, "gyro_y": 2, "gyro_z": 0, "accel_x": 4, "accel_y": 5, "accel_z": 3}


@dataclass(frozen=True)
class ImuRecord:
    """Uniformly sampled IMU channels (SI rates, body axes), see the module docstring.

    ``t_s``: sample times (s, end of each interval); ``dt_s``: the sampling interval (s);
    ``channels``: ``{name: rates}``; ``quantization``: known count size per channel (rad or m/s;
    empty if unknown); ``first_line``: file line number of the first sample (for messages).
    """

    source: str
    t_s: np.ndarray
    dt_s: float
    channels: dict
    quantization: dict = field(default_factory=dict)
    first_line: int = 1

    @property
    def rate_hz(self) -> float:
        return 1.0 / self.dt_s

    @property
    def duration_s(self) -> float:
        return len(self.t_s) * self.dt_s

    def increments(self, name: str) -> np.ndarray:
        """Increments (rad or m/s) of channel ``name`` over each sample interval."""
        return self.channels[name] * self.dt_s

    def window(self, t_start: float | None = None, t_end: float | None = None) -> "ImuRecord":
        """The samples whose whole interval lies in [t_start, t_end] (s)."""
        lo = -math.inf if t_start is None else float(t_start)
        hi = math.inf if t_end is None else float(t_end)
        if not lo < hi:
            raise InputError(f"{self.source}: empty time window t_start = {t_start!r} s, "
                             f"t_end = {t_end!r} s")
        eps = 1e-9 * self.dt_s
        keep = (self.t_s - self.dt_s >= lo - eps) & (self.t_s <= hi + eps)
        idx = np.flatnonzero(keep)
        if len(idx) < MIN_SAMPLES:
            raise InputError(f"{self.source}: time window [{t_start!r}, {t_end!r}] s holds "
                             f"{len(idx)} samples (the record spans {self.t_s[0] - self.dt_s:g}"
                             f" to {self.t_s[-1]:g} s); at least {MIN_SAMPLES} are needed")
        sl = slice(idx[0], idx[-1] + 1)
        return ImuRecord(self.source, self.t_s[sl], self.dt_s,
                         {k: v[sl] for k, v in self.channels.items()}, dict(self.quantization),
                         self.first_line + int(idx[0]))


def _fail(source, line, message):
    raise InputError(f"{source}: line {line}: {message}")


def _parse_header(source: str, header: list[str]):
    names = [h.strip() for h in header]
    if "t_s" not in names:
        _fail(source, 1, f"no time column 't_s' in the header {header!r}")
    if names.count("t_s") > 1:
        _fail(source, 1, "the time column 't_s' appears twice")
    columns = []  # (column index, channel, factor, is_increment)
    seen = {}
    for i, name in enumerate(names):
        if name == "t_s":
            continue
        base, sep, rest = name.partition("[")
        base = base.strip()
        if not sep or not rest.endswith("]"):
            _fail(source, 1, f"column {name!r}: expected name[unit], e.g. 'gx[rad/s]'")
        if base not in _CSV_NAMES:
            _fail(source, 1, f"unknown column {base!r} (known: {', '.join(_CSV_NAMES)})")
        unit = rest[:-1].strip()
        channel, incr = _CSV_NAMES[base]
        kind = channel.split("_")[0]
        units = (_INCR_UNITS if incr else _RATE_UNITS)[kind]
        if unit not in units:
            _fail(source, 1, f"unknown unit {unit!r} for column {base!r} "
                  f"(accepted: {', '.join(units)})")
        if channel in seen:
            _fail(source, 1, f"columns {seen[channel]!r} and {name!r} are the same channel "
                  f"{channel}")
        seen[channel] = name
        columns.append((i, channel, units[unit], incr))
    if not columns:
        _fail(source, 1, "no channel columns besides 't_s'")
    return names.index("t_s"), columns


def _number(source, line, column, text) -> float:
    try:
        x = float(text)
    except ValueError:
        _fail(source, line, f"column {column!r}: {text!r} is not a number")
    if not math.isfinite(x):
        _fail(source, line, f"column {column!r}: value {text!r} is not finite")
    return x


def _check_times(source: str, t: np.ndarray, first_line: int) -> float:
    if len(t) < MIN_SAMPLES:
        raise InputError(f"{source}: {len(t)} samples; at least {MIN_SAMPLES} are needed")
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0.0)
    if len(bad):
        k = int(bad[0]) + 1
        what = "duplicated" if d[bad[0]] == 0.0 else "non-monotonic (decreasing)"
        _fail(source, first_line + k, f"{what} time t_s = {float(t[k])!r} after {float(t[k - 1])!r}")
    step = float(np.median(d))
    off = np.flatnonzero(np.abs(d - step) > STEP_RTOL * step)
    if len(off):
        k = int(off[0]) + 1
        _fail(source, first_line + k, f"non-uniform sampling: step {float(d[k - 1])!r} s to t_s = "
              f"{float(t[k])!r} differs from the median step {step!r} s by more than "
              f"{STEP_RTOL:g} relative")
    return step


def read_csv(path) -> ImuRecord:
    """Read a CSV record (see the module docstring) -> ``ImuRecord``."""
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{source}: cannot read: {e}") from None
    rows = list(csv.reader(text.splitlines()))
    while rows and not rows[-1]:
        rows.pop()
    if not rows:
        raise InputError(f"{source}: empty file")
    t_col, columns = _parse_header(source, rows[0])
    names = [h.strip() for h in rows[0]]
    data = np.empty((len(rows) - 1, len(names)))
    for k, row in enumerate(rows[1:]):
        line = k + 2
        if len(row) != len(names):
            _fail(source, line, f"{len(row)} fields, the header has {len(names)}")
        data[k] = [_number(source, line, names[j], v.strip()) for j, v in enumerate(row)]
    t = data[:, t_col]
    dt = _check_times(source, t, 2)
    channels = {ch: data[:, i] * f / (dt if incr else 1.0) for i, ch, f, incr in columns}
    return ImuRecord(source, t, dt, {c: channels[c] for c in CHANNELS if c in channels},
                     first_line=2)


def _psins_header(source, lines):
    """-> (index of the first data line, t0, dt, g, gyro LSB (3), accel LSB (3))."""
    head = []
    i = 0
    while len(head) < 3:
        if i >= len(lines):
            raise InputError(f"{source}: PSINS file ends before its three header rows")
        s = lines[i].strip()
        if s and not s.startswith("%"):
            fields = s.split()
            if len(fields) != 6:
                _fail(source, i + 1, f"PSINS header row {len(head) + 1} has {len(fields)} "
                      f"fields, expected 6: {s!r}")
            head.append([_number(source, i + 1, f"header {len(head) + 1}", v) for v in fields])
            head[-1].append(i + 1)
        i += 1
    (_, _, _, t0, dt_ms, g, l2), (gx, gy, gz, ax, ay, az, l3) = head[1], head[2]
    if not dt_ms > 0.0:
        _fail(source, l2, f"sampling interval {dt_ms!r} ms must be > 0")
    if not 9.0 < g < 10.5:
        _fail(source, l2, f"gravity {g!r} m/s^2 is not plausible (9 to 10.5)")
    for v in (gx, gy, gz, ax, ay, az):
        if not v > 0.0:
            _fail(source, l3, f"LSB {v!r} must be > 0")
    return i, t0, dt_ms * 1e-3, g, (gx, gy, gz), (ax, ay, az)


def read_psins(path) -> ImuRecord:
    """Read a PSINS ``.imu`` text record (see the module docstring) -> ``ImuRecord``."""
    path = Path(path)
    source = str(path)
    try:
        lines = path.read_text(encoding="ascii").splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{source}: cannot read: {e}") from None
    start, t0, dt, g, glsb, alsb = _psins_header(source, lines)
    numbers = [(i + 1, s.split()) for i, s in enumerate(lines[start:], start)
               if s.strip() and not s.lstrip().startswith("%")]
    for line, fields in numbers:
        if len(fields) != 6:
            _fail(source, line, f"{len(fields)} fields, expected 6 increments")
    try:
        data = np.array([f for _, f in numbers], dtype=float)
    except ValueError:
        for line, fields in numbers:
            for j, v in enumerate(fields):
                _number(source, line, j + 1, v)
        raise  # pragma: no cover - one of the fields above must have failed
    if data.size == 0:
        raise InputError(f"{source}: no data rows after the PSINS header")
    bad = np.argwhere(~np.isfinite(data))
    if len(bad):
        r, c = bad[0]
        _fail(source, numbers[r][0], f"field {c + 1}: value {numbers[r][1][c]!r} is not finite")
    if len(data) < MIN_SAMPLES:
        raise InputError(f"{source}: {len(data)} samples; at least {MIN_SAMPLES} are needed")
    scale = np.array([*(v * ARCSEC for v in glsb), *(v * 1e-6 * g for v in alsb)])
    t = t0 + dt * np.arange(1, len(data) + 1)
    channels = {ch: data[:, col] * (scale[col] / dt) for ch, col in _PSINS_COLUMNS.items()}
    quant = {ch: float(scale[col]) for ch, col in _PSINS_COLUMNS.items()}
    return ImuRecord(source, t, dt, {c: channels[c] for c in CHANNELS}, quant,
                     first_line=numbers[0][0])


FORMATS = ("csv", "npz", "psins", "mat", "bag")
OLD_CSV_NOTE = ("the Allan CSV dialect (t_s, gx[...], dthx[...]) is deprecated: write the playback "
                "dialect of docs/playback.md (t[s], gyro_x[deg/s], dtheta_x[rad], accel_x[g], ...)")


def is_old_csv(path) -> bool:
    """A CSV whose first non-comment row names the time column ``t_s`` (the old Allan dialect)."""
    try:
        with open(path, encoding="utf-8") as f:
            for line in f:
                s = line.strip()
                if s and not s.startswith("#"):
                    return "t_s" in [c.strip() for c in s.split(",")]
    except (OSError, UnicodeDecodeError):
        return False
    return False


def from_record(rec: "playback_records.Record") -> ImuRecord:
    """A playback Record as an ``ImuRecord``: body axes by the format's default axis map, mean
    rates over each interval from the increments where the record has them (else the rate
    samples), uniform sampling checked; a PSINS record's LSBs as the quantization."""
    try:
        body = playback_records.to_body(rec)
    except playback_records.RecordError as e:
        raise InputError(str(e)) from None
    first = int(body.lines[1]) if len(body.lines) > 1 else 1
    if body.incr is not None:
        t = body.t[1:]
        dt = _check_times(body.source, t, first)
        values = body.incr[1:] / dt
    else:
        t = body.t
        first = int(body.lines[0])
        dt = _check_times(body.source, t, first)
        values = body.rate
    quant = {}
    lsb = body.meta.get("lsb") if rec.format == "psins" else None
    if lsb is not None:
        perm, _ = playback_records.parse_axis_map(rec.default_axes)
        for i, ch in enumerate(CHANNELS):
            quant[ch] = float(lsb[perm[i % 3] + (3 if i >= 3 else 0)])
    return ImuRecord(body.source, np.asarray(t, float), dt,
                     {c: values[:, i].copy() for i, c in enumerate(CHANNELS)}, quant, first_line=first)


def read_record(path, fmt: str | None = None, topic: str = "auto", stamp: str = "header",
                notes: list | None = None) -> ImuRecord:
    """Read ``path`` as ``fmt`` (one of :data:`FORMATS`; default: by the suffix, a rosbag2
    directory as a bag) with the playback readers; an old-dialect Allan CSV with
    :func:`read_csv` (its deprecation note appended to ``notes``)."""
    path = Path(path)
    if fmt not in (None, *FORMATS):
        raise InputError(f"unknown record format {fmt!r} ({', '.join(FORMATS)})")
    if fmt in (None, "csv") and (fmt == "csv" or path.suffix.lower() == ".csv") and is_old_csv(path):
        if notes is not None:
            notes.append(f"{path}: {OLD_CSV_NOTE}")
        return read_csv(path)
    try:
        rec = playback_records.read_record(path, fmt or "auto", topic=topic, stamp=stamp)
    except playback_records.RecordError as e:
        raise InputError(str(e)) from None
    out = from_record(rec)
    held = (rec.meta or {}).get("channels") if isinstance(rec.meta, dict) else None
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
