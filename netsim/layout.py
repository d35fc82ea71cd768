"""The named layout of a reduced network's state vector, shared by every module.

``y = [x_I, v_I, x_Z1, z, E_dissipated, W_sources]``:

* ``x_I``, ``v_I``: positions [m] and velocities [m/s] of the inertial nodes;
* ``x_Z1``: positions [m] of the first-order zero-mass nodes, in node order, but for the
  roots of floating groups (see :mod:`netsim.structure`), whose positions are algebraic: a
  member of a floating group holds its position relative to its group's root.  So ``x_Z1``
  holds one state fewer than there are first-order nodes for each floating group (``x_j2 -
  x_j1`` for spring, joint j1, damper, joint j2, spring); ``ReducedODE.roles.first_order_states``
  names the nodes it holds;
* ``z``: internal states of the elements (their own units);
* ``E_dissipated``, ``W_sources``: the energy turned into heat and the work done by sources
  since t = 0 [J], quadratures integrated with the motion.

``motion`` is ``[x_I, v_I, x_Z1]``, the part an exact linear solution propagates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StateLayout:
    """Where each part of the state vector sits (counts: inertial nodes, first-order states,
    internal states)."""

    n_inertial: int
    n_first_order: int
    n_internal: int

    @property
    def x_I(self) -> slice:
        return slice(0, self.n_inertial)

    @property
    def v_I(self) -> slice:
        return slice(self.n_inertial, 2 * self.n_inertial)

    @property
    def x_Z1(self) -> slice:
        return slice(2 * self.n_inertial, self.n_motion)

    @property
    def z(self) -> slice:
        return slice(self.n_motion, self.n_motion + self.n_internal)

    @property
    def energies(self) -> slice:
        """``[E_dissipated, W_sources]``."""
        return slice(self.size - 2, self.size)

    @property
    def E_dissipated(self) -> int:
        return self.size - 2

    @property
    def W_sources(self) -> int:
        return self.size - 1

    @property
    def n_motion(self) -> int:
        return 2 * self.n_inertial + self.n_first_order

    @property
    def motion(self) -> slice:
        return slice(0, self.n_motion)

    @property
    def size(self) -> int:
        return self.n_motion + self.n_internal + 2

    def pack(self, x_I, v_I, x_Z1, z, energies) -> np.ndarray:
        """The state vector from its parts (1-D arrays; ``energies`` = [E_dissipated,
        W_sources])."""
        return np.concatenate([x_I, v_I, x_Z1, z, energies]).astype(float)

    def empty(self, k: int) -> np.ndarray:
        """A zero state matrix of k instants (columns)."""
        return np.zeros((self.size, k))
