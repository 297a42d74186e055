"""Recorder and playback runs (docs/playback.md).

``record(ssp, out)``   runs the Trajectory and Imu FMUs of a scenario SSP (no Ins) with the
                       fmpy-based master's initialization and stepping, and writes the Imu's outputs
                       at every communication point -- the samples and the increments -- with the
                       truth (every Trajectory output, ``truth_*`` columns) and the altitude aid the
                       Ins would have received (``alt_aid`` column), in the playback format (``.csv``
                       or ``.npz`` by extension), or the IMU rates alone as ``sensor_msgs/Imu`` on
                       ``/imu/data`` in a ROS bag (``.bag`` ROS 1, ``.mcap``, or ``fmt`` one of
                       ``sins_core.record_bag.WRITE_STORAGES``; REP-103 axes, epoch stamps).
                       Beside it, ``<out stem>.ins.ssv`` holds the
                       scenario's effective Ins parameters, so that
                       ``sins-fmu run ssp/playback.ssp --ssv <stem>.ins.ssv --set ImuPlayback.file=<out>``
                       reproduces the live run's navigation (bit-identical at the same step).
                       The record's metadata carries the same Ins parameters
                       (``ins_parameters``, sins_fmu.playback.initial).
``playback_run(...)``  ``sins-fmu run`` of a system with an ImuPlayback component: the stop time
                       defaults to the end of the record, and where the record carries truth the
                       ``err_*`` columns, summary errors and error plots are added as for the
                       scenarios (computed by ``sins_core.errors`` after the run); where it
                       carries a reference trajectory (the FOG reference of a PSINS ``.mat``)
                       the same error figures against it (figures only: result.csv and the
                       summary keep no reference errors); otherwise a navigation plot
                       (sins_fmu.playback.figures).
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import math
import os
import shutil
import signal
from pathlib import Path
from typing import Iterable, NamedTuple

import numpy as np

from sins_core import earth, errors, records
from sins_core.record_guard import parse_number

from .. import navigation
from ..cosim import fmulog, master
from ..cosim.fmi import FmuCallFailed, fmu_error_message
from ..cosim.results import load_result, write_json
from ..cosim.setup import prepare
from ..exceptions import InputError, SimulationError
from ..fileio import atomic_write_text, default_output_dir, staging_dir
from ..ssp import parameters as params_mod
from ..ssp import write_ssv
from ..tempdirs import owned_tempdir, remove_tempdir
from . import figures, initial

PLAYBACK = "ImuPlayback"
IMU, TRUTH, INS = "Imu", "Trajectory", "Ins"
IMU_OUTPUTS = ([f"omega_ib_b_{a}_radps" for a in "xyz"] + [f"f_b_{a}_mps2" for a in "xyz"]
               + [f"dtheta_{a}_rad" for a in "xyz"] + [f"dv_{a}_mps" for a in "xyz"])
GRID_PARAMETERS = ("lat0_rad", "lon0_rad", "azimuth0_rad")


def _getter(inst, variables, names):
    fmu = inst.fmu
    vrs = (ctypes.c_uint * len(names))(*[variables[n].valueReference for n in names])
    buf = (ctypes.c_double * len(names))()
    n = len(names)

    def get():
        fmu.fmi2GetReal(fmu.component, vrs, n, buf)
        return buf[:]
    return get


RECORD_FORMATS = ("auto", "csv", "npz", "ros1", "mcap", "rosbag2-mcap", "rosbag2-sqlite3")


def record_format(out, fmt: str = "auto") -> str:
    """The written format: ``fmt``, or by the suffix of ``out`` (.csv .npz .bag .mcap)."""
    if fmt not in RECORD_FORMATS:
        raise InputError(f"--format {fmt!r} must be one of {', '.join(RECORD_FORMATS)}")
    if fmt != "auto":
        return fmt
    got = {".csv": "csv", ".npz": "npz", ".bag": "ros1", ".mcap": "mcap"}.get(Path(out).suffix.lower())
    if got is None:
        raise InputError(f"--out {out}: the record must end in .csv, .npz, .bag or .mcap, or give "
                         f"--format ({', '.join(RECORD_FORMATS[1:])})")
    return got


class RecordInterrupted(KeyboardInterrupt):
    """``record`` stopped by SIGINT/SIGTERM (``signum``); the message says what was written."""

    def __init__(self, signum: int, message: str):
        super().__init__(message)
        self.signum = signum


def side_ssv(out) -> Path:
    """``<out stem>.ins.ssv``: where ``record`` writes the Ins parameters beside the record."""
    return Path(out).with_suffix(".ins.ssv")


def _check_side(out: Path, side: Path, new: Path, force: bool) -> None:
    """Refuse to replace an existing ``side`` whose bytes differ from ``new``'s without ``force``."""
    if side.is_dir():
        raise InputError(f"--out {out}: {side} (the Ins parameters beside the record) is a folder")
    if force or not side.exists():
        return
    with contextlib.suppress(OSError):
        if side.read_bytes() == new.read_bytes():
            return     # the same parameters: nothing is lost
    raise InputError(f"--out {out}: {side} exists and holds other parameters than this record's "
                     f"Ins parameters; give --force to replace it")


