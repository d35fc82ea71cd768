"""One-node sources: an external force on a node (SI units, +x toward the obstacle)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from netsim.elements.base import Element, Parameter, register, small_dense


@register
class Force(Element):
    """External force ``F(t)`` [N] on a node, positive along +x.

    ``F`` is a constant or a callable of time ``t`` [s] returning newtons.  Its power
    ``F v_node`` [W] is booked as work of sources in the energy account.
    """

    type_name = "force"
    ports = ("node",)
    parameters = (
        Parameter("F", "N", "force along +x (constant or function of t)", kind="function"),
    )

    def __init__(self, names, nodes, params, n_nodes):
        super().__init__(names, nodes, params, n_nodes)
        self._node = nodes[:, 0]
        n = len(names)
        self._scatter = small_dense(
            sp.csr_matrix((np.ones(n), (self._node, np.arange(n))), shape=(n_nodes, n))
        )
        # Split constants from callables once so the right-hand side does no type tests.
        values = params["F"]
        self._callables = [(i, f) for i, f in enumerate(values) if callable(f)]
        self._const = np.array([[0.0 if callable(f) else float(f)] for f in values])

    @property
    def time_invariant(self) -> bool:
        return not self._callables

    def value(self, t: np.ndarray) -> np.ndarray:
        """Forces [N] at times ``t`` (k,), shape (n_instances, k)."""
        out = np.repeat(self._const, len(t), axis=1)
        for i, f in self._callables:
            out[i] = [float(f(tk)) for tk in t]
        return out

    def node_forces(self, x, v, z, t):
        return self._scatter @ self.value(t)

    def outputs(self, x, v, a, z, t):
        return {"f": self.value(t)}

    def source_power(self, x, v, z, t):
        return np.sum(self.value(t) * v[self._node], axis=0)
