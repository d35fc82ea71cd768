"""Least-squares fit of any model file's parameters to a processed crash pulse.

**What is fitted.** The named parameters are adjusted in log space (so they stay positive), each
within a factor e^SPAN of its start, until the simulated crush of the vehicle node [m], and/or
its acceleration [m/s^2, +x toward the obstacle, so a crash decelerates with a < 0], matches the
test over the contact.  Every mass's initial velocity is held at the test's impact speed, and
the masses are rescaled to the test's mass when it is given; both are written through the named
parameters the nodes refer to, so the fitted file's ``parameters`` hold the test's values.
Held quantities cannot be fitted: asking for them is refused (:func:`fit` raises NetsimError).

**A cheap residual.** One evaluation builds the network of the parameter vector, reduces it once
and integrates it only to the data times, keeping only the fitted node's crush (and its
acceleration when the target needs it): no Results, no events, no other output column, no
energy quadratures.

* A linear time-invariant network is propagated exactly on the data grid with the matrix
  exponential of its augmented state matrix (``[s, 1]' = [[J, b], [0, 0]] [s, 1]``).
* Any other network goes to ``solve_ivp``: LSODA with the analytic Jacobian when the network
  has no internal element states; RK45 when it has.  Internal states carry non-smooth laws (the
  elasto-plastic spring's yield switch), at which LSODA's stiff mode chatters and can stall
  for minutes in one evaluation; an explicit Runge-Kutta method steps through the switch.  The
  model file's ``simulate.method`` is used instead when it is not ``auto``.
* A network whose elements switch modes (a contact, a crush-spring) runs the segment loop of
  :func:`netsim.solve.simulate`, without its acceptance checks and retry (see
  ``_Simulator._modal``): a crush-spring's ``k_unload`` and ``scale`` are fitted like any
  other positive parameter.
* An evaluation that fails (the network cannot be reduced, the solver fails or diverges, or it
  needs more than RHS_BUDGET right-hand sides) gets the residual PENALTY everywhere.

**Derivatives and standard errors.** The Jacobian is taken by forward differences of step
``h = sqrt(noise)`` in log space, ``noise`` being the relative accuracy of one evaluation (the
integration's ``rtol``, or 1e-13 for the exact propagation): the step that balances the
truncation error against the integration noise.  At the optimum it is recomputed by central
differences (step ``noise^(1/3)``) for the covariance ``cov = s^2 (J^T J)^-1`` (pseudo-inverse by
SVD; a direction the residual does not depend on has infinite variance), ``s^2`` the residual
variance, mapped from log space by the delta method (``se_p = p se_log``).  They assume
independent residuals, so they are optimistic for smooth crush curves.

**What is not a result** (:class:`FitError`, exit status 1 in the CLI):

* a record that ends before the maximum crush (the velocity never reaches zero): the window of
  the fit (contact to separation) does not exist, and the loading phase alone leaves a damper or a
  yield force undetermined (a 9 ms record gave c = 7.9e6 +- 9.4e9 N s/m);
* an optimum on the penalty for failed evaluations, or against it (a failed run within the
  central-difference step: the data pull the parameters where the model cannot run);
* a parameter with an infinite standard error (the residual does not depend on it).

**What is a result with a warning** (``FitResult.warnings``, per-parameter ``at_bound`` and
``identifiable``): a parameter at its search bound; a standard error larger than the value; a
correlation beyond CORR_LIMIT in magnitude with another parameter; a fit stopped by ``max_nfev``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from netsim.assemble import assemble
from netsim.blas import one_blas_thread
from netsim.elements import element_types
from netsim.errors import NetsimError
from netsim.linear import is_lti
from netsim.reduce import ReducedODE, reduce
from netsim.solve import AUTO_DENSE_LIMIT, DIVERGED, METHODS

if TYPE_CHECKING:  # the CLI's parser reads this module's defaults: keep its import light
    from netsim.pulse.metrics import Analysis
    from netsim.spec import Model

SPAN = 6.0
FIT_RTOL = 1e-7  # default tolerances of the fit's integrations (positions [m], velocities [m/s])
FIT_ATOL = 1e-10
EXACT_NOISE = 1e-13  # relative accuracy of one exact propagation over a record
PENALTY = 1e3  # scaled residual of a failed evaluation; a good fit's are O(0.01)
RHS_BUDGET = 200_000  # right-hand sides per evaluation; a normal one needs about 1e3
CORR_LIMIT = 0.99


class FitError(NetsimError):
    """The fit ran but has no meaningful result (the CLI prints it and exits with status 1)."""


class _Failed(Exception):
    """One evaluation of the model failed; the message says why."""


@dataclass
class FitResult:
    """Fitted values and standard errors (SI), the diagnostics, and the fitted model."""

    model: Model
    node: str
    target: str
    values: dict[str, float]
    stderr: dict[str, float]
    initial: dict[str, float]
    rms_crush: float  # [m]
    rms_accel: float  # [m/s^2]
    window: tuple[float, float]  # [s]
    correlation: dict[str, dict[str, float]] = field(default_factory=dict)
    at_bound: dict[str, bool] = field(default_factory=dict)
    identifiable: dict[str, bool] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    converged: bool = True
    evaluations: int = 0  # simulations run, the Jacobians' included
    iterations: int = 0  # Jacobian evaluations of the optimizer
    method: str = ""
    rtol: float = FIT_RTOL
    atol: float = FIT_ATOL

    def as_dict(self) -> dict:
        return {
            "model": self.model.spec.name,
            "node": self.node,
            "target": self.target,
            "params": {
                k: {
                    "value": v,
                    "stderr": self.stderr[k],
                    "initial": self.initial[k],
                    "at_bound": self.at_bound.get(k, False),
                    "identifiable": self.identifiable.get(k, True),
                    "correlation": self.correlation.get(k, {}),
                }
                for k, v in self.values.items()
            },
            "rms_crush": self.rms_crush,
            "rms_accel": self.rms_accel,
            "window": list(self.window),
            "warnings": list(self.warnings),
            "converged": self.converged,
            "evaluations": self.evaluations,
            "iterations": self.iterations,
            "method": self.method,
            "rtol": self.rtol,
            "atol": self.atol,
        }


def default_params(model: Model) -> list[str]:
    """The model's named parameters, else every positive element parameter."""
    named = [k for k, v in model.spec.parameters.items() if not _is_mass_or_speed(model, k)]
    if named:
        return named
    types = element_types()
    out = []
    for name, el in model.spec.elements.items():
        for p in types[el.type].parameters:
            if p.positive:
                out.append(f"elements.{name}.{p.name}")
    return out


