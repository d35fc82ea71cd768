"""Contact laws of the impact literature: Hertzian stiffness with hysteresis damping whose
coefficient follows from a coefficient of restitution and the velocity at impact (SI units,
signs as in :mod:`netsim.elements.base`).

Both laws are modal (open, closed): the velocity at impact is taken afresh at every closing,
which the run loop of :mod:`netsim.solve` locates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from netsim.elements.base import Output, Parameter, TwoNodeElement, register


@dataclass(frozen=True)
class Bounded(Parameter):
    """A :class:`Parameter` with an upper bound ``maximum`` (inclusive) as well."""

    maximum: float | None = None

    def check(self, value) -> str | None:
        problem = super().check(value)
        if problem is None and self.maximum is not None and value > self.maximum:
            unit = f" {self.unit}" if self.unit else ""
            return f"{self.name} must be <= {self.maximum:g}{unit}, got {value:g}"
        return problem


class ImpactContact(TwoNodeElement):
    """Compression-only Hertzian contact with hysteresis damping (a base, not registered).

    Penetration ``p = d - gap`` [m] with ``d = x_from - x_to`` (``gap`` > 0 a clearance, < 0 an
    initial interference) and its rate ``p' = rate = v_from - v_to`` [m/s].  Closed::

        f = k p^n (1 + D p')    [N], compression positive,    D = factor(e) / v_i  [s/m]

    with ``v_i`` [m/s] the penetration rate at the instant the contact closed (the velocity at
    impact), taken at *each* closing, and no less than ``v_min``.  Open: ``f = 0`` exactly.

    Transitions (``modes`` open, closed; two guards):

    * open -> closed where ``p`` rises through zero; ``v_i`` is taken there;
    * closed -> open where the force falls to zero, which happens in one of two ways: ``p``
      falls through zero (the bodies part: the force vanishes with ``p^n``), or ``1 + D p'``
      falls through zero while ``p > 0`` (a separation faster than ``1/D``, where the law would
      pull): a compression-only contact lets go there, and the energy ``k p^(n+1)/(n+1)`` still
      stored is lost as heat (the massless contact zone relaxes without touching), as for
      ``contact``.  Which one comes first depends on the law and the motion (see the
      subclasses).

    Energy: stored ``k p^(n+1) / (n+1)`` [J]; dissipated power ``k p^n D p'^2`` [W] (>= 0), so
    ``f p' = d/dt(stored) + dissipated`` exactly while closed.  Outputs: ``mode`` (0 open,
    1 closed), ``penetration`` [m], ``v_impact`` [m/s] (``v_i`` of the present contact).
    """

    parameters = (
        Parameter("k", "", "contact stiffness in N/m^n (an SI number: its unit depends on n)",
                  positive=True),
        Parameter("n", "", "exponent of the penetration (1.5: Hertz)", default=1.5, minimum=1.0),
        Bounded("e", "", "coefficient of restitution, 0 < e <= 1", positive=True, maximum=1.0),
        Parameter("gap", "m", "clearance (negative: initial interference)", default=0.0),
        Parameter("v_min", "m/s", "least velocity at impact in D (a closing at rest has finite "
                  "damping)", default=1e-3, positive=True),
    )
    deflection_dependent: ClassVar[bool] = True
    rate_dependent: ClassVar[bool] = True
    modes = ("open", "closed")
    n_guards = 2
    declared_outputs = (
        *TwoNodeElement.declared_outputs,
        Output("mode", "", "0 open, 1 closed"),
        Output("penetration", "m", "d - gap (touching while the contact is closed)"),
        Output("v_impact", "m/s", "velocity at impact of the present (last) contact"),
    )

    @staticmethod
    def factor(e: np.ndarray) -> np.ndarray:
        """``D v_i`` [-] as a function of the coefficient of restitution ``e``."""
        raise NotImplementedError

    def __init__(self, names, nodes, params, n_nodes):
        super().__init__(names, nodes, params, n_nodes)
        self.held["v_impact"] = np.ones(len(names))

    @property
    def linear(self) -> bool:  # type: ignore[override]
        return not np.any(self.mode == 1)  # open: f = 0, a segment the exact path can take

    def _closed(self) -> np.ndarray:
        return (self.mode == 1)[:, None]

    def _damping(self) -> np.ndarray:
        """``D`` [s/m] per instance, (n, 1)."""
        return self.factor(self.p["e"]) / self.held["v_impact"][:, None]

    def _parts(self, d):
        """(penetration p [m] clipped at 0, k p^n [N]) while closed, zero while open, (n, k)."""
        p = np.where(self._closed(), np.maximum(d - self.p["gap"], 0.0), 0.0)
        return p, self.p["k"] * p ** self.p["n"]

    def law(self, d, rate, z, t):
        _, spring = self._parts(d)
        return spring * (1.0 + self._damping() * rate)

    def law_jacobian(self, d, rate, z, t):
        p, spring = self._parts(d)
        k, n, D = self.p["k"], self.p["n"], self._damping()
        slope = np.where(p > 0, k * n * np.where(p > 0, p, 1.0) ** (n - 1), 0.0)
        return slope * (1.0 + D * rate), spring * D

    def depends(self):
        closed = self.mode == 1
        return closed, closed & (self.p["e"][:, 0] < 1)

    def start_modes(self, x, v):
        d, rate = self.A @ x, self.A @ v
        p = d - self.p["gap"][:, 0]
        self.held["v_impact"] = np.maximum(rate, self.p["v_min"][:, 0])
        damp = 1.0 + self._damping()[:, 0] * rate
        closed = ((p > 0) & (damp > 0)) | ((p == 0) & (rate > 0))
        self.held["mode"] = closed.astype(np.int64)

    def guards(self, x, v, t):
        d, rate = self.A @ x, self.A @ v
        closed = self._closed()
        p = d - self.p["gap"]
        first = np.where(closed, p, -p)
        second = np.where(closed, 1.0 + self._damping() * rate, 1.0)
        return np.stack(np.broadcast_arrays(first, second), axis=1)

    def transition(self, i, guard, x, v):
        if self.mode[i] == 0:
            if guard == 0:  # it closes: the velocity at impact of this contact
                rate = float(self.A[i] @ v)
                self.held["v_impact"][i] = max(rate, float(self.p["v_min"][i, 0]))
                self.mode[i] = 1
            return 0.0
        p = max(float(self.A[i] @ x) - float(self.p["gap"][i, 0]), 0.0)
        n = float(self.p["n"][i, 0])
        self.mode[i] = 0
        return float(self.p["k"][i, 0]) * p ** (n + 1) / (n + 1)

    def stored_energy(self, x, z):
        p, spring = self._parts(self.A @ x)
        return np.sum(spring * p / (self.p["n"] + 1), axis=0)

    def dissipated_power(self, x, v, z, t):
        rate = self.A @ v
        _, spring = self._parts(self.A @ x)
        return np.sum(spring * self._damping() * rate**2, axis=0)

    def outputs(self, x, v, a, z, t):
        out = super().outputs(x, v, a, z, t)
        k = x.shape[1]
        out["mode"] = np.repeat(self.mode[:, None].astype(float), k, axis=1)
        out["penetration"] = out["d"] - self.p["gap"]
        out["v_impact"] = np.repeat(self.held["v_impact"][:, None], k, axis=1)
        return out


@register
class HuntCrossley(ImpactContact):
    """Hunt-Crossley contact: ``f = k p^n (1 + D p')``, ``D = 3 (1 - e) / (2 v_i)``.

    K. H. Hunt and F. R. E. Crossley, "Coefficient of restitution interpreted as damping in
    vibroimpact", ASME Journal of Applied Mechanics 42(2), 440-445 (1975).  Their damping
    coefficient ``lambda = 3 k (1 - e) / (2 v_i)`` is derived to first order in ``1 - e``, for
    ``e`` near 1: the coefficient of restitution of a free impact is ``e + O((1 - e)^2)``
    (e = 0.9 gives 0.9090, e = 0.95 gives 0.9524 with n = 1.5; tests/test_impact_laws.py).

    Units and signs: penetration ``p = x_from - x_to - gap`` [m], its rate ``p'`` [m/s], ``k``
    [N/m^n], ``v_i`` [m/s] the penetration rate at each closing, ``f`` [N] compression
    positive, zero while open.  The contact opens where ``p`` falls through zero or, first,
    where ``1 + D p'`` does (``f`` would pull).  A free impact never opens early (its
    separation velocity ``v_s`` keeps ``D v_s < 0.73`` for every ``0 < e <= 1`` with
    n = 1.5): only a separation driven faster than ``2 v_i / (3 (1 - e))`` does.  See
    :class:`ImpactContact` for the modes and the energy account.
    """

    type_name = "hunt-crossley"

    @staticmethod
    def factor(e):
        return 1.5 * (1.0 - e)


@register
class LankaraniNikravesh(ImpactContact):
    """Lankarani-Nikravesh contact: ``f = k p^n (1 + D p')``, ``D = 3 (1 - e^2) / (4 v_i)``.

    H. M. Lankarani and P. E. Nikravesh, "A contact force model with hysteresis damping for
    impact analysis of multibody systems", ASME Journal of Mechanical Design 112(3), 369-376
    (1990).  Their hysteresis damping factor ``3 k (1 - e^2) / (4 v_i)`` follows from an
    energy balance that assumes the energy dissipated small against the largest elastic energy
    (``e`` near 1): the coefficient of restitution of a free impact is ``e + O((1 - e)^2)``
    (e = 0.9 gives 0.9132, e = 0.95 gives 0.9535 with n = 1.5; tests/test_impact_laws.py).

    Units and signs: penetration ``p = x_from - x_to - gap`` [m], its rate ``p'`` [m/s], ``k``
    [N/m^n], ``v_i`` [m/s] the penetration rate at each closing, ``f`` [N] compression
    positive, zero while open.  The contact opens where ``p`` falls through zero or, first,
    where ``1 + D p'`` does (``f`` would pull).  A free impact never opens early (the
    separation is slower than the impact, and ``D v_i <= 3/4``): only a separation driven
    faster than ``4 v_i / (3 (1 - e^2))`` does.  See :class:`ImpactContact` for the modes
    and the energy account.
    """

    type_name = "lankarani-nikravesh"

    @staticmethod
    def factor(e):
        return 0.75 * (1.0 - e * e)
