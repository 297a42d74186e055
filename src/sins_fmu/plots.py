"""Figures of a run (matplotlib, Agg backend) from the structured result array.

``errors.png``      signed errors vs time in three columns: the output-angle errors (pitch, roll,
                    heading: the differences of the reported angles, the kind of the README's
                    results table; over the pole the grid heading), the attitude (psi-angle)
                    errors of ``C_b^e`` and the position errors (north, east, altitude)
``errors_log.png``  |error| of the same three groups on log scales, as in the paper's figures
                    1-2; values below the rounding floor (:data:`LOG_FLOOR`) are not drawn: a
                    shaded band at the bottom of each panel says so, and the legend how many
                    rows of each curve lie in it

Both titles name the scenario, the sensor set and the Earth model (:func:`describe_run`, from
the run's ``summary.json``). The events (algorithm switch, vertical-correction form, mode
change ...) are dashed lines through every panel and numbered markers in a strip above the
panels, staggered so that no two overlap; the legend under the panels lists number, time and
event. Time axes are in s for runs under an hour, else in h (:func:`time_axis`).
"""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .fileio import atomic_path

OUTPUT_ANGLES = (("err_pitch_output_deg", "pitch"), ("err_roll_output_deg", "roll"),
                 ("err_psi_output_deg", "heading"))
GRID_HEADING = ("err_grid_heading_output_deg", "grid heading")
ATTITUDE = (("err_pitch_deg", "pitch"), ("err_roll_deg", "roll"), ("err_heading_deg", "heading"))
POSITION = (("err_north_m", "north"), ("err_east_m", "east"), ("err_alt_m", "altitude"))
HORIZONTAL = ("err_horizontal_m", "horizontal")
#: the column titles of errors.png (and the panel titles of errors_log.png)
OUTPUT_TITLE = "output-angle errors (differences of the reported angles)"
ATTITUDE_TITLE = "attitude (psi-angle) errors of C_b^e"
POSITION_TITLE = "position errors (grid frame)"
#: from this latitude on the reported true heading measures the convergence of the meridians,
#: not the INS (sins_core.errors): the heading output error shown is the grid heading's
POLAR_LAT_DEG = 89.0
#: events numbered in the strip and listed in the legend; later ones are only dashed lines
MAX_EVENTS = 24
#: width of a numbered marker in points (two digits at font size 7 in a circle), and the gap
MARKER_PT = 13.0
DPI = 110
LOG_STYLES = (("tab:blue", "-", 1.0), ("tab:orange", "-", 1.0), ("tab:green", "-", 1.0),
              ("0.35", ":", 1.6))


def pyplot():
    import matplotlib  # noqa: PLC0415 - matplotlib only when drawing

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt  # noqa: PLC0415 - matplotlib only when drawing

    return plt


# --------------------------------------------------------------------------------------------
# what was run: scenario, sensor set, Earth model


def _close(a, b) -> bool:
    return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=0.0)


def _imu_values(parameters: Mapping) -> dict:
    """Every Imu parameter of the run: the effective value, else the Imu FMU's default."""
    from sins_core import imu  # noqa: PLC0415 - sins_core.imu (numba kernels) only when drawing

    out = {}
    for name, default in imu.DEFAULTS.items():
        v = parameters.get(f"Imu.{name}", default)
        out[name] = float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else default
    return out


def _ssv_sets(folders: Sequence[Path]) -> list:
    """``[(label, {Imu parameter: value})]`` of the parameter sets in ``folders`` that set Imu
    parameters: the presets of ``imu/`` first (label ``preset <name>``), then the others
    (label ``<file name>``)."""
    from .ssp import ssv_values  # noqa: PLC0415 - the SSV reader only when drawing

    out, seen = [], set()
    for folder in folders:
        for path, label in ([(p, f"preset {p.stem}") for p in sorted(Path(folder, "imu").glob("*.ssv"))]
                            + [(p, p.name) for p in sorted(Path(folder).glob("*.ssv"))]):
            key = path.resolve()
            if key in seen:
                continue
            seen.add(key)
            try:
                vals = ssv_values(path)
            except Exception:  # noqa: BLE001 - a file that does not read names nothing
                continue
            imu_vals = {k[4:]: v for k, v in vals.items() if k.startswith("Imu.")
                        and isinstance(v, (int, float)) and not isinstance(v, bool)}
            if imu_vals:
                out.append((label, imu_vals))
    return out


