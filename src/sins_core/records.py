"""Recorded IMU data: readers, checks, axis mapping and conservative resampling (NumPy, no FMI).

The one reader of every record format: used by the ImuPlayback FMU (src/imu_fmu/playback_model.py),
the recorder and the real records' cases (sins_fmu/playback/) and ``sins-fmu allan fit``
(sins_fmu/noise/records.py); the formats are specified in docs/playback.md. This module is the front:
:func:`read_record` picks a reader by the file extension, and the whole public API is re-exported
here from the modules that hold it:

* :mod:`sins_core.record_type`      the :class:`Record` (nodes in the sensor's axes, SI), the
  :class:`RecordError` (a ValueError naming the file, the line and the column) and the checks
  common to all formats (:func:`check_nodes`);
* :mod:`sins_core.record_formats`   our CSV (``.csv``; the old Allan dialect read by the same
  reader) and its binary form (``.npz``), units by :mod:`sins_core.units`;
* :mod:`sins_core.record_psins`     the PSINS text (``.imu``) and MATLAB (``.mat``) records, the
  latter through our own MATLAB 5 parser :mod:`sins_core.record_mat`;
* :mod:`sins_core.record_bag`       ROS bags of ``sensor_msgs/Imu`` (``.bag``, rosbag2 directories,
  ``.mcap``, ``.db3``), read and written with ``rosbags``;
* :mod:`sins_core.record_axes`      sensor -> body axes: bias, axis map, mounting rotation;
* :mod:`sins_core.record_resample`  the conservative :class:`Resampler` (rates at any time,
  increments over any interval, the recorded values themselves on the nodes).

Every defect raises :class:`RecordError`: unknown columns or units, a wrong number of fields, a
non-number, NaN or infinity, a duplicated or decreasing time stamp, fewer than ``MIN_NODES``
nodes, a gap or a request outside the record.
"""
from __future__ import annotations

from pathlib import Path

from .record_axes import parse_axis_map, rotvec_matrix, to_body
from .record_bag import BAG_AXES, STAMPS, is_bag, read_bag, write_bag
from .record_formats import (
    AUX_COLUMNS,
    CHANNELS,
    SI_UNITS,
    TIME_COLUMNS,
    TRUTH_PREFIX,
    UNIT_EXAMPLES,
    read_csv,
    read_npz,
    write_csv,
    write_npz,
)
from .record_psins import FOGAVP_COLUMNS, read_mat, read_psins, read_psins_reference
from .record_resample import INTERPOLATIONS, SNAP, Resampler
from .record_type import KINDS, MIN_NODES, Record, RecordError, check_nodes

__all__ = [
    "AUX_COLUMNS", "BAG_AXES", "CHANNELS", "FOGAVP_COLUMNS", "FORMATS", "INTERPOLATIONS", "KINDS", "MIN_NODES",
    "SI_UNITS", "SNAP", "STAMPS", "TIME_COLUMNS", "TRUTH_PREFIX", "UNIT_EXAMPLES", "Record", "RecordError",
    "Resampler", "check_nodes",
    "is_bag", "parse_axis_map", "read_bag", "read_csv", "read_mat", "read_npz", "read_psins", "read_psins_reference",
    "read_record", "rotvec_matrix", "to_body", "write_bag", "write_csv", "write_npz",
]

FORMATS = ("auto", "csv", "npz", "psins", "mat", "bag")
_EXT = {".csv": "csv", ".npz": "npz", ".imu": "psins", ".mat": "mat", ".bag": "bag", ".mcap": "bag",
        ".db3": "bag"}


def read_record(path, format: str = "auto", kind: str = "auto", gyro_unit: str = "auto",
                accel_unit: str = "auto", topic: str = "auto", stamp: str = "header") -> Record:
    """Read any supported record; ``format`` ``auto`` = by extension (a rosbag2 directory: bag);
    ``topic`` and ``stamp`` (header or receive) are a bag's."""
    path = Path(path)
    if format not in FORMATS:
        raise RecordError(f"format = {format!r} must be one of {', '.join(FORMATS)}")
    if format == "auto" and path.is_dir() and is_bag(path):
        format = "bag"
    if format == "auto":
        format = _EXT.get(path.suffix.lower())
        if format is None:
            raise RecordError(f"{path}: unknown extension {path.suffix!r}; give the format "
                              f"({', '.join(FORMATS[1:])}) or use {', '.join(_EXT)}, or name a rosbag2 "
                              "directory")
    if format == "bag":
        for what, v in (("gyro_unit", gyro_unit), ("accel_unit", accel_unit)):
            if v not in ("auto", ""):
                raise RecordError(f"{path}: {what} = {v!r}: sensor_msgs/Imu declares its units "
                                  f"(rad/s, m/s2); leave {what} = auto")
        if kind not in ("auto", "rate"):
            raise RecordError(f"{path}: kind = {kind}, but a bag's sensor_msgs/Imu holds rates")
        return read_bag(path, topic, stamp)
    if topic not in ("", "auto") or stamp != "header":
        raise RecordError(f"{path}: topic = {topic!r}, stamp = {stamp!r}: topic and stamp are parameters "
                          f"of a ROS bag, not of a {format} record; leave them auto, header")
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

