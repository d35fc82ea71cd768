"""Structural analysis of a network's DAE: the role of every node, and the refusals.

Pure functions of the DAE's sparsity (which balances involve which positions and velocities)
and its mass matrix; no numbers of the laws are evaluated here.  Every free node gets a role:

* **inertial** (mass-matrix row non-zero): position and velocity are states;
* **first-order** zero-mass node (a rate-dependent element such as a damper is attached): its
  position is a state, its balance gives its velocity (the joint of the Maxwell model).
  First-order nodes that rate-dependent elements join only to one another (no such element
  leads from them to a mass, a fixed or a prescribed node: spring, joint, damper, joint, spring)
  form a *floating group*.  The rate elements see only the members' relative velocities, so
  the sum of the group's balances holds no velocity: it is a position constraint.  One member,
  the group's *root* (its first node with ``x0`` given, else its first node in model order),
  has an algebraic position, found from the balances; the others' positions relative to the
  root are states, and their relative velocities come from their balances (a mixed first-order
  and algebraic reduction);
* **algebraic** zero-mass node (only deflection-dependent elements): its balance gives its
  position (two springs in series act as one);
* **parked** zero-mass node: in the present modes of the elements nothing acts on it (every
  element it joins is an open contact, say), so it stays where it is until one closes;
* **linked** node: a rigid link joins it to another node, whose motion it follows (see
  :mod:`netsim.assemble`); it has no unknown of its own.

Networks whose balances cannot determine their unknowns are refused with the nodes named.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph

from netsim.assemble import DAE
from netsim.errors import ReductionError
from netsim.memo import StructureMemo


@dataclass(frozen=True)
class Roles:
    """Node indices by role (see the module docstring).

    ``roots``: the root of every floating group (first-order nodes too); ``root_of`` (n_nodes,):
    for every member of a floating group its root (a root its own), -1 for other nodes.
    """

    inertial: np.ndarray
    first_order: np.ndarray
    algebraic: np.ndarray
    fixed: np.ndarray
    parked: np.ndarray
    roots: np.ndarray
    root_of: np.ndarray
    linked: np.ndarray

    @property
    def zero_mass(self) -> np.ndarray:
        return np.concatenate([self.first_order, self.algebraic])

    @property
    def first_order_states(self) -> np.ndarray:
        """The first-order nodes whose position (relative to their root, in a floating group)
        is a state: all but the roots."""
        return self.first_order[self.root_of[self.first_order] != self.first_order]

    def without_groups(self, roots) -> Roles:
        """These roles with the floating groups of ``roots`` dissolved (plain first-order)."""
        root_of = self.root_of.copy()
        root_of[np.isin(root_of, roots)] = -1
        return replace(self, roots=np.setdiff1d(self.roots, roots), root_of=root_of)


def classify(dae: DAE, park: bool = False) -> Roles:
    """Give each node its role from the mass matrix and the elements' structural flags.

    ``park``: zero-mass nodes that nothing acts on in the present modes (no active element, or
    only a subnetwork of zero-mass nodes without anchor) are parked instead of refused.
    """
    linked = np.zeros(dae.n_nodes, dtype=bool)
    if dae.links is not None:
        linked[dae.links.slaves] = True
    free = ~dae.fixed & ~linked
    has_inertia = dae.M.diagonal() > 0
    damped = dae.depends_v.diagonal().astype(bool)
    idx = np.arange(dae.n_nodes)
    parked = np.zeros(dae.n_nodes, dtype=bool)
    if park:
        parked[_unanchored(dae, free & ~has_inertia, has_inertia | dae.fixed)] = True
    free = free & ~parked
    first = free & ~has_inertia & damped
    root_of = _floating_groups(dae, first)
    return Roles(
        inertial=idx[free & has_inertia],
        first_order=idx[first],
        algebraic=idx[free & ~has_inertia & ~damped],
        fixed=idx[dae.fixed],
        parked=idx[parked],
        roots=np.flatnonzero(root_of == idx),
        root_of=root_of,
        linked=idx[linked],
    )


def _floating_groups(dae: DAE, first: np.ndarray) -> np.ndarray:
    """``root_of`` (see Roles) of the floating groups among the first-order nodes ``first``
    (bool): components of the graph of rate dependencies between them, of two nodes or more,
    with no rate dependency on any other node (a node alone is held by its own rate element)."""
    n = dae.n_nodes
    root_of = np.full(n, -1)
    fo = np.flatnonzero(first)
    if len(fo) < 2:
        return root_of
    dv = dae.depends_v[fo]
    n_comp, label = csgraph.connected_components(dv[:, fo], directed=False)
    outside = np.asarray(dv[:, ~first].sum(axis=1)).ravel() > 0
    anchored = np.zeros(n_comp, dtype=bool)
    anchored[label[outside]] = True
    floating = ~anchored & (np.bincount(label, minlength=n_comp) > 1)
    inside = floating[label]
    members, comp = fo[inside], label[inside]
    # the root: the first member with x0 given, else the first member (fo is in node order)
    order = np.lexsort((members, ~dae.x0_given[members], comp))
    first = np.ones(len(order), dtype=bool)
    first[1:] = comp[order[1:]] != comp[order[:-1]]
    root = np.full(n_comp, -1)
    root[comp[order[first]]] = members[order[first]]
    root_of[members] = root[comp]
    return root_of


def _coupling(dae: DAE) -> sp.csr_matrix:
    return ((dae.depends_x + dae.depends_v).astype(bool) + (dae.M != 0)).astype(bool)


def _unanchored(dae: DAE, zero_mass: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """Zero-mass nodes whose component of the coupling graph holds no mass and no fixed node."""
    n_comp, label = csgraph.connected_components(_coupling(dae), directed=False)
    anchored = np.zeros(n_comp, dtype=bool)
    anchored[label[anchors]] = True
    return np.flatnonzero(zero_mass & ~anchored[label])


def names_of(dae: DAE, idx) -> list[str]:
    return [dae.node_names[i] for i in idx]


def quoted(names: list[str], limit: int = 8) -> str:
    shown = ", ".join(f"'{n}'" for n in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


_ACCEPTED: StructureMemo[bool] = StructureMemo()  # structures check_structure accepted


def roles_key(roles: Roles) -> tuple:
    """The roles as a hashable value (equal roles, equal keys)."""
    return tuple(getattr(roles, f.name).tobytes() for f in fields(roles))


def _pattern(mat: sp.csr_matrix) -> tuple[bytes, bytes, bytes]:
    """Where a sparse matrix is not zero, as bytes."""
    mat = mat if mat.format == "csr" else mat.tocsr()
    return mat.indptr.tobytes(), mat.indices.tobytes(), (mat.data != 0).tobytes()


def check_structure(dae: DAE, roles: Roles) -> None:
    """Refuse networks whose zero-mass balances cannot determine their unknowns.

    Raises ReductionError naming the nodes: zero-mass nodes with nothing attached, floating
    subnetworks without mass or fixed node, and structurally singular balances (found by a
    maximum matching of zero-mass balances to unknowns).  The answer depends only on the
    structure (which balances involve which quantities, where the masses are) and the roles:
    a structure accepted once is accepted again without the graph work (a sweep's variants,
    whose numbers differ, share it).
    """
    _ACCEPTED(
        dae.n_nodes,
        lambda: (
            dae.n_nodes,
            *_pattern(dae.depends_x),
            *_pattern(dae.depends_v),
            *_pattern(dae.M),
            *roles_key(roles),
        ),
        lambda: _check_structure(dae, roles) or True,
    )


def _check_structure(dae: DAE, roles: Roles) -> None:
    n = dae.n_nodes
    Z = roles.zero_mass
    touched = (dae.depends_x + dae.depends_v).astype(bool).tocsr()
    bare = list(Z[np.diff(touched.indptr)[Z] == 0])
    if bare:
        raise ReductionError(
            f"zero-mass node(s) {quoted(names_of(dae, bare))} have no spring or damper attached, "
            "so nothing determines their motion: give them a mass, connect them, or remove them",
            names_of(dae, bare),
        )
    # Components of the coupling graph (elements and inerters); one without mass or fixed node
    # floats: its balances sum to zero identically.
    n_comp, label = csgraph.connected_components(_coupling(dae), directed=False)
    anchored = np.zeros(n_comp, dtype=bool)
    anchored[label[roles.inertial]] = True
    anchored[label[roles.fixed]] = True
    skip = np.zeros(n, dtype=bool)  # parked and linked nodes are no part of the question
    skip[roles.parked] = True
    skip[roles.linked] = True
    for comp in range(n_comp):
        members = np.flatnonzero((label == comp) & ~skip)
        if not anchored[comp] and len(members):
            names = names_of(dae, members)
            raise ReductionError(
                f"nodes {quoted(names)} form a subnetwork with no mass and no fixed node, so its "
                "position is undetermined: add a mass or connect it to a fixed node",
                names,
            )
    if len(Z) == 0:
        return
    # Bipartite incidence: rows = balances of zero-mass nodes, columns = their unknowns (the
    # velocities of first-order states, the positions of roots, which move their whole group,
    # and of algebraic nodes).
    members = np.flatnonzero(roles.root_of >= 0)
    group = sp.csr_matrix(
        (
            np.ones(len(members)),
            (members, np.searchsorted(roles.roots, roles.root_of[members])),
        ),
        shape=(n, len(roles.roots)),
    )
    inc = (
        sp.hstack(
            [
                dae.depends_v[Z][:, roles.first_order_states],
                dae.depends_x[Z].astype(float) @ group,
                dae.depends_x[Z][:, roles.algebraic],
            ]
        )
        .tocsr()
        .astype(bool)
        .astype(np.int8)
    )
    match = csgraph.maximum_bipartite_matching(inc, perm_type="column")
    unmatched = Z[match < 0]
    if len(unmatched):
        names = names_of(dae, unmatched)
        raise ReductionError(
            f"the force balances of zero-mass node(s) {quoted(names)} are structurally singular "
            "(they cannot be solved for the nodes' motion): add a mass or a spring to a fixed "
            "or massive node",
            names,
        )
