"""The parameter sets and figures of the two real records of data/psins (docs/playback.md).

    python tools/playback_cases.py ssv [--data DIR] [--out DIR]
        writes lasergyro_playback.ssv, mems_playback.ssv and mems_playback_bias.ssv (default: ssp/)
    python tools/playback_cases.py plots [--data DIR] [--results DIR] [--out DIR]
        redraws playback_lasergyro.png and playback_mems.png (default: docs/img/) from the results
        of the four ``sins-fmu run ssp/playback.ssp ...`` commands of docs/playback.md (results/)

with ``sins_fmu.playback.cases`` (``write_ssvs``, ``plot_lasergyro``, ``plot_mems``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from sins_fmu.playback.cases import plot_lasergyro, plot_mems, write_ssvs  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python tools/playback_cases.py", description=__doc__.split("\n")[0])
    p.add_argument("what", choices=("ssv", "plots"))
    p.add_argument("--data", type=Path, default=ROOT / "data" / "psins", help="the PSINS records")
    p.add_argument("--results", type=Path, default=Path("results"), help="the runs' results (plots)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default ssp/ or docs/img/)")
    a = p.parse_args(argv)
    if a.what == "ssv":
        if a.out is not None:
            a.out.mkdir(parents=True, exist_ok=True)
        for f in write_ssvs(a.out or ROOT / "ssp", data=a.data):
            print(f)
        return 0
    img = a.out or ROOT / "docs" / "img"
    img.mkdir(parents=True, exist_ok=True)
    print(plot_lasergyro({"psi0 = header -90.6 deg": a.results / "lasergyro",
                          "psi0 = -80.6 deg": a.results / "lasergyro_psi10"},
                         img / "playback_lasergyro.png"))
    print(plot_mems({"raw": a.results / "mems", "bias removed": a.results / "mems_bias"},
                    img / "playback_mems.png", a.data))
    return 0


if __name__ == "__main__":
    sys.exit(main())
