"""Coulomb friction between two nodes, exact stick and slip modes (SI, signs as in ``base``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from netsim.elements.base import Output, Parameter, TwoNodeElement, register
from netsim.errors import NetsimError
from netsim.timefunc import TimeFunction

STICK, SLIP_POS, SLIP_NEG, REGULARISED = 0, 1, 2, 3


@register
class Friction(TwoNodeElement):
    """Coulomb friction between nodes ``from`` and ``to``: stick, or slip at ``mu_k N``.

    ``mu_s`` >= ``mu_k`` >= 0 (dimensionless) are the static and kinetic coefficients, ``N``
    [N] >= 0 the normal force: a constant or a time function (as the force source's ``F``;
    in a model file ``N: 981 N`` or ``N: {shape: ramp, amplitude: 2 kN, duration: 1 s}``).
    With ``rate = v_from - v_to`` [m/s], the force ``f`` [N] is positive in compression as
    everywhere in netsim: it pushes ``from`` toward -x and ``to`` toward +x, so it opposes the
    relative velocity.  Modes (output ``mode``):

    * ``slip+`` (1): ``rate > 0``, ``f = +mu_k N``; ``slip-`` (2): ``rate < 0``,
      ``f = -mu_k N``.  The sign is fixed within the mode, so the force is smooth there.  The
      mode ends where the rate falls through zero (``slip-``: rises): the element sticks if the
      force that takes is within ``mu_s N``, else it goes on slipping the other way (a block on
      a slope steeper than ``mu_s`` slides back down; no chatter).
    * ``stick`` (0): the two nodes move *exactly* together: the assembler contracts them as a
      rigid link (:mod:`netsim.assemble`; masses add, one follows the other at their present
      separation), so ``rate == 0.0``.  The stick force ``f`` is the joint's force from the
      balance of the nodes on one side (``sum (F - M a)``, as a rigid link's).  The element
      slips once ``|f|`` exceeds ``mu_s N`` (guards ``mu_s N - f`` and ``mu_s N + f`` falling
      through zero), into ``slip+`` when ``f > 0`` (the rest of the network drives ``from``
      toward +x relative to ``to``), ``slip-`` when ``f < 0``.
    * ``regularised`` (3), when ``v_reg`` [m/s] > 0: no modes, ``f = mu_k N tanh(rate /
      v_reg)``, smooth and nonlinear (a time-stepper's law; it never sticks exactly).

    Energy: a slipping friction dissipates ``f rate = mu_k N |rate|`` [W] (the regularised law
    ``f rate >= 0``), a stuck one nothing (its ends move together); it stores none.  Limits
    of the exact law: it needs masses (not zero-mass nodes) on its non-fixed ends, and
    frictions and rigid links must not form a loop, or join two fixed or prescribed nodes
    (refused at assembly).
    """

    type_name = "friction"
    parameters = (
        Parameter("mu_s", "", "static friction coefficient (>= mu_k)", minimum=0.0),
        Parameter("mu_k", "", "kinetic friction coefficient", minimum=0.0),
        Parameter(
            "N", "N", "normal force (constant or function of t)", minimum=0.0, kind="function"
        ),
        Parameter(
            "v_reg",
            "m/s",
            "regularisation speed: 0 exact stick and slip, > 0 f = mu_k N tanh(rate / v_reg)",
            default=0.0,
            minimum=0.0,
        ),
    )
    deflection_dependent: ClassVar[bool] = False
    rate_dependent: ClassVar[bool] = True
    modes = ("stick", "slip+", "slip-", "regularised")
    n_guards = 2
    guards_use_acceleration = True
    strict_guards = True
    declared_outputs = (
        Output("f", "N", "friction force, compression positive (opposes v_from - v_to)"),
        Output("d", "m", "deflection x_from - x_to"),
        Output("mode", "", "0 stick, 1 slip+ (v_from > v_to), 2 slip-, 3 regularised"),
        Output("N", "N", "normal force"),
    )

    def __init__(self, names, nodes, params, n_nodes):
        super().__init__(names, nodes, params, n_nodes)
        self._reg = self.p["v_reg"][:, 0] > 0
        self._v_reg = np.where(self.p["v_reg"] > 0, self.p["v_reg"], 1.0)
        # the regularised law is nonlinear; the modes' laws are constant forces
        self.linear = not self._reg.any()
        values = params["N"]
        self._vectorised = [(i, f) for i, f in enumerate(values) if isinstance(f, TimeFunction)]
        self._scalar = [
            (i, f) for i, f in enumerate(values) if callable(f) and not isinstance(f, TimeFunction)
        ]
        self._const = np.array([[0.0 if callable(f) else float(f)] for f in values])
        self._link_forces: Callable[..., np.ndarray] | None = None
        self.bound_to: Any = None
        self.held["mode"][self._reg] = REGULARISED

    @classmethod
    def check_values(cls, params: dict[str, Any]) -> str | None:
        if params["mu_s"] < params["mu_k"]:
            return (
                f"mu_s = {params['mu_s']:g} is below mu_k = {params['mu_k']:g}: the static "
                "coefficient must be at least the kinetic one"
            )
        N = params["N"]
        if isinstance(N, TimeFunction) and N.least() < 0:
            # a negative normal force would make Coulomb friction push along the slip
            return (
                f"N: the normal force falls to {N.least():g} N; it must stay >= 0 N at every "
                "time (friction with a pulling normal force would drive the slip)"
            )
        return None

    @classmethod
    def joins(cls, params: dict[str, Any]) -> bool:
        return not params.get("v_reg", 0.0) > 0

    @property
    def modal(self) -> bool:
        return not self._reg.all()

    @property
    def time_invariant(self) -> bool:
        return not (self._vectorised or self._scalar)

    def breakpoints(self) -> np.ndarray:
        """The instants [s] where some instance's ``N(t)`` is not smooth, sorted, unique."""
        parts = [f.breakpoints for _, f in self._vectorised]
        return np.unique(np.concatenate(parts)) if parts else np.zeros(0)

    def normal(self, t) -> np.ndarray:
        """Normal forces [N] at times ``t`` (k,), shape (n_instances, k)."""
        t = np.atleast_1d(np.asarray(0.0 if t is None else t, dtype=float))
        out = np.repeat(self._const, len(t), axis=1)
        for i, f in self._vectorised:
            out[i] = f(t)
        for i, f in self._scalar:
            out[i] = [float(f(tk)) for tk in t]
            if np.any(out[i] < 0):  # a Python callable is checked as it is called
                raise NetsimError(
                    f"friction '{self.names[i]}': the normal force N(t) = {out[i].min():g} N at "
                    f"t = {t[int(np.argmin(out[i]))]:g} s is negative; it must stay >= 0 N"
                )
        return out

    def bind(self, link_forces: Callable[..., np.ndarray], owner: Any = None) -> None:
        """Give the element its joints' forces [N] in the DAE ``owner`` of the present modes:
        ``link_forces(x, v, a, t)`` -> (n_instances, k), zero where not stuck."""
        self._link_forces = link_forces
        self.bound_to = owner

    def _stick_force(self, x, v, a, t) -> np.ndarray:
        if self._link_forces is None or a is None:
            raise RuntimeError("a stuck friction's force needs the assembled network's balance")
        return self._link_forces(x, v, a, t)

    # -- modes ------------------------------------------------------------------------------
    def joined(self) -> np.ndarray:
        return (self.mode == STICK) & ~self._reg

    def depends(self):
        return np.zeros(len(self), dtype=bool), self.mode == REGULARISED

    def start_modes(self, x, v):
        rate = self.A @ v
        mode = np.where(rate > 0, SLIP_POS, np.where(rate < 0, SLIP_NEG, STICK))
        # stuck where the relative velocity is nil; the run's first guards release it at once
        # where the static limit does not hold it
        self.held["mode"] = np.where(self._reg, REGULARISED, mode).astype(np.int64)

    def guards(self, x, v, t, a=None):
        rate = self.A @ v
        mode = self.mode[:, None]
        g = np.ones((len(self), 2, x.shape[1]))
        g[:, 0] = np.where(mode == SLIP_POS, rate, np.where(mode == SLIP_NEG, -rate, 1.0))
        stuck = self.mode == STICK
        if stuck.any():
            f = self._stick_force(x, v, a, t)[stuck]
            limit = (self.p["mu_s"] * self.normal(t))[stuck]
            g[stuck, 0] = limit - f
            g[stuck, 1] = limit + f
        return g

    def transition(self, i, guard, x, v):
        if self.mode[i] == STICK:
            self.mode[i] = SLIP_POS if guard == 0 else SLIP_NEG
        else:
            self.mode[i] = STICK
        return 0.0  # it stores nothing

    # -- law ----------------------------------------------------------------------------------
    def law(self, d, rate, z, t):
        kinetic = self.p["mu_k"] * self.normal(t)
        mode = self.mode[:, None]
        smooth = kinetic * np.tanh(rate / self._v_reg)
        return np.where(
            mode == SLIP_POS,
            kinetic,
            np.where(mode == SLIP_NEG, -kinetic, np.where(mode == REGULARISED, smooth, 0.0)),
        )

    def law_jacobian(self, d, rate, z, t):
        kinetic = self.p["mu_k"] * self.normal(t)
        slope = kinetic / self._v_reg * (1.0 - np.tanh(rate / self._v_reg) ** 2)
        return 0.0, np.where((self.mode == REGULARISED)[:, None], slope, 0.0)

    def outputs(self, x, v, a, z, t):
        out = super().outputs(x, v, a, z, t)
        stuck = self.mode == STICK
        if stuck.any():
            out["f"] = np.where(stuck[:, None], self._stick_force(x, v, a, t), out["f"])
        out["mode"] = np.repeat(self.mode[:, None].astype(float), x.shape[1], axis=1)
        out["N"] = self.normal(t)
        return out

    def stored_energy(self, x, z):
        return 0.0

    def dissipated_power(self, x, v, z, t):
        rate = self.A @ v
        return np.sum(self.law(self.A @ x, rate, z, t) * rate, axis=0)
