"""netsim-cubic-spring: one element type, ``cubic-spring``, added to netsim by a plugin.

The class below is registered by the entry point in this distribution's ``pyproject.toml``
(group ``netsim.elements``, ``cubic-spring = "netsim_cubic_spring:CubicSpring"``): netsim loads
it the first time a model file or ``netsim elements`` asks for a type it does not know.  It is
deliberately *not* decorated with ``netsim.elements.register``, so that the entry point is the
one way in and netsim's check against a name already taken applies to it.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from netsim.elements import Parameter, TwoNodeElement

__all__ = ["CubicSpring"]
__version__ = "0.1.0"


class CubicSpring(TwoNodeElement):
    """Hardening cubic spring: ``f = k1 d + k3 d^3`` [N], compression positive.

    ``d = x_from - x_to`` [m] is the deflection, positive when ``from`` closes in on ``to``
    (netsim's sign convention, see ``netsim.elements.base``); ``f`` [N] pushes ``from`` toward
    -x and ``to`` toward +x when positive.  ``k1`` [N/m] is the stiffness at zero deflection,
    ``k3`` [N/m^3] >= 0 the cubic hardening coefficient (0 gives netsim's linear ``spring``).

    The law is odd in ``d``, so the spring pulls in tension as it pushes in compression (a
    bilateral spring, like ``spring``).  Tangent stiffness ``df/dd = k1 + 3 k3 d^2`` [N/m];
    ``f`` does not depend on the rate.  Stored energy ``k1 d^2 / 2 + k3 d^4 / 4`` [J]; it
    dissipates nothing.

    A mass ``m`` [kg] striking it at ``V0`` [m/s] (the other node fixed) reaches its largest
    deflection ``C`` where the stored energy equals ``m V0^2 / 2``:
    ``C^2 = (sqrt(k1^2 + 2 k3 m V0^2) - k1) / k3`` [m^2].
    """

    type_name = "cubic-spring"
    parameters = (
        Parameter("k1", "N/m", "stiffness at zero deflection", positive=True),
        Parameter("k3", "N/m^3", "cubic hardening coefficient", minimum=0.0),
    )
    deflection_dependent: ClassVar[bool] = True
    linear: ClassVar[bool] = False  # the tangent stiffness changes with the deflection

    def law(self, d: np.ndarray, rate: np.ndarray, z: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Force [N] (compression positive) from the deflection ``d`` [m], shape (n, k)."""
        return d * (self.p["k1"] + self.p["k3"] * d * d)

    def law_jacobian(
        self, d: np.ndarray, rate: np.ndarray, z: np.ndarray, t: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """(df/dd [N/m], df/drate [N s/m]): analytic, so Newton steps and implicit solvers
        get the exact tangent instead of a central difference."""
        return self.p["k1"] + 3.0 * self.p["k3"] * d * d, 0.0

    def stored_energy(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """``sum(k1 d^2 / 2 + k3 d^4 / 4)`` over the instances [J], shape (k,)."""
        d2 = (self.A @ x) ** 2
        return np.sum(d2 * (0.5 * self.p["k1"] + 0.25 * self.p["k3"] * d2), axis=0)
