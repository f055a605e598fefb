"""A stand-in machine: an OPC UA server playing a recorded cycle in real time, as a machine
tool's control publishes its Z axis (the test suite's, the benchmark's and the docs' server).

``python -m pncw_cosim.twin.playback [--serve URL] [--repeat] [--leak [ONSET_S]]`` runs the
drilling cycle offline (``pncw-cosim run cnc_cycle``) and plays its drive reference
(position, velocity) and its chamber pressure (with ``--leak``: a leak's) as the machine's,
each sample stamped with the machine time it belongs to. A pass starts LEAD seconds after a
client subscribes.

Nodes (namespace ``urn:pncw-cosim:machine``, index 2 on a fresh server): ``Z.Position`` [m],
``Z.Velocity`` [m/s], ``Z.Acceleration`` [m/s2], ``Counterweight.Pressure`` [Pa], Double,
each with EngineeringUnits.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import math
import sys
import time

import numpy as np

from .link import Link, stamp_of
from .units import ACCEPTED, SI_UNIT, UNECE_URI, unit_id

NAMESPACE = "urn:pncw-cosim:machine"
NODE_NAMES = {
    "position": "Z.Position",
    "velocity": "Z.Velocity",
    "acceleration": "Z.Acceleration",
    "pressure": "Counterweight.Pressure",
}
#: quantity -> node name, unit code, display name: each in its SI unit (the code the twin
#: accepts with factor 1)
SIGNALS = {
    q: (name, next(c for c, f in ACCEPTED[q].items() if f == 1.0), SI_UNIT[q])
    for q, name in NODE_NAMES.items()
}
#: seconds from the first subscription to the start of a pass
LEAD = 2.0
#: a pass starts on a whole multiple of TICK [s] of the machine's clock
TICK = 0.01
#: the machine's sample period [s]
PERIOD = 0.002


def node_id(quantity: str, index: int = 2) -> str:
    return f"ns={index};s={SIGNALS[quantity][0]}"


class Playback:
    """Plays ``signals`` ({quantity: values at t}) from time 0 of ``t`` [s] at the wall
    clock's pace, from LEAD after a client subscribes (or from :meth:`start_pass`)."""

    def __init__(self, url: str, t, signals: dict, repeat: bool = False, lead: float = LEAD):
        self.url, self.t = url, np.asarray(t, dtype=float)
        self.signals = {q: np.asarray(v, dtype=float) for q, v in signals.items()}
        self.repeat, self.lead = repeat, lead
        self.pass_start: float | None = None  # epoch of the current pass's t = 0
        self.passes: list[float] = []
        self.server, self.serving = None, False
        self.link = Link()
        self._task = None
        self.on_pass = None  # called with each pass's start
        self._seen: set = set()

    # --- the server, which may be stopped and started again (a machine going away) ----
    def start(self) -> None:
        self.link.call(self._start_server())
        if self._task is None:
            self._task = self.link.submit(self._play())

    def stop_server(self) -> None:
        self.link.call(self._stop_server())

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.link.call(self._stop_server(), 10.0)
        self.link.close()

    def start_pass(self, at: float | None = None) -> float:
        """Start a pass at the first tick from epoch at (default: now + lead); returns it."""
        at = at if at is not None else time.time() + self.lead
        self.pass_start = math.ceil(at / TICK) * TICK
        self.passes.append(self.pass_start)
        if self.on_pass is not None:
            self.on_pass(self.pass_start)
        return self.pass_start

    async def _start_server(self) -> None:
        from asyncua import Server, ua

        if self.server is not None:  # started again after a stop: the same address space
            await self.server.start()
            self.serving = True
            return

        server = Server()
        await server.init()
        server.set_endpoint(self.url)
        server.set_server_name("pncw-cosim playback machine")
        server.set_security_policy([ua.SecurityPolicyType.NoSecurity])
        self.index = await server.register_namespace(NAMESPACE)
        self.nodes = {}
        for quantity in self.signals:
            name, code, shown = SIGNALS[quantity]
            node = await server.nodes.objects.add_variable(
                ua.NodeId(name, self.index), name, float(self.signals[quantity][0])
            )
            units = ua.EUInformation(
                NamespaceUri=UNECE_URI, UnitId=unit_id(code), DisplayName=ua.LocalizedText(shown)
            )
            await node.add_property(
                ua.NodeId(f"{name}.EngineeringUnits", self.index),
                ua.QualifiedName("EngineeringUnits", 0),
                units,
            )
            self.nodes[quantity] = node
        await server.start()
        self.server, self.serving = server, True

    async def _stop_server(self) -> None:
        if self.serving:
            self.serving = False
            await self.server.stop()

    def _new_subscription(self) -> bool:
        """Whether a client has subscribed since the last look (a new follower)."""
        server = self.server
        if not self.serving:
            return False
        ids = set(server.iserver.subscription_service.subscriptions)
        new, self._seen = bool(ids - self._seen), self._seen | ids
        return new

    async def _play(self) -> None:
        """Write every due sample with its machine time as source timestamp."""
        from asyncua import ua

        written = 0
        duration = float(self.t[-1])
        while True:
            await asyncio.sleep(PERIOD / 2)
            # looked at during a pass too: a follower's subscription made again during a pass
            # (a reconnection) is no new follower after it
            new = self._new_subscription()
            if self.pass_start is None:
                if new:
                    self.start_pass()
                continue
            due = np.searchsorted(self.t, time.time() - self.pass_start, side="right")
            if self.serving:  # samples while the server is away are lost
                for i in range(written, due):
                    stamp = stamp_of(self.pass_start + self.t[i])
                    for quantity, node in self.nodes.items():
                        value = ua.DataValue(
                            ua.Variant(float(self.signals[quantity][i]), ua.VariantType.Double),
                            SourceTimestamp=stamp,
                            ServerTimestamp=stamp,
                        )
                        await self.server.write_attribute_value(node.nodeid, value)
            written = max(written, due)
            if written >= len(self.t) and time.time() - self.pass_start > duration:
                written = 0
                self.pass_start = None
                if self.repeat:
                    self.start_pass(time.time() + 0.5)  # else at the next new follower


