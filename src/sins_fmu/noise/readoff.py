"""Datasheet read-offs of an Allan curve, the figures a datasheet quotes (no model fitted).

* ``N``: the white-noise coefficient read on the ``tau^-1/2`` line at tau = 1 s: the Allan
  deviation at 1 s (log-log interpolated), or, where the curve does not reach 1 s, the value at
  the tau nearest 1 s carried along the ``tau^-1/2`` line (``N = adev(tau) sqrt(tau)``);
* ``adev_min``, ``tau_min_s``: the minimum of the Allan deviation (the "bias instability" of
  many datasheets) and its tau;
* ``bias_instability``: the IEEE 952 coefficient ``B = adev_min / 0.664`` (the flicker floor of
  a bias-instability term is ``0.664 B``; ``sins_core.noise``), the convention stated because
  datasheets quote either.

The read-offs use the taus of the curve within ``tau_min`` .. ``tau_max`` when those are given
(``allan fit --tau-min/--tau-max``), the whole curve otherwise: a datasheet's minimum is read over
the taus it was measured at, and a record's curve past them (a Gauss-Markov bias falling again
as tau^-1/2) would otherwise set it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sins_core.units import si_factor

IEEE_FLOOR = 0.664   # ADEV floor of a bias-instability (flicker) term, in units of B


@dataclass(frozen=True)
class Readoff:
    N: float
    N_tau_s: float         # tau the N was read at (1 s where the curve reaches it)
    adev_min: float
    tau_min_s: float
    bias_instability: float

    def as_json(self) -> dict:
        return {"N": self.N, "N_tau_s": self.N_tau_s, "adev_min": self.adev_min,
                "tau_min_s": self.tau_min_s, "bias_instability": self.bias_instability,
                "bias_instability_convention": "IEEE 952: adev_min / 0.664"}


def readoff(taus, adev, tau_min: float | None = None, tau_max: float | None = None) -> Readoff:
    """The read-offs of one Allan curve (module docstring), over ``tau_min`` .. ``tau_max``."""
    taus, adev = np.asarray(taus, float), np.asarray(adev, float)
    keep = np.ones(len(taus), bool)
    if tau_min is not None:
        keep &= taus >= tau_min * (1.0 - 1e-9)
    if tau_max is not None:
        keep &= taus <= tau_max * (1.0 + 1e-9)
    if keep.any():
        taus, adev = taus[keep], adev[keep]
    if taus[0] <= 1.0 <= taus[-1]:
        N = float(math.exp(np.interp(0.0, np.log(taus), np.log(adev))))
        at = 1.0
    else:
        k = int(np.argmin(np.abs(np.log(taus))))
        N, at = float(adev[k] * math.sqrt(taus[k])), float(taus[k])
    k = int(np.argmin(adev))
    return Readoff(N, at, float(adev[k]), float(taus[k]), float(adev[k] / IEEE_FLOOR))


# --------------------------------------------------------------------------------------------
# allan.json and the datasheet units of the printed report

FIT_KEYS = ("N", "B", "K", "Q", "t_c")
UNITS = {"gyro": "rad/s", "accel": "m/s^2"}
#: the SI unit of each reported value, per sensor (N in unit sqrt(s), K in unit / sqrt(s), Q in unit s)
SI_UNITS = {
    "gyro": {"N": "rad/sqrt(s)", "B": "rad/s", "K": "rad/s/sqrt(s)", "Q": "rad", "adev_min": "rad/s"},
    "accel": {"N": "m/s/sqrt(s)", "B": "m/s^2", "K": "m/s^2/sqrt(s)", "Q": "m/s", "adev_min": "m/s^2"},
}
#: the datasheet unit of each reported value, per sensor
DATASHEET_UNITS = {
    "gyro": {"N": "deg/sqrt(h)", "B": "deg/h", "K": "deg/h/sqrt(h)", "Q": "arcsec", "adev_min": "deg/h"},
    "accel": {"N": "m/s/sqrt(h)", "B": "mg", "K": "m/s/h/sqrt(h)", "Q": "m/s", "adev_min": "mg"},
}
#: datasheet units per sensor: name -> (unit, factor from SI), by the one unit parser
DATASHEET = {sensor: {k: (unit, 1.0 / si_factor(unit, SI_UNITS[sensor][k])) for k, unit in units.items()}
             for sensor, units in DATASHEET_UNITS.items()}


def _num(x):
    return float(x) if x is not None and math.isfinite(x) else None


def allan_json(fits: dict, tau_min: float | None = None, tau_max: float | None = None) -> dict:
    """``{"channels": {ch: {"unit", "fit": {N, B, K, Q, t_c, *_sigma}, "readoff": {...}}}}``, SI
    (``unit``: of the rate; N in unit sqrt(s), K in unit / sqrt(s), Q in unit s); the read-offs
    over ``tau_min`` .. ``tau_max`` (module docstring)."""
    out = {}
    for ch, f in fits.items():
        c = f.coefs
        fit = {}
        for k in FIT_KEYS:
            fit[k] = float(getattr(c, k))
            fit[f"{k}_sigma"] = _num(f.err.get(k))
        fit["fixed"] = sorted(f.fixed)
        out[ch] = {"unit": UNITS[ch.split("_")[0]], "fit": fit,
                   "readoff": readoff(f.curve.taus, f.curve.adev, tau_min, tau_max).as_json()}
    return {"channels": out}


def datasheet_lines(ch: str, f, tau_min: float | None = None, tau_max: float | None = None) -> list:
    """The fit and the read-offs of one channel in datasheet units (the printed report)."""
    sensor = ch.split("_")[0]
    u = DATASHEET[sensor]
    ro = readoff(f.curve.taus, f.curve.adev, tau_min, tau_max)
    c = f.coefs
    at = "" if ro.N_tau_s == 1.0 else f" (read at tau = {ro.N_tau_s:.3g} s along tau^-1/2)"
    rows = [("N", c.N * u["N"][1], ro.N * u["N"][1], u["N"][0] + at),
            ("B", c.B * u["B"][1], ro.bias_instability * u["B"][1],
             u["B"][0] + " (IEEE 952 B; the read-off is the ADEV minimum / 0.664)"),
            ("ADEV min", IEEE_FLOOR * c.B * u["adev_min"][1], ro.adev_min * u["adev_min"][1],
             f"{u['adev_min'][0]} at tau = {ro.tau_min_s:.3g} s (a datasheet's 'bias instability'; fit: 0.664 B)"),
            ("K", c.K * u["K"][1], None, u["K"][0])]
    lines = [f"  {'datasheet units':<18}{'fit':<13}{'read-off':<13}unit"]
    for name, fit, read, unit in rows:
        lines.append(f"    {name:<16}{fit:<13.4g}{'-' if read is None else format(read, '.4g'):<13}{unit}")
    return lines
