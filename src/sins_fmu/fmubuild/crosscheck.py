"""The FMI cross-check package of the built FMUs: ``sins-fmu build --cross-check DIR``.

Per FMU (Trajectory, Imu, ImuPlayback, Ins) ``DIR/<Model>/``: ``<Model>.fmu``,
``<Model>_ref.csv`` (the reference result), ``<Model>_in.csv`` (its inputs, for FMUs with
inputs), ``<Model>_ref.opt`` (StartTime, StopTime, StepSize, RelTol) and ``ReadMe.txt``. The CSVs
follow the cross-check rules: time first, names quoted exactly as in the model description,
comma-separated, no units row.

The scenario (every FMU with its default parameters): 1000 s to 1010 s at 0.01 s, where the
default trajectory starts to accelerate and rock; ImuPlayback, which has no inputs, plays its
default record (``playback_default.csv`` in its resources: standing still, 0 s to 100 s,
``imu_fmu.playback_default``) from 0 s to 10 s at 0.01 s. The Trajectory runs alone; the Imu's
inputs are the Trajectory's outputs, the Ins's the Imu's outputs and the Trajectory's altitude.
An input row at time t_k holds what the FMU needs for the step [t_k, t_k + h] (Gauss-Seidel: the
upstream outputs at t_k + h, with their increments over the step), the value an importer sets
before ``fmi2DoStep(t_k, h)``; the first row is also the value set during initialization. The
reference rows are the outputs after initialization and after each step.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

START_S, STOP_S, STEP_S, REL_TOL = 1000.0, 1010.0, 0.01, 1e-6
MODELS = ("Trajectory", "Imu", "ImuPlayback", "Ins")
#: (start, stop) of a model whose scenario is not START_S..STOP_S: ImuPlayback's default record
#: spans 0 s to 100 s
SPANS = {"ImuPlayback": (0.0, 10.0)}
# Ins.alt_aid_m <- Trajectory.alt_m; every other input of Imu / Ins has its source's output name
# (Imu: in_<name> <- Trajectory.<name>)


@dataclass
class Table:
    names: list          # column names after "time"
    time: np.ndarray     # (n,)
    values: np.ndarray   # (n, len(names))


def span(model: str) -> tuple:
    """(start, stop) of ``model``'s scenario in s."""
    return SPANS.get(model, (START_S, STOP_S))


def _grid(start: float = START_S, stop: float = STOP_S) -> np.ndarray:
    n = int(round((stop - start) / STEP_S))
    return start + STEP_S * np.arange(n + 1)


def _simulate(fmu_path: Path, inputs: Table | None, start: float = START_S, stop: float = STOP_S) -> Table:
    """Step one FMU over the grid with ``inputs`` (row k set before step k and in
    initialization) and record every output after initialization and after each step."""
    md = read_model_description(str(fmu_path))
    unzipdir = extract(str(fmu_path))
    variables = {v.name: v for v in md.modelVariables}
    outs = [v for v in md.modelVariables if v.causality == "output"]
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=md.modelName)
    times = _grid(start, stop)
    rows = []
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=start, stopTime=stop)
        in_vrs = [variables[n].valueReference for n in inputs.names] if inputs is not None else []

        def set_inputs(k):
            if in_vrs:
                fmu.setReal(in_vrs, inputs.values[k].tolist())

        def sample():
            real = [v.valueReference for v in outs if v.type == "Real"]
            integer = [v.valueReference for v in outs if v.type != "Real"]
            r, i = iter(fmu.getReal(real)), iter(fmu.getInteger(integer) if integer else [])
            rows.append([next(r) if v.type == "Real" else float(next(i)) for v in outs])

        fmu.enterInitializationMode()
        set_inputs(0)
        fmu.exitInitializationMode()
        sample()
        for k, t in enumerate(times[:-1]):
            set_inputs(k)
            fmu.doStep(currentCommunicationPoint=float(t), communicationStepSize=STEP_S)
            sample()
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)
    return Table([v.name for v in outs], times, np.array(rows))