def cycle_signals(result, period: float = PERIOD):
    """(t, {quantity: values}) of a recorded run sampled at period: the drive's reference as
    the machine's axis (position, velocity, acceleration), the chamber pressure as its
    measurement."""
    step = max(1, round(period / (result.t[1] - result.t[0])))
    t = result.t[::step]
    columns = {
        "position": "drive.z_ref",
        "velocity": "drive.v_ref",
        "acceleration": "drive.a_ref",
        "pressure": "plant.P_b",
    }
    return t, {q: result[c][::step] for q, c in columns.items()}


#: the stand-in leak: effective area [m2] of an orifice from chamber B to ambient (a worn
#: rod seal, about a 0.6 mm hole), and when it opens in the cycle [s] (during the feed)
LEAK_AREA, LEAK_ONSET = 3e-7, 1.0


def leaky_pressure(result, area: float = LEAK_AREA, onset: float = LEAK_ONSET):
    """The chamber pressure of a recorded run with a leak to ambient opening at onset: the
    chamber's equation (eq. 3) integrated along the recorded motion and flows twice, with
    and without the leak's orifice flow (eq. 4), the difference added to the recorded
    pressure (so that without a leak it is the recorded one, bit for bit)."""
    from ..master.experiment import physical_parameters
    from ..physics.chamber import pressure_rate
    from ..physics.geometry import annulus_area, chamber_volume
    from ..physics.orifice import FlowFunction

    p = physical_parameters(result.scenario)
    flow = FlowFunction(p.k, p.R, p.r_lam)
    A_b = annulus_area(p.D_bore, p.d_rod)
    z, z_dot = result["plant.z"], result["plant.z_dot"]
    inflow = result["valve.mdot_v"] - result["plant.mdot_t"]
    t = result.t

    def rate(i: int, P: float, leaking: bool) -> float:
        leak = flow.mass_flow(P, p.P_e, area, p.T) if leaking else 0.0
        V_b = chamber_volume(z[i], p.V_b0, A_b)
        return pressure_rate(P, V_b, A_b, z_dot[i], inflow[i] - leak, p.k, p.R, p.T)

    with_leak = without = result["plant.P_b"][0]
    difference = np.zeros(len(t))
    for i in range(len(t) - 1):
        h, leaking = t[i + 1] - t[i], t[i] >= onset
        with_leak += h * rate(i, with_leak, leaking)
        without += h * rate(i, without, False)
        difference[i + 1] = with_leak - without
    return result["plant.P_b"] + difference


