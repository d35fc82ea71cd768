"""Generated benchmark models: chains of masses (spring + damper in parallel) and of Maxwell
elements, written as netsim model files, and the same ODEs written out by hand for scipy.

Every mass is joined to the previous one (the first to a wall) by a spring ``k`` [N/m] in
parallel with a damper ``c`` [N s/m]; every mass starts at ``v0`` [m/s] toward the wall.
A Maxwell chain puts a damper and a spring in series between neighbouring masses (a zero-mass
joint between them).
"""

from __future__ import annotations

from pathlib import Path

K, C, M, V0 = 1e4, 10.0, 1.0, 1.0  # N/m, N s/m, kg, m/s
T_END, DT, RTOL, ATOL = 1.0, 0.01, 1e-6, 1e-9  # s, s, -, -


def mass_chain_yaml(masses: int, t_end: float = T_END, dt: float = DT) -> str:
    """A model file of ``masses`` masses in a spring-damper chain (``2 * masses`` elements)."""
    out = [
        f"name: chain-{masses}",
        "parameters: {k: 1e4 N/m, c: 10 N*s/m}",
        "nodes:",
        "  wall: {fixed: true}",
    ]
    out += [f"  n{i}: {{mass: {M:g} kg, v0: {V0:g} m/s}}" for i in range(1, masses + 1)]
    out.append("elements:")
    for i in range(1, masses + 1):
        prev = "wall" if i == 1 else f"n{i - 1}"
        out.append(f"  k{i}: {{type: spring, from: n{i}, to: {prev}, k: k}}")
        out.append(f"  c{i}: {{type: damper, from: n{i}, to: {prev}, c: c}}")
    out.append(
        f"simulate: {{t_end: {t_end:g} s, dt: {dt * 1e3:g} ms, rtol: {RTOL:g}, atol: {ATOL:g}}}"
    )
    return "\n".join(out) + "\n"


def maxwell_chain_yaml(units: int, t_end: float = T_END, dt: float = DT) -> str:
    """A model file of ``units`` Maxwell elements (damper, zero-mass joint, spring) between
    ``units`` masses."""
    out = [f"name: maxwell-chain-{units}", "nodes:", "  wall: {fixed: true}"]
    for i in range(1, units + 1):
        out.append(f"  n{i}: {{mass: {M:g}, v0: {V0:g}}}")
        out.append(f"  j{i}: {{}}")
    out.append("elements:")
    for i in range(1, units + 1):
        prev = "wall" if i == 1 else f"n{i - 1}"
        out.append(f"  c{i}: {{type: damper, from: n{i}, to: j{i}, c: {C:g}}}")
        out.append(f"  k{i}: {{type: spring, from: j{i}, to: {prev}, k: {K:g}}}")
    out.append(f"simulate: {{t_end: {t_end:g}, dt: {dt:g}, rtol: {RTOL:g}, atol: {ATOL:g}}}")
    return "\n".join(out) + "\n"


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def mass_chain_matrix(masses: int):
    """The mass chain's y' = A y (y = (x, v)) as a sparse matrix, for its exact solution."""
    import scipy.sparse as sp

    eye = sp.identity(masses, format="csr")
    diff = eye - sp.eye(masses, k=-1, format="csr")  # (D x)_i = x_i - x_(i-1), x_0 = wall
    net = (sp.eye(masses, k=1, format="csr") - eye) @ diff  # v' = G (k x + c v) / m
    return sp.bmat([[None, eye], [K / M * net, C / M * net]], format="csr")


def mass_chain_exact(masses: int, t_end: float = T_END, dt: float = DT):
    """(times, y (2 masses, rows)) of the mass chain, exact (expm_multiply) on the grid."""
    import numpy as np
    from scipy.sparse.linalg import expm_multiply

    rows = round(t_end / dt) + 1
    y0 = np.concatenate([np.zeros(masses), np.full(masses, V0)])
    y = expm_multiply(mass_chain_matrix(masses), y0, start=0.0, stop=t_end, num=rows)
    return np.linspace(0.0, t_end, rows), y.T


def mass_chain_modelica(masses: int) -> str:
    """The mass chain in Modelica, class ``Chain`` (rumoca and pymoca both read its ``for``
    equations; benchmarks/compilers.py)."""
    return f"""
model Chain
  parameter Integer n = {masses};
  parameter Real k = {K}, c = {C}, m = {M};
  Real x[n](each start = 0), v[n](each start = {V0});
  Real f[n];
equation
  f[1] = k*x[1] + c*v[1];
  for i in 2:n loop
    f[i] = k*(x[i] - x[i-1]) + c*(v[i] - v[i-1]);
  end for;
  for i in 1:n loop
    der(x[i]) = v[i];
  end for;
  for i in 1:n-1 loop
    m*der(v[i]) = f[i+1] - f[i];
  end for;
  m*der(v[n]) = -f[n];
end Chain;
"""