def _stopped(stop, when: str) -> None:
    """Raise RecordInterrupted if a signal has set ``stop`` (``when``: where, for the message)."""
    if stop.signum is not None:
        raise RecordInterrupted(stop.signum, f"interrupted by {signal.Signals(stop.signum).name} {when}")


def record(ssp_path, out, ssv: Iterable = (), sets: Iterable[str] = (), stop_time=None,
           step_s=None, progress: bool = False, fmt: str = "auto", force: bool = False,
           stop: master.StopFlag | None = None) -> dict:
    """Record a scenario's IMU outputs and truth (module docstring); returns a small summary.

    The record and ``<out stem>.ins.ssv`` are written into a staging folder beside ``out``
    (``fileio.staging_dir``) and renamed into place when both are complete: ``out`` is never a
    partial record. An existing ``.ins.ssv`` with other contents is replaced only with ``force``
    (else InputError before the run). SIGINT/SIGTERM (``master.interruptible``; ``stop``: the flag
    of an enclosing one) stop the run at the next step and raise RecordInterrupted; nothing is
    written unless the signal came after the record was in place (the message says which)."""
    if stop is None:
        with master.interruptible() as own:
            return record(ssp_path, out, ssv, sets, stop_time, step_s, progress, fmt, force, own)

    out = Path(out)
    fmt = record_format(out, fmt)
    side = side_ssv(out)
    if out.is_dir() and not (fmt.startswith("rosbag2") and (out / "metadata.yaml").is_file()):
        raise InputError(f"--out {out}: is a folder, expected a file (or a rosbag2 folder to replace)")
    navigation.import_errors_module()
    setup = prepare(ssp_path, ssv=ssv, sets=sets, stop_time=stop_time, step_s=step_s,
                    output_interval_s=step_s if step_s else 1.0)
    try:
        sub, alt_src, ins_params = _recorded_system(setup, ssp_path)
        ssv_name = f"{setup.scenario}_ins"
        # the side file's bytes before the run (in the extraction folder): refused now, not after it
        _check_side(out, side, write_ssv(setup.workdir / f"record-{side.name}", ins_params, name=ssv_name), force)
        _stopped(stop, "before the FMUs were loaded: nothing written")
        steps = _step_record(setup, sub, alt_src, stop, progress)
        _stopped(stop, f"at t = {setup.stop_time!r} s: nothing written")
        h, t0, n = setup.step, setup.t0, setup.n_steps
        t = np.array([t0 + k * h for k in range(n + 1)])
        cols = {f"truth_{nm}": steps.truth[:, i] for i, nm in enumerate(steps.truth_names)}
        if steps.alt_i is not None:
            cols = {"alt_aid_m": steps.truth[:, steps.alt_i], **cols}
        meta = {"source": str(ssp_path), "scenario": setup.scenario, "step_s": repr(h),
                "t0_s": repr(t0), "axes": "x,y,z",
                "truth_grid": ",".join(repr(float(x)) for x in steps.grid),
                initial.META_KEY: initial.ins_parameters_meta(ins_params)}
        if steps.truth_model != 0:   # only then: a sphere record stays as it was
            meta["truth_earth_model"] = "wgs84"
        _write_record(out, side, fmt, t, steps.imu, cols, meta, ins_params, ssv_name, stop, force)
        _stopped(stop, f"after the record was complete: {out} and {side} are written")
        return {"scenario": setup.scenario, "rows": n + 1, "step_s": h, "stop_time_s": setup.stop_time,
                "record": str(out), "ins_ssv": str(side), "format": fmt}
    finally:
        setup.cleanup()


