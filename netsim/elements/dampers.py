"""Nonlinear dampers: a measured force-velocity table and a power law (SI units, signs as in
:mod:`netsim.elements.base`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from netsim import curves
from netsim.elements.base import Parameter, TwoNodeElement, register

# Below this rate a power law with p < 1 is linear (see PowerDamper).
LINEAR_BELOW = 1e-6  # m/s


@dataclass(frozen=True)
class Table(Parameter):
    """A ``kind="curve"`` parameter whose table has the :class:`netsim.curves.Form` ``form``."""

    kind: str = "curve"
    form: curves.Form = curves.RATE


@register
class DamperTable(TwoNodeElement):
    """Damper with a force-velocity table: ``f = F(rate)`` [N], piecewise linear.

    ``rate = v_from - v_to`` [m/s] (positive: the damper is compressed), ``f`` [N] compression
    positive.  ``table`` [m/s, N]: rates strictly increasing, forces never decreasing and 0 N
    at rest (interpolated), so that the damper never gives energy back (``f rate >= 0``); give
    negative rates for its rebound (extension) side.  Between the points ``F`` is interpolated
    linearly, beyond them it is extrapolated linearly along the end segments.  In a model
    file::

        table: {rate: [-2 m/s, 0 m/s, 1 m/s, 5 m/s], force: [-4 kN, 0 N, 6 kN, 10 kN]}
        table: {file: damper.csv, rate_col: v, force_col: F, rate_unit: km/h, force_unit: kN}

    Energy: nothing stored; ``f rate`` [W] dissipated.
    """

    type_name = "damper-table"
    parameters = (Table("table", "", "force-velocity table [m/s, N]"),)
    rate_dependent: ClassVar[bool] = True
    linear: ClassVar[bool] = False

    def __init__(self, names, nodes, params, n_nodes):
        super().__init__(names, nodes, params, n_nodes)
        self._tables = [np.asarray(t, dtype=float) for t in params["table"]]

    def _values(self, rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(force [N], slope [N s/m]) per instance (rows) at rates [m/s] (rows)."""
        f, slope = np.empty(np.shape(rate)), np.empty(np.shape(rate))
        for i, table in enumerate(self._tables):  # each instance has its own table
            f[i], slope[i] = curves.interpolate(table, rate[i])
        return f, slope

    def law(self, d, rate, z, t):
        return self._values(np.broadcast_to(rate, np.shape(d)))[0]

    def law_jacobian(self, d, rate, z, t):
        return 0.0, self._values(np.broadcast_to(rate, np.shape(d)))[1]

    def dissipated_power(self, x, v, z, t):
        rate = self.A @ v
        return np.sum(self._values(rate)[0] * rate, axis=0)


@register
class PowerDamper(TwoNodeElement):
    """Power-law damper: ``f = c |rate|^p sign(rate)`` [N].

    ``rate = v_from - v_to`` [m/s], ``f`` [N] compression positive; ``c`` [N (s/m)^p] its
    coefficient (the force at 1 m/s), ``p`` [-] > 0 its exponent (1: a linear damper; < 1:
    the force rises steeply from rest, as in a blow-off valve; > 1: a quadratic orifice).
    For ``p < 1`` the slope ``c p |rate|^(p-1)`` is unbounded at rest, where a coasting mass
    then stops in finite time, and no time-stepper can follow the law there (its steps shrink
    without end): below ``|rate| = v_l = 1e-6 m/s`` the force is linear instead,
    ``f = c v_l^(p-1) rate`` (continuous at ``v_l``), so the mass comes to rest exponentially,
    within about ``m v_l^(1-p) / c`` [s] of the exact stop and ``m v_l^(2-p) / c`` [m] of its
    place.  Energy: nothing stored; ``f rate >= 0`` [W] dissipated.
    """

    type_name = "power-damper"
    parameters = (
        Parameter("c", "", "coefficient in N (s/m)^p (an SI number: its unit depends on p)",
                  positive=True),
        Parameter("p", "", "exponent", positive=True),
    )
    rate_dependent: ClassVar[bool] = True
    linear: ClassVar[bool] = False

    def _linear(self, rate: np.ndarray) -> np.ndarray:
        """Where the law is linear: ``p < 1`` and ``|rate| < v_l``, (n, k) bools."""
        return (self.p["p"] < 1) & (np.abs(rate) < LINEAR_BELOW)

    def law(self, d, rate, z, t):
        c, p = self.p["c"], self.p["p"]
        power = np.abs(rate) ** p * np.sign(rate)
        return c * np.where(self._linear(rate), LINEAR_BELOW ** (p - 1) * rate, power)

    def law_jacobian(self, d, rate, z, t):
        c, p = self.p["c"], self.p["p"]
        a = np.abs(rate)
        linear = self._linear(rate)
        slope = np.where(linear, LINEAR_BELOW ** (p - 1), p * np.where(linear, 1.0, a) ** (p - 1))
        return 0.0, c * slope

    def dissipated_power(self, x, v, z, t):
        rate = self.A @ v
        return np.sum(self.law(None, rate, z, t) * rate, axis=0)
