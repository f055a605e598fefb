"""The run loop's two openings: a streaming input source and observers.

One stepping loop (:func:`pncw_cosim.master.runner.run_scenario_object`) serves a file run
and a run fed from outside (the digital twin): a run from a scenario file has no source and
steps to its stop time in one batch; a source paces the loop in batches (``advance``) and
sets the instance inputs that no connection feeds (``set``) before every macro step.
Observers watch the run (the CLI's progress, the twin's residual and its publishing); the
recording of every output is the loop's own and comes first.
"""

from __future__ import annotations

from collections.abc import Sequence


class InputSource:
    """Values for instance inputs that no connection feeds, and the pace of the loop.

    ``inputs``: the (instance, variable) pairs it sets, in the order of ``set``'s values.
    """

    inputs: Sequence[tuple[str, str]] = ()

    def advance(self, k: int, n: int) -> int:
        """The macro step the loop may run to now (k < result <= n), waiting when it must
        (for the wall clock); returns k itself only when the loop is to check for a stop
        request and ask again."""
        return n

    def set(self, k: int, t: float, values) -> None:
        """Write the inputs of macro step k (time t) into values (indexable floats); called
        once more for step 0 before the initialisation (the start values)."""


class Observer:
    """Watches a run; every method is optional.

    ``started(view)``: after initialisation, row 0 recorded; ``stepped(k)``: after every
    macro step, row k recorded; ``batch(k)``: after each batch of steps (one for a file
    run; also after an empty one, when a source had no step due yet); ``finished(k,
    complete)``: at the end, also after a failure or a stop (k: the rows recorded less one).
    """

    def started(self, view: RunView) -> None:
        pass

    def stepped(self, k: int) -> None:
        pass

    def batch(self, k: int) -> None:
        pass

    def finished(self, k: int, complete: bool) -> None:
        pass


def overrides(observer: Observer, name: str) -> bool:
    """Whether observer has its own method ``name`` (the loop skips the empty ones)."""
    return getattr(type(observer), name) is not getattr(Observer, name)


class RunView:
    """The recorded outputs of a running loop: ``value(column, k)``, the column
    ``instance.variable`` at t_k, valid for k below the newest recorded row (an instance
    read before it steps has its value of t_k in row k + 1)."""

    def __init__(self, recording, columns: list[str], base_step: float, n: int):
        self._recording, self.columns = recording, columns
        self.base_step, self.n = base_step, n
        self._where = {
            name: (slave.offset + index, int(slave in recording.early))
            for name, (slave, index) in zip(columns, recording.recorded, strict=True)
        }

    def value(self, column: str, k: int) -> float:
        position, shift = self._where[column]
        return float(self._recording.log[k + shift, position])


class Progress(Observer):
    """``progress(k, n)`` after every 100th macro step and at the end of a complete run."""

    #: stepped(k) acts only where (k - 1) % stepped_stride == 0: a compiled loop need not
    #: return to Python in between (an observer without this attribute: every step)
    stepped_stride = 100

    def __init__(self, progress):
        self.progress = progress

    def started(self, view: RunView) -> None:
        self.n = view.n

    def stepped(self, k: int) -> None:
        if (k - 1) % self.stepped_stride == 0:
            self.progress(k - 1, self.n)

    def finished(self, k: int, complete: bool) -> None:
        if complete:
            self.progress(self.n, self.n)