def _short(name: str, value: float) -> str:
    return f"{name} = {value:.3g}"


def sensor_set(parameters: Mapping, ssv_folders: Sequence[Path] = (), seed: bool = True) -> str:
    """The run's sensor set, from its effective Imu parameters (unset ones: the Imu's defaults):

    * ``ideal sensors``: every sensor-error parameter zero;
    * ``the paper's sensor errors``: every parameter the Imu's default (the paper's values);
    * ``preset <name>`` / ``<file>.ssv``: the values of a parameter set in ``ssv_folders`` (the
      presets of their ``imu/`` first), every parameter it does not set at its default;
    * else the few parameters that differ from ideal or from the paper's, or how many do.

    Where the sensors have noise the Imu's seed is added (unless ``seed`` is false)."""
    from sins_core import imu  # noqa: PLC0415 - sins_core.imu (numba kernels) only when drawing

    vals = _imu_values(parameters)
    errs = imu.ERROR_PARAMETERS
    if all(vals[k] == 0.0 for k in errs):
        return "ideal sensors"
    seed_value = parameters.get("Imu.seed", imu.DEFAULT_SEED)
    noisy = any(vals[k] != 0.0 for k in errs if any(s in k for s in ("_arw_", "_vrw_", "_bi_", "_rrw_", "_qn_")))
    tail = f", seed {seed_value}" if noisy and seed else ""
    if all(_close(vals[k], d) for k, d in imu.DEFAULTS.items()):
        return "the paper's sensor errors" + tail
    for label, imu_vals in _ssv_sets(ssv_folders):
        if all(_close(vals[k], imu_vals.get(k, d)) for k, d in imu.DEFAULTS.items()):
            return f"sensor errors of {label}" + tail
    off_ideal = [k for k in errs if vals[k] != 0.0]
    off_paper = [k for k, d in imu.DEFAULTS.items() if not _close(vals[k], d)]
    if len(off_ideal) <= 3:
        return "ideal sensors but " + ", ".join(_short(k, vals[k]) for k in off_ideal) + tail
    if len(off_paper) <= 3:
        return "the paper's sensor errors but " + ", ".join(_short(k, vals[k]) for k in off_paper) + tail
    return f"sensor errors: {len(off_paper)} Imu parameters differ from the paper's" + tail


def earth_model_name(parameters: Mapping, component: str) -> str:
    """``sphere`` or ``WGS84``: the ``earth_model`` String and ``earth_model_id`` Integer of
    ``component`` in the run's parameters (either selects WGS84; default the sphere)."""
    name = str(parameters.get(f"{component}.earth_model", "sphere")).strip().lower()
    model_id = parameters.get(f"{component}.earth_model_id", 0)
    return "WGS84" if name == "wgs84" or model_id == 1 else "sphere"


def earth_text(truth: str | None, ins: str) -> str:
    """``sphere`` / ``WGS84``, or ``truth WGS84, Ins sphere`` where the two differ (``truth``
    None: a run without a modelled truth, ``Ins WGS84``)."""
    if truth is None:
        return f"Ins on {ins}"
    return ins if truth == ins else f"truth {truth}, Ins {ins}"


def describe_run(summary: Mapping, seed: bool = True) -> str:
    """``<scenario>, <sensor set>, <Earth model>`` of a run's summary (``scenario``,
    ``parameters``, ``ssp``; the parameter sets beside the SSP and the shipped ones are the
    candidates of :func:`sensor_set`; ``seed``: name the Imu's seed of noisy sensors)."""
    from .locations import shipped_ssp_dir  # noqa: PLC0415 - only when drawing

    parameters = summary.get("parameters") or {}
    folders = []
    if summary.get("ssp"):
        folders.append(Path(str(summary["ssp"])).parent)
    folders.append(shipped_ssp_dir())
    earth = earth_text(earth_model_name(parameters, "Trajectory"), earth_model_name(parameters, "Ins"))
    return f"{summary.get('scenario', '?')}, {sensor_set(parameters, folders, seed)}, {earth}"


def _summary_description(out_dir: Path, title: str) -> str:
    """:func:`describe_run` of ``out_dir/summary.json`` (written before the plots) if it is
    this run's (same scenario as ``title``, or no title), else ``title``."""
    try:
        summary = json.loads((Path(out_dir) / "summary.json").read_text())
    except (OSError, ValueError):
        return title
    if not isinstance(summary, dict) or "parameters" not in summary or (
            title and summary.get("scenario") != title):
        return title
    return describe_run(summary)


