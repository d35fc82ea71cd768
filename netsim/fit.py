"""Least-squares fit of any model file's parameters to a processed crash pulse.

**What is fitted.** The named parameters are adjusted in log space (so they stay positive), each
within a factor e^SPAN of its start, until the simulated crush of the vehicle node [m], and/or
its acceleration [m/s^2, +x toward the obstacle, so a crash decelerates with a < 0], matches the
test over the contact.  Every mass's initial velocity is held at the test's impact speed, and
the masses are rescaled to the test's mass when it is given; both are written through the named
parameters the nodes refer to, so the fitted file's ``parameters`` hold the test's values.
Held quantities cannot be fitted: asking for them is refused (:func:`fit` raises NetsimError).

**Several channels at once.** One model can be fitted to several channels of one test
(:class:`Channel`: a pulse, the node that carries its accelerometer, a weight ``w``), a
two-mass model to a compartment and an engine channel, say.  The residual stacks the channels'
residuals, each scaled as a single channel's is (by that channel's peak crush or acceleration)
and multiplied by ``sqrt(w)``, so the cost is the weighted sum of the channels' costs.  The
channels share one run of the model over one window (the latest of their default windows) and
one impact speed: channels whose V0 differ by more than V0_TOLERANCE are refused.

**A cheap residual.** One evaluation builds the network of the parameter vector, reduces it once
and integrates it only to the data times, keeping only the fitted nodes' crush (and their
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

import difflib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from netsim.assemble import assemble
from netsim.blas import one_blas_thread
from netsim.elements import element_types
from netsim.errors import NetsimError
from netsim.linear import is_lti
from netsim.reduce import ReducedODE, reduce
from netsim.solve import DIVERGED, METHODS, choose_method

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
V0_TOLERANCE = 1e-3  # relative: channels of one test whose impact speeds differ more are refused


class FitError(NetsimError):
    """The fit ran but has no meaningful result (the CLI prints it and exits with status 1)."""


class _Failed(Exception):
    """One evaluation of the model failed; the message says why."""


@dataclass
class Channel:
    """One measured channel of a test, to be fitted at one node of the model.

    ``data`` is the processed pulse (SI, +x toward the obstacle); ``node`` the model's mass
    node that carries the accelerometer (None: the heaviest mass); ``weight`` (> 0) multiplies
    the channel's squared scaled residuals; ``source`` is what the fitted file records of it
    (data file, channel, filter); ``label`` names it in messages (``--data FILE``).
    """

    data: Analysis
    node: str | None = None
    weight: float = 1.0
    source: dict | None = None
    label: str = ""


@dataclass
class ChannelFit:
    """How the fitted model meets one channel: rms errors [m, m/s^2] over its window."""

    node: str
    weight: float
    source: dict
    v0: float  # [m/s], the channel's own (the model is held at the first channel's)
    samples: int
    rms_crush: float
    rms_accel: float

    def record(self) -> dict:
        """The entry of the fitted file's ``fitted.channels``."""
        return {
            **self.source,
            "node": self.node,
            "weight": self.weight,
            "v0_m_s": self.v0,
            "rms_crush_m": self.rms_crush,
            "rms_accel_m_s2": self.rms_accel,
        }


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
    channels: list[ChannelFit] = field(default_factory=list)

    def as_dict(self) -> dict:
        several = len(self.channels) > 1  # one channel's figures are the top level's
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
            **({"channels": [c.record() for c in self.channels]} if several else {}),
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
            if callable(params[parts[2]]):
                raise NetsimError(
                    f"cannot fit '{name}': it is a function of time, not a number (fit a "
                    "parameter that it names, e.g. amplitude: F_peak under parameters)"
                )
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
    [kg]), through the parameters the nodes name.

    A parameter that several of these keys share (one ``v0`` for a two-mass model's nodes) is
    written itself when the keys are all its uses and get one value; otherwise each key gets
    its value and the parameter would be left behind, stale and unused."""
    net = model.network()
    values = {f"nodes.{m}.v0": float(v0) for m in masses}
    if mass:
        total = sum(net.nodes[m].mass for m in masses)
        for m in masses:
            values[f"nodes.{m}.mass"] = float(net.nodes[m].mass * mass / total)
    params = model.spec.parameters
    data = {k: v for k, v in model.to_dict().items() if k != "parameters"}
    uses = list(_strings(data))
    shared: dict[str, list[str]] = {}
    for key in values:
        _, node, attr = key.split(".")
        raw = getattr(model.spec.nodes[node], attr)
        if isinstance(raw, str) and raw.strip() in params:
            shared.setdefault(raw.strip(), []).append(key)
    out: dict[str, float] = {}
    for key, value in values.items():
        out[_write_name(model, key)] = value
    for name, keys in shared.items():
        if len(keys) > 1 and uses.count(name) == len(keys) and len({values[k] for k in keys}) == 1:
            for k in keys:
                del out[k]
            out[name] = values[keys[0]]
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


# -- one evaluation: the fitted nodes' crush and acceleration at the data times ---------------
def auto_method(ode: ReducedODE, t_end: float, rtol: float) -> str:
    """The integration method a fit (and compare) uses for ``ode`` under ``auto``: the exact
    flow for every linear time-invariant network (whatever its size: a fit runs it hundreds of
    times), else what ``simulate`` would choose (:func:`netsim.solve.choose_method`)."""
    if is_lti(ode):
        return "exact"
    return choose_method(ode, t_end, rtol)[0]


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
    """Runs the model for parameter vectors: the fitted nodes' crush and acceleration."""

    def __init__(
        self,
        model: Model,
        held: dict[str, float],
        names: list[str],
        nodes: list[str],
        t: np.ndarray,
        method: str,
        rtol: float,
        atol: float,
    ) -> None:
        self.model, self.names, self.nodes, self.t = model, names, nodes, t
        self.held = [f"{k}={v!r}" for k, v in held.items()]
        self.requested, self.rtol, self.atol = method, rtol, atol
        self.method = ""

    def assignments(self, values: np.ndarray) -> list[str]:
        return self.held + [f"{n}={float(v)!r}" for n, v in zip(self.names, values)]

    def run(
        self, values: np.ndarray, accel: bool
    ) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
        """Per fitted node: crush [m] and (if ``accel``) acceleration [m/s^2] at the times."""
        try:
            ode = reduce(assemble(self.model.with_overrides(self.assignments(values)).network()))
            method = (
                auto_method(ode, float(self.t[-1]), self.rtol)
                if self.requested == "auto"
                else self.requested
            )
            self.method = method
            rows = {
                n: int(np.flatnonzero(ode.roles.inertial == ode.dae.node_names.index(n))[0])
                for n in self.nodes
            }
            if ode.dae.modal_groups:
                out = self._modal(ode, accel)
            elif method == "exact":
                if not is_lti(ode):
                    raise NetsimError(
                        "method 'exact' needs a linear, time-invariant network; set the model's "
                        "simulate.method to auto or a solve_ivp method"
                    )
                S, dS = _propagate_exact(ode, self.t)
                A = dS[ode.layout.v_I]
                out = {n: (S[r], A[r]) for n, r in rows.items()}
            else:
                Y = _integrate(ode, self.t, method, self.rtol, self.atol)
                A = ode.derivatives(self.t, Y)[ode.layout.v_I] if accel else None
                out = {n: (Y[r], None if A is None else A[r]) for n, r in rows.items()}
        except NetsimError as exc:
            raise _Failed(str(exc)) from None
        except (ValueError, ArithmeticError, RuntimeError, np.linalg.LinAlgError) as exc:
            raise _Failed(f"{type(exc).__name__}: {exc}") from None
        for x, a in out.values():
            if not (np.all(np.isfinite(x)) and (a is None or np.all(np.isfinite(a)))):
                raise _Failed("the solution is not finite")
        return out

    def _modal(self, ode: ReducedODE, accel: bool) -> dict:
        """Crush [m] and acceleration [m/s^2] of every fitted node at the data times, for a network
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
        return {n: (res[f"{n}.x"], res[f"{n}.a"] if accel else None) for n in self.nodes}


class _Target:
    """One channel's observations in the fit's window and how its residual is scaled."""

    def __init__(self, channel: Channel, keep: np.ndarray, t_all: np.ndarray) -> None:
        data = channel.data
        self.node, self.weight = channel.node, channel.weight
        self.t, self.x_obs, self.a_obs = data.t[keep], data.x[keep], data.a[keep]
        self.index = np.searchsorted(t_all, self.t)  # its samples in the simulated times
        # each channel is scaled by its own peak, as a single-channel fit is, so a weight of
        # 1 gives every channel the same say whatever its amplitude
        self.scale_x = max(float(np.max(np.abs(self.x_obs))), 1e-9)
        self.scale_a = max(float(np.max(np.abs(self.a_obs))), 1e-9)
        self.root_w = float(np.sqrt(channel.weight))

    def simulated(self, runs: dict) -> tuple[np.ndarray, np.ndarray | None]:
        """The node's simulated crush [m] and acceleration [m/s^2] at this channel's times."""
        x, a = runs[self.node]
        return x[self.index], None if a is None else a[self.index]


class _Objective:
    """Scaled residuals, their Jacobian, and the counts behind the progress display."""

    def __init__(self, sim, targets: list[_Target], target, step, progress) -> None:
        self.sim, self.targets, self.target = sim, targets, target
        per = 2 if target == "both" else 1
        self.size = per * sum(len(tg.t) for tg in targets)
        self.step, self.progress = step, progress
        self.evaluations = self.iterations = 0
        self.last_failure = ""
        self.best = np.inf
        self._last: tuple[bytes, np.ndarray, bool] | None = None

    def evaluate(self, theta: np.ndarray) -> tuple[np.ndarray, bool]:
        """(residual, ok) at log-parameters ``theta``; a failed run gives the penalty.

        The channels' scaled residuals are stacked, each times the root of its weight."""
        key = np.asarray(theta, dtype=float).tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1], self._last[2]
        self.evaluations += 1
        try:
            runs = self.sim.run(np.exp(theta), accel=self.target != "x")
            parts = []
            for tg in self.targets:
                x, a = tg.simulated(runs)
                if self.target in ("x", "both"):
                    parts.append(tg.root_w * (x - tg.x_obs) / tg.scale_x)
                if self.target in ("a", "both"):
                    parts.append(tg.root_w * (a - tg.a_obs) / tg.scale_a)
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
    data: Analysis | Sequence[Channel],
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

    ``data`` is one processed pulse, fitted at ``node`` (default: the heaviest mass) and
    recorded with ``source`` (data file, channel, filter) in the fitted model's ``fitted``
    mapping; or a sequence of :class:`Channel`, several channels of one test fitted at once,
    each at its own node with its weight and source (``node`` and ``source`` are then theirs).
    Their impact speeds must agree to V0_TOLERANCE; the model is held at the first one's.
    ``mass`` [kg], when given (the test's mass), rescales the model's masses to that total.
    ``window`` [s] ends the fit's window (default: the test's separation, else twice the time
    of maximum crush; with several channels the latest of theirs, since the model's one run
    covers them all).  ``max_nfev`` bounds the optimizer's residual evaluations (default
    100 per parameter; each iteration adds one per parameter for its Jacobian).  ``rtol``,
    ``atol`` are the integrations' tolerances (default FIT_RTOL, FIT_ATOL; the exact
    propagation of a linear network needs none).  ``progress(evaluations, iterations,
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
    if isinstance(data, list | tuple):
        if node is not None or source is not None:
            raise NetsimError("fitting several channels: give each Channel its node and source")
        if not data:
            raise NetsimError("nothing to fit to: give at least one channel (--data)")
        channels = list(data)
    else:
        channels = [Channel(data, node, 1.0, source)]
    several = len(channels) > 1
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
    heaviest = max(masses, key=lambda n: net.nodes[n].mass)
    channels = [
        replace(ch, node=check_node(model, ch.node) if ch.node else heaviest) for ch in channels
    ]
    for ch in channels:
        if not (np.isfinite(ch.weight) and ch.weight > 0):
            raise NetsimError(f"--weight must be a positive number, got {ch.weight:g}", ch.label)
    v0 = _common_v0(channels)
    _refuse_held(model, params, v0, mass)
    initial = {p: current_value(model, p) for p in params}
    for p, val in initial.items():
        if not val > 0:
            raise NetsimError(f"cannot fit '{p}': its starting value {val:g} must be > 0")
    for ch in channels:
        d = ch.data
        if not np.any(d.v[d.t >= 0] <= 0):
            raise FitError(
                (f"{ch.label}: " if several and ch.label else "")
                + f"the record ends at {d.t[-1] * 1e3:.1f} ms with the vehicle still moving at "
                f"{d.v[-1]:.3g} m/s: it does not reach the maximum crush, so the fit would not "
                "be determined; use a record through the rebound"
            )
    t_end = window or max(_contact_end(ch.data) for ch in channels)
    t_end = min(t_end, max(float(ch.data.t[-1]) for ch in channels))
    keeps = [(ch.data.t >= 0) & (ch.data.t <= t_end) for ch in channels]
    t_all = np.unique(np.concatenate([ch.data.t[k] for ch, k in zip(channels, keeps)]))
    targets = [_Target(ch, k, t_all) for ch, k in zip(channels, keeps)]
    n_obs = sum(len(tg.t) for tg in targets)
    if n_obs <= len(params):
        raise FitError(
            f"the window 0-{t_end * 1e3:.3g} ms holds {n_obs} samples, too few for "
            f"{len(params)} parameters"
        )
    held = _held(model, masses, v0, mass)
    names = [_write_name(model, p) for p in params]
    method = model.spec.simulate.method
    if method not in METHODS:
        raise NetsimError(
            f"unknown method '{method}' (choose from {', '.join(METHODS)})",
            model.where("simulate", "method"),
        )
    nodes = list(dict.fromkeys(ch.node for ch in channels))
    sim = _Simulator(model, held, names, nodes, t_all, method, rtol, atol)
    theta0 = np.log([initial[p] for p in params])
    # the first run decides the method, hence the noise of one evaluation and the steps
    try:
        sim.run(np.exp(theta0), accel=False)
    except _Failed as exc:
        raise NetsimError(f"the model cannot be simulated at its starting values: {exc}") from None
    noise = EXACT_NOISE if sim.method == "exact" else rtol
    obj = _Objective(sim, targets, target, float(np.clip(np.sqrt(noise), 1e-7, 1e-2)), progress)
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
            f"{'it' if len(infinite) == 1 else 'some'} out of the fitted parameters "
            "(netsim fit --params)"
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
                f"{values[p]:.6g}; hold it (leave it out of netsim fit --params) or fit the "
                "acceleration too (--target both)"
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
    runs = sim.run(np.exp(theta), accel=True)
    dx, da, fits = [], [], []
    for ch, tg in zip(channels, targets):
        x_fit, a_fit = tg.simulated(runs)
        dx.append(x_fit - tg.x_obs)
        da.append(a_fit - tg.a_obs)
        fits.append(
            ChannelFit(
                node=ch.node,
                weight=ch.weight,
                source=dict(ch.source or {}),
                v0=float(ch.data.v0),
                samples=len(tg.t),
                rms_crush=float(np.sqrt(np.mean(dx[-1] ** 2))),
                rms_accel=float(np.sqrt(np.mean(da[-1] ** 2))),
            )
        )
    # over every sample of every channel, unweighted (one channel: that channel's)
    rms_crush = float(np.sqrt(np.mean(np.concatenate(dx) ** 2)))
    rms_accel = float(np.sqrt(np.mean(np.concatenate(da) ** 2)))
    fitted = model.with_overrides(sim.assignments(np.exp(theta)))
    where: dict = (
        {"channels": [f.record() for f in fits]}
        if several
        else {**fits[0].source, "target": target, "node": fits[0].node}
    )
    record = {
        "model": model.source,
        **where,
        "target": target,
        "window_s": [0.0, float(t_end)],
        "v0_m_s": float(v0),
        "mass_kg": float(mass) if mass else None,
        "params": {
            p: {"value": values[p], "stderr": stderr[p], "start": initial[p]} for p in params
        },
        "rms_crush_m": rms_crush,
        "rms_accel_m_s2": rms_accel,
        "warnings": warnings,
    }
    spec = fitted.to_dict()
    spec["description"] = _description(model, values, stderr, fits, v0, mass, t_end)
    spec["fitted"] = {k: v for k, v in record.items() if v is not None}
    return FitResult(
        model=from_dict(spec, fitted.source, None),
        node=channels[0].node,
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
        channels=fits,
    )


def _contact_end(data: Analysis) -> float:
    """The default end of a channel's window [s]: its separation, else twice its t_m."""
    return data.t_separation if np.isfinite(data.t_separation) else 2 * data.t_max_crush


def check_node(model: Model, node: str, where: str | None = None) -> str:
    """``node`` if it is a mass node of ``model``, else a NetsimError that names the masses
    and the closest node name (``where``: the option, default ``--node NODE``)."""
    net = model.network()
    masses = [n for n, nd in net.nodes.items() if nd.mass > 0]
    if node in masses:
        return node
    where = where or f"--node {node}"
    have = f"its masses: {', '.join(masses)}"
    if node in net.nodes:
        raise NetsimError(
            f"node '{node}' of {model.source} has no mass, so it carries no accelerometer "
            f"(choose one of {have[4:]})",
            where,
        )
    close = difflib.get_close_matches(node, list(net.nodes), n=1)
    hint = f"did you mean '{close[0]}'? " if close else ""
    raise NetsimError(f"{model.source} has no node '{node}' ({hint}{have})", where)


def _common_v0(channels: list[Channel]) -> float:
    """The impact speed [m/s] every channel shares (the first one's), or a NetsimError naming
    two that differ by more than V0_TOLERANCE."""
    first = channels[0]
    for ch in channels[1:]:
        a, b = first.data.v0, ch.data.v0
        if abs(a - b) > V0_TOLERANCE * max(a, b):
            raise NetsimError(
                f"its V0 {b:.6g} m/s ({ch.data.v0_source or 'estimated'}) differs from "
                f"V0 {a:.6g} m/s ({first.data.v0_source or 'estimated'}) of "
                f"{first.label or 'the first channel'} by {abs(a - b) / max(a, b):.2%}, more "
                f"than {V0_TOLERANCE:.1%}: the channels of one test share one impact speed "
                "(check the files are of one test, or give --v0 to hold both at one speed)",
                ch.label or None,
            )
    return float(first.data.v0)


def _description(model, values, stderr, fits, v0, mass, t_end) -> str:
    what = ", ".join(f"{p} = {v:.6g} +- {stderr[p]:.3g}" for p, v in values.items())
    if len(fits) > 1:
        each = [
            " ".join(filter(None, (f.source.get("data"), f.source.get("channel"))))
            + f" at node {f.node} (weight {f.weight:g})"
            for f in fits
        ]
        src = f"{len(fits)} channels at once: " + "; ".join(each) + ","
    else:
        src = fits[0].source.get("data", "a crash pulse")
    test = f"{mass:.6g} kg at " if mass else ""
    return (
        f"{model.spec.name} ({model.source}) fitted by netsim fit to {src} over 0-"
        f"{t_end * 1e3:.1f} ms: {what} (SI); test {test}V0 = {v0:.6g} m/s. "
        "See 'fitted' for the data, filter and errors."
    )
