"""ROS bags of ``sensor_msgs/Imu`` as records: ROS 1 ``.bag``, rosbag2 directories (SQLite3 or
MCAP storage) and bare ``.mcap`` / ``.db3`` files, read and written with the ``rosbags`` library.

Reading (:func:`read_bag`) gives a rate :class:`~sins_core.record_type.Record` in the sensor's
axes: ``angular_velocity`` [rad/s] and ``linear_acceleration`` [m/s^2] as REP-103 body axes
(x forward, y left, z up), whose default axis map to ours (x forward, y up, z right) is
``x,z,-y`` (:data:`BAG_AXES`). The time of a node is its stamp (``header.stamp``, or the bag's
receive time with ``stamp = receive``) read as integer nanoseconds, the first stamp subtracted
before the conversion to seconds, so the first message is record time 0 and nothing is lost at
epoch times of 1.7e9 s (the epoch of the first stamp is kept in ``meta["t0_epoch_ns"]``).

Every defect is one :class:`~sins_core.record_type.RecordError` naming the file, the topic and the
message (``message k``, 1 = the topic's first): a topic that is not ``sensor_msgs/Imu``, a
stamp not after the previous one, NaN or infinity; gaps are named by the resampler in the same
terms (``Record.index_word``).

Writing (:func:`write_bag`): our rates in body axes -> ``sensor_msgs/Imu`` in REP-103 axes on
one topic, stamps = ``epoch_ns`` + the record time in whole nanoseconds, no orientation
(``orientation_covariance[0] = -1``), unknown covariances (zeros).

``rosbags`` is imported inside the functions: every ImuPlayback imports ``sins_core.records``,
and only a bag needs the library.
"""
from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .record_type import Record, RecordError, check_nodes

IMU_TYPE = "sensor_msgs/msg/Imu"
BAG_AXES = "x,z,-y"          # body (x fwd, y up, z right) from REP-103 (x fwd, y left, z up)
STAMPS = ("header", "receive")
DEFAULT_TOPIC = "/imu/data"
DEFAULT_EPOCH_NS = 1_700_000_000 * 10**9  # stamps of written bags start here (an epoch time)
#: written storages: ROS 1 bag file, bare MCAP file, rosbag2 directory with MCAP / SQLite3 storage
WRITE_STORAGES = ("ros1", "mcap", "rosbag2-mcap", "rosbag2-sqlite3")
BAG_SUFFIXES = (".bag", ".mcap", ".db3")


def is_bag(path) -> bool:
    """A ROS 1 bag, a bare rosbag2 storage file or a rosbag2 directory (metadata.yaml)."""
    p = Path(path)
    return p.suffix.lower() in BAG_SUFFIXES or (p.is_dir() and (p / "metadata.yaml").is_file())


def _typestore(ros1: bool):
    from rosbags.typesys import Stores, get_typestore  # noqa: PLC0415 - only bags need rosbags

    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)


def _open_reader(path: Path):
    from rosbags.highlevel import AnyReader  # noqa: PLC0415 - only bags need rosbags

    ros1 = path.suffix.lower() == ".bag"
    try:
        reader = AnyReader([path], default_typestore=_typestore(ros1))
        reader.open()
    except Exception as e:  # rosbags raises its own error types, and OSError/KeyError on junk
        raise RecordError(f"{path}: not a readable ROS bag ({type(e).__name__}: {e})") from None
    return reader


def _pick_topic(path, reader, topic: str):
    conns = reader.connections
    imu = sorted({c.topic for c in conns if c.msgtype == IMU_TYPE})
    if topic in ("", "auto"):
        if len(imu) != 1:
            listed = ", ".join(f"{c.topic} ({c.msgtype})" for c in conns) or "none"
            raise RecordError(f"{path}: {'no' if not imu else 'several'} sensor_msgs/Imu topics: set "
                              f"ImuPlayback.topic (topics: {listed})")
        topic = imu[0]
    mine = [c for c in conns if c.topic == topic]
    if not mine:
        raise RecordError(f"{path}: no topic {topic!r} (sensor_msgs/Imu topics: {', '.join(imu) or 'none'})")
    bad = sorted({c.msgtype for c in mine if c.msgtype != IMU_TYPE})
    if bad:
        raise RecordError(f"{path}, topic {topic}: type {', '.join(bad)} is not sensor_msgs/Imu "
                          f"(sensor_msgs/Imu topics: {', '.join(imu) or 'none'})")
    return topic, mine