# --------------------------------------------------------------------------------------------
# axes helpers


def time_axis(t) -> tuple:
    """``(t in the axis unit, seconds per unit, label)``: s for a span under an hour, else h."""
    t = np.asarray(t, dtype=float)
    span = float(t[-1] - t[0]) if len(t) else 0.0
    if span >= 3600.0:
        return t / 3600.0, 3600.0, "time (h)"
    return t, 1.0, "time (s)"


def _fields(result) -> set:
    return set(result.dtype.names or ())


def polar(result=None, events: Sequence[dict] = ()) -> bool:
    """Whether the run comes within 1 deg of a pole: its true (else computed) latitude, or an
    event of the Ins's polar vertical-correction form."""
    if result is not None:
        names = _fields(result)
        for col in ("Trajectory.lat_rad", "Ins.lat_rad"):
            if col in names and len(result):
                lat = np.abs(np.asarray(result[col], dtype=float))
                return bool(np.nanmax(lat) >= math.radians(POLAR_LAT_DEG))
    return any("polar" in str(e.get("what", "")) for e in events)


def output_angle_panels(names: set, is_polar: bool) -> tuple:
    """The output-angle panels: pitch, roll and the heading, over the pole the grid heading."""
    if is_polar and GRID_HEADING[0] in names:
        return OUTPUT_ANGLES[:2] + (GRID_HEADING,)
    return OUTPUT_ANGLES


def event_colors(events: Sequence[dict]) -> dict:
    kinds = []
    for e in events:
        if e["what"] not in kinds:
            kinds.append(e["what"])
    palette = ["tab:red", "tab:purple", "tab:green", "tab:orange", "tab:brown", "tab:pink",
               "tab:olive", "tab:cyan"]
    return {k: palette[i % len(palette)] for i, k in enumerate(kinds)}


def event_levels(times_s: Sequence[float], t0: float, t1: float, width_pt: float,
                 marker_pt: float = MARKER_PT) -> list:
    """Row of each numbered marker in the event strip: the lowest row whose previous marker is
    at least one marker width (plus a gap) to the left, so that no two markers overlap."""
    span = (t1 - t0) or 1.0
    sep = (marker_pt + 2.0) / max(width_pt, 1.0) * span
    last: list = []
    out = []
    for x in times_s:
        for level, x_last in enumerate(last):
            if x - x_last >= sep:
                last[level] = x
                out.append(level)
                break
        else:
            last.append(x)
            out.append(len(last) - 1)
    return out


def _time_text(t_s: float) -> str:
    """An event time to the step's 0.01 s: ``100 s``, ``11490.64 s``."""
    return f"{float(t_s):.2f}".rstrip("0").rstrip(".") + " s"


def _event_strip(ax, events: Sequence[dict], scale: float, levels: list, colors: dict) -> None:
    """Numbered markers at the events' times, one row per level; a stem from each down to the
    strip's bottom, where the event's dashed line starts in the panels below."""
    n_levels = max(levels) + 1 if levels else 1
    ax.set_ylim(0.0, n_levels)
    for n, (e, level) in enumerate(zip(events, levels), start=1):
        x = e["t_s"] / scale
        color = colors[e["what"]]
        ax.plot([x, x], [0.0, level + 0.5], color=color, lw=0.9, ls="--", alpha=0.8, zorder=1)
        ax.text(x, level + 0.5, str(n), ha="center", va="center", fontsize=7, color=color,
                gid=f"event {n}", zorder=3,
                bbox=dict(boxstyle="circle,pad=0.18", fc="white", ec=color, lw=0.8))
    ax.set_yticks([])
    ax.tick_params(axis="x", which="both", bottom=False, labelbottom=False)
    for side in ("left", "right", "top"):
        ax.spines[side].set_visible(False)
    ax.set_ylabel("events", rotation=0, ha="right", va="center", fontsize=8)


def _event_lines(axes, events: Sequence[dict], scale: float, colors: dict) -> None:
    for e in events:
        for ax in axes:
            ax.axvline(e["t_s"] / scale, color=colors[e["what"]], lw=0.9, ls="--", alpha=0.8, zorder=1)


