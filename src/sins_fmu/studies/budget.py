"""Error budget: the final navigation errors of a scenario per sensor-error source.

Starting from a scenario's parameters (those its SSP gives, prepared once: :mod:`sins_fmu.runs`) with every sensor
error zero, one error *source* at a time is switched on at its default (the paper's value, the
``default`` column of ``sins_core.imu.GYRO_PARAMETERS`` / ``ACCEL_PARAMETERS``) and the scenario is
run; the final signed errors are tabulated per source, together with the run with all of the
sources on at once, the root-sum-square (RSS) and the plain sum of the single-source results.
For small errors the navigation errors are linear in the sensor errors, so the all-sources run
is close to the sum, and the RSS is the budget of independent sources. Every run uses the same
Imu seed; the gyro and accelerometer triads draw from generators spawned from it and every noise
term draws a fixed count per step (sins_core.imu, sins_core.noise), so each noise term has the
same realization alone and with the others, and ``sum`` ~ ``all sources`` holds for the noise
rows too, up to the nonlinearity of the navigation errors.

Sources (``SENSOR_TERM``, e.g. ``gyro_bias``; SENSOR is ``gyro`` or ``accel``):

    bias, sf, sf_asym, nonlin    deterministic terms, all three axes at the default value
    mis                          all six misalignments (sins_core.imu.MIS_PAIRS) at one value
    N, B, K, Q                   noise terms (white rate, bias instability with its t_c, rate
                                 random walk, white angle / velocity noise), all three axes

A single axis or pair is selected by a suffix: ``gyro_bias_z``, ``accel_mis_xy``. The
quantization count ``q`` is not an error source of the budget (it is a readout property).

Terms whose default is 0 get the representative value of :func:`representative_value`
(navigation grade, documented there, marked ``representative`` in the table); with
``representative=False`` they are reported as ``default 0, not run``.

Runners: ``"direct"`` (default) is ``sins_core.simulate.run_direct``, exactly the computation of
the FMUs without FMI; ``"fmu"`` runs the SSP ``ssp/<case>.ssp`` with ``sins_fmu.navigation.run`` and
``--set`` overrides (every Imu error parameter 0, then the source's parameters).

Units: errors pitch / roll / heading in deg, north / east / horizontal / alt in m (signed, at the
stop time; sins_core.errors); sensor values in SI with the display unit of the parameter table.
"""

from __future__ import annotations

import csv
import math
import os
import time
from pathlib import Path

from fmu_adapter.units import DISPLAY_UNITS
from sins_core import imu, ins, trajectory, units
from sins_core.imu import AXES, ERROR_PARAMETERS, MIS_PAIRS

from ..exceptions import InputError, SimulationError
from ..locations import default_root
from ..runs import prepare_run
from . import executor  # the machinery when a budget runs (the parser imports this module)
from .defaults import BUDGET_SENSORS, BUDGET_TERMS
from .direct import direct_inputs

SENSORS = BUDGET_SENSORS
#: error terms of one triad that the budget turns on, in table order
TERMS = BUDGET_TERMS
NOISE_TERMS = ("N", "B", "K", "Q")
#: the errors tabulated (sins_core.errors.ERROR_KEYS without the altitude; psi_output_deg is the
#: reported-heading difference, the paper's delta Psi)
BUDGET_KEYS = ("pitch_deg", "roll_deg", "heading_deg", "psi_output_deg", "north_m", "east_m", "horizontal_m")
RUNNERS = ("direct", "fmu")
_BUDGET_HEADERS = {"pitch_deg": "pitch [deg]", "roll_deg": "roll [deg]", "heading_deg": "heading [deg]",
                   "psi_output_deg": "reported heading [deg]", "north_m": "north [m]", "east_m": "east [m]",
                   "horizontal_m": "horizontal [m]"}

_ARCSEC = units.RAD_PER_ARCSEC


# --------------------------------------------------------------------------------------------
# parameter tables


def _tables():
    """(gyro table, accel table, keys) from sins_core.imu (imported lazily, light process start)."""
    return {"gyro": imu.GYRO_PARAMETERS, "accel": imu.ACCEL_PARAMETERS}, imu.PARAMETER_KEYS


def term_row(sensor: str, term: str) -> tuple:
    """The parameter-table row (name pattern, unit, display unit, description, default, min) of a
    term; misalignments: the row of ``sins_core.imu.triad_parameters`` for the pair ``xy``
    with the pattern ``<sensor>_mis_{}_rad``."""
    if term == "mis":
        row = next(r for r in imu.triad_parameters((), sensor) if r[0] == f"{sensor}_mis_xy_rad")
        return (f"{sensor}_mis_{{}}_rad",) + tuple(row[1:])
    tables, keys = _tables()
    return tables[sensor][keys.index(term)]


