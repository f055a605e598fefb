"""The twin's own OPC UA server: namespace urn:pncw-cosim, one object per twin instance, a
variable per prediction with its EngineeringUnits and the machine time as source timestamp,
the CounterweightFault event (docs/twin.md). It runs on a :class:`.link.Link` loop of its
own (its clients never delay the machine link's)."""

from __future__ import annotations

import datetime
from dataclasses import dataclass

from .errors import TwinInputError
from .link import cut, quietly, stamp_of
from .units import PUBLISHED, UNECE_URI, unit_id

#: the most subscriptions the twin's server holds at once (all its clients together)
MAX_SUBSCRIPTIONS = 20


@dataclass
class Published:
    """A variable the twin's server publishes: its node name, the value's unit (SI text)
    and what it is."""

    name: str
    unit: str
    description: str


class TwinServer:
    """The twin's own OPC UA server: namespace urn:pncw-cosim, one object per twin instance,
    a variable per prediction with its EngineeringUnits, the CounterweightFault event."""

    NAMESPACE = "urn:pncw-cosim"

    def __init__(self, url: str, instance: str, variables: list[Published]):
        self.url, self.instance, self.variables = url, instance, variables
        self.nodes: dict[str, object] = {}

    async def start(self) -> None:
        from asyncua import Server, ua

        server = Server()
        await server.init()
        server.set_endpoint(self.url)
        server.set_server_name("pncw-cosim twin")
        server.set_security_policy([ua.SecurityPolicyType.NoSecurity])
        # anonymous clients bounded: subscriptions, their queues, idle sessions' lifetime
        server.iserver.max_subscriptions = MAX_SUBSCRIPTIONS
        server.iserver.max_monitored_item_queue_size = 100
        server.iserver.max_session_timeout_ms = 60_000
        index = await server.register_namespace(self.NAMESPACE)
        objects = server.nodes.objects
        folder = await objects.add_object(ua.NodeId(self.instance, index), self.instance)
        for variable in self.variables:
            node_id = ua.NodeId(f"{self.instance}.{variable.name}", index)
            initial = False if variable.unit == "bool" else 0.0
            node = await folder.add_variable(node_id, variable.name, initial)
            await node.write_attribute(
                ua.AttributeIds.Description,
                ua.DataValue(ua.Variant(ua.LocalizedText(variable.description))),
            )
            if variable.unit in PUBLISHED:
                code, shown, long_name = PUBLISHED[variable.unit]
                units = ua.EUInformation(
                    NamespaceUri=UNECE_URI,
                    UnitId=unit_id(code),
                    DisplayName=ua.LocalizedText(shown),
                    Description=ua.LocalizedText(long_name),
                )
                await node.add_property(
                    ua.NodeId(f"{self.instance}.{variable.name}.EngineeringUnits", index),
                    ua.QualifiedName("EngineeringUnits", 0),
                    units,
                )
            waiting = ua.StatusCode(ua.StatusCodes.BadWaitingForInitialData)
            await server.write_attribute_value(node.nodeid, ua.DataValue(initial, waiting))
            self.nodes[variable.name] = node
        try:
            await server.start()
        except OSError as exc:
            raise TwinInputError(
                f"--serve {cut(self.url)}: cannot listen ({cut(exc.strerror or str(exc))}); "
                "expected a free local address and port"
            ) from None
        self.fault = await server.get_event_generator(ua.ObjectIds.BaseEventType, folder)
        self.server = server

    async def publish(
        self, values: dict[str, float | bool], at: float, good: bool, doubtful=None
    ) -> None:
        """Write values stamped with the machine time at [s since 1970]; Good or Uncertain;
        doubtful: {name: bad} of nodes Bad (True) or Uncertain (False) whatever good is."""
        from asyncua import ua

        codes = ua.StatusCodes
        status = ua.StatusCode(codes.Good if good else codes.UncertainLastUsableValue)
        uncertain = ua.StatusCode(codes.UncertainLastUsableValue)
        bad = ua.StatusCode(codes.BadNoCommunication)  # the alarm blind: no usable pressure
        doubtful = doubtful or {}
        source, now = stamp_of(at), datetime.datetime.now(datetime.UTC)
        for name, value in values.items():
            node = self.nodes.get(name)
            if node is None:
                continue
            code = status if name not in doubtful else bad if doubtful[name] else uncertain
            kind = ua.VariantType.Boolean if isinstance(value, bool) else ua.VariantType.Double
            datavalue = ua.DataValue(
                ua.Variant(value, kind), code, SourceTimestamp=source, ServerTimestamp=now
            )
            await self.server.write_attribute_value(node.nodeid, datavalue)

    async def alarm(self, message: str, at: float) -> None:
        from asyncua import ua

        self.fault.event.Message = ua.LocalizedText(f"CounterweightFault: {message}")
        self.fault.event.Severity = 800
        await self.fault.trigger(time_attr=stamp_of(at))

    async def stop(self) -> None:
        await quietly(self.server.stop())
