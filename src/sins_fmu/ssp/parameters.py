"""Parameter assignments: resolve, type-check and apply them to FMU instances.

Sources, applied in this order (a later assignment of the same parameter wins):
  1. the SSD's parameter bindings (component-level, then system-level, in document order),
  2. each ``--ssv`` file in the order given (hierarchical names ``Component.param``),
  3. each ``--set Component.param=value`` override (value text parsed by the variable's type).

Everything is resolved against the model descriptions *before* an FMU is instantiated; any
problem raises ``InputError`` naming the file or option, the parameter and the value.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, replace
from typing import Iterable, Mapping

from ..exceptions import InputError, SspError
from .modeldesc import SETTABLE_CAUSALITIES, variable_type
from .ssd import SystemStructure
from .ssm import map_names, transform
from .ssv import Parameter, coerce_value, parse_value, read_ssv_units
from .units import convert


@dataclass(frozen=True)
class Assignment:
    component: str
    name: str
    type: str  # Real / Integer / Boolean / String / Enumeration
    value: object
    value_reference: int
    origin: str  # file or option it came from, for messages
    #: from the SSP itself (its SSD or a bound SSV): untrusted, so a path it names must be a
    #: member of the archive (sins_fmu.cosim.setup); --ssv and --set are the user's own
    from_archive: bool = False
    #: what the FMU is given where it differs from ``value`` (a path parameter naming an archive
    #: member: that member's extracted file); ``value`` stays as written, for the summary
    fmu_value: object = None

    @property
    def full_name(self) -> str:
        return f"{self.component}.{self.name}"


def is_path_parameter(name: str, type_: str) -> bool:
    """A String parameter that names a file: ``file`` or ``*_file`` (the one convention every
    FMU of the kit follows, e.g. ``ImuPlayback.file``)."""
    return type_ == "String" and (name == "file" or name.endswith("_file"))


def did_you_mean(name: str, known) -> str:
    """``"; did you mean 'x'?"`` for the closest of ``known`` to a misspelt ``name``, else ``""``."""
    close = difflib.get_close_matches(name, list(known), n=2, cutoff=0.7)
    if not close:
        lower = {k.lower(): k for k in known}
        close = [lower[name.lower()]] if name.lower() in lower else []
    return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def _lookup(component: str, name: str, variables: Mapping[str, Mapping], origin: str,
            shown: str, value):
    if component not in variables:
        known = ", ".join(variables)
        raise InputError(f"{origin}: unknown component {component!r} in {shown} = {value!r}"
                         f"{did_you_mean(component, variables)} (components: {known})")
    var = variables[component].get(name)
    if var is None:
        settable = [n for n, v in variables[component].items() if v.causality in SETTABLE_CAUSALITIES]
        raise InputError(f"{origin}: component {component} has no parameter {name!r} "
                         f"(in {shown} = {value!r}){did_you_mean(name, settable)}")
    if var.causality not in SETTABLE_CAUSALITIES:
        raise InputError(f"{origin}: {component}.{name} is an {var.causality} variable, "
                         f"not a parameter; it cannot be set (value {value!r})")
    if var.variability == "constant":
        raise InputError(f"{origin}: {component}.{name} is a constant; it cannot be set "
                         f"(value {value!r})")
    return var


def _check_range(var, x, origin: str, full: str, shown_value) -> None:
    """The model description's min/max, checked here so that bad input fails before any FMU
    is instantiated or anything is written (the FMU checks them again itself)."""
    lo = getattr(var, "min", None)
    hi = getattr(var, "max", None)
    unit = getattr(var, "unit", None) or ""
    if lo not in (None, "") and x < float(lo):
        raise InputError(f"{origin}: {full} = {shown_value!r}: below the minimum {lo} {unit}".rstrip())
    if hi not in (None, "") and x > float(hi):
        raise InputError(f"{origin}: {full} = {shown_value!r}: above the maximum {hi} {unit}".rstrip())


def _check_value(var, type_: str, value, origin: str, full: str, shown_value):
    if type_ == "Real":
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{origin}: {full} = {shown_value!r}: not a Real number") from None
        if not math.isfinite(x):
            raise InputError(f"{origin}: {full} = {shown_value!r}: a Real parameter must be "
                             "finite")
        _check_range(var, x, origin, full, shown_value)
        return x
    try:
        v = coerce_value(value, type_)
    except (TypeError, ValueError) as e:
        raise InputError(f"{origin}: {full} = {shown_value!r}: {e}") from None
    if type_ == "Integer":
        _check_range(var, v, origin, full, shown_value)
    return v


def resolve_text(component: str, name: str, text: str, variables: Mapping[str, Mapping],
                 origin: str) -> Assignment:
    """An assignment from text (``--set``): the text is parsed by the variable's type."""
    shown = f"{component}.{name}"
    var = _lookup(component, name, variables, origin, shown, text)
    type_ = variable_type(var)
    try:
        value = parse_value(type_, text)
    except ValueError as e:
        raise InputError(f"{origin}: {shown} is {type_}: {e}") from None
    value = _check_value(var, type_, value, origin, shown, text)
    return Assignment(component, name, type_, value, var.valueReference, origin)


