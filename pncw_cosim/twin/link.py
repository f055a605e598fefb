"""The OPC UA side of the twin, on an asyncio loop of its own thread (:class:`Link`): the
client that follows the machine (checks at start, subscription, reconnection with backoff);
the server that publishes the predictions is :mod:`.server`.

The stepping loop runs in the main thread; it reads the samples this thread appends and
hands its values over with :meth:`Link.submit`, never waiting for the network.
"""

from __future__ import annotations

import asyncio
import calendar
import collections
import concurrent.futures
import contextlib
import datetime
import ipaddress
import logging
import math
import threading
import time
from dataclasses import dataclass
from urllib.parse import urlparse

from ..components.base import ACCELERATION_RANGE, POSITION_RANGE, PRESSURE_RANGE, VELOCITY_RANGE
from ..files import cut as _cut
from ..master import STOP
from .checks import check_node_id, check_security_files
from .errors import TwinInputError
from .signals import Samples
from .units import ACCEPTED, SI_UNIT, code_of

#: how long a request to the machine's server may take at start [s]
TIMEOUT = 3.0
#: asyncua's liveness probe: every WATCHDOG [s] a read of the server's state, which must
#: answer within WATCHDOG; shorter, a loaded machine's slow event loop reads as a loss
WATCHDOG = 2.0
#: the subscription's publishing interval [ms] and each monitored item's queue (a 500 Hz
#: signal fills 5 entries per interval; the rest absorbs a stalled publish)
PUBLISHING_MS, QUEUE = 10.0, 1000
#: reconnection backoff: first wait, factor, longest wait [s]
BACKOFF = (0.25, 2.0, 4.0)
#: how many losses of the link are said (each lost and back); later ones only counted
SAID_LOSSES = 3
#: numeric OPC UA data types a machine's signal may have (Double, Float)
NUMERIC = {11: "Double", 10: "Float"}
#: the twin's application URI as an OPC UA client (its certificate's subjectAltName URI)
APPLICATION_URI = "urn:pncw-cosim:twin"
#: the range [SI] of each signal's samples: the drive's declared input ranges, the plant's
#: pressure range (a sample beyond is rejected)
RANGES = {
    "position": POSITION_RANGE,
    "velocity": VELOCITY_RANGE,
    "acceleration": ACCELERATION_RANGE,
    "pressure": PRESSURE_RANGE,
}
#: how often a start-up call checks for a stop request [s]
NAP = 0.1
#: the server clock node (Server_ServerStatus_CurrentTime)
CURRENT_TIME = 2258
#: a CurrentTime that lags the samples' stamps (servers update it once a second): corrected
#: when each of this many samples in a row leads it by LEAD_MIN to LEAD_MAX [s] (see
#: _Handler._clock_behind); a correction of LEAD_SAID or more is said
LEAD_SAMPLES, LEAD_MIN, LEAD_MAX, LEAD_SAID = 32, 0.02, 60.0, 1.0
#: the largest offset of the machine's clock from ours the twin accepts [s]
MAX_OFFSET = 86400.0


def cut(text: str) -> str:
    return _cut(text, 120)


for _name in ("asyncua", "asyncio"):  # their warnings and tracebacks are ours to say, once
    logging.getLogger(_name).setLevel(logging.CRITICAL)


def epoch(stamp: datetime.datetime | None) -> float | None:
    """Seconds since 1970 of an OPC UA timestamp (naive ones are UTC)."""
    if stamp is None:
        return None
    if stamp.tzinfo is None:
        return calendar.timegm(stamp.timetuple()) + stamp.microsecond * 1e-6
    return stamp.timestamp()


def stamp_of(seconds: float) -> datetime.datetime:
    return datetime.datetime.fromtimestamp(seconds, datetime.UTC)


def check_url(url: str, option: str) -> str:
    """opc.tcp://HOST:PORT, else TwinInputError."""
    parsed = urlparse(url)
    if parsed.scheme != "opc.tcp" or not parsed.hostname:
        raise TwinInputError(f"{option} {cut(url)}: expected opc.tcp://HOST:PORT")
    try:
        port = parsed.port
    except ValueError:
        port = None
    if not port:  # none, no number, out of range or 0
        raise TwinInputError(f"{option} {cut(url)}: expected opc.tcp://HOST:PORT, PORT 1..65535")
    return url


def is_loopback(url: str) -> bool:
    host = urlparse(url).hostname or ""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass
