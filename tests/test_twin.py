"""The digital-twin link against a stand-in machine on 127.0.0.1: an OPC UA server (another
process, pncw_cosim.twin.playback) playing the drilling cycle in real time as a machine
would: position and velocity (the offline run's drive reference), a measured pressure (the
offline run's, or the same with a leak through the physics library).

Each case follows one pass of the 2.8 s cycle; nothing asserts a speed (the latency figures
are a benchmark: benchmarks/twin_latency.py). The checks that hold on the machine time do
not depend on the load: the rig's inputs are the samples of their machine time.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("asyncua")

from pncw_cosim.master import run_scenario
from pncw_cosim.twin import run_twin
from pncw_cosim.twin.playback import LEAD, LEAK_ONSET, cycle_signals, leaky_pressure, node_id
from pncw_cosim.twin.signals import ResidualWatch, Samples
from pncw_cosim.twin.units import code_of, unit_id

CYCLE = 2.824  # s: scenarios/cnc_cycle.toml's stop time
DURATION = LEAD + CYCLE + 1.5  # a twin started before the pass follows all of it (its
# subscription, which starts the pass LEAD later, came 0.73 s after its start on a loaded CI run)
ROOT = Path(__file__).resolve().parents[1]


def env() -> dict:
    """The environment of a process started now (this test's TMPDIR included)."""
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cycle(fmu_dir, tmp_path_factory):
    """The offline run of the drilling cycle and the stand-in machine's data file."""
    offline = run_scenario("cnc_cycle", fmu_dir=fmu_dir, plots=False)
    t, signals = cycle_signals(offline)
    leaky = leaky_pressure(offline)[:: round((t[1] - t[0]) / offline.scenario.base_step)]
    data = tmp_path_factory.mktemp("machine") / "cycle.npz"
    np.savez(
        data,
        t=t,
        position=signals["position"],
        velocity=signals["velocity"],
        pressure=signals["pressure"],
        offline=signals["pressure"],
        leaky=leaky,
    )
    return offline, data


class Machine:
    """The playback server in its own process; its passes' start times from its stdout."""

    def __init__(self, data: Path):
        self.url = f"opc.tcp://127.0.0.1:{free_port()}"
        command = [sys.executable, "-m", "pncw_cosim.twin.playback", "--serve", self.url]
        command += ["--data", str(data), "--commands"]
        self.proc = subprocess.Popen(
            command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env()
        )
        first = self.proc.stdout.readline()
        assert first.startswith("serving"), first
        self.passes: list[float] = []
        self.restarted = threading.Event()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            if line.startswith("pass "):
                self.passes.append(float(line.split()[1]))
            elif line.startswith("restarted"):
                self.restarted.set()

    def command(self, text: str) -> None:
        self.proc.stdin.write(text + "\n")
        self.proc.stdin.flush()

    def idle(self) -> None:
        """Wait until the last pass has ended (the next follower gets a pass of its own)."""
        if self.passes:
            time.sleep(max(0.0, self.passes[-1] + CYCLE + 0.05 - time.time()))

    def close(self) -> None:
        self.command("quit")
        try:
            self.proc.wait(15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)


@pytest.fixture(scope="module")
def machine(cycle):
    server = Machine(cycle[1])
    yield server
    server.close()


def _aligned(twin, machine, passes_before: int):
    """The twin's run times of the pass (shift [s]) and the pass's mask."""
    assert len(machine.passes) > passes_before, "the machine started no pass for the twin"
    origin = twin.result.extra["twin"]["origin_machine_time_s"]
    shift = machine.passes[passes_before] - origin
    assert shift > 0.05 and shift + CYCLE <= twin.result.t[-1] + 1e-9, shift
    cycle_time = twin.result.t - shift
    return cycle_time, (cycle_time >= 0) & (cycle_time <= CYCLE)


def _follow(machine, fmu_dir, messages, **options):
    machine.idle()
    before = len(machine.passes)
    twin = run_twin(
        "cnc_cycle",
        opcua=machine.url,
        position=node_id("position"),
        velocity=node_id("velocity"),
        pressure=node_id("pressure"),
        duration=DURATION,
        fmu_dir=fmu_dir,
        say=messages.append,
        **{"serve": None, **options},
    )
    return twin, before


def _read_published(url: str, found: dict, stop: threading.Event) -> None:
    """A client of the twin's server: every 0.1 s its ChamberPressure's status and time."""
    from asyncua import Client

    async def poll() -> None:
        for _ in range(100):
            try:
                async with Client(url, timeout=2) as client:
                    index = await client.get_namespace_index("urn:pncw-cosim")
                    node = client.get_node(f"ns={index};s=cnc_cycle.ChamberPressure")
                    units = await (await node.get_child("0:EngineeringUnits")).read_value()
                    found["unit"] = code_of(units.UnitId)
                    while not stop.is_set():
                        value = await node.read_data_value(raise_on_bad_status=False)
                        found.setdefault("status", []).append(value.StatusCode.name)
                        if value.SourceTimestamp is not None:  # a prediction's
                            found.setdefault("values", []).append(value.Value.Value)
                            stamp = value.SourceTimestamp.timestamp()
                            found.setdefault("stamps", []).append(stamp)
                        await asyncio.sleep(0.1)
                    return
            except (TimeoutError, OSError):
                await asyncio.sleep(0.2)  # the twin's server is not up yet, or away

    asyncio.run(poll())


def _reading(url: str):
    found, stop = {}, threading.Event()
    thread = threading.Thread(target=_read_published, args=(url, found, stop), daemon=True)
    thread.start()
    return found, stop, thread


def test_the_twin_predicts_what_the_offline_run_computes_and_publishes_it(
    machine, cycle, fmu_dir, tmp_path
):
    offline, _ = cycle
    messages: list[str] = []
    serve = f"opc.tcp://127.0.0.1:{free_port()}"
    found, stop, reader = _reading(serve)
    try:
        twin, before = _follow(machine, fmu_dir, messages, serve=serve, out=tmp_path / "twin")
    finally:
        stop.set()
        reader.join(10)
    cycle_time, on = _aligned(twin, machine, before)
    predicted = twin.result["plant.P_b"][on]
    expected = np.interp(cycle_time[on], offline.t, offline["plant.P_b"])
    assert np.abs(predicted - expected).max() < 500.0  # Pa
    assert twin.alarm is None and not any("CounterweightFault" in m for m in messages)
    assert np.nanmax(np.abs(twin.result["twin.residual_filtered"])) < 5e3
    # published: in Pa, Good, stamped with the machine time of the prediction
    assert found.get("unit") == "PAL" and "Good" in found["status"]
    assert min(found["values"]) > 2e5
    origin = twin.result.extra["twin"]["origin_machine_time_s"]
    assert origin <= min(found["stamps"]) and max(found["stamps"]) <= origin + DURATION
    summary = json.loads((tmp_path / "twin" / "summary.json").read_text())
    assert summary["complete"] is True and summary["overrides"] == {"drive.reference": 1}
    assert summary["twin"]["alarm"] is None and summary["twin"]["timing"]["latency_samples"] > 0
    header = (tmp_path / "twin" / "results.csv").read_text().splitlines()[0].split(",")
    assert {"plant.P_b", "twin.residual", "twin.fault", "twin.input_good"} <= set(header)


def test_a_leak_raises_the_counterweight_fault_within_half_a_second(machine, fmu_dir):
    machine.command("pressure leaky")
    messages: list[str] = []
    try:
        twin, before = _follow(machine, fmu_dir, messages)
    finally:
        machine.command("pressure offline")
    cycle_time, _ = _aligned(twin, machine, before)
    assert twin.alarm is not None
    shift = twin.result.t[0] - cycle_time[0]
    after_onset = twin.alarm["t_s"] - shift - LEAK_ONSET
    assert 0.0 < after_onset < 0.5, after_onset
    lines = [m for m in messages if "CounterweightFault" in m]
    assert len(lines) == 1 and "kPa" in lines[0]
    fault = twin.result["twin.fault"]
    assert fault[cycle_time < LEAK_ONSET].max() == 0.0 and fault[-1] == 1.0


def test_the_machine_server_restarted_mid_cycle_is_followed_again(machine, fmu_dir, capfd):
    messages: list[str] = []
    serve = f"opc.tcp://127.0.0.1:{free_port()}"
    found, stop, reader = _reading(serve)
    machine.restarted.clear()

    def restart_mid_cycle() -> None:
        deadline = time.time() + 30
        while len(machine.passes) <= before and time.time() < deadline:
            time.sleep(0.05)
        time.sleep(max(0.0, machine.passes[-1] + 1.0 - time.time()))
        machine.command("restart 0.5")

    machine.idle()
    before = len(machine.passes)
    restarter = threading.Thread(target=restart_mid_cycle, daemon=True)
    restarter.start()
    try:
        twin, _ = _follow(machine, fmu_dir, messages, serve=serve)
    finally:
        stop.set()
        reader.join(10)
        restarter.join(10)
    assert machine.restarted.is_set()
    assert twin.link["losses"] >= 1 and twin.link["reconnections"] >= 1
    good = twin.result["twin.input_good"]
    away = np.flatnonzero(good == 0.0)
    assert away.size and good[away[-1] + 1 :].size and good[away[-1] + 1 :].min() == 1.0
    statuses = found.get("status", [])
    assert "UncertainLastUsableValue" in statuses
    assert statuses[-1] == "Good"  # back after the reconnection
    assert any("lost" in m for m in messages) and any("back" in m for m in messages)
    assert "Traceback" not in capfd.readouterr().err


def _cli(*args: str) -> subprocess.Popen:
    command = [sys.executable, "-m", "pncw_cosim", "twin", "cnc_cycle", *args]
    return subprocess.Popen(command, stderr=subprocess.PIPE, text=True, env=env())


def test_a_bad_link_at_start_is_one_line_and_exit_2(machine, fmu_dir, tmp_path):
    common = ["--no-serve", "--fmu-dir", str(fmu_dir)]
    cases = {
        "unreachable": (["--opcua", f"opc.tcp://127.0.0.1:{free_port()}"], "--opcua"),
        "no such node": (["--opcua", machine.url, "--position", "ns=2;s=Z.Nothing"], "--position"),
        "in Pa": (["--opcua", machine.url, "--position", node_id("pressure")], "--position"),
        # the server's state, an enumeration: no number of a quantity
        "of data type": (["--opcua", machine.url, "--velocity", "i=2259"], "--velocity"),
    }
    procs = {}
    for expected, (args, option) in cases.items():
        position = [] if "--position" in args else ["--position", node_id("position")]
        out = ["--out", str(tmp_path / expected.replace(" ", "_"))]
        procs[expected] = (_cli(*args, *position, *common, *out), option)
    for expected, (proc, option) in procs.items():
        err = proc.stderr.read()
        assert proc.wait(60) == 2, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and expected in lines[0] and option in lines[0], err
        assert "Traceback" not in err


def test_sigint_writes_the_run_and_a_stalled_process_counts_overruns(machine, fmu_dir, tmp_path):
    out = tmp_path / "twin"
    machine.idle()
    before = len(machine.passes)
    proc = _cli(
        "--opcua",
        machine.url,
        "--position",
        node_id("position"),
        "--pressure",
        node_id("pressure"),
        "--no-serve",
        "--duration",
        "30",
        "--out",
        str(out),
        "--fmu-dir",
        str(fmu_dir),
    )
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
    reader.start()
    try:
        deadline = time.time() + 60
        while len(machine.passes) <= before and time.time() < deadline:  # it has subscribed
            time.sleep(0.05)
        time.sleep(max(1.0, machine.passes[-1] + 1.0 - time.time()))  # its loop runs
        waiting = any("waiting until it is at rest" in m for m in lines)
        while waiting and time.time() < deadline:  # (a twin that joined a moving axis)
            if any("the rig starts there" in m for m in lines):
                time.sleep(0.5)  # its loop runs from that rest
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGSTOP)  # slowed on purpose: the wall clock goes on
        time.sleep(0.4)
        proc.send_signal(signal.SIGCONT)
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        status = proc.wait(60)
        reader.join(10)
        err = "".join(lines)
        assert status == 130, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert err.count("behind the machine") == 1 and "Traceback" not in err
    assert "interrupted by SIGINT" in err.strip().splitlines()[-1]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and "interrupted by SIGINT" in summary["reason"]
    timing = summary["twin"]["timing"]
    assert timing["overruns"] >= 1 and timing["worst_lag_s"] >= 0.3
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) > 100  # what it computed before the signal (a loaded machine runs late)


