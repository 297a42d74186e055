"""The public Python API of sins-fmu, exported from :mod:`sins_fmu` (docs/api.md is generated from
these docstrings, and a test keeps the two equal).

Everything else in the package is internal: its names may change between versions. Importing
:mod:`sins_fmu` is light; each function imports what it needs when called.

Units are SI throughout (s, m, m/s, rad, rad/s, m/s^2) unless a name says otherwise (``_deg``).
Navigation errors are those of ``sins_core.errors`` (docs/conventions.md, "Errors"): position
errors north / east in the truth's grid frame (continuous through the pole), altitude error up,
attitude errors as the small rotation of ``C_b^e`` in the navigation frame (``pitch_deg``,
``roll_deg``, ``heading_deg``) and as differences of the reported angles (``*_output_deg``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Mapping, Sequence

#: the functions of the API, in the order of docs/api.md (the class ``Run``: sins_fmu.runs)
__all__ = ["run", "record", "montecarlo", "budget", "allan_fit", "build", "read_record", "write_ssv",
           "prepare_run"]


def run(ssp, *, ssv: Sequence = (), sets: Sequence[str] = (), stop_time: float | None = None,
        step_s: float | None = None, output_interval_s: float = 1.0, out_dir=None,
        progress: bool = True, plots: bool = True, record: Sequence[str] | None = None) -> dict:
    """Run an SSP through its FMUs, as ``sins-fmu run`` does.

    Parameters
    ----------
    ssp : path-like
        The SSP archive, e.g. ``"ssp/loop.ssp"``.
    ssv : sequence of path-like, optional
        Parameter sets (``Component.parameter`` names), applied after the SSP's own bindings.
    sets : sequence of str, optional
        ``"Component.parameter=value"`` overrides, applied last; the value is parsed by the
        variable's type and is in its unit (SI).
    stop_time : float, optional
        Stop time, s. Default: the SSP's DefaultExperiment (a playback run: the record's end).
    step_s : float, optional
        Communication step, s. Default: the SSP's, else 0.01.
    output_interval_s : float, optional
        Interval of the rows of ``result.csv``, s; a whole number of steps.
    out_dir : path-like, optional
        Output folder. Default ``results/<scenario>``.
    progress, plots : bool, optional
        Show a progress bar; write ``errors.png`` and ``errors_log.png``.
    record : sequence of str, optional
        Further ``"Component.variable"`` outputs to record.

    Returns
    -------
    dict
        The contents of ``summary.json``: ``"status"``, ``"final"`` and ``"max_abs"`` (the
        navigation errors at the stop time and their largest magnitudes over the recorded rows:
        ``north_m``, ``east_m``, ``horizontal_m``, ``alt_m`` in m; ``pitch_deg``, ``roll_deg``,
        ``heading_deg`` and the ``*_output_deg`` differences in deg), ``"events"`` (the Ins's
        algorithm switches, ``t_s`` in s), ``"parameters"`` (the effective values).

    Raises
    ------
    sins_fmu.exceptions.InputError
        Bad input (nothing written); the message names the file, option or parameter.
    sins_fmu.exceptions.SimulationError
        An FMU failed (``summary.json`` says ``"failed"`` and why).
    """
    from .navigation import run as _run  # noqa: PLC0415 - light import of sins_fmu

    return _run(ssp, ssv=ssv, sets=sets, stop_time=stop_time, out_dir=out_dir, output_interval_s=output_interval_s,
                step_s=step_s, progress=progress, record=record, plots=plots)


def record(ssp, out, *, ssv: Sequence = (), sets: Sequence[str] = (), stop_time: float | None = None,
           step_s: float | None = None, fmt: str = "auto", force: bool = False, progress: bool = False) -> dict:
    """Record a scenario's IMU outputs and truth, as ``sins-fmu record`` does.

    Parameters
    ----------
    ssp : path-like
        A scenario SSP (Trajectory -> Imu -> Ins).
    out : path-like
        The record: ``.csv``, ``.npz``, ``.bag`` or ``.mcap`` (or give ``fmt``). The Ins's initial
        conditions go to ``<out stem>.ins.ssv`` beside it.
    ssv, sets, stop_time, step_s :
        As for :func:`run`.
    fmt : str, optional
        ``auto`` (by the suffix of ``out``), ``csv``, ``npz``, ``ros1``, ``mcap``,
        ``rosbag2-mcap``, ``rosbag2-sqlite3``.
    force : bool, optional
        Replace an existing ``<out stem>.ins.ssv`` that holds other parameters.
    progress : bool, optional
        Show a progress bar.

    Returns
    -------
    dict
        ``"scenario"``, ``"rows"``, ``"step_s"`` (s), ``"stop_time_s"`` (s), ``"record"`` and
        ``"ins_ssv"`` (the paths written).
    """
    from .playback.recorder import record as _record  # noqa: PLC0415 - light import of sins_fmu

    return _record(ssp, out, ssv=ssv, sets=sets, stop_time=stop_time, step_s=step_s, progress=progress,
                   fmt=fmt, force=force)


def montecarlo(ssp, seeds: Iterable[int], out_dir, *, ssv: Sequence = (), sets: Sequence[str] = (),
               stop_time: float | None = None, runner: str = "fmu", jobs: int = 1,
               output_interval_s: float = 10.0, progress: bool = True) -> dict:
    """A Monte Carlo over IMU seeds and initial alignment errors, as ``sins-fmu montecarlo``.

    Run ``k`` sets ``Imu.seed = k`` and draws the initial heading error from N(0, 1 deg) and the
    pitch and roll errors from N(0, 0.1 deg).

    Parameters
    ----------
    ssp : path-like
        A scenario SSP.
    seeds : iterable of int
        The seeds, >= 0, each once.
    out_dir : path-like
        Output folder: ``runs/seed_<k>/``, ``mc_summary.json``, ``mc_table.md``,
        ``mc_envelopes.png``.
    ssv, sets, stop_time :
        As for :func:`run`.
    runner : {"fmu", "direct"}, optional
        ``fmu``: through the FMUs; ``direct``: the same computation without FMI (equal to
        1e-9 relative).
    jobs : int, optional
        Local worker processes (Dask); 1 runs in this process.
    output_interval_s : float, optional
        Interval of the recorded error histories, s.
    progress : bool, optional
        Show a progress bar.

    Returns
    -------
    dict
        The contents of ``mc_summary.json``: per error key its median and 5-95 % band
        (``"final"``), the run counts, the initial-error standard deviations.
    """
    from .studies.montecarlo import monte_carlo  # noqa: PLC0415 - light import of sins_fmu

    return monte_carlo(ssp, seeds, out_dir, stop_time=stop_time, ssv=ssv, sets=sets, jobs=jobs,
                       output_interval_s=output_interval_s, progress=progress, runner=runner)


def budget(case, *, sources: Sequence[str] | None = None, ssv: Sequence = (),
           sets: Sequence[str] | Mapping | None = None, stop_time: float | None = None, step_s: float = 0.01,
           runner: str = "direct", seed: int = 1, representative: bool = True, out_dir=None,
           jobs: int = 1) -> dict:
    """The error budget of a scenario, one sensor-error source at a time, as ``sins-fmu budget``.

    Parameters
    ----------
    case : str or path-like
        ``"loop"`` / ``"pole_crossing"`` (the kit's ``ssp/<case>.ssp``) or an SSP path.
    sources : sequence of str, optional
        Sources such as ``"gyro_bias"``, ``"accel_N"``, ``"gyro_mis_xy"``; default all.
    ssv, stop_time :
        As for :func:`run`.
    sets : sequence of str or mapping, optional
        Overrides of Trajectory and Ins parameters (and the Imu's correlation times).
    step_s : float, optional
        Step, s.
    runner : {"direct", "fmu"}, optional
        As for :func:`montecarlo`.
    seed : int, optional
        The Imu noise seed, the same in every run.
    representative : bool, optional
        Run terms whose default is 0 at a representative navigation-grade value.
    out_dir : path-like, optional
        Folder for ``budget.csv`` and ``budget.md``; None writes nothing.
    jobs : int, optional
        Local worker processes.

    Returns
    -------
    dict
        ``"rows"`` (per source its final signed errors: ``north_m``, ``east_m``,
        ``horizontal_m`` in m, ``pitch_deg``, ``roll_deg``, ``heading_deg``, ``psi_output_deg``
        in deg), ``"totals"`` (all sources at once, their RSS and their sum).
    """
    from .studies.budget import error_budget  # noqa: PLC0415 - light import of sins_fmu

    return error_budget(case, sources=sources, stop_time=stop_time, step_s=step_s, runner=runner,
                        overrides=sets, seed=seed, representative=representative, out_dir=out_dir, jobs=jobs,
                        ssv=ssv)


def allan_fit(record_path, out_dir=None, *, t_start: float | None = None, t_end: float | None = None,
              tau_min: float | None = None, tau_max: float | None = None, plots: bool = True) -> dict:
    """Allan deviation and noise fit of a static IMU record, as ``sins-fmu allan fit``.

    Parameters
    ----------
    record_path : path-like
        A record (CSV, npz, PSINS ``.imu``/``.mat``, ROS bag), as playback reads it.
    out_dir : path-like, optional
        Folder for ``allan.json``, ``allan_<record stem>.csv`` (the curves, per tau) and the
        plots ``allan_<record stem>.png``, ``synth_<record stem>.png``. Default
        ``results/allan/<record stem>``.
    t_start, t_end : float, optional
        The static window of the record to analyse, s of record time.
    tau_min, tau_max : float, optional
        Bounds of the fitted averaging times and of the read-offs, s.
    plots : bool, optional
        Write the plots (and synthesize noise from the fit for them).

    Returns
    -------
    dict
        The contents of ``allan.json``: ``"source"``, ``"rate_hz"``, ``"samples"`` and per channel
        (``"channels"``: ``gyro_x`` ... ``accel_z``) the ``"unit"`` of its rate (rad/s, m/s^2),
        the ``"fit"`` (N, B, K, Q, t_c and their ``*_sigma``, SI: N in unit sqrt(s), i.e.
        rad/s/sqrt(Hz) or m/s^2/sqrt(Hz), B in unit, K in unit/sqrt(s), Q in unit s, t_c in s) and
        the datasheet ``"readoff"`` (N at tau = 1 s, the Allan deviation minimum and its tau,
        the IEEE 952 bias instability).

    Raises
    ------
    sins_fmu.exceptions.InputError
        Bad input, in one line naming the file: a record that cannot be read, or one that moves
        so that no noise fit is possible (the message names the static window that fits, e.g.
        ``--t-end 1000``, i.e. ``t_end=1000``).
    """
    from .noise.record_fit import fit_record  # noqa: PLC0415 - light import of sins_fmu

    return fit_record(record_path, out_dir, t_start=t_start, t_end=t_end, tau_min=tau_min, tau_max=tau_max,
                      plots=plots).json


def build(out=None, *, force: bool = False) -> dict:
    """Build the FMUs, the SSD/SSV sources and the SSP archives, as ``sins-fmu build``.

    Parameters
    ----------
    out : path-like, optional
        Writes ``out/fmus/*.fmu`` and ``out/ssp/`` (with the sensor presets ``ssp/imu/``). Default:
        the checkout's root, or the working folder of an installed kit.
    force : bool, optional
        Rebuild even what is up to date.

    Returns
    -------
    dict
        ``"fmus"`` (``{component: path}``), ``"sources"`` (paths), ``"archives"``
        (``{scenario: path}``).
    """
    from .fmubuild.project import build_all  # noqa: PLC0415 - light import of sins_fmu

    return build_all(root=None if out is None else Path(out), force=force)


def read_record(path, *, format: str = "auto", kind: str = "auto", gyro_unit: str = "auto",
                accel_unit: str = "auto", topic: str = "auto", stamp: str = "header"):
    """Read an IMU record in any supported format into the kit's one record type.

    Parameters
    ----------
    path : path-like
        CSV (the kit's dialect), ``.npz``, PSINS ``.imu`` or ``.mat``, ROS 1 ``.bag``, a rosbag2
        folder, ``.mcap`` or ``.db3``.
    format : str, optional
        ``auto`` (by the extension), ``csv``, ``npz``, ``psins``, ``mat``, ``bag``.
    kind : str, optional
        What generic CSV channels hold: ``auto``, ``rate`` or ``increment``.
    gyro_unit, accel_unit : str, optional
        Units of CSV columns that do not say theirs (``rad/s``, ``deg/s``, ``deg/h``; ``m/s2``,
        ``g``).
    topic, stamp : str, optional
        A bag's ``sensor_msgs/Imu`` topic, and node times from ``header`` or ``receive``.

    Returns
    -------
    sins_core.records.Record
        Node times ``t`` (s) and rates (``rad/s``, ``m/s^2``) or increments (``rad``, ``m/s``) in
        the record's sensor axes, with its metadata.

    Raises
    ------
    sins_core.records.RecordError
        A defect, naming the file and line or member.
    """
    from sins_core.records import read_record as _read  # noqa: PLC0415 - light import of sins_fmu

    return _read(path, format, kind, gyro_unit, accel_unit, topic, stamp)


def write_ssv(path, parameters: Mapping[str, object], *, name: str | None = None) -> Path:
    """Write an SSP 1.0 parameter set (``.ssv``) atomically.

    Parameters
    ----------
    path : path-like
        The file to write.
    parameters : mapping
        ``{"Component.parameter": value}``: bool -> Boolean, int -> Integer, float -> Real (SI,
        the variable's unit), str -> String.
    name : str, optional
        The set's name (default the file's stem).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    from .ssp import write_ssv as _write  # noqa: PLC0415 - light import of sins_fmu

    return _write(path, parameters, name=name)


def prepare_run(ssp, *, ssv: Sequence = (), sets: Sequence[str] = (), stop_time: float | None = None,
                step_s: float | None = None, output_interval_s: float = 1.0):
    """Prepare and check a :class:`Run`: the one typed description of a run that every command
    consumes. Use it as a context manager (it holds an extraction folder).

    Parameters
    ----------
    ssp, ssv, sets, stop_time, step_s, output_interval_s :
        As for :func:`run`.

    Returns
    -------
    Run
        ``kind`` (``"free"``, ``"playback"``, ``"other"``), ``models``
        (``{component: model identifier}``), ``value("Component.parameter")`` (the effective value,
        SI), ``parameters(component)``, ``direct_values()`` (every parameter of the free system),
        ``setup`` (the time grid: ``t0``, ``stop_time``, ``step``, ``n_steps``; the components and
        the typed assignments with their origins).
    """
    from .runs import prepare_run as _prepare  # noqa: PLC0415 - light import of sins_fmu

    return _prepare(ssp, ssv=ssv, sets=sets, stop_time=stop_time, step_s=step_s,
                    output_interval_s=output_interval_s)

