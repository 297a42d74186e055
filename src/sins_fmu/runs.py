"""The one typed description of a run: :class:`Run`, prepared once from an SSP, its ``--ssv``
files and ``--set`` options, and the only input of every command (run, record, montecarlo, batch,
budget) and of both runners (the FMUs through :mod:`sins_fmu.cosim`, and the direct runner).

A Run holds the checked :class:`~sins_fmu.cosim.setup.Setup` (the extracted components with their
model descriptions, the connections, the typed parameter assignments in application order with
their origins, the time grid, the recorded variables) and says what kind of system it is:

- ``free``: Trajectory -> Imu -> Ins, the paper's free inertial navigator;
- ``playback``: ImuPlayback -> Ins, a recorded IMU;
- ``other``: anything else the master can step (no direct runner, no navigation errors).

Components are recognised by their FMU's model identifier, not by their names, so an edited copy
of ``loop.ssp`` under another name is the same kind of run with its own parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

from .cosim.setup import Setup, prepare
from .exceptions import InputError
from .ssp import parameters as params_mod
from .ssp import system_connections, variable_type

#: the model identifiers of the free system, in the roles the direct runner computes
FREE_MODELS = ("Trajectory", "Imu", "Ins")
PLAYBACK_MODEL = "ImuPlayback"


def _typed_start(var):
    """A variable's start value from its model description, as the Python value of its type."""
    t, s = variable_type(var), var.start
    if t == "Real":
        return float(s)
    if t in ("Integer", "Enumeration"):
        return int(s)
    if t == "Boolean":
        return s in (True, "true", "1", 1)
    return "" if s is None else str(s)


@dataclass
class Run:
    """A prepared run (module docstring); ``cleanup()`` removes its extraction folder (or use it
    as a context manager)."""

    setup: Setup

    def __enter__(self) -> Run:
        return self

    def __exit__(self, *exc) -> None:
        self.cleanup()

    def cleanup(self) -> None:
        self.setup.cleanup()

    # ---- what the system is ------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.setup.scenario

    @property
    def models(self) -> dict[str, str]:
        """``{component: model identifier}`` in stepping order."""
        return {n: c.md.coSimulation.modelIdentifier for n, c in self.setup.components.items()}

    @property
    def kind(self) -> str:
        models = sorted(self.models.values())
        if models == sorted(FREE_MODELS):
            return "free"
        if PLAYBACK_MODEL in models:
            return "playback"
        return "other"

    def component_of(self, model: str) -> str | None:
        """The (first) component whose FMU is ``model``."""
        return next((n for n, m in self.models.items() if m == model), None)

    # ---- parameters --------------------------------------------------------------------------
    def effective(self) -> dict[str, params_mod.Assignment]:
        """``{"Component.param": the assignment that ends up in the FMU}``."""
        return params_mod.effective(self.setup.assignments)

    @property
    def variables(self) -> dict[str, dict]:
        """``{component: {variable name: fmpy ScalarVariable}}``."""
        return {n: c.variables for n, c in self.setup.components.items()}

    def layer(self, origin: str) -> list[params_mod.Assignment]:
        """The run's assignments of one layer, in order: ``"ssp"`` (the SSD's bindings),
        ``"ssv"`` (the ``--ssv`` files), ``"set"`` (the ``--set`` options)."""
        if origin == "ssp":
            return [a for a in self.setup.assignments if a.from_archive]
        prefix = {"ssv": "--ssv ", "set": "--set "}[origin]
        return [a for a in self.setup.assignments if not a.from_archive and a.origin.startswith(prefix)]

    def resolve_ssv(self, path) -> list[params_mod.Assignment]:
        """The assignments of a further ``--ssv`` file, resolved against this run's FMUs (their
        variables and unit definitions) exactly as the run's own."""
        units = {n: c.md.unitDefinitions for n, c in self.setup.components.items()}
        return params_mod.from_ssv_file(path, self.variables, units)

    def resolve_sets(self, sets: Iterable[str]) -> list[params_mod.Assignment]:
        """The assignments of further ``--set`` texts, resolved as the run's own."""
        return params_mod.from_sets(sets, self.variables)

    def parameters(self, component: str, assignments: Sequence | None = None) -> dict[str, object]:
        """Every parameter of ``component``: its FMU's start value, or the effective assignment
        (of ``assignments``, in order; default the run's own)."""
        info = self.setup.components[component]
        values = {v.name: _typed_start(v) for v in info.md.modelVariables
                  if v.causality == "parameter" and v.start is not None}
        for a in self.setup.assignments if assignments is None else assignments:
            if a.component == component:
                values[a.name] = a.value
        return values

    def value(self, full: str):
        """The effective value of ``"Component.param"`` (its start value if nothing assigns it)."""
        comp, _, name = full.partition(".")
        if comp not in self.setup.components:
            raise InputError(f"{self.setup.ssp_path}: no component {comp!r}")
        values = self.parameters(comp)
        if name not in values:
            raise InputError(f"{self.setup.ssp_path}: {comp} has no parameter {name!r}")
        return values[name]

    # ---- the direct runner -------------------------------------------------------------------
    def direct_values(self, assignments: Sequence | None = None) -> dict[str, object]:
        """Every parameter of the free system as ``{"<model>.<param>": value}`` (the direct
        runner's input: start values, then the SSP's bindings, the ``--ssv`` files and the
        ``--set`` options, or ``assignments`` in their place), or InputError saying why the
        direct runner cannot compute this SSP."""
        where = f"--runner direct: {self.setup.ssp_path}"
        if self.kind != "free":
            models = ", ".join(f"{n} ({m})" for n, m in self.models.items())
            raise InputError(f"{where}: the direct runner computes only the system "
                             f"Trajectory -> Imu -> Ins; this one is {models}; use --runner fmu")
        role = {self.component_of(m): m for m in FREE_MODELS}
        got = sorted((role[c.start_element], c.start_connector, role[c.end_element], c.end_connector)
                     for c in self.setup.structure.connections)
        want = sorted(tuple(c) for c in system_connections())
        if got != want:
            missing = sorted(set(want) - set(got))
            extra = sorted(set(got) - set(want))
            show = lambda c: f"{c[0]}.{c[1]} -> {c[2]}.{c[3]}"  # noqa: E731
            diff = "; ".join([f"missing {show(c)}" for c in missing[:2]] + [f"extra {show(c)}" for c in extra[:2]])
            raise InputError(f"{where}: its connections are not those of the direct runner ({diff}); "
                             "use --runner fmu")
        return {f"{m}.{k}": v for c, m in role.items() for k, v in self.parameters(c, assignments).items()}


def prepare_run(ssp_path, ssv: Iterable = (), sets: Iterable[str] = (), stop_time=None,
                step_s=None, output_interval_s=1.0, record: Iterable[str] | None = None,
                require_stop: bool = True, record_components: Sequence[str] = ()) -> Run:
    """Prepare and check a :class:`Run` (see :func:`sins_fmu.cosim.setup.prepare` for the
    arguments); InputError on any problem, before anything is written."""
    return Run(prepare(ssp_path, ssv=ssv, sets=sets, stop_time=stop_time, step_s=step_s,
                       output_interval_s=output_interval_s, record=record, require_stop=require_stop,
                       record_components=record_components))
