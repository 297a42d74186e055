"""The Imu FMU's noise parameters from ``{channel: AllanCoefficients}`` and back (SSV files).

Names ``{kind}_{term}_{axis}{unit suffix}`` for kind gyro / accel and axis x, y, z (body axes):

=========================  ==========================  =================================
gyro                       accel                       coefficient (``sins_core.noise``)
=========================  ==========================  =================================
``gyro_arw_x_radpsqrts``   ``accel_vrw_x_mpspsqrts``   N  white rate noise
``gyro_bi_x_radps``        ``accel_bi_x_mps2``         B  bias instability (IEEE 952)
``gyro_bi_tc_x_s``         ``accel_bi_tc_x_s``         t_c  Gauss-Markov correlation time
``gyro_rrw_x_radpspsqrts`` ``accel_rrw_x_mps2psqrts``  K  rate random walk
``gyro_qn_x_rad``          ``accel_qn_x_mps``          Q  white angle / velocity noise
``gyro_quant_x_rad``       ``accel_quant_x_mps``       q  quantization count (LSB)
=========================  ==========================  =================================

Units: N rad/sqrt(s), m/s/sqrt(s); B rad/s, m/s^2; t_c s; K rad/s/sqrt(s), m/s^2/sqrt(s);
Q and q rad, m/s (names as in docs/architecture.md, Imu FMU).
``psqrts`` reads "per square root of a second".  The ``unit`` attributes are the Imu FMU's unit
names: ``rad/sqrt(s)``, ``m/s/sqrt(s)``, ``rad/s/sqrt(s)``, ``m/s2/sqrt(s)`` (declared there
without base units: FMI base-unit exponents are integers), ``rad/s``, ``m/s2``, ``s``, ``rad``,
``m/s``.
B is the flicker-floor coefficient, not the Gauss-Markov std (``sins_core.noise.sigma_b_from_B``).
"""

from __future__ import annotations

import math
import warnings

from sins_core.noise import AllanCoefficients

from ..exceptions import InputError
from ..ssp import ssv_values, write_ssv
from .records import CHANNELS

PARAMS = ("N", "B", "t_c", "K", "Q", "q")

#: The stated range of every noise coefficient (SI, per kind): ``(smallest nonzero, largest)``;
#: 0 is allowed (no such term) except for ``t_c`` (the Imu's minimum 1e-6 s up to 1e9 s, 32
#: years).  The largest values lie far beyond any sensor (a gyro ARW of 1 rad/sqrt(s) is 3438
#: deg/sqrt(h), a consumer MEMS's is 0.3) and contain the stated ranges of ``imu_spec``'s
#: datasheet figures; the smallest keep subnormal numbers (1e-320) out of the closed-form Allan
#: variance and the synthesis.
COEF_RANGES = {
    "gyro": {"N": (1e-15, 1.0), "B": (1e-15, 10.0), "t_c": (1e-6, 1e9), "K": (1e-15, 1.0),
             "Q": (1e-15, 1.0), "q": (1e-15, 1.0)},
    "accel": {"N": (1e-15, 100.0), "B": (1e-15, 1e3), "t_c": (1e-6, 1e9), "K": (1e-15, 100.0),
              "Q": (1e-15, 100.0), "q": (1e-15, 100.0)},
}


def coefficient_range_text(kind: str, coefficient: str) -> str:
    lo, hi = COEF_RANGES[kind][coefficient]
    zero = "" if coefficient == "t_c" else "0 or "
    return f"{zero}from {lo:g} to {hi:g} {dict((c, u) for _, c, _, u in _PARAM_SPEC[kind])[coefficient]}"


