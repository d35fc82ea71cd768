"""Hysteretic springs with internal states (SI units, signs as in :mod:`netsim.elements.base`)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from netsim.elements.base import Output, Parameter, TwoNodeElement, register
from netsim.elements.impact import Bounded


@register
class BoucWen(TwoNodeElement):
    """Bouc-Wen hysteretic spring: ``f = alpha k d + (1 - alpha) k d_y z``, ``k = F_y / d_y``.

    Deflection ``d = x_from - x_to`` [m], its rate ``rate = v_from - v_to`` [m/s], force ``f``
    [N] compression positive.  The hysteretic variable ``z`` [-] (an internal state, 0 at the
    start whatever the initial deflection) follows the standard form (Wen 1976)::

        dz/dt = (A rate - beta |rate| |z|^(n-1) z - gamma rate |z|^n) / d_y

    Parameters: ``F_y`` [N] yield force, ``d_y`` [m] yield deflection, ``alpha`` [-] ratio of
    post-yield to elastic stiffness (0 <= alpha <= 1), and the shape parameters ``A`` [-]
    (> 0), ``beta`` [-] (>= 0), ``gamma`` [-], ``n`` [-] (> 0) with the usual defaults
    ``A = 1, beta = gamma = 0.5, n = 1``.  With ``beta + gamma > 0``, ``|z|`` tends to
    ``z_u = (A / (beta + gamma))^(1/n)`` under monotone loading (1 with the defaults: the
    hysteretic force then saturates at ``(1 - alpha) F_y``); ``n`` sets how sharp the yield
    is (large ``n``: bilinear).

    Energy (exact: ``stored' + dissipated = f rate`` at every instant, from the law of z):

    * stored: ``alpha k d^2 / 2 + (1 - alpha) k d_y^2 z^2 / (2 A)`` [J];
    * dissipated power: ``(1 - alpha) k d_y / A |z|^n (beta |rate| |z| + gamma rate z)`` [W],
      >= 0 when ``|gamma| <= beta`` (the thermodynamically admissible range, Erlicher and
      Point 2004); outside it the account still closes, but part of the "dissipated" energy
      comes back.

    Over a closed loop (z back to its value) the stored energy returns, so the dissipated
    energy equals the area of the force-deflection loop.  Outputs: ``z`` [-].
    """

    type_name = "bouc-wen"
    parameters = (
        Parameter("F_y", "N", "yield force", positive=True),
        Parameter("d_y", "m", "yield deflection (k = F_y / d_y)", positive=True),
        Bounded("alpha", "", "post-yield stiffness ratio", default=0.0, minimum=0.0, maximum=1.0),
        Parameter("A", "", "shape parameter A", default=1.0, positive=True),
        Parameter("beta", "", "shape parameter beta", default=0.5, minimum=0.0),
        Parameter("gamma", "", "shape parameter gamma", default=0.5),
        Parameter("n", "", "shape parameter n (sharpness of yield)", default=1.0, positive=True),
    )
    deflection_dependent: ClassVar[bool] = True
    linear: ClassVar[bool] = False
    n_states: ClassVar[int] = 1
    declared_states = (Output("z", "", "hysteretic variable (hysteretic force / ((1-alpha) F_y))"),)
    declared_outputs = (*TwoNodeElement.declared_outputs, *declared_states)

    @classmethod
    def check_values(cls, params: dict[str, Any]) -> str | None:
        if params["beta"] + params["gamma"] <= 0:
            # then |z| grows without bound under monotone loading: no yield, F_y means nothing
            return (
                f"beta + gamma = {params['beta'] + params['gamma']:g}: it must be > 0 for the "
                "hysteretic force to saturate at a yield level (e.g. beta = gamma = 0.5)"
            )
        return None

    def __init__(self, names, nodes, params, n_nodes):
        super().__init__(names, nodes, params, n_nodes)
        self._k = self.p["F_y"] / self.p["d_y"]  # elastic stiffness [N/m], (n, 1)

    def _z(self, z: np.ndarray) -> np.ndarray:
        return z[:, 0, :]

    def law(self, d, rate, z, t):
        a = self.p["alpha"]
        return a * self._k * d + (1.0 - a) * self._k * self.p["d_y"] * self._z(z)

    def law_jacobian(self, d, rate, z, t):
        return self.p["alpha"] * self._k, 0.0

    def state_rate(self, x, v, z, t):
        rate = self.A @ v
        zz = self._z(z)
        p = self.p
        power = np.abs(zz) ** p["n"]  # |z|^n; |z|^(n-1) z = sign(z) |z|^n
        dz = (p["A"] * rate - power * (p["beta"] * np.abs(rate) * np.sign(zz) + p["gamma"] * rate))
        return (dz / p["d_y"])[:, None, :]

    def stored_energy(self, x, z):
        p, d, zz = self.p, self.A @ x, self._z(z)
        hyst = (1.0 - p["alpha"]) * self._k * p["d_y"] ** 2 * zz**2 / (2.0 * p["A"])
        return np.sum(0.5 * p["alpha"] * self._k * d**2 + hyst, axis=0)

    def dissipated_power(self, x, v, z, t):
        p, rate, zz = self.p, self.A @ v, self._z(z)
        scale = (1.0 - p["alpha"]) * self._k * p["d_y"] / p["A"]
        shape = p["beta"] * np.abs(rate * zz) + p["gamma"] * rate * zz
        return np.sum(scale * np.abs(zz) ** p["n"] * shape, axis=0)

    def outputs(self, x, v, a, z, t):
        out = super().outputs(x, v, a, z, t)
        out["z"] = self._z(z)
        return out
