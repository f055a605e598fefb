"""The run loop's openings (pncw_cosim/master/streaming.py): a streaming source paces it in
batches and sets the inputs no connection feeds; observers see every step and batch."""

from __future__ import annotations

import pytest
from fmi_host import ROOT

from pncw_cosim.master import prepare_scenario
from pncw_cosim.master.runner import run_scenario_object
from pncw_cosim.master.streaming import InputSource, Observer


class Steady(InputSource):
    """The drive held at its rest position, ten steps a batch, a pause between batches."""

    def __init__(self):
        self.inputs = [("drive", "z_cmd"), ("drive", "v_cmd"), ("drive", "a_cmd")]
        self.asked, self.set_at = [], []

    def advance(self, k: int, n: int) -> int:
        self.asked.append(k)
        if len(self.asked) % 2:  # every other call: nothing due yet
            return k
        return min(n, k + 10)

    def set(self, k: int, t: float, values) -> None:
        self.set_at.append(k)
        values[0], values[1], values[2] = 0.19, 0.0, 0.0


class Watch(Observer):
    def __init__(self):
        self.steps, self.batches, self.end = [], [], None

    def started(self, view) -> None:
        self.view = view

    def stepped(self, k: int) -> None:
        self.steps.append(k)

    def batch(self, k: int) -> None:
        self.batches.append(k)

    def finished(self, k: int, complete: bool) -> None:
        self.end = (k, complete)


def test_a_source_paces_the_loop_and_observers_see_it(fmu_dir):
    scenario = prepare_scenario(ROOT / "scenarios" / "cnc_cycle.toml", fmu_dir=fmu_dir)
    scenario.instances["drive"].parameters["reference"] = 1  # inputs
    source, watch = Steady(), Watch()
    result = run_scenario_object(scenario, 0.05, source=source, observers=[watch])
    assert watch.steps == list(range(1, 51))
    assert [k for k in watch.batches if k] == [10, 10, 20, 20, 30, 30, 40, 40, 50]
    assert watch.end == (50, True)
    assert source.set_at == [0, *range(50)]  # the start values, then every step
    assert result["drive.z_ref"] == pytest.approx(0.19)
    assert watch.view.value("plant.P_b", 50) == result["plant.P_b"][50]
