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
from netsim.events import locate
from netsim.linear import fastest_rate, is_lti, solve_exact
from netsim.network import Network
from netsim.reduce import ReducedODE, reduce
from netsim.results import Results, Snapshot

DEFAULT_RTOL = 1e-9
DEFAULT_ATOL = 1e-12
AUTO_DENSE_LIMIT = 400
AUTO_STIFF_LIMIT = 5000.0
DIVERGED = 1e30  # no lumped crash model moves 1e30 m: past this the run has blown up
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
    # Maximum crush and rebound are located after the run on the dense solution (see
    # netsim.events); user events go to solve_ivp, which can stop the run at them.
    found = [max_crush(n) for n in max_crush_of] + [rebound(n) for n in max_crush_of if n in masses]
    for ev in [*found, *events]:
        Snapshot.check_name(ode, ev)
    if isinstance(method, str) and method not in METHODS:
        raise NetsimError(f"unknown method '{method}' (choose from {', '.join(METHODS)})")
    for label, tol in (("rtol", rtol), ("atol", atol)):
        if not (np.isfinite(tol) and tol > 0):
            raise NetsimError(f"{label} must be a positive number, got {tol}")
    if method == "auto":
        method = _auto_method(ode, t_end)
    if method == "exact":
        t_grid, Y_grid, dense, ev = _run_exact(ode, t_end, events)
    else:
        t_grid, Y_grid, dense, ev = _run_ivp(ode, t_end, method, rtol, atol, events, progress)
    t_stop = t_grid[-1]
    for e in found:
        times = locate(_bare(ode, e), e.direction, t_grid, Y_grid, dense)
        ev[e.name] = _at(dense, times, len(ode.y0))
    if t_eval is None:
        t_out, Y_out = t_grid, Y_grid
    else:
        t_out = np.asarray(t_eval, dtype=float)
        t_out = t_out[t_out <= t_stop]
        Y_out = np.column_stack([dense(t) for t in t_out]) if len(t_out) else Y_grid[:, :0]
    info = {"method": str(method), "rtol": rtol, "atol": atol}
    if method == "exact":
        info.update(rtol=0.0, atol=0.0)
    return Results.from_solution(ode, t_out, Y_out, ev, **info)


def _run_exact(ode: ReducedODE, t_end: float, events: Sequence[Event]):
    if not is_lti(ode):
        raise NetsimError(
            "method 'exact' needs a linear, time-invariant network (no nonlinear elements, "
            "internal states or time-varying sources); use a solve_ivp method"
        )
    t_grid, Y_grid, dense = solve_exact(ode, t_end)
    ev = {}
    stop = t_end
    for e in events:
        times = locate(_bare(ode, e), e.direction, t_grid, Y_grid, dense)
        if e.terminal and times:
            times = times[:1]
            stop = min(stop, times[0])
        ev[e.name] = _at(dense, times, len(ode.y0))
    if stop < t_end:
        keep = t_grid < stop
        t_grid = np.append(t_grid[keep], stop)
        Y_grid = np.column_stack([Y_grid[:, keep], dense(stop)])
    return t_grid, Y_grid, dense, ev


def _run_ivp(ode, t_end, method, rtol, atol, events, progress):
    options: dict = {}
    if method in ("LSODA", "BDF", "Radau") and ode.has_jacobian:
        if method == "LSODA":
            options["jac"] = lambda t, y: ode.jac(t, y).toarray()
        else:
            options["jac"] = ode.jac
    diverged: list[float] = []

    def fun(t, y):
        if diverged:
            return np.zeros_like(y)
        dy = ode.rhs(t, y)
        # A diverging run can stall LSODA inside its Fortran loop (an exception raised here
        # does not reach it): freeze the state instead, and report once solve_ivp returns.
        if not (np.all(np.isfinite(dy)) and np.max(np.abs(y), initial=0.0) < DIVERGED):
            diverged.append(t)
            return np.zeros_like(y)
        if progress is not None:
            progress(t)
        return dy

    wrapped = [_wrap(ode, e) for e in events]
    sol = solve_ivp(
        fun,
        (0.0, t_end),
        ode.y0,
        method=method,
        rtol=rtol,
        atol=atol,
        events=wrapped or None,
        dense_output=True,
        **options,
    )
    if diverged:
        raise SolverError(
            f"the solution diverged at t = {diverged[0]:.6g} s (|state| beyond {DIVERGED:g}); "
            "check the elements' laws and parameters for a force that grows without bound, "
            "or try --method Radau"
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
    ev = {e.name: (te, ye) for e, te, ye in zip(events, sol.t_events or [], sol.y_events or [])}
    return sol.t, sol.y, sol.sol, ev


def _at(dense, times: list[float], n: int) -> tuple[np.ndarray, np.ndarray]:
    """(times, states as rows), the layout of solve_ivp's t_events / y_events."""
    return np.asarray(times, dtype=float), np.array([dense(t) for t in times]).reshape(-1, n)


def _bare(ode: ReducedODE, ev: Event) -> Callable[[float, np.ndarray], float]:
    return lambda t, y: ev.function(t, Snapshot(ode, t, y))


def _auto_method(ode: ReducedODE, t_end: float) -> str:
    if len(ode.y0) > AUTO_DENSE_LIMIT:
        return "BDF"
    if is_lti(ode) and fastest_rate(ode) * t_end > AUTO_STIFF_LIMIT:
        return "exact"
    return "LSODA"


def _wrap(ode: ReducedODE, ev: Event):
    # An event function that is exactly zero at t = 0 (a mass starting with zero acceleration)
    # is nudged to the side it moves away to, so the start is not taken for a crossing; solve_ivp
    # would otherwise bracket a root between two values of one sign and fail.
    def f(t, y):
        g = ev.function(t, Snapshot(ode, t, y))
        if g == 0.0 and t == 0.0 and ev.direction:
            return 1e-300 * ev.direction
        return g

    f.direction = ev.direction
    f.terminal = ev.terminal
    return f
