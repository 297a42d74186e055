"""How long ``sins-fmu --help`` (and a mistyped command) takes against a plain ``python -c pass``,
measured side by side in one run: alternating fresh processes, the quickest of the rounds counts
(noise only adds time). The parser loads no numerical machinery (tests/cli/test_consistency.py
checks the modules; this prints the time).

    python bench/bench_startup.py [--rounds 10]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
CASES = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "sins-fmu --help": [sys.executable, "-m", "sins_fmu", "--help"],
    "sins-fmu run --help": [sys.executable, "-m", "sins_fmu", "run", "--help"],
    "sins-fmu rn (a typo)": [sys.executable, "-m", "sins_fmu", "rn"],
}


def _once(cmd) -> float:
    env = dict(os.environ, PYTHONPATH=str(SRC))
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, capture_output=True)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=10)
    args = ap.parse_args(argv)
    best = {k: float("inf") for k in CASES}
    for _ in range(args.rounds):
        for name, cmd in CASES.items():
            best[name] = min(best[name], _once(cmd))
    base = best["python -c pass"]
    for name, t in best.items():
        print(f"{name:<24} {1e3 * t:7.1f} ms  ({t / base:4.2f} x python -c pass)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
