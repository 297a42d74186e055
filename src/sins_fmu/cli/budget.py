"""``sins-fmu budget``: the error budget of a scenario, one sensor-error source at a time.

``add_parser(subparsers)`` adds the ``budget`` command to ``sins_fmu.cli``, ``main_budget(args)``
runs it (bad input raises ``InputError``: exit code 2, :mod:`sins_fmu.cli.exits`).

``sins-fmu budget ssp/<case>.ssp|<case> [--stop-time T] [--step H] [--sources gyro_bias,...]
[--runner direct|fmu] [--set C.p=v ...] [--seed N] [--no-representative] [--out DIR] [--jobs N]``
    writes ``DIR/budget.csv`` and ``DIR/budget.md`` (default DIR: results/budget/<case>, or the
    next free results/budget/<case>-<k>) and
    prints the table. Sources: sins_fmu.studies.budget (``gyro_bias``, ``accel_N``, ``gyro_mis_xy`` ...).
"""

from __future__ import annotations

import argparse

from ..exceptions import InputError
from ..fileio import RESULTS_DIR, default_output_dir
from ..studies.defaults import BUDGET_SENSORS, BUDGET_TERMS
from .catalog import add
from .exits import EXIT_OK, writable_dir
from .options import jobs_option, shared


def add_parser(subparsers, name: str = "budget") -> argparse.ArgumentParser:
    """Add ``budget`` to an argparse subparsers object."""
    b = add(subparsers, "budget", parents=[shared("ssv", "set", "stop-time", "step", "out", step=0.01)])
    b.add_argument("case", help="scenario name (pole_crossing, loop) or ssp/<case>.ssp")
    b.add_argument("--sources", default=None, metavar="LIST",
                   help="comma-separated sources (default: all: "
                   + ",".join(f"{s}_{t}" for s in BUDGET_SENSORS for t in BUDGET_TERMS) + "); "
                   "an axis or pair suffix selects one axis, e.g. gyro_bias_z, accel_mis_xy")
    b.add_argument("--runner", choices=("direct", "fmu"), default="direct",
                   help="direct: the FMU computation without FMI (default); fmu: the SSP through the "
                   "fmpy master")
    b.add_argument("--seed", type=int, default=1, help="Imu noise seed (default 1)")
    b.add_argument("--no-representative", action="store_true",
                   help="report terms whose default is 0 as 'not run' instead of running them at a "
                   "representative value")
    jobs_option(b, default=1)
    return b


def _fmt(x) -> str:
    return "not run" if x is None else f"{x:+.3e}"


def main_budget(args) -> int:
    """Run ``sins-fmu budget`` from parsed arguments; print the table; return the exit code."""
    sources = None
    if args.sources is not None:
        sources = [s.strip() for s in args.sources.split(",") if s.strip()]
    from ..studies.budget import BUDGET_KEYS, error_budget, resolve_case  # noqa: PLC0415 - when the command runs

    name, _ = resolve_case(args.case)
    out = writable_dir("--out", args.out if args.out is not None
                       else default_output_dir(name, root=RESULTS_DIR / "budget"))
    if args.jobs < 1:
        raise InputError(f"--jobs {args.jobs}: must be >= 1")
    res = error_budget(args.case, sources=sources, stop_time=args.stop_time, step_s=args.step,
                       runner=args.runner, overrides=args.sets, ssv=args.ssv, seed=args.seed,
                       representative=not args.no_representative, out_dir=out, jobs=args.jobs)
    print(f"{res['case']}: error budget ({res['runner']}), {res['stop_time_s']:g} s at {res['step_s']:g} s, "
          f"{len(res['rows'])} sources in {res['wall_s']:.1f} s wall -> {out}")
    head = "  ".join(f"{k:>13}" for k in BUDGET_KEYS)
    print(f"  {'source':<16}{head}")
    for row in res["rows"] + res["totals"]:
        print(f"  {row['source']:<16}" + "  ".join(f"{_fmt(row[k]):>13}" for k in BUDGET_KEYS))
    return EXIT_OK


def add_parsers(sub) -> None:
    """Add the command to the subparsers ``sub`` (sins_fmu.cli builds it only when it is named)."""
    add_parser(sub).set_defaults(func=main_budget)
