"""Rewrite the ImuPlayback FMU's default record, src/imu_fmu/playback_default.csv, from the core's
trajectory (imu_fmu.playback_default), e.g. after a change of the Trajectory's defaults.

    python tools/playback_default_record.py
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from imu_fmu import playback_default  # noqa: E402

if __name__ == "__main__":
    print(playback_default.write(playback_default.PATH))
