"""The Allan fit of a recorded file, as ``sins-fmu allan fit`` and ``sins_fmu.allan_fit`` run it.

``fit_record(path, out_dir, ...)`` reads the record (``records.read_record``: every format
playback reads), takes its window, analyses every channel (``analysis.analyse_record``) and
writes into ``out_dir``:

* ``allan.json``: the fit and the datasheet read-offs of every channel, SI
  (``readoff.allan_json``; docs/imu_spec.md);
* ``allan_<stem>.csv``: the curves and the per-tau classification, one row per channel and tau;
* with ``plots``: ``allan_<stem>.png`` (recorded vs synthesized Allan deviation per channel,
  titled by the record's file name) and ``synth_<stem>.png`` (signals synthesized from the fit);
* with ``ssv``: the Imu parameter set of the fitted coefficients.

It returns an :class:`AllanFit`: the contents of ``allan.json`` (``.json``) and what the
command's report prints (the record, the fits, the synthesized curves, the files written).

A record that moves defeats the fit (too few taus pass the shape test,
``fit.MotionDominated``): the error then says where the record is static
(``static.static_stretch``, from its truth or its signals) and, when that window fits, which
``--t-start`` / ``--t-end`` give it, in one line.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..exceptions import InputError
from ..fileio import RESULTS_DIR, atomic_write_text, default_output_dir
from .analysis import analyse_record
from .fit import MotionDominated
from .imu_ssv import write_imu_ssv
from .plots import plot_allan, plot_signals
from .readoff import allan_json
from .records import ImuRecord, read_record
from .static import static_stretch
from .synthesis import MAX_SYNTH_SAMPLES, SYNTH_REPS, synthesize_channels, synthesized_curves

#: synthesized realizations averaged for the comparison: default, and with a stated fit range
#: (whose minimax fits sit near the tolerance at 90 s)
REPS, RANGE_REPS = SYNTH_REPS, 64
SIGNALS_S = 60.0   # length of the synthesized signals of synth_<stem>.png [s]


@dataclass
class AllanFit:
    """The outcome of :func:`fit_record`: ``json`` is the contents of ``allan.json``; ``files``
    the paths written (``json``, ``table``, and ``ssv``, ``allan_figure``, ``synth_figure``
    when written); ``notes`` the reader's remarks for the user; ``fixed_q``: q fixed to the
    record's LSB."""

    record: ImuRecord
    fits: dict
    json: dict
    files: dict
    synth: dict = field(default_factory=dict)
    reps: int = REPS
    notes: list = field(default_factory=list)
    fixed_q: bool = False


def default_out_dir(record_path) -> Path:
    """``results/allan/<record stem>``, or the next free ``results/allan/<stem>-<k>`` if that holds
    anything (the kit's output-folder policy, fileio.default_output_dir): where the fit writes
    without an ``out_dir``."""
    return default_output_dir(Path(record_path).stem, root=RESULTS_DIR / "allan")


def fit_record(record_path, out_dir=None, *, fmt: str | None = None, topic: str = "auto",
               stamp: str = "header", t_start: float | None = None, t_end: float | None = None,
               tau_min: float | None = None, tau_max: float | None = None, fit_range=None,
               fit_q: bool = False, empirical: bool = False, reps: int | None = None, seed: int = 0,
               plots: bool = True, ssv=None) -> AllanFit:
    """Read, window, analyse and write (module docstring); bad input raises ``InputError``.

    ``fmt``/``topic``/``stamp``: the record's format (default by its suffix) and a bag's topic
    and stamps; ``t_start``/``t_end``: the window [s of record time]; ``tau_min``/``tau_max``:
    the taus of the fit and of the read-offs [s]; ``fit_range = (lo, hi)`` [s]: the stated-range
    mode (not with ``tau_min``, ``tau_max``, ``empirical``); ``fit_q``: fit the count q instead
    of fixing it to the record's LSB; ``empirical``: no noise ceiling; ``reps``, ``seed``: the
    synthesized comparison (default ``REPS``, ``RANGE_REPS`` with a fit range)."""
    path = Path(record_path)
    out = Path(out_dir) if out_dir is not None else default_out_dir(path)
    if fit_range is not None and (tau_min is not None or tau_max is not None or empirical):
        raise InputError("--fit-range LO:HI states the fitted taus and fits without the noise "
                         "ceiling: do not combine it with --tau-min, --tau-max or --empirical")
    notes = []
    rec = read_record(path, fmt, topic, stamp, notes)
    if t_start is not None or t_end is not None:
        rec = rec.window(t_start, t_end)
    options = dict(tau_min=tau_min, tau_max=tau_max, fix_known_quantization=not fit_q,
                   noise_ceiling=not empirical, fit_range=fit_range)
    fits = _analyse(rec, path, options, (t_start, t_end))
    doc = {"source": str(path), "rate_hz": rec.rate_hz, "samples": len(rec.t_s),
           **allan_json(fits, tau_min, tau_max)}
    files = {"json": atomic_write_text(out / "allan.json", json.dumps(doc, indent=1) + "\n")}
    if ssv is not None:
        files["ssv"] = write_imu_ssv(ssv, {ch: f.coefs for ch, f in fits.items()})
    reps = int(reps) if reps is not None else (REPS if fit_range is None else RANGE_REPS)
    synth = {}
    if plots:
        synth = synthesized_curves(fits, rec.rate_hz, len(rec.t_s), reps=reps, seed=seed)
        files.update(_figures(path, rec, fits, synth, reps, seed, out, (t_start, t_end)))
    files["table"] = write_table(out / f"allan_{path.stem}.csv", fits, synth)
    return AllanFit(rec, fits, doc, files, synth, reps, notes, bool(rec.quantization) and not fit_q)


