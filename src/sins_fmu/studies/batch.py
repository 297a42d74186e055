"""Batch runs: Monte Carlo seeds and parameter sweeps, one run per task on the studies' executor.

``sins-fmu batch ssp/<case>.ssp --seeds N [--sweep C.p=a:b:n ...] [--ssv-table FILE]`` runs every
(sweep point, seed) pair as one Dask task (:mod:`sins_fmu.studies.executor`), on a
``dask.distributed.LocalCluster`` of this machine (``--workers N`` processes of one thread each,
default: one per core) or on an existing cluster (``--scheduler ADDRESS``). Run ``k`` sets
``Imu.seed = k`` and adds the initial attitude errors ``mcstats.initial_errors(k, ...)`` to the
point's initial attitude; the result of a run does not depend on where or in which order it runs
(tests/studies/test_batch.py: bit-for-bit equal to montecarlo's runs in one process, locally and on a
separately started scheduler and worker). ``sins-fmu montecarlo`` is a batch without sweep.

Layout of ``--out DIR`` (see docs/batch.md)::

    DIR/batch_summary.json, DIR/batch_table.md     every point: runs, ok, median and 5-95 % band
    DIR/runs/seed_<k>/                             without a sweep (montecarlo's layout), or
    DIR/points/<point>/runs/seed_<k>/              per sweep point, e.g. points/Ins.align_end_s=300
        summary.json  errors.npz  task.json        the run: summary, error history, what was run
    DIR[/points/<point>]/mc_summary.json, mc_table.md, mc_envelopes.png   (mcstats.aggregate)

Each task returns the run's summary and its error history decimated to ``--output-interval``
(default 10 s); the client writes the run folder as the task completes, into a temporary folder
renamed into place, so a folder ``seed_<k>`` always is complete. A run folder whose
``summary.json`` says ``ok`` and whose ``task.json`` matches the run is not recomputed: an
interrupted batch resumes where it stopped. A failed run (its FMU or the core raised) is written
with ``"status": "failed"`` and its message, the batch goes on, and is tried again next time.
Interrupted (Ctrl-C: exit code 130), ``batch_summary.json`` says ``"status": "interrupted"`` and
lists the runs not run (``not_run``); the finished runs are aggregated.

Workers need this package installed (as for the master); the SSP and ``.ssv`` files are sent to
them with the tasks (no shared file system needed). FMU runs in a worker follow the master's
import discipline: ``sins_core`` is imported before any FMU is loaded (the bundle-hash check of
``fmu_adapter.bundle``), and a worker runs one co-simulation at a time even if it has more
threads.
"""
from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cosim.results import write_json
from ..exceptions import InputError
from ..fileio import atomic_write_text
from ..runs import prepare_run
from ..ssp import parameters as P
from ..ssp import variable_type
from . import executor
from .defaults import DEFAULT_CONNECT_TIMEOUT_S, DEFAULT_OUTPUT_INTERVAL_S, RUNNERS
from .direct import direct_inputs
from .executor import SUMMARY_FILE, TASK_FILE, Run, dask_client
from .mcstats import DEFAULT_PSI_STD_RAD, DEFAULT_TILT_STD_RAD, initial_errors
from .mcstats import aggregate as aggregate_point

ATTITUDE = ("Ins.psi0_rad", "Ins.theta0_rad", "Ins.gamma0_rad")
#: parameters a sweep must not touch (set per run)
PER_RUN = ("Imu.seed",)
MAX_NAME = 200  # longest point folder name before it is replaced by a hash


# --------------------------------------------------------------------------------------------
# sweeps


def parse_sweep(text: str) -> tuple[str, list[float]]:
    """``"C.p=a:b:n"`` -> ``("C.p", n values from a to b)`` (``numpy.linspace``; n = 1 gives a)."""
    origin = f"--sweep {text}"
    key, sep, spec = str(text).partition("=")
    comp, dot, name = key.strip().partition(".")
    parts = spec.split(":")
    if not sep or not dot or not comp or not name or len(parts) != 3:
        raise InputError(f"{origin}: expected Component.parameter=a:b:n (n values from a to b)")
    try:
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(f"{origin}: a = {parts[0]!r} and b = {parts[1]!r} must be numbers") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise InputError(f"{origin}: a = {parts[0]!r} and b = {parts[1]!r} must be finite")
    try:
        n = int(parts[2])
    except ValueError:
        raise InputError(f"{origin}: n = {parts[2]!r} must be a whole number >= 1") from None
    if n < 1:
        raise InputError(f"{origin}: n = {n} must be >= 1")
    return f"{comp}.{name}", [float(v) for v in np.linspace(a, b, n)]


