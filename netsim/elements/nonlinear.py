"""Nonlinear two-node elements (SI units, signs as in ``base``)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from netsim.elements.base import Output, Parameter, TwoNodeElement, register


@register
class ElastoPlasticSpring(TwoNodeElement):
    """Elastic-perfectly-plastic spring: ``f = k (d - set)`` [N] with ``|f| <= F_y``.

    ``k`` [N/m] elastic stiffness, ``F_y`` [N] yield force.  Yield is a mode: the spring is
    ``elastic`` (``f = k (d - set)``), ``yielding+`` (``f = F_y`` while the deflection grows)
    or ``yielding-`` (``f = -F_y``).  It yields where ``|f|`` reaches ``F_y``, and turns elastic
    again where the deflection rate reverses, with the permanent set ``set`` [m] it has then.
    Every mode is linear, so yield times are exact on the exact path and every time-stepper
    sees smooth segments.  Energy: ``f^2 / 2k`` stored, ``F_y |rate|`` dissipated while it
    yields.  Outputs: ``permanent_set`` [m], ``mode`` (0 elastic, 1 yielding+, 2 yielding-).
    """

    type_name = "elastoplastic-spring"
    parameters = (
        Parameter("k", "N/m", "elastic stiffness", positive=True),
        Parameter("F_y", "N", "yield force", positive=True),
    )
    deflection_dependent: ClassVar[bool] = True
    modes = ("elastic", "yielding+", "yielding-")
    n_guards = 2
    declared_outputs = (
        *TwoNodeElement.declared_outputs,
        Output("permanent_set", "m", "deflection at which the spring unloads to zero force"),
        Output("mode", "", "0 elastic, 1 yielding+ (compression), 2 yielding- (tension)"),
    )

    def __init__(self, names, nodes, params, n_nodes):
        super().__init__(names, nodes, params, n_nodes)
        self.held["set"] = np.zeros(len(names))

    def _sign(self) -> np.ndarray:
        """0 elastic, +1 yielding+, -1 yielding-, (n, 1)."""
        return np.select([self.mode == 1, self.mode == 2], [1.0, -1.0], 0.0)[:, None]

    def law(self, d, rate, z, t):
        s = self._sign()
        return np.where(s == 0, self.p["k"] * (d - self.held["set"][:, None]), s * self.p["F_y"])

    def law_jacobian(self, d, rate, z, t):
        return np.where(self._sign() == 0, self.p["k"], 0.0), 0.0

    def depends(self):
        return self.mode == 0, np.zeros(len(self), dtype=bool)

    def start_modes(self, x, v):
        f, rate = self.p["k"][:, 0] * (self.A @ x), self.A @ v
        fy = self.p["F_y"][:, 0]
        self.held["set"] = np.zeros(len(self))
        self.held["mode"] = np.select([(f >= fy) & (rate > 0), (f <= -fy) & (rate < 0)], [1, 2], 0)

    def guards(self, x, v, t):
        d, rate = self.A @ x, self.A @ v
        f = self.law(d, rate, None, t)
        s = self._sign()
        fy = self.p["F_y"]
        first = np.where(s == 0, fy - f, s * rate)  # elastic: yield in compression
        second = np.where(s == 0, fy + f, 1.0)  # elastic: yield in tension
        return np.stack(np.broadcast_arrays(first, second), axis=1)

    def transition(self, i, guard, x, v):
        mode = int(self.mode[i])
        if mode == 0:
            self.mode[i] = 1 if guard == 0 else 2
        else:
            d = float(self.A[i] @ x)
            sign = 1.0 if mode == 1 else -1.0
            self.held["set"][i] = d - sign * float(self.p["F_y"][i, 0] / self.p["k"][i, 0])
            self.mode[i] = 0
        return 0.0

    def stored_energy(self, x, z):
        f = self.law(self.A @ x, None, z, None)
        return np.sum(f**2 / (2 * self.p["k"]), axis=0)

    def dissipated_power(self, x, v, z, t):
        s = self._sign()
        return np.sum(np.where(s == 0, 0.0, s * self.p["F_y"] * (self.A @ v)), axis=0)

    def outputs(self, x, v, a, z, t):
        out = super().outputs(x, v, a, z, t)
        s = self._sign()
        moving = out["d"] - s * self.p["F_y"] / self.p["k"]
        out["permanent_set"] = np.where(s == 0, self.held["set"][:, None], moving)
        out["mode"] = np.repeat(self.mode[:, None].astype(float), x.shape[1], axis=1)
        return out
