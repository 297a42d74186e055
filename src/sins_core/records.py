"""Recorded IMU data: readers, checks, axis mapping and conservative resampling (NumPy, no FMI).

Used by the ImuPlayback FMU (src/imu_fmu/playback_slave.py) and the recorder
(sins_fmu/record.py); the formats are specified in docs/playback.md.

A record is a sequence of *nodes* (time stamps, strictly increasing) with, per node, the rates
(gyro rad/s, accelerometer m/s^2) and/or the increments over the interval that *ends* at the
node (rad, m/s), in the sensor's axes, SI. The increment of the first node belongs to the time
before the record and is not used. Formats (``read_record`` picks one by the file extension):

* ``.csv``  our documented CSV (``#`` comment / ``# key = value`` lines, one header row
  ``t[s],gyro_x[rad/s],...`` with units, then one row per node);
* ``.npz``  the binary form of the same content (NumPy, no pickles), written by the recorder;
* ``.imu``  the PSINS text format (three header rows, integer increments in LSB);
* ``.mat``  the PSINS MATLAB record ``mimu`` (dtheta, dv, t per row; scipy.io.loadmat), with the
  reference height of ``fogavp`` as an altitude-aid column when present.

Every defect raises :class:`RecordError` (a ValueError) naming the file, the line (data row of a
text file, or row index of a binary array) and the column: unknown columns or units, a wrong
number of fields, a non-number, NaN or infinity, a duplicated or decreasing time stamp, fewer than
``MIN_NODES`` nodes.

Resampling (:class:`Resampler`): the record is seen through two interpolants per channel:
* the cumulative integral C(t) (C = 0 at the first node; from the increments when the record has
  them, else from the rates by the cubic corrected trapezoid), a cubic Hermite through C at every
  node with slope = the rate at the node ("cubic"), or piecewise linear ("linear"). The increment
  over [a, b] is C(b) - C(a): it passes through every node, so increments keep their integral
  exactly (up to rounding) for any communication step -- conservative resampling;
* the rate r(t): cubic Hermite through the node rates with slopes from the three-point derivative
  ("cubic", error O(dt^3) for rate records, O(dt^2) when the node rates are estimated from
  increments by the three-point formula), or piecewise linear ("linear", O(dt^2)).
When a communication point falls on a node (within 1e-9 of the node spacing), the recorded values
are used as they are: the rate of that node, and the increment of a node when a step spans
exactly one node interval, so a record replayed at its own step is reproduced bit for bit.
"""
from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

MIN_NODES = 4
ARCSEC = math.pi / (180.0 * 3600.0)
G_STANDARD = 9.80665
SNAP = 1e-9  # communication point on a node: |t - t_j| <= SNAP * node spacing

FORMATS = ("auto", "csv", "npz", "psins", "mat")
KINDS = ("auto", "rate", "increment")
INTERPOLATIONS = ("cubic", "linear")
_EXT = {".csv": "csv", ".npz": "npz", ".imu": "psins", ".mat": "mat"}
_DEG = math.pi / 180.0

#: unit name -> factor to SI, per quantity
UNITS = {
    "gyro_rate": {"rad/s": 1.0, "deg/s": _DEG, "deg/h": _DEG / 3600.0},
    "gyro_increment": {"rad": 1.0, "deg": _DEG, "arcsec": ARCSEC},
    "accel_rate": {"m/s2": 1.0, "m/s^2": 1.0, "g": G_STANDARD},
    "accel_increment": {"m/s": 1.0},
}
#: CSV channel columns: name -> (sensor, quantity, axis index)
CHANNELS = {}
for _i, _a in enumerate("xyz"):
    CHANNELS[f"gyro_{_a}"] = ("gyro", "rate", _i)
    CHANNELS[f"accel_{_a}"] = ("accel", "rate", _i)
    CHANNELS[f"dtheta_{_a}"] = ("gyro", "increment", _i)
    CHANNELS[f"dv_{_a}"] = ("accel", "increment", _i)
    CHANNELS[f"g_{_a}"] = ("gyro", None, _i)   # quantity from the header line "# kind = ..."
    CHANNELS[f"a_{_a}"] = ("accel", None, _i)  # or the kind parameter
TIME_COLUMNS = ("t", "time")
AUX_COLUMNS = ("alt_aid",)  # [m]
TRUTH_PREFIX = "truth_"     # truth_<Trajectory output name>, SI unit of the name


class RecordError(ValueError):
    """A record that cannot be used; the message names the file, the line and the column."""