def _is_mass_or_speed(model: Model, name: str) -> bool:
    return any(name in (n.mass, n.v0, n.x0) for n in model.spec.nodes.values())


def current_value(model: Model, name: str) -> float:
    """The SI value of a parameter name or key path in ``model``."""
    if name in model.spec.parameters:
        raw = model.spec.parameters[name]
        if isinstance(raw, int | float):
            return float(raw)
        try:
            return float(raw)
        except ValueError:
            from netsim.units import registry

            return float(registry().Quantity(raw).to_base_units().magnitude)
    parts = name.split(".")
    net = model.network()
    if len(parts) == 3 and parts[0] == "elements" and parts[1] in net.elements:
        params = net.elements[parts[1]].params
        if parts[2] in params:
            if np.ndim(params[parts[2]]):
                raise NetsimError(
                    f"cannot fit '{name}': it is a curve, not a number (fit a number that "
                    "scales it, such as a crush-spring's scale)"
                )
            return float(params[parts[2]])
    if len(parts) == 3 and parts[0] == "nodes" and parts[1] in net.nodes:
        node = net.nodes[parts[1]]
        attr = {"mass": node.mass, "x0": node.x0, "v0": node.v0}.get(parts[2])
        if attr is not None:
            return float(attr)
    known = ", ".join(list(model.spec.parameters) + default_params(model))
    raise NetsimError(f"cannot fit '{name}': not a parameter or element/node key (try: {known})")


