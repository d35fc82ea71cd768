"""Integration of a reduced network, event location, and the checks a result must pass.

Defaults (documented in the README): ``method="auto"``, ``rtol=1e-9``, ``atol=1e-12`` (on
positions [m], velocities [m/s] and energies [J] alike).  ``auto`` picks the exact flow of
:mod:`netsim.linear` for linear networks of up to ``AUTO_EXACT_LIMIT`` motion states (every
model of the paper), time-invariant or driven by inputs that are polynomials in t between
breakpoints (tables, ramps, measured pulses; not half-sines), exact to round-off whatever the
stiffness; otherwise a time-stepper by stiffness (:func:`choose_method`).

Any ``solve_ivp`` method name, or ``"exact"``, may be given instead.  Whatever the method, a
result that is not finite, or whose energy balance error exceeds ``EXACT_ENERGY_TOL`` (exact;
time-steppers: that or ``STEPPER_ENERGY_FACTOR`` times ``rtol``, the larger), is never a success:
``auto`` falls back to Radau at tight tolerances, and otherwise an :class:`AccuracyError` says
what to try.  Numerical warnings of numpy and scipy are collected in ``Results.info["warnings"]``
instead of reaching the terminal.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from netsim import sizes, stepping
from netsim.assemble import assemble
from netsim.blas import one_blas_thread
from netsim.errors import AccuracyError, NetsimError, SolverError
from netsim.events import (
    NOISE,
    CrushHistory,
    CrushPeak,
    Rebound,
    Transition,
    brackets,
    illinois,
    illinois_one,
    locate_user,
)
from netsim.interpolants import Pairs
from netsim.linear import (
    BARY,
    MAX_POINTS,
    MIN_STEPS,
    NODES,
    ExactFlow,
    TooManySteps,
    exact_problem,
    exact_system,
    is_lti,
)
from netsim.network import Network
from netsim.reduce import ReducedODE, reduce
from netsim.results import Results, Snapshot

DEFAULT_RTOL = 1e-9
DEFAULT_ATOL = 1e-12
AUTO_DENSE_LIMIT = 400
AUTO_EXACT_LIMIT = 60
EXACT_ENERGY_TOL = 1e-6
STEPPER_ENERGY_FACTOR = 100.0
DIVERGED = 1e30  # no lumped crash model moves 1e30 m: past this the run has blown up
METHODS = ("auto", "exact", "LSODA", "BDF", "Radau", "RK45", "RK23", "DOP853")
SUBSAMPLES = 4  # event samples per time step of a solve_ivp run
# round-off of an event function evaluated from a time-stepper's dense output, relative to the
# largest value it takes over the run: below it, the function's sign is noise
ROUND_OFF = 1e-13
SAMPLE_VALUES = 4_000_000  # numbers sampled at once to locate a time-stepper's events
FEW_BRACKETS = 16  # up to this many roots at once are refined in plain floats, not numpy
_NODES, _BARY = NODES.tolist(), BARY.tolist()
LOOSE_ENERGY = 1e-4  # an accepted result whose balance is worse than this gets a warning
MAX_RHS_CALLS = 5_000_000  # right-hand sides of one run: beyond, the solver has stalled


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
    """A user event at each peak of a crush: where ``target``'s velocity (a node) or deflection
    rate (a two-node element, ``v_from - v_to``) [m/s] falls through zero."""
    return Event(name or f"peak:{target}", lambda t, s: s.rate(target), -1.0, terminal)


@dataclass
class _Run:
    """What one integration path hands to :class:`Results`."""

    t: np.ndarray  # output times [s]
    Y: np.ndarray  # states at t (layout of ode.y0)
    motion: tuple | None  # exact (x, v, a, z) at t, when the path knows them
    crush: dict[str, CrushHistory] = field(default_factory=dict)
    rebounds: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    user: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    start: float = 0.0  # the segment's first instant [s]
    # where a guard stopped the segment: (time [s], state there, guards fired); None: it ran
    # to its end
    stop: tuple | None = None
    # at the switch that ends the segment, every node's x, v and its acceleration before and
    # after (``x``, ``v``, ``a_before``, ``a_after``): peaks and rebounds at the switch
    switch: dict[str, np.ndarray] = field(default_factory=dict)


def output_times(t_end: float, dt: float | None, t_eval: Sequence[float] | None):
    """The requested output times: ``t_eval``, else a grid of step ``dt`` [s] from 0 that ends
    exactly at ``t_end`` (its last step shorter when ``dt`` does not divide it), else None."""
    if t_eval is not None:
        te = np.asarray(t_eval, dtype=float).ravel()
        if len(te) == 0 or not np.all(np.isfinite(te)):
            raise NetsimError("t_eval must be a non-empty list of finite times in s")
        if np.any(np.diff(te) <= 0):
            raise NetsimError("t_eval must be strictly increasing")
        if te[0] < 0 or te[-1] > t_end * (1 + 1e-12):
            raise NetsimError(
                f"t_eval must lie within [0, t_end = {t_end:g} s], got {te[0]:g} to {te[-1]:g} s"
            )
        return np.minimum(te, t_end)
    if dt is None:
        return None
    if not (np.isfinite(dt) and dt > 0):
        raise NetsimError(f"dt must be a positive time in s, got {dt}")
    if dt > t_end:
        raise NetsimError(f"dt = {dt:g} s exceeds t_end = {t_end:g} s: choose dt <= t_end")
    n = int(np.floor(t_end / dt * (1 + 1e-12)))
    t = np.arange(n + 1) * dt
    if t_end - t[-1] > 1e-9 * dt:
        t = np.append(t, t_end)
    t[-1] = t_end
    return t


@one_blas_thread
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
    max_rows: int | None = None,
) -> Results:
    """Simulate a network from t = 0 to ``t_end`` [s] and return its :class:`Results`.

    Output times: ``t_eval`` if given (within [0, t_end]), else a grid of step ``dt`` [s], else
    the solver's own steps; the run always covers [0, t_end] (unless a terminal event stops it).
    ``events``: :class:`Event` objects; ``max_crush_of``: node or two-node element names whose
    crush peaks are located (default: every mass); for masses the rebound is located too.
    ``progress`` is called with the current time as a time-stepper advances.  An output of
    more than :data:`netsim.sizes.MAX_VALUES` values is refused before the run, unless
    ``max_rows`` allows that many rows.
    """
    t_end, dt = _seconds(t_end, "t_end"), None if dt is None else _seconds(dt, "dt")
    if not (np.isfinite(t_end) and t_end > 0):
        raise NetsimError(f"t_end must be a positive time, got {t_end:g} s")
    if dt is not None and not (np.isfinite(dt) and dt > 0):
        raise NetsimError(f"dt must be a positive time, got {dt:g} s")
    ode = model if isinstance(model, ReducedODE) else reduce(assemble(model))
    exact_ok = exact_problem(ode) is None
    exact_rows = MIN_STEPS + 1 if method in ("auto", "exact") and exact_ok else None
    size = sizes.estimate_output(ode, t_end, dt, t_eval, solver_rows=exact_rows)
    if size.known:  # a time-stepper's own steps are not known before it runs
        sizes.check_output(size, max_rows)
    t_out = output_times(t_end, dt, t_eval)
    dae = ode.dae
    masses = [dae.node_names[i] for i in ode.roles.inertial if dae.mass[i] > 0]
    # each target once: a name given twice located its peaks twice (found in review)
    targets = list(dict.fromkeys(masses if max_crush_of is None else max_crush_of))
    for target in targets:
        Snapshot.check_target(ode, target)
    builtin: list[CrushPeak | Rebound] = [CrushPeak(t) for t in targets]
    is_mass = set(masses)
    builtin += [Rebound(n) for n in targets if n in is_mass]
    if isinstance(method, str) and method not in METHODS:
        raise NetsimError(f"unknown method '{method}' (choose from {', '.join(METHODS)})")
    for label, tol in (("rtol", rtol), ("atol", atol)):
        if isinstance(tol, bool) or not (np.isfinite(tol) and tol > 0):
            raise NetsimError(f"{label} must be a positive number, got {tol}")
    chosen, why = choose_method(ode, t_end, rtol) if method == "auto" else (method, "")
    if ode.dae.modal_groups and method == "auto":
        chosen, why = "auto", ""  # chosen segment by segment, for the modes of each
    if chosen == "exact" and not exact_ok:
        raise NetsimError(exact_problem(ode))
    unaccounted = sorted({g.type_name for g in dae.groups if not g.energy_accounted()})
    attempts = [(chosen, rtol, atol)]
    if method == "auto":
        attempts.append(("Radau", min(rtol, 1e-10), min(atol, 1e-12)))
    failure, crashed = "", None
    for attempt, (m, rt, at) in enumerate(attempts):
        caught: list[str] = []
        with warnings.catch_warnings(record=True) as seen, np.errstate(all="ignore"):
            warnings.simplefilter("always")
            try:
                segments, transitions, used = _run_segments(
                    ode, t_end, t_out, m, rt, at, builtin, events, progress
                )
            except SolverError as exc:
                failure, crashed = str(exc), exc
                continue
            except (np.linalg.LinAlgError, FloatingPointError, OverflowError) as exc:
                crashed = SolverError(
                    f"the numerics failed ({type(exc).__name__}: {exc}); check the model's "
                    "parameters for values of wildly different magnitude (a gap of 1e150 m?)"
                )
                failure = str(crashed)
                continue
            caught = sorted({f"{w.category.__name__}: {w.message}" for w in seen})
        m = "+".join(used)
        info = {
            "method": m,
            "rtol": 0.0 if m == "exact" else rt,
            "atol": 0.0 if m == "exact" else at,
            "warnings": caught,
            "energy_checked": not unaccounted,
        }
        if why and not attempt:
            info["method_reason"] = why
        if len(segments) > 1:
            info["n_segments"] = len(segments)
        if attempt:
            info["fallback"] = f"{chosen} failed its checks ({failure}); solved with {m}"
        if unaccounted:
            caught.append(
                f"energy balance not checked: element type(s) {', '.join(unaccounted)} do not "
                "report their stored and dissipated energy"
            )
        res = Results.from_segments(segments, masses, transitions, **info)
        failure, crashed = _fails(res, m, rt, at), None
        if not failure:
            if res.energy_balance_error > LOOSE_ENERGY:
                res.info["warnings"].append(
                    f"energy balance error {res.energy_balance_error:.1e}: the results are no "
                    "more accurate than that; tighten --rtol/--atol"
                )
            return res
    if crashed is not None:
        raise crashed
    hint = (
        "try --method Radau with a tighter --rtol, or check the model's parameters"
        if method != "auto"
        else "check the model's parameters (a time constant far beyond the run's scale?)"
    )
    raise AccuracyError(f"the result failed its checks: {failure}; {hint}")


def _seconds(value, name: str) -> float:
    """A time [s]: a number, or a quantity string such as '300 ms' (the API takes units)."""
    from netsim.units import to_si

    try:
        return to_si(value, "s")
    except NetsimError as exc:
        raise NetsimError(f"{name}: {exc.message}") from None
    except (TypeError, ValueError):
        raise NetsimError(f"{name} must be a time in s, got {value!r}") from None


def _all_finite(arrays: list[np.ndarray]) -> bool:
    """Whether every value of ``arrays`` is finite: the columns that are rows of one block (as
    the results table's are) checked in their block at once, when it is finite throughout
    (else column by column); a thousand-mass chain has 7,000 columns, 10,000 masses 70,000."""
    blocks: dict[int, np.ndarray] = {}
    alone = []
    for a in arrays:
        base = a.base if isinstance(a.base, np.ndarray) else None
        if base is not None:
            blocks[id(base)] = base
        else:
            alone.append(np.ravel(a))
    if alone and not np.isfinite(np.concatenate(alone)).all():
        return False
    if all(np.isfinite(b).all() for b in blocks.values()):
        return True
    return all(np.isfinite(a).all() for a in arrays)


def _fails(res: Results, method: str, rtol: float, atol: float) -> str:
    """Why a result is not acceptable ('' when it is)."""
    if not _all_finite([res.t, *res.data.values(), *res.energy.values()]):
        return "it is not finite"
    if not res.info["energy_checked"]:
        return ""
    bound, floor = EXACT_ENERGY_TOL, 0.0
    if method != "exact":
        # the energies are states too: below their absolute tolerance [J] there is no account
        bound, floor = max(bound, STEPPER_ENERGY_FACTOR * rtol), STEPPER_ENERGY_FACTOR * atol
    err = res.energy_balance_error
    if err > bound and err * res.energy_scale > floor:
        return f"energy balance error {err:.2e} exceeds {bound:.0e}"
    return ""


# -- the run loop: segments between transitions of element modes ------------------------------
MAX_TRANSITIONS = 100_000  # a run with more is chattering (Zeno): refused
MAX_AT_ONCE = 8  # transitions of one element at one instant before it counts as chattering
# A guard that starts a segment at zero (the reverse of the transition just made) is armed once
# it rises above this fraction of its scale: a time-stepper's own error (rtol of the motion)
# must not make a crush that just stopped at its largest value reload at once, and chatter.
ARM = 1e-7
# a segment with guards is solved exactly over windows of at most this many steps: its modes
# may hold a fast mode only briefly (a stiff contact, closed for a moment), so a window far
# shorter than the run usually ends at a transition anyway
WINDOW_POINTS = 20_000
ARM_WINDOW = 1e-6  # ... or once this fraction of the segment has passed, whatever its level
GRAZE = 10.0  # a guard scanned on a time-stepper's dense output falls below GRAZE rtol


@dataclass(frozen=True)
class _Guard:
    """Guard ``j`` of instance ``i`` of modal element group ``group``."""

    group: Any
    i: int
    j: int


def _guards(ode: ReducedODE) -> list[_Guard]:
    return [
        _Guard(g, i, j)
        for g in ode.dae.modal_groups
        for i in range(len(g))
        for j in range(g.n_guards)
    ]


def _guard_values(ode: ReducedODE, x, v, t, a=None) -> np.ndarray:
    """Every guard of the present modes at node motions x, v (and accelerations a, for the
    guards that need them: a stuck friction's force) (n_nodes, k): (n_guards, k)."""
    ode.dae.bind_links()
    parts = [
        (g.guards(x, v, t, a) if g.guards_use_acceleration else g.guards(x, v, t)).reshape(
            -1, x.shape[1]
        )
        for g in ode.dae.modal_groups
    ]
    return np.vstack(parts) if parts else np.zeros((0, x.shape[1]))


def _run_segments(ode, t_end, t_out, method, rtol, atol, builtin, events, progress):
    """Integrate from one transition of element modes to the next (one segment when the
    network has no modes).  Returns (segments as (ode, run, held), transitions, methods)."""
    dae = ode.dae
    modal = dae.modal_groups
    initial = {id(g): {k: v.copy() for k, v in g.held.items()} for g in modal}
    # the caller's reduced system serves its own modes, and a run that comes back to them
    # restarts it: give its initial state back at the end
    first, given = ode, (ode.y0.copy(), dae.x0.copy(), ode._u_last.copy())
    cache = {(dae.mode_key(), dae.joint_key(dae.x0)): ode}
    segments: list = []
    transitions: list[Transition] = []
    used: list[str] = []
    t0, at_once, same = 0.0, 0, 0
    breaks = _breakpoints(dae, t_end)
    try:
        while True:
            at_zero = np.zeros(0)
            if modal and at_once <= MAX_AT_ONCE * max(len(_guards(ode)), 1):
                fired, at_zero = _fire_at_start(ode, t0, t_end)
                if fired:
                    at_once += 1
                    x, v, z, E = _state_at(ode, t0, ode.y0)
                    # before the first segment, the switches only settle the initial modes,
                    # which were guessed from given values (a zero-mass node has none)
                    record = transitions if segments else []
                    ode = _switch(ode, cache, fired, t0, x, v, z, E, record)
                    continue
            m = choose_method(ode, t_end - t0, rtol)[0] if method == "auto" else method
            problem = exact_problem(ode) if m == "exact" else None
            if problem:
                raise NetsimError(problem)
            if m not in used:
                used.append(m)
            if m == "exact":
                run = _run_exact(ode, t0, t_end, t_out, builtin, events)
            else:
                run = _run_ivp(
                    ode,
                    t0,
                    t_end,
                    t_out,
                    m,
                    rtol,
                    atol,
                    builtin,
                    events,
                    progress,
                    at_zero,
                    breaks,
                )
            held = {id(g): {k: v.copy() for k, v in g.held.items()} for g in modal}
            segments.append((ode, run, held))
            if run.stop is None:
                break
            t_prev = t0
            t0, y_stop, fired = run.stop
            x, v, z, E = _state_at(ode, t0, y_stop)
            at_once = 0
            same = same + 1 if fired and t0 - t_prev <= 1e-12 * t_end else 0
            if same > MAX_AT_ONCE * max(len(_guards(ode)), 1):
                names = sorted({gd.group.names[gd.i] for gd in fired})
                raise SolverError(
                    f"element(s) {', '.join(names)} switch mode back and forth at t = {t0:.6g} s "
                    "without the motion moving on (a contact that carries no force, e.g. on a "
                    "zero-mass node held by nothing else?); try --method exact for a "
                    "piecewise-linear network, or give the node a small mass"
                )
            if len(transitions) >= MAX_TRANSITIONS:
                raise SolverError(
                    f"more than {MAX_TRANSITIONS:,} mode transitions by t = {t0:.6g} s: the "
                    "contacts chatter; add damping, or check the model"
                )
            a_before = ode.motion(np.array([t0]), y_stop[:, None])[2][:, 0]
            ode = _switch(ode, cache, fired, t0, x, v, z, E, transitions)
            a_after = ode.motion(np.array([t0]), ode.y0[:, None])[2][:, 0]
            run.switch = {"x": x, "v": v, "a_before": a_before, "a_after": a_after}
    finally:
        for g in modal:  # leave the network as it was given
            g.held = {k: v.copy() for k, v in initial[id(g)].items()}
        first.y0, first.dae.x0, first._u_last = given
    return segments, transitions, used


def _breakpoints(dae, t_end: float) -> np.ndarray:
    """Instants in (0, t_end) where a prescribed motion or a source is not smooth: the
    time-steppers stop there and restart, instead of stepping across a corner."""
    parts = [np.asarray(m.breakpoints, dtype=float) for m in dae.prescribed.values()]
    parts += [
        np.asarray(g.breakpoints(), dtype=float) for g in dae.groups if hasattr(g, "breakpoints")
    ]
    if not parts:
        return np.zeros(0)
    b = np.unique(np.concatenate(parts))
    return b[(b > 0) & (b < t_end * (1 - 1e-12))]


def _switch(ode, cache, fired, t0, x, v, z, E, transitions) -> ReducedODE:
    """Apply the fired transitions; the reduced system of the new modes, restarted from the
    state reached (its reduction is cached per combination of modes)."""
    heat = 0.0
    for gd in fired:
        g = gd.group
        old = g.modes[g.mode[gd.i]]
        heat += g.transition(gd.i, gd.j, x, v)
        new = g.modes[g.mode[gd.i]]
        last = transitions[-1] if transitions and g.strict_guards else None
        if last is not None and (last.time, last.element, last.new) == (t0, g.names[gd.i], old):
            # a mode the motion did not admit, left at once (a friction that stops and slips
            # back): one transition from the mode before it
            transitions.pop()
            old = last.old
        if old != new:
            transitions.append(Transition(float(t0), g.names[gd.i], old, new))
    # a joint (a stuck friction) holds its nodes where they were when it stuck
    key = (ode.dae.mode_key(), ode.dae.joint_key(x))
    nxt = cache.get(key)
    if nxt is None:
        nxt = cache[key] = ReducedODE(ode.dae.in_present_modes(x, v), park=True)
    E = np.array(E, dtype=float)
    E[0] += heat  # stored energy that a switch lets go of becomes heat
    nxt.restart(x, v, z, E)
    return nxt


def _state_at(ode: ReducedODE, t: float, y: np.ndarray):
    """(x, v, z, energies) of every node at one instant."""
    x, v, _, z = ode.motion(np.array([t]), y[:, None])
    return x[:, 0], v[:, 0], z[:, 0], y[ode.layout.energies]


def _fire_at_start(ode: ReducedODE, t0: float, t_end: float):
    """Guards that fall through zero right at the start of a segment (a contact that the
    motion closes at once, a mode the restart left inconsistent).

    Judged from each guard's value and first two time derivatives at ``t0``, taken on the
    second-order Taylor expansion of the motion (exact for affine guards whatever the
    stiffness, since no step is integrated): a guard at zero (or below) fires when its slope
    is negative, or when its slope is nil and its curvature negative - so a crush that stops
    exactly at a switch, its rate zero to round-off, does not chatter back and forth.
    Returns (the guards that fire, and for each guard at zero the level it must rise above
    before a fall through zero counts: ``ARM`` of its scale of variation over the run)."""
    guards = _guards(ode)
    if not guards:
        return [], np.zeros(0, dtype=bool)
    y0 = ode.y0
    f0 = ode.rhs(t0, y0)
    d = 1e-7 * t_end
    y2 = (ode.rhs(t0 + d, y0 + d * f0) - ode.rhs(t0 - d, y0 - d * f0)) / (2 * d)
    e = 1e-3 * t_end
    ts = t0 + np.array([-e, 0.0, e])
    Y = np.stack([y0 - e * f0 + e * e / 2 * y2, y0, y0 + e * f0 + e * e / 2 * y2], axis=1)
    x, v, a, _ = ode.motion(ts, Y)
    G = _guard_values(ode, x, v, ts, a)
    g0 = G[:, 1]
    g1 = (G[:, 2] - G[:, 0]) / (2 * e)
    g2 = (G[:, 2] - 2 * G[:, 1] + G[:, 0]) / (e * e)
    scale = np.abs(g1) * t_end + np.abs(g2) * t_end**2 + 1e-300
    flat = np.abs(g1) <= 1e-8 * np.abs(g2) * t_end
    falling = np.where(flat, g2 < 0, g1 < 0)
    zero = np.abs(g0) <= 1e-9 * scale
    fire = (zero | (g0 < 0)) & falling
    # a strict guard below zero: the mode does not hold here at all (see Element.strict_guards)
    strict = np.array([gd.group.strict_guards for gd in guards], dtype=bool)
    fire |= strict & ~zero & (g0 < 0)
    return [gd for gd, f in zip(guards, fire) if f], np.where(zero, ARM * scale, 0.0)


# -- the exact path ---------------------------------------------------------------------------
def _run_exact(ode, t0, t_end, t_out, builtin, events) -> _Run:
    """One segment from ``t0`` on the exact flow of its (linear) modes, to ``t_end`` or to the
    first guard crossing, located on each step's interpolant (see :mod:`netsim.linear`); with
    inputs that are polynomials in t, piece by piece between their breakpoints."""
    ls = exact_system(ode, t0, t_end)
    lay = ode.layout
    w0 = ls.initial(ode.y0[lay.motion])
    E0 = ode.y0[lay.energies]
    outputs = np.linspace(0.0, t_end, MIN_STEPS + 1) if t_out is None else t_out
    horizon = t_end - t0
    local = outputs[outputs >= t0] - t0
    guards = _guards(ode)
    while True:
        try:
            flow = ls.flow(
                w0,
                horizon,
                np.clip(local, 0.0, horizon),
                WINDOW_POINTS if guards else MAX_POINTS,
            )
            break
        except TooManySteps:
            # a fast mode that lives only in these modes (a stiff contact, closed for a short
            # while): follow it over a window, then go on from there
            if not guards or horizon < 1e-9 * t_end:
                raise
            horizon /= 8
    run_end = horizon
    stop = None
    if horizon < t_end - t0:  # the window ends the segment, with no transition
        W, E = flow.at(np.array([horizon]))
        stop = [t0 + horizon, _y_of(ode, W, E, E0)[:, 0], []]
    if guards:
        found = _located(flow, _guard_rows(ode, ls), np.full(len(guards), -1.0))
        first = np.array([times[0] if len(times) else np.inf for times, _, _ in found])
        t_stop = float(first.min())
        if t_stop < horizon:
            run_end = t_stop
            fired = [gd for gd, tk in zip(guards, first) if tk <= t_stop + 1e-12 * t_end]
            W, E = flow.at(np.array([t_stop]))
            stop = [t0 + t_stop, _y_of(ode, W, E, E0)[:, 0], fired]
    user = {}
    if events:

        def dense(ts):
            return _y_of(ode, *flow.at(ts), E0)

        Yg = _y_of(ode, flow.W, flow.E, E0)
        for ev in events:
            times = locate_user(_bare(ode, ev, t0), ev.direction, flow.t, Yg, dense)
            times = times[times <= run_end]
            if ev.terminal and len(times):
                times = times[:1]
                if times[0] < run_end:
                    run_end, stop = float(times[0]), None
            user[ev.name] = (times + t0, dense(times))
    t, Y, motion = _exact_outputs(ode, ls, flow, local, run_end, E0, stop is not None)
    run = _Run(t + t0, Y, motion, user=user, start=t0)
    if stop is not None:
        stop[0] = t0 + run_end
        run.stop = tuple(stop)
    if not builtin:  # nothing to locate (a component test: no mass, no target)
        return run
    rows = _functionals(ode, ls, builtin)  # (event function rows, value rows)
    found = _located(
        flow, np.array([g_row for g_row, _ in rows]), np.array([ev.direction for ev in builtin])
    )
    kept = [times <= run_end for times, _, _ in found]
    # the reported values on the same steps' interpolants (only those steps are sampled), of
    # every event at once
    V = np.array([val_row for _, val_row in rows]).reshape(len(rows), -1)
    counts = [int(k.sum()) for k in kept]
    owner = np.repeat(np.arange(len(rows)), counts)
    steps = np.concatenate([f[1][k] for f, k in zip(found, kept)] + [np.zeros(0, dtype=int)])
    tau = np.concatenate([f[2][k] for f, k in zip(found, kept)] + [np.zeros(0)])
    values = np.split(_interp(flow.samples(V, steps, owner), tau), np.cumsum(counts)[:-1])
    ends = V @ flow.at(np.array([0.0, run_end]))[0]  # every value at the segment's two ends
    for k, (ev, (times, _, _)) in enumerate(zip(builtin, found)):
        _store(run, ev, times[kept[k]] + t0, values[k], ends[k], run_end, t0)
    return run


def _guard_rows(ode: ReducedODE, ls) -> np.ndarray:
    """Every guard as an affine functional of w = [s, 1] (exact: in a linear mode a guard is
    affine in the node motion, which is linear in w): its values at w = 0 and the unit
    vectors."""
    n1 = ls.Jh.shape[0]
    U = np.hstack([np.zeros((n1, 1)), np.eye(n1)])
    x, v = ls.Cx @ U, ls.Cv @ U
    G = _guard_values(ode, x, v, np.zeros(n1 + 1), ls.Ca @ U)
    rows = G[:, 1:] - G[:, :1]
    rows[:, -1] = G[:, -1]
    return rows


def _exact_outputs(ode, ls, flow: ExactFlow, outputs, run_end, E0, stopped: bool):
    """Output times of a segment (local time) and the exact states there: up to ``run_end``,
    which a stopped segment leaves to the next one."""
    t = outputs[outputs < run_end] if stopped else outputs[outputs <= run_end]
    if not stopped and run_end < outputs[-1] and (len(t) == 0 or t[-1] < run_end):
        t = np.append(t, run_end)
    W, E = flow.at(t)
    x, v, a = ls.motion(t, W)
    return t, _y_of(ode, W, E, E0), (x, v, a, np.zeros((0, len(t))))


def _y_of(ode: ReducedODE, W: np.ndarray, E: np.ndarray, E0) -> np.ndarray:
    lay = ode.layout
    y = lay.empty(W.shape[1])
    y[lay.motion] = W[: lay.n_motion]
    y[lay.energies] = E + np.asarray(E0)[:, None]
    return y


def _functionals(ode, ls, builtin):
    """For each built-in event: (row of its function, row of the value it reports) on w."""
    nodes = ode.dae.node_names
    pairs = _element_nodes(ode)
    out = []
    for ev in builtin:
        if isinstance(ev, Rebound):
            i = nodes.index(ev.node)
            out.append((ls.Ca[i], ls.Cv[i]))
        elif ev.target in nodes:
            i = nodes.index(ev.target)
            out.append((ls.Cv[i], ls.Cx[i]))
        else:
            f, t = pairs[ev.target]
            out.append((ls.Cv[f] - ls.Cv[t], ls.Cx[f] - ls.Cx[t]))
    return out


def _located(flow: ExactFlow, rows: np.ndarray, directions: np.ndarray) -> list:
    """Crossings on the flow of the functionals ``rows`` (of w) in ``directions`` (+1 rising,
    -1 falling, 0 both), each sampled at the first 7 of the 8 points of every location step
    (:meth:`ExactFlow.sequences`) and refined on its step's interpolating polynomial (exact
    to round-off on the exact flow).  A functional's extrema (crossings of its derivative, the
    functional ``row @ Jh``) join its samples, after those at the same place, so that a
    grazing pair of crossings closer than the samples is found too.  The samples of all the
    functionals are one array (each its own segment), as many functionals at once as
    ``SAMPLE_VALUES`` samples allow.  Per functional: (local times [s], steps, fractions)."""
    st = flow.location
    L = len(st.first)
    n = 7 * L + 1  # samples of one functional
    u = np.append((np.arange(L)[:, None] + NODES[None, :7]).ravel(), L)  # their positions
    per = max(1, SAMPLE_VALUES // (2 * n))
    out: list = []
    for lo in range(0, len(rows), per):
        C, d = rows[lo : lo + per], np.asarray(directions[lo : lo + per], dtype=float)
        r = len(C)
        dC = C @ flow.ls.Jh
        both = flow.sequences(np.vstack([dC, C]))
        offsets = n * np.arange(r + 1)
        where = np.tile(u, r)
        ue, se, own = _refine_on_steps(flow, both[:r].ravel(), offsets, where, dC, 0 * d)
        # the extrema into their functional's samples, each after the samples at or before it
        # (7 a step before its own step, then those of its own and the next step's first)
        nodes = se[:, None] + np.append(NODES[:7], 1.0)[None, :]
        at = own * n + 7 * se + np.sum(nodes <= ue[:, None], axis=1)
        ge = _interp(flow.samples(C, se, own), ue - se)
        seq = _inserted(both[r:].ravel(), at, ge)
        where = _inserted(where, at, ue)
        offsets = offsets + np.searchsorted(own, np.arange(r + 1))
        ur, s, own = _refine_on_steps(flow, seq, offsets, where, C, d)
        tau = ur - s
        t = st.time(flow.t, s, tau)
        cut = np.searchsorted(own, np.arange(1, r))  # own is in order of functional
        out += list(zip(np.split(t, cut), np.split(s, cut), np.split(tau, cut)))
    return out


def _inserted(a: np.ndarray, at: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``np.insert(a, at, values)`` for a few sorted places ``at``, in one copy."""
    out = np.empty(len(a) + len(at))
    prev = 0
    for k, (p, value) in enumerate(zip(at.tolist(), values)):
        out[prev + k : p + k] = a[prev:p]
        out[p + k] = value
        prev = p
    out[prev + len(at) :] = a[prev:]
    return out


def _refine_on_steps(flow: ExactFlow, seq, offsets, where, C: np.ndarray, directions):
    """Roots of the functionals ``C[k]``, whose samples are ``seq[offsets[k]:offsets[k+1]]``
    at positions (location step index + fraction) ``where``, between adjacent samples of a
    sign change in ``directions[k]``, on the interpolants of the steps they fall in.  One
    Illinois iteration serves the brackets of them all (each converges as it would alone).
    Returns (root positions, steps, owners), in order of functional and time."""
    S = len(flow.location.first)
    i, j, owner = _brackets_of_segments(seq, offsets, directions)
    # a bracket across samples hidden in the noise floor: take its last raw sign change
    for m in np.flatnonzero(j - i > 1):
        seg = seq[i[m] : j[m] + 1]
        opposite = np.flatnonzero(np.sign(seg[:-1]) != np.sign(seg[-1]))
        i[m] = i[m] + int(opposite[-1])
        j[m] = i[m] + 1
    s = np.minimum(np.floor(where[i]).astype(np.int64), S - 1)
    lo, hi, f_lo, f_hi = where[i] - s, where[j] - s, seq[i], seq[j]
    tau = lo
    if len(owner):
        G = flow.samples(C, s, owner)
        if len(owner) > FEW_BRACKETS:
            tau = illinois(lambda tt: _interp(G, tt), lo, hi, f_lo, f_hi)
        else:
            tau = np.array(
                [
                    illinois_one(lambda x, F=F: _interp_one(F, x), *ends)
                    for F, *ends in zip(G.tolist(), lo.tolist(), hi.tolist(), f_lo, f_hi)
                ]
            )
    return s + tau, s, owner


def _brackets_of_segments(seq: np.ndarray, offsets: np.ndarray, directions):
    """:func:`brackets` of every segment ``seq[offsets[k]:offsets[k+1]]`` in ``directions[k]``
    at once: (i, j, segment) of each bracket, indices into ``seq``, in order.  Where the raw
    sign changes of a segment all have significant neighbours (a smooth function), its
    brackets are those neighbours; a segment with changes in its noise floor is left to
    :func:`brackets` itself."""
    directions = np.asarray(directions, dtype=float)
    positive = seq > 0
    change = positive[1:] != positive[:-1]
    change[offsets[1:-1] - 1] = False  # no bracket joins two segments
    raw = np.flatnonzero(change)
    empty = np.zeros(0, dtype=np.int64)
    if len(raw) == 0:
        return empty, empty, empty
    size = np.abs(seq)
    floor = NOISE * np.maximum(np.maximum.reduceat(size, offsets[:-1]), 1e-300)
    seg = np.searchsorted(offsets, raw, side="right") - 1
    plain = (size[raw] > floor[seg]) & (size[raw + 1] > floor[seg])
    noisy = np.unique(seg[~plain]) if not plain.all() else raw[:0]
    keep = ~np.isin(seg, noisy) if len(noisy) else plain
    i, j, own = raw[keep], raw[keep] + 1, seg[keep]
    dirs = directions[own]
    along = (dirs == 0) | (positive[j] == (dirs > 0))
    i, j, own = i[along], j[along], own[along]
    if len(noisy):
        parts = [(i, j, own)]
        for k in noisy.tolist():
            a, b = brackets(seq[offsets[k] : offsets[k + 1]], directions[k])
            parts.append((a + offsets[k], b + offsets[k], np.full(len(a), k)))
        i, j, own = (np.concatenate(p) for p in zip(*parts))
        order = np.argsort(i, kind="stable")
        i, j, own = i[order], j[order], own[order]
    return i, j, own


def _interp_one(F: list[float], tau: float) -> float:
    """:func:`_interp` of one row at one point, in plain floats."""
    num = den = 0.0
    for node, weight, value in zip(_NODES, _BARY, F):
        d = tau - node
        if d == 0.0:
            return value
        w = weight / d
        num += w * value
        den += w
    return num / den


def _interp(F: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Barycentric interpolation of rows F (K, 8) on NODES at tau (K,); a few, in plain
    floats."""
    if len(tau) <= FEW_BRACKETS:
        return np.array([_interp_one(f, x) for f, x in zip(F.tolist(), tau.tolist())])
    d = tau[:, None] - NODES[None, :]
    hit = d == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        w = BARY[None, :] / d
        p = np.sum(w * F, axis=1) / np.sum(w, axis=1)
    rows = np.flatnonzero(hit.any(axis=1))
    p[rows] = F[rows, np.argmax(hit[rows], axis=1)]
    return p


# -- the time-stepping path -------------------------------------------------------------------
def _run_ivp(
    ode,
    t0,
    t_end,
    t_out,
    method,
    rtol,
    atol,
    builtin,
    events,
    progress,
    at_zero=(),
    breaks=(),
) -> _Run:
    """One segment from ``t0`` by ``solve_ivp``, to ``t_end`` or to the first guard crossing
    (terminal events of solve_ivp), restarted at every one of the inputs' ``breaks``."""
    from scipy.integrate import solve_ivp  # here: the exact path never pays for its import

    options: dict = {}
    if method in ("LSODA", "BDF", "Radau") and ode.has_jacobian:
        if method == "LSODA":
            options["jac"] = lambda t, y: ode.jac(t, y).toarray()
        else:
            options["jac"] = ode.jac
    diverged: list[float] = []
    calls = [0]

    def fun(t, y):
        if diverged:
            return np.zeros_like(y)
        calls[0] += 1
        if calls[0] > MAX_RHS_CALLS:  # a stalled solver: raising ends even LSODA's loop
            raise SolverError(
                f"the solver ({method}) made {MAX_RHS_CALLS:,} evaluations and reached only "
                f"t = {t:.6g} s; try another --method (RK45 for non-smooth laws, Radau for "
                "stiff networks) or looser --rtol/--atol"
            )
        dy = ode.rhs(t, y)
        # A diverging run can stall LSODA inside its Fortran loop (an exception raised here
        # does not reach it): freeze the state instead, and report once solve_ivp returns.
        if not (np.all(np.isfinite(dy)) and np.max(np.abs(y), initial=0.0) < DIVERGED):
            diverged.append(t)
            return np.zeros_like(y)
        if progress is not None:
            progress(t)
        return dy

    guards = _guards(ode)
    wrapped = [_wrap(ode, e) for e in events] + _guard_events(
        ode, guards, at_zero, t0 + ARM_WINDOW * (t_end - t0)
    )
    # restart at every breakpoint of the inputs rather than step across it, within this one
    # segment (a measured table has a corner at every sample)
    breaks = np.asarray(breaks, dtype=float)
    edges = np.concatenate([[t0], breaks[(breaks > t0) & (breaks < t_end)], [t_end]])
    if not wrapped and len(edges) == 2 and stepping.streamable(ode, method):
        return _run_streamed(ode, t0, t_end, t_out, method, rtol, atol, builtin, progress)
    pieces, y0 = [], ode.y0
    for a, b in zip(edges[:-1], edges[1:]):
        piece = solve_ivp(
            fun,
            (a, b),
            y0,
            method=method,
            rtol=rtol,
            atol=atol,
            events=wrapped or None,
            dense_output=True,
            **options,
        )
        pieces.append(piece)
        if piece.status != 0 or diverged:
            break
        y0 = piece.y[:, -1]
    sol = _joined(pieces)
    if diverged:
        raise SolverError(
            f"the solution diverged at t = {diverged[0]:.6g} s (|state| beyond {DIVERGED:g}); "
            "check the elements' laws and parameters for a force that grows without bound, "
            f"or try --method {'LSODA' if method == 'Radau' else 'Radau'}"
        )
    if sol.status < 0:
        other = " or ".join(m for m in ("Radau", "LSODA") if m != method)
        raise SolverError(
            f"the solver ({method}) failed at t = {sol.t[-1]:.6g} s: {sol.message}; try "
            f"--method {other}, looser --rtol/--atol, or check the model's parameters"
        )
    run_end = float(sol.t[-1])
    t_events = list(sol.t_events or [])
    fired = [gd for gd, te in zip(guards, t_events[len(events) :]) if len(te)]
    stopped = bool(fired) and sol.status == 1
    dense = sol.sol
    y_events = sol.y_events or []
    missed = None
    if guards and len(sol.t) > 1:
        missed = _missed_guard(ode, guards, sol, at_zero, rtol)
    if missed is not None and missed[0] < run_end:
        # a guard dipped below zero within a step (a grazing contact): the run ends there
        run_end, fired, stopped = missed[0], missed[1], True
        keep = sol.t < run_end
        y_end = dense(np.array([run_end]))
        sol = SimpleNamespace(
            t=np.append(sol.t[keep], run_end), y=np.hstack([sol.y[:, keep], y_end])
        )
        t_events = [te[te <= run_end] for te in t_events]
    if t_out is None:
        t, Y = sol.t, sol.y
        if stopped:
            t, Y = t[:-1], Y[:, :-1]
    else:
        inside = (t_out >= t0) & ((t_out < run_end) if stopped else (t_out <= run_end))
        t = t_out[inside]
        if not stopped and run_end < t_out[-1] and (len(t) == 0 or t[-1] < run_end):
            t = np.append(t, run_end)
        Y = dense(t) if len(t) else ode.layout.empty(0)
    user = {e.name: (te, ye[: len(te)]) for e, te, ye in zip(events, t_events, y_events)}
    run = _Run(t, Y, None, user=user, start=t0)
    if stopped:
        fired += _together(ode, guards, fired, sol)
        run.stop = (run_end, sol.y[:, -1], fired)
    if builtin and len(sol.t) > 1:
        _locate_builtin_ivp(ode, run, builtin, sol, dense, run_end)
    return run


def _run_streamed(ode, t0, t_end, t_out, method, rtol, atol, builtin, progress) -> _Run:
    """One segment of a linear time-invariant network by :mod:`netsim.stepping`: no dense
    output kept, energies by quadrature, the built-in events located block by block."""
    table = _EventTable(ode, builtin)
    directions = np.array([np.sign(e.direction) for e in builtin], dtype=float)
    out = stepping.run(
        ode,
        table,
        t0,
        t_end,
        t_out,
        method,
        rtol,
        atol,
        directions,
        progress,
        MAX_RHS_CALLS,
        DIVERGED,
    )
    run = _Run(out.t, out.Y, _affine_motion(ode, table, out.Y), start=t0)
    first, last = out.first.tolist(), out.last.tolist()  # floats, once: 20,000 events at 10k
    for k, e in enumerate(builtin):
        times, values = out.crossings[k]
        _store_ivp(run, e, times, values, t0, first[k], out.t_end, last[k])
    return run


def _affine_motion(ode, table, Y: np.ndarray) -> tuple | None:
    """(x, v, a, z) of every node at the output states Y of a linear time-invariant segment:
    positions ``x = X s + x_c`` by :meth:`ReducedODE.motion_maps`, so that ``v = X s'`` and
    ``a = X J s'`` with ``s' = J s + b``, exactly and for every node (``ode.motion`` takes a
    central difference along the path for the zero-mass nodes, most of the time of a
    thousand-unit Maxwell chain's outputs; the maps' own V leaves the velocities of nodes
    held by springs alone at 0, as :meth:`ReducedODE.complete` does); None without maps."""
    maps = ode.motion_maps()
    if maps is None:
        return None
    X, x_c = maps[:2]
    S = Y[: ode.n_motion]
    rate = table._J @ S + table._b[:, None]  # s'
    x, v, a = X @ S + x_c[:, None], X @ rate, X @ (table._J @ rate)
    return x, v, a, np.zeros((0, Y.shape[1]))


def _joined(pieces: list):
    """One solve_ivp result from runs over consecutive intervals: times, states, events and a
    dense output that dispatches to each piece's own."""
    if len(pieces) == 1:
        return pieces[0]
    t = np.concatenate([pieces[0].t] + [p.t[1:] for p in pieces[1:]])
    y = np.hstack([pieces[0].y] + [p.y[:, 1:] for p in pieces[1:]])
    bounds = np.array([p.t[-1] for p in pieces[:-1]])

    def dense(tt):
        tt = np.atleast_1d(np.asarray(tt, dtype=float))
        k = np.searchsorted(bounds, tt, side="left")
        out = np.empty((y.shape[0], len(tt)))
        for j in np.unique(k):
            sel = k == j
            out[:, sel] = pieces[j].sol(tt[sel])
        return out

    dense.pieces, dense.bounds = [p.sol for p in pieces], bounds  # for Pairs

    last = pieces[-1]
    n_ev = len(last.t_events or [])
    t_events = [np.concatenate([p.t_events[e] for p in pieces]) for e in range(n_ev)]
    y_events = [
        np.vstack([p.y_events[e].reshape(-1, y.shape[0]) for p in pieces]) for e in range(n_ev)
    ]
    return SimpleNamespace(
        t=t,
        y=y,
        sol=dense,
        status=last.status,
        message=last.message,
        t_events=t_events or None,
        y_events=y_events or None,
    )


def _missed_guard(ode: ReducedODE, guards: list[_Guard], sol, arm_at, rtol: float):
    """The first fall through zero of a guard that solve_ivp's events, which compare signs at
    its own steps only, stepped over (a contact that closes for a fraction of a step).

    The guards and their rates (exact for affine guards) are sampled ``SUBSAMPLES`` times a
    step on the dense output, with their minima located where the rate rises through zero; a
    guard counts as fallen once it is below ``GRAZE`` rtol of its range (shallower dips are
    within the stepper's own error, and a touch such as an elastic rebound to exactly the
    yield force is no crossing).  Returns (time, guards) or None."""
    t0 = float(sol.t[0])
    frac = np.arange(SUBSAMPLES) / SUBSAMPLES
    ts = np.append((sol.t[:-1, None] + frac[None, :] * np.diff(sol.t)[:, None]).ravel(), sol.t[-1])
    span = max(float(sol.t[-1] - t0), 1e-300)
    e = 1e-6 * span

    def values(tt: np.ndarray):
        x, v, a, _ = ode.motion(tt, sol.sol(tt))
        g = _guard_values(ode, x, v, tt, a)
        up = _guard_values(ode, x + e * v, v + e * a, tt, a)
        down = _guard_values(ode, x - e * v, v - e * a, tt, a)
        return g, (up - down) / (2 * e)

    G, R = values(ts)
    arm = np.zeros(len(guards)) if len(arm_at) == 0 else np.asarray(arm_at, dtype=float)
    best: tuple[float, list[_Guard]] | None = None
    for k in range(len(guards)):
        i, j = brackets(R[k], 1.0)  # minima of the guard
        tm = np.zeros(0)
        if len(i):
            tm = illinois(lambda tt, k=k: values(tt)[1][k], ts[i], ts[j], R[k, i], R[k, j])
        order = np.argsort(np.concatenate([ts, tm]), kind="stable")
        t_s = np.concatenate([ts, tm])[order]
        g_s = np.concatenate([G[k], values(tm)[0][k] if len(tm) else np.zeros(0)])[order]
        floor = max(NOISE, GRAZE * rtol) * float(np.max(np.abs(g_s)))
        armed = (g_s > arm[k]) | (t_s > t0 + ARM_WINDOW * span)
        start = np.flatnonzero(armed)
        if len(start) == 0:
            continue
        below = np.flatnonzero((g_s < -floor) & (np.arange(len(g_s)) >= start[0]))
        above = np.flatnonzero((g_s > 0) & (np.arange(len(g_s)) >= start[0]))
        if len(below) == 0 or len(above) == 0 or above[0] > below[0]:
            continue
        hi = below[0]
        lo = above[above < hi][-1]
        root = float(
            illinois(
                lambda tt, k=k: values(tt)[0][k],
                t_s[lo : lo + 1],
                t_s[hi : hi + 1],
                g_s[lo : lo + 1],
                g_s[hi : hi + 1],
            )[0]
        )
        if best is None or root < best[0] - 1e-12 * abs(root):
            best = (root, [guards[k]])
        elif abs(root - best[0]) <= 1e-12 * abs(root):
            best[1].append(guards[k])
    return best


def _together(ode: ReducedODE, guards: list[_Guard], fired: list[_Guard], sol) -> list[_Guard]:
    """Guards that reach zero at the same instant as the one that stopped the run (two
    contacts in series let go together): solve_ivp reports only the first terminal event."""
    if not fired or len(sol.t) < 2:
        return []
    ts = sol.t[-2:]
    x, v, a, _ = ode.motion(ts, sol.y[:, -2:])
    g = _guard_values(ode, x, v, ts, a)
    near = (g[:, 0] > 0) & (np.abs(g[:, 1]) <= 1e-9 * g[:, 0])
    return [gd for gd, k in zip(guards, near) if k and gd not in fired]


def _guard_events(ode: ReducedODE, guards: list[_Guard], arm_at, window: float) -> list:
    """One terminal solve_ivp event per guard (falling through zero); the guards of one
    instant are computed once for all of them.  A guard at zero at the start that did not
    fire there counts as below zero until it has risen above its level ``arm_at`` (see
    _fire_at_start) or the time passes ``window``: its round-off, and the solver's error,
    around zero right after a switch is no crossing."""
    last: dict = {}
    arm_at = np.zeros(len(guards)) if len(arm_at) == 0 else np.asarray(arm_at, dtype=float)
    armed = arm_at <= 0

    def values(t, y):
        key = (t, y.tobytes())
        if last.get("key") != key:
            x, v, a, _ = ode.motion(np.array([t]), y[:, None])
            last["key"], last["g"] = key, _guard_values(ode, x, v, np.array([t]), a)[:, 0]
        return last["g"]

    out = []
    for k in range(len(guards)):

        def f(t, y, k=k):
            g = values(t, y)[k]
            if not armed[k]:
                if g <= arm_at[k] and t <= window:
                    return -1e-300
                armed[k] = True
            return g

        f.terminal, f.direction = True, -1.0
        out.append(f)
    return out


class _EventTable:
    """The built-in events as index arrays, evaluated for all of them at once.

    A crush peak's function is ``v[p] - v[q]`` and its value ``x[p] - x[q]`` (q is a zero row for
    a node); a rebound's function is ``a[p]`` and its value ``v[p]``.
    """

    def __init__(self, ode: ReducedODE, builtin) -> None:
        index = {n: i for i, n in enumerate(ode.dae.node_names)}
        zero = ode.dae.n_nodes  # an appended row of zeros
        elements = any(not isinstance(ev, Rebound) and ev.target not in index for ev in builtin)
        pairs = _element_nodes(ode) if elements else {}
        p, q = np.empty(len(builtin), dtype=np.int64), np.full(len(builtin), zero)
        self.rebound = np.array([isinstance(ev, Rebound) for ev in builtin], dtype=bool)
        for k, ev in enumerate(builtin):
            if isinstance(ev, Rebound):
                p[k] = index[ev.node]
            elif ev.target in index:
                p[k] = index[ev.target]
            else:
                p[k], q[k] = pairs[ev.target]
        self.ode, self.p, self.q = ode, p, q
        # where a node's x and v sit in the state (inertial nodes), or its constant position
        # (fixed, not driven): crush events of such nodes need no evaluation of the network
        n, ls = ode.dae.n_nodes, ode.layout
        self._xrow, self._vrow = np.full(n + 1, -1), np.full(n + 1, -1)
        inertial = ode.roles.inertial
        self._xrow[inertial] = np.arange(ls.x_I.start, ls.x_I.stop)
        self._vrow[inertial] = np.arange(ls.v_I.start, ls.v_I.stop)
        still = np.append(ode.dae.fixed, True)
        still[list(ode.dae.prescribed)] = False
        self._still = still
        self._x_still = np.append(ode.dae.x0, 0.0)
        # a linear time-invariant network's accelerations are rows of s' = J s + b: a rebound
        # of an inertial node then costs one sparse row, not an evaluation of the network
        self._lti = is_lti(ode)
        if self._lti:
            nm = ode.n_motion
            self._J = ode.jac(0.0, ode.y0)[:nm, :nm].tocsr()
            self._b = ode.rhs(0.0, np.zeros(len(ode.y0)))[:nm]

    def _direct(self, rows: np.ndarray) -> np.ndarray:
        """Which events ``rows`` are read from the states: crushes of nodes that are states or
        at rest, and (linear time-invariant networks) rebounds of inertial nodes."""
        known = (self._vrow >= 0) | self._still
        crush = ~self.rebound[rows] & known[self.p[rows]] & known[self.q[rows]]
        return crush | (self.rebound[rows] & self._lti & (self._vrow[self.p[rows]] >= 0))

    def _from_states(self, Y: np.ndarray, rows: np.ndarray, columns: np.ndarray):
        """(function, value) of crush events ``rows[j]`` at column ``columns[j]`` of Y, read
        from the states: v_p - v_q and x_p - x_q, a node at rest contributing 0 and x0."""

        def pick(row_of: np.ndarray, nodes: np.ndarray, rest: np.ndarray) -> np.ndarray:
            r = row_of[nodes]
            return np.where(r >= 0, Y[np.maximum(r, 0), columns], rest)

        p, q = self.p[rows], self.q[rows]
        zero = np.zeros(len(rows))
        g = pick(self._vrow, p, zero) - pick(self._vrow, q, zero)
        val = pick(self._xrow, p, self._x_still[p]) - pick(self._xrow, q, self._x_still[q])
        reb = np.flatnonzero(self.rebound[rows])
        if len(reb):  # a = (J s + b) at the node's velocity row, one sparse row per event
            J = self._J[self._vrow[p[reb]]]
            owner = np.repeat(np.arange(len(reb)), np.diff(J.indptr))
            terms = J.data * Y[J.indices, columns[reb][owner]]
            g[reb] = np.bincount(owner, terms, len(reb)) + self._b[self._vrow[p[reb]]]
            val[reb] = Y[self._vrow[p[reb]], columns[reb]]
        return g, val

    def _grid_from_states(self, Y: np.ndarray, rows: np.ndarray):
        """(function, value) of events ``rows`` (all read from the states) at every column of
        Y, each (rows, k)."""
        k = Y.shape[1]

        def pick(row_of: np.ndarray, nodes: np.ndarray, rest: np.ndarray) -> np.ndarray:
            r = row_of[nodes]
            out = np.repeat(rest[:, None], k, axis=1)
            out[r >= 0] = Y[r[r >= 0]]
            return out

        p, q = self.p[rows], self.q[rows]
        zero = np.zeros(len(rows))
        g = pick(self._vrow, p, zero) - pick(self._vrow, q, zero)
        val = pick(self._xrow, p, self._x_still[p]) - pick(self._xrow, q, self._x_still[q])
        reb = np.flatnonzero(self.rebound[rows])
        if len(reb):  # a = J s + b at the nodes' velocity rows
            vr = self._vrow[p[reb]]
            g[reb] = self._J[vr] @ Y[: self.ode.n_motion] + self._b[vr, None]
            val[reb] = Y[vr]
        return g, val

    def values(self, t, Y, rows=None, columns=None, direct=True):
        """(function, value) of events ``rows`` (default all) at the states Y, each (rows, k);
        with ``columns``, event ``rows[j]`` only at column ``columns[j]`` (each (len,)), read
        from the states where they hold it (``direct``)."""
        ode = self.ode
        rows = np.arange(len(self.p)) if rows is None else rows
        if columns is None and direct and self._direct(rows).all():
            return self._grid_from_states(Y, rows)
        if columns is not None and direct:
            # crushes of state nodes straight from Y; the rest from the network at their
            # instants only (a root search evaluates each bracket at its own instant)
            direct = self._direct(rows)
            g, val = np.empty(len(rows)), np.empty(len(rows))
            g[direct], val[direct] = self._from_states(Y, rows[direct], columns[direct])
            rest = np.flatnonzero(~direct)
            if len(rest):
                cols = columns[rest]
                g[rest], val[rest] = self.values(
                    np.asarray(t)[cols], Y[:, cols], rows[rest], np.arange(len(rest)), False
                )
            return g, val
        shape = (len(rows), Y.shape[1]) if columns is None else (len(rows),)
        g, val = np.empty(shape), np.empty(shape)
        step = max(1, 2_000_000 // max(ode.dae.n_nodes, 1))  # columns a block: bounds memory
        for lo in range(0, Y.shape[1], step):
            sl = slice(lo, lo + step)
            x, v, a, _ = ode.motion(np.asarray(t)[sl], Y[:, sl])
            x, v, a = (np.vstack([m, np.zeros((1, m.shape[1]))]) for m in (x, v, a))
            p, q, reb = self.p[rows], self.q[rows], self.rebound[rows]
            if columns is None:
                g[:, sl] = np.where(reb[:, None], a[p], v[p] - v[q])
                val[:, sl] = np.where(reb[:, None], v[p], x[p] - x[q])
            else:
                here = (columns >= lo) & (columns < lo + step)
                c = columns[here] - lo
                p, q, reb = p[here], q[here], reb[here]
                g[here] = np.where(reb, a[p, c], v[p, c] - v[q, c])
                val[here] = np.where(reb, v[p, c], x[p, c] - x[q, c])
        return g, val


def _locate_builtin_ivp(ode, run: _Run, builtin, sol, dense, run_end) -> None:
    """Crush peaks and rebounds of a time-stepper's run: sampled at its steps and
    ``SUBSAMPLES - 1`` points inside each, refined on its dense output for all at once.

    The samples are taken in blocks of instants, so that neither the states nor the events'
    values at once exceed ``SAMPLE_VALUES`` numbers (a 10,000-mass chain would need a GB); when
    more than one block is needed they are taken twice, first for each event's scale (its
    noise floor, as :func:`netsim.events.brackets` sets it), then for its sign changes."""
    table = _EventTable(ode, builtin)
    frac = np.arange(SUBSAMPLES) / SUBSAMPLES
    ts = (sol.t[:-1, None] + frac[None, :] * np.diff(sol.t)[:, None]).ravel()
    ts = np.append(ts, sol.t[-1])
    n_ev = len(builtin)
    width = max(2, SAMPLE_VALUES // max(len(ode.y0), n_ev, 1))
    blocks = [slice(lo, min(lo + width, len(ts))) for lo in range(0, len(ts), width)]

    def sampled(block: slice) -> tuple[np.ndarray, np.ndarray]:
        Ys = dense(ts[block])
        steps = np.arange(block.start, block.stop)
        on = steps % SUBSAMPLES == 0  # the steps' own ends: the solver's values, not the dense's
        Ys[:, on] = sol.y[:, steps[on] // SUBSAMPLES]
        return table.values(ts[block], Ys)

    cached = sampled(blocks[0]) if len(blocks) == 1 else None
    scale = np.zeros(n_ev)
    first, last = np.empty(n_ev), np.empty(n_ev)
    for n, block in enumerate(blocks):
        G, VAL = cached if cached is not None else sampled(block)
        scale = np.maximum(scale, np.max(np.abs(G), axis=1, initial=0.0))
        if n == 0:
            first = VAL[:, 0].copy()
        last = VAL[:, -1].copy()
    floor = NOISE * np.maximum(scale, 1e-300)
    direction = np.array([np.sign(e.direction) for e in builtin], dtype=float)
    found: list[tuple] = []
    # the last significant sample of each event before the present block: (index, value)
    prev_i, prev_g = np.full(n_ev, -1), np.zeros(n_ev)
    for block in blocks:
        G = cached[0] if cached is not None else sampled(block)[0]
        sig = np.abs(G) > floor[:, None]
        cols = np.arange(block.start, block.stop)
        idx = np.where(sig, cols[None, :], -1)
        # the index of the last significant sample up to each one, carried over from before
        idx = np.maximum.accumulate(np.hstack([prev_i[:, None], idx]), axis=1)
        before = idx[:, :-1]  # the last significant sample before each sample of the block
        k, j = np.nonzero(sig & (before >= 0))
        i = before[k, j]
        g_i = np.where(i >= block.start, G[k, np.maximum(i - block.start, 0)], prev_g[k])
        g_j = G[k, j]
        change = np.sign(g_j) != np.sign(g_i)
        change &= (direction[k] == 0) | (np.sign(g_j) == direction[k])
        k, i, j, g_i, g_j = k[change], i[change], j[change], g_i[change], g_j[change]
        found += zip(k, ts[i], ts[cols[j]], g_i, g_j, ROUND_OFF * scale[k])
        has = idx[:, -1] >= 0
        last_i = idx[has, -1]
        prev_g[has] = np.where(
            last_i >= block.start, G[has, np.maximum(last_i - block.start, 0)], prev_g[has]
        )
        prev_i = idx[:, -1]
    if found:
        ev, a, b, ga, gb, noise = (np.array(col) for col in zip(*found))
        cols = np.arange(len(ev))
        roots = illinois(
            lambda tt, k: table.values(tt, Pairs(dense, tt), ev[k], cols[: len(k)])[0],
            a,
            b,
            ga,
            gb,
            subset=True,
            noise=noise,
        )
        values = table.values(roots, dense(roots), ev, cols)[1]
    else:
        ev = np.zeros(0, dtype=np.int64)
        roots = values = np.zeros(0)
    for k, e in enumerate(builtin):
        mine = ev == k
        _store_ivp(run, e, roots[mine], values[mine], ts[0], first[k], run_end, last[k])


def _element_nodes(ode: ReducedODE) -> dict[str, tuple[int, int]]:
    return {
        name: (p, q)
        for g in ode.dae.groups
        if g.nodes.shape[1] == 2
        for name, (p, q) in zip(g.names, g.nodes.tolist())
    }


def _store(run: _Run, ev, times, values, ends, run_end, t0) -> None:
    """A built-in event's crossings (``times`` [s], ``values``) in the run; ``ends``: its value
    at the segment's start and at ``run_end`` (local) [m]."""
    if isinstance(ev, Rebound):
        run.rebounds[ev.node] = (times, values)
        return
    run.crush[ev.target] = CrushHistory(
        ev.target, times, values, (t0, float(ends[0])), (t0 + run_end, float(ends[1]))
    )


def _store_ivp(run: _Run, ev, times, values, t0, v0, run_end, v_end) -> None:
    if isinstance(ev, Rebound):
        run.rebounds[ev.node] = (times, values)
    else:
        run.crush[ev.target] = CrushHistory(
            ev.target, times, values, (float(t0), float(v0)), (run_end, float(v_end))
        )


def _bare(ode: ReducedODE, ev: Event, t0: float = 0.0) -> Callable[[float, np.ndarray], float]:
    return lambda t, y: ev.function(t + t0, Snapshot(ode, t + t0, y))


def choose_method(ode: ReducedODE, t_end: float, rtol: float) -> tuple[str, str]:
    """(method, why) that ``auto`` uses for ``ode`` over a run of ``t_end`` [s] at ``rtol``.

    The exact flow for a linear network of up to ``AUTO_EXACT_LIMIT`` motion states whose
    inputs are polynomials between breakpoints (:func:`netsim.linear.exact_problem`); RK45 when
    elements have internal states (non-smooth laws such as yield, where LSODA can stall at the
    switch); LSODA for other networks of up to ``AUTO_EXACT_LIMIT`` states (it
    switches between Adams and BDF itself, and its dense Jacobian is cheap there).  Above that,
    by stiffness, not size: the eigenvalue of largest modulus of the Jacobian at the start
    (:func:`fastest_mode`) limits an explicit method's step to about 3 / |lambda| for
    stability.  Where that mode is a decay (|Re| > |Im|) much faster than the run
    (|lambda| t_end > ``STIFF_SPAN``), following it explicitly would cost steps that accuracy
    does not need: BDF with the sparse Jacobian.  Otherwise an explicit Runge-Kutta method
    (DOP853 at rtol below 1e-7, RK45 above), which then takes no more steps than accuracy needs.
    """
    if ode.n_motion <= AUTO_EXACT_LIMIT and exact_problem(ode) is None:
        return "exact", "linear: the exact flow"
    if ode.nz:
        return "RK45", "elements with internal states (non-smooth laws)"
    if len(ode.y0) <= AUTO_EXACT_LIMIT:
        return "LSODA", "small: LSODA switches between stiff and non-stiff itself"
    lam = fastest_mode(ode)
    span = abs(lam) * t_end
    if abs(lam.real) > abs(lam.imag) and span > STIFF_SPAN:
        why = f"stiff: a decay of {-lam.real:.3g} 1/s, {span:.3g} times the run"
        return "BDF", why
    explicit = "DOP853" if rtol < 1e-7 else "RK45"
    return explicit, f"not stiff: fastest mode {_complex_text(lam)} 1/s"


#: |lambda| t_end above which a fast decaying mode makes a network stiff (``choose_method``)
STIFF_SPAN = 100.0


def fastest_mode(ode: ReducedODE) -> complex:
    """The eigenvalue [1/s] of largest modulus of the motion Jacobian at the start: dense for up
    to ``AUTO_DENSE_LIMIT`` states, else ARPACK on the sparse Jacobian (milliseconds); when
    ARPACK does not converge, the Gershgorin bound, taken as a decay (the safe side: BDF)."""
    import scipy.sparse.linalg as spla

    n = ode.n_motion
    J = ode.jac(0.0, ode.y0)[:n, :n].tocsr()
    if n <= AUTO_DENSE_LIMIT:
        lam = np.linalg.eigvals(J.toarray())
        return complex(lam[np.argmax(np.abs(lam))])
    try:
        lam = spla.eigs(J, k=1, which="LM", tol=1e-3, maxiter=50 * n, return_eigenvectors=False)
        return complex(lam[0])
    except (spla.ArpackNoConvergence, spla.ArpackError):
        return -complex(float(abs(J).sum(axis=1).max()))


def _complex_text(lam: complex) -> str:
    if lam.imag == 0:
        return f"{lam.real:.3g}"
    return f"{lam.real:.3g}{'+' if lam.imag > 0 else '-'}{abs(lam.imag):.3g}i"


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