@dataclass
class Record:
    """Nodes of a record in the sensor's axes, SI (see the module docstring).

    ``rate`` / ``incr``: (n, 6) arrays (gyro x y z, accel x y z) or None; ``columns``: extra node
    columns (``alt_aid_m``, ``truth_*``); ``lines``: file line (text) or row index (binary) of
    each node, for messages (0: a node added by the reader, e.g. the PSINS start time).
    """

    source: str
    format: str
    t: np.ndarray
    lines: np.ndarray
    rate: np.ndarray | None = None
    incr: np.ndarray | None = None
    columns: dict = field(default_factory=dict)
    default_axes: str = "x,y,z"
    meta: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    @property
    def kind(self) -> str:
        return "both" if self.rate is not None and self.incr is not None else (
            "rate" if self.rate is not None else "increment")

    @property
    def median_step(self) -> float:
        return float(np.median(np.diff(self.t)))

    def where(self, j: int) -> str:
        line = int(self.lines[j])
        return f"{self.source}: line {line}" if line > 0 else f"{self.source}: (start node)"


def _v(x) -> str:
    """A value for a message (plain repr, no numpy wrapper)."""
    return repr(float(x))


def _fail(source, line, msg, column=None):
    where = f"{source}: line {line}" + (f", column {column!r}" if column else "")
    raise RecordError(f"{where}: {msg}")


# --------------------------------------------------------------------------------------------
# checks common to all formats


def check_nodes(rec: Record) -> Record:
    """Strictly increasing finite times, finite values, at least MIN_NODES nodes."""
    n = len(rec.t)
    if n < MIN_NODES:
        raise RecordError(f"{rec.source}: too short: {n} sample(s), at least {MIN_NODES} are "
                          "needed")
    t = rec.t
    bad = np.flatnonzero(~np.isfinite(t))
    if len(bad):
        _fail(rec.source, rec.lines[bad[0]], f"time stamp {_v(t[bad[0]])} is not finite", "t")
    d = np.diff(t)
    bad = np.flatnonzero(~(d > 0))
    if len(bad):
        j = bad[0] + 1
        what = "duplicated" if d[bad[0]] == 0 else "decreasing (non-monotonic)"
        _fail(rec.source, rec.lines[j], f"time stamp {_v(t[j])} s is {what}: the previous one "
              f"({rec.where(j - 1).split(': ', 1)[1]}) is {_v(t[j - 1])} s", "t")
    names = ["gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"]
    for label, arr in (("rate", rec.rate), ("increment", rec.incr)):
        if arr is None:
            continue
        bad = np.argwhere(~np.isfinite(arr))
        if len(bad):
            j, c = bad[0]
            _fail(rec.source, rec.lines[j], f"{label} {_v(arr[j, c])} is not finite (NaN or inf)",
                  names[c])
    for name, col in rec.columns.items():
        bad = np.flatnonzero(~np.isfinite(col))
        if len(bad):
            _fail(rec.source, rec.lines[bad[0]], f"value {_v(col[bad[0]])} is not finite", name)
    return rec


# --------------------------------------------------------------------------------------------
# CSV


def _csv_unit(source, name, unit, sensor, quantity, override, line=1):
    table = UNITS[f"{sensor}_{quantity}"]
    if unit is None:
        if override in (None, "", "auto"):
            _fail(source, line, f"column {name!r} has no unit: write {name}[unit] or set the "
                  f"{sensor}_unit parameter (one of {', '.join(table)})", name)
        unit = override
    elif override not in (None, "", "auto") and override != unit:
        _fail(source, line, f"the header declares unit {unit!r} but the {sensor}_unit parameter "
              f"says {override!r}", name)
    if unit not in table:
        _fail(source, line, f"unit {unit!r} is not a {sensor} {quantity} unit (accepted: "
              f"{', '.join(table)})", name)
    return table[unit]


