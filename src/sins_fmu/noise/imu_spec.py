"""Datasheet figures <-> the Imu FMU's parameters (SSV), and Kalibr ``imu.yaml`` (``sins-fmu imu-spec``).

A :class:`Datasheet` holds the figures in the units datasheets use, the same for the three axes
of a triad:

==========================  ==================  ===========================================
field                       unit                Imu parameter (SI), per axis
==========================  ==================  ===========================================
``arw``                     deg/sqrt(h)         ``gyro_arw_*_radpsqrts``   N = arw / 60 deg/sqrt(s)
``vrw``                     m/s/sqrt(h)         ``accel_vrw_*_mpspsqrts``  N = vrw / 60
``gyro_bi``                 deg/h               ``gyro_bi_*_radps``        B (see below)
``accel_bi``                mg                  ``accel_bi_*_mps2``        B
``gyro_rrw``                deg/h/sqrt(h)       ``gyro_rrw_*_radpspsqrts`` K = rrw / (3600 * 60) deg/s/sqrt(s)
``accel_rrw``               m/s/h/sqrt(h)       ``accel_rrw_*_mps2psqrts`` K = rrw / (3600 * 60)
``t_c``, ``accel_t_c``      s                   ``gyro_bi_tc_*_s``, ``accel_bi_tc_*_s`` (see below)
``gyro_bias``, ``accel_bias``  deg/h, mg        ``gyro_bias_*_radps``, ``accel_bias_*_mps2``
``gyro_sf``, ``accel_sf``   ppm                 ``*_sf_*`` (1e-6 ppm)
``gyro_mis``, ``accel_mis`` mrad                ``*_mis_<ij>_rad`` of the six pairs
==========================  ==================  ===========================================

``bi_convention``: ``adev-min`` (the datasheet quotes the minimum of the Allan deviation, most
MEMS datasheets) or ``ieee`` (the IEEE 952 coefficient B, the minimum / 0.664).

**Bias instability.** The Imu's bias instability is one Gauss-Markov term (B, t_c), which has
no flat floor: with the white noise added, its Allan deviation's minimum is not 0.664 B.  Both
directions therefore go through the model's closed-form Allan variance (``floor``): the Imu's B
is the one whose model floor (white + Gauss-Markov + rate random walk, ``floor.model_floor``)
equals the datasheet's ADEV minimum (``floor.bias_for_floor``), and ``from_parameters`` reports
that floor.  ``t_c`` 0 (the default) chooses the correlation time of the flattest floor
(``floor.choose_t_c``: the model rises at most 5 % past its minimum); ``accel_t_c`` 0 takes
``t_c`` when that is given, else chooses the accelerometers' own.

Kalibr's ``imu.yaml`` (``gyroscope_noise_density`` [rad/s/sqrt(Hz)] = N, ``gyroscope_random_walk``
[rad/s^2/sqrt(Hz)] = K, ``accelerometer_noise_density`` [m/s^2/sqrt(Hz)] = N,
``accelerometer_random_walk`` [m/s^3/sqrt(Hz)] = K, ``update_rate`` [Hz], ``rostopic``): the
continuous-time densities, which are our SI N and K.
"""
from __future__ import annotations

import dataclasses
import math
import re
import unicodedata
from dataclasses import dataclass
from pathlib import Path

import yaml

from sins_core.imu import AXES, MIS_PAIRS
from sins_core.imu import DEFAULTS as IMU_PARAMETERS
from sins_core.noise import FLICKER_FLOOR, AllanCoefficients
from sins_core.units import G0_MPS2, RAD_PER_DEG

from ..exceptions import InputError
from ..fileio import atomic_path, atomic_write_text
from ..ssp import ssv_values, write_ssv
from . import yaml_guard
from .floor import DEFAULT_TC, bias_for_floor, choose_t_c, model_floor
from .imu_ssv import PARAMS, check_coefficient, parameter_name
from .records import CHANNELS

IEEE_FLOOR = FLICKER_FLOOR  # sqrt(2 ln 2 / pi) = 0.6643, the IEEE 952 flicker floor per unit B
# the conventions and stated ranges, in a module of their own that imports nothing (the
# ``sins-fmu imu-spec`` parser names them without loading the machinery)
from .spec_ranges import CONVENTIONS, FIGURE_RANGES, TC_RANGE, range_text  # noqa: E402, F401


