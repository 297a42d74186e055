"""Monte Carlo over IMU seeds and initial alignment errors: one run per seed.

Each run ``k`` sets ``Imu.seed = k`` and draws the INS's initial attitude errors from a generator
seeded with ``k`` too (heading ``N(0, psi_std)``, pitch and roll ``N(0, tilt_std)``, added to the
scenario's initial attitude; :func:`sins_fmu.studies.mcstats.initial_errors`), so every run is
reproducible on its own. This is a batch without sweep (:mod:`sins_fmu.studies.batch`): runs are
written to ``<out>/runs/seed_<k>/`` as they finish (an FMU run keeps the master's ``result.csv``);
a run whose ``summary.json`` says ``ok`` is not run again (an interrupted Monte Carlo resumes).
The aggregate -- median and the 5-95 % band of every final error -- goes to
``<out>/mc_summary.json`` and ``<out>/mc_table.md``, the error envelopes to
``<out>/mc_envelopes.png`` (and the batch's ``batch_summary.json`` / ``batch_table.md``).

``jobs`` is the number of local worker processes (a Dask LocalCluster); 1 runs in this process.
"""
from __future__ import annotations

from . import batch
from .direct import ERROR_KEYS
from .mcstats import DEFAULT_PSI_STD_RAD, DEFAULT_TILT_STD_RAD, aggregate, initial_errors

__all__ = ["ERROR_KEYS", "DEFAULT_PSI_STD_RAD", "DEFAULT_TILT_STD_RAD", "aggregate", "initial_errors",
           "monte_carlo"]


def monte_carlo(ssp_path, seeds, out_dir, stop_time=None, ssv=(), sets=(), jobs: int = 1,
                psi_std: float = DEFAULT_PSI_STD_RAD, tilt_std: float = DEFAULT_TILT_STD_RAD,
                output_interval_s: float = 10.0, progress: bool = True, runner: str = "fmu",
                force: bool = False) -> dict:
    """Run every seed; return (and write) the aggregate statistics (``mc_summary.json``).

    ``runner="fmu"`` co-simulates the SSP; ``"direct"`` runs the same computation without FMI
    (sins_fmu.studies.direct, equal to the co-simulation to rounding, tested) about twice as fast,
    on the parameters the SSP, ``ssv`` and ``sets`` give (:mod:`sins_fmu.runs`).
    """
    jobs = int(jobs)
    s = batch.batch(ssp_path, seeds, out_dir, runner=runner, ssv=ssv, sets=sets, stop_time=stop_time,
                    output_interval_s=output_interval_s, workers=None if jobs <= 1 else jobs,
                    in_process=jobs <= 1, progress=progress, psi_std=psi_std, tilt_std=tilt_std,
                    keep_files=("result.csv",), desc="monte carlo", force=force)
    return s["points"][0]["summary"]

