"""The executor of every multi-run command (batch, montecarlo, budget): runs on Dask or in-process.

A run is a JSON-able *task* (``runner`` ``"fmu"``: an SSP with ``--set`` texts; ``"direct"``: a
scenario with resolved overrides, :mod:`sins_fmu.studies.direct`) computed by :func:`run_task` in
a worker, which never writes output; the client writes each run's folder as it completes
(:func:`write_run`: a temporary folder renamed into place, so a run folder always is complete).

Where the runs go (:func:`dask_client`): a ``dask.distributed.LocalCluster`` of worker processes
of one thread each, an existing cluster (``scheduler``), or -- for one local job -- this process,
one run after the other (no cluster started). Everything a worker writes goes to one scratch
folder per execution (the SSP and ``.ssv`` files sent with the tasks, the master's run folders),
removed at the end also when the execution is interrupted; the cluster is closed on the way out.
"""
from __future__ import annotations

import contextlib
import json
import logging
import os
import platform
import shutil
import signal
import tempfile
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import navigation
from ..cosim.results import load_result, write_json
from ..exceptions import InputError, SimulationError
from ..progress import progress
from ..tempdirs import owned_tempdir
from . import direct
from .defaults import DEFAULT_CONNECT_TIMEOUT_S

TASK_FILE = "task.json"
SUMMARY_FILE = "summary.json"
HISTORY_FILE = "errors.npz"
#: the executor of ``dask_client(in_process=True)``: runs here, one after the other
IN_PROCESS = None


@dataclass
class Run:
    """One run: its task, its folder (None: not written), and once computed or found its summary."""
    id: str
    task: dict
    folder: Path | None = None
    point: object = None
    seed: int | None = None
    done: bool = False
    summary: dict | None = None


# --------------------------------------------------------------------------------------------
# worker side

_RUN_LOCK = threading.Lock()  # one co-simulation at a time per worker process


def materialize(ref: dict, files: dict | None, scratch: str | None) -> Path:
    """The file of ``ref`` on this worker: a copy of the bytes sent with the tasks (in the
    execution's scratch folder), else the path itself."""
    if not files or ref.get("sha256") not in files:
        return Path(ref["path"])
    d = Path(scratch or tempfile.gettempdir()) / "files" / ref["sha256"][:32]
    path = d / ref["name"]
    if not path.is_file():
        d.mkdir(parents=True, exist_ok=True)
        tmp = d / f".{ref['name']}.{uuid.uuid4().hex}.part"
        tmp.write_bytes(files[ref["sha256"]])
        os.replace(tmp, path)
    return path


def remove_dir(path) -> bool:
    """Remove a folder on this worker (the scratch folder after an execution)."""
    if path is None or not Path(path).is_dir():
        return False
    shutil.rmtree(path, ignore_errors=True)
    return True


def _history_from_csv(path: Path) -> dict | None:
    if not path.is_file():
        return None
    r = load_result(path)
    out = {"time": np.asarray(r["time"], float)}
    out.update({n: np.asarray(r[n], float) for n in r.dtype.names if n.startswith("err_")})
    return out


def _run_fmu(task: dict, files: dict | None, scratch: str | None) -> tuple[dict, dict | None, dict]:
    navigation.import_errors_module()  # sins_core before any FMU (bundle check, see master)
    ssp = materialize(task["ssp"], files, scratch)
    ssv = [materialize(r, files, scratch) for r in task["ssv"]]
    root = Path(scratch) if scratch else Path(tempfile.gettempdir())
    root.mkdir(parents=True, exist_ok=True)
    tmp = owned_tempdir("sins_run_", dir=root)  # a SIGKILLed run's folder is swept by the next one
    try:
        try:
            s = navigation.run(ssp, ssv=ssv, sets=task["sets"], stop_time=task["stop_time"], out_dir=tmp,
                               output_interval_s=task["output_interval_s"], step_s=task.get("step_s"),
                               progress=False, plots=False)
        except SimulationError as e:
            p = tmp / SUMMARY_FILE
            s = json.loads(p.read_text()) if p.is_file() else {"scenario": task["scenario"]}
            s.update(status="failed", message=e.message)
        except InputError as e:
            s = {"scenario": task["scenario"], "status": "failed", "message": str(e)}
        hist = _history_from_csv(tmp / "result.csv")
        kept = {name: (tmp / name).read_bytes() for name in task.get("keep_files", ()) if (tmp / name).is_file()}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    s["ssp"] = task["ssp"]["path"]
    s["runner"] = "fmu"
    return s, hist, kept


