"""Progress of a long job, the same for every command: a tqdm bar on a terminal, else (a log, CI,
``nohup``, ``make run``) one line every 10 % with the elapsed and the remaining time.

``progress(total, enabled, desc, unit)`` returns an object with tqdm's ``update(k)``, ``close()``
and ``n``; disabled, it prints nothing.
"""

from __future__ import annotations

import sys
import time


def _duration(s: float) -> str:
    s = max(0.0, s)
    if s < 60:
        return f"{s:.0f} s"
    if s < 3600:
        return f"{int(s // 60)} min {int(s % 60):02d} s"
    return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min"


class LineProgress:
    """A line at every ``every_pct`` percent of ``total``: ``desc: 40 % (560000 of 1400000 steps),
    21 s elapsed, about 32 s to go``; ``clock`` for tests."""

    def __init__(self, total: int, desc: str, unit: str = "step", initial: int = 0, file=None,
                 every_pct: int = 10, clock=time.monotonic):
        self.total, self.desc, self.unit, self.n = int(total), desc, unit, int(initial)
        self.file = sys.stderr if file is None else file
        self.every, self.clock = every_pct, clock
        self.t0, self.n0 = clock(), self.n
        self.shown = self._pct() // every_pct * every_pct if total else 100

    def _pct(self) -> int:
        return int(100 * self.n / self.total) if self.total else 100

    def update(self, k: int = 1) -> None:
        self.n += k
        pct = self._pct()
        if pct >= self.shown + self.every:
            self.shown = pct // self.every * self.every
            self._line()

    def _line(self) -> None:
        elapsed = self.clock() - self.t0
        done = self.n - self.n0
        rest = (self.total - self.n) * elapsed / done if done > 0 else 0.0
        tail = f", about {_duration(rest)} to go" if self.n < self.total else ""
        print(f"{self.desc}: {self.shown} % ({self.n} of {self.total} {self.unit}s), "
              f"{_duration(elapsed)} elapsed{tail}", file=self.file, flush=True)

    def close(self) -> None:
        pass


class _Off:
    n = 0

    def update(self, k: int = 1) -> None:
        self.n += k

    def close(self) -> None:
        pass


def progress(total: int, enabled: bool, desc: str, unit: str = "step", initial: int = 0, file=None):
    """The progress display of a job of ``total`` units (module docstring)."""
    file = sys.stderr if file is None else file
    if not enabled:
        off = _Off()
        off.n = initial
        return off
    if hasattr(file, "isatty") and file.isatty():
        from tqdm import tqdm  # noqa: PLC0415 - only for a terminal

        return tqdm(total=total, initial=initial, unit=unit, unit_scale=unit == "step", desc=desc,
                    mininterval=0.5, file=file)
    return LineProgress(total, desc, unit, initial, file)
