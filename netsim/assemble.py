"""The network's DAE: one force balance per free node, each element's law asked of the element.

For every free node ``i``::

    (M a)_i = F_i(x, v, z, t) = sum over element groups of group.node_forces(x, v, z, t)_i

``M`` is the sparse mass matrix (node masses on the diagonal plus inerter stamps), ``x``, ``v``
the node positions [m] and velocities [m/s], ``z`` the elements' internal states.  Rows of ``M``
that are zero are the zero-mass nodes: their balance is ``0 = F_i``, an algebraic equation.
The assembler never looks at what an element is; it only calls the contract of
:class:`netsim.elements.base.Element`.  All work here is linear in the network size.

Rigid links (:class:`netsim.elements.rigid.RigidLink`) are contracted here: the nodes they join
form a *linked group* that moves as one body with its *master* node (the group's fixed or
prescribed node if it has one, else its heaviest node, then one with ``x0`` given, then the
first in model order).  Every other member *follows* it at a constant offset (their initial
separation; a member without ``x0`` starts where the node it is linked to starts) and has no
unknown of its own.  With ``P`` the map from the masters' motion to every node's
(``x = P x + offset``), the mass matrix is ``P^T M P`` (the masses add on the master), the
forces ``P^T F`` and their Jacobians ``P^T J P``: the master's balance is the body's.  Refused,
naming the nodes: links that close a loop (their forces would be undetermined), a linked group
with two fixed or prescribed nodes (a loop with the ground, or two given motions), members whose
given ``v0`` differ, and elements with internal states on a following node (the link's force is
taken from the balance of those nodes).

Elements may also join two nodes rigidly in some of their modes (a stuck ``friction``:
``Element.joined``).  :meth:`DAE.in_present_modes` contracts those *joints* on top of the
model's rigid links, each at its nodes' separation when it formed, so the two move exactly
together for the mode's duration; a joint's force is a link force of that DAE, from the
balance (:meth:`DAE.bind_links` hands it to the element).  :func:`check_links` refuses
joints that could close a loop, join two fixed or prescribed nodes, act on a zero-mass node,
or make a node with a stateful element follow another.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph

from netsim.bulk import paused_gc
from netsim.elements.base import DENSE_LIMIT, Element
from netsim.elements.rigid import RigidLink
from netsim.errors import NetsimError, ReductionError
from netsim.memo import StructureMemo
from netsim.network import Network


@dataclass(frozen=True)
class Links:
    """The rigid links of a network, contracted (see the module docstring).

    Arrays over the network's nodes unless noted: ``master`` the node whose motion each node
    follows (itself when it is not linked, or is a master); ``offset`` ``x_i - x_master`` [m];
    ``parent`` the neighbour toward the master in the tree of links (-1 at masters and unlinked
    nodes).  ``slaves``: the following nodes, each after its parent.  Per link, in the order of
    ``names``: ``child``, its end away from the master, and ``sign``, +1 when that is its
    ``from`` node, -1 when it is its ``to`` node.  ``P`` (n, n) maps the masters' positions to
    every node's; ``M_raw`` is the mass matrix before contraction [kg].
    """

    names: list[str]
    master: np.ndarray
    offset: np.ndarray
    parent: np.ndarray
    slaves: np.ndarray
    child: np.ndarray
    sign: np.ndarray
    P: sp.csr_matrix
    M_raw: sp.csr_matrix | None = None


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
    # rigid links, contracted: ``M``, ``mass``, ``depends_*`` and every evaluation below are
    # those of the contracted network (None: no links)
    links: Links | None = None
    # what the elements' rigid joints (a stuck friction) are contracted from, in every
    # combination of modes: the model's own rigid links, and the mass matrix [kg] and node
    # masses before any contraction (None: as ``links`` and ``M``)
    static_links: Links | None = None
    M_raw: sp.csr_matrix | None = None
    mass_raw: np.ndarray | None = None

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
        positions ``x`` [m] and velocities ``v`` [m/s] (every node) reached by a run.  The
        rigid joints of the present modes (see ``Element.joined``) are contracted as rigid links
        are, at the nodes' present separation."""
        here = self.rejoined(x)
        dx, dv = here._contracted(*_structure(self.groups, self.n_nodes))
        no = np.zeros(self.n_nodes, dtype=bool)
        return replace(
            here, x0=x.copy(), v0=v.copy(), x0_given=no, v0_given=no, depends_x=dx, depends_v=dv
        )

    def joints(self) -> tuple[np.ndarray, list[str]]:
        """The node pairs (k, 2) that elements join rigidly in their present modes (a stuck
        friction: ``from``, ``to``), and the elements' names."""
        ends, names = [], []
        for g in self.groups:
            on = g.joined()
            if not on.any():
                continue
            ends.append(g.nodes[on, :2])
            names += [g.names[k] for k in np.flatnonzero(on)]
        return (np.vstack(ends) if ends else np.zeros((0, 2), dtype=np.int64)), names

    def rejoined(self, x: np.ndarray) -> DAE:
        """This DAE with the model's rigid links and the present modes' joints contracted
        (masses, mass matrix and links; not the structure), a joint's offset the present
        separation of its nodes at positions ``x`` [m] (every node)."""
        M_raw = self.M if self.M_raw is None else self.M_raw
        mass_raw = self.mass if self.mass_raw is None else self.mass_raw
        static = self.static_links if self.M_raw is not None else self.links
        joint_ends, joint_names = self.joints()
        if not len(joint_names):
            if static is None:
                return replace(self, links=None, M=M_raw, mass=mass_raw)
            P = static.P
            return replace(self, links=static, M=(P.T @ M_raw @ P).tocsr(), mass=P.T @ mass_raw)
        ends, names = [joint_ends], list(joint_names)
        if static is not None:  # a link's ends: its end away from the master, and its parent
            child = static.child
            other = static.parent[child]
            ends.insert(
                0, np.where(static.sign[:, None] > 0, np.c_[child, other], np.c_[other, child])
            )
            names = static.names + names
        ends = np.vstack(ends).astype(np.int64)
        held = self.fixed.copy()
        n = self.n_nodes
        _, group = csgraph.connected_components(
            sp.csr_matrix((np.ones(len(ends)), (ends[:, 0], ends[:, 1])), shape=(n, n)),
            directed=False,
        )
        idx = np.arange(n)
        node_mass = M_raw.diagonal()
        # the master of each group as for rigid links: held, else heaviest, else first
        order = np.lexsort((idx, -node_mass, ~held, group))
        first = np.ones(n, dtype=bool)
        first[1:] = group[order[1:]] != group[order[:-1]]
        master_of_group = dict(zip(group[order[first]], order[first]))
        master = np.array([master_of_group[k] for k in group], dtype=np.int64)
        parent, slaves, child, sign = _link_tree(n, ends, master)
        offset = self._offsets(master, x, static)
        P = sp.csr_matrix((np.ones(n), (idx, master)), shape=(n, n))
        links = Links(names, master, offset, parent, slaves, child, sign, P, M_raw.tocsr())
        return replace(self, links=links, M=(P.T @ M_raw @ P).tocsr(), mass=P.T @ mass_raw)

    @staticmethod
    def _offsets(master: np.ndarray, x: np.ndarray, static: Links | None) -> np.ndarray:
        """Every node's offset [m] from its ``master`` at positions ``x``: the model's own
        where a rigid link holds it to the same master (exactly as given), else the present
        separation."""
        offset = x - x[master]
        if static is not None:
            same = static.master == master
            offset[same] = static.offset[same]
        return offset

    def joint_key(self, x: np.ndarray) -> bytes:
        """The present separations [m] at positions ``x`` of the node pairs that the present
        modes' joints hold (a cache key with ``mode_key``: a reduction of these modes holds
        them at the separation it was entered at)."""
        ends, _ = self.joints()
        return (x[ends[:, 0]] - x[ends[:, 1]]).tobytes()

    def bind_links(self) -> None:
        """Give every element that reports the force of a rigid link or joint (a ``bind``
        method: rigid links, stuck friction) this DAE's link forces, once per DAE (each
        combination of modes has its own links)."""
        for g in self.groups:
            if getattr(g, "bind", None) is None or getattr(g, "bound_to", None) is self:
                continue
            rows = {} if self.links is None else {nm: k for k, nm in enumerate(self.links.names)}
            mine = np.array([rows.get(nm, -1) for nm in g.names], dtype=np.int64)

            def forces(x, v, a, t, mine=mine):
                out = np.zeros((len(mine), np.shape(x)[1]))
                on = mine >= 0
                if on.any():
                    out[on] = self.link_forces(x, v, a, t)[mine[on]]
                return out

            g.bind(forces, self)

    def with_every_element_acting(self) -> DAE:
        """The structure with every element acting whatever its mode: the network as a whole,
        whose refusals (bare nodes, floating parts, singular balances) are the user's."""
        dx, dv = self._contracted(*_structure(self.groups, self.n_nodes, every_mode=True))
        return replace(self, depends_x=dx, depends_v=dv)

    def _contracted(self, dx: sp.csr_matrix, dv: sp.csr_matrix):
        """The structure of the contracted network: a follower's dependencies are its
        master's, and its balance part of its master's."""
        if self.links is None:
            return dx, dv
        P = self.links.P
        return tuple((P.T @ d.astype(float) @ P).astype(bool).tocsr() for d in (dx, dv))

    # -- rigid links ----------------------------------------------------------------------------
    def follow(self, x: np.ndarray, v: np.ndarray | None = None, a: np.ndarray | None = None):
        """Give, in place, every following node its master's motion: ``x`` [m] at its offset,
        ``v`` [m/s] and ``a`` [m/s^2] as they are (node vectors (n_nodes, k))."""
        L = self.links
        if L is None:
            return
        m = L.master[L.slaves]
        x[L.slaves] = x[m] + L.offset[L.slaves, None]
        for arr in (v, a):
            if arr is not None:
                arr[L.slaves] = arr[m]

    def _expanded(self, x: np.ndarray, v: np.ndarray):
        """Copies of x and v in which the following nodes move with their masters."""
        if self.links is None:
            return x, v
        x, v = np.array(x, dtype=float), np.array(v, dtype=float)
        self.follow(x, v)
        return x, v

    def _fold(self, F: np.ndarray) -> np.ndarray:
        """``P^T F``: the forces on a linked group act on its master (in place)."""
        L = self.links
        if L is not None:
            np.add.at(F, L.master[L.slaves], F[L.slaves])
            F[L.slaves] = 0.0
        return F

    def link_forces(self, x, v, a, t) -> np.ndarray:
        """Force [N] of every rigid link (compression positive), in the order of
        ``links.names``, at node motions x, v, a (n_nodes, k): the balance of the link's side
        away from its master, ``sum (F - M a)`` over the nodes there (with the sign of
        :class:`~netsim.elements.rigid.RigidLink`), where F are the other elements' forces."""
        L = self.links
        x, v = self._expanded(x, v)
        a = np.array(a, dtype=float)
        a[L.slaves] = a[L.master[L.slaves]]
        side = -(L.M_raw @ a)
        slave = np.zeros(self.n_nodes, dtype=bool)
        slave[L.slaves] = True
        for g in self.groups:
            # only the following nodes' rows are summed; elements with internal states are
            # refused on them (see _contract), so these groups need no states here
            if not g.n_states and slave[g.nodes].any():
                side = side + g.node_forces(x, v, np.zeros((len(g), 0, x.shape[1])), t)
        for c in L.slaves[::-1]:  # children before parents: the sums of subtrees
            side[L.parent[c]] += side[c]
        return L.sign[:, None] * side[L.child]

    @property
    def n_states(self) -> int:
        return sum(g.n_states * len(g) for g in self.groups)

    @functools.cached_property
    def node_index(self) -> dict[str, int]:
        """Node name -> its row in every node array (a dict: a list's index() is O(n), and
        looking up every node so made results and events O(n^2))."""
        return {name: i for i, name in enumerate(self.node_names)}

    def index(self, node: str) -> int:
        """Row of ``node`` in every node array (ValueError for an unknown name)."""
        try:
            return self.node_index[node]
        except KeyError:
            raise ValueError(f"{node!r} is not a node of {self.name!r}") from None

    # -- evaluation ---------------------------------------------------------------------------
    # Node vectors x, v are (n_nodes, k) for k instants; t is (k,); z is the (n_z, k) stack of
    # all internal states, each group's block reshaped to (n_instances, n_states, k).  With
    # rigid links, forces and jacobians read the following nodes' motion from their masters
    # (the reducer sets only the masters' while it solves); the other evaluations take every
    # node's motion as given, consistent (ReducedODE.complete and motion give it so), which
    # lets the exact path probe the power of each node's variables on its own.
    def _z(self, z: np.ndarray, group: Element, sl: slice) -> np.ndarray:
        return z[sl].reshape(len(group), group.n_states, z.shape[-1])

    def forces(self, x: np.ndarray, v: np.ndarray, z: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Net element and source force on every node [N], +x positive, (n_nodes, k); a linked
        group's on its master (zero on the following nodes)."""
        x, v = self._expanded(x, v)
        total = np.zeros_like(x, dtype=float)
        for g, sl in self.element_slices:
            total += g.node_forces(x, v, self._z(z, g, sl), t)
        return self._fold(total)

    def jacobians(self, x, v, z, t):
        """dF/dx [N/m] and dF/dv [N s/m] at one instant: dense arrays for small networks
        (``DENSE_LIMIT`` nodes), sparse CSR matrices otherwise."""
        n = self.n_nodes
        x, v = self._expanded(x, v)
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
        if self.links is not None:  # P^T J P: the contracted network's
            P = self.links.P.toarray() if dense else self.links.P
            jx, jv = (P.T @ j @ P for j in (jx, jv))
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


def _types(net: Network) -> set[type[Element]]:
    """The element types ``net`` uses (a set: what is asked of a type is asked once)."""
    return {el.type for el in net.elements.values()}


def _group_elements(net: Network, index: dict[str, int]) -> list[Element]:
    by_type: dict[type[Element], list] = {}
    for el in net.elements.values():
        by_type.setdefault(el.type, []).append(el)
    groups = []
    for cls, items in by_type.items():
        names = [e.name for e in items]
        nodes = np.array([index[n] for e in items for n in e.nodes], dtype=np.int64)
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
    flags = [
        tuple(
            np.asarray(f, dtype=bool)
            for f in (
                (np.full(len(g), g.deflection_dependent), np.full(len(g), g.rate_dependent))
                if every_mode
                else g.depends()
            )
        )
        for g in groups
    ]
    # a sweep's variants share their structure: built once (netsim.memo), read-only after
    return _STRUCTURES(
        n,
        lambda: (
            n,
            *(
                (g.nodes.shape, g.nodes.tobytes(), *(f.tobytes() for f in fl))
                for g, fl in zip(groups, flags)
            ),
        ),
        lambda: _build_structure(groups, flags, n),
    )


_STRUCTURES: StructureMemo[tuple[sp.csr_matrix, sp.csr_matrix]] = StructureMemo()


def _build_structure(groups: list[Element], flags: list, n: int):
    rows: dict[str, list[np.ndarray]] = {"x": [], "v": []}
    cols: dict[str, list[np.ndarray]] = {"x": [], "v": []}
    for g, (fx, fv) in zip(groups, flags):
        ports = g.nodes.shape[1]
        acts = {"x": fx, "v": fv}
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


def _refuse(message: str, nodes: list[str], *key_path: str) -> ReductionError:
    """A ReductionError whose ``key_path`` (e.g. ``("elements", "link")``) tells a model file's
    reader where to locate it."""
    exc = ReductionError(message, nodes)
    exc.key_path = key_path
    return exc


def check_links(net: Network) -> None:
    """Refuse the rigid links of ``net`` that cannot be contracted (see the module docstring),
    and the elements that may join their nodes rigidly (a friction that sticks) where that
    cannot be, with a ReductionError that names the nodes, and the key to blame in a model
    file (``exc.key_path``, e.g. ``("elements", "link")``)."""
    _check_joints(net, _contract(net))


def _check_joints(net: Network, contracted) -> None:
    """Refuse elements that may join their nodes rigidly (``Element.joins``: friction) on
    a zero-mass node (a slipping friction's force would have nothing to act on), in a loop of
    rigid links and such elements or between two fixed or prescribed nodes (with all of them
    stuck, the loop's forces would be undetermined, or two given motions joined), or beside an
    element with internal states on a node that may follow another (see ``_contract``)."""
    from netsim.structure import quoted  # here: netsim.structure imports this module

    # a type that does not override Element.joins never joins: asked once, not per element
    may_join = {t for t in _types(net) if t.joins.__func__ is not Element.joins.__func__}
    if not may_join:
        return
    joiners = [
        el for el in net.elements.values() if el.type in may_join and el.type.joins(el.params)
    ]
    if not joiners:
        return
    names = list(net.nodes)
    index = {nm: i for i, nm in enumerate(names)}
    nodes = list(net.nodes.values())
    n = len(names)
    held = np.array([nd.fixed or nd.prescribed is not None for nd in nodes])
    master = np.arange(n) if contracted is None else contracted[0].master
    mass = np.bincount(master, weights=[nd.mass for nd in nodes], minlength=n)
    group_held = np.bincount(master, weights=held.astype(float), minlength=n) > 0
    root = list(range(n))
    joint_held = group_held.copy()  # per root of the union of groups that joints may join

    def find(i: int) -> int:
        while root[i] != i:
            root[i] = root[root[i]]
            i = root[i]
        return i

    may_follow = np.zeros(n, dtype=bool)
    for el in joiners:
        a, b = (int(master[index[p]]) for p in el.nodes[:2])
        for p, m in zip(el.nodes[:2], (a, b)):
            if not group_held[m] and mass[m] <= 0:
                raise _refuse(
                    f"{el.type.type_name} '{el.name}' acts on zero-mass node '{p}', where its "
                    "slipping force would act on nothing: give the node a mass, or connect the "
                    "element to a massive node",
                    [p],
                    "elements",
                    el.name,
                )
            may_follow |= (master == m) & ~group_held[m]
        ra, rb = find(a), find(b)
        if ra == rb or (joint_held[ra] and joint_held[rb]):
            group = [names[i] for i in range(n) if find(master[i]) in (ra, rb)]
            why = (
                "closes a loop of rigid links and sticking elements"
                if ra == rb
                else "would join two fixed or prescribed nodes (directly or through rigid links "
                "and other sticking elements)"
            )
            raise _refuse(
                f"{el.type.type_name} '{el.name}' between '{el.nodes[0]}' and '{el.nodes[1]}' "
                f"{why} through nodes {quoted(group)}: if all of them stuck, their forces would "
                "be undetermined (not supported); remove one of them, or give this one "
                "v_reg > 0 (a regularised law, never stuck)",
                group,
                "elements",
                el.name,
            )
        root[ra] = rb
        joint_held[rb] = joint_held[ra] or joint_held[rb]
    for el in net.elements.values():
        on = [p for p in el.nodes if may_follow[index[p]]]
        if el.type.n_states and on:
            raise _refuse(
                f"element '{el.name}' ({el.type.type_name}) has internal states and acts on "
                f"node '{on[0]}', which a sticking friction may join to another node, where "
                "netsim does not evaluate elements with internal states (not supported); "
                "connect it to a fixed node's side, or give the friction v_reg > 0",
                [on[0]],
                "elements",
                el.name,
            )


def _link_tree(n: int, ends: np.ndarray, master: np.ndarray):
    """The tree of links (ends (k, 2): from, to; a forest) from every node's ``master``:
    (parent, slaves, child, sign) as in :class:`Links`, by a breadth-first search from a node
    joined to every master."""
    masters = np.unique(master[np.unique(ends)])
    rows = np.concatenate([ends[:, 0], np.full(len(masters), n)])
    cols = np.concatenate([ends[:, 1], masters])
    graph = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n + 1, n + 1))
    bfs, pred = csgraph.breadth_first_order(graph, n, directed=False)
    parent = np.where((pred >= 0) & (pred < n), pred, -1)[:n]
    slaves = np.array([i for i in bfs if i < n and parent[i] >= 0], dtype=np.int64)
    child = np.where(parent[ends[:, 0]] == ends[:, 1], ends[:, 0], ends[:, 1])
    sign = np.where(child == ends[:, 0], 1.0, -1.0)
    return parent, slaves, child, sign