def representative_value(sensor: str, term: str, g0_mps2: float = units.G0_MPS2) -> tuple:
    """(value SI, rule) for a term whose paper default is 0 (navigation-grade rules of thumb).

    - sf_asym: 1 % of the same sensor's scale-factor error default;
    - nonlin: 10 ppm of full scale, full scale 100 deg/s (gyro, k2 = 1e-5 / 1.745 rad/s
      = 5.73e-6 s/rad) or 10 g (accelerometer, k2 = 1e-5 / (10 g0) = 1.02e-7 s^2/m);
    - mis: 20 microrad (about 4 arcsec) for each of the six pairs;
    - K (rate random walk): K sqrt(1 h) = the same sensor's bias-instability default B, i.e.
      K = B / 60 s^-1/2 (gyro 0.002 deg/h/sqrt(h): 1.6e-10 rad/s/sqrt(s); accelerometer
      3.3e-7 m/s^2/sqrt(s));
    - Q (white angle / velocity noise): a readout count / sqrt(12), count 1 arcsec (gyro,
      Q = 1.40e-6 rad) or 1e-4 m/s (accelerometer, Q = 2.89e-5 m/s);
    - bias, sf, N, B: these have non-zero paper defaults (ValueError if asked).
    """
    if term == "sf_asym":
        return 0.01 * term_row(sensor, "sf")[4], "1 % of the scale-factor error"
    if term == "nonlin":
        if sensor == "gyro":
            fs = math.radians(100.0)
            return 1e-5 / fs, "10 ppm of a 100 deg/s full scale"
        return 1e-5 / (10.0 * g0_mps2), "10 ppm of a 10 g full scale"
    if term == "mis":
        return 2e-5, "20 microrad per pair"
    if term == "K":
        return term_row(sensor, "B")[4] / math.sqrt(3600.0), "K sqrt(1 h) = B"
    if term == "Q":
        if sensor == "gyro":
            return _ARCSEC / math.sqrt(12.0), "count 1 arcsec / sqrt(12)"
        return 1e-4 / math.sqrt(12.0), "count 1e-4 m/s / sqrt(12)"
    raise ValueError(f"no representative value for {sensor}_{term}: its default is not 0")


def all_sources() -> list:
    """The default source list: every sensor and term, all axes."""
    return [f"{s}_{t}" for s in SENSORS for t in TERMS]


def parse_source(name: str) -> tuple:
    """``"gyro_bias"`` -> ("gyro", "bias", ("x", "y", "z")); ``"accel_mis_xy"`` ->
    ("accel", "mis", ("xy",)). Raises InputError naming the valid sources."""
    sensor, _, rest = str(name).partition("_")
    bad = InputError(f"unknown error source {name!r}; valid: {', '.join(all_sources())} "
                     "(optionally with an axis _x/_y/_z or a misalignment pair _xy ...)")
    if sensor not in SENSORS or not rest:
        raise bad
    if rest in TERMS:
        return sensor, rest, (MIS_PAIRS if rest == "mis" else AXES)
    term, _, sel = rest.rpartition("_")
    if term not in TERMS:
        raise bad
    if (term == "mis" and sel not in MIS_PAIRS) or (term != "mis" and sel not in AXES):
        raise bad
    return sensor, term, (sel,)


def source_setting(name: str, representative: bool = True) -> dict:
    """What a source switches on: ``{"source", "sensor", "term", "parameters": {imu name: value},
    "value" (SI), "unit", "display_unit", "origin"}``; origin is ``default``, ``representative``
    or ``default 0, not run`` (then ``parameters`` is empty)."""
    sensor, term, sel = parse_source(name)
    pattern, unit, dunit, _desc, default, _lo = term_row(sensor, term)
    value, origin = float(default), "default"
    if value == 0.0:
        if representative:
            value, rule = representative_value(sensor, term)
            origin = f"representative ({rule})"
        else:
            origin = "default 0, not run"
    params = {} if value == 0.0 else {pattern.format(a): value for a in sel}
    return {"source": name, "sensor": sensor, "term": term, "parameters": params, "value": value,
            "unit": unit, "display_unit": dunit, "origin": origin}


# --------------------------------------------------------------------------------------------
# scenario -> run specification