def _recorded_system(setup, ssp_path):
    """``(the system without the Ins, the connections to the Ins's altitude aid, the Ins's initial
    parameters)`` of a prepared scenario; InputError without a Trajectory or an Imu."""
    comps = setup.components
    for c in (TRUTH, IMU):
        if c not in comps:
            raise InputError(f"{ssp_path}: no {c} component to record")
    alt_src = [c for c in setup.structure.connections
               if c.end_element == INS and c.end_connector == "alt_aid_m"]
    keep = {n: comps[n] for n in comps if n != INS}
    conns = [c for c in setup.structure.connections if INS not in (c.start_element, c.end_element)]
    sub = dataclasses.replace(
        setup, components=keep,
        structure=dataclasses.replace(setup.structure, connections=conns),
        assignments=[a for a in setup.assignments if a.component in keep])
    eff = params_mod.effective(setup.assignments)
    ins_params = {k: (float(a.value) if a.type == "Real" else a.value)
                  for k, a in eff.items() if a.component == INS}
    if INS in comps:   # the whole initial state, also where it is the FMU's default
        for v in comps[INS].md.modelVariables:
            if v.name in initial.START_KEYS and v.type == "Real" and v.start is not None:
                ins_params.setdefault(f"{INS}.{v.name}", float(v.start))
    return sub, alt_src, ins_params


class _Stepped(NamedTuple):
    imu: np.ndarray          # (n + 1, 12): rates and increments of the Imu
    truth: np.ndarray        # (n + 1, len(truth_names)): the Trajectory's outputs
    truth_names: list
    alt_i: int | None        # the truth column that feeds the Ins's altitude aid
    grid: list               # the Trajectory's grid parameters (GRID_PARAMETERS)
    truth_model: int         # its Earth model (sins_core.earth)


