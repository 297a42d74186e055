"""Rewrite the sensor presets ssp/imu/<name>.ssv from the datasheet figures of sins_fmu.noise.presets.

    python tools/imu_presets.py            # ssp/imu of this checkout
    python tools/imu_presets.py DIR        # another folder

(``tests/noise/test_imu_spec.py`` checks that the checked-in files are what this writes;
``paper.ssv`` is not written: it holds the Imu FMU's defaults.)
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from sins_fmu.noise.presets import write_presets  # noqa: E402


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    for path in write_presets(Path(args[0]) if args else ROOT / "ssp" / "imu"):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
