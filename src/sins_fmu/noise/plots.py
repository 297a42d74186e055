"""Figures of the Allan analysis (matplotlib Figure + Agg canvas, no pyplot state).

``plot_allan(fits, synth, path)``   recorded vs synthesized Allan deviation per channel with the
                                    fitted model and its term asymptotes, the motion-dominated
                                    taus shaded, and below each the ratio synthesized / recorded
                                    against the agreement tolerance (the paper's figure 3)
``plot_signals(t, signals, path)``  synthesized rate / specific-force signals
``plot_synth_vs_record(...)``       synthesized gyro signals beside the recorded ones: 100 Hz
                                    samples over a minute and 1-s means over the whole stretch
                                    (the paper's figure 4)
``allan_figure(fits, synth, ...)``  the figure of ``plot_allan``, not saved (its texts and
                                    labels are tested)
``make_lasergyro_figures(record, out_dir)``  both Allan figures of docs/results.md from the quiet
                                    stretch of the PSINS ``lasergyro.imu`` record:
                                    ``out_dir/fig3_allan_lasergyro.png`` and
                                    ``out_dir/fig4_synth_lasergyro.png``; by default the
                                    stated-range fit over ``FIGURE_FIT_RANGE`` (1-90 s) with
                                    ``FIGURE_REPS`` realizations (``fit_range=None``: the
                                    default noise-ceiling fit)

``python tools/allan_figures.py`` redraws the figures of docs/results.md into docs/img (nothing in
this module writes into the repository by itself).

Display units: gyros deg/h, accelerometers micro-g (1e-6 standard gravity), converted by the one
unit parser (``sins_core.units``).  matplotlib is imported only when a figure is drawn: ``sins-fmu``
imports this module at start-up.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sins_core.noise import allan_variance_terms, synthesize
from sins_core.units import si_factor

from ..exceptions import InputError
from ..fileio import atomic_path
from .analysis import analyse_record
from .records import read_record
from .result import agreement_tolerance
from .synthesis import SYNTH_REPS, synthesized_curves

DEG_H = 1.0 / si_factor("deg/h", "rad/s")     # rad/s -> deg/h
DEG_S = 1.0 / si_factor("deg/s", "rad/s")     # rad/s -> deg/s
MICRO_G = 1.0 / si_factor("ug", "m/s2")       # m/s^2 -> micro-g (1e-6 standard gravity)
LASERGYRO_QUIET = (600.0, 1500.0)  # s: the quiet stretch of lasergyro.imu
FIGURE_FIT_RANGE = (1.0, 90.0)     # s: the stated range of the figures of docs/results.md
FIGURE_REPS = 64                   # synthesized realizations averaged in its figure 3
_TERM_STYLE = {"N": ("white rate (N)", "tab:blue"), "B": ("bias instab. (B, t_c)", "tab:green"),
               "K": ("rate random walk (K)", "tab:red"), "Q": ("white angle (Q)", "tab:brown"),
               "q": ("LSB quantization (q)", "tab:purple")}
_SHADE_EMPIRICAL, _SHADE_UNREPRODUCED, _SHADE_BELOW = "#dde8f4", "#c8c8c8", "#f6d5d5"


def _figure(nrows: int, ncols: int, size, height_ratios=None):
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415 - matplotlib (slow) only when drawing
    from matplotlib.figure import Figure  # noqa: PLC0415 - matplotlib (slow) only when drawing

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    kw = {"height_ratios": height_ratios} if height_ratios else {}
    return fig, fig.subplots(nrows, ncols, squeeze=False, gridspec_kw=kw)


def _save(fig, path, dpi: int = 110) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return path


def _scale(channel: str):
    return (DEG_H, "deg/h") if channel.startswith("gyro") else (MICRO_G, "µg")


def _shade(ax, f, taus):
    """Shade motion-dominated taus: light where the model reproduces them (fitted empirically),
    grey where it does not (each tau spans half a grid step either side)."""
    lt = np.log(taus)
    edges = np.exp(np.concatenate([[lt[0] - (lt[1] - lt[0]) / 2], (lt[1:] + lt[:-1]) / 2,
                                   [lt[-1] + (lt[-1] - lt[-2]) / 2]]))
    for mask, color in ((f.empirical, _SHADE_EMPIRICAL), (f.unreproduced, _SHADE_UNREPRODUCED),
                        (f.reason == "below", _SHADE_BELOW)):
        for i in np.flatnonzero(mask):
            ax.axvspan(edges[i], edges[i + 1], color=color, lw=0, zorder=0)


def _ranges_text(ranges) -> str:
    """Tau ranges for a figure's text, with their unit; ``none`` (no unit) when there are none."""
    text = ", ".join(f"{lo:.2g}–{hi:.3g}" if hi > lo else f"{lo:.2g}" for lo, hi in ranges)
    return f"{text} s" if text else "none"


