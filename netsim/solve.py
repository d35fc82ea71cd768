"""Integration of a reduced network with ``scipy.integrate.solve_ivp``, and events.

Defaults (documented in the README): ``method="auto"``, ``rtol=1e-9``, ``atol=1e-12`` (on
positions [m], velocities [m/s] and energies [J] alike).  ``auto`` picks

* ``exact`` for a linear time-invariant network of up to ``AUTO_EXACT_LIMIT`` motion states
  (every model of the paper): the matrix exponential of :mod:`netsim.linear`, exact to
  round-off whatever the stiffness (a 1 g mass between 1e6 N/m springs costs it nothing, and
  would cost a time-stepper tens of thousands of steps);
* ``LSODA`` through ``solve_ivp`` for any other network of up to ``AUTO_DENSE_LIMIT`` states: it
  switches by itself between a non-stiff Adams method and a stiff BDF method (given the
  analytic Jacobian), so stiff nonlinear networks need no choice either;
* ``BDF`` through ``solve_ivp`` with the analytic *sparse* Jacobian for larger networks
  (LSODA takes only dense Jacobians).

Any ``solve_ivp`` method name (or OdeSolver subclass), or ``"exact"``, may be given instead.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from netsim.assemble import assemble
from netsim.errors import NetsimError, SolverError
from netsim.events import locate
from netsim.linear import is_lti, solve_exact
from netsim.network import Network
from netsim.reduce import ReducedODE, reduce
from netsim.results import Results, Snapshot

DEFAULT_RTOL = 1e-9
DEFAULT_ATOL = 1e-12
AUTO_DENSE_LIMIT = 400
AUTO_EXACT_LIMIT = 60
EXACT_GRID = 2000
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
        t_grid, Y_grid, dense, ev = _run_exact(ode, t_end, events, t_eval)
    else:
        t_grid, Y_grid, dense, ev = _run_ivp(ode, t_end, method, rtol, atol, events, progress)
    grid_values = _crush_and_rebound_on_grid(ode, max_crush_of, masses, t_grid, Y_grid)
    for e in found:
        times = locate(_bare(ode, e), e.direction, t_grid, Y_grid, dense, grid_values[e.name])
        ev[e.name] = _at(dense, times, len(ode.y0))
    if t_eval is None:
        t_out, Y_out = t_grid, Y_grid
    else:
        t_out = np.asarray(t_eval, dtype=float)
        t_out = t_out[t_out <= t_grid[-1]]
        on_grid = np.searchsorted(t_grid, t_out)
        on_grid = np.minimum(on_grid, len(t_grid) - 1)
        if np.array_equal(t_grid[on_grid], t_out):  # outputs on the grid: no interpolation
            Y_out = Y_grid[:, on_grid]
        elif method == "exact":
            Y_out = np.column_stack([dense(t) for t in t_out])
        else:
            Y_out = dense(t_out)  # OdeSolution takes arrays of times
    info = {"method": str(method), "rtol": rtol, "atol": atol}
    if method == "exact":
        info.update(rtol=0.0, atol=0.0)
    return Results.from_solution(ode, t_out, Y_out, ev, **info)


def _run_exact(ode: ReducedODE, t_end: float, events: Sequence[Event], t_eval):
    if not is_lti(ode):
        raise NetsimError(
            "method 'exact' needs a linear, time-invariant network (no nonlinear elements, "
            "internal states or time-varying sources); use a solve_ivp method"
        )
    # A uniform output grid from 0 becomes every q-th point of the propagation grid, so outputs
    # cost no interpolation; events are searched on at least EXACT_GRID steps.
    n_grid = EXACT_GRID
    if t_eval is not None and len(t_eval) > 1:
        te = np.asarray(t_eval, dtype=float)
        steps = np.diff(te)
        if te[0] == 0.0 and np.allclose(steps, steps[0], rtol=1e-9, atol=0):
            m = len(steps)
            n_grid = m * int(np.ceil(EXACT_GRID / m))
            t_end = float(te[-1])
    t_grid, Y_grid, dense = solve_exact(ode, t_end, n_grid)
    if t_eval is not None and len(t_eval) > 1 and t_end == float(t_eval[-1]):
        t_grid[:: n_grid // (len(t_eval) - 1)] = t_eval  # the same instants, bit for bit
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
    from scipy.integrate import solve_ivp  # here: the exact path never pays for its import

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


def _crush_and_rebound_on_grid(ode, targets, masses, t_grid, Y_grid) -> dict[str, np.ndarray]:
    """The built-in events' functions on the whole grid, by blocks of instants (vectorised)."""
    names = ode.dae.node_names
    index = {n: (g, k) for g in ode.dae.groups for k, n in enumerate(g.names)}
    out: dict[str, list[np.ndarray]] = {}
    step = max(1, 2_000_000 // max(ode.dae.n_nodes, 1))
    for lo in range(0, len(t_grid), step):
        sl = slice(lo, lo + step)
        _, v, a, _ = ode.motion(t_grid[sl], Y_grid[:, sl])
        for target in targets:
            if target in names:
                rate = v[names.index(target)]
            else:
                g, k = index[target]
                rate = v[g.nodes[k, 0]] - v[g.nodes[k, 1]]
            out.setdefault(f"max_crush:{target}", []).append(rate)
            if target in masses:
                out.setdefault(f"rebound:{target}", []).append(a[names.index(target)])
    return {k: np.concatenate(v) for k, v in out.items()}


def _at(dense, times: list[float], n: int) -> tuple[np.ndarray, np.ndarray]:
    """(times, states as rows), the layout of solve_ivp's t_events / y_events."""
    return np.asarray(times, dtype=float), np.array([dense(t) for t in times]).reshape(-1, n)


def _bare(ode: ReducedODE, ev: Event) -> Callable[[float, np.ndarray], float]:
    return lambda t, y: ev.function(t, Snapshot(ode, t, y))


def _auto_method(ode: ReducedODE, t_end: float) -> str:
    if is_lti(ode) and ode.n_motion <= AUTO_EXACT_LIMIT:
        return "exact"
    if len(ode.y0) > AUTO_DENSE_LIMIT:
        return "BDF"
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
