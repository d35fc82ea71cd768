"""Contact elements: forces in compression only (SI units, signs as in ``base``).

``elastic-gap`` is smooth and needs no events; ``contact`` has discrete modes (open, closed)
whose transitions the run loop of :mod:`netsim.solve` locates exactly.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from netsim.elements.base import Output, Parameter, TwoNodeElement, register


@register
class ElasticGap(TwoNodeElement):
    """Elastic gap: a spring and damper in compression only, never pulling (no events).

    The penetration is ``p = d - gap`` [m], with ``d = x_from - x_to`` the deflection and
    ``gap`` [m] the clearance at which the bodies touch (positive: a clearance, negative: an
    initial interference).  With ``rate = v_from - v_to`` [m/s]::

        p <= 0:  f = 0
        p >  0:  f_c = k p,  f_d = clip(c rate, -f_c, f_c),  f = f_c + f_d

    ``k`` [N/m] contact stiffness (> 0), ``c`` [N s/m] contact damping (>= 0).  The force ``f``
    [N] is positive in compression and never negative: limiting the damping force to the spring
    force keeps a separating contact from pulling the bodies back.  ``f`` is continuous (zero at
    ``p = 0``), so the time-steppers need no event at touch-down or lift-off; its derivatives
    jump there.  ``k p^2 / 2`` is stored, ``f_d rate`` (>= 0: ``f_d`` has the sign of ``rate``)
    is dissipated.

    The law of the Modelica Standard Library's
    ``Modelica.Mechanics.Translational.Components.ElastoGap`` with its exponent ``n = 1``.
    """

    type_name = "elastic-gap"
    parameters = (
        Parameter("k", "N/m", "contact stiffness", positive=True),
        Parameter("c", "N*s/m", "contact damping", default=0.0, minimum=0.0),
        Parameter("gap", "m", "clearance before contact (negative: interference)", default=0.0),
    )
    deflection_dependent: ClassVar[bool] = True
    rate_dependent: ClassVar[bool] = True
    linear: ClassVar[bool] = False

    def _parts(self, d: np.ndarray, rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(spring force f_c, damping force f_d) [N], both zero out of contact, (n, k)."""
        f_c = self.p["k"] * np.maximum(d - self.p["gap"], 0.0)
        return f_c, np.clip(self.p["c"] * rate, -f_c, f_c)

    def law(self, d, rate, z, t):
        f_c, f_d = self._parts(d, rate)
        return f_c + f_d

    def law_jacobian(self, d, rate, z, t):
        k, c = self.p["k"], self.p["c"]
        f_c = k * (d - self.p["gap"])
        f_d = c * rate
        touching = f_c > 0
        # inside the clip f = k p + c rate; at its top f = 2 k p, at its bottom f = 0
        inside = touching & (np.abs(f_d) < f_c)
        top = touching & (f_d >= f_c)
        dfd = np.where(inside, k, np.where(top, 2 * k, 0.0))
        dfr = np.where(inside, c, 0.0)
        return dfd, dfr

    def stored_energy(self, x, z):
        p = np.maximum(self.A @ x - self.p["gap"], 0.0)
        return np.sum(0.5 * self.p["k"] * p**2, axis=0)

    def dissipated_power(self, x, v, z, t):
        rate = self.A @ v
        return np.sum(self._parts(self.A @ x, rate)[1] * rate, axis=0)


@register
class Contact(TwoNodeElement):
    """Unilateral contact: a spring ``k`` [N/m] and damper ``c`` [N s/m] that push, never pull.

    Penetration ``p = d - gap`` [m] with ``d = x_from - x_to``; a positive ``gap`` is a
    clearance, a negative one an initial interference.  Closed: ``f = k p + c rate`` [N],
    compression positive.  Open: ``f = 0`` exactly.  The contact opens where its force falls
    through zero (not where the penetration does: a damped contact lets go while it is still
    compressed, and the energy ``k p^2 / 2`` its spring still holds is lost as heat, as the
    massless contact zone relaxes without touching), and closes where the penetration rises
    through zero.  Outputs: ``mode`` (0 open, 1 closed) and ``penetration`` [m].
    """

    type_name = "contact"
    parameters = (
        Parameter("k", "N/m", "contact stiffness", positive=True),
        Parameter("c", "N*s/m", "contact damping", default=0.0, minimum=0.0),
        Parameter("gap", "m", "clearance (negative: initial interference)", default=0.0),
    )
    deflection_dependent: ClassVar[bool] = True
    rate_dependent: ClassVar[bool] = True
    modes = ("open", "closed")
    n_guards = 1
    declared_outputs = (
        *TwoNodeElement.declared_outputs,
        Output("mode", "", "0 open, 1 closed"),
        Output("penetration", "m", "d - gap (touching while the contact is closed)"),
    )

    def _closed(self) -> np.ndarray:
        return (self.mode == 1)[:, None]

    def _force(self, d, rate):
        return self.p["k"] * (d - self.p["gap"]) + self.p["c"] * rate

    def law(self, d, rate, z, t):
        return np.where(self._closed(), self._force(d, rate), 0.0)

    def law_jacobian(self, d, rate, z, t):
        closed = self._closed()
        return np.where(closed, self.p["k"], 0.0), np.where(closed, self.p["c"], 0.0)

    def depends(self):
        closed = self.mode == 1
        return closed, closed & (self.p["c"][:, 0] > 0)

    def start_modes(self, x, v):
        d, rate = self.A @ x, self.A @ v
        p = d - self.p["gap"][:, 0]
        f = self._force(d[:, None], rate[:, None])[:, 0]
        closed = ((p > 0) & (f >= 0)) | ((p == 0) & (rate > 0))
        self.held["mode"] = closed.astype(np.int64)

    def guards(self, x, v, t):
        d, rate = self.A @ x, self.A @ v
        g = np.where(self._closed(), self._force(d, rate), -(d - self.p["gap"]))
        return g[:, None, :]

    def transition(self, i, guard, x, v):
        if self.mode[i] == 1:
            p = float(self.A[i] @ x) - float(self.p["gap"][i, 0])
            self.mode[i] = 0
            return 0.5 * float(self.p["k"][i, 0]) * p * p
        self.mode[i] = 1
        return 0.0

    def stored_energy(self, x, z):
        p = self.A @ x - self.p["gap"]
        return np.sum(np.where(self._closed(), 0.5 * self.p["k"] * p**2, 0.0), axis=0)

    def dissipated_power(self, x, v, z, t):
        rate = self.A @ v
        return np.sum(np.where(self._closed(), self.p["c"] * rate**2, 0.0), axis=0)

    def outputs(self, x, v, a, z, t):
        out = super().outputs(x, v, a, z, t)
        out["mode"] = np.repeat(self.mode[:, None].astype(float), x.shape[1], axis=1)
        out["penetration"] = out["d"] - self.p["gap"]
        return out