def _step_record(setup, sub, alt_src, stop, progress) -> _Stepped:
    """Step Trajectory and Imu over the setup's grid, keeping every step's outputs; a signal stops
    it (RecordInterrupted), a failed call is a SimulationError; the instances are freed."""
    comps = setup.components
    h, t0, n = setup.step, setup.t0, setup.n_steps
    truth_names = [v.name for v in comps[TRUTH].md.modelVariables
                   if v.causality == "output" and v.type == "Real"]
    instances: dict = {}
    with fmulog.collecting() as log:
        try:
            plan = master.initialize(sub, instances)
            _stopped(stop, "while the FMUs were loaded: nothing written")
            get_imu = _getter(instances[IMU], comps[IMU].variables, IMU_OUTPUTS)
            get_truth = _getter(instances[TRUTH], comps[TRUTH].variables, truth_names)
            alt_i = None
            if alt_src and alt_src[0].start_element == TRUTH:
                alt_i = truth_names.index(alt_src[0].start_connector)
            tv = comps[TRUTH].variables
            grid = instances[TRUTH].fmu.getReal([tv[p].valueReference for p in GRID_PARAMETERS])
            truth_model = navigation.truth_earth_model(instances[TRUTH].fmu, tv)
            imu = np.empty((n + 1, 12))
            truth = np.empty((n + 1, len(truth_names)))
            imu[0], truth[0] = get_imu(), get_truth()
            bar = master.progress_bar(n, progress, f"record {setup.scenario}")
            try:
                for k in range(n):
                    if stop.signum is not None:
                        _stopped(stop, f"at t = {t0 + k * h!r} s: nothing written (a record is "
                                 "written only when complete)")
                    master.advance(plan, t0, h, k, k + 1)
                    imu[k + 1], truth[k + 1] = get_imu(), get_truth()
                    if k % 1000 == 999:
                        bar.update(1000)
            finally:
                bar.close()
        except FmuCallFailed as f:
            if f.component in instances:
                instances[f.component].mark_failed(getattr(f.exc, "status", None))
            # a KeyboardInterrupt inside a PythonFMU's call comes back as a failed call
            _stopped(stop, f"at t = {f.t!r} s: nothing written")
            raise SimulationError(fmu_error_message(f.exc, f.component, log), f.t,
                                  list(log)) from None
        finally:
            for inst in instances.values():
                inst.free()
    return _Stepped(imu, truth, truth_names, alt_i, grid, truth_model)


def _write_record(out: Path, side: Path, fmt: str, t, imu, cols: dict, meta: dict, ins_params: dict,
                  ssv_name: str, stop, force: bool) -> None:
    """The record and its ``.ins.ssv`` written into a staging folder beside ``out`` and renamed
    into place, the parameters first (record's docstring)."""
    with staging_dir(out) as stage:
        staged = stage / out.name
        if fmt in ("csv", "npz"):
            write = records.write_npz if fmt == "npz" else records.write_csv
            write(staged, t, rate=imu[:, :6], incr=imu[:, 6:], columns=cols, meta=meta)
        else:  # rates only: sensor_msgs/Imu has no increments, no truth
            records.write_bag(staged, t, imu[:, :6], storage=fmt)
        staged_side = write_ssv(stage / side.name, ins_params, name=ssv_name)
        _stopped(stop, f"while {out} was written: nothing written")
        _check_side(out, side, staged_side, force)   # the file may have appeared meanwhile
        # into place: the parameters first, so that a record at --out always has them beside it
        os.replace(staged_side, side)
        if out.is_dir():   # an earlier rosbag2 record (checked above): goes with the staging folder
            os.replace(out, stage / "replaced")
        os.replace(staged, out)


# --------------------------------------------------------------------------------------------
# playback runs


def playback_parameters(ssp_path, ssv=(), sets=(), setup=None):
    """``(setup values of ImuPlayback, workdir-relative resolver)`` or None if the SSP has no
    ImuPlayback component. Values: the effective assignments (SSD < ssv < sets). ``setup``: the
    run already prepared from the same SSP and options (the caller keeps and cleans it up)."""
    own = setup is None
    if own:
        setup = prepare(ssp_path, ssv=ssv, sets=sets, require_stop=False)
    try:
        if PLAYBACK not in setup.components:
            return None
        eff = params_mod.effective(setup.assignments)
        vals = {v.name: v.start for v in setup.components[PLAYBACK].md.modelVariables
                if v.causality == "parameter"}
        for k, a in eff.items():
            if a.component == PLAYBACK:
                vals[a.name] = a.value
        vals = {k: (_typed(v)) for k, v in vals.items()}
        if INS in setup.components:     # the Ins start before the run (sins_fmu.playback.initial)
            ins_start = {v.name: initial.InsStart(v.start, False, v.type)
                         for v in setup.components[INS].md.modelVariables if v.causality == "parameter"}
            for a in eff.values():
                if a.component == INS:
                    ins_start[a.name] = initial.InsStart(
                        a.value, a.origin.startswith(("--set ", "--ssv ")), a.type)
            vals["_ins_start"] = ins_start
        f = str(vals.get("file") or "")
        p = Path(f)
        if f and not p.is_absolute() and not p.exists() and (setup.workdir / p).is_file():
            vals["_record_bytes_from_ssp"] = True

            tmp = owned_tempdir("sins_rec_") / p.name
            shutil.copy(setup.workdir / p, tmp)
            vals["_path"] = str(tmp)
        else:
            vals["_path"] = f
        vals["_t0"] = setup.t0
        vals["_step"] = setup.step
        return vals
    finally:
        if own:
            setup.cleanup()


