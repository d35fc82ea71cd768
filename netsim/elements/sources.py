"""One-node sources: an external force on a node (SI units, +x toward the obstacle)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from netsim.elements.base import Element, Parameter, register, small_dense
from netsim.timefunc import TimeFunction, describe, polynomial_degree


@register
class Force(Element):
    """External force ``F(t)`` [N] on a node, positive along +x.

    ``F`` is a constant, a time function (:mod:`netsim.timefunc`: a shape, a table, a CSV
    file; in a model file ``F: {shape: half-sine, amplitude: 5 kN, duration: 80 ms}``), or in
    Python any callable of time ``t`` [s] returning newtons.  Its power ``F v_node`` [W] is
    booked as work of sources in the energy account.  :meth:`breakpoints` gives the instants
    where a time function is not smooth, for the time-steppers to stop at; :meth:`inputs`
    says which are polynomial between them (a table, a ramp), for the exact path.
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
        # Split constants from functions once so the right-hand side does no type tests;
        # a TimeFunction is vectorised, any other callable is called once per instant.
        values = params["F"]
        self._vectorised = [(i, f) for i, f in enumerate(values) if isinstance(f, TimeFunction)]
        self._scalar = [
            (i, f) for i, f in enumerate(values) if callable(f) and not isinstance(f, TimeFunction)
        ]
        self._const = np.array([[0.0 if callable(f) else float(f)] for f in values])

    @property
    def time_invariant(self) -> bool:
        return not (self._vectorised or self._scalar)

    def breakpoints(self) -> np.ndarray:
        """The instants [s] where some instance's ``F(t)`` is not smooth (a table's points, a
        shape's corners and ends), sorted and unique; none for constants and for callables,
        which declare none."""
        parts = [f.breakpoints for _, f in self._vectorised]
        return np.unique(np.concatenate(parts)) if parts else np.zeros(0)

    def inputs(self) -> list[tuple[str, int | None]]:
        """Every instance whose ``F`` varies in time: (what it is, for messages; the degree of
        ``F`` in t between its breakpoints, or None where it is not a polynomial there: a
        half-sine, a Python callable).  The exact path takes the polynomial ones."""
        return [
            (f"force '{self.names[i]}' (F: {describe(f)})", polynomial_degree(f))
            for i, f in self._vectorised + self._scalar
        ]

    def value(self, t: np.ndarray) -> np.ndarray:
        """Forces [N] at times ``t`` (k,), shape (n_instances, k)."""
        t = np.asarray(t, dtype=float)
        out = np.repeat(self._const, len(t), axis=1)
        for i, f in self._vectorised:
            out[i] = f(t)
        for i, f in self._scalar:
            out[i] = [float(f(tk)) for tk in t]
        return out

    def node_forces(self, x, v, z, t):
        return self._scatter @ self.value(t)

    def outputs(self, x, v, a, z, t):
        return {"f": self.value(t)}

    def source_power(self, x, v, z, t):
        return np.sum(self.value(t) * v[self._node], axis=0)
