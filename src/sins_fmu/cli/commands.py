"""``sins-fmu build``, ``run``, ``record`` and ``montecarlo``.

Exit codes: :mod:`sins_fmu.cli.exits` (0 ok, 2 bad input, 3 simulation failed, 130 interrupted).
"""

from __future__ import annotations

from pathlib import Path

from ..exceptions import InputError
from ..fileio import default_output_dir
from .catalog import add
from .exits import EXIT_OK, EXIT_SIMULATION, writable_dir, writable_file
from .options import jobs_option, out_path, shared

#: ``record --format`` (sins_fmu.playback.recorder.RECORD_FORMATS, checked equal by a test: the
#: parser names them without importing the recorder)
RECORD_FORMATS = ("auto", "csv", "npz", "ros1", "mcap", "rosbag2-mcap", "rosbag2-sqlite3")


def add_parsers(sub) -> None:
    """Add ``build``, ``run``, ``record`` and ``montecarlo`` to the subparsers ``sub``."""
    b = add(sub, "build")
    b.add_argument("--force", action="store_true", help="rebuild the FMUs even if up to date")
    b.add_argument("--out", "--root", type=out_path, default=None, metavar="DIR", dest="root",
                   help="write DIR/fmus/*.fmu and DIR/ssp/{*.ssd,*.ssv,*.ssp} (default: the "
                   "checkout's root when run from one, else the working folder)")
    b.add_argument("--cross-check", type=Path, default=None, metavar="DIR", dest="cross_check",
                   help="also write the FMI cross-check package: DIR/<Model>/ with <Model>.fmu, "
                   "<Model>_ref.csv, <Model>_in.csv, <Model>_ref.opt, ReadMe.txt")
    b.set_defaults(func=_build)

    r = add(sub, "run", parents=[shared("ssv", "set", "stop-time", "step", "out", "output-interval",
                                        "no-progress")])
    r.add_argument("ssp", type=Path, help="SSP archive, e.g. ssp/pole_crossing.ssp")
    r.add_argument("--no-plots", action="store_true", help="do not write the PNG figures")
    r.set_defaults(func=_run)

    rc = add(sub, "record", parents=[shared("ssv", "set", "stop-time", "step", "no-progress")])
    rc.add_argument("ssp", type=Path, help="scenario SSP archive, e.g. ssp/loop.ssp")
    rc.add_argument("--out", type=out_path, required=True, metavar="F",
                    help="record file (.csv or .npz; .bag ROS 1 or .mcap: sensor_msgs/Imu on /imu/data); "
                    "the Ins parameters go to F's stem + .ins.ssv")
    rc.add_argument("--format", choices=RECORD_FORMATS, default="auto",
                    help="record format (default from F's suffix; rosbag2-mcap / rosbag2-sqlite3: a "
                    "rosbag2 directory F)")
    rc.add_argument("--force", action="store_true",
                    help="replace an existing F stem + .ins.ssv that holds other parameters")
    rc.set_defaults(func=_record)

    m = add(sub, "montecarlo", parents=[shared("ssv", "set", "stop-time", "out", "no-progress")])
    m.add_argument("ssp", type=Path, help="SSP archive, e.g. ssp/pole_crossing.ssp")
    m.add_argument("--seeds", type=int, default=20, metavar="N", help="seeds 1..N (default 20)")
    jobs_option(m, default=1)
    m.add_argument("--force", action="store_true",
                   help="with --out: replace the runs of a Monte Carlo with other settings there")
    m.add_argument("--runner", choices=("fmu", "direct"), default="fmu",
                   help="co-simulate the SSP (fmu) or run the same computation without FMI (direct)")
    m.set_defaults(func=_montecarlo)


def _build(args) -> int:
    from ..fmubuild.crosscheck import write_cross_check  # noqa: PLC0415 - the command's machinery, when run
    from ..fmubuild.project import build_all  # noqa: PLC0415

    if args.root is not None:
        writable_dir("--out", args.root)
    if args.cross_check is not None:
        writable_dir("--cross-check", args.cross_check)
    result = build_all(root=args.root, force=args.force)
    for comp, path in result["fmus"].items():
        print(f"FMU      {comp:<10} {path}")
    for path in result["sources"]:
        print(f"source   {path}")
    for scen, path in result["archives"].items():
        print(f"archive  {scen:<10} {path}")
    if args.cross_check is not None:
        for model, folder in write_cross_check(args.cross_check, result["fmus"]).items():
            print(f"check    {model:<10} {folder}")
    return EXIT_OK


