"""The network's DAE: one force balance per free node, each element's law asked of the element.

For every free node ``i``::

    (M a)_i = F_i(x, v, z, t) = sum over element groups of group.node_forces(x, v, z, t)_i

``M`` is the sparse mass matrix (node masses on the diagonal plus inerter stamps), ``x``, ``v``
the node positions [m] and velocities [m/s], ``z`` the elements' internal states.  Rows of ``M``
that are zero are the zero-mass nodes: their balance is ``0 = F_i``, an algebraic equation.
The assembler never looks at what an element is; it only calls the contract of
:class:`netsim.elements.base.Element`.  All work here is linear in the network size.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import scipy.sparse as sp

from netsim.elements.base import DENSE_LIMIT, Element
from netsim.errors import NetsimError
from netsim.network import Network


@dataclass
class DAE:
    """The assembled equations of a network (all arrays indexed like ``node_names``)."""

    name: str
    node_names: list[str]
    mass: np.ndarray  # node masses [kg]
    fixed: np.ndarray  # bool
    x0: np.ndarray  # initial positions [m] (0 where not given)
    v0: np.ndarray  # initial velocities [m/s]
    x0_given: np.ndarray  # bool: the user set x0
    v0_given: np.ndarray  # bool: the user set v0
    groups: list[Element]  # one per element type present
    M: sp.csr_matrix  # mass matrix [kg], (n_nodes, n_nodes)
    depends_x: sp.csr_matrix  # structural: balance of row node involves x of column node
    depends_v: sp.csr_matrix  # structural: ... involves v of column node
    element_slices: list[tuple[Element, slice]]  # where each group's states sit in z
    # driven nodes: index -> PrescribedMotion (their rows of ``fixed`` are True: no unknowns)
    prescribed: dict[int, Any] = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        return len(self.node_names)

    # -- discrete modes -------------------------------------------------------------------------
    @property
    def modal_groups(self) -> list[Element]:
        """The element groups with discrete modes (see ``Element.modes``)."""
        return [g for g in self.groups if g.modal]

    def mode_key(self) -> tuple:
        """The present combination of every modal instance's mode (a cache key)."""
        return tuple(g.mode.tobytes() for g in self.modal_groups)

    def in_present_modes(self, x: np.ndarray, v: np.ndarray) -> DAE:
        """This network with the structure of the elements' present modes, starting from node
        positions ``x`` [m] and velocities ``v`` [m/s] (every node) reached by a run."""
        dx, dv = _structure(self.groups, self.n_nodes)
        no = np.zeros(self.n_nodes, dtype=bool)
        return replace(
            self, x0=x.copy(), v0=v.copy(), x0_given=no, v0_given=no, depends_x=dx, depends_v=dv
        )

    def with_every_element_acting(self) -> DAE:
        """The structure with every element acting whatever its mode: the network as a whole,
        whose refusals (bare nodes, floating parts, singular balances) are the user's."""
        dx, dv = _structure(self.groups, self.n_nodes, every_mode=True)
        return replace(self, depends_x=dx, depends_v=dv)

    @property
    def n_states(self) -> int:
        return sum(g.n_states * len(g) for g in self.groups)

    def index(self, node: str) -> int:
        return self.node_names.index(node)

    # -- evaluation ---------------------------------------------------------------------------
    # Node vectors x, v are (n_nodes, k) for k instants; t is (k,); z is the (n_z, k) stack of
    # all internal states, each group's block reshaped to (n_instances, n_states, k).
    def _z(self, z: np.ndarray, group: Element, sl: slice) -> np.ndarray:
        return z[sl].reshape(len(group), group.n_states, z.shape[-1])

    def forces(self, x: np.ndarray, v: np.ndarray, z: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Net element and source force on every node [N], +x positive, (n_nodes, k)."""
        total = np.zeros_like(x)
        for g, sl in self.element_slices:
            total += g.node_forces(x, v, self._z(z, g, sl), t)
        return total

    def jacobians(self, x, v, z, t):
        """dF/dx [N/m] and dF/dv [N s/m] at one instant: dense arrays for small networks
        (``DENSE_LIMIT`` nodes), sparse CSR matrices otherwise."""
        n = self.n_nodes
        dense = n <= DENSE_LIMIT
        jx = np.zeros((n, n)) if dense else sp.csr_matrix((n, n))
        jv = np.zeros((n, n)) if dense else sp.csr_matrix((n, n))
        for g, sl in self.element_slices:
            gx, gv = g.jacobians(x, v, self._z(z, g, sl), t)
            if dense:
                jx += gx.toarray() if sp.issparse(gx) else gx
                jv += gv.toarray() if sp.issparse(gv) else gv
            else:
                jx = jx + sp.csr_matrix(gx)
                jv = jv + sp.csr_matrix(gv)
        return (jx, jv) if dense else (jx.tocsr(), jv.tocsr())

    def state_rates(self, x, v, z, t) -> np.ndarray:
        out = np.empty_like(z)
        for g, sl in self.element_slices:
            if g.n_states:
                out[sl] = g.state_rate(x, v, self._z(z, g, sl), t).reshape(-1, z.shape[-1])
        return out

    def initial_states(self) -> np.ndarray:
        """All internal states at t = 0, shape (n_z,)."""
        parts = [g.initial_state().ravel() for g, _ in self.element_slices]
        return np.concatenate(parts) if parts else np.zeros(0)

    def powers(self, x, v, z, t) -> tuple[np.ndarray, np.ndarray]:
        """(dissipated power, power of sources) [W], each (k,)."""
        diss = np.zeros(x.shape[-1])
        src = np.zeros(x.shape[-1])
        for g, sl in self.element_slices:
            zg = self._z(z, g, sl)
            diss = diss + g.dissipated_power(x, v, zg, t)
            src = src + g.source_power(x, v, zg, t)
        return diss, src

    def driven_power(self, v, a, F) -> np.ndarray:
        """Power [W] the drivers of prescribed nodes deliver, (k,): their reaction force
        ``m a - F`` (what it takes to move the node so, against the network's forces ``F``)
        times the node's velocity."""
        total = np.zeros(v.shape[-1])
        for i in self.prescribed:
            total += (self.mass[i] * a[i] - F[i]) * v[i]
        return total

    def kinetic_energy(self, v: np.ndarray) -> np.ndarray:
        """Kinetic energy v^T M v / 2 [J], (k,)."""
        return 0.5 * np.sum(v * (self.M @ v), axis=0)

    def stored_energy(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Energy stored in all elements [J], (k,)."""
        total = np.zeros(x.shape[-1])
        for g, sl in self.element_slices:
            total = total + g.stored_energy(x, self._z(z, g, sl))
        return total


def _group_elements(net: Network, index: dict[str, int]) -> list[Element]:
    by_type: dict[type[Element], list] = {}
    for el in net.elements.values():
        by_type.setdefault(el.type, []).append(el)
    groups = []
    for cls, items in by_type.items():
        names = [e.name for e in items]
        nodes = np.array([[index[n] for n in e.nodes] for e in items], dtype=np.int64)
        params = {}
        for p in cls.parameters:
            values = [e.params[p.name] for e in items]
            listed = p.kind in ("function", "curve")  # one object per instance
            params[p.name] = values if listed else np.array(values, dtype=float)
        groups.append(cls(names, nodes.reshape(len(items), len(cls.ports)), params, len(index)))
    return groups


def _structure(
    groups: list[Element], n: int, every_mode: bool = False
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Which node quantities each node's balance involves, from what the elements declare:
    per instance in their present modes, or (``every_mode``) their type's flags."""
    rows: dict[str, list[np.ndarray]] = {"x": [], "v": []}
    cols: dict[str, list[np.ndarray]] = {"x": [], "v": []}
    for g in groups:
        ports = g.nodes.shape[1]
        if every_mode:
            acts = {
                "x": np.full(len(g), g.deflection_dependent),
                "v": np.full(len(g), g.rate_dependent),
            }
        else:
            acts = dict(zip("xv", g.depends()))
        for key, on in acts.items():
            nodes = g.nodes[on]
            if len(nodes) == 0:
                continue
            # every port's balance involves every port's quantity
            rows[key].append(np.repeat(nodes, ports, axis=1).ravel())
            cols[key].append(np.tile(nodes, (1, ports)).ravel())

    def build(key: str) -> sp.csr_matrix:
        if not rows[key]:
            return sp.csr_matrix((n, n), dtype=bool)
        r, c = np.concatenate(rows[key]), np.concatenate(cols[key])
        return sp.csr_matrix((np.ones(len(r), dtype=bool), (r, c)), shape=(n, n))

    return build("x"), build("v")


def assemble(net: Network) -> DAE:
    """Write the DAE of ``net``: node arrays, element groups, mass matrix and structure."""
    if not net.nodes:
        raise NetsimError(f"network '{net.name}' has no nodes")
    names = list(net.nodes)
    index = {n: i for i, n in enumerate(names)}
    nodes = list(net.nodes.values())
    mass = np.array([nd.mass for nd in nodes])
    groups = _group_elements(net, index)
    n = len(names)
    M = sp.diags(mass).tocsr()
    for g in groups:
        stamp = g.mass_matrix()
        if stamp is not None:
            M = M + stamp
    x0 = np.array([0.0 if nd.x0 is None else nd.x0 for nd in nodes])
    v0 = np.array([0.0 if nd.v0 is None else nd.v0 for nd in nodes])
    for g in groups:
        if g.modal:  # from the given values (zero-mass nodes: a guess the run corrects)
            g.start_modes(x0, v0)
    dx, dv = _structure(groups, n)
    slices, start = [], 0
    for g in groups:
        size = g.n_states * len(g)
        slices.append((g, slice(start, start + size)))
        start += size
    return DAE(
        name=net.name,
        node_names=names,
        mass=mass,
        fixed=np.array([nd.fixed or nd.prescribed is not None for nd in nodes]),
        x0=x0,
        v0=v0,
        x0_given=np.array([nd.x0 is not None for nd in nodes]),
        v0_given=np.array([nd.v0 is not None for nd in nodes]),
        groups=groups,
        M=M.tocsr(),
        depends_x=dx,
        depends_v=dv,
        element_slices=slices,
        prescribed={i: nd.prescribed for i, nd in enumerate(nodes) if nd.prescribed is not None},
    )
