"""Nonlinear two-node elements (SI units, signs as in ``base``)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from netsim.elements.base import Parameter, TwoNodeElement, register


@register
class ElastoPlasticSpring(TwoNodeElement):
    """Elastic-perfectly-plastic spring: ``f = k (d - z)`` [N] with ``|f| <= F_y``.

    ``k`` [N/m] elastic stiffness, ``F_y`` [N] yield force.  The internal state ``z`` [m] is the
    permanent set: it follows the deflection (``dz/dt = rate``) while the spring yields (``|f|`` at
    ``F_y`` and loading further), and stays put otherwise, so unloading is elastic.  The energy
    ``F_y |rate|`` of yielding is dissipated, ``f^2 / 2k`` is stored.
    """

    type_name = "elastoplastic-spring"
    parameters = (
        Parameter("k", "N/m", "elastic stiffness", positive=True),
        Parameter("F_y", "N", "yield force", positive=True),
    )
    deflection_dependent: ClassVar[bool] = True
    linear: ClassVar[bool] = False
    n_states: ClassVar[int] = 1

    def law(self, d, rate, z, t):
        # clipped so that round-off in the state cannot lift the force above the yield force
        return np.clip(self.p["k"] * (d - z[:, 0, :]), -self.p["F_y"], self.p["F_y"])

    def law_jacobian(self, d, rate, z, t):
        elastic = np.abs(self.p["k"] * (d - z[:, 0, :])) < self.p["F_y"]
        return np.where(elastic, self.p["k"], 0.0), 0.0

    def _yield_rate(self, x, v, z):
        d, rate = self.A @ x, self.A @ v
        f = self.p["k"] * (d - z[:, 0, :])
        yielding = (np.abs(f) >= self.p["F_y"]) & (rate * np.sign(f) > 0)
        return np.where(yielding, rate, 0.0), d

    def state_rate(self, x, v, z, t):
        return self._yield_rate(x, v, z)[0][:, None, :]

    def stored_energy(self, x, z):
        f = self.law(self.A @ x, None, z, None)
        return np.sum(f**2 / (2 * self.p["k"]), axis=0)

    def dissipated_power(self, x, v, z, t):
        zdot, d = self._yield_rate(x, v, z)
        return np.sum(self.law(d, None, z, t) * zdot, axis=0)