def read_csv(path, kind: str = "auto", gyro_unit: str = "auto", accel_unit: str = "auto") -> Record:
    """Read our CSV format (docs/playback.md)."""
    source = str(path)
    meta, header, header_line, rows = {}, None, 0, []
    with open(path, newline="", encoding="utf-8") as f:
        for lineno, line in enumerate(f, start=1):
            s = line.strip()
            if not s:
                continue
            if s.startswith("#"):
                body = s[1:].strip()
                if "=" in body and header is None:
                    k, _, v = body.partition("=")
                    meta[k.strip()] = v.strip()
                continue
            if header is None:
                header, header_line = next(csv.reader([s])), lineno
                continue
            rows.append((lineno, s))
    if header is None:
        raise RecordError(f"{source}: no header row (expected e.g. t[s],gyro_x[rad/s],...)")
    file_kind = meta.get("kind", "auto")
    if file_kind not in KINDS:
        _fail(source, header_line, f"'# kind = {file_kind}' must be rate or increment")
    if kind not in KINDS:
        raise RecordError(f"kind = {kind!r} must be one of {', '.join(KINDS)}")
    if "auto" not in (file_kind, kind) and file_kind != kind:
        _fail(source, header_line, f"the header says kind = {file_kind} but the kind parameter "
              f"says {kind}")
    generic_kind = kind if kind != "auto" else file_kind
    tcol, chans, aux = None, {}, {}
    for i, raw in enumerate(header):
        name, _, rest = raw.strip().partition("[")
        name = name.strip()
        unit = rest[:-1].strip() if rest.endswith("]") else None
        if rest and not rest.endswith("]"):
            _fail(source, header_line, f"column {raw!r}: unit must be written name[unit]")
        if name in TIME_COLUMNS:
            if tcol is not None:
                _fail(source, header_line, "two time columns", name)
            if unit not in (None, "s"):
                _fail(source, header_line, f"time unit {unit!r} must be s", name)
            tcol = i
        elif name in CHANNELS:
            sensor, quantity, axis = CHANNELS[name]
            if quantity is None:
                if generic_kind == "auto":
                    _fail(source, header_line, f"column {name!r} does not say whether it holds "
                          "rates or increments: add '# kind = rate' (or increment) before the "
                          "header, or set the kind parameter", name)
                quantity = generic_kind
            key = (quantity, sensor, axis)
            if key in chans:
                _fail(source, header_line, f"channel {sensor} {quantity} {'xyz'[axis]} appears "
                      "twice", name)
            factor = _csv_unit(source, name, unit, sensor, quantity,
                               gyro_unit if sensor == "gyro" else accel_unit, header_line)
            chans[key] = (i, factor)
        elif name in AUX_COLUMNS or name.startswith(TRUTH_PREFIX):
            if unit not in (None, "m", "rad", "1", "m/s", "rad/s", "m/s2"):
                _fail(source, header_line, f"unit {unit!r} of column {name!r}: SI units only", name)
            key = "alt_aid_m" if name == "alt_aid" else name
            if key in aux:
                _fail(source, header_line, "column appears twice", name)
            aux[key] = i
        else:
            _fail(source, header_line, f"unknown column {name!r} (known: t, "
                  f"{', '.join(CHANNELS)}, alt_aid, truth_*)", name)
    if tcol is None:
        _fail(source, header_line, "no time column t[s]")
    quantities = {}
    for q in ("rate", "increment"):
        got = {(s, a) for (qq, s, a) in chans if qq == q}
        if got and len(got) != 6:
            missing = [f"{s}_{'xyz'[a]}" for s in ("gyro", "accel") for a in range(3)
                       if (s, a) not in got]
            _fail(source, header_line, f"{q} channels incomplete: missing {', '.join(missing)}")
        if got:
            quantities[q] = [chans[(q, s, a)] for s in ("gyro", "accel") for a in range(3)]
    if not quantities:
        _fail(source, header_line, "no gyro/accelerometer channels")
    ncol = len(header)
    data = np.empty((len(rows), ncol))
    lines = np.empty(len(rows), dtype=np.int64)
    for k, (lineno, s) in enumerate(rows):
        fields = s.split(",")
        if len(fields) != ncol:
            _fail(source, lineno, f"{len(fields)} fields, the header has {ncol}")
        for i, x in enumerate(fields):
            try:
                v = float(x)
            except ValueError:
                _fail(source, lineno, f"{x.strip()!r} is not a number", header[i].strip())
            if not math.isfinite(v):
                _fail(source, lineno, f"value {x.strip()!r} is not finite (NaN or inf)",
                      header[i].strip())
            data[k, i] = v
        lines[k] = lineno
    rec = Record(source, "csv", data[:, tcol].copy(), lines)
    for q, cols in quantities.items():
        arr = np.stack([data[:, i] * f if f != 1.0 else data[:, i] for i, f in cols], axis=1)
        if q == "rate":
            rec.rate = arr
        else:
            rec.incr = arr
    rec.columns = {k: data[:, i].copy() for k, i in aux.items()}
    rec.default_axes = meta.get("axes", "x,y,z")
    rec.meta = meta
    return check_nodes(rec)


