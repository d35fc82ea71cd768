"""The crush zone of a test: a measured loading curve with elastic unloading (SI units, signs
as in ``base``), an element with discrete modes (loading, unloading, open)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from netsim.elements.base import Output, Parameter, TwoNodeElement, register


@register
class CrushSpring(TwoNodeElement):
    """A crush zone: a measured loading curve, elastic unloading and reloading, never pulling.

    ``curve`` [m, N]: the loading force-deflection curve (deflections strictly increasing),
    interpolated monotonically (PCHIP) and held at its end values beyond the table; ``scale``
    [-] multiplies its forces (for fitting); ``k_unload`` [N/m] the unloading stiffness.
    Deflection ``d = x_from - x_to`` [m], force compression positive.  Modes:

    * ``loading``: ``f = scale F(d)`` while ``d`` is the largest deflection reached;
    * ``unloading``: ``f = k_unload (d - d_p)`` after the deflection rate reverses at
      ``d_max``, with the permanent crush ``d_p = d_max - scale F(d_max) / k_unload``; it
      reloads along the same line and loads the curve again beyond ``d_max``;
    * ``open``: ``f = 0`` once unloaded to zero force (the bodies separate); it closes again
      where ``d`` rises through ``d_p``.

    Energy: ``f^2 / (2 k_unload)`` is stored (what unloading gives back), the rest of the work
    of loading is dissipated, so a loading-unloading cycle dissipates the area of its loop.
    Outputs: ``mode`` (0 loading, 1 unloading, 2 open), ``max_deflection`` and
    ``permanent_crush`` [m].
    """

    type_name = "crush-spring"
    parameters = (
        Parameter("curve", "", "loading force-deflection curve [m, N]", kind="curve"),
        Parameter("k_unload", "N/m", "unloading and reloading stiffness", positive=True),
        Parameter("scale", "", "factor on the curve's forces", default=1.0, positive=True),
    )
    deflection_dependent: ClassVar[bool] = True
    modes = ("loading", "unloading", "open")
    n_guards = 2
    declared_outputs = (
        *TwoNodeElement.declared_outputs,
        Output("mode", "", "0 loading, 1 unloading or reloading, 2 open"),
        Output("max_deflection", "m", "largest deflection reached"),
        Output("permanent_crush", "m", "deflection at which it unloads to zero force"),
    )

    @classmethod
    def check_values(cls, params):
        """``k_unload`` must be at least the curve's largest secant stiffness ``scale F(d)/d``:
        a softer unloading line would reach zero force only at a negative crush, pushing the
        bodies apart beyond where they touched and giving back more energy than the crush
        took (a coefficient of restitution above 1)."""
        from scipy.interpolate import PchipInterpolator

        d, f = np.asarray(params["curve"], dtype=float)
        dd = np.linspace(max(d[0], 0.0), d[-1], 2001)[1:]
        if len(dd) == 0:
            return None
        secant = float(np.max(params["scale"] * PchipInterpolator(d, f)(dd) / dd))
        if params["k_unload"] < secant * (1 - 1e-9):
            return (
                f"k_unload = {params['k_unload']:.6g} N/m is below the curve's largest secant "
                f"stiffness {secant:.6g} N/m (scale F(d)/d): the unloading would give back more "
                "energy than the crush took; use k_unload >= that"
            )
        return None

    def __init__(self, names, nodes, params, n_nodes):
        from scipy.interpolate import PchipInterpolator

        super().__init__(names, nodes, params, n_nodes)
        self._curves = [PchipInterpolator(*np.asarray(c, dtype=float)) for c in params["curve"]]
        self._slopes = [c.derivative() for c in self._curves]
        self._ends = [(float(c.x[0]), float(c.x[-1])) for c in self._curves]
        self.held["d_max"] = np.zeros(len(names))
        self.held["d_p"] = np.zeros(len(names))

    @property
    def linear(self) -> bool:  # type: ignore[override]
        return not np.any(self.mode == 0)

    def _table(self, d: np.ndarray, slope: bool = False) -> np.ndarray:
        """``scale F(d)`` [N] (or its slope [N/m]) per instance (rows) at deflections d [m];
        beyond the table the force holds its end value (the slope is zero)."""
        out = np.empty(np.shape(d))
        for i, (lo, hi) in enumerate(self._ends):
            di = np.clip(d[i], lo, hi)
            if slope:
                out[i] = np.where((d[i] >= lo) & (d[i] <= hi), self._slopes[i](di), 0.0)
            else:
                out[i] = self._curves[i](di)
        return self.p["scale"] * out

    def loading_force(self, d: np.ndarray) -> np.ndarray:
        """``scale F(d)`` [N] per instance (rows) at deflections d [m] (rows)."""
        return self._table(np.atleast_2d(d))

    def _elastic(self, d):
        return self.p["k_unload"] * (d - self.held["d_p"][:, None])

    def law(self, d, rate, z, t):
        mode = self.mode[:, None]
        loading = self.loading_force(d) if np.any(self.mode == 0) else 0.0
        return np.select([mode == 0, mode == 1], [loading, self._elastic(d)], 0.0)

    def law_jacobian(self, d, rate, z, t):
        mode = self.mode[:, None]
        slope = self._table(d, slope=True) if np.any(self.mode == 0) else 0.0
        return np.select([mode == 0, mode == 1], [slope, self.p["k_unload"]], 0.0), 0.0

    def depends(self):
        return self.mode != 2, np.zeros(len(self), dtype=bool)

    def start_modes(self, x, v):
        d, rate = self.A @ x, self.A @ v
        loading = (rate > 0) & (d >= 0)
        self.held["mode"] = np.where(loading, 0, 2)
        self.held["d_max"] = np.maximum(d, 0.0)
        self.held["d_p"] = np.where(loading, 0.0, np.maximum(d, 0.0))

    def guards(self, x, v, t):
        d, rate = self.A @ x, self.A @ v
        mode = self.mode[:, None]
        one = np.ones_like(d)
        first = np.select(
            [mode == 0, mode == 1], [rate, self.held["d_max"][:, None] - d],
            self.held["d_p"][:, None] - d,
        )
        second = np.where(mode == 1, self._elastic(d), one)
        return np.stack([first, second], axis=1)

    def transition(self, i, guard, x, v):
        mode = int(self.mode[i])
        if mode == 0:  # the crush stops growing: unload from the top of the curve
            d = float(self.A[i] @ x)
            f = float(self.loading_force(np.full((len(self), 1), d))[i, 0])
            self.held["d_max"][i] = d
            self.held["d_p"][i] = d - f / float(self.p["k_unload"][i, 0])
            self.mode[i] = 1
        elif mode == 1:
            self.mode[i] = 0 if guard == 0 else 2
        else:
            self.mode[i] = 1
        return 0.0

    def stored_energy(self, x, z):
        f = self.law(self.A @ x, None, z, None)
        return np.sum(f**2 / (2 * self.p["k_unload"]), axis=0)

    def dissipated_power(self, x, v, z, t):
        if not np.any(self.mode == 0):
            return 0.0
        d, rate = self.A @ x, self.A @ v
        f = self.loading_force(d)
        slope = self._table(d, slope=True)
        power = f * rate * (1.0 - slope / self.p["k_unload"])
        return np.sum(np.where(self.mode[:, None] == 0, power, 0.0), axis=0)

    def outputs(self, x, v, a, z, t):
        out = super().outputs(x, v, a, z, t)
        loading = self.mode[:, None] == 0
        d = out["d"]
        out["mode"] = np.repeat(self.mode[:, None].astype(float), x.shape[1], axis=1)
        out["max_deflection"] = np.where(loading, d, self.held["d_max"][:, None])
        out["permanent_crush"] = np.where(
            loading, d - out["f"] / self.p["k_unload"], self.held["d_p"][:, None]
        )
        return out
