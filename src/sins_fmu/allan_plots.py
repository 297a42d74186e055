"""Figures of the Allan analysis (matplotlib Figure + Agg canvas, no pyplot state).

``plot_allan(fits, synth, path)``   recorded vs synthesized Allan deviation per channel with the
                                    fitted model, its term asymptotes and the motion-dominated
                                    taus shaded (the paper's figure 3)
``plot_signals(t, signals, path)``  synthesized rate / specific-force signals (figure 4)

Display units: gyros deg/h (Allan) and deg/s (signals), accelerometers m/s^2.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sins_core.noise import allan_variance_terms

from .fileio import atomic_path

DEG_H = 180.0 / math.pi * 3600.0   # rad/s -> deg/h
DEG_S = 180.0 / math.pi            # rad/s -> deg/s
_TERM_STYLE = {"N": ("white (N)", "tab:blue"), "B": ("bias instab. (B, t_c)", "tab:green"),
               "K": ("rate random walk (K)", "tab:red"), "q": ("quantization (q)",
                                                           "tab:purple")}


def _figure(nrows: int, ncols: int, size):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    return path


def _scale(channel: str):
    return (DEG_H, "deg/h") if channel.startswith("gyro") else (1.0, "m/s^2")


def plot_allan(fits: dict, synth: dict | None, path, title: str = "") -> Path:
    """``fits``: ``{channel: FitResult}``; ``synth``: ``{channel: AllanCurve}`` of signals
    synthesized from the fit (or None)."""
    chans = list(fits)
    ncols = min(3, len(chans))
    nrows = int(math.ceil(len(chans) / ncols))
    fig, axes = _figure(nrows, ncols, (5.0 * ncols, 3.9 * nrows))
    for ax in axes.flat[len(chans):]:
        ax.set_visible(False)
    for ax, ch in zip(axes.flat, chans):
        f = fits[ch]
        k, unit = _scale(ch)
        t = f.curve.taus
        for lo, hi in f.motion_ranges():
            ax.axvspan(lo / 1.12, hi * 1.12, color="0.88", lw=0)
        ax.errorbar(t, f.curve.adev * k, yerr=f.curve.err * k, fmt="o", ms=3, color="k",
                    ecolor="0.5", label="recorded")
        if synth and ch in synth:
            s = synth[ch]
            ax.plot(s.taus, s.adev * k, "-", color="tab:orange", lw=2, label="synthesized")
        tt = np.geomspace(t[0], t[-1], 200)
        terms = allan_variance_terms(f.coefs, tt)
        for name, (label, color) in _TERM_STYLE.items():
            if np.any(terms[name] > 0):
                ax.plot(tt, np.sqrt(terms[name]) * k, "--", color=color, lw=1, label=label)
        ax.plot(tt, np.sqrt(sum(terms.values())) * k, "-", color="tab:cyan", lw=1,
                label="fitted model")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ymin = np.min(f.curve.adev * k) / 5.0
        ax.set_ylim(bottom=ymin)
        ax.set_title(ch)
        ax.set_xlabel("tau (s)")
        ax.set_ylabel(f"Allan deviation ({unit})")
        ax.grid(True, which="both", alpha=0.3)
    axes.flat[0].legend(fontsize=7, loc="lower left")
    fig.suptitle((title + "  " if title else "") + "(grey: motion-dominated taus)")
    return _save(fig, path)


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
