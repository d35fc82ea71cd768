"""Structural analysis of a network's DAE: the role of every node, and the refusals.

Pure functions of the DAE's sparsity (which balances involve which positions and velocities)
and its mass matrix; no numbers of the laws are evaluated here.  Every free node gets a role:

* **inertial** (mass-matrix row non-zero): position and velocity are states;
* **first-order** zero-mass node (a rate-dependent element such as a damper is attached): its
  position is a state, its balance gives its velocity (the joint of the Maxwell model);
* **algebraic** zero-mass node (only deflection-dependent elements): its balance gives its
  position (two springs in series act as one);
* **parked** zero-mass node: in the present modes of the elements nothing acts on it (every
  element it joins is an open contact, say), so it stays where it is until one closes.

Networks whose balances cannot determine their unknowns are refused with the nodes named.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph

from netsim.assemble import DAE
from netsim.errors import ReductionError


@dataclass(frozen=True)
class Roles:
    """Node indices by role (see the module docstring)."""

    inertial: np.ndarray
    first_order: np.ndarray
    algebraic: np.ndarray
    fixed: np.ndarray
    parked: np.ndarray

    @property
    def zero_mass(self) -> np.ndarray:
        return np.concatenate([self.first_order, self.algebraic])


def classify(dae: DAE, park: bool = False) -> Roles:
    """Give each node its role from the mass matrix and the elements' structural flags.

    ``park``: zero-mass nodes that nothing acts on in the present modes (no active element, or
    only a subnetwork of zero-mass nodes without anchor) are parked instead of refused.
    """
    free = ~dae.fixed
    has_inertia = dae.M.diagonal() > 0
    damped = dae.depends_v.diagonal().astype(bool)
    idx = np.arange(dae.n_nodes)
    parked = np.zeros(dae.n_nodes, dtype=bool)
    if park:
        parked[_unanchored(dae, free & ~has_inertia, has_inertia | dae.fixed)] = True
    free = free & ~parked
    return Roles(
        inertial=idx[free & has_inertia],
        first_order=idx[free & ~has_inertia & damped],
        algebraic=idx[free & ~has_inertia & ~damped],
        fixed=idx[dae.fixed],
        parked=idx[parked],
    )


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


def check_structure(dae: DAE, roles: Roles) -> None:
    """Refuse networks whose zero-mass balances cannot determine their unknowns.

    Raises ReductionError naming the nodes: zero-mass nodes with nothing attached, floating
    subnetworks without mass or fixed node, and structurally singular balances (found by a
    maximum matching of zero-mass balances to unknowns).
    """
    n = dae.n_nodes
    Z = roles.zero_mass
    touched = (dae.depends_x + dae.depends_v).astype(bool)
    bare = [i for i in Z if touched[i].nnz == 0]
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
    parked = np.zeros(n, dtype=bool)
    parked[roles.parked] = True
    for comp in range(n_comp):
        members = np.flatnonzero((label == comp) & ~parked)
        if not anchored[comp] and len(members):
            names = names_of(dae, members)
            raise ReductionError(
                f"nodes {quoted(names)} form a subnetwork with no mass and no fixed node, so its "
                "position is undetermined: add a mass or connect it to a fixed node",
                names,
            )
    if len(Z) == 0:
        return
    # Bipartite incidence: rows = balances of zero-mass nodes, columns = their unknowns.
    col_of = np.full(n, -1)
    col_of[roles.first_order] = np.arange(len(roles.first_order))
    col_of[roles.algebraic] = len(roles.first_order) + np.arange(len(roles.algebraic))
    inc = (
        sp.hstack([dae.depends_v[Z][:, roles.first_order], dae.depends_x[Z][:, roles.algebraic]])
        .tocsr()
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
