"""The recorded-IMU :class:`Record`, its error type and the checks common to every format (NumPy).

A record is a sequence of *nodes* (time stamps, strictly increasing) with, per node, the rates
(gyro rad/s, accelerometer m/s^2) and/or the increments over the interval that *ends* at the
node (rad, m/s), in the sensor's axes, SI. The increment of the first node belongs to the time
before the record and is not used. The readers (:mod:`sins_core.records`) build a ``Record`` and
pass it through :func:`check_nodes`; every defect raises :class:`RecordError` naming the file, the
line (data row of a text file, or row index of a binary array) and the column.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MIN_NODES = 4                        # fewest nodes of a usable record
KINDS = ("auto", "rate", "increment")  # what the channels hold (the kind parameter)
#: largest |value| of a time stamp [s], a rate, an increment or a column (SI): beyond it no
#: sensor or trajectory is meant, and sums and differences of such values overflow to inf
MAX_ABS_VALUE = 1e12


class RecordError(ValueError):
    """A record that cannot be used; the message names the file, the line and the column."""


@dataclass
class Record:
    """Nodes of a record in the sensor's axes, SI (see the module docstring).

    ``rate`` / ``incr``: (n, 6) arrays (gyro x y z, accel x y z) or None; ``columns``: extra node
    columns (``alt_aid_m``, ``truth_*``); ``lines``: file line (text) or row index (binary) of
    each node, for messages (0: a node added by the reader, e.g. the PSINS start time);
    ``index_word``: what ``lines`` count (``message`` for a bag topic).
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
    index_word: str = "line"

    @property
    def kind(self) -> str:
        return "both" if self.rate is not None and self.incr is not None else (
            "rate" if self.rate is not None else "increment")

    @property
    def median_step(self) -> float:
        return float(np.median(np.diff(self.t)))

    def where(self, j: int) -> str:
        line = int(self.lines[j])
        return f"{self.source}: {self.index_word} {line}" if line > 0 else f"{self.source}: (start node)"


def value_text(x) -> str:
    """A value for a message (plain repr, no numpy wrapper), as the readers and checks write it."""
    return repr(float(x))


def fail(source, line, msg, column=None):
    """Raise ``RecordError("<source>: line <line>[, column '<column>']: <msg>")`` (the readers' form)."""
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
        fail(rec.source, rec.lines[bad[0]], f"time stamp {value_text(t[bad[0]])} is not finite", "t")
    bad = np.flatnonzero(np.abs(t) > MAX_ABS_VALUE)
    if len(bad):
        fail(rec.source, rec.lines[bad[0]], f"time stamp {value_text(t[bad[0]])} s is beyond "
             f"+-{MAX_ABS_VALUE:g} s", "t")
    d = np.diff(t)
    bad = np.flatnonzero(~(d > 0))
    if len(bad):
        j = bad[0] + 1
        what = "duplicated" if d[bad[0]] == 0 else "decreasing (non-monotonic)"
        fail(rec.source, rec.lines[j], f"time stamp {value_text(t[j])} s is {what}: the previous one "
              f"({rec.where(j - 1).split(': ', 1)[1]}) is {value_text(t[j - 1])} s", "t")
    names = ["gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"]
    for label, arr in (("rate", rec.rate), ("increment", rec.incr)):
        if arr is None:
            continue
        bad = np.argwhere(~np.isfinite(arr))
        if len(bad):
            j, c = bad[0]
            fail(rec.source, rec.lines[j], f"{label} {value_text(arr[j, c])} is not finite (NaN or inf)",
                  names[c])
        bad = np.argwhere(np.abs(arr) > MAX_ABS_VALUE)
        if len(bad):
            j, c = bad[0]
            fail(rec.source, rec.lines[j], f"{label} {value_text(arr[j, c])} is beyond +-{MAX_ABS_VALUE:g}",
                 names[c])
    for name, col in rec.columns.items():
        bad = np.flatnonzero(~np.isfinite(col))
        if len(bad):
            fail(rec.source, rec.lines[bad[0]], f"value {value_text(col[bad[0]])} is not finite", name)
        bad = np.flatnonzero(np.abs(col) > MAX_ABS_VALUE)
        if len(bad):
            fail(rec.source, rec.lines[bad[0]], f"value {value_text(col[bad[0]])} is beyond +-{MAX_ABS_VALUE:g}",
                 name)
    return rec