def _typed(v):
    if isinstance(v, str):
        low = v.strip().lower()
        if low in ("true", "false"):
            return low == "true"
        try:
            return float(v)
        except ValueError:
            return v
    return v


def open_record(vals):
    """The ImuPlayback parameters' record as a body-axes Resampler (same calls as the FMU)."""
    try:
        rec = records.read_record(vals["_path"], str(vals.get("format", "auto")),
                                  str(vals.get("kind", "auto")), str(vals.get("gyro_unit", "auto")),
                                  str(vals.get("accel_unit", "auto")), str(vals.get("topic", "auto")),
                                  str(vals.get("stamp", "header")))
        raw_columns = dict(rec.columns)
        rec = records.to_body(rec, str(vals.get("axis_map", "auto")),
                              [float(vals.get(f"mount_{a}_rad", 0.0)) for a in "xyz"],
                              [float(vals.get(f"gyro_bias_{a}_radps", 0.0)) for a in "xyz"],
                              [float(vals.get(f"accel_bias_{a}_mps2", 0.0)) for a in "xyz"])
        rs = records.Resampler(rec, str(vals.get("interpolation", "cubic")),
                               float(vals.get("max_gap_s", 0.0)), bool(vals.get("hold_at_end", False)))
    except records.RecordError as e:
        raise InputError(f"{PLAYBACK}.file: {e}") from None
    return rs, raw_columns


def default_stop_time(vals, rs) -> float:
    """The last whole communication step inside the record."""
    t0, h = vals["_t0"], vals["_step"]
    end = rs.t[-1] - float(vals.get("time_offset_s", 0.0))
    n = math.floor((end - t0) / h + 1e-9)
    if n < 1:
        raise InputError(f"{PLAYBACK}.file: {rs.rec.source}: the record ends at {rs.t[-1]!r} s, "
                         f"before the first step (time_offset_s = {vals.get('time_offset_s', 0.0)})")
    return t0 + n * h


#: the Trajectory outputs the navigation errors are computed from (sins_core.errors)
TRUTH_NEEDED = ("r_e_x_m", "r_e_y_m", "r_e_z_m", "q_be_0", "q_be_1", "q_be_2", "q_be_3", "alt_m", "psi_rad",
                "theta_rad", "gamma_rad")
UNIT_QUATERNION_TOL = 1e-6


