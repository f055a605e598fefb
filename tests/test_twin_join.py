"""A twin that joins a machine mid-cycle: it waits until the axis is at rest and starts its
rig there (the plant's and the drive's rest position set to the machine's), so that the
prediction does not start from the scenario's rest position 0.19 m (a false alarm)."""

from __future__ import annotations

import asyncio
import json
import threading
import time

import numpy as np
import pytest

pytest.importorskip("asyncua")

from test_twin import Machine, cycle  # noqa: F401  (the stand-in machine's fixtures)

from pncw_cosim.twin import run_twin
from pncw_cosim.twin.playback import node_id
from pncw_cosim.twin.rest import REST_TIME, at_rest
from pncw_cosim.twin.run import TwinRun, count_link, summary_line
from pncw_cosim.twin.signals import Samples

#: the drilling cycle's dwell at the bottom of the feed [s from the pass's start], z [m]
DWELL, DWELL_END, Z_DWELL = 1.644, 1.944, 0.05


@pytest.fixture(scope="module")
def machine(cycle):  # noqa: F811
    server = Machine(cycle[1])
    yield server
    server.close()


def _subscribe_until(url: str, stop: threading.Event) -> None:
    """Another client of the machine, so that its pass starts before the twin joins."""
    from asyncua import Client

    class Handler:
        def datachange_notification(self, node, val, data) -> None:
            pass

    async def follow() -> None:
        async with Client(url, timeout=5) as client:
            subscription = await client.create_subscription(10, Handler())
            await subscription.subscribe_data_change(client.get_node(node_id("position")))
            while not stop.is_set():
                await asyncio.sleep(0.05)

    asyncio.run(follow())


def test_a_twin_joining_a_moving_axis_starts_its_rig_where_the_axis_rests(
    machine,
    cycle,  # noqa: F811
    fmu_dir,
    tmp_path,
):
    stop = threading.Event()
    other = threading.Thread(target=_subscribe_until, args=(machine.url, stop), daemon=True)
    other.start()
    try:
        deadline = time.time() + 20
        while not machine.passes and time.time() < deadline:
            time.sleep(0.02)
        joined = machine.passes[-1]
        time.sleep(max(0.0, joined + 0.9 - time.time()))  # in the feed, moving
        messages: list[str] = []
        twin = run_twin(
            "cnc_cycle",
            opcua=machine.url,
            position=node_id("position"),
            velocity=node_id("velocity"),
            pressure=node_id("pressure"),
            serve=None,
            duration=1.0,
            fmu_dir=fmu_dir,
            out=tmp_path / "twin",
            say=messages.append,
        )
    finally:
        stop.set()
        other.join(10)
    assert messages[0].startswith(f"following {machine.url}: position ns=2;s=Z.Position")
    assert any("waiting until it is at rest" in m for m in messages), messages
    # at rest at the dwell (or, on a slow start, at the top after the pass): where the
    # machine's axis was at step 0, not the scenario's rest position whatever it is
    z = twin.result["plant.z"][0]
    assert any(f"at rest at z = {z:.6g} m" in m for m in messages), messages
    origin = twin.result.extra["twin"]["origin_machine_time_s"]
    t, position = cycle[0].t, cycle[0]["drive.z_ref"]
    assert abs(np.interp(origin - joined, t, position) - z) < 1e-6
    if origin - joined < DWELL_END:
        assert abs(z - Z_DWELL) < 1e-6
    assert twin.alarm is None and not any("CounterweightFault" in m for m in messages)
    # its summary: valid JSON (no latency without a server: null), no offline stroke windows
    text = (tmp_path / "twin" / "summary.json").read_text()
    summary = json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in summary"))
    assert "strokes" not in summary and summary["twin"]["timing"]["latency_p50_s"] is None
    link = summary["twin"]["link"]
    assert (link["losses"], link["reconnections"], link["steps_without_usable_pressure"]) == (
        0,
        0,
        0,
    )
    assert not any(link["rejected_samples"].values())  # every sample of the machine usable
    assert "latency p50 n/a" in summary_line(twin)


def test_at_rest_needs_the_position_still_for_the_rest_time():
    position = Samples()
    assert at_rest(position, 10.0) is None  # no sample yet
    for i in range(100):
        position.add(9.0 + 0.002 * i, 0.1 + 0.001 * i)  # moving until 9.2
    assert at_rest(position, 9.2) is None
    assert at_rest(position, 9.2 + REST_TIME + 0.01) == pytest.approx(0.1 + 0.099)
    position.add(9.35, 0.199 + 2e-5)  # a move beyond the band
    assert at_rest(position, 9.36) is None


def test_the_playback_plays_a_leak_from_its_command_line(cycle, monkeypatch, capsys):  # noqa: F811
    import pncw_cosim.master as master
    from pncw_cosim.twin import playback

    offline = cycle[0]
    monkeypatch.setattr(master, "run_scenario", lambda *a, **k: offline)
    parser = playback._parser()
    assert parser.prog == "python -m pncw_cosim.twin.playback"
    args = parser.parse_args(["--leak"])
    assert args.leak == playback.LEAK_ONSET and args.leak_area == playback.LEAK_AREA
    t, columns = playback._signals(parser, parser.parse_args(["--leak", "0.8"]))
    _, plain = playback._signals(parser, parser.parse_args([]))
    drop = plain["pressure"] - columns["pressure"]
    assert np.array_equal(drop[t <= 0.8], np.zeros((t <= 0.8).sum()))
    assert drop[t > 1.0].max() > 5e3  # Pa: beyond the alarm's threshold
    assert "running the drilling cycle offline" in capsys.readouterr().err
    for bad in (["--leak-area", "-1"], ["--leak", "9"], ["--leak", "--data", "x.npz"]):
        with pytest.raises(SystemExit) as stop:
            playback._signals(parser, parser.parse_args(bad))
        assert stop.value.code == 2
        assert bad[0] in capsys.readouterr().err