def check_figure(name: str, value, label: str | None = None) -> float:
    """``value`` of figure ``name`` as a float within its stated range (``FIGURE_RANGES``), else
    an ``InputError`` naming ``label`` (e.g. ``--arw``; default: the figure) and the value."""
    label = label or f"datasheet figure {name} ="
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{label} {value!r} is not a number")
    try:
        x = float(value)
    except OverflowError:
        raise InputError(f"{label}: an integer of {len(str(abs(value)))} digits is out of range "
                         f"({range_text(name)})") from None
    if not math.isfinite(x):
        raise InputError(f"{label} {x!r} is not a finite number ({range_text(name)})")
    lo, hi, unit, signed = FIGURE_RANGES[name]
    if signed:
        ok = abs(x) <= hi
    else:
        ok = (x == 0.0 and name != "rate_hz") or lo <= x <= hi
    if not ok:
        raise InputError(f"{label} {x!r} {unit} is out of range: {range_text(name)}")
    return x


@dataclass(frozen=True)
class Datasheet:
    """Datasheet figures (module docstring); 0: the term is absent."""

    arw: float = 0.0
    vrw: float = 0.0
    gyro_bi: float = 0.0
    accel_bi: float = 0.0
    bi_convention: str = "adev-min"
    gyro_rrw: float = 0.0
    accel_rrw: float = 0.0
    t_c: float = 0.0
    accel_t_c: float = 0.0
    gyro_bias: float = 0.0
    accel_bias: float = 0.0
    gyro_sf: float = 0.0
    accel_sf: float = 0.0
    gyro_mis: float = 0.0
    accel_mis: float = 0.0
    rate_hz: float = 100.0

    def __post_init__(self):
        if self.bi_convention not in CONVENTIONS:
            raise InputError(f"bias-instability convention {self.bi_convention!r} must be one of "
                             f"{', '.join(CONVENTIONS)}")
        for f in dataclasses.fields(self):  # the stated ranges are the inputs' (check_figure)
            v = getattr(self, f.name)
            if f.name != "bi_convention" and (isinstance(v, bool) or not isinstance(v, (int, float))
                                              or not math.isfinite(v)):
                shown = repr(float(v)) if isinstance(v, float) else repr(v)   # a numpy float prints plain
                raise InputError(f"datasheet figure {f.name} = {shown} is not a finite number")
        for name in ("arw", "vrw", "gyro_bi", "accel_bi", "gyro_rrw", "accel_rrw"):
            if getattr(self, name) < 0:
                raise InputError(f"datasheet figure {name} = {float(getattr(self, name))!r} must be >= 0")
        if self.t_c < 0 or self.accel_t_c < 0:
            raise InputError(f"correlation times t_c = {float(self.t_c)!r} s, accel_t_c = "
                             f"{float(self.accel_t_c)!r} s must be >= 0 (0: chosen)")
        if not self.rate_hz > 0:
            raise InputError(f"rate = {float(self.rate_hz)!r} Hz must be > 0")


def _adev_min(value: float, convention: str) -> float:
    """The ADEV minimum of a datasheet bias instability quoted in ``convention``."""
    return value if convention == "adev-min" else value * IEEE_FLOOR


def _bias(adev_min: float, N: float, K: float, t_c: float, what: str, given: str = "") -> tuple[float, float]:
    """(B, t_c) of one channel whose model floor is ``adev_min`` (SI); t_c 0: chosen, within
    ``TC_RANGE`` (``given``: the figures in words, for the message)."""
    if adev_min == 0.0:
        return 0.0, t_c or DEFAULT_TC
    if not t_c:
        t_c = choose_t_c(adev_min, N, K, what=what)
        if not TC_RANGE[0] <= t_c <= TC_RANGE[1]:
            raise InputError(f"{what} ({given}): the correlation time chosen for it would be {t_c:.4g} s, "
                             f"outside {TC_RANGE[0]:g} to {TC_RANGE[1]:g} s: the bias instability is too "
                             f"{'small' if t_c > TC_RANGE[1] else 'large'} against the white noise "
                             "(or give the correlation time)")
    return bias_for_floor(adev_min, N, t_c, K, what=what), t_c