# --- the pieces, offline ------------------------------------------------------------------


def test_derived_acceleration_has_no_delay(cycle):
    """The centred differences of the 500 Hz samples against the drive's own reference: the
    best-fitting delay is below a base step (docs/twin.md)."""
    offline, _ = cycle
    t, signals = cycle_signals(offline)
    velocity = Samples()
    for time_, value in zip(t, signals["velocity"], strict=True):
        velocity.add(float(time_), float(value))
    grid = offline.t[(offline.t > 0.1) & (offline.t < CYCLE - 0.1)]
    derived = np.array([velocity.rate(x) for x in grid])
    exact = offline["drive.a_ref"]
    shifts = np.arange(-0.005, 0.0051, 0.0001)
    errors = [np.mean((derived - np.interp(grid - s, offline.t, exact)) ** 2) for s in shifts]
    assert abs(shifts[int(np.argmin(errors))]) < offline.scenario.base_step


def test_the_alarm_needs_the_threshold_for_the_hold_time():
    watch = ResidualWatch(0.001, threshold=5e3, hold=0.1, tau=0.0)
    for k in range(99):
        watch.update(k * 0.001, 320e3 - 6e3, 320e3)
    assert watch.raised_at is None
    watch.update(0.099, 320e3 + 4e3, 320e3)  # back within: the count starts again
    for k in range(100, 199):
        watch.update(k * 0.001, 320e3 + 6e3, 320e3)
    assert watch.raised_at is None
    watch.update(0.199, 320e3 + 6e3, 320e3)
    assert watch.raised_at == pytest.approx(0.199)