def _contract(net: Network) -> tuple[Links, np.ndarray, np.ndarray] | None:
    """The rigid links of ``net`` contracted (None when it has none), with every node's initial
    position [m] and velocity [m/s] (a linked group's velocity on all its members)."""
    from netsim.structure import quoted  # here: netsim.structure imports this module

    if not any(issubclass(t, RigidLink) for t in _types(net)):
        return None
    links = [el for el in net.elements.values() if issubclass(el.type, RigidLink)]
    names = list(net.nodes)
    index = {n: i for i, n in enumerate(names)}
    nodes = list(net.nodes.values())
    n = len(names)
    held = np.array([nd.fixed or nd.prescribed is not None for nd in nodes])
    # union-find in model order: the first link whose ends are already one group closes a loop
    root = list(range(n))
    held_in = [i if held[i] else -1 for i in range(n)]

    def find(i: int) -> int:
        while root[i] != i:
            root[i] = root[root[i]]
            i = root[i]
        return i

    for el in links:
        a, b = (index[p] for p in el.nodes)
        ra, rb = find(a), find(b)
        if ra == rb:
            group = [names[i] for i in range(n) if find(i) == ra]
            raise _refuse(
                f"rigid link '{el.name}' closes a loop of rigid links through nodes "
                f"{quoted(group)}: they are already held together, so the loop's forces are "
                f"undetermined; remove '{el.name}'",
                group,
                "elements",
                el.name,
            )
        ha, hb = held_in[ra], held_in[rb]
        if ha >= 0 and hb >= 0:
            kinds = ["prescribed" if nodes[h].prescribed is not None else "fixed" for h in (ha, hb)]
            pair = [names[ha], names[hb]]
            why = (
                "closes a loop with the ground: nothing can move and the link's force is "
                "undetermined; remove the link"
                if kinds == ["fixed", "fixed"]
                else "would hold a given motion to another one (or to the ground); drop one of "
                "the motions, or the link"
            )
            raise _refuse(
                f"rigid link '{el.name}' joins {kinds[0]} node '{pair[0]}' to {kinds[1]} node "
                f"'{pair[1]}' (directly or through other rigid links), which {why}",
                pair,
                "elements",
                el.name,
            )
        root[ra] = rb
        held_in[rb] = max(ha, hb)
    group = np.array([find(i) for i in range(n)])
    mass = np.array([nd.mass for nd in nodes])
    x0_given = np.array([nd.x0 is not None for nd in nodes])
    idx = np.arange(n)
    # the master of each group: held, else heaviest, else with x0 given, else first
    order = np.lexsort((idx, ~x0_given, -mass, ~held, group))
    first = np.ones(n, dtype=bool)
    first[1:] = group[order[1:]] != group[order[:-1]]
    master = np.empty(n, dtype=np.int64)
    master_of_group = dict(zip(group[order[first]], order[first]))
    master[:] = [master_of_group[g] for g in group]
    ends = np.array([[index[p] for p in el.nodes] for el in links])
    masters = np.unique(master[np.unique(ends)])
    parent, slaves, child, sign = _link_tree(n, ends, master)
    # where each node starts, and the group's velocity
    x_start = np.array([0.0 if nd.x0 is None else nd.x0 for nd in nodes])
    v_start = np.array([0.0 if nd.v0 is None else nd.v0 for nd in nodes])
    v_given = np.array([nd.v0 is not None for nd in nodes])
    for m in masters:
        motion = nodes[m].prescribed
        if motion is not None:
            xm, vm, _ = motion.at(np.zeros(1))
            x_start[m], v_start[m], v_given[m] = float(xm[0]), float(vm[0]), True
        elif nodes[m].fixed:
            v_given[m] = True
    source = {int(m): int(m) for m in masters}  # the node whose v0 the group moves with
    for s in slaves:
        p = parent[s]
        if not x0_given[s]:
            x_start[s] = x_start[p]
        m = int(master[s])
        if v_given[s] and not v_given[source[m]]:
            source[m] = int(s)
    link_of = {int(c): el.name for c, el in zip(child, links)}
    for s in slaves:
        src = source[int(master[s])]
        if v_given[s] and abs(v_start[s] - v_start[src]) > 1e-12 * max(1.0, abs(v_start[src])):
            pair = [names[s], names[src]]
            raise _refuse(
                f"node '{pair[0]}' has v0 = {v_start[s]:g} m/s, but the node '{pair[1]}' that "
                f"rigid links join it to moves at {v_start[src]:g} m/s (linked nodes move "
                "together): give v0 on one of them only, or equal ones",
                pair,
                "nodes",
                pair[0],
                "v0",
            )
    is_slave = np.zeros(n, dtype=bool)
    is_slave[slaves] = True
    for el in net.elements.values():
        on = [p for p in el.nodes if is_slave[index[p]]]
        if el.type.n_states and on:
            m = names[master[index[on[0]]]]
            raise _refuse(
                f"element '{el.name}' ({el.type.type_name}) has internal states and acts on "
                f"node '{on[0]}', which rigid link '{link_of[index[on[0]]]}' joins to '{m}': "
                "a rigid link's force is taken from the balance of the nodes that follow "
                f"'{m}', where netsim does not evaluate elements with internal states; connect "
                f"'{el.name}' to '{m}' instead (the same point)",
                [on[0], m],
                "elements",
                el.name,
            )
    offset = x_start - x_start[master]
    P = sp.csr_matrix((np.ones(n), (idx, master)), shape=(n, n))
    v_group = v_start.copy()
    for m, src in source.items():
        v_group[master == m] = v_start[src]
    found = Links([el.name for el in links], master, offset, parent, slaves, child, sign, P)
    return found, x_start, v_group