# -- where values are written -----------------------------------------------------------------
def _strings(data) -> Iterator[str]:
    if isinstance(data, dict):
        for v in data.values():
            yield from _strings(v)
    elif isinstance(data, list):
        for v in data:
            yield from _strings(v)
    elif isinstance(data, str):
        yield data.strip()


def _write_name(model: Model, name: str) -> str:
    """The assignment name that sets ``name``: a key path whose value is a parameter used
    nowhere else is written through that parameter, so the file's parameters stay in use."""
    params = model.spec.parameters
    parts = name.split(".")
    if name in params or len(parts) != 3 or parts[0] not in ("nodes", "elements"):
        return name
    section = model.spec.nodes if parts[0] == "nodes" else model.spec.elements
    entry = section.get(parts[1])
    raw = getattr(entry, parts[2], None) if entry is not None else None
    if isinstance(raw, str) and raw.strip() in params:
        data = {k: v for k, v in model.to_dict().items() if k != "parameters"}
        if sum(s == raw.strip() for s in _strings(data)) == 1:
            return raw.strip()
    return name


def _held(model: Model, masses: list[str], v0: float, mass: float | None) -> dict[str, float]:
    """Assignments holding every mass's v0 at ``v0`` [m/s] (and the masses at a total ``mass``
    [kg]), through the parameters the nodes name."""
    net = model.network()
    out = {_write_name(model, f"nodes.{m}.v0"): float(v0) for m in masses}
    if mass:
        total = sum(net.nodes[m].mass for m in masses)
        for m in masses:
            out[_write_name(model, f"nodes.{m}.mass")] = float(net.nodes[m].mass * mass / total)
    return out


def _refuse_held(model: Model, params: list[str], v0: float, mass: float | None) -> None:
    """Refuse fitting a speed (always held) or a mass (held when the test's mass is used)."""
    speed = f"held at the test's impact speed {v0:.6g} m/s (set it with --v0)"
    weight = (
        f"held at the test's mass, {mass or 0:.6g} kg in total (--mass; pass --model-mass to "
        "keep the model's masses and fit them)"
    )
    for name, node in model.spec.nodes.items():
        has_mass = node.mass is not None and not node.fixed
        for key, why in (
            (
                "v0",
                speed
                if has_mass
                else "not free: a zero-mass or fixed node's v0 follows from the network",
            ),
            ("mass", weight if has_mass and mass else ""),
        ):
            raw = getattr(node, key)
            refs = {f"nodes.{name}.{key}"}
            if isinstance(raw, str) and raw.strip() in model.spec.parameters:
                refs.add(raw.strip())
            for p in params:
                if why and p in refs:
                    raise NetsimError(f"cannot fit '{p}': the {key} of node '{name}' is {why}")


# -- one evaluation: the fitted node's crush and acceleration at the data times ---------------
def auto_method(ode: ReducedODE) -> str:
    """The integration method a fit (and compare) uses for ``ode`` under ``auto``."""
    if is_lti(ode):
        return "exact"
    if ode.nz:
        return "RK45"  # non-smooth internal-state laws stall LSODA (module docstring)
    return "BDF" if len(ode.y0) > AUTO_DENSE_LIMIT else "LSODA"


def _state_space(ode: ReducedODE) -> tuple[np.ndarray, np.ndarray]:
    """(J, b) with ``s' = J s + b`` for the motion states of a linear network, from one
    vectorised right-hand side at ``s = 0`` and at the unit vectors (exact: it is affine).
    ``netsim.linear.state_space`` gives the same from the sparse Jacobian, at ten times the cost
    of an evaluation of a small network."""
    n = ode.n_motion
    Y = np.zeros((len(ode.y0), n + 1))
    Y[:n, 1:] = np.eye(n)
    F = ode.derivatives(np.zeros(n + 1), Y)[:n]
    return F[:, 1:] - F[:, :1], F[:, 0]