class Security:
    """The client's OPC UA security: policy None or Basic256Sha256 (mode Sign or
    SignAndEncrypt, with the client's certificate and private key files, optionally the
    server's certificate), and a user name and password (else anonymous)."""

    policy: str = "None"
    mode: str = "SignAndEncrypt"
    certificate: str | None = None
    private_key: str | None = None
    server_certificate: str | None = None
    user: str | None = None
    password: str | None = None

    def check(self) -> None:
        if self.policy not in ("None", "Basic256Sha256"):
            raise TwinInputError(f"--security {cut(self.policy)}: expected None or Basic256Sha256")
        if self.mode not in ("Sign", "SignAndEncrypt"):
            raise TwinInputError(f"--mode {cut(self.mode)}: expected Sign or SignAndEncrypt")
        if self.policy != "None" and not (self.certificate and self.private_key):
            raise TwinInputError(
                f"--security {self.policy}: expected --certificate and --private-key files"
            )
        if self.policy != "None":
            check_security_files(self.certificate, self.private_key, self.server_certificate)

    async def apply(self, client) -> None:
        from asyncua import ua
        from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256

        if self.user is not None:
            client.set_user(self.user)
            client.set_password(self.password or "")
        if self.policy == "None":
            return
        mode = getattr(ua.MessageSecurityMode, self.mode)
        await client.set_security(
            SecurityPolicyBasic256Sha256,
            self.certificate,
            self.private_key,
            server_certificate=self.server_certificate,
            mode=mode,
        )


class _Handler:
    """Data changes to samples, on the machine's clock; the first rejected sample of each
    signal and reason said once (the rest counted by the samples)."""

    def __init__(self, signals: dict, offset, said: set, say, correct=None):
        # nodeid -> (quantity, Samples); offset() [s]; said: (quantity, reason) already said;
        # correct(lead): the machine's clock found behind its own samples by lead [s]
        self.signals, self.offset, self.said, self.say = signals, offset, said, say
        self.correct = correct
        self.leads: collections.deque = collections.deque(maxlen=LEAD_SAMPLES)

    def datachange_notification(self, node, val, data) -> None:
        value = data.monitored_item.Value
        signal = self.signals.get(node.nodeid)
        if signal is None or value is None or not value.StatusCode.is_good():
            return
        quantity, samples = signal
        now = time.time() + self.offset()
        try:
            at = epoch(value.SourceTimestamp) or epoch(value.ServerTimestamp)
        except (OverflowError, ValueError, OSError):
            at = math.nan
        if at is not None and math.isfinite(at) and self.correct is not None:
            now += self._clock_behind(at - now)
        reason = samples.add(now if at is None else at, val, now)
        if reason is not None and (quantity, reason) not in self.said:
            self.said.add((quantity, reason))
            self.say(
                f"{quantity} sample rejected ({reason}; expected a finite number in "
                f"[{samples.low / samples.scale:g}, {samples.high / samples.scale:g}] stamped "
                "near the machine's clock): the last usable value held, outputs Uncertain, "
                "rejections counted"
            )

    def _clock_behind(self, lead: float) -> float:
        """The correction [s] of a machine clock read from a CurrentTime that lags (servers
        update it once a second, a loaded one later): when each of the last LEAD_SAMPLES
        samples is stamped at least LEAD_MIN ahead of it (at most LEAD_MAX: a clock hours
        off stays refused), the clock moves by the smallest lead; one sample stamped
        ahead alone moves nothing."""
        self.leads.append(lead)
        smallest = min(self.leads)
        if len(self.leads) < LEAD_SAMPLES or not LEAD_MIN <= smallest <= LEAD_MAX:
            return 0.0
        self.leads.clear()
        self.correct(smallest)
        return smallest

    def status_change_notification(self, status) -> None:
        pass


