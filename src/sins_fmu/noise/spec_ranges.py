"""The datasheet conventions and the stated range of every ``sins-fmu imu-spec make`` figure, in a
module that imports nothing, so that the command's parser names them at once
(sins_fmu.noise.imu_spec checks the figures against them)."""

from __future__ import annotations

CONVENTIONS = ("adev-min", "ieee")

#: The stated range of every figure, in its datasheet unit: ``(smallest magnitude, largest
#: magnitude, unit, signed)``.  A noise figure (``signed`` False) is 0 (absent) or from the
#: smallest to the largest; a signed one (bias, scale factor, misalignment) has a magnitude of
#: at most the largest; the correlation times are 0 (chosen) or within the Imu's range.  The
#: bounds hold every real sensor with decades to spare (the HG9900's ARW 0.002 deg/sqrt(h), a
#: consumer MEMS's 0.3; a Kalibr file's random walks are a few hundred deg/h/sqrt(h)) and keep
#: every derived value finite (the floor, the chosen correlation time, the SI parameters).
FIGURE_RANGES = {
    "arw": (1e-6, 1e3, "deg/sqrt(h)", False), "vrw": (1e-6, 1e3, "m/s/sqrt(h)", False),
    "gyro_bi": (1e-6, 1e5, "deg/h", False), "accel_bi": (1e-6, 1e4, "mg", False),
    "gyro_rrw": (1e-6, 1e6, "deg/h/sqrt(h)", False), "accel_rrw": (1e-6, 1e5, "m/s/h/sqrt(h)", False),
    "t_c": (1e-6, 1e9, "s", False), "accel_t_c": (1e-6, 1e9, "s", False),
    "gyro_bias": (0.0, 1e6, "deg/h", True), "accel_bias": (0.0, 1e5, "mg", True),
    "gyro_sf": (0.0, 1e6, "ppm", True), "accel_sf": (0.0, 1e6, "ppm", True),
    "gyro_mis": (0.0, 1e3, "mrad", True), "accel_mis": (0.0, 1e3, "mrad", True),
    "rate_hz": (1e-3, 1e6, "Hz", False),
}
#: the correlation times (s) a chosen one must lie in (the range of ``--tc``)
TC_RANGE = FIGURE_RANGES["t_c"][:2]


def range_text(name: str, factor: float = 1.0, unit: str | None = None) -> str:
    """The stated range of figure ``name`` in words (times ``factor``, in ``unit``)."""
    lo, hi, u, signed = FIGURE_RANGES[name]
    u = unit or u
    if signed:
        return f"from {-hi * factor:g} to {hi * factor:g} {u}"
    zero = "0 (chosen) or " if name in ("t_c", "accel_t_c") else ("" if name == "rate_hz" else "0 or ")
    return f"{zero}from {lo * factor:g} to {hi * factor:g} {u}"