def _event_legend(fig, events: Sequence[dict], colors: dict, ncol: int):
    """The event table under the panels: ``<n>  <t> s  <what>`` for each numbered event."""
    if not events:
        return None
    from matplotlib.lines import Line2D  # noqa: PLC0415 - matplotlib only when drawing

    shown = list(events[:MAX_EVENTS])
    handles = [Line2D([], [], color=colors[e["what"]], ls="--", lw=1.2) for e in shown]
    labels = [f"{n}  {_time_text(e['t_s'])}  {e['what']}" for n, e in enumerate(shown, start=1)]
    title = "events (number in the strip above the panels, time, event)"
    if len(events) > MAX_EVENTS:
        title += f"; {len(events) - MAX_EVENTS} later events drawn as lines only (summary.json)"
    return fig.legend(handles=handles, labels=labels, loc="lower center", ncol=ncol, fontsize=8,
                      frameon=False, title=title, title_fontsize=8, bbox_to_anchor=(0.5, 0.01),
                      borderaxespad=0.0, handlelength=2.5, columnspacing=2.0, labelspacing=0.3)


class _Layout:
    """A figure of ``rows`` x ``cols`` panels sharing the time axis, placed at fixed distances
    in inches (no automatic layout that could move one thing onto another): the title, the
    event strip (when there are events), the panels, their time labels and the event table.
    ``right_in``: the margin right of the panels (the log figure's legends)."""

    XLABEL_IN, LEFT_IN, COL_GAP_IN = 0.5, 0.95, 0.9
    TITLE_PT = 11.0

    def __init__(self, title: str, events, t, cols: int, rows: int, width_in: float, panel_in: float,
                 table_cols: int, right_in: float = 0.3, panel_gap_in: float = 0.28,
                 head_in: float = 0.3):
        plt = pyplot()
        # the title in lines that fit the figure's width (0.6 em a character on average)
        self.title = "\n".join(textwrap.wrap(title, width=int(width_in * 72.0 * 0.92 / (0.6 * self.TITLE_PT)))
                               or [""])
        title_in = 0.3 + 0.22 * (self.title.count("\n") + 1)
        self.events = list(events)
        self.numbered = self.events[:MAX_EVENTS]
        self.ts, self.scale, self.tlabel = time_axis(t)
        t0, t1 = (float(self.ts[0]), float(self.ts[-1])) if len(self.ts) else (0.0, 1.0)
        axes_w = (width_in - self.LEFT_IN - right_in - self.COL_GAP_IN * (cols - 1)) / cols
        # the panels' x range has matplotlib's 5 % margins on both sides
        self.levels = event_levels([e["t_s"] / self.scale for e in self.numbered], t0, t1,
                                   axes_w * 72.0 / 1.1)
        n_levels = (max(self.levels) + 1) if self.levels else 0
        strip_in = 0.2 * n_levels + 0.1 if self.events else 0.0
        table_rows = math.ceil(len(self.numbered) / table_cols) if self.events else 0
        table_in = (0.19 * table_rows + 0.4) if self.events else 0.0
        height = (title_in + head_in + strip_in + (panel_gap_in if self.events else 0.0)
                  + rows * panel_in + (rows - 1) * panel_gap_in + self.XLABEL_IN + table_in + 0.1)
        self.fig = fig = plt.figure(figsize=(width_in, height))
        self.table_cols, self.height, self.table_in = table_cols, height, table_in

        def rect(x_in, y_top_in, w_in, h_in):  # y from the top of the figure
            return (x_in / width_in, 1.0 - (y_top_in + h_in) / height, w_in / width_in, h_in / height)

        self.axes = np.empty((rows, cols), dtype=object)
        self.strips = []
        base = None
        for c in range(cols):
            x = self.LEFT_IN + c * (axes_w + self.COL_GAP_IN)
            y = title_in + head_in
            if self.events:
                self.strips.append((x, y, axes_w, strip_in))
                y += strip_in + panel_gap_in
            for r in range(rows):
                ax = fig.add_axes(rect(x, y + r * (panel_in + panel_gap_in), axes_w, panel_in), sharex=base,
                                  label=f"panel {r},{c}")
                base = base or ax
                self.axes[r, c] = ax
        self.strips = [fig.add_axes(rect(*s), sharex=base, label=f"events {c}") for c, s in enumerate(self.strips)]

    def finish(self, column_titles: Sequence[str] = ()):
        fig = self.fig
        colors = event_colors(self.events)
        _event_lines(self.axes.ravel(), self.events, self.scale, colors)
        for ax in self.strips:
            _event_strip(ax, self.numbered, self.scale, self.levels, colors)
        for c, text in enumerate(column_titles):
            top = self.strips[c] if self.strips else self.axes[0, c]
            top.set_title(text, fontsize=9)
        for ax in self.axes[-1]:
            ax.set_xlabel(self.tlabel)
        for ax in self.axes[:-1].ravel():
            ax.tick_params(labelbottom=False)
        fig.suptitle(self.title, fontsize=self.TITLE_PT, y=1.0 - 0.12 / self.height, va="top")
        _event_legend(fig, self.events, colors, self.table_cols)
        return fig