def _propagate_exact(ode: ReducedODE, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Motion states (n, k) at the times ``t`` [s] by exact steps, and their rates."""
    J, b = _state_space(ode)
    n = len(b)
    Jh = np.zeros((n + 1, n + 1))
    Jh[:n, :n], Jh[:n, n] = J, b
    steps = np.diff(t, prepend=0.0)
    # A uniform grid (to round-off) is stepped with one propagator; others cache one per step.
    h_mean = float(np.mean(steps[1:])) if len(t) > 1 else 0.0
    uniform = len(t) > 1 and np.allclose(steps[1:], h_mean, rtol=1e-9, atol=0.0)
    cache: dict[float, np.ndarray] = {0.0: np.eye(n + 1)}
    w = np.append(ode.y0[:n], 1.0)
    W = np.empty((n + 1, len(t)))
    for k, h in enumerate(steps):
        h = h_mean if uniform and k else float(h)
        P = cache.get(h)
        if P is None:
            P = cache[h] = scipy.linalg.expm(Jh * h)
        w = P @ w
        W[:, k] = w
    S = W[:n]
    return S, J @ S + b[:, None]


def _integrate(ode: ReducedODE, t: np.ndarray, method: str, rtol: float, atol: float):
    """States (n_y, k) at ``t`` by solve_ivp, the energy quadratures left out (zero rows)."""
    from scipy.integrate import solve_ivp

    nk = ode.layout.energies.start  # motion and internal states
    pad = np.zeros(ode.layout.size - nk)
    calls = [0]

    def fun(tt: float, y: np.ndarray) -> np.ndarray:
        # An exception raised here ends solve_ivp, LSODA's compiled loop included (a test
        # checks it); without the budget LSODA can chatter for minutes at a yield switch.
        calls[0] += 1
        if calls[0] > RHS_BUDGET:
            raise _Failed(f"{method} needed more than {RHS_BUDGET} right-hand sides")
        dy = ode.rhs(tt, np.concatenate([y, pad]))[:nk]
        if not (np.all(np.isfinite(dy)) and np.max(np.abs(y), initial=0.0) < DIVERGED):
            raise _Failed(f"the solution diverged at t = {tt:.6g} s")
        return dy

    options: dict = {}
    if method in ("LSODA", "BDF", "Radau") and ode.has_jacobian:
        dense = method == "LSODA"
        options["jac"] = lambda tt, y: (lambda J: J.toarray() if dense else J)(
            ode.jac(tt, np.concatenate([y, pad]))[:nk, :nk]
        )
    sol = solve_ivp(
        fun,
        (0.0, float(t[-1])),
        ode.y0[:nk],
        method=method,
        t_eval=t,
        rtol=rtol,
        atol=atol,
        **options,
    )
    if sol.status < 0 or sol.y.shape[1] != len(t):
        raise _Failed(f"{method} failed: {sol.message}")
    return np.vstack([sol.y, np.zeros((len(pad), len(t)))])


class _Simulator:
    """Runs the model for parameter vectors: the fitted node's crush and acceleration."""

    def __init__(
        self,
        model: Model,
        held: dict[str, float],
        names: list[str],
        node: str,
        t: np.ndarray,
        method: str,
        rtol: float,
        atol: float,
    ) -> None:
        self.model, self.names, self.node, self.t = model, names, node, t
        self.held = [f"{k}={v!r}" for k, v in held.items()]
        self.requested, self.rtol, self.atol = method, rtol, atol
        self.method = ""

    def assignments(self, values: np.ndarray) -> list[str]:
        return self.held + [f"{n}={float(v)!r}" for n, v in zip(self.names, values)]

    def run(self, values: np.ndarray, accel: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Crush [m] and (if ``accel``) acceleration [m/s^2] of the node at the data times."""
        try:
            ode = reduce(assemble(self.model.with_overrides(self.assignments(values)).network()))
            method = auto_method(ode) if self.requested == "auto" else self.requested
            self.method = method
            i = ode.dae.node_names.index(self.node)
            row = int(np.flatnonzero(ode.roles.inertial == i)[0])
            if ode.dae.modal_groups:
                x, a = self._modal(ode)
                a = a if accel else None
            elif method == "exact":
                if not is_lti(ode):
                    raise NetsimError(
                        "method 'exact' needs a linear, time-invariant network; set the model's "
                        "simulate.method to auto or a solve_ivp method"
                    )
                S, dS = _propagate_exact(ode, self.t)
                x, a = S[row], dS[ode.layout.v_I][row]
            else:
                Y = _integrate(ode, self.t, method, self.rtol, self.atol)
                x = Y[row]
                a = ode.derivatives(self.t, Y)[ode.layout.v_I][row] if accel else None
        except NetsimError as exc:
            raise _Failed(str(exc)) from None
        except (ValueError, ArithmeticError, RuntimeError, np.linalg.LinAlgError) as exc:
            raise _Failed(f"{type(exc).__name__}: {exc}") from None
        if not (np.all(np.isfinite(x)) and (a is None or np.all(np.isfinite(a)))):
            raise _Failed("the solution is not finite")
        return x, a

    def _modal(self, ode: ReducedODE) -> tuple[np.ndarray, np.ndarray]:
        """Crush [m] and acceleration [m/s^2] of the node at the data times, for a network
        whose elements switch modes: the run loop of :func:`netsim.solve.simulate`, segment
        by segment (each on the exact flow when its modes are linear), without simulate's
        acceptance checks.  Those judge a result for the user (its energy balance to 100 rtol)
        and retry a failed one with Radau at rtol 1e-10: for a crush-spring reading a measured
        curve of hundreds of points that retry takes minutes per evaluation, and at the fit's
        rtol the energy balance of the curve's quadrature fails by a little (1.2e-5 against
        1e-5 on test 10146), while the crush the fit compares is accurate to rtol."""
        from netsim.results import Results
        from netsim.solve import _run_segments

        segments, transitions, used = _run_segments(
            ode, float(self.t[-1]), self.t, self.requested, self.rtol, self.atol, [], (), None
        )
        self.method = "+".join(used)
        res = Results.from_segments(segments, [], transitions)
        return res[f"{self.node}.x"], res[f"{self.node}.a"]


class _Objective:
    """Scaled residuals, their Jacobian, and the counts behind the progress display."""

    def __init__(self, sim, x_obs, a_obs, target, step, progress) -> None:
        self.sim, self.x_obs, self.a_obs, self.target = sim, x_obs, a_obs, target
        self.scale_x = max(float(np.max(np.abs(x_obs))), 1e-9)
        self.scale_a = max(float(np.max(np.abs(a_obs))), 1e-9)
        self.size = len(x_obs) * (2 if target == "both" else 1)
        self.step, self.progress = step, progress
        self.evaluations = self.iterations = 0
        self.last_failure = ""
        self.best = np.inf
        self._last: tuple[bytes, np.ndarray, bool] | None = None

    def evaluate(self, theta: np.ndarray) -> tuple[np.ndarray, bool]:
        """(residual, ok) at log-parameters ``theta``; a failed run gives the penalty."""
        key = np.asarray(theta, dtype=float).tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1], self._last[2]
        self.evaluations += 1
        try:
            x, a = self.sim.run(np.exp(theta), accel=self.target != "x")
            parts = []
            if self.target in ("x", "both"):
                parts.append((x - self.x_obs) / self.scale_x)
            if self.target in ("a", "both"):
                parts.append((a - self.a_obs) / self.scale_a)
            r, ok = np.concatenate(parts), True
        except _Failed as exc:
            self.last_failure = str(exc)
            r, ok = np.full(self.size, PENALTY), False
        self._last = (key, r, ok)
        if ok:
            self.best = min(self.best, 0.5 * float(r @ r))
        if self.progress is not None:
            self.progress(self.evaluations, self.iterations, self.best)
        return r, ok

    def residual(self, theta: np.ndarray) -> np.ndarray:
        return self.evaluate(theta)[0]

    def jac(self, theta: np.ndarray) -> np.ndarray:
        """Forward differences (a backward step where the forward one fails)."""
        self.iterations += 1
        r0, _ = self.evaluate(theta)
        J = np.empty((len(r0), len(theta)))
        for j in range(len(theta)):
            for h in (self.step, -self.step):
                probe = theta.copy()
                probe[j] += h
                r, ok = self.evaluate(probe)
                if ok:
                    break
            J[:, j] = (r - r0) / h
        return J

    def central_jac(self, theta: np.ndarray, h: float, names: list[str]) -> np.ndarray:
        """Central differences at the optimum.  A failed evaluation beside it means the fit
        ended against the penalty of failed runs, not at a minimum: a FitError."""
        r0, _ = self.evaluate(theta)
        J = np.empty((len(r0), len(theta)))
        for j in range(len(theta)):
            side = []
            for s in (1.0, -1.0):
                probe = theta.copy()
                probe[j] += s * h
                r, ok = self.evaluate(probe)
                if not ok:
                    raise FitError(
                        f"the fit ended against values where the model cannot be simulated: "
                        f"{'raising' if s > 0 else 'lowering'} {names[j]} from "
                        f"{np.exp(theta[j]):.6g} by {h:.1%} fails ({self.last_failure}); "
                        "try other starting values, fewer --params or another model"
                    )
                side.append(r)
            J[:, j] = (side[0] - side[1]) / (2 * h)
        return J


def _covariance(J: np.ndarray, floor: float) -> np.ndarray:
    """(J^T J)^-1 by the pseudo-inverse of ``J``, the covariance of the log-parameters per unit
    residual variance; a direction whose singular value is below ``floor`` (the Jacobian's own
    error) is unresolved: its parameters get infinite variance."""
    _, S, Vt = np.linalg.svd(J, full_matrices=False)
    floor = max(floor, (S.max() if len(S) else 0.0) * max(J.shape) * np.finfo(float).eps)
    good = S > floor
    cov = (Vt[good].T / S[good] ** 2) @ Vt[good]
    unresolved = np.any(np.abs(Vt[~good]) > 1e-3, axis=0)
    cov[unresolved, :] = np.inf
    cov[:, unresolved] = np.inf
    return cov


@one_blas_thread
def fit(
    model: Model,
    data: Analysis,
    params: list[str] | None = None,
    target: str = "x",
    node: str | None = None,
    window: float | None = None,
    mass: float | None = None,
    *,
    max_nfev: int | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    source: dict | None = None,
    progress: Callable[[int, int, float], None] | None = None,
) -> FitResult:
    """Fit ``params`` of ``model`` to the processed pulse ``data``; see the module docstring.

    ``mass`` [kg], when given (the test's mass), rescales the model's masses to that total.
    ``window`` [s] ends the fit's window (default: the test's separation, else twice the time
    of maximum crush).  ``max_nfev`` bounds the optimizer's residual evaluations (default
    100 per parameter; each iteration adds one per parameter for its Jacobian).  ``rtol``,
    ``atol`` are the integrations' tolerances (default FIT_RTOL, FIT_ATOL; the exact
    propagation of a linear network needs none).  ``source`` (data file, channel, filter) is
    recorded in the fitted model's ``fitted`` mapping.  ``progress(evaluations, iterations,
    best_cost)`` is called after every evaluation.

    Raises NetsimError for bad requests and FitError when the fit has no meaningful result.
    """
    from scipy.optimize import least_squares

    from netsim.spec import from_dict

    if target not in ("x", "a", "both"):
        raise NetsimError(f"--target {target}: choose x, a or both")
    rtol = FIT_RTOL if rtol is None else rtol
    atol = FIT_ATOL if atol is None else atol
    for label, tol in (("--rtol", rtol), ("--atol", atol)):
        if not (np.isfinite(tol) and tol > 0):
            raise NetsimError(f"{label} must be a positive number, got {tol}")
    params = list(params or default_params(model))
    if not params:
        raise NetsimError("nothing to fit: give --params NAME,NAME")
    if max_nfev is None:
        max_nfev = 100 * len(params)
    if max_nfev < 1:
        raise NetsimError(f"--max-nfev must be at least 1, got {max_nfev}")
    net = model.network()
    masses = [n for n, nd in net.nodes.items() if nd.mass > 0]
    if not masses:
        raise NetsimError("the model has no mass to compare with the test")
    node = node or max(masses, key=lambda n: net.nodes[n].mass)
    if node not in masses:
        raise NetsimError(
            f"--node '{node}' is not a mass of the model (masses: {', '.join(masses)})"
        )
    _refuse_held(model, params, data.v0, mass)
    initial = {p: current_value(model, p) for p in params}
    for p, val in initial.items():
        if not val > 0:
            raise NetsimError(f"cannot fit '{p}': its starting value {val:g} must be > 0")
    after = data.t >= 0
    if not np.any(data.v[after] <= 0):
        raise FitError(
            f"the record ends at {data.t[-1] * 1e3:.1f} ms with the vehicle still moving at "
            f"{data.v[-1]:.3g} m/s: it does not reach the maximum crush, so the fit would not "
            "be determined; use a record through the rebound"
        )
    t_end = window or (
        data.t_separation if np.isfinite(data.t_separation) else 2 * data.t_max_crush
    )
    t_end = min(t_end, float(data.t[-1]))
    keep = after & (data.t <= t_end)
    t_obs, x_obs, a_obs = data.t[keep], data.x[keep], data.a[keep]
    if len(t_obs) <= len(params):
        raise FitError(
            f"the window 0-{t_end * 1e3:.3g} ms holds {len(t_obs)} samples, too few for "
            f"{len(params)} parameters"
        )
    held = _held(model, masses, data.v0, mass)
    names = [_write_name(model, p) for p in params]
    method = model.spec.simulate.method
    if method not in METHODS:
        raise NetsimError(
            f"unknown method '{method}' (choose from {', '.join(METHODS)})",
            model.where("simulate", "method"),
        )
    sim = _Simulator(model, held, names, node, t_obs, method, rtol, atol)
    theta0 = np.log([initial[p] for p in params])
    # the first run decides the method, hence the noise of one evaluation and the steps
    try:
        sim.run(np.exp(theta0), accel=False)
    except _Failed as exc:
        raise NetsimError(f"the model cannot be simulated at its starting values: {exc}") from None
    noise = EXACT_NOISE if sim.method == "exact" else rtol
    obj = _Objective(
        sim, x_obs, a_obs, target, float(np.clip(np.sqrt(noise), 1e-7, 1e-2)), progress
    )
    lo, hi = theta0 - SPAN, theta0 + SPAN
    sol = least_squares(
        obj.residual,
        theta0,
        jac=obj.jac,
        bounds=(lo, hi),
        x_scale=1.0,
        # log-parameters: xtol 1e-8 is a relative change of about 1e-7 in a value; the cost
        # is resolved well below the integration noise
        ftol=1e-10,
        xtol=1e-8,
        gtol=1e-10,
        max_nfev=max_nfev,
    )
    theta = sol.x
    r, ok = obj.evaluate(theta)
    if not ok:
        raise FitError(
            "the fit ended on parameter values where the model cannot be simulated "
            f"({obj.last_failure}); try other starting values or fewer --params"
        )
    h = float(np.clip(noise ** (1 / 3), 1e-5, 1e-1))
    J = obj.central_jac(theta, h, params)
    # The central difference's error per entry, h^2 truncation + noise / h, is about
    # noise^(2/3) for scaled residuals of order one; over len(r) samples a singular value
    # below sqrt(len(r)) times that is indistinguishable from zero.
    floor = np.sqrt(len(r)) * noise ** (2 / 3)
    cov = _covariance(J, floor)
    s2 = float(r @ r) / max(len(r) - len(params), 1)  # residual variance
    unit = np.sqrt(np.abs(np.diag(cov)))
    se_log = np.sqrt(s2) * unit
    values = {p: float(np.exp(v)) for p, v in zip(params, theta)}
    stderr = {p: values[p] * float(e) for p, e in zip(params, se_log)}
    infinite = [p for p in params if not np.isfinite(stderr[p])]
    if infinite:
        flat = [p for p in infinite if np.linalg.norm(J[:, params.index(p)]) <= floor]
        what = (
            f"the simulated {'crush' if target == 'x' else 'response'} does not depend on "
            + ", ".join(flat)
            if flat
            else "the response depends only on a combination of them"
        )
        raise FitError(
            f"the data do not determine {', '.join(infinite)} (infinite standard error): at "
            f"the fitted values {what}; start from other values, or leave "
            f"{'it' if len(infinite) == 1 else 'some'} out of --params"
        )
    corr = cov / np.outer(unit, unit)  # s^2 cancels: defined for a perfect fit too
    warnings: list[str] = []
    at_bound, identifiable, correlation = {}, {}, {}
    for j, p in enumerate(params):
        edge = min(theta[j] - lo[j], hi[j] - theta[j]) <= 1e-6 or sol.active_mask[j] != 0
        at_bound[p] = bool(edge)
        others = {q: float(corr[j, k]) for k, q in enumerate(params) if k != j}
        correlation[p] = others
        strong = [q for q, c in others.items() if abs(c) > CORR_LIMIT]
        identifiable[p] = bool(stderr[p] <= values[p] and not strong)
        if edge:
            side = "below" if theta[j] - lo[j] <= hi[j] - theta[j] else "above"
            warnings.append(
                f"{p} = {values[p]:.6g} sits at its search bound (a factor e^{SPAN:g} {side} "
                f"its start {initial[p]:.6g}): the data push it out of range; the model may not "
                "suit this test, or start it from another value"
            )
        if stderr[p] > values[p]:
            warnings.append(
                f"{p} is not identifiable: its standard error {stderr[p]:.3g} exceeds its value "
                f"{values[p]:.6g}; hold it (leave it out of --params) or fit the acceleration "
                "too (--target both)"
            )
        for q in strong:
            if params.index(q) > j:
                warnings.append(
                    f"{p} and {q} are not separately identifiable (correlation "
                    f"{others[q]:+.4f}): the data determine a combination; fit one of them"
                )
    converged = sol.status > 0
    if not converged:
        warnings.append(
            f"the fit stopped at --max-nfev {max_nfev} before converging; raise --max-nfev"
        )
    x_fit, a_fit = sim.run(np.exp(theta), accel=True)
    rms_crush = float(np.sqrt(np.mean((x_fit - x_obs) ** 2)))
    rms_accel = float(np.sqrt(np.mean((a_fit - a_obs) ** 2)))
    fitted = model.with_overrides(sim.assignments(np.exp(theta)))
    record = {
        "model": model.source,
        **(source or {}),
        "target": target,
        "node": node,
        "window_s": [0.0, float(t_end)],
        "v0_m_s": float(data.v0),
        "mass_kg": float(mass) if mass else None,
        "params": {
            p: {"value": values[p], "stderr": stderr[p], "start": initial[p]} for p in params
        },
        "rms_crush_m": rms_crush,
        "rms_accel_m_s2": rms_accel,
        "warnings": warnings,
    }
    spec = fitted.to_dict()
    spec["description"] = _description(model, values, stderr, data, mass, source, t_end)
    spec["fitted"] = {k: v for k, v in record.items() if v is not None}
    return FitResult(
        model=from_dict(spec, fitted.source, None),
        node=node,
        target=target,
        values=values,
        stderr=stderr,
        initial=initial,
        rms_crush=rms_crush,
        rms_accel=rms_accel,
        window=(0.0, t_end),
        correlation=correlation,
        at_bound=at_bound,
        identifiable=identifiable,
        warnings=warnings,
        converged=converged,
        evaluations=obj.evaluations,
        iterations=obj.iterations,
        method=sim.method,
        rtol=rtol,
        atol=atol,
    )


def _description(model, values, stderr, data, mass, source, t_end) -> str:
    what = ", ".join(f"{p} = {v:.6g} +- {stderr[p]:.3g}" for p, v in values.items())
    src = (source or {}).get("data", "a crash pulse")
    test = f"{mass:.6g} kg at " if mass else ""
    return (
        f"{model.spec.name} ({model.source}) fitted by netsim fit to {src} over 0-"
        f"{t_end * 1e3:.1f} ms: {what} (SI); test {test}V0 = {data.v0:.6g} m/s. "
        "See 'fitted' for the data, filter and errors."
    )
