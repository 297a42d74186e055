"""The datasheet figures of the sensor presets under ``ssp/imu/`` and their sources.

``write_presets(DIR)`` writes ``DIR/<name>.ssv`` from these figures with ``imu_spec.write_preset``
(the bias instabilities as ADEV minima, the correlation times chosen: ``floor.choose_t_c``);
``python tools/imu_presets.py`` rewrites ``ssp/imu`` with it.  ``paper.ssv`` is not written here:
it holds the Imu FMU's defaults, the paper's sensors.  Each source names the document and the table the
figures come from, and says which were read from a retrieved text and which are taken as quoted
(docs/imu_spec.md, "Presets").
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from sins_core.units import G0_MPS2

from .imu_spec import Datasheet, write_preset


@dataclass(frozen=True)
class Preset:
    name: str
    figures: Datasheet
    source: str


PRESETS = (
    Preset("nav_rlg", Datasheet(arw=0.002, gyro_bi=0.0035, vrw=0.03, accel_bi=0.025, gyro_sf=5.0, accel_sf=100.0),
           "navigation-grade ring-laser-gyro IMU: Honeywell HG9900 IMU brochure (N61-1638-000-000), "
           "specification table, 1 sigma: gyro bias 0.0035 deg/h, angle random walk 0.002 deg/sqrt(h) max, "
           "gyro scale factor 5 ppm; accelerometer bias 25 ug, scale factor 100 ppm (figures as quoted from "
           "that brochure by the NavToolkit documentation, hg9900_model); the brochure lists no velocity "
           "random walk: 0.03 m/s/sqrt(h) assumed (navigation-grade servo accelerometer class). Bias "
           "instabilities as ADEV minima; correlation times chosen by sins-fmu imu-spec"),
    Preset("tactical_fog", Datasheet(arw=0.012, gyro_bi=0.05, vrw=0.12e-3 * G0_MPS2 * 60.0, accel_bi=0.05),
           "tactical-grade FOG IMU: KVH 1750 IMU datasheet, performance table: gyro bias instability "
           "0.05 deg/h, angle random walk 0.012 deg/sqrt(h); accelerometer bias instability 0.05 mg, velocity "
           "random walk 0.12 mg/sqrt(Hz) = 0.0706 m/s/sqrt(h) (as quoted by KVH; the datasheet text was not "
           "retrieved here, check it before relying on them). Bias instabilities as ADEV minima; correlation "
           "times chosen by sins-fmu imu-spec"),
    Preset("adis16405", Datasheet(arw=2.0, gyro_bi=0.007 * 3600.0, vrw=0.2, accel_bi=0.2),
           "industrial MEMS of the ADIS16405 class: Analog Devices ADIS16400/ADIS16405 data sheet, "
           "specifications table: gyro in-run bias stability 0.007 deg/s (1 sigma) = 25.2 deg/h, angular random "
           "walk 2.0 deg/sqrt(h); accelerometer in-run bias stability 0.2 mg, velocity random walk 0.2 "
           "m/s/sqrt(h) (0.007 deg/s as quoted from the data sheet on the Analog Devices EngineerZone forum; "
           "the other figures as quoted by Analog Devices, the data sheet text was not retrieved here). In-run "
           "bias stability = ADEV minimum; correlation times chosen by sins-fmu imu-spec"),
    Preset("consumer_mems", Datasheet(arw=0.005 * 60.0, gyro_bi=10.0, vrw=400e-6 * G0_MPS2 * 60.0, accel_bi=0.1),
           "consumer MEMS: InvenSense MPU-6000/MPU-6050 Product Specification PS-MPU-6000A-00 revision 3.4, "
           "section 6.1 (gyroscope rate noise spectral density 0.005 deg/s/sqrt(Hz) at 10 Hz = ARW 0.3 "
           "deg/sqrt(h)) and section 6.2 (accelerometer power spectral density 400 ug/sqrt(Hz) at 10 Hz = VRW "
           "0.2354 m/s/sqrt(h)); the specification quotes no bias instability: 10 deg/h and 0.1 mg (ADEV minima) "
           "are assumed typical of the class; correlation times chosen by sins-fmu imu-spec"),
)


def write_presets(directory) -> list:
    """Write every preset's SSV into ``directory``; -> the paths."""
    d = Path(directory)
    return [write_preset(d / f"{p.name}.ssv", p.figures, p.source, name=p.name) for p in PRESETS]