def _inputs_from(md_path: Path, upstream: dict) -> Table:
    """The input table of an FMU from the upstream outputs ``{name: column}`` (rows after
    each upstream step): row k = upstream row k + 1 (the last row repeats the last value)."""
    md = read_model_description(str(md_path))
    names = [v.name for v in md.modelVariables if v.causality == "input"]
    cols = []
    for n in names:
        src = "alt_m" if n == "alt_aid_m" else (n[3:] if n.startswith("in_") else n)
        c = upstream[src]
        cols.append(np.concatenate((c[1:], c[-1:])))
    return Table(names, _grid(), np.column_stack(cols))


def _columns(table: Table) -> dict:
    return {n: table.values[:, j] for j, n in enumerate(table.names)}


def write_csv(path: Path, table: Table) -> Path:
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(['"time"'] + [f'"{n}"' for n in table.names]) + "\n")
        for t, row in zip(table.time, table.values):
            f.write(",".join([repr(float(t))] + [repr(float(x)) for x in row]) + "\n")
    return path


def _readme(model: str, has_inputs: bool) -> str:
    start, stop = span(model)
    if model == "ImuPlayback":
        scenario = ["Scenario: default parameters: the FMU plays its default record (resources/",
                    "playback_default.csv: standing still, level, facing north at 68 deg N, 30 deg E,",
                    f"100 m; 0 s to 100 s), here from {start:g} s to {stop:g} s, step 0.01 s."]
    else:
        scenario = [f"Scenario: default parameters, {start:g} s to {stop:g} s, step 0.01 s (the default "
                    "trajectory starts", f"to accelerate northwards and to rock at {start:g} s)."]
    feed = {"Trajectory": "none (no inputs)", "ImuPlayback": "none (no inputs)",
            "Imu": "Imu_in.csv: the Trajectory FMU's outputs of the same scenario",
            "Ins": "Ins_in.csv: the Imu FMU's outputs (default sensor errors, seed 1) and the "
                   "Trajectory's alt_m as alt_aid_m"}[model]
    return "\n".join([
        f"{model}.fmu: FMI 2.0 co-simulation, built by sins-fmu with pythonfmu (Linux x86-64).",
        *scenario,
        f"Inputs: {feed}.",
        *(["An input row at time t holds the values set before fmi2DoStep(t, 0.01) (the upstream",
           "outputs at t + 0.01 s with their increments over the step); the first row is also set in",
           "initialization mode."] if has_inputs else []),
        f"{model}_ref.csv: the outputs after initialization and after every step.",
        f"Reproduce: fmpy.simulate_fmu(FMU, start_time={start:g}, stop_time={stop:g}, step_size=0.01,",
        "output_interval=0.01" + (", input=fmpy.util.read_csv('..._in.csv')" if has_inputs else "") + ").",
        "Generated by: sins-fmu build --cross-check DIR", ""]).replace("\n\n", "\n")


def write_cross_check(out_dir, fmus: dict) -> dict:
    """Write the package for ``fmus`` (``{model: path}``, at least MODELS) into ``out_dir``;
    returns ``{model: folder}``."""
    out_dir = Path(out_dir)
    results, written = {}, {}
    for model in MODELS:
        fmu = Path(fmus[model])
        inputs = None
        if model == "Imu":
            inputs = _inputs_from(fmu, _columns(results["Trajectory"]))
        elif model == "Ins":
            inputs = _inputs_from(fmu, {**_columns(results["Imu"]), "alt_m": _columns(results["Trajectory"])["alt_m"]})
        start, stop = span(model)
        results[model] = _simulate(fmu, inputs, start, stop)
        d = out_dir / model
        d.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(fmu, d / f"{model}.fmu")
        write_csv(d / f"{model}_ref.csv", results[model])
        if inputs is not None:
            write_csv(d / f"{model}_in.csv", inputs)
        (d / f"{model}_ref.opt").write_text(
            f"StartTime, {start!r}\nStopTime, {stop!r}\nStepSize, {STEP_S!r}\nRelTol, {REL_TOL!r}\n",
            encoding="utf-8")
        (d / "ReadMe.txt").write_text(_readme(model, inputs is not None), encoding="utf-8")
        written[model] = d
    return written
