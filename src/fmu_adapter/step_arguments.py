"""The communication steps a :class:`~fmu_adapter.base.SpecSlave` accepts; a mixin of SpecSlave.

``do_step`` checks, before anything is computed, that ``0 < h <= self._max_h``, that ``t`` is
finite and that ``t + h != t``, in one comparison chain (NaN fails every comparison); a step that
fails it is refused with :meth:`StepArgumentsMixin._step_arguments_refused`'s line, at fmi2Error
status in the log and fmi2Discard as the result, and the instance is left as it was. Without
the bound, doStep(0, inf) or a 1e12 s step of the Ins never returned (its integrator takes at
least h / max_step_s steps), and h < 0 or NaN was fmi2OK on the models that do not divide by it.
"""

from __future__ import annotations

import math
from typing import Optional


class StepArgumentsMixin:
    #: the communication steps SpecSlave.do_step accepts (refused before anything is computed, with
    #: fmi2Discard and one logged line, the instance unchanged): a finite current time t; a finite
    #: h > 0 (FMI 2.0) that advances t (t + h != t) and is at most MAX_STEP_S; and, for a model
    #: with a Real parameter named SUBSTEP_PARAMETER (the Ins's max_step_s, its integrator's
    #: largest step), at most MAX_SUBSTEPS of those steps (~1.6 us each: a doStep then returns
    #: within seconds; a 1e12 s step of the Ins would never return)
    MAX_STEP_S: float = 1.0e5
    SUBSTEP_PARAMETER: Optional[str] = "max_step_s"
    MAX_SUBSTEPS: float = 1.0e6

    def _step_limit(self) -> float:
        """The largest communication step do_step accepts (see MAX_STEP_S)."""
        limit = float(self.MAX_STEP_S)
        name = self.SUBSTEP_PARAMETER
        if name and name in self.IDX and self._SPEC[name].causality == "parameter":
            h_int = self.value(name)
            if math.isfinite(h_int) and h_int > 0.0:
                limit = min(limit, self.MAX_SUBSTEPS * h_int)
        return limit

    def _step_arguments_refused(self, t, h) -> str:
        """Why doStep(t, h) is refused before anything is computed (the checks of do_step)."""
        where = f"doStep(t = {t!r} s, h = {h!r} s) refused: "
        if not math.isfinite(t):
            return where + "the current time t must be finite"
        if not (math.isfinite(h) and h > 0.0):
            return where + "the step h must be finite and > 0"
        if not math.isfinite(t + h) or t + h == t:
            return where + "t + h must be finite and later than t (h is below the resolution of t)"
        limit = self._max_h
        if limit < self.MAX_STEP_S:
            name = self.SUBSTEP_PARAMETER
            return (where + f"h exceeds the largest step of this FMU, {limit!r} s: at most "
                    f"{self.MAX_SUBSTEPS:g} internal steps of {name} = {self.value(name)!r} s per doStep")
        return where + f"h exceeds the largest step of this FMU, MAX_STEP_S = {limit!r} s"