def read_ssv_table(path) -> list[Path]:
    """The ``.ssv`` files of a table: one path per line (relative to the table's folder), blank
    lines and ``#`` comments ignored."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"--ssv-table {path}: no such file")
    rows = []
    for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        f = Path(text)
        f = f if f.is_absolute() else path.parent / f
        if not f.is_file():
            raise InputError(f"--ssv-table {path}, line {i}: {text}: no such file")
        rows.append(f)
    if not rows:
        raise InputError(f"--ssv-table {path}: no .ssv file listed")
    return rows


def _fmt(value) -> str:
    return f"{value:.12g}" if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class Point:
    """One sweep point: the swept values (``(("C.p", value), ...)``) and the table's ``.ssv``."""
    values: tuple = ()
    ssv: Path | None = None
    name: str = ""  # folder name under points/; "" = the only point of a batch without sweep

    @property
    def label(self) -> str:
        parts = ([f"ssv={self.ssv.stem}"] if self.ssv is not None else []) + \
            [f"{k}={_fmt(v)}" for k, v in self.values]
        return "+".join(parts)


def sweep_points(sweeps=(), ssv_rows=None) -> list[Point]:
    """The Cartesian product of the ``.ssv`` table rows and every sweep's values, named."""
    axes = []
    for text in sweeps:
        name, values = parse_sweep(text)
        if name in (a[0] for a in axes):
            raise InputError(f"--sweep {text}: {name} is swept twice")
        axes.append((name, values))
    if not axes and not ssv_rows:
        return [Point()]
    rows = list(ssv_rows) if ssv_rows else [None]
    points = []
    for ssv in rows:
        for combo in itertools.product(*[v for _, v in axes]):
            p = Point(tuple(zip([a[0] for a in axes], combo)), ssv)
            label = p.label
            if len(label.encode()) > MAX_NAME:
                label = "p_" + hashlib.sha256(label.encode()).hexdigest()[:16]
            points.append(Point(p.values, p.ssv, label))
    seen = {}
    for p in points:
        if p.name in seen:
            what = "the .ssv table has two files named " + repr(p.ssv.stem) if p.ssv is not None \
                and not p.values else f"two sweep points are both named {p.name!r}"
            raise InputError(f"--sweep/--ssv-table: {what} (values repeat at 12 significant digits)")
        seen[p.name] = p
    return points


# --------------------------------------------------------------------------------------------
# the plan: every run, checked before anything runs or is written


@dataclass
class Plan:
    ssp: Path
    scenario: str
    runner: str
    seeds: list
    out: Path
    points: list
    runs: list
    files: dict = field(default_factory=dict)  # sha256 -> bytes of the SSP and .ssv files
    psi_std: float = DEFAULT_PSI_STD_RAD
    tilt_std: float = DEFAULT_TILT_STD_RAD
    output_interval_s: float = DEFAULT_OUTPUT_INTERVAL_S
    stop_time_s: float | None = None

    def point_dir(self, point: Point) -> Path:
        return self.out / "points" / point.name if point.name else self.out

    @property
    def pending(self) -> list:
        return [r for r in self.runs if not r.done]


def _file_ref(path: Path, files: dict) -> dict:
    data = Path(path).read_bytes()
    digest = hashlib.sha256(data).hexdigest()
    files[digest] = data
    return {"name": Path(path).name, "path": str(path), "sha256": digest}


def _identity(task: dict) -> dict:
    """What makes two runs the same run (file contents excepted: a rebuilt SSP resumes)."""
    strip = lambda ref: {"name": ref["name"]}  # noqa: E731
    out = {k: v for k, v in task.items() if k not in ("ssp", "ssv")}
    if "ssp" in task:
        out["ssp"] = strip(task["ssp"])
    if "ssv" in task:
        out["ssv"] = [strip(r) for r in task["ssv"]]
    return json.loads(json.dumps(out))


