"""The rigid link: two nodes that move as one (SI units, signs as in ``base``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from netsim.elements.base import TwoNodeElement, register


@register
class RigidLink(TwoNodeElement):
    """Rigid link: nodes ``from`` and ``to`` move together, at their initial separation.

    It has no law: the assembler contracts the two nodes into one (their masses add; see
    :mod:`netsim.assemble`), so it adds no state and no stiffness.  Its force ``f`` [N],
    compression positive (it pushes ``from`` toward -x and ``to`` toward +x), is an output,
    taken after the solve from the force balance of the side of the link away from the node
    the linked group moves with: ``f = sum over that side of (F - M a)`` for the ``from`` side,
    the negative for the ``to`` side, with ``F`` [N] the forces of the other elements on its
    nodes and ``M a`` their inertia.  ``d = x_from - x_to`` [m] is constant.  It stores and
    dissipates nothing: its two ends move at one velocity, so it does no work.
    """

    type_name = "rigid-link"
    parameters = ()

    def __init__(self, names, nodes, params, n_nodes):
        super().__init__(names, nodes, params, n_nodes)
        self._link_forces: Callable[..., np.ndarray] | None = None
        self.bound_to: Any = None

    def bind(self, link_forces: Callable[..., np.ndarray], owner: Any = None) -> None:
        """Give the link the function of the assembled network ``owner`` (the DAE of the
        present modes) that computes its forces [N] from the motion: ``link_forces(x, v, a,
        t)`` -> (n_instances, k)."""
        self._link_forces = link_forces
        self.bound_to = owner

    def law(self, d, rate, z, t):
        return np.zeros_like(d)

    def law_jacobian(self, d, rate, z, t):
        return 0.0, 0.0

    def outputs(self, x, v, a, z, t) -> dict[str, Any]:
        if self._link_forces is None:
            raise RuntimeError("a rigid link's force needs the assembled network (assemble)")
        return {"f": self._link_forces(x, v, a, t), "d": self.A @ x}