def to_parameters(ds: Datasheet, component: str = "Imu") -> dict:
    """``{"Imu.<parameter>": SI value}`` of every axis."""
    p = {}
    n_g, n_a = ds.arw * RAD_PER_DEG / 60.0, ds.vrw / 60.0
    k_g, k_a = ds.gyro_rrw * RAD_PER_DEG / 3600.0 / 60.0, ds.accel_rrw / 3600.0 / 60.0
    gb, tcg = _bias(_adev_min(ds.gyro_bi, ds.bi_convention) * RAD_PER_DEG / 3600.0, n_g, k_g, ds.t_c,
                    "gyro bias instability", f"--gyro-bi {ds.gyro_bi:g} deg/h against --arw {ds.arw:g} "
                    f"deg/sqrt(h) and --gyro-rrw {ds.gyro_rrw:g} deg/h/sqrt(h)")
    ab, tca = _bias(_adev_min(ds.accel_bi, ds.bi_convention) * 1e-3 * G0_MPS2, n_a, k_a, ds.accel_t_c or ds.t_c,
                    "accelerometer bias instability", f"--accel-bi {ds.accel_bi:g} mg against --vrw "
                    f"{ds.vrw:g} m/s/sqrt(h) and --accel-rrw {ds.accel_rrw:g} m/s/h/sqrt(h)")
    for a in AXES:
        p.update({f"gyro_arw_{a}_radpsqrts": n_g, f"accel_vrw_{a}_mpspsqrts": n_a,
                  f"gyro_bi_{a}_radps": gb, f"accel_bi_{a}_mps2": ab,
                  f"gyro_bi_tc_{a}_s": float(tcg), f"accel_bi_tc_{a}_s": float(tca),
                  f"gyro_rrw_{a}_radpspsqrts": k_g, f"accel_rrw_{a}_mps2psqrts": k_a,
                  f"gyro_bias_{a}_radps": ds.gyro_bias * RAD_PER_DEG / 3600.0,
                  f"accel_bias_{a}_mps2": ds.accel_bias * 1e-3 * G0_MPS2,
                  f"gyro_sf_{a}": ds.gyro_sf * 1e-6, f"accel_sf_{a}": ds.accel_sf * 1e-6})
    for ij in MIS_PAIRS:
        p[f"gyro_mis_{ij}_rad"] = ds.gyro_mis * 1e-3
        p[f"accel_mis_{ij}_rad"] = ds.accel_mis * 1e-3
    return {f"{component}.{k}": float(v) for k, v in p.items()}


_NOISE = {"gyro": ("arw_{}_radpsqrts", "bi_{}_radps", "bi_tc_{}_s", "rrw_{}_radpspsqrts", "qn_{}_rad", "quant_{}_rad"),
          "accel": ("vrw_{}_mpspsqrts", "bi_{}_mps2", "bi_tc_{}_s", "rrw_{}_mps2psqrts", "qn_{}_mps",
                    "quant_{}_mps")}


def _floor(v: dict, kind: str) -> float:
    """The largest model floor (SI ADEV minimum, ``floor.model_floor``) over the axes of ``kind``."""
    got = []
    for a in AXES:
        names = [f"{kind}_" + n.format(a) for n in _NOISE[kind]]
        if names[1] not in v or v[names[1]] == 0.0:
            continue
        N, B, t_c, K, Q, q = (abs(v.get(n, DEFAULT_TC if i == 2 else 0.0)) for i, n in enumerate(names))
        got.append(model_floor(AllanCoefficients(N=N, B=B, t_c=t_c, K=K, Q=Q, q=q)).adev)
    return max(got) if got else 0.0


def from_parameters(values: dict, bi_convention: str = "adev-min") -> Datasheet:
    """The datasheet figures of Imu parameters (names bare or ``Imu.``-prefixed; the largest
    magnitude over the axes; absent parameters: 0, t_c 300 s).  The bias instability is the
    model's floor (module docstring), in ``bi_convention``."""
    for k, x in values.items():  # a Boolean or String where the Imu has a Real: refused, not skipped
        if (k.split(".", 1)[1] if "." in k else k) in IMU_PARAMETERS and (
                isinstance(x, bool) or not isinstance(x, (int, float))):
            raise InputError(f"{k} = {x!r} is not a number")
    v = {k.split(".", 1)[1] if "." in k else k: float(x) for k, x in values.items()
         if isinstance(x, (int, float)) and not isinstance(x, bool)}
    for ch in CHANNELS:  # the noise parameters within their stated ranges (imu_ssv.COEF_RANGES)
        for k in PARAMS:
            name = parameter_name(ch, k)[0]
            if name in v:
                check_coefficient(ch.split("_")[0], k, v[name], name)

    def worst(pattern, keys=AXES):
        got = [abs(v[pattern.format(a)]) for a in keys if pattern.format(a) in v]
        return max(got) if got else 0.0

    per = 1.0 if bi_convention == "adev-min" else 1.0 / IEEE_FLOOR
    tcg = [v[f"gyro_bi_tc_{a}_s"] for a in AXES if f"gyro_bi_tc_{a}_s" in v]
    tca = [v[f"accel_bi_tc_{a}_s"] for a in AXES if f"accel_bi_tc_{a}_s" in v]
    return Datasheet(arw=worst("gyro_arw_{}_radpsqrts") * 60.0 / RAD_PER_DEG,
                     vrw=worst("accel_vrw_{}_mpspsqrts") * 60.0,
                     gyro_bi=_floor(v, "gyro") * per * 3600.0 / RAD_PER_DEG,
                     accel_bi=_floor(v, "accel") * per / (1e-3 * G0_MPS2), bi_convention=bi_convention,
                     gyro_rrw=worst("gyro_rrw_{}_radpspsqrts") * 3600.0 * 60.0 / RAD_PER_DEG,
                     accel_rrw=worst("accel_rrw_{}_mps2psqrts") * 3600.0 * 60.0,
                     t_c=max(tcg) if tcg else DEFAULT_TC, accel_t_c=max(tca) if tca else 0.0,
                     gyro_bias=worst("gyro_bias_{}_radps") * 3600.0 / RAD_PER_DEG,
                     accel_bias=worst("accel_bias_{}_mps2") / (1e-3 * G0_MPS2),
                     gyro_sf=worst("gyro_sf_{}") * 1e6, accel_sf=worst("accel_sf_{}") * 1e6,
                     gyro_mis=worst("gyro_mis_{}_rad", MIS_PAIRS) * 1e3,
                     accel_mis=worst("accel_mis_{}_rad", MIS_PAIRS) * 1e3)


