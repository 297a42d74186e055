"""``sins-fmu allan fit|synth``: Allan analysis of a recorded IMU file and noise synthesis.

``add_parser(subparsers)`` adds the ``allan`` command to ``sins_fmu.cli``, ``main_allan(args)``
runs it (bad input raises ``InputError``: exit code 2, :mod:`sins_fmu.cli.exits`).

The command parses and prints; the fit itself is the library's,
``sins_fmu.noise.record_fit.fit_record`` (also ``sins_fmu.allan_fit``), and the synthesis
``sins_fmu.noise.synthesis.synthesize_channels``.

``sins-fmu allan fit FILE [--format csv|npz|psins|mat|bag] [--topic T --stamp header|receive]
[--t-start S --t-end S] [--tau-min S --tau-max S] [--fit-range LO:HI] [--fit-q] [--empirical]
[--reps R] [--ssv OUT.ssv] [--out DIR] [--seed N] [--no-plots]``
    prints the coefficients with 1-sigma uncertainties and, per channel, the tau ranges that are
    noise-dominated, fitted empirically but motion-dominated, motion-dominated and not
    reproduced, and where the model reproduces the record (``sins_fmu.noise.result``), then where
    the Allan deviation of R synthesized realizations agrees with the record.  ``--fit-range
    LO:HI`` is the stated-range mode (``sins_fmu.noise.stated_range``): every tau in [LO, HI] is
    fitted, without the noise ceiling, by weighted least squares or, where that leaves a tau
    outside the tolerance, by the minimax fit; the coefficients then describe the record
    empirically over that range (a channel no sum of noise terms can reproduce over all of it
    is fitted over the longest run it can, and the output says why); writes
    ``DIR/allan_<stem>.png`` (recorded vs synthesized, figure 3), ``DIR/synth_<stem>.png``
    (synthesized signals, figure 4), ``DIR/allan_<stem>.csv`` (the curves and the per-tau
    classification) and optionally the Imu parameter set (SSV).  A record that moves, so that
    no noise fit is possible, is one error line naming the static window that fits, e.g.
    ``give --t-end 1000``.
Every fit also writes ``DIR/allan.json`` (``sins_fmu.noise.readoff.allan_json``): per channel
the unit, the fitted N, B, K, Q, t_c with their ``*_sigma``, and the datasheet read-offs (N at
tau = 1 s, the ADEV minimum and its tau, bias_instability = adev_min / 0.664; over the taus of
``--tau-min``/``--tau-max`` when given), all SI; the printed report shows both in datasheet units.
``sins-fmu allan synth (--ssv F | --coef SPEC ...) --duration S --rate HZ [--seed N] --out CSV
[--plot PNG]``
    writes the increments as a record in the CSV dialect of docs/playback.md (``# kind =
    increment``, ``t[s],dtheta_x[rad],...,dv_z[m/s]``, SI, repr floats; a first node at t = 0 whose
    increments are unused, then one row per synthesized interval), which ``allan fit``, ImuPlayback
    and the recorder share; channels not synthesized are written as zero and left out of the
    ``# channels =`` line, so that ``allan fit`` analyses only the others.
    SPEC: ``CHANNEL:N=..,B=..,t_c=..,K=..,Q=..,q=..`` (SI; CHANNEL gyro_x..accel_z, or gyro /
    accel for all three axes); omitted coefficients are 0 (t_c 100 s).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from sins_core.noise import AllanCoefficients
from sins_core.units import DEG_PER_RAD

from ..exceptions import InputError
from ..noise.imu_ssv import check_coefficients, read_imu_ssv
from ..noise.plots import plot_signals
from ..noise.readoff import SI_UNITS, datasheet_lines
from ..noise.record_fit import RANGE_REPS, REPS, default_out_dir, fit_record
from ..noise.records import CHANNELS, DT_RANGE_S, FORMATS
from ..noise.result import agreement_tolerance
from ..noise.synthesis import MAX_SYNTH_SAMPLES, synthesize_channels, write_increments_csv
from .catalog import add
from .exits import EXIT_OK, writable_dir, writable_file
from .options import out_path

_COEFS = ("N", "B", "t_c", "K", "Q", "q")
_UNITS = {sensor: {**units, "t_c": "s", "q": units["Q"]} for sensor, units in SI_UNITS.items()}
_REASONS = {"shape": "no sum of noise terms has this shape",
            "tilt": "a tilt seen alike by gyros and accelerometers",
            "excess": "the record is above the noise model"}

#: the most synthesized realizations ``allan fit --reps`` averages
MAX_REPS = 1024


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``allan`` (with ``fit`` and ``synth``) to an argparse subparsers object."""
    a = add(subparsers, "allan")
    sub = a.add_subparsers(dest="allan_command", metavar="ACTION")
    sub.required = True
    f = sub.add_parser("fit", help="fit N, B (t_c), K, Q to a recorded file")
    f.add_argument("file", type=Path, help="record, as playback reads it (docs/playback.md): CSV, .npz, "
                   "PSINS .imu/.mat, ROS bag (.bag, .mcap, .db3, rosbag2 directory); or the older "
                   "Allan CSV (t_s, gx[...]; deprecated)")
    f.add_argument("--format", choices=FORMATS, default=None,
                   help="file format (default from the suffix; a rosbag2 directory: bag)")
    f.add_argument("--topic", default="auto", help="ROS bag: the sensor_msgs/Imu topic (default: the "
                   "only one)")
    f.add_argument("--stamp", choices=("header", "receive"), default="header",
                   help="ROS bag: times from header.stamp (default) or the receive time")
    f.add_argument("--t-start", type=_finite, default=None, metavar="S", help="window start (s)")
    f.add_argument("--t-end", type=_finite, default=None, metavar="S", help="window end (s)")
    f.add_argument("--tau-min", type=_positive, default=None, metavar="S",
                   help="smallest tau used in the fit (s)")
    f.add_argument("--tau-max", type=_positive, default=None, metavar="S",
                   help="largest tau used in the fit (s; at most duration / 8)")
    f.add_argument("--fit-range", type=_fit_range, default=None, metavar="LO:HI",
                   help="stated-range mode: fit every tau in LO..HI s (no noise ceiling; "
                   "weighted least squares, minimax where that misses the tolerance) so that "
                   "the model reproduces the record over the whole range; the coefficients "
                   "are then an empirical description of the record there")
    f.add_argument("--fit-q", action="store_true", help="fit the tau^-2 term as the count q "
                   "(Q fixed at 0) instead of fixing q to the file's LSB (PSINS) and fitting Q")
    f.add_argument("--empirical", action="store_true", help="let the model exceed the record "
                   "at taus outside the fit (default: it stays below the record at every tau, "
                   "since motion only adds)")
    f.add_argument("--reps", type=_reps, default=None, metavar="R", help=f"synthesized (1 to {MAX_REPS}) "
                   f"realizations averaged for the comparison (default {REPS}; {RANGE_REPS} with "
                   "--fit-range, whose minimax fits sit near the tolerance at 90 s)")
    f.add_argument("--ssv", type=Path, default=None, metavar="OUT.ssv",
                   help="write the fitted Imu noise parameters as an SSV")
    f.add_argument("--out", type=out_path, default=None, metavar="DIR",
                   help="folder for plots and the curve table (default results/allan/<stem>)")
    f.add_argument("--seed", type=_seed, default=0, help="seed of the synthesized comparison (0 to 2^63 - 1)")
    f.add_argument("--no-plots", action="store_true", help="no figures, no synthesis")
    s = sub.add_parser("synth", help="synthesize noise increments from coefficients")
    src = s.add_mutually_exclusive_group(required=True)
    src.add_argument("--ssv", type=Path, default=None, metavar="F",
                     help="Imu noise parameter set (as written by 'allan fit --ssv')")
    src.add_argument("--coef", action="append", default=None, metavar="SPEC",
                     help="CHANNEL:N=..,B=..,t_c=..,K=..,Q=..,q=.. (repeatable)")
    s.add_argument("--duration", type=float, required=True, metavar="S",
                   help=f"length (s; --duration x --rate at most {MAX_SYNTH_SAMPLES} samples)")
    s.add_argument("--rate", type=float, required=True, metavar="HZ",
                   help=f"sampling rate ({1.0 / DT_RANGE_S[1]:g} to {1.0 / DT_RANGE_S[0]:g} Hz)")
    s.add_argument("--seed", type=_seed, default=0, help="random seed (default 0; 0 to 2^63 - 1)")
    s.add_argument("--out", type=out_path, required=True, metavar="CSV", help="output CSV")
    s.add_argument("--plot", type=Path, default=None, metavar="PNG",
                   help="also plot the synthesized signals")
    return a