def test_unit_ids_are_the_unece_codes():
    assert unit_id("MTR") == 5067858 and code_of(unit_id("PAL")) == "PAL"


def test_security_settings_are_checked_before_connecting():
    from pncw_cosim.twin import TwinInputError
    from pncw_cosim.twin.link import Security, check_url, is_loopback

    with pytest.raises(TwinInputError, match="--certificate and --private-key"):
        Security(policy="Basic256Sha256").check()
    with pytest.raises(TwinInputError, match="--security Aes128: expected None or Basic256"):
        Security(policy="Aes128").check()
    with pytest.raises(TwinInputError, match="--mode Encrypt: expected Sign or SignAndEncrypt"):
        Security(mode="Encrypt").check()
    with pytest.raises(TwinInputError, match=r"--certificate c\.der: no such file"):
        Security(policy="Basic256Sha256", certificate="c.der", private_key="k.pem").check()
    with pytest.raises(TwinInputError, match=r"--opcua http://x: expected opc\.tcp://HOST"):
        check_url("http://x", "--opcua")
    assert is_loopback("opc.tcp://127.0.0.1:4840") and is_loopback("opc.tcp://localhost:1")
    assert not is_loopback("opc.tcp://192.0.2.1:4840")  # None there warns (docs/twin.md)