def check_coefficient(kind: str, coefficient: str, value, label: str) -> float:
    """``value`` of ``coefficient`` (N, B, t_c, K, Q, q) of a ``kind`` (gyro, accel) channel as a
    float within ``COEF_RANGES``, else an ``InputError`` naming ``label`` and the value."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{label} = {value!r} is not a number")
    x = float(value)
    lo, hi = COEF_RANGES[kind][coefficient]
    if not math.isfinite(x) or not ((x == 0.0 and coefficient != "t_c") or lo <= x <= hi):
        raise InputError(f"{label} = {x!r} is out of range: {coefficient_range_text(kind, coefficient)}")
    return x


def check_coefficients(channel: str, coef: AllanCoefficients, label: str) -> AllanCoefficients:
    """``coef`` of ``channel`` (e.g. gyro_x) with every coefficient in ``COEF_RANGES``."""
    kind = channel.split("_")[0]
    for k in PARAMS:
        check_coefficient(kind, k, getattr(coef, k), f"{label}: {channel} {k}")
    return coef

#: (prefix, coefficient, suffix, SSV unit) -> parameter ``{kind}_{prefix}_{axis}{suffix}``.
_PARAM_SPEC = {
    "gyro": (("arw", "N", "_radpsqrts", "rad/sqrt(s)"), ("bi", "B", "_radps", "rad/s"),
             ("bi_tc", "t_c", "_s", "s"), ("rrw", "K", "_radpspsqrts", "rad/s/sqrt(s)"),
             ("qn", "Q", "_rad", "rad"), ("quant", "q", "_rad", "rad")),
    "accel": (("vrw", "N", "_mpspsqrts", "m/s/sqrt(s)"), ("bi", "B", "_mps2", "m/s2"),
              ("bi_tc", "t_c", "_s", "s"), ("rrw", "K", "_mps2psqrts", "m/s2/sqrt(s)"),
              ("qn", "Q", "_mps", "m/s"), ("quant", "q", "_mps", "m/s")),
}


def parameter_name(channel: str, coefficient: str) -> tuple[str, str]:
    """Imu parameter name and unit of ``coefficient`` of ``channel`` (e.g. 'gyro_x', 'N' ->
    ('gyro_arw_x_radpsqrts', 'rad/sqrt(s)'))."""
    kind, axis = channel.split("_")
    for prefix, coef, suffix, unit in _PARAM_SPEC[kind]:
        if coef == coefficient:
            return f"{kind}_{prefix}_{axis}{suffix}", unit
    raise KeyError(coefficient)


def imu_parameters(coefs: dict, component: str = "Imu") -> dict[str, tuple[float, str]]:
    """``{channel: AllanCoefficients}`` -> ``{"Imu.<name>": (value, unit)}`` for all 36."""
    out = {}
    for ch in CHANNELS:
        c = coefs.get(ch, AllanCoefficients())
        for k in PARAMS:
            name, unit = parameter_name(ch, k)
            out[f"{component}.{name}"] = (float(getattr(c, k)), unit)
    return out


class _Var:
    """Minimal stand-in for an fmpy ModelVariable (type and unit) for ``ssv.write_ssv``."""

    def __init__(self, unit):
        self.type, self.unit = "Real", unit


def write_imu_ssv(path, coefs: dict, component: str = "Imu", name: str | None = None):
    """Write the noise parameters of ``{channel: AllanCoefficients}`` as an SSV (all six
    channels; missing ones as zero noise) with hierarchical names ``Imu.<param>``."""
    params = imu_parameters(coefs, component)
    with warnings.catch_warnings():  # the sqrt(s) units have no base-unit form (docstring)
        warnings.filterwarnings("ignore", message=r"unit '.*sqrt\(s\)' left out of the Units")
        return write_ssv(path, {k: v for k, (v, _) in params.items()}, name=name,
                         variables={k: _Var(u) for k, (_, u) in params.items()})


def read_imu_ssv(path) -> dict[str, AllanCoefficients]:
    """Read the noise parameters back (names bare or ``Imu.``-prefixed); a channel none of whose
    parameters appear is left out; a partly given channel takes defaults for the rest."""
    raw = ssv_values(path)
    values = {k.split(".", 1)[1] if "." in k else k: v for k, v in raw.items()}
    known = {parameter_name(ch, k)[0] for ch in CHANNELS for k in PARAMS}
    out = {}
    for ch in CHANNELS:
        kw = {}
        for k in PARAMS:
            pname = parameter_name(ch, k)[0]
            if pname in values:
                if isinstance(values[pname], bool) or not isinstance(values[pname], (int, float)):
                    raise InputError(f"{path}: {pname} = {values[pname]!r} is not a number")
                kw[k] = values[pname]
        if kw:
            try:
                out[ch] = AllanCoefficients(**kw)
            except ValueError as e:
                raise InputError(f"{path}: {ch}: {e}") from None
    if not out:
        raise InputError(f"{path}: no Imu noise parameters (e.g. {sorted(known)[0]!r})")
    return out
