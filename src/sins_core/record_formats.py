"""Our record formats (docs/playback.md): the documented CSV and its binary form, npz (NumPy).

* ``.csv``  ``#`` comment / ``# key = value`` lines, one header row ``t[s],gyro_x[rad/s],...`` with
  units, then one row per node; rates and/or increments, the altitude aid and truth columns;
* ``.npz``  the same content as arrays (no pickles), written by the recorder (sins_fmu/playback/recorder.py).

Both readers return a checked :class:`~sins_core.record_type.Record`; the writers write SI, body
axes, exactly round-tripping floats, through a temporary file replaced at the end.
"""
from __future__ import annotations

import csv
import json
import math
import os
import re
from pathlib import Path

import numpy as np

from .record_guard import MAX_META_CHARS, decode_text, load_npz, npz_meta, parse_number
from .record_type import KINDS, Record, RecordError, check_nodes, fail
from .units import parse_unit_name, si_factor

#: the SI unit of each quantity of a channel column; a column may be in any unit of that quantity
#: (``sins_core.units``: the one unit parser), e.g. those of ``UNIT_EXAMPLES``
SI_UNITS = {"gyro_rate": "rad/s", "gyro_increment": "rad", "accel_rate": "m/s2", "accel_increment": "m/s"}
UNIT_EXAMPLES = {
    "gyro_rate": ("rad/s", "deg/s", "deg/h"),
    "gyro_increment": ("rad", "deg", "arcsec"),
    "accel_rate": ("m/s2", "m/s^2", "g", "mg"),
    "accel_increment": ("m/s",),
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
#: the sensor channels a ``# channels = ...`` line names (gyro x y z, accelerometer x y z)
SENSOR_CHANNELS = tuple(f"{s}_{a}" for s in ("gyro", "accel") for a in "xyz")
TIME_COLUMNS = ("t", "time")
AUX_COLUMNS = ("alt_aid",)  # [m]
TRUTH_PREFIX = "truth_"     # truth_<Trajectory output name>, SI unit of the name
#: the old Allan CSV dialect's column names -> this dialect's (read with a deprecation note)
OLD_DIALECT = {"t_s": "t", **{f"g{a}": f"gyro_{a}" for a in "xyz"}, **{f"dth{a}": f"dtheta_{a}" for a in "xyz"},
               **{f"a{a}": f"accel_{a}" for a in "xyz"}, **{f"dv{a}": f"dv_{a}" for a in "xyz"}}
#: an old-dialect channel column -> the sensor channel it holds (``gx``, ``dthx``: ``gyro_x``)
CHANNELS_OF_OLD = {k: f"{CHANNELS[v][0]}_{'xyz'[CHANNELS[v][2]]}" for k, v in OLD_DIALECT.items() if v in CHANNELS}
OLD_DIALECT_NOTE = ("the old Allan CSV dialect (t_s, gx[...], dthx[...]) is deprecated: write this one "
                    "(docs/playback.md: t[s], gyro_x[deg/s], dtheta_x[rad], accel_x[g], ...)")
#: metadata whose value is a JSON object (the Ins parameters the recorder writes; docs/playback.md)
JSON_META_KEYS = ("ins_parameters",)
MAX_JSON_META_CHARS = MAX_META_CHARS  # of one such value (the recorder's: a few kB)
MAX_JSON_DEPTH = 32                   # nesting of its arrays and objects (the recorder's: 1)
MAX_JSON_INT_DIGITS = 20              # digits of one of its integers (a 64-bit integer has 19)


class _JsonBound(ValueError):
    """A JSON number beyond what ``check_json_meta`` accepts."""


def _json_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_JSON_INT_DIGITS:
        raise _JsonBound(f"an integer of {len(text.lstrip('-'))} digits (at most {MAX_JSON_INT_DIGITS})")
    return int(text)


def _json_float(text: str) -> float:
    x = float(text)
    if not math.isfinite(x):
        raise _JsonBound(f"the number {text[:20]}{'...' if len(text) > 20 else ''} is beyond the range of a float")
    return x


def _json_constant(name: str):
    raise _JsonBound(f"{name} is not a JSON number")


_JSON_TOKENS = re.compile(r'"(?:[^"\\]|\\.)*"?|([\[\]{}])')


def _json_depth(text: str, limit: int) -> int:
    """The nesting of arrays and objects in ``text`` (brackets inside strings skipped), counted
    without recursion up to the first level over ``limit``."""
    depth = deepest = 0
    for m in _JSON_TOKENS.finditer(text):
        b = m.group(1)
        if b:
            depth += 1 if b in "[{" else -1
            deepest = max(deepest, depth)
            if deepest > limit:
                break
    return deepest


def check_json_meta(source: str, where: str, key: str, text) -> dict:
    """The JSON object of metadata ``key`` (``JSON_META_KEYS``), checked before and while it is
    parsed: at most ``MAX_JSON_META_CHARS`` characters and ``MAX_JSON_DEPTH`` levels, integers of
    at most ``MAX_JSON_INT_DIGITS`` digits, finite numbers, an object; else RecordError naming
    ``source`` and ``where`` (e.g. ``line 3``)."""
    head = f"{source}: {where}: metadata {key}"
    if not isinstance(text, str):
        raise RecordError(f"{head} must be a JSON text, got {type(text).__name__}")
    if len(text) > MAX_JSON_META_CHARS:
        raise RecordError(f"{head} is {len(text)} characters, over the limit of {MAX_JSON_META_CHARS}")
    if _json_depth(text, MAX_JSON_DEPTH) > MAX_JSON_DEPTH:
        raise RecordError(f"{head} nests arrays and objects deeper than {MAX_JSON_DEPTH} levels")
    try:
        value = json.loads(text, parse_int=_json_int, parse_float=_json_float, parse_constant=_json_constant)
    except _JsonBound as e:
        raise RecordError(f"{head} holds {e}") from None
    except (ValueError, RecursionError) as e:
        raise RecordError(f"{head} is not JSON ({str(e)[:100]})") from None
    if not isinstance(value, dict):
        raise RecordError(f"{head} must be a JSON object, got {type(value).__name__}")
    return value


# --------------------------------------------------------------------------------------------
# CSV


def _csv_unit(source, name, unit, sensor, quantity, override, line=1):
    """The factor to SI of a channel column's unit (the header's, else the parameter's), by the
    one unit parser (``sins_core.units``): any unit of the channel's quantity."""
    si = SI_UNITS[f"{sensor}_{quantity}"]
    examples = ", ".join(UNIT_EXAMPLES[f"{sensor}_{quantity}"])
    if unit is None:
        if override in (None, "", "auto"):
            fail(source, line, f"column {name!r} has no unit: write {name}[unit] or set the "
                  f"{sensor}_unit parameter (a {sensor} {quantity} unit such as {examples})", name)
        unit = override
    elif override not in (None, "", "auto") and override != unit:
        fail(source, line, f"the header declares unit {unit!r} but the {sensor}_unit parameter "
              f"says {override!r}", name)
    try:
        factor = si_factor(unit, si)
    except ValueError:
        factor = math.nan
    if not (math.isfinite(factor) and factor > 0):
        fail(source, line, f"unit {unit!r} is not a {sensor} {quantity} unit (units of {si}, e.g. "
              f"{examples})", name)
    return factor


def _held_channels(source, line, text) -> list:
    """The channel names of a ``# channels = gyro_x,...`` line (each of ``SENSOR_CHANNELS``, once)."""
    names = [c.strip() for c in str(text).split(",")]
    bad = [c for c in names if c not in SENSOR_CHANNELS]
    if bad or not names:
        fail(source, line, f"'# channels = {text}' names {', '.join(map(repr, bad)) or 'nothing'}, not "
             f"one of {', '.join(SENSOR_CHANNELS)}")
    twice = sorted({c for c in names if names.count(c) > 1})
    if twice:
        fail(source, line, f"'# channels = {text}' names {', '.join(twice)} twice")
    return names


def _csv_lines(source: str, text: str):
    """``(meta, meta_lines, header, header_line, rows)`` of a CSV text: the ``# key = value``
    lines before the header, the header's fields, and ``(line number, text)`` of each data row."""
    meta, meta_lines, header, header_line, rows = {}, {}, None, 0, []
    for lineno, line in enumerate(re.split(r"\r\n|\r|\n", text), start=1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            body = s[1:].strip()
            if "=" in body and header is None:
                k, _, v = body.partition("=")
                k = k.strip()
                if k in meta:  # the last one winning would silently change e.g. the axes
                    fail(source, lineno, f"'# {k} = ...' appears twice (first on line {meta_lines[k]})")
                if k in JSON_META_KEYS:
                    check_json_meta(source, f"line {lineno}", k, v.strip())
                meta[k], meta_lines[k] = v.strip(), lineno
            continue
        if header is None:
            try:
                header, header_line = next(csv.reader([s])), lineno
            except csv.Error as e:
                fail(source, lineno, f"header row is not CSV ({e})")
            continue
        rows.append((lineno, s))
    if header is None:
        raise RecordError(f"{source}: no header row (expected e.g. t[s],gyro_x[rad/s],...)")
    return meta, meta_lines, header, header_line, rows


def _split_name(source, line, raw):
    """``(name, unit or None)`` of a header field ``name[unit]``."""
    name, _, rest = raw.strip().partition("[")
    if rest and not rest.endswith("]"):
        fail(source, line, f"column {raw!r}: unit must be written name[unit]")
    return name.strip(), (rest[:-1].strip() if rest else None)


def _old_dialect(source, header, line, meta, meta_lines, notes) -> dict:
    """The renaming of an old-dialect Allan CSV's columns (time column ``t_s``; :data:`OLD_DIALECT`)
    into this dialect's, {} for another header; the channels an old-dialect file has become its
    ``# channels`` line, and a deprecation note is added to ``notes``."""
    names = [_split_name(source, line, raw)[0] for raw in header]
    if "t_s" not in names:
        return {}
    held = {CHANNELS_OF_OLD[n] for n in names if n in CHANNELS_OF_OLD}
    if held and "channels" not in meta and len(held) < len(SENSOR_CHANNELS):
        meta["channels"], meta_lines["channels"] = ",".join(c for c in SENSOR_CHANNELS if c in held), line
    notes.append(OLD_DIALECT_NOTE)
    return OLD_DIALECT


def _csv_columns(source, header, line, generic_kind, gyro_unit, accel_unit, rename):
    """``(time column, {(quantity, sensor, axis): (column, factor)}, {aux name: column})``; the
    columns named as in the file, read as ``rename`` says (the old dialect's names)."""
    tcol, chans, aux = None, {}, {}
    for i, raw in enumerate(header):
        name, unit = _split_name(source, line, raw)
        known = rename.get(name, name)
        if known in TIME_COLUMNS:
            if tcol is not None:
                fail(source, line, "two time columns", name)
            if unit not in (None, "s"):
                fail(source, line, f"time unit {unit!r} must be s", name)
            tcol = i
        elif known in CHANNELS:
            sensor, quantity, axis = CHANNELS[known]
            if quantity is None:
                if generic_kind == "auto":
                    fail(source, line, f"column {name!r} does not say whether it holds rates or increments: "
                         "add '# kind = rate' (or increment) before the header, or set the kind parameter", name)
                quantity = generic_kind
            key = (quantity, sensor, axis)
            if key in chans:
                fail(source, line, f"channel {sensor} {quantity} {'xyz'[axis]} appears twice", name)
            chans[key] = (i, _csv_unit(source, name, unit, sensor, quantity,
                                       gyro_unit if sensor == "gyro" else accel_unit, line))
        elif known in AUX_COLUMNS or known.startswith(TRUTH_PREFIX):
            if unit is not None and not _is_si(unit):
                fail(source, line, f"unit {unit!r} of column {name!r}: SI units only", name)
            key = "alt_aid_m" if known == "alt_aid" else known
            if key in aux:
                fail(source, line, "column appears twice", name)
            aux[key] = i
        else:
            fail(source, line, f"unknown column {name!r} (known: t, {', '.join(CHANNELS)}, alt_aid, truth_*"
                 + (f"; old Allan dialect: {', '.join(rename)}" if rename else "") + ")", name)
    if tcol is None:
        fail(source, line, "no time column t[s]")
    return tcol, chans, aux


def _is_si(unit: str) -> bool:
    """A unit name that is a product of SI base units (factor 1), such as ``m/s2`` or ``1``."""
    try:
        return parse_unit_name(unit)[0] == 1.0
    except (ValueError, ZeroDivisionError, OverflowError):
        return False


def _csv_quantities(source, line, chans, meta, meta_lines) -> dict:
    """``{quantity: [(column, factor) or None per sensor channel]}``: every quantity the header
    has, complete, or the channels of the ``# channels`` line (the others None: zeros)."""
    quantities = {}
    for q in ("rate", "increment"):
        got = {(s, a) for (qq, s, a) in chans if qq == q}
        if got and len(got) != 6:
            missing = [f"{s}_{'xyz'[a]}" for s in ("gyro", "accel") for a in range(3) if (s, a) not in got]
            if "channels" not in meta:
                fail(source, line, f"{q} channels incomplete: missing {', '.join(missing)} (a record of "
                     f"some channels names them in a '# channels = gyro_x,...' line before the header)")
            held = _held_channels(source, meta_lines["channels"], meta["channels"])
            lacking = [c for c in held if c in missing]
            if lacking:
                fail(source, meta_lines["channels"], f"'# channels = {meta['channels']}' names "
                     f"{', '.join(lacking)}, for which the header has no {q} column")
        if got:  # a channel the '# channels' line leaves out and the header lacks: zeros
            quantities[q] = [chans.get((q, s, a)) for s in ("gyro", "accel") for a in range(3)]
    if not quantities:
        fail(source, line, "no gyro/accelerometer channels")
    return quantities


def _csv_values(source, header, rows, number):
    """``(values (rows, columns), line numbers)`` of the data rows, every field a finite number."""
    ncol = len(header)
    data = np.empty((len(rows), ncol))
    lines = np.empty(len(rows), dtype=np.int64)
    for k, (lineno, s) in enumerate(rows):
        fields = s.split(",")
        if len(fields) != ncol:
            fail(source, lineno, f"{len(fields)} fields, the header has {ncol}")
        for i, x in enumerate(fields):
            try:
                v = number(x)
            except ValueError:
                fail(source, lineno, f"{x.strip()!r} is not a number", header[i].strip())
            if not math.isfinite(v):
                fail(source, lineno, f"value {x.strip()!r} is not finite (NaN or inf)", header[i].strip())
            data[k, i] = v
        lines[k] = lineno
    return data, lines


def read_csv(path, kind: str = "auto", gyro_unit: str = "auto", accel_unit: str = "auto") -> Record:
    """Read our CSV format (docs/playback.md).  A record of some channels (one gyro on a rate
    table) names them in a ``# channels = gyro_x,...`` line before the header and may leave the
    others' columns out: they are read as zeros, as ``sins-fmu allan synth`` writes them, and the
    Allan analysis takes only the channels named.  A file of the old Allan dialect (``t_s``,
    ``gx[...]``, ``dthx[...]``; :data:`OLD_DIALECT`) is read as this dialect with its columns
    renamed, the channels it has as its ``# channels`` line, and a deprecation note."""
    source = str(path)
    with open(path, "rb") as f:
        text = decode_text(f.read(), source)
    # float() is an ASCII decimal parser on ASCII text without '_'; otherwise check each field
    number = float if text.isascii() and "_" not in text else parse_number
    meta, meta_lines, header, header_line, rows = _csv_lines(source, text)
    notes = []
    rename = _old_dialect(source, header, header_line, meta, meta_lines, notes)
    file_kind = meta.get("kind", "auto")
    if file_kind not in KINDS:
        fail(source, header_line, f"'# kind = {file_kind}' must be rate or increment")
    if kind not in KINDS:
        raise RecordError(f"kind = {kind!r} must be one of {', '.join(KINDS)}")
    if "auto" not in (file_kind, kind) and file_kind != kind:
        fail(source, header_line, f"the header says kind = {file_kind} but the kind parameter says {kind}")
    tcol, chans, aux = _csv_columns(source, header, header_line, kind if kind != "auto" else file_kind,
                                    gyro_unit, accel_unit, rename)
    quantities = _csv_quantities(source, header_line, chans, meta, meta_lines)
    data, lines = _csv_values(source, header, rows, number)
    rec = Record(source, "csv", data[:, tcol].copy(), lines, notes=notes)
    for q, cols in quantities.items():
        arr = np.stack([np.zeros(len(rows)) if c is None else data[:, c[0]] * c[1] if c[1] != 1.0
                        else data[:, c[0]] for c in cols], axis=1)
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


def _npz_array(arrays, key, shape, source):
    """A float copy of a numeric npz array of the given shape (checked before converting)."""
    a = arrays[key]
    if a.dtype.kind not in "fiu":
        raise RecordError(f"{source}: array {key!r} has dtype {a.dtype.str}, expected numbers")
    if a.shape != shape:
        raise RecordError(f"{source}: array {key!r} has shape {a.shape}, expected {shape}")
    return np.array(a, dtype=float)


def read_npz(path) -> Record:
    source = str(path)
    z = load_npz(path, source)
    if "t_s" not in z:
        raise RecordError(f"{source}: no array 't_s' (arrays: {', '.join(z)})")
    n = z["t_s"].shape[0] if z["t_s"].ndim == 1 else -1
    if n < 0:
        raise RecordError(f"{source}: array 't_s' has shape {z['t_s'].shape}, expected (n,)")
    t = _npz_array(z, "t_s", (n,), source)
    meta = npz_meta(z, source)
    for k in JSON_META_KEYS:
        if k in meta:
            check_json_meta(source, "member 'meta'", k, meta[k])
    rec = Record(source, "npz", t, np.arange(1, n + 1), meta=meta)
    for key in ("rate", "incr"):
        if key in z:
            setattr(rec, key, _npz_array(z, key, (n, 6), source))
    if rec.rate is None and rec.incr is None:
        raise RecordError(f"{source}: neither 'rate' nor 'incr' array")
    for k in z:
        if k.startswith("col_"):
            rec.columns[k[4:]] = _npz_array(z, k, (n,), source)
    if not isinstance(meta.get("axes", ""), str):
        raise RecordError(f"{source}: meta 'axes' must be a text such as 'x,y,z'")
    rec.default_axes = meta.get("axes", "x,y,z")
    rec.notes.append("npz lines are row numbers (1 = first row)")
    return check_nodes(rec)
