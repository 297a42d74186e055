"""PSINS records (docs/playback.md): the ``.imu`` text format and the MATLAB ``.mat`` record.

* ``.imu``  three header rows (initial attitude and velocity; position, start time, interval, g;
  the LSBs), then integer increments in LSB;
* ``.mat``  the variable ``mimu`` (dtheta, dv, t per row; MATLAB 5 format), with the reference
  height of ``fogavp`` as an altitude-aid column when present.

Both are in PSINS axes (x right, y forward, z up), so their records default to the axis map
``y,z,x``. ``.mat`` files are read by :mod:`sins_core.record_mat` (not scipy.io.loadmat, whose
compiled reader crashes the process on some corrupt files).
"""
from __future__ import annotations

import math
import re

import numpy as np

from .record_guard import NUMERIC_KINDS, decode_text, parse_number
from .record_mat import MatValue, load_mat
from .record_type import Record, RecordError, check_nodes, fail
from .units import RAD_PER_ARCSEC

#: bounds of the PSINS sampling interval [ms]: outside them the node times lose their meaning
#: (1e-300 ms adds nothing to t0; 1e308 ms overflows)
INTERVAL_MS_RANGE = (1e-6, 1e9)
_COUNT = re.compile(r"[+-]?[0-9]+\Z")
_ROW = re.compile(r"[+-]?[0-9]+(?:[ \t]+[+-]?[0-9]+){5}\Z")  # a data row of six counts, checked at once


_NAMES = ["dtheta_x", "dtheta_y", "dtheta_z", "dv_x", "dv_y", "dv_z"]
#: the columns of a PSINS MATLAB record's reference ``fogavp`` (PSINS conventions, radians, m/s, m, s)
FOGAVP_COLUMNS = ("pitch", "roll", "yaw", "ve", "vn", "vu", "lat", "lon", "h", "t")


def read_psins(path) -> Record:
    """PSINS ``.imu`` text (docs/playback.md): comment lines ``%``, three header rows, then rows
    of six increments in LSB (x right, y forward, z up). Node times t0 + k * interval (k = 0:
    the start, a node added without data), the row k ends at t0 + (k + 1) * interval."""
    source = str(path)
    head, rows, lines = [], [], []
    with open(path, "rb") as f:
        text = decode_text(f.read(), source)
    for lineno, line in enumerate(re.split(r"\r\n|\r|\n", text), start=1):
        s = line.strip()
        if not s or s.startswith("%"):
            continue
        parts = s.split()
        if len(head) < 3:
            if len(parts) != 6:
                fail(source, lineno, f"header row {len(head) + 1} has {len(parts)} fields, "
                      "expected 6")
            try:
                vals = [parse_number(p) for p in parts]
            except ValueError:
                fail(source, lineno, f"header row {len(head) + 1}: not numbers: {s!r}")
            if not all(map(math.isfinite, vals)):
                fail(source, lineno, f"header row {len(head) + 1} holds a non-finite value")
            head.append((lineno, vals))
            continue
        if len(parts) != 6:
            fail(source, lineno, f"{len(parts)} fields, expected 6 increments")
        for c, p in enumerate(parts if not _ROW.match(s) else ()):
            if p.lower().lstrip("+-") in ("nan", "inf", "infinity"):
                fail(source, lineno, f"value {p!r} is not finite (NaN or inf)", _NAMES[c])
            if not _COUNT.match(p):
                fail(source, lineno, f"{p!r} is not an integer count (PSINS increments are whole LSBs "
                     "in ASCII digits)", _NAMES[c])
        rows.append(parts)
        lines.append(lineno)
    if len(head) < 3:
        raise RecordError(f"{source}: {len(head)} of the 3 PSINS header rows found")
    (_, att), (l2, pos), (l3, lsb) = head
    lat, lon, h0, t0, dt_ms, g = pos
    if not INTERVAL_MS_RANGE[0] <= dt_ms <= INTERVAL_MS_RANGE[1]:
        fail(source, l2, f"sampling interval {dt_ms!r} ms must be between {INTERVAL_MS_RANGE[0]:g} and "
             f"{INTERVAL_MS_RANGE[1]:g} ms")
    if not g > 0:
        fail(source, l2, f"g = {g!r} m/s^2 must be > 0")
    if not all(x > 0 for x in lsb):
        fail(source, l3, f"LSBs must be > 0, got {lsb}")
    counts = np.array(rows, dtype=float) if rows else np.empty((0, 6))
    scale = np.array([lsb[0] * RAD_PER_ARCSEC, lsb[1] * RAD_PER_ARCSEC, lsb[2] * RAD_PER_ARCSEC,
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
        m = load_mat(path, source)
    except OSError as e:
        raise RecordError(f"{source}: not a readable MATLAB file ({e})") from None
    if variable not in m:
        raise RecordError(f"{source}: no variable {variable!r} (variables: "
                          f"{', '.join(k for k in m if not k.startswith('__'))})")
    a = _numeric(m[variable], source, variable)
    if a.ndim != 2 or a.shape[1] != 7:
        raise RecordError(f"{source}: {variable} has shape {a.shape}, expected (n, 7)")
    rec = Record(source, "mat", a[:, 6].copy(), np.arange(1, len(a) + 1), incr=a[:, :6].copy(),
                 default_axes="y,z,x")
    rec.notes.append(f"{variable}: row numbers count from 1; the first row's increments belong to "
                     "the interval before the first time stamp and are not used")
    if "fogavp" in m:
        ref = _numeric(m["fogavp"], source, "fogavp")
        if ref.ndim == 2 and ref.shape[1] == 10 and len(ref) >= 2:
            rec.columns["alt_aid_m"] = np.interp(rec.t, ref[:, 9], ref[:, 8])
            rec.notes.append("alt_aid_m: fogavp reference height, linearly interpolated")
            rec.meta["reference"] = "fogavp"
    for k in ("eb0", "db0", "mu0"):
        if k in m:
            rec.meta[k] = _numeric(m[k], source, k).ravel().tolist()
    return check_nodes(rec)


def _numeric(value, source, name) -> np.ndarray:
    """A MATLAB variable as a float array; a string, cell or struct is refused by name."""
    if isinstance(value, MatValue):
        raise RecordError(f"{source}: {name} is {value.what}, expected a real numeric matrix")
    a = np.asarray(value)
    if a.dtype.kind not in NUMERIC_KINDS:
        what = {"U": "a string", "S": "a string", "O": "a cell array", "V": "a struct", "c": "complex"}.get(
            a.dtype.kind, f"of type {a.dtype.str}")
        raise RecordError(f"{source}: {name} is {what}, expected a real numeric matrix")
    return a.astype(float)


def read_psins_reference(path) -> dict:
    """``fogavp`` of a PSINS MATLAB record: ``{column: array}`` of :data:`FOGAVP_COLUMNS`."""
    m = load_mat(path, str(path))
    if "fogavp" not in m:
        raise RecordError(f"{path}: no variable 'fogavp'")
    ref = _numeric(m["fogavp"], str(path), "fogavp")
    if ref.ndim != 2 or ref.shape[1] != 10:
        raise RecordError(f"{path}: fogavp has shape {ref.shape}, expected (n, 10)")
    return {k: ref[:, i].copy() for i, k in enumerate(FOGAVP_COLUMNS)}