def _fmt(x) -> str:
    return f"{x:.6g}"


def _seconds(t: float) -> str:
    """A time for people: 2008.09, not 2008.0900000000001 (12 significant digits at most)."""
    return f"{float(t):.12g}"


def run_out(args) -> Path:
    """The output folder of ``run``: ``--out``, else ``results/<SSP file name>`` or the next free
    ``results/<name>-<k>`` (sins_fmu.fileio.default_output_dir)."""
    return writable_dir("--out", args.out if args.out is not None else default_output_dir(args.ssp.stem))


def _run(args) -> int:
    from .. import navigation  # noqa: PLC0415 - the command's machinery, when run
    from ..playback import recorder as record  # noqa: PLC0415
    from ..runs import prepare_run  # noqa: PLC0415

    out = run_out(args)
    # prepared once; a playback system's stop time comes from its record, so it is not required here
    with prepare_run(args.ssp, ssv=args.ssv, sets=args.sets, stop_time=args.stop_time, step_s=args.step,
                     output_interval_s=args.output_interval, record_components=(navigation.TRUTH, navigation.INS),
                     require_stop=False) as run:
        playback = run.kind == "playback"
        if playback:
            pb = record.playback_parameters(args.ssp, args.ssv, args.sets, setup=run.setup)
        else:
            if args.stop_time is None and run.setup.structure.stop_time is None:
                raise InputError(f"{args.ssp}: no stop time (give --stop-time; the SSD has no "
                                 "DefaultExperiment stopTime)")
            summary = navigation.run_prepared(run, out, progress=not args.no_progress, plots=not args.no_plots)
    if playback:  # ImuPlayback in the system: the record's Ins initial state and stop time, truth errors
        summary = record.playback_run(args.ssp, pb, ssv=args.ssv, sets=args.sets,
                                      stop_time=args.stop_time, out_dir=out,
                                      output_interval_s=args.output_interval, step_s=args.step,
                                      progress=not args.no_progress, plots=not args.no_plots)
        print(f"playback: {summary['playback']}")
    print(f"{summary['scenario']}: {summary['steps']} steps of {_seconds(summary['step_s'])} s to "
          f"{_seconds(summary['stop_time_s'])} s in {summary['wall_s']:.1f} s wall -> {out}")
    if all(v is None for v in summary["final"].values()):
        print("  no navigation errors: the system has no truth to compare the Ins with")
    else:
        for key in summary["final"]:     # sins_core.errors.ERROR_KEYS, in their order
            final, peak = summary["final"][key], summary["max_abs"][key]
            print(f"  {key:<23} final {_fmt(final) if final is not None else '-':>12}   "
                  f"max|.| {_fmt(peak) if peak is not None else '-':>12}")
    for e in summary["events"]:
        print(f"  event t = {_seconds(e['t_s'])} s: {e['what']}")
    return EXIT_OK


def _record(args) -> int:
    from ..playback import recorder as record  # noqa: PLC0415 - the command's machinery, when run

    writable_file("--out", args.out)
    s = record.record(args.ssp, args.out, ssv=args.ssv, sets=args.sets, stop_time=args.stop_time,
                      step_s=args.step, progress=not args.no_progress, fmt=args.format, force=args.force)
    print(f"{s['scenario']}: {s['rows']} rows of {s['step_s']} s to {s['stop_time_s']} s -> "
          f"{s['record']} (Ins parameters: {s['ins_ssv']})")
    return EXIT_OK


def _montecarlo(args) -> int:
    from ..studies import montecarlo  # noqa: PLC0415 - the command's machinery, when run
    from .batch import batch_out  # noqa: PLC0415

    kw = dict(stop_time=args.stop_time, ssv=args.ssv, sets=args.sets, runner=args.runner)
    out = batch_out(args, f"mc_{args.ssp.stem}", range(1, args.seeds + 1), kw)
    s = montecarlo.monte_carlo(args.ssp, range(1, args.seeds + 1), out, jobs=args.jobs,
                               progress=not args.no_progress, force=args.force, **kw)
    print(f"{s['scenario']}: {s['ok']} of {s['runs']} runs ok -> {out}")
    print((out / "mc_table.md").read_text(), end="")
    return EXIT_OK if s["ok"] == s["runs"] else EXIT_SIMULATION
