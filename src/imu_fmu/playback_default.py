"""The ImuPlayback FMU's default record (``playback_default.csv``, in the FMU's resources): what
it plays when no ``file`` is set, so that a checker or a host that cannot set parameters runs it.

The record is the exact sensor signal of the defaults of the other FMUs: standing still, level,
facing north at the Ins's and the Trajectory's default position (68 deg N, 30 deg E, 100 m):
the Earth rate and the specific force of the Trajectory's model, rates only, 0 s to 100 s (the
FMU's default experiment) in 1 s nodes, with the altitude aid column. An Ins with its defaults
navigates it with errors at rounding level.

    python tools/playback_default_record.py   # rewrites src/imu_fmu/playback_default.csv
"""
from pathlib import Path

import numpy as np

from sins_core import trajectory

NAME = "playback_default.csv"
PATH = Path(__file__).with_name(NAME)
STOP_S = 100.0


def rows():
    """(t, gyro (n, 3), accel (n, 3), alt (n,)) of the record, from sins_core.trajectory."""
    t = np.arange(0.0, STOP_S + 0.5, 1.0)
    tr = trajectory.truth(trajectory.Track(trajectory.TrajectoryParams()), t)
    return t, tr["omega_ib_b"], tr["f_b"], np.broadcast_to(tr["alt_m"], t.shape)


def write(path) -> Path:
    """Write the record to ``path`` (tools/playback_default_record.py writes the shipped one)."""
    t, w, f, alt = rows()
    lines = ["# ImuPlayback default record: standing still, level, facing north at 68 deg N, 30 deg E, 100 m",
             "# (the defaults of Trajectory and Ins); made by python tools/playback_default_record.py",
             "# kind = rate", "# axes = x,y,z",
             "t[s],gyro_x[rad/s],gyro_y[rad/s],gyro_z[rad/s],accel_x[m/s2],accel_y[m/s2],accel_z[m/s2],alt_aid[m]"]
    for k in range(len(t)):
        lines.append(",".join(repr(float(x)) for x in (t[k], *w[k], *f[k], alt[k])))
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
    return Path(path)
