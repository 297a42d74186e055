"""Redraw the Allan figures 3 and 4 of docs/results.md from data/psins/lasergyro.imu.

    python tools/allan_figures.py                      # the stated-range fit over 1-90 s, 64 realizations
    python tools/allan_figures.py --ceiling            # the default fit under the noise ceiling
    python tools/allan_figures.py --fit-range 2:60 --reps 32 --out /tmp/figs

writes ``fig3_allan_lasergyro.png`` and ``fig4_synth_lasergyro.png`` into ``--out`` (default
``docs/img`` of this checkout) with ``sins_fmu.noise.plots.make_lasergyro_figures`` and prints
their paths and the fitted coefficients.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from sins_fmu.noise.plots import FIGURE_FIT_RANGE, make_lasergyro_figures  # noqa: E402


def _fit_range(text: str) -> tuple:
    lo, sep, hi = text.partition(":")
    try:
        out = (float(lo), float(hi))
    except ValueError:
        out = None
    if not sep or out is None or not 0 < out[0] < out[1]:
        raise argparse.ArgumentTypeError(f"{text!r}: expected LO:HI in s with 0 < LO < HI")
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python tools/allan_figures.py", description=__doc__.split("\n")[0])
    p.add_argument("--record", type=Path, default=ROOT / "data" / "psins" / "lasergyro.imu")
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "img", help="folder of the figures")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--fit-range", type=_fit_range, default=FIGURE_FIT_RANGE, metavar="LO:HI",
                   help=f"stated fit range (s; default {FIGURE_FIT_RANGE[0]:g}:{FIGURE_FIT_RANGE[1]:g})")
    g.add_argument("--ceiling", action="store_true", help="the default fit under the noise ceiling instead")
    p.add_argument("--reps", type=int, default=None, help="synthesized realizations")
    a = p.parse_args(argv)
    out = make_lasergyro_figures(a.record, a.out, reps=a.reps, fit_range=None if a.ceiling else a.fit_range)
    print(out["fig3"])
    print(out["fig4"])
    for ch, f in out["fits"].items():
        print(ch, f.coefs, [n for n in f.notes if n.startswith("no sum")])
    return 0


if __name__ == "__main__":
    sys.exit(main())