def resolve_typed(component: str, name: str, param: Parameter,
                  variables: Mapping[str, Mapping], origin: str, ssv_units: Mapping | None = None,
                  fmu_units: Mapping | None = None) -> Assignment:
    """An assignment from a typed SSV parameter; the SSV type must fit the variable's type
    (an SSV Integer is accepted for a Real variable). A Real value with a unit other than the
    variable's is converted to it (:mod:`sins_fmu.ssp.units`: ``ssv_units`` = the SSV's
    ``{name: UnitDef}``, ``fmu_units`` = ``{component: the FMU's unit definitions}``) or refused."""
    shown = f"{component}.{name}"
    var = _lookup(component, name, variables, origin, shown, param.value)
    type_ = variable_type(var)
    whole_real = (param.type == "Real" and type_ in ("Integer", "Enumeration")
                  and math.isfinite(float(param.value)) and float(param.value).is_integer())
    ok = param.type == type_ or (param.type == "Integer" and type_ == "Real") or (
        param.type == "Integer" and type_ == "Enumeration") or whole_real
    if whole_real:  # 3.0 for an Integer (a Python float written by write_ssv): the integer 3
        param = Parameter(param.name, type_, int(float(param.value)), None)
    if not ok:
        raise InputError(f"{origin}: {shown} is {type_} but the parameter set gives "
                         f"{param.type} {param.value!r}")
    value = param.value
    target = getattr(var, "unit", None) or ""
    if param.type == "Real" and param.unit and param.unit != target:
        try:
            value = convert(float(value), param.unit, target, ssv_units or {},
                            (fmu_units or {}).get(component, ()))
        except (ValueError, ArithmeticError) as e:
            raise InputError(f"{origin}: {shown} = {param.value!r} {param.unit}: {e}") from None
    value = _check_value(var, type_, value, origin, shown, param.value)
    return Assignment(component, name, type_, value, var.valueReference, origin)


def parse_set_option(text: str) -> tuple[str, str, str]:
    """``"Component.param=value"`` -> ``(component, param, value text)``."""
    origin = f"--set {text}"
    key, sep, value = text.partition("=")
    key = key.strip()
    comp, dot, name = key.partition(".")
    if not sep or not dot or not comp or not name:
        raise InputError(f"{origin}: expected Component.parameter=value")
    return comp, name, value


def from_sets(sets: Iterable[str], variables: Mapping[str, Mapping]) -> list[Assignment]:
    out = []
    for text in sets:
        comp, name, value = parse_set_option(text)
        out.append(resolve_text(comp, name, value, variables, f"--set {text}"))
    return out


def from_ssv_file(path, variables: Mapping[str, Mapping], fmu_units: Mapping | None = None) -> list[Assignment]:
    """Assignments from a stand-alone SSV with hierarchical names ``Component.param``."""
    origin = f"--ssv {path}"
    try:
        params, units = read_ssv_units(path, what=origin)
    except SspError as e:
        raise InputError(str(e)) from None
    out = []
    for full, p in params.items():
        comp, name = _split_full(full, origin)
        out.append(resolve_typed(comp, name, p, variables, origin, units, fmu_units))
    return out