def read_bag(path, topic: str = "auto", stamp: str = "header") -> Record:
    """Read the ``sensor_msgs/Imu`` messages of ``topic`` (auto: the only Imu topic)."""
    path = Path(path)
    if stamp not in STAMPS:
        raise RecordError(f"stamp = {stamp!r} must be one of {', '.join(STAMPS)}")
    if not path.exists():
        raise RecordError(f"{path}: no such bag")
    reader = _open_reader(path)
    try:
        topic, conns = _pick_topic(path, reader, topic)
        where = f"{path}, topic {topic}"
        ns, vals = [], []
        try:
            for conn, recv_ns, raw in reader.messages(connections=conns):
                m = reader.deserialize(raw, conn.msgtype)
                st = m.header.stamp
                ns.append(int(st.sec) * 1_000_000_000 + int(st.nanosec) if stamp == "header" else int(recv_ns))
                w, f = m.angular_velocity, m.linear_acceleration
                vals.append((w.x, w.y, w.z, f.x, f.y, f.z))
        except RecordError:
            raise
        except Exception as e:  # a truncated or corrupt message: name the message it stopped at
            raise RecordError(f"{where}: message {len(ns) + 1}: cannot read "
                              f"({type(e).__name__}: {e})") from None
    finally:
        reader.close()
    return bag_record(where, ns, vals, stamp)


def bag_record(where: str, ns, vals, stamp: str = "header") -> Record:
    """The checked Record of integer-nanosecond stamps ``ns`` and rows ``vals`` (gyro xyz, accel
    xyz; REP-103 axes, SI) of one topic; ``where`` = ``"<file>, topic <name>"``."""
    n = len(ns)
    if n == 0:
        raise RecordError(f"{where}: no messages")
    t_ns = np.array(ns, dtype=np.int64)
    rate = np.array(vals, dtype=float).reshape(n, 6)
    names = ("angular_velocity.x", "angular_velocity.y", "angular_velocity.z",
             "linear_acceleration.x", "linear_acceleration.y", "linear_acceleration.z")
    bad = np.argwhere(~np.isfinite(rate))
    if len(bad):
        j, c = bad[0]
        raise RecordError(f"{where}: message {j + 1}: {names[c]} = {float(rate[j, c])!r} is not finite")
    d = np.diff(t_ns)
    bad = np.flatnonzero(d <= 0)
    if len(bad):
        j = int(bad[0]) + 1
        what = "repeats" if d[j - 1] == 0 else "is before (non-monotonic)"
        raise RecordError(f"{where}: message {j + 1}: {stamp} stamp {int(t_ns[j])} ns {what} message "
                          f"{j}'s {int(t_ns[j - 1])} ns")
    t = (t_ns - t_ns[0]).astype(float) / 1e9
    rec = Record(where, "bag", t, np.arange(1, n + 1), rate=rate, default_axes=BAG_AXES,
                 meta={"t0_epoch_ns": str(int(t_ns[0])), "stamp": stamp}, index_word="message")
    rec.notes.append(f"bag: {n} sensor_msgs/Imu messages, {stamp} stamps from {int(t_ns[0])} ns "
                     f"(record time 0), REP-103 axes (default axis_map {BAG_AXES})")
    return check_nodes(rec)


# --------------------------------------------------------------------------------------------
# writing


