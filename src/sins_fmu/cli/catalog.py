"""The commands of ``sins-fmu``: name, module, one-line help, description and example, in one table
that imports nothing, so that ``sins-fmu --help`` and a mistyped command line answer at once (the
module of a command is imported only when that command is given)."""

from __future__ import annotations

import argparse
import textwrap
from typing import NamedTuple


class Command(NamedTuple):
    module: str       # sins_fmu.cli.<module> adds the sub-parser (add_parser(sub, name))
    help: str
    description: str
    example: str


COMMANDS = {
    "build": Command(
        "commands", "build the FMUs, the SSD/SSV sources and the SSP archives",
        "Build fmus/*.fmu (pythonfmu, with the C bootstrap where a compiler exists), ssp/*.ssd, *.ssv and "
        "the SSP archives: in the checkout, else in the working folder or --out.",
        "sins-fmu build --out ~/sins"),
    "run": Command(
        "commands", "run an SSP archive with the fmpy-based master",
        "Step the SSP's FMUs at its step (0.01 s) and write result.csv, summary.json, errors.png and "
        "errors_log.png; a playback SSP (ImuPlayback) runs to the record's end.",
        "sins-fmu run ssp/loop.ssp --ssv ssp/ideal_sensors.ssv --out results/loop_ideal"),
    "record": Command(
        "commands", "write a scenario's IMU outputs and truth as a playback record",
        "Run Trajectory and Imu of a scenario SSP and write the IMU samples and the truth as a record "
        "(.csv, .npz, ROS .bag / .mcap) with the Ins's initial conditions in <stem>.ins.ssv.",
        "sins-fmu record ssp/loop.ssp --out results/rec.npz --stop-time 600"),
    "montecarlo": Command(
        "commands", "Monte Carlo over IMU seeds and initial alignment errors",
        "Run seeds 1..N (Imu.seed = k, initial heading N(0, 1 deg), pitch and roll N(0, 0.1 deg)) and "
        "write the median and 5-95 % band of every final error (mc_table.md) and the envelopes.",
        "sins-fmu montecarlo ssp/loop.ssp --seeds 20 --jobs 2 --runner direct"),
    "batch": Command(
        "batch", "Monte Carlo seeds and parameter sweeps on Dask, resumable",
        "Every (sweep point, seed) pair as one Dask task, on a local cluster or --scheduler; an "
        "interrupted batch resumes without recomputing its finished runs.",
        "sins-fmu batch ssp/loop.ssp --seeds 5 --sweep Ins.align_end_s=300:500:3"),
    "budget": Command(
        "budget", "error budget: final navigation errors per sensor-error source",
        "One sensor-error source at a time at its default (the paper's value), all together, and "
        "their root-sum-square: budget.csv and budget.md.",
        "sins-fmu budget loop --jobs 2"),
    "allan": Command(
        "allan", "Allan-variance noise analysis of recorded IMU data, and noise synthesis",
        "fit: the Allan deviation of a static record and the fitted N, B (t_c), K, Q with datasheet "
        "read-offs; synth: noise increments from coefficients.",
        "sins-fmu allan fit data/psins/lasergyro.imu --out results/allan_lasergyro"),
    "imu-spec": Command(
        "imu_spec", "datasheet figures <-> Imu parameter set (SSV), Kalibr imu.yaml",
        "make: an Imu SSV from datasheet figures or a Kalibr imu.yaml; show: an Imu SSV in datasheet "
        "figures.",
        "sins-fmu imu-spec show ssp/imu/adis16405.ssv"),
}


def add(sub, name: str, **kwargs) -> argparse.ArgumentParser:
    """The sub-parser of command ``name`` with its help, description and example (the example
    on one line, to copy)."""
    c = COMMANDS[name]
    return sub.add_parser(name, help=c.help, description=textwrap.fill(c.description, 78),
                          epilog=f"example:\n  {c.example}", formatter_class=argparse.RawDescriptionHelpFormatter,
                          **kwargs)