def _variable_text(full: str, value: float, variables: dict, origin: str) -> str:
    """``--set`` text of a swept value, checked like a ``--set`` (name, type, range)."""
    comp, _, name = full.partition(".")
    var = variables.get(comp, {}).get(name)
    if var is not None and variable_type(var) == "Integer":
        if not float(value).is_integer():
            raise InputError(f"{origin}: {full} is an Integer parameter; {value!r} is not a whole number")
        text = str(int(value))
    elif var is not None and variable_type(var) != "Real":
        raise InputError(f"{origin}: {full} is a {variable_type(var)} parameter; only Real and "
                         "Integer parameters can be swept")
    else:
        text = repr(float(value))
    P.resolve_text(comp, name, text, variables, origin)  # raises InputError naming the value
    return text


def plan_batch(ssp_path, seeds, out_dir, runner: str = "fmu", sweeps=(), ssv_table=None, ssv=(),
               sets=(), stop_time=None, output_interval_s: float = DEFAULT_OUTPUT_INTERVAL_S,
               psi_std: float = DEFAULT_PSI_STD_RAD, tilt_std: float = DEFAULT_TILT_STD_RAD,
               keep_files=(), force: bool = False) -> Plan:
    """Check every option and build every run's task; raise InputError (nothing written).

    ``keep_files``: the master's output files an FMU run keeps in its folder (montecarlo keeps
    ``result.csv``). ``force``: a run folder holding a run with other settings is recomputed
    (and replaced) instead of refused."""
    if runner not in RUNNERS:
        raise InputError(f"--runner {runner!r}: must be one of {', '.join(RUNNERS)}")
    seeds = [int(k) for k in seeds]
    if not seeds:
        raise InputError("--seeds: at least one seed is needed")
    if min(seeds) < 0:
        raise InputError(f"--seeds: seed {min(seeds)} must be >= 0")
    if len(set(seeds)) != len(seeds):
        raise InputError(f"--seeds: repeated seeds in {seeds}")
    ssp_path = Path(ssp_path)
    ssv = [Path(f) for f in ssv]
    sets = list(sets)
    with prepare_run(ssp_path, ssv=ssv, sets=sets, stop_time=stop_time,
                     output_interval_s=output_interval_s) as run:
        return _plan(run, seeds, out_dir, runner, sweeps, ssv_table, ssv, sets, output_interval_s,
                     psi_std, tilt_std, keep_files, force)


def _plan(prep, seeds, out_dir, runner, sweeps, ssv_table, ssv, sets, output_interval_s, psi_std,
          tilt_std, keep_files, force=False) -> Plan:
    """The plan of a prepared run (``plan_batch``); every layer of parameters is the run's own,
    resolved once against its FMUs (units included), and a sweep point's are resolved the same way."""
    ssp_path, scenario, variables = prep.setup.ssp_path, prep.name, prep.variables
    bindings, global_ssv, global_sets = prep.layer("ssp"), prep.layer("ssv"), prep.layer("set")
    stop_resolved, step_s = prep.setup.stop_time, prep.setup.step
    if not all(n in variables.get(c, {}) for c, _, n in (a.partition(".") for a in ATTITUDE + PER_RUN)):
        raise InputError(f"{ssp_path}: the system has no {', '.join(ATTITUDE + PER_RUN)}")
    if runner == "direct":
        prep.direct_values()   # InputError if the direct runner cannot compute this SSP

    ssv_rows = read_ssv_table(ssv_table) if ssv_table is not None else None
    points = sweep_points(sweeps, ssv_rows)
    set_names = {a.full_name for a in global_sets}
    files: dict = {}
    ssp_ref = _file_ref(ssp_path, files) if runner == "fmu" else {"name": ssp_path.name, "path": str(ssp_path)}
    ssv_refs = ([_file_ref(f, files) for f in ssv] if runner == "fmu"
                else [{"name": f.name, "path": str(f)} for f in ssv])
    sweep_texts = {parse_sweep(t)[0]: t for t in sweeps}
    plan = Plan(ssp_path, scenario, runner, seeds, Path(out_dir), points, [], files, psi_std, tilt_std,
                float(output_interval_s), stop_resolved)
    for point in points:
        point_ssv = prep.resolve_ssv(point.ssv) if point.ssv is not None else []
        point_sets = []
        for full, value in point.values:
            origin = f"--sweep {sweep_texts[full]}"
            if full in PER_RUN:
                raise InputError(f"{origin}: {full} is set per run (--seeds); it cannot be swept")
            if full in set_names:
                raise InputError(f"{origin}: {full} is also given with --set")
            point_sets.append(f"{full}={_variable_text(full, value, variables, origin)}")
        swept = prep.resolve_sets(point_sets)
        layers = bindings + global_ssv + point_ssv + global_sets + swept
        base = {k: float(prep.parameters(k.split(".")[0], layers)[k.split(".")[1]]) for k in ATTITUDE}
        values = prep.direct_values(layers) if runner == "direct" else None
        for seed in seeds:
            d = initial_errors(seed, psi_std, tilt_std)
            common = {"runner": runner, "scenario": scenario, "seed": seed, "point": point.name,
                      "output_interval_s": float(output_interval_s), "psi_std_rad": float(psi_std),
                      "tilt_std_rad": float(tilt_std)}
            if runner == "fmu":
                run_sets = [f"Imu.seed={seed}"] + [f"{k}={base[k] + d[i]!r}" for i, k in enumerate(ATTITUDE)]
                task = dict(common, ssp=ssp_ref, ssv=ssv_refs + ([_file_ref(point.ssv, files)] if point.ssv else []),
                            sets=sets + point_sets + run_sets, stop_time=stop_resolved)
                if keep_files:
                    task["keep_files"] = list(keep_files)
            else:
                over = dict(values, **{"Imu.seed": seed}, **{k: base[k] + d[i] for i, k in enumerate(ATTITUDE)})
                try:
                    direct_inputs(over)
                except (KeyError, ValueError) as e:
                    where = f" at sweep point {point.name}" if point.name else ""
                    raise InputError(f"--runner direct{where}: {e}") from None
                task = dict(common, ssv=[{"name": f.name} for f in ssv] +
                            ([{"name": point.ssv.name}] if point.ssv else []),
                            values=over, stop_time=stop_resolved, step_s=step_s)
            folder = plan.point_dir(point) / "runs" / f"seed_{seed}"
            run = Run(f"{point.name}/seed_{seed}" if point.name else f"seed_{seed}", task, folder, point, seed)
            _check_existing(run, force)
            plan.runs.append(run)
    return plan