def write_csv(path, t, rate=None, incr=None, columns=None, meta=None) -> Path:
    """Write a record in our CSV format (SI, body axes, floats with repr: exact round trip)."""
    path = Path(path)
    head = ["t[s]"]
    blocks = [np.asarray(t, float)[:, None]]
    if rate is not None:
        head += [f"gyro_{a}[rad/s]" for a in "xyz"] + [f"accel_{a}[m/s2]" for a in "xyz"]
        blocks.append(np.asarray(rate, float))
    if incr is not None:
        head += [f"dtheta_{a}[rad]" for a in "xyz"] + [f"dv_{a}[m/s]" for a in "xyz"]
        blocks.append(np.asarray(incr, float))
    for name, col in (columns or {}).items():
        unit = name.rsplit("_", 1)[-1]
        unit = {"m": "m", "rad": "rad", "mps": "m/s", "radps": "rad/s", "mps2": "m/s2"}.get(unit, "1")
        head.append(("alt_aid" if name == "alt_aid_m" else name) + f"[{unit}]")
        blocks.append(np.asarray(col, float)[:, None])
    data = np.hstack(blocks)
    tmp = path.with_name("." + path.name + ".part")
    with open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write("# sins-fmu IMU record (docs/playback.md)\n")
        for k, v in (meta or {}).items():
            f.write(f"# {k} = {v}\n")
        f.write(",".join(head) + "\n")
        for row in data.tolist():
            f.write(",".join(map(repr, row)) + "\n")
    os.replace(tmp, path)
    return path


# --------------------------------------------------------------------------------------------
# npz