def _save(fig, path) -> Path:
    plt = pyplot()
    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:  # --out never holds a half-written figure
        fig.savefig(tmp, dpi=DPI, format="png")
    plt.close(fig)
    return path


# --------------------------------------------------------------------------------------------
# errors.png


def errors_figure(result: np.ndarray, events: Sequence[dict], description: str = "",
                  reference: str = "the truth"):
    """The figure of ``errors.png`` (None without error columns): a column per group that the
    result has, three rows."""
    names = _fields(result)
    groups = [(OUTPUT_TITLE, output_angle_panels(names, polar(result, events)), "deg"),
              (ATTITUDE_TITLE, ATTITUDE, "deg"), (POSITION_TITLE, POSITION, "m")]
    groups = [g for g in groups if any(f in names for f, _ in g[1])]
    if not groups or len(result) == 0:
        return None
    title = f"Navigation errors against {reference}" + (f": {description}" if description else "")
    lay = _Layout(title, events, result["time"], cols=len(groups), rows=3, width_in=5.0 * len(groups) + 0.5,
                  panel_in=2.3, table_cols=3 if len(groups) == 3 else 2)
    for c, (_, group, unit) in enumerate(groups):
        for r, (field, label) in enumerate(group):
            ax = lay.axes[r, c]
            if field in names:
                ax.plot(lay.ts, np.asarray(result[field], dtype=float), lw=1.0, color="tab:blue",
                        zorder=2, label=label)
            else:
                ax.text(0.5, 0.5, f"no {field} in the result", transform=ax.transAxes,
                        ha="center", va="center", color="0.4")
            ax.set_ylabel(f"{label} error ({unit})")
            ax.grid(True, alpha=0.3)
            ax.axhline(0.0, color="k", lw=0.5)
    return lay.finish([g[0] for g in groups])


def plot_errors(result: np.ndarray, events: Sequence[dict], path, title: str = "",
                reference: str = "the truth") -> Path | None:
    """Write :func:`errors_figure` to ``path``; returns the path (None without error columns).
    ``title``: the run's description (:func:`describe_run`)."""
    fig = errors_figure(result, events, title, reference)
    return None if fig is None else _save(fig, path)


# --------------------------------------------------------------------------------------------
# errors_log.png

# below these |errors| are rounding: attitude errors are resolved to ~1e-16 rad, positions
# are differences of ECEF vectors of 6.4e6 m (~1e-9 m)
LOG_FLOOR = {"deg": 1e-14, "m": 1e-10}
#: the shaded band under the floor spans this factor below it
BAND_DECADES = 0.7


def above_floor(x, floor: float) -> np.ndarray:
    """|x| where it is at or above the rounding floor, NaN elsewhere (not drawn): a value below
    the floor is never shown at the floor."""
    a = np.abs(np.asarray(x, dtype=float))
    a[~(a >= floor)] = np.nan
    return a


def _below_note(x, floor: float) -> str:
    a = np.abs(np.asarray(x, dtype=float))
    finite = np.isfinite(a)
    below = int(np.count_nonzero(finite & ~(a >= floor)))
    if below == 0:
        return ""  # the legend's label alone
    total = int(np.count_nonzero(finite))
    if below == total:
        return "\n  below floor throughout"
    return f"\n  {below} of {total} rows below floor"


def _isolated(y: np.ndarray) -> np.ndarray:
    """Finite samples whose neighbours are both NaN: a line does not show them, a dot does."""
    ok = np.isfinite(y)
    prev = np.concatenate(([False], ok[:-1]))
    nxt = np.concatenate((ok[1:], [False]))
    return ok & ~prev & ~nxt


