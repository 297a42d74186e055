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

    out_dir = Path(out_dir)
    wall0 = _time.perf_counter() if wall0 is None else wall0
    h, t0, n_steps, every = setup.step, setup.t0, setup.n_steps, setup.record_every
    instances: dict = {}
    recorder = None
    # t_rec / t_written: the times of the last recorded (checked) and the last written row
    state = {"steps": 0, "rows": 0, "t_rec": None, "t_written": None}
    timing: dict = {}
    extra: list = []
    pending: list = []  # recorded rows waiting for the observers' columns

    def flush() -> NonFinite | None:
        """Write the pending rows with the observers' columns, up to (not including) the first
        row with a non-finite column, whose NonFinite is returned (the rows after it are
        dropped); None when every row was written."""
        if not pending:
            return None
        values = [ob.rows(pending) for ob in extra]
        problem, t_prev, written = None, state["t_written"], 0
        for i, row in enumerate(pending):
            for ob, v in zip(extra, values):
                problem = problem or column_problem(v[i], ob.columns, ob.label or type(ob).__name__,
                                                    row[0], t_prev)
                row += v[i]
            if problem is not None:
                break
            recorder.write(row)
            t_prev, written = row[0], written + 1
        state["rows"] += written
        state["t_written"] = t_prev
        pending.clear()
        return problem

    def failed(problem: NonFinite, log) -> SimulationError:
        """Stop as failed on a non-finite value (the instances are freed, the rows before it
        written): the summary, and the error to raise."""
        state["steps"] = max(0, round((problem.t - t0) / h))
        recorder.close()
        err = SimulationError(str(problem), problem.t, list(log))
        s = summary("failed", err.message, err.t)
        for ob in observers:
            ob.finish(out_dir, s, None)
        return err

    def summary(status: str, message=None, t_s=None) -> dict:
        return write_summary(out_dir, setup, state, wall0, observers, timing, status, message, t_s,
                             summary_order)

    def interrupted(t: float, log):
        """Stop as interrupted at ``t`` (the instances are freed): rows so far, summary. A
        non-finite value found in the rows so far makes it failed instead (SimulationError)."""
        if recorder is not None:
            problem = flush()
            if problem is not None:
                return failed(problem, log)
            recorder.close()
        else:
            (out_dir / "result.csv").unlink(missing_ok=True)
        signum = stop.signum if stop.signum is not None else signal.SIGINT
        s = summary("interrupted", f"interrupted by {signal.Signals(signum).name}", t)
        for ob in observers:
            ob.finish(out_dir, s, None)
        return Interrupted(s, t, signum)

    with fmulog.collecting() as log:
        try:
            plan = initialize(setup, instances)
            reader = Reader(setup, instances)
            outputs = OutputCheck(setup, instances)
            run = RunContext(setup, instances, reader, log)
            for ob in observers:
                ob.start(run)
            extra = [ob for ob in observers if ob.columns]
            stepping = [ob.advance for ob in observers if ob.advance is not None]
            if len(stepping) > 1:
                raise ValueError("at most one observer may step the run (advance)")
            recorder = CsvRecorder(out_dir / "result.csv",
                                   reader.columns + [c for ob in extra for c in ob.columns])

            def record(t):
                row = [t] + reader.read()
                check_row(row, reader.columns, state["t_rec"])
                outputs.check(t, state["t_rec"])
                state["t_rec"] = t
                pending.append(row)
                if len(pending) >= ROW_BATCH and (problem := flush()) is not None:
                    raise problem

            record(t0)
            steps = plan.steps(t0, h)
            step_block = stepping[0] if stepping else (lambda fn, a, b: fn(a, b, False, 0))
            bar = progress_bar(n_steps, progress, setup.scenario)
            loop0 = _time.perf_counter()
            try:
                k = 0
                for end in block_ends(n_steps, every):
                    if stop.signum is not None:
                        break
                    step_block(steps, k, end)
                    k = state["steps"] = end
                    if end % every == 0 or end == n_steps:
                        record(t0 + end * h)
                    bar.update(end - bar.n)
            finally:
                bar.close()
            if stop.signum is not None:
                for inst in instances.values():
                    inst.free()
                raise interrupted(t0 + state["steps"] * h, log) from None
            if (problem := flush()) is not None:
                raise problem
            loop_s = _time.perf_counter() - loop0
            timing.update(loop_s=loop_s, us_per_step=1e6 * loop_s / n_steps)
        except NonFinite as problem:
            for inst in instances.values():
                inst.free()
            raise failed(flush() or problem, log) from None  # a pending row's columns come first
        except (FmuCallFailed, FMICallException) as f:
            if not isinstance(f, FmuCallFailed):
                f = FmuCallFailed(f, None, t0 + state["steps"] * h)
            else:
                state["steps"] = max(0, round((f.t - t0) / h))
            if f.component in instances:
                instances[f.component].mark_failed(getattr(f.exc, "status", None))
            if stop.signum is not None:  # e.g. a KeyboardInterrupt inside a PythonFMU: fmi2Fatal
                for inst in instances.values():
                    inst.free()
                raise interrupted(t0 + state["steps"] * h, log) from None
            if recorder is None:
                # failed before the first step: the FMU refused its parameters (its message names
                # them) -- bad input, so nothing is written
                for inst in instances.values():
                    inst.free()
                raise InputError(fmu_error_message(f.exc, f.component, log)) from None
            err = SimulationError(fmu_error_message(f.exc, f.component, log), f.t, list(log))
            for inst in instances.values():
                inst.free()
            if (problem := flush()) is not None:  # a non-finite value before the failing call
                raise failed(problem, log) from None
            recorder.close()  # the complete rows up to the failure
            s = summary("failed", err.message, err.t)
            for ob in observers:
                ob.finish(out_dir, s, None)
            raise err from None
        except Interrupted:
            raise
        except KeyboardInterrupt:  # a second SIGINT, outside an FMU call: the blocks so far
            for inst in instances.values():
                inst.free()
            raise interrupted(t0 + state["steps"] * h, log) from None
        except BaseException:
            if recorder is not None:
                recorder.discard()
            raise
        finally:
            for inst in instances.values():
                inst.free()
    path = recorder.close()
    s = summary("ok")
    for ob in observers:
        ob.finish(out_dir, s, path)
    if stop.signum is not None:  # while writing the summary or the plots: results complete
        s = summary("interrupted", f"interrupted by {signal.Signals(stop.signum).name}",
                    t0 + state["steps"] * h)
        raise Interrupted(s, t0 + state["steps"] * h, stop.signum)
    return s


def write_summary(out_dir: Path, setup, state: dict, wall0: float, observers: Sequence,
                  timing: dict, status: str = "ok", message: str | None = None,
                  t_s: float | None = None, order: Sequence[str] = ()) -> dict:
    """Write and return ``summary.json``: the run's fields and the observers' (``summary``)."""
    summary = {
        "scenario": setup.scenario,
        "stop_time_s": float(setup.stop_time),
        "step_s": float(setup.step),
        "steps": int(state["steps"]),
        "wall_s": _time.perf_counter() - wall0,
    }
    for ob in observers:
        summary.update(ob.summary(status))
    summary.update({
        "status": status,
        "output_interval_s": setup.output_interval,
        "rows": state["rows"],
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
