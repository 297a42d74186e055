"""The co-simulation loop: step any prepared SSP system and record its outputs.

``simulate(setup, out_dir, observers)`` runs a ``setup.Setup``:

* instantiates each component (``fmpy.fmi2.FMU2Slave``); then per component in dependency
  order setupExperiment, enterInitializationMode, the parameters, exitInitializationMode and
  a copy of its outputs to the connected inputs (``initialize``);
* steps Gauss-Seidel in dependency order at ``t_k = t0 + k*h`` (never accumulated), copying
  each component's outputs to the connected inputs right after its doStep, by the plan
  (``plan.build_plan``) compiled to straight-line code (``stepper.compile_steps``);
* records the recorded variables every ``output_interval_s`` (and at t0 and the stop time),
  with the observers' extra columns, streaming to ``result.csv`` (``results.CsvRecorder``);
* writes ``summary.json`` (base fields and the observers' fields) and lets the observers
  finish (plots).

A failed FMI call writes the complete rows so far and a ``"status": "failed"`` summary and
raises ``SimulationError`` (``InputError``, nothing written, if it failed before the first
step). So does a non-finite value at an output point (``finite``: any component's output, an
observer's column): the rows before it are written, none with a non-finite value.
SIGINT/SIGTERM during a run set a flag (``interruptible``): the loop stops at the next block
boundary (at most an output interval or 1000 steps), writes the rows so far and an
``"status": "interrupted"`` summary and raises ``Interrupted``.

Each ``simulate`` is one ``_Run``: ``execute`` (start, the loop of blocks, the last rows) and two
ends: ``finish`` for a run that finished, ``_end`` for every one that does not (non-finite value,
failed call, signal). The instances are freed on the way out of ``execute``, whatever ended it;
``_end`` then writes the complete rows, the summary and tells the observers, in one place.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time as _time
from pathlib import Path
from typing import Iterable, Sequence

from fmpy.fmi1 import FMICallException

from ..exceptions import InputError, SimulationError
from ..progress import progress
from ..ssp import parameters as params_mod
from ..ssp import variable_type
from . import fmulog
from .finite import NonFinite, OutputCheck, check_row, column_problem
from .fmi import CTYPES, FmuCallFailed, Instance, fmu_error_message, vr_array
from .observer import RunContext
from .plan import Plan, build_plan, propagate
from .results import CsvRecorder, write_json

#: recorded rows handed to the observers together (result.csv lags by at most this many rows;
#: a failed, interrupted or finished run writes them all)
ROW_BATCH = 64


class Interrupted(KeyboardInterrupt):
    """The run was stopped by SIGINT/SIGTERM: ``summary`` (as written, ``"status":
    "interrupted"``), ``t`` the time reached, ``signum`` the signal."""

    def __init__(self, summary: dict, t: float, signum: int):
        super().__init__(f"interrupted at t = {t!r} s")
        self.summary, self.t, self.signum = summary, t, signum


class StopFlag:
    """``signum`` of the first SIGINT/SIGTERM received while ``interruptible()`` is active."""

    def __init__(self):
        self.signum: int | None = None


@contextlib.contextmanager
def interruptible():
    """Turn SIGINT and SIGTERM into a ``StopFlag`` the loop polls between blocks of steps.

    A KeyboardInterrupt raised inside an FMU's Python code (a PythonFMU slave) would become an
    fmi2Fatal status of that call; a flag never interrupts a call. A second SIGINT raises
    KeyboardInterrupt at once (the run then still stops as interrupted, with the rows that are
    complete). Only in the main thread (signal handlers cannot be installed elsewhere)."""
    flag = StopFlag()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum, frame):
        if flag.signum is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        flag.signum = signum

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield flag
    finally:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


class Reader:
    """Reads the recorded variables of all components into one row (preallocated buffers)."""

    def __init__(self, setup, instances: dict):
        self.columns = ["time"]
        self.parts = []  # (get, component, vrs, n, buf, component name, variable names, type)
        by = {}
        for comp, var in setup.record:
            v = setup.components[comp].variables[var]
            by.setdefault((comp, variable_type(v)), []).append(v)
        for (comp, type_), vs in by.items():
            fmu = instances[comp].fmu
            get = {"Real": fmu.fmi2GetReal, "Integer": fmu.fmi2GetInteger,
                   "Boolean": fmu.fmi2GetBoolean}[type_]
            buf = (CTYPES[type_] * len(vs))()
            self.parts.append((get, fmu.component, vr_array([v.valueReference for v in vs]),
                               len(vs), buf, comp, [v.name for v in vs], type_))
            self.columns += [f"{comp}.{v.name}" for v in vs]

    def read(self) -> list:
        row = []
        for get, c, vrs, n, buf, *_ in self.parts:
            get(c, vrs, n, buf)
            row += buf[:]
        return row

    def named(self, row: list, comp: str) -> dict:
        """``{variable: value}`` of component ``comp`` (Reals only) from a row (no time)."""
        out, i = {}, 0
        for get, cc, vrs, n, buf, c, names, type_ in self.parts:
            if c == comp and type_ == "Real":
                for j, nm in enumerate(names):
                    out[nm] = row[i + j]
            i += n
        return out


def initialize(setup, instances: dict) -> Plan:
    """Instantiate (into ``instances``, which the caller frees); then per component in
    dependency order: set up, enter initialization, apply the parameters, exit initialization
    and copy its outputs to the connected inputs, so that each component starts from its inputs'
    values at t0. Returns the step plan; raises FmuCallFailed."""
    by_comp: dict = {}
    for a in setup.assignments:
        by_comp.setdefault(a.component, []).append(a)
    name = None
    try:
        for name, info in setup.components.items():
            inst = Instance(info)
            instances[name] = inst
            inst.instantiate()
        plan = build_plan(setup, instances)
        for (name, inst), step_plan in zip(instances.items(), plan):
            inst.fmu.setupExperiment(startTime=setup.t0, stopTime=setup.stop_time)
            inst.fmu.enterInitializationMode()
            params_mod.apply(inst.fmu, by_comp.get(name, []))
            inst.fmu.exitInitializationMode()
            propagate([step_plan])
        return plan
    except FMICallException as e:
        raise FmuCallFailed(e, name, setup.t0) from None
    except Exception as e:  # e.g. "Failed to instantiate model"
        if name is None:
            raise
        raise FmuCallFailed(e, name, setup.t0) from None


def advance(plan: Plan, t0: float, h: float, k0: int, k1: int) -> None:
    """Steps k0 .. k1-1 (t_k = t0 + k*h) by the plan's compiled step function."""
    plan.steps(t0, h)(k0, k1, False, 0)