def _range_box(ax, rx, f) -> None:
    """The box of a channel's noise- and motion-dominated taus (and its stated fit range)."""
    box = (f"noise-dominated: {_ranges_text(f.noise_ranges())}\n"
           f"motion-dominated: {_ranges_text(f.motion_ranges())}")
    if getattr(f, "fit_range", None) is not None:
        lo, hi = f.fitted_range()
        box += f"\nfitted (empirical): {lo:.3g}–{hi:.3g} s"
        if f.reached is not None and f.reached[0] > f.fit_range[0] * 1.3:
            box += f" only (of {f.fit_range[0]:g}–{f.fit_range[1]:g} s)"
        for a in (ax, rx):
            for x in (lo, hi):
                a.axvline(x, color="0.3", lw=0.8, ls=":", zorder=1)
    ax.text(0.99, 0.98, box, transform=ax.transAxes, ha="right", va="top", fontsize=7.2,
            bbox=dict(boxstyle="round,pad=0.25", fc="white", ec="0.7", alpha=0.85))


def _draw_channel(ax, rx, ch: str, f, s, reps) -> None:
    """One channel: its Allan deviation (``ax``: recorded, model and terms, synthesized ``s``)
    and the ratios to the record (``rx``)."""
    k, unit = _scale(ch)
    t = f.curve.taus
    _shade(ax, f, t)
    _shade(rx, f, t)
    tt = np.geomspace(t[0], t[-1], 200)
    terms = allan_variance_terms(f.coefs, tt)
    ymin = np.min(f.curve.adev * k) / 6.0
    for name, (label, color) in _TERM_STYLE.items():
        if np.any(terms[name] > 0):
            y = np.sqrt(terms[name]) * k
            ax.plot(tt[y > ymin], y[y > ymin], "--", color=color, lw=1.1, label=label)
    ax.plot(tt, np.sqrt(sum(terms.values())) * k, "-", color="tab:cyan", lw=1.3, label="fitted model")
    ax.errorbar(t, f.curve.adev * k, yerr=f.curve.err * k, fmt="o", ms=3.2, color="k",
                ecolor="0.45", elinewidth=0.8, label="recorded", zorder=3)
    if s is not None:
        label = "synthesized" + (f" (mean of {reps})" if reps and reps > 1 else "")
        ax.plot(s.taus, s.adev * k, "-", color="tab:orange", lw=2.0, label=label, zorder=4)
        tol = agreement_tolerance(f.curve.adev, f.curve.err, reps)
        rx.fill_between(t, 1 - tol, 1 + tol, color="tab:orange", alpha=0.18, lw=0, label="tolerance")
        rx.plot(t, s.adev / f.curve.adev, "-o", ms=2.5, color="tab:orange", lw=1.2, label="synth. / rec.")
    rx.plot(t, f.model_adev / f.curve.adev, "-", color="tab:cyan", lw=1.0, label="model / rec.")
    rx.axhline(1.0, color="k", lw=0.6)
    for a in (ax, rx):
        a.set_xscale("log")
        a.grid(True, which="both", alpha=0.3)
        a.set_xlim(t[0] / 1.3, t[-1] * 1.3)
    ax.set_yscale("log")
    ax.set_ylim(bottom=ymin)
    ax.tick_params(labelbottom=False)
    ax.set_title(ch, fontsize=11, fontweight="bold")
    ax.set_ylabel(f"Allan deviation ({unit})")
    rx.set_ylim(0.3, 1.9)
    rx.set_ylabel("ratio")
    rx.set_xlabel("tau (s)")
    _range_box(ax, rx, f)