def read_ssv_datasheet(path, bi_convention: str = "adev-min") -> Datasheet:
    try:
        values = ssv_values(path)
    except Exception as e:  # the SSP layer's own errors (schema, XML) as one line
        raise InputError(f"{path}: not a readable SSV ({e})") from None
    if not any(".gyro_" in k or ".accel_" in k or k.startswith(("gyro_", "accel_")) for k in values):
        raise InputError(f"{path}: no Imu parameters (e.g. Imu.gyro_arw_x_radpsqrts)")
    try:
        return from_parameters(values, bi_convention)
    except InputError as e:
        raise InputError(f"{path}: {e}") from None


#: the source comment's text is escaped so that it is a valid XML comment (which cannot hold
#: ``--``) and reads back as written: ``&`` -> ``&amp;``, then a ``-`` after a ``-`` -> ``&#45;``
SOURCE_HEAD = "<!-- source: "


def _comment_text(source: str) -> str:
    """``source`` escaped for the XML comment (``SOURCE_HEAD``); control characters (a
    line break, a tab, an escape sequence), surrogates and the non-characters U+FFFE, U+FFFF,
    which an XML document cannot hold or a one-line source should not, are refused."""
    if not isinstance(source, str):
        raise InputError(f"--source {source!r} is not a text")
    for i, ch in enumerate(source):
        if unicodedata.category(ch) in ("Cc", "Cs") or ch in "\ufffe\uffff":
            raise InputError(f"--source {source!r}: character {i + 1} (U+{ord(ch):04X}) is a control "
                             "character or not a character an XML document can hold")
    return re.sub(r"(?<=-)-", "&#45;", source.replace("&", "&amp;"))


def write_preset(path, ds: Datasheet, source: str, name: str | None = None, extra: dict | None = None) -> Path:
    """The Imu SSV of ``ds`` (and of ``extra``, ``{"Imu.<parameter>": value}`` on top) with ``source``
    (its public datasheet) as an XML comment (``_comment_text``).  The document is checked (parsed
    as XML, read as an SSV, its source read back) before it replaces ``path``: a refusal leaves
    an existing file as it was."""
    path = Path(path)
    comment = "\n" + SOURCE_HEAD + _comment_text(source) + " -->"
    params = {**to_parameters(ds), **(extra or {})}
    with atomic_path(path) as tmp:
        write_ssv(tmp, params, name=name or path.stem)
        text = tmp.read_text(encoding="utf-8")
        head, sep, rest = text.partition("?>")
        tmp.write_text(head + sep + comment + rest if sep else comment.lstrip("\n") + "\n" + text,
                       encoding="utf-8")
        try:  # the SSV reader parses the whole document: a malformed comment is an XML error there
            back = ssv_values(tmp)
        except InputError as e:  # pragma: no cover - the escaping above prevents it
            raise InputError(f"{path}: the document written is not a valid SSV ({e}); nothing written") from None
        if preset_source(tmp) != source or set(back) != set(params):  # pragma: no cover - as above
            raise InputError(f"{path}: the document written does not read back; nothing written")
    return path


def preset_source(path) -> str:
    """The ``<!-- source: ... -->`` text of a preset, unescaped ('' if none)."""
    text = Path(path).read_text(encoding="utf-8")
    a = text.find(SOURCE_HEAD)
    if a < 0:
        return ""
    b = text.find(" -->", a)
    return text[a + len(SOURCE_HEAD):b if b >= 0 else len(text)].replace("&#45;", "-").replace("&amp;", "&")


