"""The twin's progress on stderr: a line every PROGRESS_S seconds of the run."""

from __future__ import annotations

import math

from ..master.streaming import Observer
from .follow import _iso

#: a progress line every PROGRESS_S seconds of run time
PROGRESS_S = 10.0


class Progress(Observer):
    """A line every PROGRESS_S of the run: the machine time reached, the lag, the overruns,
    the link and the alarm."""

    def __init__(self, source, publisher, machine, say, every: float = PROGRESS_S):
        self.source, self.publisher, self.machine = source, publisher, machine
        self.say, self.every, self._next = say, every, every

    def started(self, view) -> None:
        self.h = view.base_step

    def batch(self, k: int) -> None:
        t = k * self.h
        if t < self._next or self.source.origin is None:
            return
        self._next = (math.floor(t / self.every) + 1) * self.every
        self.say(progress_line(t, self.source, self.publisher, self.machine))


def progress_line(t: float, source, publisher, machine) -> str:
    lag = max(0.0, source.due() - t)
    alarm = publisher.alarm
    return (
        f"t = {t:.0f} s (machine time {_iso(source.origin + t)}): {lag * 1e3:.0f} ms behind, "
        f"{source.overruns} overruns, link {'up' if machine.connected else 'down'}, "
        + ("CounterweightFault" if alarm else "no alarm")
    )
