"""A run without FMI: sins_core.simulate.run_direct and its summary.

The one direct run of the studies (montecarlo, batch, budget): the FMUs' computation on the
parameters the SSP gives them (:meth:`sins_fmu.runs.Run.direct_values`: the FMUs' start values,
the SSP's bindings, ``--ssv`` and ``--set``; per-run values on top), with the summary the master
writes for an FMU run (final and largest errors, events).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sins_core import errors, imu, ins, scenarios, simulate, trajectory

#: the errors of a run: sins_core.errors.ERROR_KEYS, in their order
ERROR_KEYS = errors.ERROR_KEYS


class DirectInputs(NamedTuple):
    trajectory: trajectory.TrajectoryParams
    ins: ins.InsParams
    imu_errors: imu.ImuErrors
    seed: int


class DirectRun(NamedTuple):
    summary: dict       # the run's summary (keys as the master's summary.json)
    history: dict       # "time" and "err_<key>" arrays at the recording interval


def direct_inputs(values: dict) -> DirectInputs:
    """The core's inputs from every parameter of the free system, ``{"<model>.<param>": value}``
    (:meth:`sins_fmu.runs.Run.direct_values` with any per-run overrides on top), through the same
    mappings the FMUs use; a missing parameter raises KeyError, a bad value ValueError."""
    def comp(c):
        prefix = c + "."
        vals = {k[len(prefix):]: v for k, v in values.items() if k.startswith(prefix)}
        return vals.__getitem__
    imu_value = comp("Imu")
    return DirectInputs(trajectory.params_from_values(comp("Trajectory")), ins.params_from_values(comp("Ins")),
                        imu.errors_from_parameters(imu_value), int(imu_value("seed")))


def scenario_values(scenario: str, overrides: dict | None = None) -> dict:
    """Every parameter of a scenario of ``sins_core.scenarios`` without its SSP, from the core's
    own defaults (``imu.DEFAULTS``, the parameter dataclasses), the scenario's values and
    ``overrides``: for the tests and benchmarks that run the core alone. Equal to
    :meth:`sins_fmu.runs.Run.direct_values` of the built ``ssp/<scenario>.ssp`` (tested)."""
    from dataclasses import fields  # noqa: PLC0415 - only here

    values = {f"Trajectory.{k}": getattr(trajectory.TrajectoryParams(), k)
              for k in trajectory.TrajectoryParams.__dataclass_fields__}
    values.update({f"Ins.{f.name}": getattr(ins.InsParams(), f.name) for f in fields(ins.InsParams)})
    values["Ins.algorithm_code"] = 0
    values.update({f"Imu.{k}": v for k, v in imu.DEFAULTS.items()})
    values["Imu.seed"] = imu.DEFAULT_SEED
    values.update(scenarios.SCENARIOS[scenario])
    values.update(overrides or {})
    return values


def run_direct(name: str, values: dict, stop_time_s: float, step_s: float,
               output_interval_s: float) -> DirectRun:
    """Run the free system of ``values`` (see :func:`direct_inputs`) to ``stop_time_s``; the errors
    are recorded every ``output_interval_s`` (rounded to whole steps) and at the stop time.
    ``name``: the scenario's name for the summary. Errors of the core propagate."""
    inputs = direct_inputs(values)
    rec, events = simulate.run_direct(trajectory.Track(inputs.trajectory), inputs.ins, stop_time_s, step_s=step_s,
                                      imu_errors=inputs.imu_errors, seed=inputs.seed,
                                      record_every=max(1, int(round(output_interval_s / step_s))))
    summary = {"scenario": name, "status": "ok", "runner": "direct", "stop_time_s": stop_time_s,
               "step_s": step_s, "steps": int(round(stop_time_s / step_s)),
               "final": {k: float(rec["err_" + k][-1]) for k in ERROR_KEYS},
               "max_abs": {k: float(np.max(np.abs(rec["err_" + k]))) for k in ERROR_KEYS},
               "events": [{"t_s": t, "what": w} for t, w in events], "parameters": dict(values)}
    return DirectRun(summary, {"time": rec["t"], **{"err_" + k: rec["err_" + k] for k in ERROR_KEYS}})