def block_ends(n_steps: int, every: int, chunk: int = 1000) -> list[int]:
    """Step counts after which the loop pauses (record rows and/or update the progress bar)."""
    ends = set(range(every, n_steps + 1, every)) | set(range(chunk, n_steps + 1, chunk))
    ends.add(n_steps)
    return sorted(ends)


def progress_bar(total: int, enabled: bool, desc: str):
    """The steps' progress (sins_fmu.progress: a bar on a terminal, else a line every 10 %)."""
    return progress(total, enabled, desc, "step")


def simulate(setup, out_dir, observers: Sequence = (), progress: bool = True,
             wall0: float | None = None, stop: StopFlag | None = None,
             summary_order: Sequence[str] = ()) -> dict:
    """Run a prepared setup, writing ``result.csv`` and ``summary.json`` to out_dir; return the
    summary. ``observers``: ``observer.Observer``\\ s, called in this order. ``wall0``:
    ``time.perf_counter()`` at the start of the run (for ``wall_s``). ``stop``: the flag of an
    enclosing ``interruptible()`` (else the run installs its own). ``summary_order``: keys of
    summary.json that come first, in this order."""
    if stop is None:
        with interruptible() as own:
            return simulate(setup, out_dir, observers, progress, wall0, own, summary_order)
    run = _Run(setup, Path(out_dir), observers, stop, _time.perf_counter() if wall0 is None else wall0,
               summary_order)
    with fmulog.collecting() as log:
        run.execute(log, progress)
    return run.finish()


