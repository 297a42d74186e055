"""The Ins initial conditions of a playback run (docs/playback.md, "Initial conditions").

The recorder writes the scenario's effective Ins parameters, always with every initial-state
parameter of :data:`START_CHECKS`, into the record's metadata (``ins_parameters``, a JSON object
``{"Ins.<name>": value}``, in both the CSV and the npz form) as well as into ``<stem>.ins.ssv``. A
playback run applies them as the lowest layer above the SSP's own values: an ``--ssv`` file and
``--set`` still win. Every key must name a parameter of the Ins (another key is refused, naming
it) and have the parameter's type.

Where the record carries truth, each initial-state parameter of the Ins is compared with the
recorded truth at the run's start (position, attitude, velocity). A parameter the truth
contradicts must come from somewhere: the record's ``ins_parameters``, an ``--ssv`` file or a
``--set`` of the user; one that would come from the SSP's or the FMU's defaults is refused
(exit 2) with a message naming the parameters, both values and the file to pass. Without truth
nothing can be checked and the SSP's values stand.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..exceptions import InputError
from ..ssp import write_ssv

INS = "Ins"
META_KEY = "ins_parameters"
#: the Ins's initial state against the record's truth at the run's start:
#: (parameter, truth quantity (a truth_* column, or v_north/v_east/v_up from truth_v_e_* at the
#: truth's lat/lon), tolerance, compared modulo 2 pi)
START_CHECKS = (("lat0_rad", "lat_rad", 1e-9, False), ("lon0_rad", "lon_rad", 1e-9, True),
                ("alt0_m", "alt_m", 1e-3, False),
                ("psi0_rad", "psi_rad", 1e-9, True), ("theta0_rad", "theta_rad", 1e-9, False),
                ("gamma0_rad", "gamma_rad", 1e-9, True),
                ("v_north0_mps", "v_north_mps", 1e-6, False), ("v_east0_mps", "v_east_mps", 1e-6, False),
                ("v_up0_mps", "v_up_mps", 1e-6, False))
#: the initial-state parameters the recorder always writes
START_KEYS = tuple(c[0] for c in START_CHECKS)


class InsStart(NamedTuple):
    """The effective value of an Ins parameter before the playback run, whether an ``--ssv``
    file or a ``--set`` option gave it (explicit: it wins over the record), and its FMI type."""
    value: object
    explicit: bool
    type: str | None = None


def ins_parameters_meta(ins_params: dict) -> str:
    """The metadata value the recorder writes (JSON keeps Real, Integer, Boolean, String apart)."""
    return json.dumps(ins_params)


def record_ins_parameters(meta: dict, source: str) -> dict | None:
    """The Ins parameters a record carries, or None."""
    text = meta.get(META_KEY)
    if text is None:
        return None
    try:
        params = json.loads(text) if isinstance(text, str) else text
    except json.JSONDecodeError as e:
        raise InputError(f"ImuPlayback.file: {source}: metadata {META_KEY} is not JSON ({e})") from None
    except RecursionError:
        raise InputError(f"ImuPlayback.file: {source}: metadata {META_KEY} is not JSON (nested too deep)") from None
    if not isinstance(params, dict):
        raise InputError(f"ImuPlayback.file: {source}: metadata {META_KEY} is not an object")
    return params


def first_truth(raw_columns: dict, t_record: np.ndarray, tau0: float) -> dict:
    """The recorded truth at the record node nearest to record time ``tau0``: the ``truth_*``
    columns by their names without ``truth_``, and, from ``truth_v_e_*`` at the truth's latitude
    and longitude, ``v_north_mps``, ``v_east_mps``, ``v_up_mps`` (the Ins's local axes)."""
    if len(t_record) == 0:
        return {}
    j = int(np.argmin(np.abs(np.asarray(t_record, float) - tau0)))
    truth = {k[len("truth_"):]: float(v[j]) for k, v in raw_columns.items() if k.startswith("truth_")}
    if all(k in truth for k in ("lat_rad", "lon_rad", "v_e_x_mps", "v_e_y_mps", "v_e_z_mps")):
        sl, cl = math.sin(truth["lat_rad"]), math.cos(truth["lat_rad"])
        so, co = math.sin(truth["lon_rad"]), math.cos(truth["lon_rad"])
        vx, vy, vz = truth["v_e_x_mps"], truth["v_e_y_mps"], truth["v_e_z_mps"]
        truth["v_north_mps"] = -sl * co * vx - sl * so * vy + cl * vz
        truth["v_east_mps"] = -so * vx + co * vy
        truth["v_up_mps"] = cl * co * vx + cl * so * vy + sl * vz
    return truth


def _differs(value: float, truth: float, tol: float, angle: bool) -> bool:
    d = value - truth
    if angle and math.isfinite(d):
        d = math.remainder(d, 2.0 * math.pi)
    return not abs(d) <= tol


def check_start(ins_start: dict, truth0: dict, source: str, from_record=None) -> None:
    """Refuse a start the record's truth contradicts in a parameter that neither the record's
    ``ins_parameters`` (``from_record``: their names; None when the record has none) nor an
    --ssv/--set gave (module docstring)."""
    given = set(from_record or ())
    bad = []
    for name, quantity, tol, angle in START_CHECKS:
        st = ins_start.get(name)
        if st is None or st.explicit or name in given or quantity not in truth0:
            continue
        try:
            value = float(st.value)
        except (TypeError, ValueError):
            continue
        if _differs(value, truth0[quantity], tol, angle):
            bad.append((name, value, truth0[quantity]))
    if not bad:
        return
    side = Path(source).with_suffix(".ins.ssv").name
    what = ", ".join(f"{INS}.{n} = {v!r} (truth {t!r})" for n, v, t in bad)
    if from_record is None:
        lack = f"carries no Ins initial conditions (metadata {META_KEY})"
    else:
        lack = f"metadata {META_KEY} lacks {', '.join(f'{INS}.{n}' for n, _, _ in bad)}"
    raise InputError(f"ImuPlayback.file: {source}: {lack} and the Ins would start elsewhere than the "
                     f"record's initial truth: {what}; pass them with --ssv {side} (written by sins-fmu "
                     f"record beside the record) or --set {INS}.<parameter>=<value>")


def record_layer_values(params: dict, ins_start: dict, source: str) -> dict:
    """``{"Ins.<name>": value}`` of the record's ``ins_parameters``, checked: every key a
    parameter of the Ins, every value of the parameter's type (a JSON integer for a Real becomes
    a float), finite."""
    keep = {}
    for key, v in params.items():
        comp, _, name = str(key).partition(".")
        if comp != INS or name not in ins_start:
            raise InputError(f"ImuPlayback.file: {source}: metadata {META_KEY}: unknown key {key!r} (not a "
                             f"parameter of the {INS} component; the record's Ins parameters are "
                             f"{INS}.<parameter>)")
        keep[key] = _typed(v, ins_start[name].type, key, source)
    return keep


def initial_layer(meta: dict, raw_columns: dict, t_record, tau0: float, ins_start: dict,
                  ins_names, source: str, tmp_dir) -> Path | None:
    """The ``--ssv`` layer of the record's Ins parameters written into ``tmp_dir`` (None when the
    record has none); raises InputError when the start cannot be right (module docstring).
    ``ins_start``: ``{name: InsStart}`` of the Ins parameters (``ins_names``: their names)."""
    params = record_ins_parameters(meta, source)
    starts = {n: ins_start[n] for n in ins_names if n in ins_start}
    keep = None if params is None else record_layer_values(params, starts, source)
    from_record = None if keep is None else [k.split(".", 1)[1] for k in keep]
    check_start(starts, first_truth(raw_columns, t_record, tau0), source, from_record)
    if not keep:
        return None
    return write_ssv(Path(tmp_dir) / "record_ins.ssv", keep, name="record_ins")


def _typed(v, type_: str | None, key: str, source: str):
    """``v`` (a JSON value) as a value of an Ins parameter of FMI type ``type_``."""
    where = f"ImuPlayback.file: {source}: metadata {META_KEY}: {key} = {v!r}"
    number = isinstance(v, (int, float)) and not isinstance(v, bool)
    if isinstance(v, float) and not math.isfinite(v):
        raise InputError(f"{where}: not a finite number")
    if type_ == "Real":
        if not number:
            raise InputError(f"{where}: not a Real number")
        return float(v)
    if type_ in ("Integer", "Enumeration") and not (isinstance(v, int) and not isinstance(v, bool)):
        raise InputError(f"{where}: not an Integer")
    if type_ == "Boolean" and not isinstance(v, bool):
        raise InputError(f"{where}: not a Boolean (true or false)")
    if type_ == "String" and not isinstance(v, str):
        raise InputError(f"{where}: not a String")
    if type_ is None and not (number or isinstance(v, (bool, str))):
        raise InputError(f"{where}: not a number, Boolean or String")
    return v
