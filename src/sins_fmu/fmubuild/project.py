"""Build the project's products: the FMUs (``fmus/``), the scenario SSVs and SSDs and the SSP
archives (``ssp/``), in a checkout or any folder (``sins-fmu build [--out DIR]``).

The scenarios are ``sins_core.scenarios``; the SSP layer (:mod:`sins_fmu.ssp`) writes the files;
the FMUs come from :mod:`.build`.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import Mapping

from sins_core import scenarios as scen_mod

from ..exceptions import SspError
from ..fileio import atomic_path
from ..locations import default_root, shipped_records_dir, shipped_ssp_dir
from ..ssp import (
    DEFAULT_STEP_S,
    build_ssp,
    model_variables,
    playback_connections,
    read_md,
    split_by_component,
    write_ssd,
    write_ssv,
)
from .build import build_fmus

COMPONENTS = ("Trajectory", "Imu", "Ins")  # dependency order of the system
PLAYBACK_COMPONENTS = ("ImuPlayback", "Ins")  # the playback system (docs/playback.md)
DEFAULT_STOP_TIME_S = 14000.0


def _copy_shipped_sources(ssp_dir: Path, written: list) -> list:
    """Copy the shipped SSD/SSV sources that the build does not write itself (e.g. the playback
    and Allan-fit parameter sets) into ``ssp_dir`` unless it is the shipped folder itself."""
    shipped = shipped_ssp_dir()
    if not shipped.is_dir() or shipped.resolve() == ssp_dir.resolve():
        return []
    done = {Path(f).name for f in written}
    copied = []
    # the sensor presets of ssp/imu/ too (sins-fmu imu-spec, docs/imu_spec.md)
    for f in sorted([*shipped.glob("*.ss[dv]"), *shipped.glob("imu/*.ssv")]):
        rel = f.relative_to(shipped)
        if f.parent != shipped or f.name not in done:
            (ssp_dir / rel).parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(ssp_dir / rel) as tmp:
                shutil.copyfile(f, tmp)
            copied.append(ssp_dir / rel)
    return copied


def _copy_shipped_records(root: Path) -> list:
    """The real records the docs replay (``data/psins/``, with their licence and provenance) into
    ``root/data/psins`` unless ``root`` is the checkout, so that an installed kit runs them."""
    shipped = shipped_records_dir()
    dest = root / "data" / "psins"
    if not shipped.is_dir() or dest.resolve() == shipped.resolve():
        return []
    dest.mkdir(parents=True, exist_ok=True)
    copied = []
    for f in sorted(p for p in shipped.iterdir() if p.is_file() and not p.name.startswith(("_", "."))):
        with atomic_path(dest / f.name) as tmp:
            shutil.copyfile(f, tmp)
        copied.append(dest / f.name)
    return copied


def _build_fmus(root: Path, force: bool) -> dict[str, Path]:
    """:func:`.build.build_fmus` into ``root/fmus``; ``{component: path}``."""
    result = build_fmus(dest=root / "fmus", force=force)
    fmus = {str(k): Path(v) for k, v in dict(result).items()}
    for comp in COMPONENTS + PLAYBACK_COMPONENTS:
        if comp not in fmus or not fmus[comp].is_file():
            raise SspError(f"build_fmus did not produce {root / 'fmus' / (comp + '.fmu')}")
    return {c: fmus[c] for c in COMPONENTS + PLAYBACK_COMPONENTS[:1]}


def build_all(root=None, force: bool = False, scenarios: Mapping | None = None,
              ideal_sensors: Mapping | None = None, stop_times: Mapping | None = None,
              step: float | None = None, fmus: Mapping | None = None) -> dict:
    """(Re)build the FMUs, write ``ssp/*.ssv`` and ``ssp/system.ssd``, build ``ssp/*.ssp``; outside
    the checkout also the shipped parameter sets (``ssp/*.ssv``, the presets ``ssp/imu/*.ssv``) and
    the real records ``data/psins/``.

    scenarios      default ``sins_core.scenarios.SCENARIOS`` ({name: {"C.p": value}})
    ideal_sensors  default ``sins_core.scenarios.IDEAL_SENSORS``
    stop_times     ``{scenario: stop time s}``; default ``sins_core.scenarios.STOP_TIME_S``
                   (``DEFAULT_STOP_TIME_S`` for a scenario without one)
    step           communication step s; default ``sins_core.scenarios.STEP_S`` (else 0.01)
    fmus           ``{component: FMU path}`` to use instead of building them
    Returns ``{"fmus": {...}, "sources": [...], "archives": {...}}``.
    """
    root = Path(root) if root is not None else default_root()
    if scenarios is None or ideal_sensors is None:
        scenarios = scen_mod.SCENARIOS if scenarios is None else scenarios
        ideal_sensors = scen_mod.IDEAL_SENSORS if ideal_sensors is None else ideal_sensors
        if stop_times is None:
            stop_times = getattr(scen_mod, "STOP_TIME_S", None)
        if step is None:
            step = getattr(scen_mod, "STEP_S", None)
    stop_times = dict(stop_times or {})
    step = DEFAULT_STEP_S if step is None else float(step)
    fmus = {c: Path(p) for c, p in fmus.items()} if fmus is not None else _build_fmus(root, force)
    playback_fmu = fmus.pop(PLAYBACK_COMPONENTS[0], None)  # not part of the scenario systems
    mds = {c: read_md(p) for c, p in fmus.items()}
    flat = {f"{c}.{n}": v for c, md in mds.items() for n, v in model_variables(md).items()}

    ssp_dir = root / "ssp"
    ssp_dir.mkdir(parents=True, exist_ok=True)
    sources = [write_ssd(ssp_dir / "system.ssd", fmus, name="system", stop_time=None,
                         step_size=step)]
    sources.append(write_ssv(ssp_dir / "ideal_sensors.ssv", ideal_sensors, name="ideal_sensors",
                             variables=flat, mds=mds.values()))
    archives = {}
    for scen, params in scenarios.items():
        sources.append(write_ssv(ssp_dir / f"{scen}.ssv", params, name=scen, variables=flat,
                                 mds=mds.values()))
        per_comp = split_by_component(params)
        with tempfile.TemporaryDirectory(prefix="sins_ssv_") as tmp:
            files = {}
            for comp, cparams in per_comp.items():
                if comp not in fmus:
                    raise SspError(f"scenario {scen!r}: unknown component {comp!r}")
                f = Path(tmp) / f"{scen}_{comp}.ssv"
                write_ssv(f, cparams, name=scen, variables=model_variables(mds[comp]),
                          mds=[mds[comp]])
                files[comp] = f
            archives[scen] = build_ssp(ssp_dir / f"{scen}.ssp", fmus, files,
                                       stop_time=stop_times.get(scen, DEFAULT_STOP_TIME_S),
                                       step=step, name=scen)
    if playback_fmu is not None:
        pfmus = {PLAYBACK_COMPONENTS[0]: playback_fmu, "Ins": fmus["Ins"]}
        sources.append(write_ssd(ssp_dir / "playback.ssd", pfmus, name="playback",
                                 connections=playback_connections(), stop_time=None,
                                 step_size=step))
        archives["playback"] = build_ssp(ssp_dir / "playback.ssp", pfmus, {}, stop_time=None,
                                         step=step, name="playback",
                                         connections=playback_connections())
        fmus = {**fmus, PLAYBACK_COMPONENTS[0]: playback_fmu}
    sources += _copy_shipped_sources(ssp_dir, sources)
    sources += _copy_shipped_records(root)
    return {"fmus": fmus, "sources": sources, "archives": archives}
