"""Least-squares fit of any model file's parameters to a processed crash pulse.

The named parameters are adjusted (in log space, so they stay positive) until the simulated
crush of the vehicle node, and/or its acceleration, matches the test over the contact, with every
mass's initial velocity held at the test's impact speed.  Standard errors come from the
Jacobian at the optimum: cov = s^2 (J^T J)^-1 with s^2 the residual variance, mapped from log
space by the delta method.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from netsim.elements import element_types
from netsim.errors import NetsimError
from netsim.pulse.metrics import Analysis
from netsim.solve import simulate
from netsim.spec import Model
from netsim.units import registry

SPAN = 6.0


@dataclass
class FitResult:
    """Fitted values and standard errors (SI), the residual, and the fitted model."""

    model: Model
    node: str
    target: str
    values: dict[str, float]
    stderr: dict[str, float]
    initial: dict[str, float]
    rms_crush: float
    rms_accel: float
    window: tuple[float, float]
    results: object = field(repr=False, default=None)

    def as_dict(self) -> dict:
        return {
            "model": self.model.spec.name,
            "node": self.node,
            "target": self.target,
            "params": {
                k: {"value": v, "stderr": self.stderr[k], "initial": self.initial[k]}
                for k, v in self.values.items()
            },
            "rms_crush": self.rms_crush,
            "rms_accel": self.rms_accel,
            "window": list(self.window),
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
            return float(registry().Quantity(raw).to_base_units().magnitude)
    parts = name.split(".")
    net = model.network()
    if len(parts) == 3 and parts[0] == "elements" and parts[1] in net.elements:
        params = net.elements[parts[1]].params
        if parts[2] in params:
            return float(params[parts[2]])
    if len(parts) == 3 and parts[0] == "nodes" and parts[1] in net.nodes:
        node = net.nodes[parts[1]]
        attr = {"mass": node.mass, "x0": node.x0, "v0": node.v0}.get(parts[2])
        if attr is not None:
            return float(attr)
    known = ", ".join(list(model.spec.parameters) + default_params(model))
    raise NetsimError(f"cannot fit '{name}': not a parameter or element/node key (try: {known})")


def fit(
    model: Model,
    data: Analysis,
    params: list[str] | None = None,
    target: str = "x",
    node: str | None = None,
    window: float | None = None,
    mass: float | None = None,
) -> FitResult:
    """Fit ``params`` of ``model`` to the processed pulse ``data``; see the module docstring.

    ``mass`` [kg], when given (the test's mass), rescales the model's masses to that total.
    """
    if target not in ("x", "a", "both"):
        raise NetsimError(f"--target {target}: choose x, a or both")
    params = list(params or default_params(model))
    if not params:
        raise NetsimError("nothing to fit: give --params NAME,NAME")
    net = model.network()
    masses = [n for n, nd in net.nodes.items() if nd.mass > 0]
    if not masses:
        raise NetsimError("the model has no mass to compare with the test")
    node = node or max(masses, key=lambda n: net.nodes[n].mass)
    if node not in masses:
        raise NetsimError(
            f"--node '{node}' is not a mass of the model (masses: {', '.join(masses)})"
        )
    speed = [f"nodes.{m}.v0={data.v0!r}" for m in masses]
    if mass:
        total = sum(net.nodes[m].mass for m in masses)
        speed += [f"nodes.{m}.mass={net.nodes[m].mass * mass / total!r}" for m in masses]
    t_end = window or (
        data.t_separation if np.isfinite(data.t_separation) else 2 * data.t_max_crush
    )
    t_end = min(t_end, float(data.t[-1]))
    keep = (data.t >= 0) & (data.t <= t_end)
    t_obs, x_obs, a_obs = data.t[keep], data.x[keep], data.a[keep]
    scale_x = max(np.max(np.abs(x_obs)), 1e-9)
    scale_a = max(np.max(np.abs(a_obs)), 1e-9)
    initial = {p: current_value(model, p) for p in params}
    for p, val in initial.items():
        if not val > 0:
            raise NetsimError(f"cannot fit '{p}': its starting value {val:g} must be > 0")
    settings = model.run_settings()

    def candidate(logp: np.ndarray) -> Model:
        sets = [f"{p}={float(np.exp(v))!r}" for p, v in zip(params, logp)]
        return model.with_overrides(speed + sets)

    def run(logp: np.ndarray):
        m = candidate(logp)
        return simulate(
            m.network(),
            t_end,
            t_eval=t_obs,
            method=settings["method"],
            rtol=settings["rtol"],
            atol=settings["atol"],
            max_crush_of=[],
        )

    def residual(logp: np.ndarray) -> np.ndarray:
        try:
            res = run(logp)
        except NetsimError:
            return np.full(len(t_obs) * (2 if target == "both" else 1), 1e3)
        parts = []
        if not (np.all(np.isfinite(res[f"{node}.x"])) and np.all(np.isfinite(res[f"{node}.a"]))):
            return np.full(len(t_obs) * (2 if target == "both" else 1), 1e3)
        if target in ("x", "both"):
            parts.append((res[f"{node}.x"] - x_obs) / scale_x)
        if target in ("a", "both"):
            parts.append((res[f"{node}.a"] - a_obs) / scale_a)
        return np.concatenate(parts)

    x0 = np.log([initial[p] for p in params])
    # Each parameter may move by a factor of up to e^SPAN from its start; beyond that a model is
    # degenerate (a spring of 1e-12 N/m) and its exact flow can overflow.
    sol = least_squares(
        residual,
        x0,
        bounds=(x0 - SPAN, x0 + SPAN),
        diff_step=1e-6,
        x_scale=1.0,
        max_nfev=200 * len(params),
    )
    values = {p: float(np.exp(v)) for p, v in zip(params, sol.x)}
    dof = max(len(sol.fun) - len(params), 1)
    s2 = float(sol.fun @ sol.fun) / dof
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        se = np.full(len(params), np.inf)
    stderr = {p: values[p] * float(e) for p, e in zip(params, se)}
    fitted = model.with_overrides(speed + [f"{p}={v!r}" for p, v in values.items()])
    res = run(sol.x)
    return FitResult(
        model=fitted,
        node=node,
        target=target,
        values=values,
        stderr=stderr,
        initial=initial,
        rms_crush=float(np.sqrt(np.mean((res[f"{node}.x"] - x_obs) ** 2))),
        rms_accel=float(np.sqrt(np.mean((res[f"{node}.a"] - a_obs) ** 2))),
        window=(0.0, t_end),
        results=res,
    )