def _analyse(rec: ImuRecord, path: Path, options: dict, window) -> dict:
    """``analyse_record`` of ``rec``; the failures of absurd values as bad input naming the file,
    a motion-dominated record with the static window to fit instead (``_motion_advice``)."""
    try:
        return analyse_record(rec, **options)
    except MotionDominated as e:
        raise InputError(f"{path}: {e}; {_motion_advice(rec, options, window)}") from None
    except InputError:
        raise
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as e:  # e.g. scipy's nnls on absurd values
        raise InputError(f"{path}: the record cannot be analysed ({type(e).__name__}: {e})") from None


def _seconds_text(x: float) -> str:
    """A time for a command line: a whole number without a fraction, else the shortest repr."""
    return str(int(x)) if float(x).is_integer() else repr(float(x))


def _motion_advice(rec: ImuRecord, options: dict, window) -> str:
    """Where ``rec`` is static and which window options fit it there (the end of the error line);
    ``window``: the ``(t_start, t_end)`` given (None: not given)."""
    found = static_stretch(rec)
    at_rest = "give the window where the IMU was at rest with --t-start and --t-end"
    if found is None:
        return f"no static stretch of it was found: {at_rest}"
    if found.at_start and found.at_end:
        return (f"it shows no motion (by its {found.how}) that a window could leave out: bound the fitted "
                f"taus with --tau-min and --tau-max")
    span = (f"{'its start' if found.at_start else f't = {found.t_start_s:g} s'} to "
            f"{'its end' if found.at_end else f't = {found.t_end_s:g} s'}")
    try:
        analyse_record(rec.window(found.t_start_s, found.t_end_s), **options)
    except InputError:
        return f"it is static (by its {found.how}) from {span}, but that window cannot be fitted either: {at_rest}"
    keep = []
    for option, given, at_edge, value in (("--t-start", window[0], found.at_start, found.t_start_s),
                                          ("--t-end", window[1], found.at_end, found.t_end_s)):
        if not at_edge:
            keep.append(f"{option} {_seconds_text(value)}")
        elif given is not None:
            keep.append(f"{option} {_seconds_text(given)}")
    return f"it is static (by its {found.how}) from {span} and fits there: give {' '.join(keep)}"


def _title_window(rec: ImuRecord, window) -> str:
    t_start, t_end = window
    if t_start is None and t_end is None:
        return ""
    return f", {rec.span_text()}"


def _figures(path: Path, rec: ImuRecord, fits: dict, synth: dict, reps: int, seed: int, out: Path,
             window) -> dict:
    """``allan_<stem>.png`` and ``synth_<stem>.png``, titled by the record's file name."""
    name, span = path.name, _title_window(rec, window)
    files = {"allan_figure": plot_allan(
        fits, synth, out / f"allan_{path.stem}.png", reps=reps,
        title=f"{name}{span}: Allan deviation per channel, recorded and synthesized from the fit")}
    seconds = min(rec.duration_s, SIGNALS_S, MAX_SYNTH_SAMPLES / rec.rate_hz)
    t, inc = synthesize_channels({ch: f.coefs for ch, f in fits.items()}, rec.rate_hz, seconds, seed,
                                 record_range=False)
    files["synth_figure"] = plot_signals(
        t, {c: v * rec.rate_hz for c, v in inc.items()}, out / f"synth_{path.stem}.png",
        title=f"noise synthesized from the fit of {name}{span} (first {seconds:g} s)")
    return files


def _num(x) -> str:
    return repr(float(x)) if math.isfinite(x) else ""


def write_table(path, fits: dict, synth: dict | None) -> Path:
    """The curves and the per-tau classification of every channel as CSV (one row per channel
    and tau: Allan deviation and its 1-sigma, clusters, model, synthesized, tolerance, agreement,
    tilt share, noise- or motion-dominated and why)."""
    lines = ["channel,tau_s,adev,adev_err,n_clusters,model_adev,synth_adev,tolerance,agree,"
             "tilt_share,tilt_share_sigma,dominated,reason"]
    for ch, f in fits.items():
        s = synth.get(ch) if synth else None
        for i, tau in enumerate(f.curve.taus):
            sv = repr(float(s.adev[i])) if s is not None and i < len(s.adev) else ""
            lines.append(",".join([ch, repr(float(tau)), repr(float(f.curve.adev[i])),
                                   repr(float(f.curve.err[i])), str(int(f.curve.n_clusters[i])),
                                   repr(float(f.model_adev[i])), sv, repr(float(f.tol[i])),
                                   str(bool(f.agree[i])), _num(f.tilt_share[i]),
                                   _num(f.tilt_sigma[i]),
                                   "motion" if f.motion[i] else "noise", str(f.reason[i])]))
    return atomic_write_text(path, "\n".join(lines) + "\n")