def _finite(text: str) -> float:
    x = float(text)
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return x


def _positive(text: str) -> float:
    x = _finite(text)
    if not x > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return x


def _reps(text: str) -> int:
    n = int(text)
    if not 1 <= n <= MAX_REPS:
        raise argparse.ArgumentTypeError(f"{text!r} must be from 1 to {MAX_REPS}")
    return n


def _seed(text: str) -> int:
    t = text.strip()
    if not (t.isascii() and t.isdigit()) or len(t) > 19 or int(t) >= 2 ** 63:
        raise argparse.ArgumentTypeError(f"{text[:30]!r} must be a whole number from 0 to 2^63 - 1")
    return int(t)


def _fit_range(text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    try:
        out = (float(lo), float(hi))
    except ValueError:
        out = None
    if not sep or out is None or not all(math.isfinite(v) for v in out) \
            or not 0 < out[0] < out[1]:
        raise argparse.ArgumentTypeError(f"{text!r}: expected LO:HI in s with 0 < LO < HI")
    return out


def parse_coef_specs(specs) -> dict:
    """``["gyro:N=1e-5,B=2e-6", "accel_x:N=1e-4"]`` -> ``{channel: AllanCoefficients}``."""
    out = {}
    for spec in specs:
        name, sep, body = spec.partition(":")
        name = name.strip()
        chans = [c for c in CHANNELS if c.startswith(name + "_")] if name in ("gyro", "accel") \
            else ([name] if name in CHANNELS else [])
        if not sep or not chans:
            raise InputError(f"--coef {spec!r}: expected CHANNEL:N=..,B=.. with CHANNEL one of "
                             f"{', '.join(CHANNELS)}, gyro, accel")
        kw = {}
        for item in filter(None, (p.strip() for p in body.split(","))):
            k, eq, v = item.partition("=")
            k = k.strip()
            if not eq or k not in _COEFS:
                raise InputError(f"--coef {spec!r}: {item!r} is not one of N=, B=, t_c=, K=, "
                                 f"Q=, q=")
            try:
                kw[k] = float(v)
            except ValueError:
                raise InputError(f"--coef {spec!r}: {k} = {v!r} is not a number") from None
        try:
            coef = AllanCoefficients(**kw)
        except ValueError as e:
            raise InputError(f"--coef {spec!r}: {e}") from None
        for c in chans:
            out[c] = check_coefficients(c, coef, f"--coef {spec!r}")
    return out


def _fmt(value, err) -> str:
    if err is None or not math.isfinite(err):
        return f"{value:.4g} (fixed)" if value else "0"
    return f"{value:.4g} ± {err:.2g}" if value > 0 else f"0 (< {err:.2g})"


def _ranges(ranges) -> str:
    return ", ".join(f"{lo:.3g}-{hi:.3g}" if lo != hi else f"{lo:.3g}" for lo, hi in ranges) \
        or "none"


def _print_fits(rec, fits, fixed_q: bool, tau_min=None, tau_max=None) -> None:
    print(f"{rec.source}: {len(rec.t_s)} samples at {rec.rate_hz:g} Hz, "
          f"{rec.span_text()}"
          + ("; q fixed to the file's LSB" if fixed_q else ""))
    for ch, f in fits.items():
        kind = ch.split("_")[0]
        u = _UNITS[kind]
        c = f.coefs
        print(f"{ch}:")
        for k in _COEFS:
            v, e = getattr(c, k), f.err[k]
            if k in f.fixed:
                text = f"{v:.4g} (fixed)"
            elif k == "t_c" and c.B == 0:
                text = "- (no bias-instability term)"
            else:
                text = _fmt(v, e)
            print(f"  {k:<4}{text:<28} {u[k]}")
        if kind == "gyro":
            print(f"  (N = {c.N * DEG_PER_RAD * 60:.3g} deg/sqrt(h), "
                  f"B = {c.B * DEG_PER_RAD * 3600:.3g} deg/h, "
                  f"Q = {c.Q * DEG_PER_RAD * 3600:.3g} arcsec)")
        lo, hi = f.fitted_range()
        how = "" if f.fit_range is None else (
            ", weighted least squares" if f.estimator == "wls" else ", minimax") + \
            f", worst deviation {f.max_dev:.2f} of the tolerance"
        print(f"  fitted {int(f.fitted.sum())} taus in {lo:.3g}-{hi:.3g} s, "
              f"chi2/dof {f.chi2_red:.2f}{how}")
        if f.fit_range is not None:
            rlo, rhi = f.fit_range
            ok = f.reached == (float(f.curve.taus[f.fitted][0]),
                               float(f.curve.taus[f.fitted][-1])) and \
                f.reached[0] <= max(rlo, f.curve.taus[0]) * 1.3 and f.reached[1] >= rhi / 1.3
            reach = f.ranges(f.fitted & f.agree)
            print(f"  stated range {rlo:g}-{rhi:g} s: the model reproduces {_ranges(reach)} s"
                  + ("" if ok else " only (see the notes)")
                  + "; EMPIRICAL description of the record there, not a noise specification")
        print(f"  model reproduces the record (+-25 %, 2 sigma at long tau) at tau (s): "
              f"{_ranges(f.agreement_ranges())}")
        print(f"  noise-dominated                        tau (s): {_ranges(f.noise_ranges())}")
        print(f"  fitted empirically, motion-dominated   tau (s): "
              f"{_ranges(f.empirical_ranges())}{_why(f, f.empirical)}")
        print(f"  motion-dominated, not reproduced       tau (s): "
              f"{_ranges(f.unreproduced_motion_ranges())}{_why(f, f.unreproduced)}")
        band = f.ranges(f.reason == "bandwidth")
        if band:
            print(f"  bandwidth-limited (sensor filter), not fitted tau (s): {_ranges(band)}")
        below = f.ranges(f.reason == "below")
        if below:
            print(f"  model ABOVE the record                 tau (s): {_ranges(below)}  "
                  f"(overestimates the noise there: impossible for sensor noise)")
        for line in datasheet_lines(ch, f, tau_min, tau_max):
            print(line)
        for note in f.notes:
            print(f"  note: {note}")


def _print_synth(fits, synth, reps) -> None:
    print(f"synthesized from the fits (mean of {reps} realizations as long as the record) vs "
          f"recorded, within +-25 % (2 sigma at long tau):")
    for ch, f in fits.items():
        ratio = synth[ch].adev / f.curve.adev
        ok = np.abs(ratio - 1.0) <= agreement_tolerance(f.curve.adev, f.curve.err, reps)
        print(f"  {ch:<8} agree at tau (s): {_ranges(f.ranges(ok))}")


def _why(f, mask) -> str:
    kinds = [k for k in _REASONS if np.any(mask & (f.reason == k))]
    return f"  ({'; '.join(f'{k}: {_REASONS[k]}' for k in kinds)})" if kinds else ""


def _fit(args) -> int:
    """``allan fit``: check the outputs, fit (``sins_fmu.noise.record_fit.fit_record``), print the
    report and the files written."""
    out = writable_dir("--out", args.out if args.out is not None else default_out_dir(args.file))
    if args.ssv is not None:
        writable_file("--ssv", args.ssv)
    result = fit_record(args.file, out, fmt=args.format, topic=args.topic, stamp=args.stamp,
                        t_start=args.t_start, t_end=args.t_end, tau_min=args.tau_min, tau_max=args.tau_max,
                        fit_range=args.fit_range, fit_q=args.fit_q, empirical=args.empirical, reps=args.reps,
                        seed=args.seed, plots=not args.no_plots, ssv=args.ssv)
    for note in result.notes:
        print(f"note: {note}")
    _print_fits(result.record, result.fits, result.fixed_q, args.tau_min, args.tau_max)
    files = result.files
    print(f"json     {files['json']}")
    if "ssv" in files:
        print(f"ssv      {files['ssv']}")
    if result.synth:
        _print_synth(result.fits, result.synth, result.reps)
        print(f"figure   {files['allan_figure']}")
        print(f"figure   {files['synth_figure']}")
    print(f"table    {files['table']}")
    return EXIT_OK


def _synth(args) -> int:
    writable_file("--out", args.out)
    if args.plot is not None:
        writable_file("--plot", args.plot)
    if args.ssv is not None:
        coefs = {c: check_coefficients(c, v, str(args.ssv)) for c, v in read_imu_ssv(args.ssv).items()}
    else:
        coefs = parse_coef_specs(args.coef)
    t, inc = synthesize_channels(coefs, args.rate, args.duration, args.seed)
    print(f"csv      {write_increments_csv(args.out, t, inc, t0=0.0)}  ({len(t)} samples, "
          f"{', '.join(inc)})")
    if args.plot is not None:
        rates = {c: v * args.rate for c, v in inc.items()}
        print(f"figure   {plot_signals(t, rates, args.plot)}")
    return EXIT_OK


def main_allan(args) -> int:
    """Run ``allan fit`` / ``allan synth``; return the exit code."""
    return _fit(args) if args.allan_command == "fit" else _synth(args)


def add_parsers(sub) -> None:
    """Add the command to the subparsers ``sub`` (sins_fmu.cli builds it only when it is named)."""
    add_parser(sub).set_defaults(func=main_allan)
