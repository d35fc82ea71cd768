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
    out.append(f"simulate: {{t_end: {t_end:g} s, dt: {dt * 1e3:g} ms, rtol: {RTOL:g}, "
               f"atol: {ATOL:g}, method: RK45}}")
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