def _commands(playback: Playback, lines) -> None:
    """Commands on stdin, one a line: ``pressure NAME`` (the column played as the measured
    pressure from the next pass on), ``restart SECONDS`` (the server away that long, the
    clock going on), ``quit``. Each pass's start is printed as ``pass EPOCH``."""
    for line in lines:
        word, _, rest = line.strip().partition(" ")
        if word == "pressure":
            playback.signals["pressure"] = playback.columns[rest]
        elif word == "restart":
            playback.stop_server()
            time.sleep(float(rest))
            playback.start()
            print("restarted", flush=True)
        elif word == "quit":
            return


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m pncw_cosim.twin.playback",
        description=__doc__.split("\n\n")[0],
        epilog="It prints 'serving URL: NODES' on stdout once it serves (it first runs the "
        "drilling cycle offline, some seconds; what it does meanwhile goes to stderr), then "
        "'pass EPOCH' at each pass's start. docs/twin.md has a recipe.",
    )
    parser.add_argument(
        "--serve",
        default="opc.tcp://127.0.0.1:4840",
        metavar="URL",
        help="the machine's OPC UA endpoint, opc.tcp://HOST:PORT (default: %(default)s)",
    )
    parser.add_argument(
        "--repeat",
        action="store_true",
        help="play the cycle again and again, 0.5 s apart (each pass replays the offline "
        "run's pressure from its initial state: docs/twin.md, the accuracy per pass)",
    )
    parser.add_argument(
        "--leak",
        nargs="?",
        type=float,
        const=LEAK_ONSET,
        metavar="ONSET_S",
        help="play the measured pressure with a leak from chamber B to ambient opening at "
        f"ONSET_S [s] into each pass (default {LEAK_ONSET:g} s, in the feed): the twin's "
        "CounterweightFault fires",
    )
    parser.add_argument(
        "--leak-area",
        type=float,
        default=LEAK_AREA,
        metavar="M2",
        help=f"the leak's effective orifice area [m2] (default {LEAK_AREA:g} m2 = "
        f"{LEAK_AREA * 1e6:g} mm2, about a 0.6 mm hole)",
    )
    parser.add_argument(
        "--data",
        metavar="NPZ",
        help="play an .npz of arrays instead: t [s] and position [m], velocity [m/s], "
        "optionally acceleration [m/s2], pressure [Pa], and other pressures by name for the "
        "'pressure NAME' command; default: the drilling cycle, run offline now",
    )
    parser.add_argument(
        "--commands",
        action="store_true",
        help="read commands on stdin, one a line: 'pressure NAME' (that --data array as the "
        "measured pressure from the next pass on), 'restart SECONDS' (the server away that "
        "long), 'quit'",
    )
    return parser


def _say(message: str) -> None:
    print(f"playback: {message}", file=sys.stderr, flush=True)


def _signals(parser, args) -> tuple:
    """(t, columns) to play: the --data file's or the drilling cycle's, run offline now."""
    if args.data:
        if args.leak is not None:
            parser.error("--leak: applies to the drilling cycle run offline, not to --data")
        with np.load(args.data) as data:
            columns = {name: data[name] for name in data.files}
        return columns.pop("t"), columns
    if not (args.leak_area > 0 and math.isfinite(args.leak_area)):
        parser.error(f"--leak-area {args.leak_area!r}: expected a positive area in m2")
    from ..master import run_scenario

    _say("running the drilling cycle offline (pncw-cosim run cnc_cycle; some seconds) ...")
    result = run_scenario("cnc_cycle", plots=False)
    t, columns = cycle_signals(result)
    if args.leak is not None:
        if not 0 <= args.leak < t[-1]:
            parser.error(f"--leak {args.leak!r}: expected an onset from 0 to {t[-1]:g} s")
        _say(f"the measured pressure with a {args.leak_area:g} m2 leak from {args.leak:g} s")
        step = round((t[1] - t[0]) / result.scenario.base_step)
        columns["pressure"] = leaky_pressure(result, args.leak_area, args.leak)[::step]
    return t, columns


def main(argv=None) -> None:
    parser = _parser()
    args = parser.parse_args(argv)
    t, columns = _signals(parser, args)
    signals = {q: columns[q] for q in SIGNALS if q in columns}
    _say(f"starting the OPC UA server at {args.serve} ...")
    playback = Playback(args.serve, t, signals, repeat=args.repeat)
    playback.columns = columns
    playback.on_pass = lambda at: print(f"pass {at!r}", flush=True)
    playback.start()
    print(f"serving {args.serve}: {', '.join(map(node_id, signals))}", flush=True)
    try:
        if args.commands:
            _commands(playback, sys.stdin)
        else:
            while True:
                time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        playback.close()


if __name__ == "__main__":
    main()