def assemble(net: Network) -> DAE:
    """Write the DAE of ``net``: node arrays, element groups, mass matrix and structure, with
    its rigid links contracted (see the module docstring)."""
    with paused_gc():  # one pass over every element: see netsim.bulk
        return _assemble(net)


def _assemble(net: Network) -> DAE:
    if not net.nodes:
        raise NetsimError(f"network '{net.name}' has no nodes")
    names = list(net.nodes)
    index = {n: i for i, n in enumerate(names)}
    nodes = list(net.nodes.values())
    mass = np.array([nd.mass for nd in nodes])
    groups = _group_elements(net, index)
    n = len(names)
    on = np.flatnonzero(mass)  # the diagonal mass matrix, its zeros left out
    M = sp.csr_matrix((mass[on], on, np.concatenate([[0], np.cumsum(mass != 0)])), shape=(n, n))
    for g in groups:
        stamp = g.mass_matrix()
        if stamp is not None:
            M = M + stamp
    x0 = np.array([0.0 if nd.x0 is None else nd.x0 for nd in nodes])
    v0 = np.array([0.0 if nd.v0 is None else nd.v0 for nd in nodes])
    x0_given = np.array([nd.x0 is not None for nd in nodes])
    v0_given = np.array([nd.v0 is not None for nd in nodes])
    M_raw, mass_raw, given_raw = M.tocsr(), mass.copy(), (x0_given.copy(), v0_given.copy())
    contracted = _contract(net)
    _check_joints(net, contracted)
    links = None
    if contracted is not None:
        links, x0, v0 = contracted
        links = replace(links, M_raw=M.tocsr())
        P = links.P
        M = P.T @ M @ P
        mass = P.T @ mass
        # a group's initial values are given when any member's are (followers have none)
        x0_given = (P.T @ x0_given.astype(float)) > 0
        v0_given = (P.T @ v0_given.astype(float)) > 0
    # the modes start from the given values (zero-mass nodes: a guess the run corrects), a
    # prescribed node where its motion starts
    x_start, v_start = x0.copy(), v0.copy()
    for i, nd in enumerate(nodes):
        if nd.prescribed is not None:
            xs, vs, _ = nd.prescribed.at(np.zeros(1))
            x_start[i], v_start[i] = float(xs[0]), float(vs[0])
    for g in groups:
        if g.modal:
            g.start_modes(x_start, v_start)
    slices, start = [], 0
    for g in groups:
        size = g.n_states * len(g)
        slices.append((g, slice(start, start + size)))
        start += size
    dx, dv = _structure(groups, n)  # contracted below, once the links are known
    dae = DAE(
        name=net.name,
        node_names=names,
        mass=mass,
        fixed=np.array([nd.fixed or nd.prescribed is not None for nd in nodes]),
        x0=x0,
        v0=v0,
        x0_given=x0_given,
        v0_given=v0_given,
        groups=groups,
        M=M.tocsr(),
        depends_x=dx,
        depends_v=dv,
        element_slices=slices,
        prescribed={i: nd.prescribed for i, nd in enumerate(nodes) if nd.prescribed is not None},
        links=links,
        static_links=links,
        M_raw=M_raw,
        mass_raw=mass_raw,
    )
    if len(dae.joints()[1]):  # elements that start in a mode that joins their nodes
        dae = dae.rejoined(x_start)
        P = dae.links.P
        dae.x0_given, dae.v0_given = ((P.T @ g.astype(float)) > 0 for g in given_raw)
    dae.depends_x, dae.depends_v = dae._contracted(dx, dv)
    dae.bind_links()
    return dae
