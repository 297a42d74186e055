"""Monte Carlo statistics: the initial attitude errors of run ``k`` and the aggregate of a set of runs.

Run ``k`` draws the INS's initial attitude errors from a generator seeded with ``k`` (heading
``N(0, psi_std)``, pitch and roll ``N(0, tilt_std)``), so every run is reproducible on its own.
:func:`aggregate` writes the median and the 5-95 % band of every final error of the runs that
are ``ok`` to ``mc_summary.json`` and ``mc_table.md``, their error envelopes to
``mc_envelopes.png`` (output-angle, attitude and position errors; the title names the scenario,
the sensor set, the Earth model, the seeds and the sweep point).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..cosim.results import load_result, write_json
from .direct import ERROR_KEYS

DEFAULT_PSI_STD_RAD = math.radians(1.0)
DEFAULT_TILT_STD_RAD = math.radians(0.1)


def initial_errors(seed: int, psi_std: float, tilt_std: float) -> tuple[float, float, float]:
    """Initial (heading, pitch, roll) errors [rad] of run ``seed`` (its own generator)."""
    rng = np.random.default_rng([20261214, int(seed)])
    return (float(rng.normal(0.0, psi_std)), float(rng.normal(0.0, tilt_std)), float(rng.normal(0.0, tilt_std)))


def aggregate(results: dict, out_dir: Path, scenario: str, psi_std: float, tilt_std: float) -> dict:
    ok = {k: s for k, s in sorted(results.items()) if s.get("status") == "ok"}
    finals = {key: np.array([s["final"][key] for s in ok.values() if key in s["final"]]) for key in ERROR_KEYS}
    stats = {}
    for key, v in finals.items():
        if len(v) == 0:
            continue
        stats[key] = {"median": float(np.median(v)), "p5": float(np.percentile(v, 5)),
                      "p95": float(np.percentile(v, 95)), "median_abs": float(np.median(np.abs(v)))}
    summary = {"scenario": scenario, "runs": len(results), "ok": len(ok),
               "failed": {str(k): s.get("message", "") for k, s in results.items() if s.get("status") != "ok"},
               "seeds": sorted(int(k) for k in results), "initial_error_std_deg":
                   {"heading": math.degrees(psi_std), "tilt": math.degrees(tilt_std)},
               "stop_time_s": next((s["stop_time_s"] for s in ok.values()), None), "final": stats}
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "mc_summary.json", summary)
    rows = ["| error | median | 5 % | 95 % | median abs |", "|---|---|---|---|---|"]
    rows += [f"| {k} | {v['median']:.3g} | {v['p5']:.3g} | {v['p95']:.3g} | {v['median_abs']:.3g} |"
             for k, v in stats.items()]
    (out_dir / "mc_table.md").write_text("\n".join(rows) + "\n")
    _plot_envelopes(out_dir, ok, scenario, psi_std, tilt_std)
    return summary


#: the panels of mc_envelopes.png by column: output angles (over the pole the grid heading),
#: attitude (psi-angle) errors, position
ENVELOPE_COLUMNS = (
    ("output-angle errors", (("err_pitch_output_deg", "pitch (deg)"), ("err_roll_output_deg", "roll (deg)"),
                             ("err_psi_output_deg", "heading (deg)"))),
    ("attitude (psi-angle) errors", (("err_pitch_deg", "pitch (deg)"), ("err_roll_deg", "roll (deg)"),
                                     ("err_heading_deg", "heading (deg)"))),
    ("position errors", (("err_north_m", "north (m)"), ("err_east_m", "east (m)"),
                         ("err_horizontal_m", "horizontal (m)"))))
GRID_HEADING_PANEL = ("err_grid_heading_output_deg", "grid heading (deg)")


def envelope_title(ok: dict, scenario: str, psi_std: float, tilt_std: float, runs: int) -> str:
    """Two lines: the scenario, sensor set and Earth model of the runs (``plots.describe_run``
    of the first, without its seed), then the runs, seeds, initial errors and sweep point."""
    from .. import plots  # noqa: PLC0415 - matplotlib's helpers only when drawing

    first = next(iter(ok.values()), {})
    seeds = sorted(int(k) for k in ok)
    seed_text = (f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}-{seeds[-1]}") if seeds else "no seeds"
    point = (first.get("batch") or {}).get("point") or ""
    line2 = (f"{runs} runs ({seed_text}), initial errors heading N(0, {math.degrees(psi_std):g} deg), "
             f"tilt N(0, {math.degrees(tilt_std):g} deg)" + (f"; sweep point {point}" if point else ""))
    return f"Monte Carlo error envelopes: {plots.describe_run(dict(first, scenario=scenario), seed=False)}\n{line2}"


def envelopes_figure(curves: list, title: str, events=()):
    """The figure of ``mc_envelopes.png``: the median and 5-95 % band of every run's error
    history, a column per group of :data:`ENVELOPE_COLUMNS` the curves have."""
    from .. import plots  # noqa: PLC0415 - matplotlib only when drawing

    plt = plots.pyplot()
    n = min(len(c["time"]) for c in curves)
    t, _, tlabel = plots.time_axis(np.asarray(curves[0]["time"][:n], float))
    have = set.intersection(*(set(c) for c in curves))
    columns = []
    for head, panels in ENVELOPE_COLUMNS:
        if plots.polar(None, events) and panels[2][0] == "err_psi_output_deg" and GRID_HEADING_PANEL[0] in have:
            panels = panels[:2] + (GRID_HEADING_PANEL,)
        if all(key in have for key, _ in panels):
            columns.append((head, panels))
    fig, axes = plt.subplots(3, len(columns), figsize=(4.8 * len(columns) + 0.8, 9.5), sharex=True, squeeze=False)
    for c, (head, panels) in enumerate(columns):
        axes[0, c].set_title(head, fontsize=9)
        for r, (key, label) in enumerate(panels):
            ax = axes[r, c]
            y = np.stack([np.asarray(cv[key][:n], float) for cv in curves])
            ax.fill_between(t, np.percentile(y, 5, axis=0), np.percentile(y, 95, axis=0), alpha=0.3, label="5-95 %")
            ax.plot(t, np.median(y, axis=0), lw=1.2, label="median")
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel(tlabel)
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return fig


def _plot_envelopes(out_dir: Path, ok: dict, scenario: str, psi_std: float, tilt_std: float) -> None:
    curves = []
    for k in ok:
        run = out_dir / "runs" / f"seed_{k}"
        if (run / "result.csv").is_file():
            r = load_result(run / "result.csv")
            curves.append({"time": r["time"], **{n: r[n] for n in r.dtype.names if n.startswith("err_")}})
        elif (run / "errors.npz").is_file():
            curves.append(dict(np.load(run / "errors.npz")))
    if not curves:
        return
    from ..plots import pyplot  # noqa: PLC0415 - matplotlib only when drawing

    events = next(iter(ok.values()), {}).get("events") or ()
    fig = envelopes_figure(curves, envelope_title(ok, scenario, psi_std, tilt_std, len(curves)), events)
    tmp = out_dir / ".mc_envelopes.png.part"
    fig.savefig(tmp, dpi=110, format="png")
    pyplot().close(fig)
    tmp.replace(out_dir / "mc_envelopes.png")
