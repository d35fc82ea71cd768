"""Contact elements: forces in compression only (SI units, signs as in ``base``)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from netsim.elements.base import Parameter, TwoNodeElement, register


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
