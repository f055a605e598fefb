"""The twin against a hostile machine and hostile options: every refusal one line before
connecting, every bad sample rejected and counted without ending the run."""

from __future__ import annotations

import datetime
import math
import time

import pytest

pytest.importorskip("asyncua")

from pncw_cosim.files import cut
from pncw_cosim.twin.checks import (
    MAX_DURATION,
    check_alarm,
    check_duration,
    check_node_id,
    check_security_files,
)
from pncw_cosim.twin.errors import TwinInputError
from pncw_cosim.twin.link import check_url
from pncw_cosim.twin.signals import FUTURE, Latencies, ResidualWatch, Samples


def test_cut_escapes_every_control_character_and_keeps_r_n():
    assert cut("a\rb\nc", 50) == "a\\rb\\nc"
    assert cut("red \x1b[31m bell \x07 c1 \x9b del \x7f", 80) == (
        "red \\x1b[31m bell \\x07 c1 \\x9b del \\x7f"
    )
    assert cut("é ü 日本", 50) == "é ü 日本"  # printable non-ASCII kept
    long = cut("\x1b" * 200_000, 120)
    assert len(long) <= 120 and "\x1b" not in long


@pytest.mark.parametrize("duration", [math.inf, -math.inf, math.nan, 0.0, -1.0, 1e9, 86400.0])
def test_a_duration_not_finite_or_beyond_the_maximum_is_one_line(duration):
    with pytest.raises(TwinInputError, match=r"^--duration .*expected a positive number"):
        check_duration(duration)
    assert check_duration(MAX_DURATION) == MAX_DURATION


@pytest.mark.parametrize(
    "threshold, hold, tau, option",
    [
        (5e3, 0.1, -0.001, "--tau"),
        (5e3, 0.1, math.nan, "--tau"),
        (math.nan, 0.1, 0.05, "--threshold"),
        (-5e3, 0.1, 0.05, "--threshold"),
        (0.0, 0.1, 0.05, "--threshold"),
        (5e3, -1.0, 0.05, "--hold"),
        (5e3, math.inf, 0.05, "--hold"),
    ],
)
def test_alarm_options_are_checked(threshold, hold, tau, option):
    with pytest.raises(TwinInputError, match=f"^{option} "):
        check_alarm(threshold, hold, tau)
    check_alarm(5e3, 0.0, 0.0)


@pytest.mark.parametrize("text", ["i=-1", "ns=99999999999;s=x", "i=99999999999", "ns=-1;i=1"])
def test_node_ids_out_of_range_are_one_line(text):
    with pytest.raises(TwinInputError, match=r"^--position .*: out of range; expected"):
        check_node_id("--position", text)
    assert check_node_id("--position", "ns=65535;i=4294967295").NamespaceIndex == 65535


@pytest.mark.parametrize("url", ["opc.tcp://127.0.0.1", "opc.tcp://127.0.0.1:0", "opc.tcp://h:x"])
def test_a_url_without_a_port_is_refused(url):
    with pytest.raises(TwinInputError, match=r"^--serve .*expected opc.tcp://HOST:PORT"):
        check_url(url, "--serve")


def test_security_files_are_read_and_matched_before_connecting(tmp_path):
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import rsa
    from cryptography.x509.oid import NameOID

    def pair(name: str):
        key = rsa.generate_private_key(public_exponent=65537, key_size=1024)
        subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "twin")])
        now = datetime.datetime.now(datetime.UTC)
        certificate = (
            x509.CertificateBuilder()
            .subject_name(subject)
            .issuer_name(subject)
            .public_key(key.public_key())
            .serial_number(1)
            .not_valid_before(now)
            .not_valid_after(now + datetime.timedelta(days=1))
            .sign(key, hashes.SHA256())
        )
        cert = tmp_path / f"{name}.der"
        cert.write_bytes(certificate.public_bytes(serialization.Encoding.DER))
        pem = tmp_path / f"{name}.pem"
        pem.write_bytes(
            key.private_bytes(
                serialization.Encoding.PEM,
                serialization.PrivateFormat.PKCS8,
                serialization.NoEncryption(),
            )
        )
        return str(cert), str(pem)

    cert, key = pair("a")
    other_cert, other_key = pair("b")
    check_security_files(cert, key, other_cert)
    missing = str(tmp_path / "missing.der")
    with pytest.raises(TwinInputError, match=r"^--certificate .*missing.der: no such file"):
        check_security_files(missing, key, None)
    with pytest.raises(TwinInputError, match=r"^--certificate .*: not a readable certificate"):
        check_security_files(key, key, None)
    with pytest.raises(TwinInputError, match=r"^--private-key .*: not a readable private key"):
        check_security_files(cert, cert, None)
    with pytest.raises(TwinInputError, match=r"^--private-key .*: not the key of --certificate"):
        check_security_files(cert, other_key, None)
    with pytest.raises(TwinInputError, match=r"^--server-certificate .*: not a readable"):
        check_security_files(cert, key, key)


