"""``sins-fmu imu-spec``: datasheet figures <-> an Imu parameter set (SSV), Kalibr ``imu.yaml``.

``sins-fmu imu-spec make [--arw DEG/RTH --vrw M/S/RTH --gyro-bi DEG/H --accel-bi MG
--convention adev-min|ieee --gyro-rrw --accel-rrw --tc S --gyro-bias DEG/H --accel-bias MG
--gyro-sf PPM --accel-sf PPM --gyro-mis MRAD --accel-mis MRAD | --kalibr imu.yaml] --out F.ssv``
    writes the Imu parameters of the figures (``sins_fmu.noise.imu_spec``: the Gauss-Markov B whose
    model Allan deviation has its floor at the quoted bias instability), or of a Kalibr file;
``sins-fmu imu-spec show F.ssv [--convention ...] [--kalibr OUT.yaml]``
    prints an Imu SSV (a preset of ssp/imu/, or any) in datasheet figures, optionally as Kalibr.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ..noise.spec_ranges import CONVENTIONS, range_text
from .catalog import add
from .exits import EXIT_OK, writable_file
from .options import out_path

_FIGURES = (("arw", "DEG/RTH", "gyro angle random walk, deg/sqrt(h)"),
            ("vrw", "M/S/RTH", "accelerometer velocity random walk, m/s/sqrt(h)"),
            ("gyro-bi", "DEG/H", "gyro bias instability, deg/h (see --convention)"),
            ("accel-bi", "MG", "accelerometer bias instability, mg (see --convention)"),
            ("gyro-rrw", "DEG/H/RTH", "gyro rate random walk, deg/h/sqrt(h)"),
            ("accel-rrw", "M/S/H/RTH", "accelerometer acceleration random walk, m/s/h/sqrt(h)"),
            ("tc", "S", "correlation time of the bias instability, s (default: chosen, the flattest floor "
             "at the quoted minimum; docs/imu_spec.md)"),
            ("accel-tc", "S", "accelerometer correlation time, s (default: --tc if given, else chosen)"),
            ("gyro-bias", "DEG/H", "gyro bias, deg/h"), ("accel-bias", "MG", "accelerometer bias, mg"),
            ("gyro-sf", "PPM", "gyro scale-factor error, ppm"), ("accel-sf", "PPM", "accelerometer scale factor, ppm"),
            ("gyro-mis", "MRAD", "gyro misalignment of each axis pair, mrad"),
            ("accel-mis", "MRAD", "accelerometer misalignment of each axis pair, mrad"),
            ("rate", "HZ", "update rate written to a Kalibr file (default 100)"))


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = add(subparsers, "imu-spec")
    sub = p.add_subparsers(dest="spec_command", metavar="ACTION")
    sub.required = True
    m = sub.add_parser("make", help="an Imu SSV from datasheet figures or a Kalibr imu.yaml")
    for name, metavar, text in _FIGURES:
        figure = {"tc": "t_c", "accel-tc": "accel_t_c", "rate": "rate_hz"}.get(name, name.replace("-", "_"))
        m.add_argument(f"--{name}", type=float, default=None, metavar=metavar,
                       help=f"{text}; {range_text(figure)}")
    m.add_argument("--convention", choices=CONVENTIONS, default="adev-min",
                   help="the bias instability quoted is the ADEV minimum (default) or the IEEE 952 B")
    m.add_argument("--kalibr", type=Path, default=None, metavar="IMU.yaml", help="read a Kalibr imu.yaml")
    m.add_argument("--source", default="", help="where the figures come from (written into the SSV)")
    m.add_argument("--out", type=out_path, required=True, metavar="F.ssv", help="the Imu parameter set")
    s = sub.add_parser("show", help="an Imu SSV in datasheet figures")
    s.add_argument("ssv", type=Path, help="Imu parameter set, e.g. ssp/imu/adis16405.ssv")
    s.add_argument("--convention", choices=CONVENTIONS, default="adev-min",
                   help="print the bias instability as the ADEV minimum (default) or the IEEE 952 B")
    s.add_argument("--kalibr", type=Path, default=None, metavar="OUT.yaml", help="also write a Kalibr imu.yaml")
    s.add_argument("--topic", default="/imu/data", help="rostopic of the Kalibr file")
    return p


def _make(args) -> int:
    from ..noise.imu_spec import (  # noqa: PLC0415 - the machinery once the command runs
        Datasheet,
        check_figure,
        describe,
        from_kalibr,
        read_ssv_datasheet,
        write_preset,
    )

    writable_file("--out", args.out)
    if args.kalibr is not None:
        ds = from_kalibr(args.kalibr)
        # a file name may hold what an XML comment cannot (a line break): such characters as '?'
        source = args.source or "Kalibr " + "".join(c if c.isprintable() else "?" for c in str(args.kalibr))
    else:
        names = {"tc": "t_c", "accel_tc": "accel_t_c", "rate": "rate_hz"}
        kw = {}
        for option, _, _ in _FIGURES:
            v = getattr(args, option.replace("-", "_"))
            if v is not None:
                name = names.get(option.replace("-", "_"), option.replace("-", "_"))
                kw[name] = check_figure(name, v, f"--{option}")
        ds = Datasheet(bi_convention=args.convention, **kw)
        source = args.source or "datasheet figures given to sins-fmu imu-spec make"
    out = write_preset(args.out, ds, source)
    print(f"ssv      {out}")
    # read back: the model's floor is the quoted figure, and the chosen correlation times show
    for line in describe(read_ssv_datasheet(out, ds.bi_convention)):
        print(f"  {line}")
    return EXIT_OK


def _show(args) -> int:
    from ..noise.imu_spec import (  # noqa: PLC0415 - the machinery once the command runs
        describe,
        preset_source,
        read_ssv_datasheet,
        write_kalibr,
    )

    ds = read_ssv_datasheet(args.ssv, args.convention)
    src = preset_source(args.ssv)
    print(f"{args.ssv}" + (f"  (source: {src})" if src else ""))
    for line in describe(ds):
        print(f"  {line}")
    if args.kalibr is not None:
        writable_file("--kalibr", args.kalibr)
        print(f"kalibr   {write_kalibr(args.kalibr, ds, args.topic)}")
    return EXIT_OK


def main_imu_spec(args) -> int:
    return _make(args) if args.spec_command == "make" else _show(args)


def add_parsers(sub) -> None:
    """Add the command to the subparsers ``sub`` (sins_fmu.cli builds it only when it is named)."""
    add_parser(sub).set_defaults(func=main_imu_spec)
