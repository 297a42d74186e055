"""``sins-fmu batch``: the command line of :mod:`sins_fmu.studies.batch`.

The parser is built without importing the batch machinery (NumPy, Dask, the master): every
``sins-fmu`` command builds all parsers, and should start fast.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ..exceptions import InputError
from ..fileio import default_output_dir
from ..studies.defaults import DEFAULT_CONNECT_TIMEOUT_S, DEFAULT_OUTPUT_INTERVAL_S, RUNNERS
from .catalog import add
from .exits import writable_dir
from .options import jobs_option, shared


def add_parser(subparsers, name: str = "batch") -> argparse.ArgumentParser:
    b = add(subparsers, name, parents=[shared("ssv", "set", "stop-time", "out", "output-interval", "no-progress",
                                              output_interval=DEFAULT_OUTPUT_INTERVAL_S)])
    b.add_argument("ssp", type=Path, help="SSP archive, e.g. ssp/loop.ssp")
    b.add_argument("--seeds", type=int, default=20, metavar="N", help="seeds 1..N per point (default 20)")
    b.add_argument("--sweep", action="append", default=[], metavar="C.p=a:b:n",
                   help="n values of C.p from a to b (linspace); several give the Cartesian product")
    b.add_argument("--ssv-table", type=Path, default=None, metavar="FILE",
                   help="text file with one .ssv per line (relative to the file): one point per row")
    b.add_argument("--runner", choices=RUNNERS, default="fmu",
                   help="co-simulate the SSP (fmu) or run the same computation without FMI (direct)")
    jobs_option(b, default=None)
    b.add_argument("--force", action="store_true",
                   help="with --out: replace the runs of a batch with other settings there")
    b.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on an existing dask.distributed cluster, e.g. tcp://127.0.0.1:8786")
    b.add_argument("--connect-timeout", type=float, default=DEFAULT_CONNECT_TIMEOUT_S, metavar="S",
                   help=f"seconds to wait for --scheduler and a worker (default {DEFAULT_CONNECT_TIMEOUT_S:g})")
    return b


def batch_out(args, name: str, seeds, plan_kwargs: dict) -> Path:
    """The output folder of a batch or Monte Carlo: ``--out``, else ``results/<name>``, or the
    next free ``results/<name>-<k>`` unless a default folder holds the same batch, which then
    resumes there (sins_fmu.fileio.default_output_dir)."""
    if args.out is not None:
        return writable_dir("--out", args.out)
    from ..studies.batch import plan_batch  # noqa: PLC0415 - the machinery only once the command runs

    def same_batch(folder: Path) -> bool:
        try:
            plan_batch(args.ssp, seeds, folder, **plan_kwargs)
        except InputError:
            return False
        return (folder / "runs").is_dir() or (folder / "points").is_dir()

    return writable_dir("--out", default_output_dir(name, reuse=same_batch))


def main_batch(args) -> int:
    """Run ``sins-fmu batch``; 0 all runs ok, 3 some failed (bad input raises InputError: 2;
    Ctrl-C raises KeyboardInterrupt: 130)."""
    from ..studies.batch import batch  # noqa: PLC0415 - the machinery only once the command is batch

    if args.seeds < 1:
        raise InputError(f"--seeds {args.seeds}: must be >= 1")
    kw = dict(runner=args.runner, sweeps=args.sweep, ssv_table=args.ssv_table, ssv=args.ssv, sets=args.sets,
              stop_time=args.stop_time, output_interval_s=args.output_interval)
    out = batch_out(args, f"batch_{args.ssp.stem}", range(1, args.seeds + 1), kw)
    s = batch(args.ssp, range(1, args.seeds + 1), out, workers=args.jobs, scheduler=args.scheduler,
              connect_timeout=args.connect_timeout, progress=not args.no_progress, force=args.force, **kw)
    where = f" on {s['workers']} worker(s)" if s["computed"] else ""
    print(f"{s['scenario']}: {s['ok']} of {s['runs']} runs ok ({len(s['computed'])} computed, {s['reused']} "
          f"reused){where} in {s['wall_s']:.1f} s -> {out}")
    for p in s["points"]:
        for k, msg in p["failed"].items():
            lines = [x.strip() for x in str(msg or "").splitlines() if x.strip()] or [""]
            text = lines[0] if len(lines) == 1 else f"{lines[0]} ... {lines[-1]}"
            print(f"  failed: {p['name'] + '/' if p['name'] else ''}seed_{k}: {text[:400]}")
    print((out / "batch_table.md").read_text(), end="")
    return 0 if s["ok"] == s["runs"] else 3


def add_parsers(sub) -> None:
    """Add the command to the subparsers ``sub`` (sins_fmu.cli builds it only when it is named)."""
    add_parser(sub).set_defaults(func=main_batch)
