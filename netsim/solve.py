"""Integration of a reduced network with ``scipy.integrate.solve_ivp``, and events.

Defaults (documented in the README): ``method="auto"``, ``rtol=1e-9``, ``atol=1e-12`` (on
positions [m], velocities [m/s] and energies [J] alike).  ``auto`` picks

* ``LSODA`` for networks of up to ``AUTO_DENSE_LIMIT`` states: it switches by itself between a
  non-stiff Adams method and a stiff BDF method (given the analytic Jacobian);
* ``BDF`` with the analytic *sparse* Jacobian for larger networks (LSODA takes only dense ones);
* ``exact`` (the matrix exponential of :mod:`netsim.linear`) for a linear time-invariant network
  whose fastest mode turns more than ``AUTO_STIFF_LIMIT`` radians over the run: such a mode
  (a 1 g mass between 1e6 N/m springs) would cost any time-stepper tens of thousands of steps
  to follow, and the exact flow costs a few hundred matrix products.

Any ``solve_ivp`` method name (or OdeSolver subclass), or ``"exact"``, may be given instead.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from netsim.assemble import assemble
from netsim.errors import NetsimError, SolverError
from netsim.linear import fastest_rate, is_lti, solve_exact
from netsim.network import Network
from netsim.reduce import ReducedODE, reduce
from netsim.results import Results, Snapshot

DEFAULT_RTOL = 1e-9
DEFAULT_ATOL = 1e-12
AUTO_DENSE_LIMIT = 400
AUTO_STIFF_LIMIT = 5000.0
METHODS = ("auto", "exact", "LSODA", "BDF", "Radau", "RK45", "RK23", "DOP853")


@dataclass
class Event:
    """A zero crossing of ``function(t, snapshot)`` during the run.

    ``snapshot`` maps ``NODE.x``, ``NODE.v``, ``ELEMENT.f``, ``ELEMENT.d`` to floats at that
    instant.  ``direction``: +1 only rising crossings, -1 only falling, 0 both.  ``terminal``
    stops the run at the first crossing.  Times land in ``Results.events[name]``.
    """

    name: str
    function: Callable[[float, Snapshot], float]
    direction: float = 0.0
    terminal: bool = False


def max_crush(target: str, name: str | None = None, terminal: bool = False) -> Event:
    """Event at each maximum of a crush: where ``target``'s velocity falls through zero.

    ``target`` is a node name (its velocity ``v`` [m/s]) or an element name (its deflection
    rate ``v_from - v_to`` [m/s]).  The crush (position or deflection) peaks there.
    """
    return Event(name or f"max_crush:{target}", lambda t, s: s.rate(target), -1.0, terminal)


def rebound(node: str) -> Event:
    """Event where ``node``'s acceleration rises through zero: its velocity is at a minimum,
    i.e. the rebound (separation) velocity when it follows a maximum crush."""
    return Event(f"rebound:{node}", lambda t, s: s.accel(node), 1.0)


def simulate(
    model: Network | ReducedODE,
    t_end: float,
    *,
    dt: float | None = None,
    t_eval: Sequence[float] | None = None,
    method: str | type = "auto",
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    events: Sequence[Event] = (),
    max_crush_of: Sequence[str] | None = None,
    progress: Callable[[float], None] | None = None,
) -> Results:
    """Simulate a network from t = 0 to ``t_end`` [s] and return its :class:`Results`.

    Output times: ``t_eval`` if given, else a uniform grid of step ``dt`` [s] if given, else
    the solver's own steps.  ``events``: :class:`Event` objects; ``max_crush_of``: node or element
    names whose maximum crush is located by an event (default: every mass); for masses the
    rebound velocity is located too (``Results.rebound``).  ``progress`` is
    called with the current time as the solver advances.
    """
    if not np.isfinite(t_end) or t_end <= 0:
        raise NetsimError(f"t_end must be a positive time in s, got {t_end}")
    ode = model if isinstance(model, ReducedODE) else reduce(assemble(model))
    dae = ode.dae
    if t_eval is None and dt is not None:
        if not dt > 0:
            raise NetsimError(f"dt must be > 0 s, got {dt}")
        n = int(round(t_end / dt))
        t_eval = np.minimum(np.linspace(0.0, n * dt, n + 1), t_end)
        t_eval = np.unique(t_eval)
    if max_crush_of is None:
        max_crush_of = [dae.node_names[i] for i in ode.roles.inertial if dae.mass[i] > 0]
    masses = [dae.node_names[i] for i in ode.roles.inertial if dae.mass[i] > 0]
    all_events = [max_crush(n) for n in max_crush_of]
    all_events += [rebound(n) for n in max_crush_of if n in masses] + list(events)
    for ev in all_events:
        Snapshot.check_name(ode, ev)
    wrapped = [_wrap(ode, ev) for ev in all_events]
    if isinstance(method, str) and method not in METHODS:
        raise NetsimError(f"unknown method '{method}' (choose from {', '.join(METHODS)})")
    for label, tol in (("rtol", rtol), ("atol", atol)):
        if not (np.isfinite(tol) and tol > 0):
            raise NetsimError(f"{label} must be a positive number, got {tol}")
    if method == "auto":
        method = _auto_method(ode, t_end)
    if method == "exact":
        if not is_lti(ode):
            raise NetsimError(
                "method 'exact' needs a linear, time-invariant network (no nonlinear elements, "
                "internal states or time-varying sources); use a solve_ivp method"
            )
        t, Y, te, ye = solve_exact(ode, t_end, t_eval, wrapped)
        ev = {e.name: (a, b) for e, a, b in zip(all_events, te, ye)}
        return Results.from_solution(ode, t, Y, ev, method="exact", rtol=0.0, atol=0.0)
    options: dict = {}
    implicit = method in ("LSODA", "BDF", "Radau")
    if implicit and ode.has_jacobian:
        if method == "LSODA":
            options["jac"] = lambda t, y: ode.jac(t, y).toarray()
        else:
            options["jac"] = ode.jac
    fun = ode.rhs
    if progress is not None:

        def fun(t, y, _rhs=ode.rhs):
            progress(t)
            return _rhs(t, y)

    sol = solve_ivp(
        fun,
        (0.0, t_end),
        ode.y0,
        method=method,
        t_eval=t_eval,
        rtol=rtol,
        atol=atol,
        events=wrapped or None,
        **options,
    )
    if sol.status < 0:
        raise SolverError(
            f"the solver ({method}) failed at t = {sol.t[-1]:.6g} s: {sol.message}; try "
            "--method Radau, looser --rtol/--atol, or check the model's parameters"
        )
    if not np.all(np.isfinite(sol.y)):
        raise SolverError(
            f"the solution became non-finite ({method}); check for zero or negative parameters, "
            "or try --method Radau"
        )
    ev = {e.name: (te, ye) for e, te, ye in zip(all_events, sol.t_events or [], sol.y_events or [])}
    return Results.from_solution(ode, sol.t, sol.y, ev, method=str(method), rtol=rtol, atol=atol)


def _auto_method(ode: ReducedODE, t_end: float) -> str:
    if len(ode.y0) > AUTO_DENSE_LIMIT:
        return "BDF"
    if is_lti(ode) and fastest_rate(ode) * t_end > AUTO_STIFF_LIMIT:
        return "exact"
    return "LSODA"


def _wrap(ode: ReducedODE, ev: Event):
    def f(t, y):
        return ev.function(t, Snapshot(ode, t, y))

    f.direction = ev.direction
    f.terminal = ev.terminal
    return f