def _run_direct(task: dict) -> tuple[dict, dict | None, dict]:
    values = dict(task["values"])
    scenario, stop, step = task["scenario"], float(task["stop_time"]), float(task["step_s"])
    try:
        run = direct.run_direct(scenario, values, stop, step, task["output_interval_s"])
    except Exception as e:  # noqa: BLE001 - e.g. InsSingularityError: a failed run, recorded
        return {"scenario": scenario, "status": "failed", "runner": "direct", "stop_time_s": stop,
                "step_s": step, "message": f"{type(e).__name__}: {e}", "parameters": values}, None, {}
    return run.summary, run.history, {}


def run_task(task: dict, files: dict | None = None, scratch: str | None = None) -> dict:
    """One run (in a worker): ``{"summary", "history", "files"}``; never writes output (only
    temporary files under ``scratch``). ``files``: the bytes of the SSP and ``.ssv`` files by
    sha256; ``"files"`` of the result: the master's output files the task keeps (``keep_files``)."""
    with _RUN_LOCK:
        t0 = time.perf_counter()
        if task["runner"] == "fmu":
            summary, history, kept = _run_fmu(task, files, scratch)
        else:
            summary, history, kept = _run_direct(task)
        wall = time.perf_counter() - t0
    summary["batch"] = {"point": task["point"], "seed": task["seed"], "wall_s": wall,
                        "worker": f"{platform.node()}:{os.getpid()}"}
    return {"summary": summary, "history": history, "files": kept}


def warm_up(runner: str = "direct") -> str:
    """Import what a run needs (for benchmarks: keep import time out of the measurement)."""
    navigation.import_errors_module()
    if runner == "fmu":
        import fmpy.fmi2  # noqa: F401, PLC0415 - warm-up: importing it is the point
    return f"{os.getpid()}"


# --------------------------------------------------------------------------------------------
# client side


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None,
                connect_timeout: float = DEFAULT_CONNECT_TIMEOUT_S, in_process: bool = False):
    """Where the runs go: a ``dask.distributed.Client`` on a new LocalCluster (``workers``
    processes of one thread, default one per core) or connected to ``scheduler``, closed (and the
    cluster stopped) after; ``in_process`` (one local job): :data:`IN_PROCESS`, no cluster."""
    if in_process and scheduler is None:
        yield IN_PROCESS
        return
    from dask.distributed import Client, LocalCluster  # noqa: PLC0415 - Dask only when runs are distributed

    if scheduler is not None:
        if workers is not None:
            raise InputError("--workers and --scheduler exclude each other (the cluster has its workers)")
        try:
            client = Client(scheduler, timeout=connect_timeout)
        except (OSError, ValueError, TypeError) as e:
            raise InputError(f"--scheduler {scheduler}: cannot connect ({e})") from None
        try:
            try:
                client.wait_for_workers(1, timeout=connect_timeout)
            except (TimeoutError, OSError):
                raise InputError(f"--scheduler {scheduler}: no worker connected within "
                                 f"{connect_timeout:g} s") from None
            yield client
        finally:
            client.close()
        return
    if workers is None:
        from dask.system import CPU_COUNT  # noqa: PLC0415 - Dask only when runs are distributed
        workers = CPU_COUNT
    if int(workers) < 1:
        raise InputError(f"--workers {workers}: must be >= 1")
    cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def n_workers(client) -> int:
    """The client's worker count (1 for this process)."""
    return 1 if client is IN_PROCESS else len(client.scheduler_info().get("workers", {}))


def new_scratch() -> str:
    """A scratch folder name for one execution (created by the workers that need it)."""
    return str(Path(tempfile.gettempdir()) / f"sins-fmu-batch-{uuid.uuid4().hex[:16]}")


@contextlib.contextmanager
def scratch_folder():
    """A scratch folder name, removed on the way out: enter it before :func:`dask_client`, so it
    goes after the cluster has stopped (a worker stopped mid-run may have written to it)."""
    path = new_scratch()
    try:
        yield path
    finally:
        remove_dir(path)


