"""Progress without a terminal: one line every 10 % with elapsed and remaining time (a log, CI,
nohup), a tqdm bar on a terminal, nothing when disabled."""

from __future__ import annotations

import io

from sins_fmu.progress import LineProgress, progress


class _Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_a_line_every_ten_percent_with_elapsed_and_remaining_time():
    out, clock = io.StringIO(), _Clock()
    p = LineProgress(1000, "loop", "step", file=out, clock=clock)
    for _ in range(40):          # 25 steps per second of the clock: 40 s in all
        clock.t += 1.0
        p.update(25)
    p.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 10
    assert lines[0] == "loop: 10 % (100 of 1000 steps), 4 s elapsed, about 36 s to go"
    assert lines[4] == "loop: 50 % (500 of 1000 steps), 20 s elapsed, about 20 s to go"
    assert lines[-1] == "loop: 100 % (1000 of 1000 steps), 40 s elapsed"


def test_long_durations_and_a_resumed_count():
    out, clock = io.StringIO(), _Clock()
    p = LineProgress(10, "batch", "run", initial=5, file=out, clock=clock)   # 5 runs already done
    clock.t += 3700.0
    p.update(1)
    assert out.getvalue().splitlines() == ["batch: 60 % (6 of 10 runs), 1 h 01 min elapsed, about 4 h 06 min to go"]


def test_a_jump_over_several_tenths_is_one_line():
    out = io.StringIO()
    p = LineProgress(100, "x", file=out, clock=_Clock())
    p.update(35)
    p.update(65)
    assert [ln.split(":")[1].split("%")[0].strip() for ln in out.getvalue().splitlines()] == ["30", "100"]


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_terminal_gets_a_bar_log_gets_lines_disabled_gets_nothing():
    bar = progress(10, True, "x", file=_Tty())
    assert type(bar).__name__ == "tqdm"
    bar.close()
    assert isinstance(progress(10, True, "x", file=io.StringIO()), LineProgress)
    off, out = progress(10, False, "x", file=io.StringIO()), io.StringIO()
    off.update(10)
    assert off.n == 10 and out.getvalue() == ""
