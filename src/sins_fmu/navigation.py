"""A navigation run: an SSP with a ``Trajectory`` (the truth) and an ``Ins``, on the generic
co-simulation master (``sins_fmu.cosim``), as ``sins-fmu run`` makes it.

``run`` prepares the SSP as the one run description (``sins_fmu.runs.prepare_run``), recording
the Trajectory and Ins outputs, and adds the observers of such a system: ``NavigationErrors``
(the ``err_*`` columns against the truth, ``sins_core.errors``, and the summary's ``final`` /
``max_abs``), ``cosim.events.EventOutputs`` of the Ins (the ``events``) and ``Plots``. For
another system the error columns are left out and ``final`` / ``max_abs`` are null.

``max_abs`` in the summary is the maximum |error| over the *recorded* rows (every
``output_interval_s`` plus t0 and the stop time), not over every step: evaluating the error
definitions at every one of ~1.4 million steps would cost more than the simulation. The
summary says so in ``max_abs_basis``.

An error that comes out non-finite (an Ins that diverges, a truth that is not finite) fails the
run at that row like any non-finite output (``cosim.finite``): exit 3, ``"status": "failed"``
naming the column and the time, the rows before it in result.csv.
"""

from __future__ import annotations

import time as _time
from pathlib import Path
from typing import Iterable

import numpy as np

import fmu_adapter  # noqa: F401 - before any FMU is loaded (import_errors_module)
from sins_core import errors

from . import plots as plots_mod
from .cosim import master as cosim
from .cosim.events import EventOutputs
from .cosim.observer import Observer, RunContext
from .cosim.results import load_result
from .exceptions import InputError, SimulationError  # noqa: F401  (SimulationError: for callers)
from .fileio import default_output_dir
from .runs import prepare_run

ERROR_KEYS = errors.ERROR_KEYS  # the err_* columns, in this order
TRUTH = "Trajectory"
INS = "Ins"
GRID_PARAMETERS = ("lat0_rad", "lon0_rad", "azimuth0_rad")
MAX_ABS_BASIS = ("maximum |error| over the recorded rows (every output_interval_s, t0 and the "
                 "stop time), not over every communication step")
#: key order of summary.json
SUMMARY_ORDER = ("scenario", "stop_time_s", "step_s", "steps", "wall_s", "final", "max_abs",
                 "events", "status", "max_abs_basis", "output_interval_s", "rows", "ssp",
                 "parameters", "initial_state", "timing", "message", "t_s")


def import_errors_module():
    """``sins_core.errors``: imported (with ``fmu_adapter``) at this module's top, so *before*
    any FMU is instantiated.

    pythonfmu imports the modules an FMU bundles by name into this process's ``sys.modules``;
    importing ``sins_core`` first makes it (and every FMU, after its bundle check) use the
    copy on ``sys.path`` instead of one inside a temporary FMU folder that is deleted later.
    """
    return errors


def truth_earth_model(fmu, variables) -> int:
    """The truth FMU's Earth model (sins_core.earth.SPHERE or WGS84) from its ``earth_model``
    String and ``earth_model_id`` Integer twin (an FMU without them: the sphere)."""
    from sins_core import earth  # noqa: PLC0415 - sins_core is imported after import_errors_module

    name = (fmu.getString([variables["earth_model"].valueReference])[0]
            if "earth_model" in variables else "sphere")
    if isinstance(name, bytes):
        name = name.decode()
    model_id = (fmu.getInteger([variables["earth_model_id"].valueReference])[0]
                if "earth_model_id" in variables else 0)
    return earth.earth_model_index(name, model_id)