# --------------------------------------------------------------------------------------------
# Kalibr imu.yaml

def to_kalibr(ds: Datasheet, topic: str = "/imu/data") -> str:
    p = to_parameters(ds, "Imu")
    doc = {"rostopic": topic, "update_rate": float(ds.rate_hz),
           "accelerometer_noise_density": p["Imu.accel_vrw_x_mpspsqrts"],
           "accelerometer_random_walk": p["Imu.accel_rrw_x_mps2psqrts"],
           "gyroscope_noise_density": p["Imu.gyro_arw_x_radpsqrts"],
           "gyroscope_random_walk": p["Imu.gyro_rrw_x_radpspsqrts"]}
    return ("# Kalibr IMU noise model (continuous-time densities, SI), written by sins-fmu imu-spec\n"
            + yaml.safe_dump(doc, sort_keys=False))


#: Kalibr key -> (datasheet figure, factor from the key's SI value to the figure, SI unit)
KALIBR_KEYS = {
    "accelerometer_noise_density": ("vrw", 60.0, "m/s^2/sqrt(Hz)"),
    "accelerometer_random_walk": ("accel_rrw", 3600.0 * 60.0, "m/s^3/sqrt(Hz)"),
    "gyroscope_noise_density": ("arw", 60.0 / RAD_PER_DEG, "rad/s/sqrt(Hz)"),
    "gyroscope_random_walk": ("gyro_rrw", 3600.0 * 60.0 / RAD_PER_DEG, "rad/s^2/sqrt(Hz)"),
    "update_rate": ("rate_hz", 1.0, "Hz"),
}


def from_kalibr(path) -> Datasheet:
    """The noise densities and random walks of a Kalibr ``imu.yaml`` as datasheet figures; the
    file is read within the bounds of ``yaml_guard`` (size, depth, no aliases) and each value
    must be a decimal number in the stated range of its figure (``FIGURE_RANGES``, in the key's SI
    unit): each refusal one ``InputError`` naming the file, the line and the key."""
    nodes = yaml_guard.read_mapping(path, KALIBR_KEYS)
    need = [k for k in KALIBR_KEYS if k != "update_rate"]
    if any(k not in nodes for k in need):
        raise InputError(f"{path}: a Kalibr imu.yaml needs {', '.join(need)} "
                         f"(missing: {', '.join(k for k in need if k not in nodes)})")
    figures = {}
    for key, node in nodes.items():
        name, factor, unit = KALIBR_KEYS[key]
        x = yaml_guard.number(path, key, node)
        where = f"{path}: line {node.start_mark.line + 1}: {key}"
        lo, hi, _, _ = FIGURE_RANGES[name]
        if not ((x == 0.0 and name != "rate_hz") or lo / factor <= x <= hi / factor):  # the key's own units
            raise InputError(f"{where} = {x!r} {unit} is out of range: {range_text(name, 1.0 / factor, unit)}")
        figures[name] = x * factor
    return Datasheet(**figures)


def describe(ds: Datasheet) -> list:
    """The figures as printed lines, in datasheet units."""
    conv = "ADEV minimum" if ds.bi_convention == "adev-min" else "IEEE 952 B"
    return [f"gyro   ARW {ds.arw:.4g} deg/sqrt(h), bias instability {ds.gyro_bi:.4g} deg/h ({conv}), "
            f"RRW {ds.gyro_rrw:.4g} deg/h/sqrt(h), bias {ds.gyro_bias:.4g} deg/h, scale factor "
            f"{ds.gyro_sf:.4g} ppm, misalignment {ds.gyro_mis:.4g} mrad",
            f"accel  VRW {ds.vrw:.4g} m/s/sqrt(h), bias instability {ds.accel_bi:.4g} mg ({conv}), "
            f"RRW {ds.accel_rrw:.4g} m/s/h/sqrt(h), bias {ds.accel_bias:.4g} mg, scale factor "
            f"{ds.accel_sf:.4g} ppm, misalignment {ds.accel_mis:.4g} mrad",
            "correlation time of the bias instability: " + ", ".join(
                f"{k} {'chosen' if not t else format(t, '.4g') + ' s'}" for k, t in
                (("gyro", ds.t_c), ("accel", ds.accel_t_c or ds.t_c)))]


def write_kalibr(path, ds: Datasheet, topic: str = "/imu/data") -> Path:
    return atomic_write_text(Path(path), to_kalibr(ds, topic))