def truth_of(rs, raw_columns):
    """``(truth columns, grid (lat0, lon0, azimuth0))`` of a record, None if it carries no truth,
    or InputError naming the record and what is wrong: a truth column missing, a grid that is
    not three finite numbers, a truth quaternion that is not a unit one, a zero position."""
    source = rs.rec.source
    truth = {k[len("truth_"):]: v for k, v in raw_columns.items() if k.startswith("truth_")}
    grid_text = rs.rec.meta.get("truth_grid")
    if not truth and grid_text is None:
        return None
    if not truth:
        raise InputError(f"{PLAYBACK}.file: {source}: truth_grid is given but no truth_* column")
    if grid_text is None:
        raise InputError(f"{PLAYBACK}.file: {source}: truth_* columns but no truth_grid (lat0, lon0, "
                         "azimuth0 [rad] of the error grid)")
    missing = [f"truth_{k}" for k in TRUTH_NEEDED if k not in truth]
    if missing:
        raise InputError(f"{PLAYBACK}.file: {source}: truth columns incomplete: missing {', '.join(missing)}")
    parts = str(grid_text).split(",")
    try:
        grid = [parse_number(x) for x in parts]
    except ValueError:
        grid = []
    if len(grid) != 3 or not all(map(math.isfinite, grid)):
        raise InputError(f"{PLAYBACK}.file: {source}: truth_grid = {str(grid_text)[:80]!r}: expected three "
                         "finite numbers lat0,lon0,azimuth0 [rad]")
    q = np.stack([truth[f"q_be_{i}"] for i in range(4)], axis=1)
    norm = np.sqrt(np.sum(q * q, axis=1))
    bad = np.flatnonzero(~(np.abs(norm - 1.0) <= UNIT_QUATERNION_TOL))
    if len(bad):
        raise InputError(f"{PLAYBACK}.file: {rs.rec.where(bad[0])}: truth quaternion q_be has norm "
                         f"{norm[bad[0]]!r}, not 1")
    r = np.sqrt(sum(truth[f"r_e_{a}_m"] ** 2 for a in "xyz"))
    bad = np.flatnonzero(~(r > 1.0))
    if len(bad):
        raise InputError(f"{PLAYBACK}.file: {rs.rec.where(bad[0])}: truth position r_e is {r[bad[0]]!r} m "
                         "from the Earth's centre")
    return truth, grid


def add_truth_errors(out_dir, rs, raw_columns, time_offset, events=(), title="") -> dict | None:
    """Add ``err_*`` columns (sins_core.errors against the record's ``truth_*`` columns at the
    result rows' times) to ``result.csv``; return ``{"final": ..., "max_abs": ...}`` or None.
    Errors that are not finite raise SimulationError (nothing is added)."""

    checked = truth_of(rs, raw_columns)
    if checked is None:
        return None
    truth_cols, grid = checked
    path = Path(out_dir) / "result.csv"
    res = load_result(path)
    tau = np.asarray(res["time"], float) + time_offset
    j = np.searchsorted(rs.t, tau)
    j = np.clip(j, 0, len(rs.t) - 1)
    jm = np.clip(j - 1, 0, len(rs.t) - 1)
    pick = np.where(np.abs(rs.t[jm] - tau) < np.abs(rs.t[j] - tau), jm, j)
    if not np.all(np.abs(rs.t[pick] - tau) <= 1e-9 * rs.dt):
        return None  # the result rows are not record nodes: no exact truth
    truth = {k: v[pick] for k, v in truth_cols.items()}
    ins = {k.split(".", 1)[1]: np.asarray(res[k], float) for k in res.dtype.names
           if k.startswith(INS + ".")}
    normal = errors.grid_normal_e(*grid)
    model = earth.WGS84 if rs.rec.meta.get("truth_earth_model") == "wgs84" else earth.SPHERE
    with np.errstate(all="ignore"):
        err = errors.navigation_errors(truth, ins, normal, model)
    keys = errors.ERROR_KEYS
    for k in keys:
        bad = np.flatnonzero(~np.isfinite(np.asarray(err[k], float)))
        if len(bad):
            raise SimulationError(f"the navigation error {k} against the record's truth is not finite "
                                  f"({rs.rec.source}, row {bad[0] + 1} of the result)", float(tau[bad[0]]))
    lines = path.read_text().splitlines()
    head = lines[0].split(",")
    if any(h.startswith("err_") for h in head):
        return None
    out = [",".join(head + [f"err_{k}" for k in keys])]
    for i, line in enumerate(lines[1:]):
        out.append(line + "," + ",".join(repr(float(err[k][i])) for k in keys))
    atomic_write_text(path, "\n".join(out) + "\n")
    final = {k: float(err[k][-1]) for k in keys}
    max_abs = {k: float(np.max(np.abs(err[k]))) for k in keys}
    return {"final": final, "max_abs": max_abs}