class NavigationErrors(Observer):
    """Per recorded row the navigation errors of ``ins`` against ``truth``
    (``errors_module.navigation_errors``, in the truth's grid) as ``err_*`` columns; ``final``
    (the last recorded row) and ``max_abs`` (over the recorded rows) in the summary."""

    def __init__(self, errors_module, truth: str = TRUTH, ins: str = INS,
                 keys: tuple = ERROR_KEYS):
        self.errors_module, self.truth, self.ins, self.keys = errors_module, truth, ins, keys
        self.label = f"navigation errors of {ins} against {truth}"
        self.active = False
        self.columns = ()
        self.maxabs = [0.0] * len(keys)
        self.last: list = []

    def start(self, run: RunContext) -> None:
        self.active = self.truth in run.instances and self.ins in run.instances
        if not self.active:
            return
        self.columns = tuple(f"err_{k}" for k in self.keys)
        tr = run.setup.components[self.truth].variables
        missing = [p for p in GRID_PARAMETERS if p not in tr]
        if missing:
            raise InputError(f"{run.setup.ssp_path}: {self.truth} has no parameter(s) {missing}")
        vals = run.instances[self.truth].fmu.getReal([tr[p].valueReference for p in GRID_PARAMETERS])
        self.grid_normal_e = np.asarray(self.errors_module.grid_normal_e(*vals), dtype=float)
        self.earth_model = truth_earth_model(run.instances[self.truth].fmu, tr)
        self.reader = run.reader

    def rows(self, batch: list) -> list:
        """The ``err_*`` values of each row, in one call of the error function for all of them
        (numpy's per-call cost, ~0.3 ms, is the same for one row as for many)."""
        named = [(self.reader.named(r[1:], self.truth), self.reader.named(r[1:], self.ins))
                 for r in batch]
        truth = {k: np.array([t[k] for t, _ in named]) for k in named[0][0]}
        ins = {k: np.array([i[k] for _, i in named]) for k in named[0][1]}
        err = self.errors_module.navigation_errors(truth, ins, self.grid_normal_e,
                                                   earth_model=self.earth_model)
        cols = [np.asarray(err[k], dtype=float).reshape(-1).tolist() for k in self.keys]
        out = [list(vals) for vals in zip(*cols)]
        maxabs = self.maxabs
        for e in out:
            for i, x in enumerate(e):
                if not abs(x) <= maxabs[i]:  # also catches NaN
                    maxabs[i] = abs(x)
        self.last = out[-1]
        return out

    def summary(self, status: str) -> dict:
        if not self.active or status == "failed" or not self.last:
            empty = dict.fromkeys(self.keys)
            return {"final": empty, "max_abs": dict(empty), "max_abs_basis": MAX_ABS_BASIS}
        return {"final": dict(zip(self.keys, self.last)), "max_abs": dict(zip(self.keys, self.maxabs)),
                "max_abs_basis": MAX_ABS_BASIS}


class Plots(Observer):
    """The figures of a finished run (``sins_fmu.plots``); a failed or interrupted run removes
    the error figures of an earlier run in the same folder."""

    def __init__(self, enabled: bool, title: str):
        self.enabled, self.title = enabled, title

    def finish(self, out_dir, summary: dict, result_path) -> None:
        if result_path is None:
            for stale in ("errors.png", "errors_log.png"):
                (Path(out_dir) / stale).unlink(missing_ok=True)
        elif self.enabled:
            plots_mod.plot_all(load_result(result_path), summary["events"], out_dir, title=self.title)


def run(ssp_path, ssv: Iterable = (), sets: Iterable[str] = (), stop_time=None, out_dir=None,
        output_interval_s=1.0, step_s=None, progress: bool = True, record=None,
        errors_module=None, plots: bool = True) -> dict:
    """Run an SSP; write ``result.csv``, ``summary.json`` and the plots to ``out_dir``
    (default ``results/<SSP file name>``, or the next free ``results/<name>-<k>``:
    ``fileio.default_output_dir``) and return the summary dict.

    Raises InputError (nothing written) for bad input, SimulationError (summary.json with
    ``"status": "failed"`` written) when an FMU call fails, and ``cosim.master.Interrupted``
    (``"status": "interrupted"``, the rows so far) on SIGINT/SIGTERM.
    """
    wall0 = _time.perf_counter()
    _check_out(out_dir)
    with prepare_run(ssp_path, ssv=ssv, sets=sets, stop_time=stop_time, step_s=step_s,
                     output_interval_s=output_interval_s, record=record,
                     record_components=(TRUTH, INS)) as prepared:
        return run_prepared(prepared, out_dir, progress=progress, errors_module=errors_module, plots=plots,
                            wall0=wall0)


def _check_out(out_dir) -> None:
    if out_dir is not None and not str(out_dir).strip():
        raise InputError("out_dir is empty: name the output folder (an empty one would write into "
                         "the working folder)")


def run_prepared(prepared, out_dir=None, progress: bool = True, errors_module=None, plots: bool = True,
                 wall0: float | None = None) -> dict:
    """:func:`run` of a run prepared once (``sins_fmu.runs.Run``: the command line prepares it,
    looks at its kind and hands it here; the caller cleans it up). The default output folder is
    named by the SSP's file name (the user's), never by the SSD's text."""
    wall0 = _time.perf_counter() if wall0 is None else wall0
    _check_out(out_dir)
    with cosim.interruptible() as stop:
        if errors_module is None:
            errors_module = import_errors_module()
        setup = prepared.setup
        out = Path(out_dir) if out_dir is not None else default_output_dir(Path(setup.ssp_path).stem)
        if out.exists() and not out.is_dir():
            raise InputError(f"--out {out}: exists and is not a directory")
        observers = [NavigationErrors(errors_module), EventOutputs(INS), Plots(plots, setup.scenario)]
        return cosim.simulate(setup, out, observers, progress=progress, wall0=wall0, stop=stop,
                              summary_order=SUMMARY_ORDER)


def probe_parameters(ssp_path, names: Iterable[str], ssv: Iterable = (),
                     sets: Iterable[str] = ()) -> dict:
    """Initialize the system exactly as ``run`` does (bindings < ssv < sets) and return the
    values of ``names`` (``"Component.variable"``) read back after exitInitializationMode."""
    import_errors_module()
    with prepare_run(ssp_path, ssv=ssv, sets=sets, require_stop=False) as prepared:
        return cosim.probe_parameters(prepared.setup, names)