class Machine:
    """The machine's OPC UA server as the twin follows it."""

    def __init__(self, url: str, nodes: dict[str, tuple[str, str]], security: Security, say):
        # nodes: quantity -> (option, node id text)
        self.url, self.nodes, self.security, self.say = url, nodes, security, say
        self.samples = {quantity: Samples(1.0, *RANGES[quantity]) for quantity in nodes}
        self.said: set = set()  # (quantity, reason) of rejected samples said
        self.connected = False
        self.offset = 0.0  # machine clock minus ours [s]
        self.clock_corrections, self.clock_said = 0, False
        self.losses, self.reconnections = 0, 0
        self._client = None
        self._stopping = False

    def clock(self) -> float:
        """Now on the machine's clock [s since 1970]."""
        return time.time() + self.offset

    def _behind(self, lead: float) -> None:
        self.offset += lead
        self.clock_corrections += 1
        if lead >= LEAD_SAID and not self.clock_said:
            self.clock_said = True
            self.say(
                f"the machine's clock read {lead:.3f} s behind its samples' stamps: the twin "
                "follows the samples' clock"
            )

    async def open(self) -> None:
        """Connect, check every node, read the machine's clock: TwinInputError (one line)
        for whatever is wrong at start."""
        client = await self._connect(first=True)
        try:
            resolved = await self._check(client)
        except BaseException:
            await quietly(client.disconnect())
            raise
        self._client, self._resolved = client, resolved

    async def _check(self, client) -> dict:
        """The nodes checked and the clock read; any failure but ours a line naming
        --opcua (a server that drops the link or answers nonsense mid-check)."""
        try:
            resolved = {}
            for quantity, (option, text) in self.nodes.items():
                resolved[quantity] = await self._check_node(client, quantity, option, text)
            await self._read_clock(client)
        except (TwinInputError, asyncio.CancelledError):
            raise
        except Exception as exc:
            reason = cut(str(exc) or type(exc).__name__)
            raise TwinInputError(
                f"--opcua {cut(self.url)}: failed during the start checks ({reason}); "
                "expected an OPC UA server that answers reads"
            ) from None
        return resolved

    async def subscribe(self) -> None:
        """Subscribe to the checked nodes: the samples start to arrive."""
        try:
            await self._subscribe(self._client, self._resolved)
        except Exception as exc:
            reason = cut(str(exc) or type(exc).__name__)
            raise TwinInputError(
                f"--opcua {cut(self.url)}: refused the subscription ({reason}); expected a "
                "server with subscriptions"
            ) from None
        self.connected = True

    async def _connect(self, first: bool):
        from asyncua import Client

        client = Client(self.url, timeout=TIMEOUT, watchdog_intervall=WATCHDOG)
        client.name = client.description = "pncw-cosim twin"
        client.application_uri = APPLICATION_URI  # the URI its certificate names
        try:
            await self.security.apply(client)
            await asyncio.wait_for(client.connect(), TIMEOUT)
        except Exception as exc:
            await quietly(client.disconnect())
            if not first:
                raise
            reason = cut(str(exc) or type(exc).__name__)
            if isinstance(exc, TwinInputError):
                raise
            if isinstance(exc, (OSError, asyncio.TimeoutError)):
                raise TwinInputError(
                    f"--opcua {cut(self.url)}: unreachable ({reason}); "
                    "expected a running OPC UA server"
                ) from None
            security = f"--security {self.security.policy}"
            if self.security.policy != "None":
                security += f" --mode {self.security.mode}"
            if self.security.user:
                security += f" and the user {cut(self.security.user)}"
            raise TwinInputError(
                f"--opcua {cut(self.url)}: refused the connection ({reason}); expected a "
                f"server that accepts {security}"
            ) from None
        return client

    async def _check_node(self, client, quantity: str, option: str, text: str):
        from asyncua import ua

        node = client.get_node(check_node_id(option, text))
        what = f"the variable of the machine's {quantity}"
        try:
            node_class = await node.read_node_class()
        except ua.UaStatusCodeError as exc:
            name = type(exc).__name__
            raise TwinInputError(
                f"{option} {cut(text)}: no such node on {cut(self.url)} ({name}); expected {what}"
            ) from None
        if node_class != ua.NodeClass.Variable:
            raise TwinInputError(f"{option} {cut(text)}: a {node_class.name} node; expected {what}")
        try:
            data_type = await node.read_data_type()
        except ua.UaStatusCodeError as exc:
            raise TwinInputError(
                f"--opcua {cut(self.url)}: the data type of {option} {cut(text)} unreadable "
                f"({type(exc).__name__}); expected {what} as Double or Float"
            ) from None
        if data_type.NamespaceIndex != 0 or data_type.Identifier not in NUMERIC:
            raise TwinInputError(
                f"{option} {cut(text)}: of data type {cut(data_type.to_string())}; expected "
                f"{what} as Double or Float"
            )
        self.samples[quantity].scale = await self._unit_scale(node, quantity, option, text)
        return node

    async def _unit_scale(self, node, quantity: str, option: str, text: str) -> float:
        """The factor to SI of the node's EngineeringUnits (SI when it has none)."""
        from asyncua import ua

        try:
            units = await (await node.get_child("0:EngineeringUnits")).read_value()
        except ua.UaStatusCodeError:
            return 1.0
        code = code_of(getattr(units, "UnitId", 0) or 0)
        accepted = ACCEPTED[quantity]
        if code not in accepted:
            shown = getattr(getattr(units, "DisplayName", None), "Text", None) or code
            names = ", ".join(accepted)
            raise TwinInputError(
                f"{option} {cut(text)}: in {cut(str(shown))}; expected the {quantity} in "
                f"{SI_UNIT[quantity]} (UNECE codes {names})"
            )
        return accepted[code]

    async def _read_clock(self, client) -> None:
        """The machine clock's offset from ours, from its server's CurrentTime (half the
        round trip taken off)."""
        from asyncua import ua

        expected = "expected its Server_ServerStatus_CurrentTime (i=2258) as a DateTime"
        before = time.time()
        try:
            value = await client.get_node(CURRENT_TIME).read_value()
        except ua.UaStatusCodeError as exc:
            raise TwinInputError(
                f"--opcua {cut(self.url)}: its clock unreadable ({type(exc).__name__}); {expected}"
            ) from None
        after = time.time()
        if not isinstance(value, datetime.datetime):
            raise TwinInputError(
                f"--opcua {cut(self.url)}: its clock is a {cut(type(value).__name__)}; {expected}"
            )
        offset = epoch(value) - (before + after) / 2
        if not abs(offset) <= MAX_OFFSET:
            raise TwinInputError(
                f"--opcua {cut(self.url)}: its clock reads {cut(str(value))}, {offset:+.0f} s "
                f"from this machine's; expected the two within {MAX_OFFSET:g} s"
            )
        self.offset = offset

    async def _subscribe(self, client, resolved: dict) -> None:
        signals = {node.nodeid: (q, self.samples[q]) for q, node in resolved.items()}
        handler = _Handler(signals, lambda: self.offset, self.said, self.say, self._behind)
        subscription = await client.create_subscription(PUBLISHING_MS, handler)
        await subscription.subscribe_data_change(
            list(resolved.values()), queuesize=QUEUE, sampling_interval=0.0
        )
        lost = asyncio.Event()

        async def on_loss(exc) -> None:
            lost.set()

        client.connection_lost_callback = on_loss
        self._lost = lost

    async def follow(self) -> None:
        """Wait for the link to drop; then reconnect with backoff, subscribe again, go on."""
        while not self._stopping:
            await self._lost.wait()
            if self._stopping:
                return
            self.connected = False
            self.losses += 1
            telling = self.losses <= SAID_LOSSES
            if telling:
                more = " (further losses counted, not said)" if self.losses == SAID_LOSSES else ""
                self.say(
                    f"link to {cut(self.url)} lost: inputs held, outputs Uncertain; "
                    f"reconnecting{more}"
                )
            await quietly(self._client.disconnect())
            await self._reconnect(telling)

    async def _reconnect(self, telling: bool) -> None:
        """Connect with backoff until the nodes and the clock check again (a machine
        restarted with other data types, units or clock is not followed blindly)."""
        delay, refused = BACKOFF[0], set()
        while not self._stopping:
            await asyncio.sleep(delay)
            client = None
            try:
                client = await self._connect(first=False)
                nodes = await self._check(client)
                await self._subscribe(client, nodes)
            except Exception as exc:
                if client is not None:
                    await quietly(client.disconnect())
                if isinstance(exc, TwinInputError) and str(exc) not in refused:
                    refused.add(str(exc))
                    self.say(f"after a reconnection: {exc}; retrying")
                delay = min(delay * BACKOFF[1], BACKOFF[2])
                continue
            self._client, self._resolved = client, nodes
            self.connected = True
            self.reconnections += 1
            if telling:
                self.say(f"link to {cut(self.url)} back: following the machine again")
            return

    async def close(self) -> None:
        self._stopping = True
        if hasattr(self, "_lost"):
            self._lost.set()
        if self._client is not None:
            await quietly(self._client.disconnect())


async def quietly(awaitable) -> None:
    with contextlib.suppress(Exception):
        await asyncio.wait_for(awaitable, 2.0)


class Link:
    """An asyncio loop in a daemon thread; coroutines run there from the main thread."""

    def __init__(self):
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()

    def call(self, coroutine, timeout: float = 30.0, interruptible: bool = False):
        """Run coroutine on the link's loop and wait for its result; interruptible: a stop
        requested by a signal meanwhile cancels it and raises Interrupted at once."""
        future = asyncio.run_coroutine_threadsafe(coroutine, self.loop)
        if not interruptible:
            return future.result(timeout)
        deadline = time.monotonic() + timeout
        while True:
            try:
                return future.result(max(0.0, min(NAP, deadline - time.monotonic())))
            except concurrent.futures.TimeoutError:
                if STOP.signal is not None or time.monotonic() >= deadline:
                    future.cancel()
                    STOP.check()
                    raise

    def submit(self, coroutine):
        return asyncio.run_coroutine_threadsafe(coroutine, self.loop)

    def close(self) -> None:
        async def cancel_all() -> None:
            tasks = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)

        with contextlib.suppress(Exception):
            self.call(cancel_all(), 5.0)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(5.0)
