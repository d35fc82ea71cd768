"""The benchmark chains written out by hand for scipy's solve_ivp: the baselines.

``python benchmarks/hand.py mass N`` solves the chain of N masses (spring and damper in
parallel between neighbours, the first to a wall), ``python benchmarks/hand.py maxwell N`` the
chain of N Maxwell elements reduced by hand (each zero-mass joint's position is a state: the
damper's force equals the spring's), with RK45 at the benchmark's tolerances on the output grid,
and print the first mass's largest displacement, as ``netsim simulate`` prints its summary.

Positions x [m] are displacements, +x toward the wall; a unit's force f [N] (compression
positive) pushes its outer mass back and the next mass toward the wall forward.
"""

from __future__ import annotations

import sys

import numpy as np
from chains import ATOL, DT, RTOL, T_END, V0, C, K, M
from scipy.integrate import solve_ivp


def mass_chain(n: int):
    """(rhs, y0) of the mass chain: y = (x, v)."""

    def rhs(t, y):
        x, v = y[:n], y[n:]
        f = K * np.diff(x, prepend=0.0) + C * np.diff(v, prepend=0.0)
        return np.concatenate([v, (np.append(f[1:], 0.0) - f) / M])

    return rhs, np.concatenate([np.zeros(n), np.full(n, V0)])


def maxwell_chain(n: int):
    """(rhs, y0) of the Maxwell chain: y = (x, v, joint positions); a joint moves so that its
    damper's force c (v - v_joint) is its spring's k (x_joint - x_inner)."""

    def rhs(t, y):
        x, v, xj = y[:n], y[n : 2 * n], y[2 * n :]
        f = K * (xj - np.concatenate([[0.0], x[:-1]]))
        return np.concatenate([v, (np.append(f[1:], 0.0) - f) / M, v - f / C])

    return rhs, np.concatenate([np.zeros(n), np.full(n, V0), np.zeros(n)])


def solve(kind: str, n: int):
    """solve_ivp of chain ``kind`` ("mass" or "maxwell") of size ``n`` on the output grid."""
    rhs, y0 = (mass_chain if kind == "mass" else maxwell_chain)(n)
    grid = np.linspace(0.0, T_END, round(T_END / DT) + 1)
    return solve_ivp(rhs, (0.0, T_END), y0, t_eval=grid, rtol=RTOL, atol=ATOL)


if __name__ == "__main__":
    sol = solve(sys.argv[1], int(sys.argv[2]))
    print(f"n1 max crush {sol.y[0].max():.6g} m")