def _check_existing(run: Run, force: bool = False) -> None:
    """Mark a finished run done; a folder of another run is an error (never overwritten), or with
    ``force`` a run to compute again (its folder is replaced when the new run is written)."""
    folder = run.folder
    if not folder.exists():
        return
    task_path, summary_path = folder / TASK_FILE, folder / SUMMARY_FILE
    if task_path.is_file():
        try:
            stored = json.loads(task_path.read_text())
        except ValueError:
            stored = None
        if stored is not None and _identity(stored) != _identity(run.task) and force:
            return
        if stored is not None and _identity(stored) != _identity(run.task):
            diff = sorted(k for k in set(_identity(stored)) | set(_identity(run.task))
                          if _identity(stored).get(k) != _identity(run.task).get(k))
            raise InputError(f"{folder}: holds a run with other settings ({', '.join(diff)}); "
                             "use another --out, or --force to replace it")
    elif summary_path.is_file() and force:
        return
    elif summary_path.is_file():
        raise InputError(f"{folder}: holds a run not written by sins-fmu batch (no {TASK_FILE}); "
                         "use another --out, or --force to replace it")
    if summary_path.is_file() and task_path.is_file():
        try:
            s = json.loads(summary_path.read_text())
        except ValueError:
            return
        if s.get("status") == "ok":
            run.done, run.summary = True, s


# --------------------------------------------------------------------------------------------
# execution (sins_fmu.studies.executor), aggregation


def execute(plan: Plan, client, progress: bool = True, desc: str = "batch", scratch: str | None = None) -> list:
    """Compute the plan's pending runs on ``client`` (``executor.dask_client``), writing each as it
    completes; return the ids of the runs computed. Finished runs stay written when interrupted."""
    return executor.execute(plan.runs, client, plan.files, plan.scenario, progress, desc, scratch)