def _split_full(full: str, origin: str) -> tuple[str, str]:
    """``"Component.parameter"`` -> (component, parameter), or InputError naming the origin."""
    comp, dot, name = full.partition(".")
    if not dot:
        raise InputError(f"{origin}: parameter name {full!r} is not of the form "
                         "Component.parameter")
    return comp, name


def _mapped(binding, archive: str):
    """``[(name with the prefix, Parameter, origin, entry or None)]`` of a binding, through its
    parameter mapping (:mod:`sins_fmu.ssp.ssm`; a mapped target gets no prefix)."""
    origin = f"{archive}: {binding.origin}"
    try:
        items = map_names(binding.parameters, binding.mapping or ())
    except SspError as e:
        raise InputError(f"{archive}: {e}") from None
    return [(n if e else (binding.prefix or "") + n, p, f"{archive}: {e.where}" if e else origin, e)
            for n, p, e in items]


def _resolve_binding(component: str, name: str, p: Parameter, variables, origin: str, binding,
                     entry, fmu_units) -> Assignment:
    """``resolve_typed`` of a bound value, after its mapping entry's transformation if any."""
    if entry is not None and (entry.transformation is not None or entry.suppress_unit_conversion):
        var = _lookup(component, name, variables, origin, f"{component}.{name}", p.value)
        try:
            p = transform(entry, p, variable_type(var), getattr(var, "unit", None) or "",
                          binding.units, (fmu_units or {}).get(component, ()))
        except (ValueError, ArithmeticError) as e:
            raise InputError(f"{origin}: {p.name} = {p.value!r}"
                             f"{' ' + p.unit if p.unit else ''}: {e}") from None
    return resolve_typed(component, name, p, variables, origin, binding.units, fmu_units)


def from_bindings(structure: SystemStructure, variables: Mapping[str, Mapping],
                  archive: str, fmu_units: Mapping | None = None) -> list[Assignment]:
    """Assignments from the SSD's bindings (component bindings first, then system bindings),
    each through its parameter mapping if it has one (:mod:`sins_fmu.ssp.ssm`).

    Component binding: name = prefix + name; either relative to the component or starting
    with ``"<Component>."``. System binding: prefix + name = ``Component.param``.
    """
    out = []
    for comp in structure.components.values():
        for b in comp.bindings:
            for full, p, origin, entry in _mapped(b, archive):
                name = full
                if full not in variables.get(comp.name, {}) and full.startswith(comp.name + "."):
                    name = full[len(comp.name) + 1:]
                out.append(_resolve_binding(comp.name, name, p, variables, origin, b, entry, fmu_units))
    for b in structure.system_bindings:
        for full, p, origin, entry in _mapped(b, archive):
            c, name = _split_full(full, origin)
            out.append(_resolve_binding(c, name, p, variables, origin, b, entry, fmu_units))
    return [replace(a, from_archive=True) for a in out]


def effective(assignments: Iterable[Assignment]) -> dict[str, Assignment]:
    """``{"C.p": last assignment}``: the values that end up in the FMUs."""
    out: dict[str, Assignment] = {}
    for a in assignments:
        out.pop(a.full_name, None)
        out[a.full_name] = a
    return out


def apply(fmu, assignments: Iterable[Assignment]) -> None:
    """Set the assignments on one fmpy FMU2Slave instance, in order."""
    for a in assignments:
        vr = [a.value_reference]
        if a.type == "Real":
            fmu.setReal(vr, [a.value])
        elif a.type in ("Integer", "Enumeration"):
            fmu.setInteger(vr, [a.value])
        elif a.type == "Boolean":
            fmu.setBoolean(vr, [bool(a.value)])
        elif a.type == "String":
            fmu.setString(vr, [a.value if a.fmu_value is None else a.fmu_value])
        else:  # pragma: no cover - types are checked when resolving
            raise InputError(f"{a.origin}: {a.full_name}: unsupported type {a.type}")