def test_bad_samples_are_rejected_counted_and_the_last_usable_value_held():
    samples = Samples(1.0, -0.05, 0.25)
    now = 1e9
    assert samples.add(now, 0.1, now) is None and samples.good
    for value, reason in (
        (math.nan, "not finite"),
        (math.inf, "not finite"),
        (10**400, "not finite"),
        (1e308, "out of range"),
        ("0.1", "not a number"),
        (True, "not a number"),
        (None, "not a number"),
    ):
        assert samples.add(now + 0.001, value, now) == reason
        assert not samples.good
    assert samples.at(now + 0.001) == 0.1  # held
    assert samples.add(now + 0.002, 0.2, now) is None and samples.good
    assert samples.add(now + 0.001, 0.15, now) == "older than the newest"
    assert samples.rejected == {
        "not finite": 3,
        "out of range": 1,
        "not a number": 3,
        "older than the newest": 1,
    }


def test_one_sample_stamped_far_ahead_does_not_freeze_the_input():
    samples = Samples()
    now = 1e9
    samples.add(now, 0.1, now)
    far = samples.add(now + 3000 * 86400, 0.2, now)
    assert far == "stamped ahead of the machine's clock"
    assert samples.add(now + FUTURE + 0.1, 0.2, now) == far
    assert samples.add(now - 3600, 0.2, now) == "older than the newest"
    assert samples.add(now + 0.01, 0.3, now + 0.01) is None  # later samples still taken
    assert samples.newest == now + 0.01 and samples.at(now + 0.01) == 0.3


def test_only_rejected_samples_for_a_while_is_stale():
    samples = Samples()
    samples.add(1e9, 0.1, 1e9)
    samples.add(1e9 + 1, math.nan, 1e9)
    assert not samples.stale()
    samples.rejected_since = time.monotonic() - 2.0  # as if two seconds of rejections
    assert samples.stale() and not samples.good
    samples.add(1e9 + 2, 0.1, 1e9 + 2)
    assert not samples.stale() and samples.good


def test_an_unusable_pressure_is_known_to_the_watch():
    watch = ResidualWatch(1e-3)
    watch.update(0.0, math.nan, 2e5)
    assert not watch.measured_ok and watch.blind == 1
    watch.update(1e-3, 2e5, 2e5)
    assert watch.measured_ok


def test_latencies_take_fixed_memory_and_give_percentiles_within_one_percent():
    latencies = Latencies()
    bins = len(latencies.counts)
    for i in range(1, 100_001):
        latencies.add(i * 1e-6)  # 1 us .. 100 ms, uniform
    latencies.add(-1.0)  # clocks apart: counted in the first bin
    latencies.add(math.nan)
    assert len(latencies.counts) == bins and latencies.count == 100_002
    assert latencies.percentile(0.5) == pytest.approx(0.05, rel=0.011)
    assert latencies.percentile(0.99) == pytest.approx(0.099, rel=0.011)
    assert math.isnan(Latencies().percentile(0.5))


def test_nan_and_out_of_range_samples_mid_run_and_a_nan_pressure_keep_the_run(fmu_dir, tmp_path):
    """End to end against a machine playing a NaN and a 1e308 position mid-pass and no
    usable pressure at all: the run ends normally, each problem said once, counted."""
    import json

    import numpy as np
    from test_twin import Machine, _cli

    from pncw_cosim.twin.playback import LEAD, node_id

    t = np.arange(0.0, 1.2, 0.002)
    position = 0.1 + 0.01 * np.sin(t)
    position[300], position[400] = np.nan, 1e308  # 0.6 s, 0.8 s into the pass
    data = tmp_path / "hostile.npz"
    np.savez(data, t=t, position=position, pressure=np.full(len(t), np.nan))
    machine = Machine(data)
    out = tmp_path / "twin"
    try:
        proc = _cli(
            "--opcua", machine.url, "--position", node_id("position"),
            "--pressure", node_id("pressure"), "--no-serve", "--duration", str(LEAD + 2.5),
            "--out", str(out), "--fmu-dir", str(fmu_dir),
        )  # fmt: skip
        err = proc.stderr.read()
        assert proc.wait(60) == 0, err
    finally:
        machine.close()
    assert "Traceback" not in err
    assert err.count("position sample rejected (not finite") == 1, err
    assert err.count("position sample rejected (out of range") == 1, err
    assert err.count("no usable measured pressure") == 1, err
    link = json.loads((out / "summary.json").read_text())["twin"]["link"]
    assert link["rejected_samples"]["position"] == {"not finite": 1, "out of range": 1}
    assert link["steps_without_usable_pressure"] > 500


