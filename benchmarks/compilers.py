"""The benchmark chain through Modelica compilers from the package index, for
benchmarks/run.py and tests/test_benchmarks.py. Both are optional (``pip install -e .[bench]``);
this module imports them only when a function needs them.

- **rumoca** (a Modelica compiler in Rust, with a Python interface): ``Session().loads`` parses
  the source, flattens it and builds the DAE; ``Model.simulate`` lowers that DAE for a solver
  (on every call) and integrates it on the output grid. Its solvers: ``"bdf"`` (diffsol's
  variable-order BDF, with a Jacobian), which is what its default ``"auto"`` picks for the
  chain, and ``"rk-like"`` (its explicit adaptive RK45).
- **pymoca** (Modelica to CasADi): its parser and CasADi backend give the model as an implicit
  DAE residual ``F(t, x, x', z) = 0`` (states x, algebraic variables z). CasADi's SUNDIALS
  interfaces integrate it on the output grid: CVODES (BDF with Newton iterations, CVODES's
  default) the ODE ``x' = f(x)`` solved out of the residual, which is affine in (x', z); IDAS
  the DAE as pymoca gives it, x' and z both its algebraic unknowns.

Every solve gives ``(times [s], rows)``: the values on the grid of the variables asked for by
their Modelica names (``"x[1]"``: the first mass's position [m], +x toward the wall).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from chains import ATOL, DT, RTOL, T_END

MODEL = "Chain"  # the class name of chains.mass_chain_modelica


def output_grid(t_end: float = T_END, dt: float = DT) -> np.ndarray:
    """The output times [s]: 0, dt, ..., t_end."""
    return np.linspace(0.0, t_end, round(t_end / dt) + 1)


# -- rumoca --------------------------------------------------------------------------------------
def rumoca_compile(source: str, model: str = MODEL) -> Any:
    """rumoca's compiled ``Model`` of ``source`` (parse, flatten, DAE), in a fresh session (a
    session keeps what it has compiled: a new one compiles from scratch)."""
    import rumoca

    return rumoca.Session().loads(source, model=model)


def rumoca_solve(
    compiled: Any,
    solver: str,
    names: list[str],
    t_end: float = T_END,
    dt: float = DT,
    rtol: float = RTOL,
    atol: float = ATOL,
) -> tuple[np.ndarray, np.ndarray]:
    """(times [s], rows of ``names`` on the grid) of ``compiled`` simulated by rumoca's
    ``solver`` ("bdf", "rk-like" or "auto")."""
    import rumoca

    config = rumoca.SimConfig(solver=solver, rtol=rtol, atol=atol)
    result = compiled.simulate(t=(0.0, t_end), dt=dt, config=config)
    return np.asarray(result.time), np.array([result[name] for name in names])


# -- pymoca + CasADi -----------------------------------------------------------------------------
@dataclass
class PymocaDae:
    """A model from pymoca's CasADi backend as ``residual(t, x, xdot, z) = 0``, in CasADi SX
    symbols with the parameters' values substituted."""

    t: Any  # SX, time [s]
    x: Any  # SX column: the states
    xdot: Any  # SX column: their derivatives
    z: Any  # SX column: the algebraic variables
    residual: Any  # SX column, as long as x and z together
    x0: np.ndarray  # the states' start values
    names: list[str]  # Modelica names of x's entries ("x[1]", ..., "v[1]", ...)


def _count(variables: list) -> int:
    """The number of scalars in pymoca variables (arrays count each entry)."""
    return sum(v.symbol.numel() for v in variables)