def write_npz(path, t, rate=None, incr=None, columns=None, meta=None) -> Path:
    """The binary form: arrays ``t_s``, ``rate`` (n, 6: rad/s, m/s^2), ``incr`` (n, 6: rad, m/s),
    one array per extra column, and ``meta`` (a JSON text)."""
    path = Path(path)
    arrays = {"t_s": np.asarray(t, float), "meta": np.array(json.dumps(meta or {}))}
    if rate is not None:
        arrays["rate"] = np.asarray(rate, float)
    if incr is not None:
        arrays["incr"] = np.asarray(incr, float)
    for name, col in (columns or {}).items():
        arrays["col_" + name] = np.asarray(col, float)
    tmp = path.with_name("." + path.stem + ".part.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)
    return path


def read_npz(path) -> Record:
    source = str(path)
    try:
        z = np.load(path, allow_pickle=False)
    except Exception as e:
        raise RecordError(f"{source}: not a readable .npz file ({e})") from None
    with z:
        if "t_s" not in z.files:
            raise RecordError(f"{source}: no array 't_s' (arrays: {', '.join(z.files)})")
        t = np.asarray(z["t_s"], float)
        n = len(t)
        meta = json.loads(str(z["meta"])) if "meta" in z.files else {}
        rec = Record(source, "npz", t, np.arange(1, n + 1), meta=meta)
        for key in ("rate", "incr"):
            if key in z.files:
                a = np.asarray(z[key], float)
                if a.shape != (n, 6):
                    raise RecordError(f"{source}: array {key!r} has shape {a.shape}, expected "
                                      f"({n}, 6)")
                setattr(rec, key, a)
        if rec.rate is None and rec.incr is None:
            raise RecordError(f"{source}: neither 'rate' nor 'incr' array")
        for k in z.files:
            if k.startswith("col_"):
                a = np.asarray(z[k], float)
                if a.shape != (n,):
                    raise RecordError(f"{source}: array {k!r} has shape {a.shape}, expected ({n},)")
                rec.columns[k[4:]] = a
    rec.default_axes = meta.get("axes", "x,y,z")
    rec.notes.append("npz lines are row numbers (1 = first row)")
    return check_nodes(rec)


# --------------------------------------------------------------------------------------------
# PSINS text and MATLAB records


def read_psins(path) -> Record:
    """PSINS ``.imu`` text (docs/playback.md): comment lines ``%``, three header rows, then rows
    of six increments in LSB (x right, y forward, z up). Node times t0 + k * interval (k = 0:
    the start, a node added without data), the row k ends at t0 + (k + 1) * interval."""
    source = str(path)
    head, rows, lines = [], [], []
    with open(path, encoding="utf-8", errors="replace") as f:
        for lineno, line in enumerate(f, start=1):
            s = line.strip()
            if not s or s.startswith("%"):
                continue
            parts = s.split()
            if len(head) < 3:
                if len(parts) != 6:
                    _fail(source, lineno, f"header row {len(head) + 1} has {len(parts)} fields, "
                          "expected 6")
                try:
                    vals = [float(p) for p in parts]
                except ValueError:
                    _fail(source, lineno, f"header row {len(head) + 1}: not numbers: {s!r}")
                if not all(map(math.isfinite, vals)):
                    _fail(source, lineno, f"header row {len(head) + 1} holds a non-finite value")
                head.append((lineno, vals))
                continue
            if len(parts) != 6:
                _fail(source, lineno, f"{len(parts)} fields, expected 6 increments")
            rows.append(parts)
            lines.append(lineno)
    if len(head) < 3:
        raise RecordError(f"{source}: {len(head)} of the 3 PSINS header rows found")
    (_, att), (l2, pos), (l3, lsb) = head
    lat, lon, h0, t0, dt_ms, g = pos
    if not dt_ms > 0:
        _fail(source, l2, f"sampling interval {dt_ms!r} ms must be > 0")
    if not g > 0:
        _fail(source, l2, f"g = {g!r} m/s^2 must be > 0")
    if not all(x > 0 for x in lsb):
        _fail(source, l3, f"LSBs must be > 0, got {lsb}")
    names = ["dtheta_x", "dtheta_y", "dtheta_z", "dv_x", "dv_y", "dv_z"]
    try:
        counts = np.array(rows, dtype=float) if rows else np.empty((0, 6))
    except ValueError:
        for parts, lineno in zip(rows, lines):
            for c, p in enumerate(parts):
                try:
                    float(p)
                except ValueError:
                    _fail(source, lineno, f"{p!r} is not a number", names[c])
    bad = np.argwhere(~np.isfinite(counts))
    if len(bad):
        j, c = bad[0]
        _fail(source, lines[j], f"value {rows[j][c]!r} is not finite (NaN or inf)", names[c])
    scale = np.array([lsb[0] * ARCSEC, lsb[1] * ARCSEC, lsb[2] * ARCSEC,
                      lsb[3] * 1e-6 * g, lsb[4] * 1e-6 * g, lsb[5] * 1e-6 * g])
    n = len(rows)
    dt = dt_ms * 1e-3
    incr = np.vstack((np.zeros((1, 6)), counts * scale))
    t = t0 + dt * np.arange(n + 1)
    rec = Record(source, "psins", t, np.concatenate(([0], lines)).astype(np.int64), incr=incr,
                 default_axes="y,z,x")
    rec.meta = {"pitch0_deg": att[0], "roll0_deg": att[1], "yaw0_deg": att[2], "ve0_mps": att[3],
                "vn0_mps": att[4], "vu0_mps": att[5], "lat0_deg": lat, "lon0_deg": lon,
                "h0_m": h0, "t0_s": t0, "interval_s": dt, "g_mps2": g,
                "lsb": list(scale)}
    rec.notes.append(f"PSINS increments in LSB x {list(lsb)} (arcsec, ug*s with g = {g})")
    return check_nodes(rec)


def read_mat(path, variable: str = "mimu") -> Record:
    """PSINS MATLAB record: ``mimu`` (n, 7) = dtheta x y z [rad], dv x y z [m/s] over the interval
    ending at t [s] (column 7); x right, y forward, z up. If ``fogavp`` (reference pitch, roll,
    yaw, VE, VN, VU, lat, lon, height, t) is present, its height, linearly interpolated to the
    node times (held before its first sample), is the ``alt_aid_m`` column."""
    source = str(path)
    try:
        from scipy.io import loadmat

        m = loadmat(str(path))
    except Exception as e:
        raise RecordError(f"{source}: not a readable MATLAB file ({e})") from None
    if variable not in m:
        raise RecordError(f"{source}: no variable {variable!r} (variables: "
                          f"{', '.join(k for k in m if not k.startswith('__'))})")
    a = np.asarray(m[variable], dtype=float)
    if a.ndim != 2 or a.shape[1] != 7:
        raise RecordError(f"{source}: {variable} has shape {a.shape}, expected (n, 7)")
    rec = Record(source, "mat", a[:, 6].copy(), np.arange(1, len(a) + 1), incr=a[:, :6].copy(),
                 default_axes="y,z,x")
    rec.notes.append(f"{variable}: row numbers count from 1; the first row's increments belong to "
                     "the interval before the first time stamp and are not used")
    if "fogavp" in m:
        ref = np.asarray(m["fogavp"], dtype=float)
        if ref.ndim == 2 and ref.shape[1] == 10 and len(ref) >= 2:
            rec.columns["alt_aid_m"] = np.interp(rec.t, ref[:, 9], ref[:, 8])
            rec.notes.append("alt_aid_m: fogavp reference height, linearly interpolated")
            rec.meta["reference"] = "fogavp"
    for k in ("eb0", "db0", "mu0"):
        if k in m:
            rec.meta[k] = np.asarray(m[k], float).ravel().tolist()
    return check_nodes(rec)


def read_psins_reference(path) -> dict:
    """``fogavp`` of a PSINS MATLAB record: dict of arrays (PSINS conventions, radians)."""
    from scipy.io import loadmat

    ref = np.asarray(loadmat(str(path))["fogavp"], float)
    keys = ("pitch", "roll", "yaw", "ve", "vn", "vu", "lat", "lon", "h", "t")
    return {k: ref[:, i].copy() for i, k in enumerate(keys)}


def read_record(path, format: str = "auto", kind: str = "auto", gyro_unit: str = "auto",
                accel_unit: str = "auto") -> Record:
    """Read any supported record; ``format`` ``auto`` = by extension."""
    path = Path(path)
    if format not in FORMATS:
        raise RecordError(f"format = {format!r} must be one of {', '.join(FORMATS)}")
    if format == "auto":
        format = _EXT.get(path.suffix.lower())
        if format is None:
            raise RecordError(f"{path}: unknown extension {path.suffix!r}; give the format "
                              f"({', '.join(FORMATS[1:])}) or use {', '.join(_EXT)}")
    if not path.is_file():
        raise RecordError(f"{path}: no such record file")
    if format == "csv":
        return read_csv(path, kind, gyro_unit, accel_unit)
    declared = {"npz": "SI (rad/s, m/s2, rad, m/s)", "psins": "the header's LSB",
                "mat": "rad and m/s"}[format]
    for what, v in (("gyro_unit", gyro_unit), ("accel_unit", accel_unit)):
        if v not in ("auto", ""):
            raise RecordError(f"{path}: {what} = {v!r}: the {format} format declares its units "
                              f"({declared}); leave {what} = auto")
    rec = {"npz": read_npz, "psins": read_psins, "mat": read_mat}[format](path)
    if kind not in ("auto", rec.kind) and not (rec.kind == "both"):
        raise RecordError(f"{path}: kind = {kind}, but the {format} record holds {rec.kind}s")
    return rec


# --------------------------------------------------------------------------------------------
# axes, bias, mounting


def parse_axis_map(text: str):
    """``"y,z,x"`` or ``"+y,+z,-x"``: body axis i = sign_i * sensor axis perm_i.
    Returns (perm, signs); must be a proper rotation (a permutation with det +1)."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 3:
        raise RecordError(f"axis_map = {text!r}: give three sensor axes, e.g. 'y,z,x' or '+y,+z,-x'")
    perm, signs = [], []
    for p in parts:
        sign = -1.0 if p.startswith("-") else 1.0
        a = p.lstrip("+-")
        if a not in ("x", "y", "z"):
            raise RecordError(f"axis_map = {text!r}: {p!r} is not [+-]x, y or z")
        perm.append("xyz".index(a))
        signs.append(sign)
    if sorted(perm) != [0, 1, 2]:
        raise RecordError(f"axis_map = {text!r}: every sensor axis must appear once")
    m = np.zeros((3, 3))
    for i, (j, s) in enumerate(zip(perm, signs)):
        m[i, j] = s
    if np.linalg.det(m) < 0:
        raise RecordError(f"axis_map = {text!r} is a reflection (left-handed); flip one sign")
    return perm, signs


def rotvec_matrix(v) -> np.ndarray:
    """Rotation matrix of the rotation vector v (Rodrigues): x_body = R x_mapped."""
    v = np.asarray(v, float)
    a = float(np.linalg.norm(v))
    if a == 0.0:
        return np.eye(3)
    k = v / a
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * kx + (1 - math.cos(a)) * kx @ kx


def to_body(rec: Record, axis_map: str = "auto", mount_rad=(0.0, 0.0, 0.0),
            gyro_bias=(0.0, 0.0, 0.0), accel_bias=(0.0, 0.0, 0.0)) -> Record:
    """The record in body axes: bias subtracted (sensor axes, SI; rates, and bias * interval from
    the increments), then the axis permutation, then the mounting rotation."""
    amap = rec.default_axes if axis_map in ("auto", "") else axis_map
    perm, signs = parse_axis_map(amap)
    bias = np.concatenate((np.asarray(gyro_bias, float), np.asarray(accel_bias, float)))
    idx = perm + [p + 3 for p in perm]
    sg = np.array(signs + signs)
    rot = rotvec_matrix(mount_rad)
    identity_rot = not np.any(np.asarray(mount_rad, float))
    out = replace(rec, notes=list(rec.notes), meta=dict(rec.meta), columns=dict(rec.columns))

    def conv(a, b):
        if a is None:
            return None
        if np.any(b):
            a = a - b
        a = a[:, idx] * sg if (idx != list(range(6)) or np.any(sg < 0)) else a
        if not identity_rot:
            a = np.hstack((a[:, :3] @ rot.T, a[:, 3:] @ rot.T))
        return a

    out.rate = conv(rec.rate, bias)
    if rec.incr is not None:
        dt = np.diff(rec.t, prepend=rec.t[0])[:, None]  # first row: not used
        out.incr = conv(rec.incr, bias * dt if np.any(bias) else bias)
    out.notes.append(f"body axes = sensor ({amap})" + ("" if identity_rot else
                     f", then mounting rotation {list(map(float, mount_rad))} rad")
                     + (f"; bias {bias.tolist()} subtracted (sensor axes)" if np.any(bias) else ""))
    return out


# --------------------------------------------------------------------------------------------
# resampling


def _node_derivative(t, y):
    """Three-point derivative of node values y (n, c) at the nodes (second order, any spacing;
    one-sided at the ends)."""
    w = np.diff(t)[:, None]
    m = np.diff(y, axis=0) / w          # mean slope on each interval
    return _from_interval_means(w, m)


def _from_interval_means(w, m):
    """Node values of a quantity whose interval means are m (n-1, c), widths w (n-1, 1):
    interior nodes weigh the neighbouring means by the opposite width (exact for a linear
    quantity, so second order); the ends are extrapolated linearly."""
    n = len(m) + 1
    out = np.empty((n, m.shape[1]))
    w1, w2 = w[:-1], w[1:]
    out[1:-1] = (w2 * m[:-1] + w1 * m[1:]) / (w1 + w2)
    out[0] = m[0] - (m[1] - m[0]) * w[0] / (w[0] + w[1])
    out[-1] = m[-1] + (m[-1] - m[-2]) * w[-1] / (w[-1] + w[-2])
    return out


class Resampler:
    """Rates at any time and increments over any interval from a (body-axes) record."""

    def __init__(self, rec: Record, interpolation: str = "cubic", max_gap_s: float = 0.0,
                 hold_at_end: bool = False):
        if interpolation not in INTERPOLATIONS:
            raise RecordError(f"interpolation = {interpolation!r} must be one of "
                              f"{', '.join(INTERPOLATIONS)}")
        self.rec, self.interp, self.hold = rec, interpolation, bool(hold_at_end)
        t = self.t = rec.t
        self.w = np.diff(t)
        self.dt = rec.median_step
        self.max_gap = float(max_gap_s) if max_gap_s > 0 else 1.5 * self.dt
        cubic = interpolation == "cubic"
        if rec.incr is not None:
            inc = rec.incr[1:]
            self.C = np.vstack((np.zeros((1, 6)), np.cumsum(inc, axis=0)))
            r = rec.rate if rec.rate is not None else _from_interval_means(self.w[:, None],
                                                                            inc / self.w[:, None])
        else:
            r = rec.rate
            w = self.w[:, None]
            piece = 0.5 * w * (r[:-1] + r[1:])
            if cubic:
                s = _node_derivative(t, r)
                piece = piece + w * w / 12.0 * (s[:-1] - s[1:])
            self.C = np.vstack((np.zeros((1, 6)), np.cumsum(piece, axis=0)))
        self.r = r
        self.s = _node_derivative(t, r) if cubic else None
        self.alt = rec.columns.get("alt_aid_m")
        self.gaps = np.flatnonzero(self.w > self.max_gap)

    # -- description ---------------------------------------------------------------------
    def describe(self, h: float) -> str:
        rec = self.rec
        if h is None:
            how = "resampling decided at the first step"
        elif abs(h / self.dt - 1.0) <= 1e-9:
            how = "the record's step equals the communication step: recorded values pass through"
        else:
            how = (f"resampled from {self.dt:g} s to {h:g} s: increments conservatively "
                   f"(C(t) {self.interp} Hermite through every node, integral kept), rates by "
                   f"{self.interp} interpolation")
        src = {"both": "rates and increments", "rate": "rates (increments integrated)",
               "increment": "increments (node rates by the three-point derivative)"}[rec.kind]
        return (f"{rec.source} ({rec.format}, {len(rec.t)} nodes, {rec.t[0]:g} .. {rec.t[-1]:g} s,"
                f" {src}); {how}; gaps > {self.max_gap:g} s are errors; "
                + ("holds the last values past the end" if self.hold else "no data past the end")
                + ("; " + "; ".join(rec.notes) if rec.notes else ""))

    # -- checks --------------------------------------------------------------------------
    def check_span(self, a: float, b: float) -> None:
        """RecordError unless [a, b] (record time) is covered without a gap."""
        t = self.t
        tol = SNAP * self.dt
        if a < t[0] - tol:
            raise RecordError(f"{self.rec.where(0)}: the record starts at {_v(t[0])} s, after the "
                              f"requested time {_v(a)} s (check time_offset_s)")
        if b > t[-1] + tol and not self.hold:
            raise RecordError(f"{self.rec.where(len(t) - 1)}: the record ends at {_v(t[-1])} s; "
                              f"data up to {_v(b)} s was requested (set hold_at_end = true to hold "
                              "the last values, or stop earlier)")
        if len(self.gaps):
            lo = np.searchsorted(t, a, "right") - 1
            hi = np.searchsorted(t, b, "left")
            g = self.gaps[(self.gaps >= lo - 0) & (self.gaps < hi)]
            if len(g):
                j = int(g[0])
                raise RecordError(f"{self.rec.where(j + 1)}: gap of {_v(self.w[j])} s between "
                                  f"t = {_v(t[j])} s ({self.rec.where(j).split(': ', 1)[1]}) and "
                                  f"{_v(t[j + 1])} s, longer than max_gap_s = {self.max_gap:.6g} s")

    # -- evaluation ----------------------------------------------------------------------
    def _locate(self, tau):
        t = self.t
        j = np.clip(np.searchsorted(t, tau, "right") - 1, 0, len(t) - 2)
        u = (tau - t[j]) / self.w[j]
        tol = SNAP
        node = np.full(len(tau), -1)
        lo = np.abs(u) <= tol
        hi = np.abs(u - 1.0) <= tol
        node[lo] = j[lo]
        node[hi] = j[hi] + 1
        return j, u, node

    def _past_end(self, tau):
        return tau > self.t[-1] + SNAP * self.dt

    def _hermite(self, j, u, y, dy):
        w = self.w[j][:, None]
        u = u[:, None]
        u2, u3 = u * u, u * u * u
        h00, h10 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u
        h01, h11 = -2 * u3 + 3 * u2, u3 - u2
        return h00 * y[j] + h10 * w * dy[j] + h01 * y[j + 1] + h11 * w * dy[j + 1]

    def _linear(self, j, u, y):
        u = u[:, None]
        return (1 - u) * y[j] + u * y[j + 1]

    def rates(self, tau):
        """(n, 6) rates at record times tau (within the record)."""
        tau = np.asarray(tau, float)
        j, u, node = self._locate(tau)
        out = self._hermite(j, u, self.r, self.s) if self.s is not None else self._linear(j, u, self.r)
        on = node >= 0
        out[on] = self.r[node[on]]
        if self.hold:
            past = self._past_end(tau)
            out[past] = self.r[-1]
        return out

    def cumulative(self, tau):
        """(n, 6) cumulative integrals C at record times tau (C = 0 at the first node)."""
        tau = np.asarray(tau, float)
        j, u, node = self._locate(tau)
        out = self._hermite(j, u, self.C, self.r) if self.s is not None else self._linear(j, u, self.C)
        on = node >= 0
        out[on] = self.C[node[on]]
        if self.hold:
            past = self._past_end(tau)
            out[past] = self.C[-1] + (tau[past] - self.t[-1])[:, None] * self.r[-1]
        return out, node

    def increments(self, a, b):
        """(n, 6) increments over [a_k, b_k] (record times): C(b) - C(a); the recorded increment
        itself when [a, b] is exactly one node interval of an increment record."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        ca, na = self.cumulative(a)
        cb, nb = self.cumulative(b)
        out = cb - ca
        if self.rec.incr is not None:
            one = (na >= 0) & (nb == na + 1)
            out[one] = self.rec.incr[nb[one]]
        return out

    def alt_aid(self, tau):
        if self.alt is None:
            return None
        tau = np.asarray(tau, float)
        j, u, node = self._locate(tau)
        out = (1 - u) * self.alt[j] + u * self.alt[j + 1]
        on = node >= 0
        out[on] = self.alt[node[on]]
        if self.hold:
            out[self._past_end(tau)] = self.alt[-1]
        return out