def _log_panel(ax, t, result, group, unit: str, ylabel: str) -> None:
    names = _fields(result)
    floor = LOG_FLOOR[unit]
    top = floor
    for i, (field, label, style) in enumerate(group):
        if field not in names:
            continue
        color, ls, lw = style or LOG_STYLES[i % len(LOG_STYLES)]
        raw = np.asarray(result[field], dtype=float)
        y = above_floor(raw, floor)
        full = label + _below_note(raw, floor)
        if np.any(np.isfinite(y)):
            ax.plot(t, y, lw=lw, ls=ls, color=color, label=full, zorder=2)
            iso = _isolated(y)
            if np.any(iso):
                ax.plot(t[iso], y[iso], ls="none", marker=".", ms=2.5, color=color, zorder=2)
            top = max(top, float(np.nanmax(y)))
        else:  # nothing above the floor: a legend entry that says so, no line
            ax.plot([], [], lw=lw, ls=ls, color=color, label=full)
    ax.set_yscale("log")
    lower = floor / 10.0 ** BAND_DECADES
    ax.set_ylim(lower, max(top * 3.0, floor * 100.0))
    ax.axhspan(lower, floor, color="0.85", zorder=0, lw=0, gid="below floor")
    unit_text = "deg" if unit == "deg" else "m"
    ax.text(0.005, math.sqrt(lower * floor), f"below floor (< {floor:g} {unit_text}, rounding): not drawn",
            transform=ax.get_yaxis_transform(), ha="left", va="center", fontsize=7, color="0.3",
            zorder=1, gid="below floor note")
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False,
              borderaxespad=0.0)


def errors_log_figure(result: np.ndarray, events: Sequence[dict], description: str = "",
                      reference: str = "the truth"):
    """The figure of ``errors_log.png`` (None without error columns): output-angle errors,
    attitude errors, position errors, one panel each."""
    names = _fields(result)
    is_polar = polar(result, events)
    out = list(output_angle_panels(names, is_polar))
    out_group = [(f, lab, None) for f, lab in out]
    if is_polar and out[-1] == GRID_HEADING and OUTPUT_ANGLES[2][0] in names:
        out_group.append((OUTPUT_ANGLES[2][0], "heading (reported; undefined at the pole)", ("0.45", ":", 1.2)))
    panels = [(out_group, "deg", "|output-angle error| (deg)", OUTPUT_TITLE),
              ([(f, lab, None) for f, lab in ATTITUDE], "deg", "|attitude error| (deg)", ATTITUDE_TITLE),
              ([(f, lab, None) for f, lab in POSITION + (HORIZONTAL,)], "m", "|position error| (m)",
               POSITION_TITLE)]
    panels = [p for p in panels if any(f in names for f, _, _ in p[0])]
    if not panels or len(result) == 0:
        return None
    title = f"|Navigation errors| against {reference} (log scale)" + (f": {description}" if description else "")
    # every panel has a title above it: the first one's room is the strip's gap, else the head
    lay = _Layout(title, events, result["time"], cols=1, rows=len(panels), width_in=12.5, panel_in=2.5,
                  table_cols=2, right_in=2.9, panel_gap_in=0.35, head_in=0.0 if events else 0.3)
    for ax, (group, unit, ylabel, title) in zip(lay.axes[:, 0], panels):
        _log_panel(ax, lay.ts, result, group, unit, ylabel)
        ax.set_title(title, fontsize=9, loc="left")
    return lay.finish()


def plot_errors_log(result: np.ndarray, events: Sequence[dict], path, title: str = "",
                    reference: str = "the truth") -> Path | None:
    """Write :func:`errors_log_figure` to ``path``; returns the path (None without error
    columns). ``title``: the run's description (:func:`describe_run`)."""
    fig = errors_log_figure(result, events, title, reference)
    return None if fig is None else _save(fig, path)


def plot_all(result: np.ndarray, events: Sequence[dict], out_dir, title: str = "",
             description: str | None = None, reference: str = "the truth") -> list:
    """Write ``errors.png`` and ``errors_log.png`` into ``out_dir``; return the paths written.

    ``description`` names the run in the titles; by default :func:`describe_run` of
    ``out_dir/summary.json`` when that is this run's (scenario ``title``), else ``title``.
    ``reference``: what the errors are taken against. Each figure is saved to a temporary name
    and renamed, so no half-written PNG is left.
    """
    out_dir = Path(out_dir)
    if description is None:
        description = _summary_description(out_dir, title)
    out = []
    for fn, name in ((plot_errors, "errors.png"), (plot_errors_log, "errors_log.png")):
        if fn(result, events, out_dir / name, title=description, reference=reference) is not None:
            out.append(out_dir / name)
    return out