def aggregate(plan: Plan, status: str = "complete") -> dict:
    """Per point the Monte Carlo aggregate (mc_summary.json, mc_table.md, mc_envelopes.png), then
    batch_summary.json and batch_table.md over all points. ``status``: ``"complete"`` (every run
    was computed or found) or ``"interrupted"``; ``not_run`` lists the runs without a result."""
    points = []
    not_run = [r.id for r in plan.runs if r.summary is None]
    missing = "not run (interrupted)" if status == "interrupted" else "not run"
    for point in plan.points:
        runs = [r for r in plan.runs if r.point == point]
        results = {r.seed: (r.summary if r.summary is not None else {"status": "failed", "message": missing})
                   for r in runs}
        s = aggregate_point(results, plan.point_dir(point), plan.scenario, plan.psi_std, plan.tilt_std)
        points.append({"name": point.name, "values": dict(point.values),
                       "ssv": str(point.ssv) if point.ssv is not None else None,
                       "dir": str(plan.point_dir(point).relative_to(plan.out)) if point.name else ".",
                       "runs": s["runs"], "ok": s["ok"], "failed": s["failed"], "final": s["final"],
                       "summary": s})
    total_ok = sum(p["ok"] for p in points)
    summary = {"scenario": plan.scenario, "ssp": str(plan.ssp), "runner": plan.runner, "seeds": plan.seeds,
               "stop_time_s": plan.stop_time_s, "output_interval_s": plan.output_interval_s,
               "initial_error_std_deg": {"heading": math.degrees(plan.psi_std), "tilt": math.degrees(plan.tilt_std)},
               "status": status, "runs": len(plan.runs), "ok": total_ok, "failed": len(plan.runs) - total_ok,
               "not_run": not_run, "points": [{k: v for k, v in p.items() if k != "summary"} for p in points]}
    plan.out.mkdir(parents=True, exist_ok=True)
    write_json(plan.out / "batch_summary.json", summary)
    rows = ["| point | runs ok | error | median | 5 % | 95 % |", "|---|---|---|---|---|---|"]
    for p in points:
        for key, v in p["final"].items():
            rows.append(f"| {p['name'] or '-'} | {p['ok']}/{p['runs']} | {key} | {v['median']:.4g} | "
                        f"{v['p5']:.4g} | {v['p95']:.4g} |")
        if not p["final"]:
            rows.append(f"| {p['name'] or '-'} | {p['ok']}/{p['runs']} | - | - | - | - |")
    atomic_write_text(plan.out / "batch_table.md", "\n".join(rows) + "\n")
    return dict(summary, points=points)


def batch(ssp_path, seeds, out_dir, runner: str = "fmu", sweeps=(), ssv_table=None, ssv=(), sets=(),
          stop_time=None, output_interval_s: float = DEFAULT_OUTPUT_INTERVAL_S, workers: int | None = None,
          scheduler: str | None = None, connect_timeout: float = DEFAULT_CONNECT_TIMEOUT_S,
          progress: bool = True, psi_std: float = DEFAULT_PSI_STD_RAD,
          tilt_std: float = DEFAULT_TILT_STD_RAD, client=None, in_process: bool = False,
          keep_files=(), desc: str = "batch", force: bool = False) -> dict:
    """Plan (check everything), run the pending runs, aggregate; return the batch summary with
    ``computed`` (ids of the runs computed now), ``reused``, ``workers`` and ``wall_s``; each of
    its ``points`` also holds the point's Monte Carlo ``summary``.

    ``client``: an existing ``dask.distributed.Client`` to use (then ``workers`` and ``scheduler``
    are not used); by default a LocalCluster of ``workers`` is started, or ``scheduler`` connected;
    ``in_process``: the runs are computed in this process, one after the other (one local job).
    Interrupted (KeyboardInterrupt): the finished runs stay written, batch_summary.json says
    ``"status": "interrupted"``, the cluster and the scratch folder are cleaned up, and the
    KeyboardInterrupt goes on to the caller."""
    wall0 = time.perf_counter()
    if workers is not None and int(workers) < 1:
        raise InputError(f"--jobs {workers}: must be >= 1")
    if scheduler is not None and workers is not None:
        raise InputError("--jobs and --scheduler exclude each other (the cluster has its workers)")
    plan = plan_batch(ssp_path, seeds, out_dir, runner=runner, sweeps=sweeps, ssv_table=ssv_table, ssv=ssv,
                      sets=sets, stop_time=stop_time, output_interval_s=output_interval_s, psi_std=psi_std,
                      tilt_std=tilt_std, keep_files=keep_files, force=force)
    computed, n_workers = [], 0
    try:
        if plan.pending:
            with executor.scratch_folder() as scratch, contextlib.nullcontext(client) if client is not None \
                    else dask_client(workers, scheduler, connect_timeout, in_process) as c:
                n_workers = executor.n_workers(c)
                computed = execute(plan, c, progress, desc, scratch)
    except KeyboardInterrupt:
        aggregate(plan, status="interrupted")
        raise
    summary = aggregate(plan)
    summary.update(computed=computed, reused=len(plan.runs) - len(computed), workers=n_workers,
                   scheduler=scheduler, wall_s=time.perf_counter() - wall0)
    return summary