def _legend(fig, axes, fits) -> None:
    from matplotlib.patches import Patch  # noqa: PLC0415 - matplotlib (slow) only when drawing

    handles = {}
    for a in list(axes[0::2].flat) + list(axes[1::2].flat):
        for h, lab in zip(*a.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    shades = [("motion-dominated, fitted empirically (reproduced)", _SHADE_EMPIRICAL),
              ("motion-dominated, not reproduced", _SHADE_UNREPRODUCED)]
    if any(np.any(f.reason == "below") for f in fits.values()):
        shades.append(("model above the record", _SHADE_BELOW))
    first = ["recorded", "fitted model"] + [k for k in handles if k.startswith("synthesized")]
    order = first + [k for k in handles if k not in first]
    items = [(k, handles[k]) for k in order] + [(lab, Patch(color=c)) for lab, c in shades]
    ncol = int(math.ceil(len(items) / 3))
    fig.legend([h for _, h in items], [lab for lab, _ in items], loc="outside lower center",
               ncol=ncol, fontsize=8.5, frameon=False)


def allan_figure(fits: dict, synth: dict | None, title: str = "", reps: int | None = None):
    """The figure of :func:`plot_allan` (a matplotlib Figure, not saved): one column per channel,
    titled by the channel, under the figure's ``title``."""
    chans = list(fits)
    ncols = min(3, len(chans))
    nrows = int(math.ceil(len(chans) / ncols))
    fig, axes = _figure(2 * nrows, ncols, (5.6 * ncols, 5.4 * nrows), height_ratios=[3.2, 1.25] * nrows)
    for k in range(len(chans), nrows * ncols):
        axes[2 * (k // ncols), k % ncols].set_visible(False)
        axes[2 * (k // ncols) + 1, k % ncols].set_visible(False)
    for n, ch in enumerate(chans):
        ax, rx = axes[2 * (n // ncols), n % ncols], axes[2 * (n // ncols) + 1, n % ncols]
        _draw_channel(ax, rx, ch, fits[ch], (synth or {}).get(ch), reps)
    _legend(fig, axes, fits)
    fig.suptitle(title, fontsize=11)
    return fig


def plot_allan(fits: dict, synth: dict | None, path, title: str = "", reps: int | None = None
               ) -> Path:
    """``fits``: ``{channel: FitResult}``; ``synth``: ``{channel: AllanCurve}`` of signals
    synthesized from the fit (or None; ``reps`` realizations averaged, for the tolerance);
    ``title``: the figure's (name the record there).  Saved as PNG at ``path``."""
    return _save(allan_figure(fits, synth, title, reps), path)


def plot_signals(t, signals: dict, path, title: str = "") -> Path:
    """``signals``: ``{channel: rate samples (rad/s or m/s^2)}`` over times ``t`` (s)."""
    chans = list(signals)
    fig, axes = _figure(len(chans), 1, (10.0, 1.8 * len(chans) + 0.6))
    for ax, ch in zip(axes[:, 0], chans):
        k, unit = (DEG_S, "deg/s") if ch.startswith("gyro") else (1.0, "m/s^2")
        x = np.asarray(signals[ch]) * k
        ax.plot(t, x, lw=0.4, color="tab:blue")
        ax.set_ylabel(f"{ch}\n({unit})", fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.text(0.01, 0.9, f"std {np.std(x):.3g} {unit}", transform=ax.transAxes, fontsize=8,
                va="top")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(title or "synthesized noise signals")
    return _save(fig, path)


def _block_means(x, m: int):
    n = len(x) // m
    return np.asarray(x[: n * m]).reshape(n, m).mean(axis=1)


def plot_synth_vs_record(t, synth: dict, recorded: dict, path, title: str = "",
                         window_s: float = 60.0, mean_s: float = 1.0) -> Path:
    """Synthesized rate signals (``{channel: rad/s}``, zero mean) beside the recorded ones minus
    their mean, over the record's times ``t`` (s): samples over the first ``window_s`` s (left)
    and ``mean_s``-s means over the whole stretch (right), in deg/h.  The right panels are
    scaled to the bulk of the signals; excursions beyond are clipped and their peak noted."""
    chans = list(synth)
    t = np.asarray(t, dtype=float)
    dt = float(t[1] - t[0])
    fig, axes = _figure(len(chans), 2, (13.0, 2.3 * len(chans) + 0.8))
    m = max(1, int(round(mean_s / dt)))
    first = t - t[0] <= window_s
    t0 = t[0] - dt
    tm = t0 + (np.arange(len(t) // m) + 0.5) * m * dt
    for row, ch in enumerate(chans):
        k, unit = DEG_H, "deg/h"
        s = np.asarray(synth[ch]) * k
        r = (np.asarray(recorded[ch]) - np.mean(recorded[ch])) * k if ch in recorded else None
        a, b = axes[row, 0], axes[row, 1]
        if r is not None:
            a.plot(t[first], r[first], lw=0.5, color="0.55", label="recorded − mean")
        a.plot(t[first], s[first], lw=0.5, color="tab:blue", alpha=0.85, label="synthesized")
        sm = _block_means(s, m)
        lim = np.max(np.abs(sm))
        if r is not None:
            rm = _block_means(r, m)
            b.plot(tm, rm, lw=0.8, color="0.45", label="recorded − mean")
            lim = max(lim, float(np.percentile(np.abs(rm), 99.0)))
        b.plot(tm, sm, lw=0.8, color="tab:blue", label="synthesized")
        lim *= 1.6
        b.set_ylim(-lim, lim)
        if r is not None and np.max(np.abs(rm)) > lim:
            i = int(np.argmax(np.abs(rm)))
            b.text(0.99, 0.04, f"clipped: peak {rm[i]:+.0f} {unit} at t = {tm[i]:.0f} s",
                   transform=b.transAxes, ha="right", fontsize=8,
                   bbox=dict(fc="white", ec="none", alpha=0.8, pad=1))
        a.set_ylabel(f"{ch} ({unit})", fontsize=9)
        for ax in (a, b):
            ax.grid(True, alpha=0.3)
        std_s = f"synth. std {np.std(s):.3g}"
        std_r = f", rec. {np.std(r):.3g}" if r is not None else ""
        a.text(0.01, 0.96, std_s + std_r + f" {unit}", transform=a.transAxes, fontsize=8,
               va="top", bbox=dict(fc="white", ec="none", alpha=0.8, pad=1))
    axes[0, 0].set_title(f"{1 / dt:g} Hz samples, first {window_s:g} s", fontsize=10)
    axes[0, 1].set_title(f"{mean_s:g}-s means, whole stretch", fontsize=10)
    axes[0, 1].legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("record time (s)")
    axes[-1, 1].set_xlabel("record time (s)")
    fig.suptitle(title or "synthesized gyro signals", fontsize=11)
    return _save(fig, path)


_DEFAULT = object()


def make_lasergyro_figures(record, out_dir, reps: int | None = None, seed: int = 0,
                           fit_range=_DEFAULT) -> dict:
    """The Allan figures 3 and 4 of docs/results.md from the quiet stretch (``LASERGYRO_QUIET``)
    of ``record`` (the PSINS ``lasergyro.imu``), written into ``out_dir`` as
    ``fig3_allan_lasergyro.png`` and ``fig4_synth_lasergyro.png`` ->
    ``{"fig3": path, "fig4": path, "fits": {channel: FitResult}, "synth": {...}}``.
    ``fit_range``: the stated-range fit (``sins_fmu.noise.stated_range``; default
    ``FIGURE_FIT_RANGE``, ``reps`` default ``FIGURE_REPS``); None: the default fit under the
    noise ceiling (``reps`` default ``SYNTH_REPS``)."""
    record, out_dir = Path(record), Path(out_dir)
    if not record.is_file():
        raise InputError(f"{record}: the PSINS record lasergyro.imu is not there")
    if fit_range is _DEFAULT:
        fit_range = FIGURE_FIT_RANGE
    if reps is None:
        reps = SYNTH_REPS if fit_range is None else FIGURE_REPS
    reps = int(reps)
    rec = read_record(record).window(*LASERGYRO_QUIET)
    fits = analyse_record(rec, fit_range=fit_range)
    synth = synthesized_curves(fits, rec.rate_hz, len(rec.t_s), reps=reps, seed=seed)
    lo, hi = LASERGYRO_QUIET
    if fit_range is None:
        how = "N, B, t_c, K, Q fitted, the model kept below the record at every tau"
    else:
        how = (f"N, B, t_c, K, Q fitted over {fit_range[0]:g}–{fit_range[1]:g} s without the "
               f"noise ceiling: an empirical description of the record there")
    title = (f"{record.name}, quiet stretch {lo:g}–{hi:g} s: recorded vs synthesized from the "
             f"fit (q fixed to the LSB; {how})")
    fig3 = plot_allan(fits, synth, out_dir / "fig3_allan_lasergyro.png",
                      title=title, reps=reps)
    gyros = [c for c in fits if c.startswith("gyro")]
    x = synthesize([fits[c].coefs for c in gyros], np.random.default_rng(seed), rec.dt_s,
                   len(rec.t_s)) / rec.dt_s
    fig4 = plot_synth_vs_record(
        rec.t_s, {c: x[:, i] for i, c in enumerate(gyros)}, {c: rec.channels[c] for c in gyros},
        out_dir / "fig4_synth_lasergyro.png",
        title=f"gyro signals synthesized from the fit of {record.name} {lo:g}–{hi:g} s "
              f"(blue) and the recorded ones minus their mean (grey)")
    return {"fig3": fig3, "fig4": fig4, "fits": fits, "synth": synth}
