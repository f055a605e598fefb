"""What a physics model reads of its parameters (the models never import the table itself)."""

from __future__ import annotations

from collections.abc import Iterable
from types import SimpleNamespace
from typing import Protocol


class Parameters(Protocol):
    """Parameter values by name, as float attributes (``p.M``) and as a mapping (``p["M"]``),
    SI units: a :class:`pncw_cosim.params.ParameterSet` is one."""

    def __getattr__(self, name: str) -> float: ...

    def keys(self) -> Iterable[str]: ...

    def __getitem__(self, name: str, /) -> float: ...


#: what the per-step arithmetic reads: the set itself, or a SimpleNamespace copy of its
#: values (plain attribute lookups, the cheapest Python has)
ParameterValues = Parameters | SimpleNamespace