class _Result:
    def __init__(self, complete: bool):
        self.complete, self.extra = complete, {}
        self.t = np.array([0.0, 0.001, 0.002])
        self.columns = {
            "plant.P_b": np.array([1.0, 2.0, 3.0]),
            "drive.F_m": np.array([1.0, 2.0, np.nan]),
        }


class _Machine:
    losses, reconnections, samples = 0, 0, {}


def test_the_summary_counts_a_loss_after_the_run_and_writes_no_nan():
    twin = TwinRun(_Result(True), timing={"latency_p50_s": float("nan")}, origin=12.0)
    machine = _Machine()
    count_link(twin, machine)
    machine.losses = machine.reconnections = 1  # while the results are written
    count_link(twin, machine)
    link = twin.result.extra["twin"]["link"]
    assert link == {"losses": 1, "reconnections": 1, "rejected_samples": {}}
    assert twin.result.extra["twin"]["timing"]["latency_p50_s"] is None
    assert twin.result.extra["twin"]["origin_machine_time_s"] == 12.0


def test_an_interrupted_runs_last_row_without_its_drive_outputs_is_dropped():
    from pncw_cosim.twin.run import _drop_unfinished_row

    interrupted, complete = _Result(False), _Result(True)
    _drop_unfinished_row(interrupted)
    _drop_unfinished_row(complete)  # a file run's (complete) rows stay as they are
    assert len(interrupted.t) == 2 and not np.isnan(interrupted.columns["drive.F_m"]).any()
    assert len(complete.t) == 3


def test_the_residuals_units_are_pressure_differences():
    from pncw_cosim.twin.follow import RESIDUALS
    from pncw_cosim.twin.units import PUBLISHED

    described = {name: PUBLISHED[unit] for name, unit, _ in RESIDUALS if unit in PUBLISHED}
    assert described["MeasuredPressure"] == ("PAL", "Pa", "pascal (absolute pressure)")
    for name in ("Residual", "FilteredResidual"):
        assert described[name] == ("PAL", "Pa", "pascal (a pressure difference)")


def test_the_default_duration_is_many_cycles_and_stated_in_the_help(capsys):
    from pncw_cosim.cli import main
    from pncw_cosim.twin.run import DEFAULT_DURATION

    assert DEFAULT_DURATION >= 60.0  # many passes of the 2.8 s cycle, not one
    with pytest.raises(SystemExit):
        main(["twin", "--help"])
    assert f"default: {DEFAULT_DURATION:g}" in " ".join(capsys.readouterr().out.split())


def test_progress_is_one_line_every_ten_seconds_of_the_run():
    from types import SimpleNamespace

    from pncw_cosim.twin.progress import PROGRESS_S, Progress

    source = SimpleNamespace(origin=1.8e9, overruns=3, due=lambda: 25.5)
    publisher, machine = SimpleNamespace(alarm=None), SimpleNamespace(connected=True)
    lines: list[str] = []
    progress = Progress(source, publisher, machine, lines.append)
    progress.started(SimpleNamespace(base_step=0.001))
    for k in range(0, 25_001, 10):  # batches of 10 steps to 25 s
        progress.batch(k)
    assert PROGRESS_S == 10.0 and len(lines) == 2
    assert lines[1].startswith("t = 20 s (machine time 2027-01-15T08:00:20.000Z)")
    assert "5500 ms behind, 3 overruns, link up, no alarm" in lines[1]


def test_the_start_ups_lag_is_no_overrun_a_later_one_is():
    from types import SimpleNamespace

    from pncw_cosim.twin.follow import MachineSource

    now = [0.0]
    machine = SimpleNamespace(connected=False, clock=lambda: now[0], samples={})
    messages: list[str] = []
    source = MachineSource(machine, "drive", 0.001, 0.01, messages.append, delay=0.0)
    source.origin = 0.0
    now[0] = 0.3  # the first batch ends 0.29 s late: warming up
    source.advance(0, 3000)
    source.advance(10, 3000)
    assert source.overruns == 0 and not messages
    now[0] = 1.0  # from WARM_UP_S on, a lag is an overrun
    source.advance(600, 3000)
    assert source.overruns == 1 and "behind the machine" in messages[0]


def test_ctrl_c_while_waiting_for_the_axis_at_rest_ends_the_wait():
    from types import SimpleNamespace

    from pncw_cosim.master import STOP
    from pncw_cosim.twin.rest import start_at_rest

    position = Samples()
    for i in range(100):
        position.add(0.002 * i, 0.1 + 0.001 * i)  # moving
    machine = SimpleNamespace(samples={"position": position}, clock=lambda: 0.2, connected=True)
    STOP.signal = 2
    try:
        assert start_at_rest(SimpleNamespace(instances={}), machine, print) is None
    finally:
        STOP.signal = None