def test_basic256sha256_sign_and_encrypt_with_certificate_files(fmu_dir, tmp_path):
    """A machine's server that accepts Basic256Sha256 SignAndEncrypt only: followed with the
    twin's certificate files; with security None refused in one line."""
    from asyncua import Server, ua
    from asyncua.crypto.cert_gen import setup_self_signed_certificate
    from cryptography.x509.oid import ExtendedKeyUsageOID

    from pncw_cosim.twin import TwinInputError
    from pncw_cosim.twin.link import APPLICATION_URI, Link, Security

    url = f"opc.tcp://127.0.0.1:{free_port()}"
    link = Link()

    async def serve():
        for name, uri, use in (
            ("server", "urn:pncw-cosim:test-machine", ExtendedKeyUsageOID.SERVER_AUTH),
            ("twin", APPLICATION_URI, ExtendedKeyUsageOID.CLIENT_AUTH),
        ):
            key, cert = tmp_path / f"{name}.pem", tmp_path / f"{name}.der"
            await setup_self_signed_certificate(
                key, cert, uri, "localhost", [use], {"commonName": name}
            )
        server = Server()
        await server.init()
        server.set_endpoint(url)
        server.set_security_policy([ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt])
        await server.load_certificate(str(tmp_path / "server.der"))
        await server.load_private_key(str(tmp_path / "server.pem"))
        index = await server.register_namespace("urn:pncw-cosim:machine")
        await server.nodes.objects.add_variable(ua.NodeId("Z.Position", index), "Z", 0.19)
        await server.start()
        return server

    server = link.call(serve())
    try:
        secure = Security(
            policy="Basic256Sha256",
            mode="SignAndEncrypt",
            certificate=str(tmp_path / "twin.der"),
            private_key=str(tmp_path / "twin.pem"),
        )
        options = dict(opcua=url, position=node_id("position"), serve=None, fmu_dir=fmu_dir)
        twin = run_twin("cnc_cycle", duration=0.1, security=secure, **options)
        assert twin.result["drive.z_ref"][-1] == pytest.approx(0.19)
        with pytest.raises(TwinInputError, match=r"refused the connection .* --security None"):
            run_twin("cnc_cycle", duration=0.1, **options)
    finally:
        link.call(server.stop())
        link.close()
