"""The twin's bad input: a link it cannot make at start (exit 2)."""


class TwinInputError(ValueError):
    """An OPC UA server unreachable at start, a node id it does not have, a node of the wrong
    type or unit, a bad address or security setting: one line naming the option and value."""