def pymoca_dae(source: str, model: str = MODEL) -> PymocaDae:
    """Parse ``source`` with pymoca and generate its CasADi model, as a ``PymocaDae``.

    pymoca caches parsed text on disk: bypassed, so that every call parses. Its ``for``
    equations become CasADi maps; expanding the residual to SX unrolls them into the scalar
    equations. Parameters and start values must be numbers (they are, in the benchmark chain).
    """
    import casadi as ca
    import pymoca.parser
    from pymoca.backends.casadi.generator import generate

    generated = generate(pymoca.parser.parse(source, bypass_cache=True), model)
    function = generated.dae_residual_function.expand()
    nx, nz = _count(generated.states), _count(generated.alg_states)
    t, x, xdot, z = (ca.SX.sym(s, k) for s, k in (("t", 1), ("x", nx), ("xdot", nx), ("z", nz)))
    inputs, constants = ca.SX(_count(generated.inputs), 1), ca.SX(_count(generated.constants), 1)
    if inputs.numel() or constants.numel():
        raise ValueError("pymoca_dae: models with inputs or constants are not handled")
    params = ca.DM([float(p.value) for p in generated.parameters])
    residual = function(t, x, xdot, z, inputs, constants, params)
    x0, names = [], []
    for v in generated.states:
        count, name = v.symbol.numel(), v.symbol.name()
        x0.append(np.broadcast_to(np.asarray(ca.DM(v.start), dtype=float).ravel(), count))
        names += [name] if count == 1 else [f"{name}[{i}]" for i in range(1, count + 1)]
    return PymocaDae(t, x, xdot, z, residual, np.concatenate(x0), names)


def explicit_ode(dae: PymocaDae) -> Any:
    """The SX right-hand side f(x) of x' = f(x): the residual, affine in (x', z) with a
    constant matrix A, is A (x', z) + b(x) = 0; CasADi's SX solve of it (sparse, in block
    triangular order) keeps the work linear in size for the chain."""
    import casadi as ca

    unknowns = ca.vertcat(dae.xdot, dae.z)
    matrix = ca.jacobian(dae.residual, unknowns)
    if not ca.is_linear(dae.residual, unknowns) or not matrix.is_constant():
        raise ValueError("explicit_ode: the residual is not affine in (x', z) with constants")
    rest = ca.substitute(dae.residual, unknowns, ca.SX.zeros(unknowns.shape))
    return ca.solve(ca.SX(ca.evalf(matrix)), -rest)[: dae.x.numel()]


@dataclass
class CasadiRun:
    """A CasADi integrator of a ``PymocaDae`` built for its output grid."""

    method: str  # "cvodes" or "idas"
    function: Any  # casadi.Function
    dae: PymocaDae
    times: np.ndarray  # [s]


# CasADi's default linear solver in SUNDIALS's Newton iterations is its own "qr". On the
# 1,000-mass chain, CVODES with it takes 10 times as long as with "csparse" (sparse LU); IDAS,
# whose iteration matrix holds x' and z as unknowns too, takes 50 times as long with "csparse"
# as with "qr". Each gets the faster of the two.
LINEAR_SOLVER = {"cvodes": "csparse", "idas": "qr"}


def casadi_integrator(
    dae: PymocaDae,
    method: str,
    t_end: float = T_END,
    dt: float = DT,
    rtol: float = RTOL,
    atol: float = ATOL,
) -> CasadiRun:
    """CasADi's CVODES (``method="cvodes"``: on ``explicit_ode``) or IDAS (``"idas"``: on the
    residual) integrator of ``dae``, at ``rtol``/``atol``, giving the states on the grid."""
    import casadi as ca

    if method == "cvodes":
        problem = {"t": dae.t, "x": dae.x, "ode": explicit_ode(dae)}
    elif method == "idas":
        # semi-explicit form: x' = w (the first unknowns), 0 = F(t, x, w, z)
        unknowns = ca.vertcat(dae.xdot, dae.z)
        problem = {"t": dae.t, "x": dae.x, "z": unknowns, "ode": dae.xdot, "alg": dae.residual}
    else:
        raise ValueError(f"casadi_integrator: method {method!r} is not 'cvodes' or 'idas'")
    times = output_grid(t_end, dt)
    options = {"reltol": rtol, "abstol": atol, "linear_solver": LINEAR_SOLVER[method]}
    function = ca.integrator(f"chain_{method}", method, problem, 0.0, times[1:], options)
    return CasadiRun(method, function, dae, times)


def casadi_solve(run: CasadiRun, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(times [s], rows of the states ``names`` on the grid) of one run of ``run``. IDAS starts
    from z = 0 and x' = 0 as a guess: it computes the consistent values first (its calc_ic)."""
    args = {"x0": run.dae.x0}
    if run.method == "idas":
        args["z0"] = np.zeros(run.dae.xdot.numel() + run.dae.z.numel())
    states = np.asarray(run.function(**args)["xf"])
    rows = [run.dae.names.index(name) for name in names]
    return run.times, np.hstack([run.dae.x0[rows, None], states[rows]])