class _Run:
    """One ``simulate``: the run's state, its steps (``execute``), and its two ends: ``finish``
    (done) and ``_end``, the one way out of a run that does not finish (the instances freed, the
    complete rows written, the summary, the observers told)."""

    def __init__(self, setup, out_dir: Path, observers: Sequence, stop: StopFlag, wall0: float,
                 summary_order: Sequence[str]):
        self.setup, self.out_dir, self.observers, self.stop = setup, out_dir, observers, stop
        self.wall0, self.summary_order = wall0, summary_order
        self.t0, self.h = setup.t0, setup.step
        self.instances: dict = {}
        self.recorder: CsvRecorder | None = None  # from the first step on
        self.steps = 0  # the steps completed
        self.rows = 0  # the rows written
        self.t_rec: float | None = None  # the time of the last recorded (checked) row
        self.t_written: float | None = None  # the time of the last written row
        self.timing: dict = {}
        self.extra: list = []  # the observers with columns
        self.pending: list = []  # recorded rows waiting for the observers' columns
        self.plan: Plan | None = None  # from _start on, with the reader and the output check
        self.reader: Reader | None = None
        self.outputs: OutputCheck | None = None
        self._loop0 = 0.0  # perf_counter() when the loop started

    @property
    def t(self) -> float:
        """The time reached (``t0 + steps * h``, never accumulated)."""
        return self.t0 + self.steps * self.h

    # ---- the run -------------------------------------------------------------------------------
    def execute(self, log, progress: bool) -> None:
        """Initialise, step and record the whole run, or end it early (``_end``) and raise:
        SimulationError (failed), Interrupted, or InputError (an FMU refused its parameters;
        nothing written). Any other exception drops result.csv's temporary file and propagates.
        The instances are freed either way."""
        try:
            step_block = self._start(log)
            self._loop(step_block, progress)
            if self.stop.signum is None:
                if (problem := self._flush()) is not None:
                    raise problem
                loop_s = _time.perf_counter() - self._loop0
                self.timing.update(loop_s=loop_s, us_per_step=1e6 * loop_s / self.setup.n_steps)
                return
            cause = self.t
        except Interrupted:
            raise
        except (NonFinite, FmuCallFailed, FMICallException, KeyboardInterrupt) as e:
            cause = self._cause(e, log)
        except BaseException:
            if self.recorder is not None:
                self.recorder.discard()
            raise
        finally:
            self._free()
        raise self._end(cause, log) from None

    def _start(self, log):
        """Initialise the instances, start the observers, open result.csv and record t0; returns
        the block stepper: ``step_block(steps, k0, k1)``."""
        setup = self.setup
        self.plan = initialize(setup, self.instances)
        self.reader = Reader(setup, self.instances)
        self.outputs = OutputCheck(setup, self.instances)
        context = RunContext(setup, self.instances, self.reader, log)
        for ob in self.observers:
            ob.start(context)
        self.extra = [ob for ob in self.observers if ob.columns]
        stepping = [ob.advance for ob in self.observers if ob.advance is not None]
        if len(stepping) > 1:
            raise ValueError("at most one observer may step the run (advance)")
        self.recorder = CsvRecorder(self.out_dir / "result.csv",
                                    self.reader.columns + [c for ob in self.extra for c in ob.columns])
        self._record(self.t0)
        return stepping[0] if stepping else (lambda fn, a, b: fn(a, b, False, 0))

    def _loop(self, step_block, progress: bool) -> None:
        """The blocks of steps (``block_ends``), a row at each output point, until done or a
        signal sets the stop flag."""
        t0, h, n_steps, every, stop = self.t0, self.h, self.setup.n_steps, self.setup.record_every, self.stop
        steps = self.plan.steps(t0, h)
        bar = progress_bar(n_steps, progress, self.setup.scenario)
        self._loop0 = _time.perf_counter()
        try:
            k = 0
            for end in block_ends(n_steps, every):
                if stop.signum is not None:
                    break
                step_block(steps, k, end)
                k = self.steps = end
                if end % every == 0 or end == n_steps:
                    self._record(t0 + end * h)
                bar.update(end - bar.n)
        finally:
            bar.close()

    def _record(self, t: float) -> None:
        """Read and check the row at output point ``t`` (and the unrecorded outputs); hand a full
        batch to the observers. Raises NonFinite."""
        row = [t] + self.reader.read()
        check_row(row, self.reader.columns, self.t_rec)
        self.outputs.check(t, self.t_rec)
        self.t_rec = t
        self.pending.append(row)
        if len(self.pending) >= ROW_BATCH and (problem := self._flush()) is not None:
            raise problem

    def _flush(self) -> NonFinite | None:
        """Write the pending rows with the observers' columns, up to (not including) the first
        row with a non-finite column, whose NonFinite is returned (the rows after it are
        dropped); None when every row was written."""
        pending = self.pending
        if not pending:
            return None
        values = [ob.rows(pending) for ob in self.extra]
        problem, t_prev, written = None, self.t_written, 0
        for i, row in enumerate(pending):
            for ob, v in zip(self.extra, values):
                problem = problem or column_problem(v[i], ob.columns, ob.label or type(ob).__name__,
                                                    row[0], t_prev)
                row += v[i]
            if problem is not None:
                break
            self.recorder.write(row)
            t_prev, written = row[0], written + 1
        self.rows += written
        self.t_written = t_prev
        pending.clear()
        return problem

    def _free(self) -> None:
        for inst in self.instances.values():
            inst.free()

    # ---- the ends ------------------------------------------------------------------------------
    def _cause(self, exc: BaseException, log):
        """Why the run ends early, taken before the instances are freed: the NonFinite, the
        SimulationError of a failed FMI call, or the time reached (interrupted: a signal, also
        one that made an FMU call fail, e.g. a KeyboardInterrupt inside a PythonFMU: fmi2Fatal).
        A call that failed before the first step is bad input: raises InputError."""
        if isinstance(exc, NonFinite):
            return exc
        if isinstance(exc, KeyboardInterrupt):  # a second SIGINT, outside an FMU call
            return self.t
        if isinstance(exc, FmuCallFailed):
            f = exc
            self.steps = max(0, round((f.t - self.t0) / self.h))
        else:
            f = FmuCallFailed(exc, None, self.t)
        if f.component in self.instances:
            self.instances[f.component].mark_failed(getattr(f.exc, "status", None))
        if self.stop.signum is not None:
            return self.t
        if self.recorder is None:
            # failed before the first step: the FMU refused its parameters (its message names
            # them) -- bad input, so nothing is written
            raise InputError(fmu_error_message(f.exc, f.component, log)) from None
        return SimulationError(fmu_error_message(f.exc, f.component, log), f.t, list(log))

    def _end(self, cause, log) -> BaseException:
        """End a run that does not finish (its instances freed) and return the exception to
        raise: the complete rows so far into result.csv (a non-finite value in the rows still
        waiting for the observers' columns fails the run there instead), the summary
        (``"failed"`` or ``"interrupted"``), the observers told. ``cause``: from ``_cause``."""
        if self.recorder is None:  # interrupted while initialising: no rows
            (self.out_dir / "result.csv").unlink(missing_ok=True)
        else:
            cause = self._flush() or cause  # a pending row's columns come first
            self.recorder.close()
        if isinstance(cause, NonFinite):
            self.steps = max(0, round((cause.t - self.t0) / self.h))
            cause = SimulationError(str(cause), cause.t, list(log))
        if isinstance(cause, SimulationError):
            self._report("failed", cause.message, cause.t)
            return cause
        signum = self.stop.signum if self.stop.signum is not None else signal.SIGINT
        s = self._report("interrupted", f"interrupted by {signal.Signals(signum).name}", cause)
        return Interrupted(s, cause, signum)

    def finish(self) -> dict:
        """The end of a run that finished: result.csv in place, the summary, the observers told
        (plots). A signal while writing them: the results are complete, the run interrupted."""
        s = self._report("ok", result_path=self.recorder.close())
        if self.stop.signum is not None:
            s = self._summary("interrupted", f"interrupted by {signal.Signals(self.stop.signum).name}", self.t)
            raise Interrupted(s, self.t, self.stop.signum)
        return s

    def _report(self, status: str, message: str | None = None, t_s: float | None = None,
                result_path: Path | None = None) -> dict:
        """Write the summary and tell the observers (``finish``)."""
        s = self._summary(status, message, t_s)
        for ob in self.observers:
            ob.finish(self.out_dir, s, result_path)
        return s

    def _summary(self, status: str, message: str | None = None, t_s: float | None = None) -> dict:
        return write_summary(self.out_dir, self.setup, self.steps, self.rows, self.wall0, self.observers,
                             self.timing, status, message, t_s, self.summary_order)


