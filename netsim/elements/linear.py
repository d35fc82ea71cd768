"""Linear two-node elements: spring, damper, inerter (units SI, signs as in ``base``)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import scipy.sparse as sp

from netsim.elements.base import Parameter, TwoNodeElement, register


@register
class Spring(TwoNodeElement):
    """Linear spring: ``f = k (d + length)`` [N], compression positive.

    ``k`` [N/m] stiffness; ``length`` [m] free length, the node separation ``x_to - x_from`` at
    which the spring carries no force (0: unstressed when the two nodes coincide, the paper's
    convention where every position is measured from first contact).
    """

    type_name = "spring"
    parameters = (
        Parameter("k", "N/m", "stiffness", positive=True),
        Parameter("length", "m", "free length (node separation at zero force)", default=0.0),
    )
    deflection_dependent: ClassVar[bool] = True

    def law(self, d, rate, z, t):
        return self.p["k"] * (d + self.p["length"])

    def law_jacobian(self, d, rate, z, t):
        return self.p["k"], 0.0

    def stored_energy(self, x, z):
        return 0.5 * np.sum(self.p["k"] * (self.A @ x + self.p["length"]) ** 2, axis=0)


@register
class Damper(TwoNodeElement):
    """Linear viscous damper: ``f = c rate`` [N]; ``c`` [N s/m] damping coefficient."""

    type_name = "damper"
    parameters = (Parameter("c", "N*s/m", "damping coefficient", positive=True),)
    rate_dependent: ClassVar[bool] = True

    def law(self, d, rate, z, t):
        return self.p["c"] * rate

    def law_jacobian(self, d, rate, z, t):
        return 0.0, self.p["c"]

    def dissipated_power(self, x, v, z, t):
        return np.sum(self.p["c"] * (self.A @ v) ** 2, axis=0)


@register
class Inerter(TwoNodeElement):
    """Ideal inerter: ``f = b (a_from - a_to)`` [N]; ``b`` [kg] inertance.

    It adds ``b`` to the network's mass matrix instead of a force law, so its nodes become
    inertial (second-order) nodes.  Its kinetic energy ``b rate^2 / 2`` is counted as kinetic.
    """

    type_name = "inerter"
    parameters = (Parameter("b", "kg", "inertance", positive=True),)

    def law(self, d, rate, z, t):
        return np.zeros_like(d)

    def law_jacobian(self, d, rate, z, t):
        return 0.0, 0.0

    def outputs(self, x, v, a, z, t):
        return {"f": self.p["b"] * (self.A @ a), "d": self.A @ x}

    def mass_matrix(self):
        A = self.A_sparse
        return (A.T @ sp.diags(self.p["b"][:, 0]) @ A).tocsr()