def _parse_value(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def parse_sets(sets) -> dict:
    """``["C.p=v", ...]`` (or a dict) -> ``{"C.p": value}``; numbers become floats."""
    if sets is None:
        return {}
    if isinstance(sets, dict):
        return dict(sets)
    out = {}
    for s in sets:
        key, eq, val = str(s).partition("=")
        if not eq or "." not in key:
            raise InputError(f"--set {s!r}: expected Component.parameter=value")
        out[key.strip()] = _parse_value(val.strip())
    return out


def resolve_case(case) -> tuple:
    """``"loop"`` / ``"ssp/loop.ssp"`` / a Path -> (case name, SSP path)."""
    text = str(case)
    if text.endswith(".ssp") or os.sep in text or "/" in text:
        path = Path(text)
        return path.stem, path
    return text, default_root() / "ssp" / f"{text}.ssp"


def _check_overrides(overrides: dict):
    for key in overrides:
        comp, _, name = key.partition(".")
        if comp not in ("Trajectory", "Imu", "Ins"):
            raise InputError(f"override {key}: unknown component {comp!r}")
        if comp == "Imu" and name in ERROR_PARAMETERS:
            raise InputError(f"override {key}: the budget sets the sensor errors itself "
                             "(only the correlation times Imu.*_tc_* may be overridden)")
        if comp == "Imu" and name == "seed":
            raise InputError(f"override {key}: give the seed with seed= / --seed")


def _ideal_imu(overrides: dict) -> dict:
    """Every Imu error parameter 0, plus the Imu overrides (correlation times)."""
    out = {name: 0.0 for name in ERROR_PARAMETERS}
    out.update({k.split(".", 1)[1]: v for k, v in overrides.items() if k.startswith("Imu.")})
    return out


# --------------------------------------------------------------------------------------------
# single runs: tasks of the studies' executor (sins_fmu.studies.executor)


def direct_values(spec: dict) -> dict:
    """Every parameter of a run specification's direct run (sins_fmu.studies.direct): the
    prepared run's values, every Imu error value of the specification and the seed."""
    return {**spec["values"], **{f"Imu.{k}": v for k, v in spec["imu"].items()}, "Imu.seed": int(spec["seed"])}


def check_direct(spec: dict) -> None:
    """Raise InputError naming the parameter for an unknown or invalid one of a specification."""

    try:
        inputs = direct_inputs(direct_values(spec))
        trajectory.Track(inputs.trajectory)
        ins.validate(inputs.ins)
    except (KeyError, ValueError) as e:
        raise InputError(f"case {spec['case']!r}: {e}") from None


def _fmt_set(key, value) -> str:
    return f"{key}={value!r}" if not isinstance(value, str) else f"{key}={value}"


def run_task(spec: dict, label: str) -> dict:
    """The executor's task of one budget run (errors recorded at the stop time only)."""
    common = {"runner": spec["runner"], "scenario": spec["case"], "seed": int(spec["seed"]), "point": label,
              "stop_time": spec["stop_time"], "step_s": spec["step_s"], "output_interval_s": spec["stop_time"]}
    if spec["runner"] == "direct":
        return dict(common, values=direct_values(spec))
    sets = [_fmt_set(k, v) for k, v in spec["overrides"].items() if not k.startswith("Imu.")]
    sets += [_fmt_set(f"Imu.{k}", v) for k, v in spec["imu"].items()]
    sets.append(f"Imu.seed={int(spec['seed'])}")
    return dict(common, ssp={"name": Path(spec["ssp"]).name, "path": str(spec["ssp"])},
                ssv=[{"name": Path(f).name, "path": str(f)} for f in spec["ssv"]], sets=sets,
                keep_files=["result.csv"])


def _run_all(specs: list, labels: list, jobs: int) -> list:
    """Every run on the executor (``jobs`` local worker processes; one: this process); the final
    errors (BUDGET_KEYS, alt_m) and ``wall_s`` of each; a failed run raises SimulationError."""
    runs = [executor.Run(label, run_task(spec, label), Path(spec["out_dir"]) if spec.get("out_dir") else None)
            for spec, label in zip(specs, labels)]
    in_process = jobs == 1 or len(runs) == 1
    with executor.scratch_folder() as scratch, \
            executor.dask_client(None if in_process else min(jobs, len(runs)), in_process=in_process) as client:
        executor.execute(runs, client, scenario=specs[0]["case"], progress=False, desc="budget", scratch=scratch)
    out = []
    for run in runs:
        if run.summary.get("status") != "ok":
            raise SimulationError(f"budget run {run.id}: {run.summary.get('message', 'failed')}")
        out.append({**{k: float(run.summary["final"][k]) for k in BUDGET_KEYS + ("alt_m",)},
                    "wall_s": run.summary["batch"]["wall_s"]})
    return out


# --------------------------------------------------------------------------------------------
# the budget


def error_budget(case, sources=None, stop_time=None, step_s=0.01, runner="direct", overrides=None,
                 seed=1, representative=True, out_dir=None, jobs=1, ssp=None, ssv=()) -> dict:
    """Run the error budget of a scenario and (with ``out_dir``) write budget.csv / budget.md.

    case            scenario name (``ssp/<case>.ssp`` of the kit) or an SSP path
    sources         source names (module docstring; default :func:`all_sources`); ``[]`` runs
                    only the all-sources run, i.e. the ideal-sensor run
    stop_time       s; default the SSP's DefaultExperiment stopTime
    step_s          communication step, s
    runner          ``"direct"`` (sins_core.simulate.run_direct) or ``"fmu"`` (sins_fmu.navigation)
    overrides       ``{"Component.param": value}`` or ``["C.p=v", ...]`` applied on top of the
                    scenario (Trajectory, Ins; Imu only the correlation times ``*_tc_*``)
    seed            Imu noise seed (the same in every run)
    representative  default-0 terms: run at :func:`representative_value` (True) or report them
                    as ``default 0, not run`` (False)
    out_dir         folder for budget.csv / budget.md (and the FMU runs under runs/); None:
                    nothing written
    jobs            local worker processes (sins_fmu.studies.executor, Dask); 1: in process
    ssp             SSP path (default from ``case``)
    ssv             ``--ssv`` parameter sets applied after the SSP's bindings (before ``overrides``)

    Returns ``{"case", "runner", "stop_time_s", "step_s", "seed", "rows", "totals", "files",
    "wall_s"}``: ``rows`` one dict per source (source, sensor, term, parameters, value, unit,
    display_unit, origin, status, the BUDGET_KEYS errors, alt_m, wall_s), ``totals`` the rows
    ``all sources`` (one run with every run source on), ``RSS`` and ``sum`` of the single-source
    results.
    """
    wall0 = time.perf_counter()
    if runner not in RUNNERS:
        raise InputError(f"runner {runner!r}: must be one of {', '.join(RUNNERS)}")
    name, ssp_path = resolve_case(case)
    if ssp is not None:
        ssp_path = Path(ssp)
    names = all_sources() if sources is None else list(sources)
    settings = [source_setting(s, representative) for s in names]   # bad names fail before the SSP is read
    if not Path(ssp_path).is_file() and str(case) == name:
        raise InputError(f"case {name!r}: {ssp_path} is not built (run 'sins-fmu build'), or give an SSP file")
    overrides = parse_sets(overrides)
    _check_overrides(overrides)
    texts = [_fmt_set(k, v) for k, v in overrides.items()]
    with prepare_run(ssp_path, ssv=ssv, sets=texts, stop_time=stop_time, step_s=step_s) as run:
        stop_time, step_s = run.setup.stop_time, run.setup.step
        values = run.direct_values() if runner == "direct" else None
        name = run.name
    if not isinstance(jobs, int) or jobs < 1:
        raise InputError(f"jobs = {jobs!r}: must be an integer >= 1")
    if len(set(names)) != len(names):
        raise InputError(f"sources: repeated names in {names}")

    base = {"case": name, "runner": runner, "ssp": str(ssp_path), "stop_time": stop_time, "step_s": step_s,
            "seed": int(seed), "overrides": overrides, "ssv": [str(f) for f in ssv], "values": values}
    runs_dir = Path(out_dir) / "runs" if (out_dir is not None and runner == "fmu") else None
    ideal = _ideal_imu(overrides)
    specs, labels = [], []
    for st in settings:
        if st["parameters"]:
            specs.append({**base, "imu": {**ideal, **st["parameters"]},
                          "out_dir": str(runs_dir / st["source"]) if runs_dir else None})
            labels.append(st["source"])
    everything = {k: v for st in settings for k, v in st["parameters"].items()}
    specs.append({**base, "imu": {**ideal, **everything},
                  "out_dir": str(runs_dir / "all_sources") if runs_dir else None})
    labels.append("all sources")

    if runner == "direct":
        check_direct(specs[-1])     # bad parameters fail here, before any run starts
    results = _run_all(specs, labels, jobs)
    by_label = dict(zip(labels, results))
    rows = []
    for st in settings:
        row = {k: st[k] for k in ("source", "sensor", "term", "value", "unit", "display_unit", "origin")}
        row["parameters"] = ";".join(st["parameters"])
        res = by_label.get(st["source"])
        row["status"] = "ok" if res is not None else "not run"
        for k in BUDGET_KEYS + ("alt_m", "wall_s"):
            row[k] = res[k] if res is not None else None
        rows.append(row)
    run_rows = [r for r in rows if r["status"] == "ok"]
    allres = by_label["all sources"]
    totals = [
        {"source": "all sources", "status": "ok", "parameters": ";".join(everything),
         **{k: allres[k] for k in BUDGET_KEYS + ("alt_m", "wall_s")}},
        {"source": "RSS", "status": "ok",
         **{k: math.sqrt(sum(r[k] ** 2 for r in run_rows)) for k in BUDGET_KEYS + ("alt_m",)}},
        {"source": "sum", "status": "ok",
         **{k: sum(r[k] for r in run_rows) for k in BUDGET_KEYS + ("alt_m",) if k != "horizontal_m"}},
    ]
    totals[2]["horizontal_m"] = math.hypot(totals[2]["north_m"], totals[2]["east_m"])
    result = {"case": name, "runner": runner, "stop_time_s": stop_time, "step_s": step_s, "seed": int(seed),
              "overrides": overrides, "rows": rows, "totals": totals, "files": {}}
    result["wall_s"] = time.perf_counter() - wall0
    if out_dir is not None:
        result["files"] = write_budget(result, out_dir)
    return result


# --------------------------------------------------------------------------------------------
# output


CSV_COLUMNS = ("source", "sensor", "term", "parameters", "value", "unit", "display_value", "display_unit",
               "origin", "status") + BUDGET_KEYS + ("alt_m", "wall_s")


def display_value(value, unit, display_unit):
    """``value`` (SI, in ``unit``) in ``display_unit`` (fmu_adapter.units.DISPLAY_UNITS, plus
    deg/sqrt(h)); None when there is no display unit or no conversion."""
    if value is None or display_unit is None:
        return None
    if display_unit == "deg/sqrt(h)" and unit == "rad/sqrt(s)":
        return value * units.DEG_PER_RAD * 60.0
    base_unit, factor = DISPLAY_UNITS.get(display_unit, (None, None))
    return value * factor if base_unit == unit else None


def write_budget(result: dict, out_dir) -> dict:
    """Write ``budget.csv`` (every row, SI and display values) and ``budget.md`` (a markdown
    table) into ``out_dir``; returns ``{"csv": path, "md": path}``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out / "budget.csv", out / "budget.md"
    with csv_path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for row in result["rows"] + result["totals"]:
            r = dict(row)
            r["display_value"] = display_value(row.get("value"), row.get("unit"), row.get("display_unit"))
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in CSV_COLUMNS})
    md_path.write_text(budget_markdown(result))
    return {"csv": csv_path, "md": md_path}


def _g(x, fmt="{:.4g}"):
    return "" if x is None else fmt.format(x)


def budget_markdown(result: dict) -> str:
    """The budget as a markdown table (one row per source, then all sources / RSS / sum)."""
    over = ", ".join(f"{k}={v}" for k, v in result.get("overrides", {}).items()) or "none"
    lines = [f"# Error budget: {result['case']}", "",
             f"Runner `{result['runner']}`, stop time {result['stop_time_s']:g} s, step {result['step_s']:g} s, "
             f"Imu seed {result['seed']}, overrides: {over}.",
             "Final signed errors (INS - truth) with one sensor-error source on at a time, every other "
             "sensor error 0; `all sources`: one run with all of them on; `RSS` / `sum`: root-sum-square / "
             "sum of the single-source rows.", "",
             "| source | value | origin | " + " | ".join(_BUDGET_HEADERS[k] for k in BUDGET_KEYS) + " |",
             "|---|---|---|" + "---:|" * len(BUDGET_KEYS)]
    for row in result["rows"] + result["totals"]:
        value = ""
        if row.get("value") is not None and "unit" in row:
            dv = display_value(row["value"], row["unit"], row["display_unit"])
            value = f"{row['value']:.4g} {row['unit']}"
            if dv is not None:
                value += f" ({dv:.4g} {row['display_unit']})"
        origin = row.get("origin", "")
        if row.get("status") == "not run":
            cells = ["not run"] * len(BUDGET_KEYS)
        else:
            cells = [_g(row[k], "{:.3e}") for k in BUDGET_KEYS]
        name = row["source"] if "sensor" in row else f"**{row['source']}**"
        lines.append("| " + " | ".join([name, value, origin] + cells) + " |")
    lines.append("")
    return "\n".join(lines)