def playback_run(ssp_path, vals, ssv=(), sets=(), stop_time=None, out_dir=None,
                 output_interval_s=1.0, step_s=None, progress=True, plots=True) -> dict:
    """``master.run`` for a playback system, then truth errors / plots (module docstring)."""
    try:
        return _playback_run(ssp_path, vals, ssv, sets, stop_time, out_dir, output_interval_s, step_s, progress,
                             plots)
    finally:
        if vals.get("_record_bytes_from_ssp"):     # the record copied out of the .ssp for reading

            shutil.rmtree(Path(vals["_path"]).parent, ignore_errors=True)


def _playback_run(ssp_path, vals, ssv, sets, stop_time, out_dir, output_interval_s, step_s, progress, plots):
    rs, raw = open_record(vals)
    truth_of(rs, raw)  # bad truth is bad input: refused before anything is written
    offset = float(vals.get("time_offset_s", 0.0))
    ins_start = vals.get("_ins_start")
    if ins_start is None:       # no Ins in the system
        return _playback_navigation(ssp_path, vals, rs, raw, ssv, sets, stop_time, out_dir,
                                    output_interval_s, step_s, progress, plots, ins_initial=None)
    # the record's Ins parameters as the first --ssv layer (sins_fmu.playback.initial)
    # an owned folder (tempdirs): what a SIGKILLed run leaves is removed by the next start
    with contextlib.ExitStack() as cleanup:
        tmp = owned_tempdir("sins_rec_ins0_")
        cleanup.callback(remove_tempdir, tmp)
        layer = initial.initial_layer(rs.rec.meta, raw, rs.t, vals["_t0"] + offset, ins_start,
                                      set(ins_start), rs.rec.source, tmp)
        ssv = ([layer] if layer is not None else []) + list(ssv)
        try:
            return _playback_navigation(ssp_path, vals, rs, raw, ssv, sets, stop_time, out_dir,
                                        output_interval_s, step_s, progress, plots,
                                        ins_initial="record metadata" if layer is not None else "ssp")
        except InputError as e:  # a value of the layer refused (e.g. out of range): name the record
            origin = f"--ssv {layer}"
            if layer is None or not str(e).startswith(origin):
                raise
            raise InputError(f"{PLAYBACK}.file: {rs.rec.source}: metadata {initial.META_KEY}"
                             f"{str(e)[len(origin):]}") from None


def _playback_navigation(ssp_path, vals, rs, raw, ssv, sets, stop_time, out_dir, output_interval_s,
                         step_s, progress, plots, ins_initial):
    if step_s is not None:
        vals["_step"] = float(step_s)
    if stop_time is None:
        stop_time = default_stop_time(vals, rs)
        # a whole number of output intervals is not required: the master records the stop time
    # the default folder is named by the SSP's file name, never by its SSD's text (fileio)
    out = Path(out_dir) if out_dir is not None else default_output_dir(Path(ssp_path).stem)
    summary = navigation.run(ssp_path, ssv=ssv, sets=sets, stop_time=stop_time, out_dir=out,
                             output_interval_s=output_interval_s, step_s=step_s, progress=progress,
                             plots=False)
    summary["playback"] = rs.describe(summary["step_s"])
    if ins_initial is not None:
        summary["ins_initial_conditions"] = ins_initial
    offset = float(vals.get("time_offset_s", 0.0))
    try:
        errs = add_truth_errors(out, rs, raw, offset)
    except SimulationError as e:  # the run cannot compute its errors: a failed run, not an ok one
        summary.update(status="failed", message=e.message, final=dict.fromkeys(summary["final"] or {}),
                       max_abs=dict.fromkeys(summary["max_abs"] or {}))
        write_json(out / "summary.json", summary)
        raise
    if errs is not None:
        summary["final"], summary["max_abs"] = errs["final"], errs["max_abs"]
    write_json(out / "summary.json", summary)
    if plots:
        figures.playback_plots(out, summary, rs, vals, offset, errs is not None)
    return summary
