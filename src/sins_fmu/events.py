"""Events of a run: changes of the Ins FMU's Integer status outputs and its event messages.

``ChangeDetector`` is fed the values of a few Integer outputs at every communication point
(one fmi2GetInteger per step) and returns ``{"t_s": float, "what": str}`` events. When the Ins
FMU logged event messages during that step (``"t = 8889.06 s: switch to quaternion algorithm
(|latitude| > 87 deg)"``, the texts of ``sins_core.ins``), those texts are the events of the
step -- they give the reason and are exactly the core's event list; otherwise each changed
output is described from ``DESCRIPTIONS``.
"""

from __future__ import annotations

import re
from typing import Iterable, Sequence

EVENT_VARIABLES = ("algorithm_active", "mode", "vertical_form", "status")

DESCRIPTIONS = {
    "algorithm_active": {1: "switch to Euler-Krylov algorithm",
                         2: "switch to quaternion algorithm"},
    "mode": {1: "alignment mode", 2: "navigation mode"},
    "vertical_form": {0: "vertical correction: not applicable",
                      1: "vertical correction: first form (eq. 4)",
                      2: "vertical correction: polar form (eq. 4)"},
    "status": {0: "status ok", 1: "Euler-Krylov singularity reached"},
}


_MESSAGE = re.compile(r"^\s*t\s*=\s*([-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)\s*s\s*:\s*(\S.*?)\s*$",
                      re.S)


def parse_event_message(message: str):
    """``"t = 12.50 s: what"`` -> ``(12.5, "what")``; None for any other message."""
    m = _MESSAGE.match(message)
    if not m:
        return None
    return float(m.group(1)), m.group(2)


def event_time(t_message: float, t_point: float, resolution: float = 0.0051) -> float:
    """The communication point ``t_point`` (full precision) unless the message's own, rounded
    time says the event belongs to another time (e.g. one logged during initialization)."""
    return t_point if abs(t_message - t_point) <= resolution else t_message


def describe(name: str, old: int, new: int) -> str:
    """Text of the change of output ``name`` from ``old`` to ``new``."""
    text = DESCRIPTIONS.get(name, {}).get(new)
    if text is None:
        return f"{name}: {old} -> {new}"
    return text


class ChangeDetector:
    """Remember the last values of ``names`` and report changes.

    >>> d = ChangeDetector(["mode"], [1])
    >>> d.update(0.5, [1])
    []
    >>> d.update(1.0, [2])
    [{'t_s': 1.0, 'what': 'navigation mode'}]
    """

    def __init__(self, names: Sequence[str], initial: Iterable[int]):
        self.names = tuple(names)
        self.last = list(initial)
        if len(self.last) != len(self.names):
            raise ValueError("one initial value per name is needed")
        self.events: list[dict] = []
        #: True once an event came from a log message: the FMU reports its events in its log, so
        #: the master need not read the integer outputs in steps without a new message
        self.log_driven = False

    def update(self, t: float, values: Sequence[int], messages: Iterable[str] = ()) -> list[dict]:
        """Events at communication point ``t``: the event ``messages`` logged during the step
        if there are any, else the changes of ``values`` against the last values."""
        new = []
        for m in messages:
            parsed = parse_event_message(m)
            if parsed is not None:
                new.append({"t_s": float(event_time(parsed[0], t)), "what": parsed[1]})
                self.log_driven = True
        if not new:
            for i, (old, cur) in enumerate(zip(self.last, values)):
                if cur != old:
                    new.append({"t_s": float(t), "what": describe(self.names[i], old, cur)})
        self.last = list(values)
        self.events.extend(new)
        return new