def clean_leftovers(runs) -> None:
    """Remove temporary folders an interrupted execution left (``.<run>.*.part`` / ``.old``)."""
    for runs_dir in {r.folder.parent for r in runs if r.folder is not None}:
        if runs_dir.is_dir():
            for d in runs_dir.glob(".*"):
                if d.is_dir() and (d.name.endswith(".part") or d.name.endswith(".old")):
                    shutil.rmtree(d, ignore_errors=True)


def write_run(run: Run, result: dict) -> None:
    """Write a run folder atomically: a temporary folder beside it, renamed into place."""
    runs_dir = run.folder.parent
    runs_dir.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{run.folder.name}.", suffix=".part", dir=runs_dir))
    old = None
    try:
        os.chmod(tmp, 0o755)
        if result.get("history"):
            np.savez_compressed(tmp / HISTORY_FILE, **result["history"])
        for name, data in (result.get("files") or {}).items():
            (tmp / name).write_bytes(data)
        write_json(tmp / TASK_FILE, run.task)
        write_json(tmp / SUMMARY_FILE, result["summary"])
        if run.folder.exists():
            old = runs_dir / f".{run.folder.name}.{uuid.uuid4().hex}.old"
            os.replace(run.folder, old)
        os.replace(tmp, run.folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _bar(total: int, initial: int, enabled: bool, desc: str):
    return progress(total, enabled, desc, "run", initial)


def _failed(scenario: str, e: Exception) -> dict:
    return {"summary": {"scenario": scenario, "status": "failed", "message": f"{type(e).__name__}: {e}"},
            "history": None, "files": {}}


@contextlib.contextmanager
def _noticed_interrupts():
    """An Event set by Ctrl-C (SIGINT, which still raises KeyboardInterrupt): an FMU's Python code
    turns the KeyboardInterrupt into a fatal FMU status, i.e. a failed run, and the run's result
    must then not be taken for a finished run."""
    event = threading.Event()
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield event
        return

    def handler(signum, frame):
        event.set()
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    try:
        yield event
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def _in_process(pending, files, scratch, scenario):
    with _noticed_interrupts() as interrupted:
        for run in pending:
            try:
                result = run_task(run.task, files, scratch)
            except Exception as e:  # noqa: BLE001 - as a task that raised in a worker: recorded
                result = _failed(scenario, e)
            if interrupted.is_set():
                raise KeyboardInterrupt
            yield run, result


def _on_dask(client, pending, files, scratch, scenario):
    from dask.distributed import as_completed  # noqa: PLC0415 - Dask only when runs are distributed

    shared = client.scatter([files], broadcast=True)[0] if files else None
    futures = {client.submit(run_task, r.task, shared, scratch, pure=False): r for r in pending}
    try:
        for fut in as_completed(futures):
            try:
                result = fut.result()
            except Exception as e:  # noqa: BLE001 - the worker died or the task raised: record it
                result = _failed(scenario, e)
            yield futures[fut], result
    finally:
        client.cancel([f for f in futures if not f.done()])
        with contextlib.suppress(Exception):
            client.run(remove_dir, scratch)


def execute(runs, client, files: dict | None = None, scenario: str = "", progress: bool = True,
            desc: str = "batch", scratch: str | None = None) -> list:
    """Compute every pending run (not ``done``) on ``client`` (:func:`dask_client`), write each run
    with a folder as it completes, set its ``summary``/``done``; return the ids of the runs
    computed. Finished runs stay written when this is interrupted; the scratch folder is removed."""
    runs = list(runs)
    clean_leftovers(runs)
    pending = [r for r in runs if not r.done]
    computed = []
    if not pending:
        return computed
    scratch = scratch or new_scratch()
    bar = _bar(len(runs), len(runs) - len(pending), progress, desc)
    results = _in_process(pending, files, scratch, scenario) if client is IN_PROCESS else \
        _on_dask(client, pending, files, scratch, scenario)
    try:
        for run, result in results:
            if run.folder is not None:
                write_run(run, result)
            run.summary, run.done = result["summary"], result["summary"].get("status") == "ok"
            computed.append(run.id)
            bar.update(1)
    finally:
        results.close()
        bar.close()
        remove_dir(scratch)
    return computed