def storage_of(path, storage: str = "auto") -> str:
    """The written storage: given, or by the name (``.bag`` ROS 1, ``.mcap`` a bare MCAP file,
    ``.db3`` a bare SQLite3 file is not written: use a directory with rosbag2-sqlite3)."""
    if storage != "auto":
        if storage not in WRITE_STORAGES:
            raise RecordError(f"bag storage {storage!r} must be one of {', '.join(WRITE_STORAGES)}")
        return storage
    suffix = Path(path).suffix.lower()
    if suffix == ".bag":
        return "ros1"
    if suffix == ".mcap":
        return "mcap"
    raise RecordError(f"{path}: a bag ends in .bag (ROS 1) or .mcap, or give the storage "
                      f"({', '.join(WRITE_STORAGES)})")


def _messages(typestore, t, rate, epoch_ns, frame_id):
    """(stamp ns, message) of each node: REP-103 axes from ours (x fwd, y up, z right)."""
    types = typestore.types
    imu, header = types[IMU_TYPE], types["std_msgs/msg/Header"]
    time, vec, quat = types["builtin_interfaces/msg/Time"], types["geometry_msgs/msg/Vector3"], \
        types["geometry_msgs/msg/Quaternion"]
    t = np.asarray(t, float)
    rel = np.rint((t - t[0]) * 1e9).astype(np.int64)
    no_orientation = np.zeros(9)
    no_orientation[0] = -1.0
    zeros = np.zeros(9)
    ros1 = "seq" in header.__dataclass_fields__
    for k, (dt_ns, r) in enumerate(zip(rel.tolist(), np.asarray(rate, float).tolist())):
        ns = epoch_ns + dt_ns
        stamp = time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        hdr = header(seq=k, stamp=stamp, frame_id=frame_id) if ros1 else header(stamp=stamp, frame_id=frame_id)
        yield ns, imu(header=hdr, orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0),
                      orientation_covariance=no_orientation,
                      angular_velocity=vec(x=r[0], y=-r[2], z=r[1]), angular_velocity_covariance=zeros,
                      linear_acceleration=vec(x=r[3], y=-r[5], z=r[4]),
                      linear_acceleration_covariance=zeros)


def write_bag(path, t, rate, storage: str = "auto", topic: str = DEFAULT_TOPIC,
              epoch_ns: int = DEFAULT_EPOCH_NS, frame_id: str = "imu_link") -> Path:
    """Write rates (n, 6: rad/s, m/s^2, our body axes) at times ``t`` [s] as ``sensor_msgs/Imu``
    on ``topic`` (module docstring); replaces ``path`` at the end, as the other writers do."""
    path = Path(path)
    storage = storage_of(path, storage)
    if not math.isfinite(float(t[0])):
        raise RecordError(f"{path}: the first time {float(t[0])!r} is not finite")
    tmpdir = Path(tempfile.mkdtemp(prefix="." + path.name + ".", dir=path.parent))
    try:
        work = tmpdir / path.name
        if storage == "ros1":
            from rosbags.rosbag1 import Writer  # noqa: PLC0415 - only bags need rosbags

            ts = _typestore(True)
            with Writer(work) as w:
                conn = w.add_connection(topic, IMU_TYPE, typestore=ts)
                for ns, msg in _messages(ts, t, rate, epoch_ns, frame_id):
                    w.write(conn, ns, ts.serialize_ros1(msg, IMU_TYPE))
            done = work
        else:
            from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: PLC0415 - only bags need rosbags

            ts = _typestore(False)
            plugin = StoragePlugin.SQLITE3 if storage == "rosbag2-sqlite3" else StoragePlugin.MCAP
            bagdir = tmpdir / (path.stem if storage == "mcap" else path.name)
            with Writer(bagdir, version=9, storage_plugin=plugin) as w:
                conn = w.add_connection(topic, IMU_TYPE, typestore=ts)
                for ns, msg in _messages(ts, t, rate, epoch_ns, frame_id):
                    w.write(conn, ns, ts.serialize_cdr(msg, IMU_TYPE))
            done = bagdir / f"{bagdir.name}.mcap" if storage == "mcap" else bagdir
        if path.is_dir():
            shutil.rmtree(path)
        os.replace(done, path)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
    return path