def write_summary(out_dir: Path, setup, steps: int, rows: int, wall0: float, observers: Sequence,
                  timing: dict, status: str = "ok", message: str | None = None,
                  t_s: float | None = None, order: Sequence[str] = ()) -> dict:
    """Write and return ``summary.json``: the run's fields and the observers' (``summary``)."""
    summary = {
        "scenario": setup.scenario,
        "stop_time_s": float(setup.stop_time),
        "step_s": float(setup.step),
        "steps": int(steps),
        "wall_s": _time.perf_counter() - wall0,
    }
    for ob in observers:
        summary.update(ob.summary(status))
    summary.update({
        "status": status,
        "output_interval_s": setup.output_interval,
        "rows": rows,
        "ssp": str(setup.ssp_path),
        "parameters": {k: a.value for k, a in params_mod.effective(setup.assignments).items()},
    })
    if timing:
        summary["timing"] = timing
    if status != "ok":
        summary["message"] = message
        summary["t_s"] = t_s
    first = {k: summary[k] for k in order if k in summary}
    summary = {**first, **{k: v for k, v in summary.items() if k not in first}}
    write_json(out_dir / "summary.json", summary)
    return summary


def probe_parameters(setup, names: Iterable[str]) -> dict:
    """Initialize ``setup``'s system exactly as ``simulate`` does and return the values of
    ``names`` (``"Component.variable"``) read back from the FMU instances after
    exitInitializationMode (getReal/getInteger/getBoolean/getString). Nothing is written."""
    instances: dict = {}
    try:
        with fmulog.collecting() as log:
            try:
                initialize(setup, instances)
            except FmuCallFailed as f:
                if f.component in instances:
                    instances[f.component].mark_failed(getattr(f.exc, "status", None))
                raise SimulationError(fmu_error_message(f.exc, f.component, log), f.t,
                                      list(log)) from None
            out = {}
            for full in names:
                c, _, v = full.partition(".")
                if c not in setup.components or v not in setup.components[c].variables:
                    raise InputError(f"{full}: no such variable")
                var = setup.components[c].variables[v]
                fmu, vr, t = instances[c].fmu, [var.valueReference], variable_type(var)
                if t == "Real":
                    out[full] = fmu.getReal(vr)[0]
                elif t in ("Integer", "Enumeration"):
                    out[full] = fmu.getInteger(vr)[0]
                elif t == "Boolean":
                    out[full] = bool(fmu.getBoolean(vr)[0])
                else:
                    raw = fmu.getString(vr)[0]
                    out[full] = raw.decode("utf-8") if isinstance(raw, bytes) else raw
            return out
    finally:
        for inst in instances.values():
            inst.free()
