"""Structural work remembered across runs of networks of the same structure.

A sweep runs thousands of variants of one model: their numbers differ, their structure (which
nodes each element joins, which balances involve which quantities, the role of every node)
does not.  Work that depends on the structure alone (the sparsity of the balances, the graph
checks of the reduction, the selection matrices from states to node motion) is done once per
structure and handed out again: the values are read-only and equal to what the work would give
again, so a remembered run is the same run to the last bit.  Only small networks are
remembered (up to ``MEMO_NODES`` nodes), where that work outweighs the solution and the keys
are small; a few structures at a time (``MEMO_SIZE``), the oldest forgotten first.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

T = TypeVar("T")

MEMO_NODES = 1000  # networks up to this many nodes have their structural work remembered
MEMO_SIZE = 64  # structures remembered by each memo


class StructureMemo(Generic[T]):
    """``memo(n_nodes, key, compute)``: ``compute()`` once per ``key()`` for networks of up to
    ``MEMO_NODES`` nodes (``key`` a function, so that big networks do not pay for it)."""

    def __init__(self) -> None:
        self._values: dict[Hashable, T] = {}

    def __call__(self, n_nodes: int, key: Callable[[], Hashable], compute: Callable[[], T]) -> T:
        if n_nodes > MEMO_NODES:
            return compute()
        k = key()
        if k in self._values:
            return self._values[k]
        value = compute()  # an exception (a refused structure) is not remembered
        if len(self._values) >= MEMO_SIZE:
            self._values.pop(next(iter(self._values)))
        self._values[k] = value
        return value