def test_sigint_while_connecting_to_a_silent_server_stops_at_once(fmu_dir, tmp_path):
    """A server that accepts the TCP connection and never answers: SIGINT during the
    connection ends the twin interrupted (130), not after the connection's timeout (2)."""
    import signal
    import socket

    from test_twin import _cli

    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(1)
        url = f"opc.tcp://127.0.0.1:{silent.getsockname()[1]}"
        proc = _cli(
            "--opcua", url, "--position", "ns=2;s=Z.Position", "--no-serve",
            "--out", str(tmp_path / "twin"), "--fmu-dir", str(fmu_dir),
        )  # fmt: skip
        try:
            silent.settimeout(60)
            connection, _ = silent.accept()  # the twin is connecting now
            proc.send_signal(signal.SIGINT)
            err = proc.stderr.read()
            assert proc.wait(60) == 130, err
            connection.close()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert "Traceback" not in err and "unreachable" not in err


def test_no_usable_position_at_start_is_one_line_naming_it(monkeypatch):
    from types import SimpleNamespace

    from pncw_cosim.twin import run as twin_run

    samples = Samples(1.0, -0.05, 0.25)
    samples.add(1e9, math.nan, 1e9)
    monkeypatch.setattr(twin_run, "FIRST_SAMPLE_WAIT", 0.05)
    machine = SimpleNamespace(samples={"position": samples})
    with pytest.raises(TwinInputError, match=r"^--position ns=2;s=Z: no usable sample .*1 not fin"):
        twin_run._first_position(machine, "ns=2;s=Z")
    samples.add(1e9 + 1, 0.1, 1e9)
    twin_run._first_position(machine, "ns=2;s=Z")  # one usable: the rig can start


def test_the_twins_server_refuses_a_taken_port_in_one_line():
    import socket

    from pncw_cosim.twin.link import Link
    from pncw_cosim.twin.server import Published, TwinServer

    link = Link()
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        url = f"opc.tcp://127.0.0.1:{taken.getsockname()[1]}"
        server = TwinServer(url, "rig", [Published("MotorForce", "N", "force")])
        try:
            with pytest.raises(TwinInputError, match=r"^--serve .*: cannot listen"):
                link.call(server.start())
        finally:
            link.close()


class _Value:
    """A data change's DataValue as asyncua hands it over."""

    def __init__(self, stamp: float):
        from asyncua import ua

        self.StatusCode = ua.StatusCode()
        self.SourceTimestamp = datetime.datetime.fromtimestamp(stamp, datetime.UTC)
        self.ServerTimestamp = None


def _feed(lead: float, n: int, hostile_at: int | None = None):
    """n position samples stamped lead [s] ahead of a machine clock read as ours, one of
    them (hostile_at) a year ahead: the samples, the clock corrections said."""
    from types import SimpleNamespace

    from pncw_cosim.twin.link import _Handler
    from pncw_cosim.twin.signals import Samples

    samples, said, offset = Samples(1.0, -0.05, 0.25), [], [0.0]

    def correct(by):
        offset[0] += by
        said.append(by)

    handler = _Handler({"z": ("position", samples)}, lambda: offset[0], set(), print, correct)
    for k in range(n):
        stamp = time.time() + lead + (3.15e7 if k == hostile_at else 0.0)
        data = SimpleNamespace(monitored_item=SimpleNamespace(Value=_Value(stamp)))
        handler.datachange_notification(SimpleNamespace(nodeid="z"), 0.1, data)
    return samples, said


def test_a_machine_clock_lagging_its_samples_is_corrected_by_the_samples():
    samples, said = _feed(lead=5.0, n=100)  # CurrentTime read 5 s stale (a loaded server)
    assert len(said) == 1 and 4.9 < said[0] < 5.1
    assert samples.good and samples.rejected.get("stamped ahead of the machine's clock") == 31


def test_one_sample_a_year_ahead_or_a_clock_an_hour_off_moves_no_clock():
    samples, said = _feed(lead=0.0, n=100, hostile_at=50)
    assert said == [] and samples.rejected == {"stamped ahead of the machine's clock": 1}
    samples, said = _feed(lead=3600.0, n=100)  # beyond LEAD_MAX: refused, not followed
    assert said == [] and samples.rejected["stamped ahead of the machine's clock"] == 100
