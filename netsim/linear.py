"""Exact solution of linear time-invariant networks: state space, modes, matrix exponential.

A network whose elements are all linear, time-invariant and without internal states reduces to
``s' = J s + b`` for its motion states ``s``.  With ``w = [s, 1]`` that is ``w' = Jh w``, so
``w(t + h) = expm(Jh h) w(t)`` exactly, whatever the stiffness.  The energy quadratures
(dissipated power and the power of sources, quadratic forms ``w^T Q w`` of the state) are
integrated exactly too, with Van Loan's block matrix exponential (C. F. Van Loan, "Computing
integrals involving the matrix exponential", IEEE TAC 23, 1978).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
import scipy.linalg

from netsim.reduce import ReducedODE


def is_lti(ode: ReducedODE) -> bool:
    """True when ``ode`` is linear, time-invariant and has no internal element states."""
    return ode.linear and ode.nz == 0 and all(g.time_invariant for g in ode.dae.groups)


def state_space(ode: ReducedODE) -> tuple[np.ndarray, np.ndarray]:
    """(J, b) with ``s' = J s + b`` for the motion states ``s = y[:ode.n_motion]``."""
    n = ode.n_motion
    J = ode.jac(0.0, ode.y0).toarray()[:n, :n]
    b = ode.rhs(0.0, np.zeros(len(ode.y0)))[:n]
    return J, b


def modes(ode: ReducedODE) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues [1/s] and eigenvectors of the state matrix J (natural modes of the network)."""
    J, _ = state_space(ode)
    return np.linalg.eig(J)


def _power_forms(ode: ReducedODE, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Q with p(s) = [s,1]^T Q [s,1], from p at 0, +e_i, -e_i, e_i + e_j (exact: p is quadratic)."""
    eye = np.eye(n)
    iu, ju = np.triu_indices(n, 1)
    S = np.hstack([np.zeros((n, 1)), eye, -eye, eye[:, iu] + eye[:, ju]])
    Y = np.zeros((len(ode.y0), S.shape[1]))
    Y[:n] = S
    t = np.zeros(S.shape[1])
    x, v, z, _ = ode.complete(t, Y)
    forms = []
    for p in ode.dae.powers(x, v, z, t):
        p = np.asarray(p, dtype=float) * np.ones(S.shape[1])
        p0, pp, pm, pij = p[0], p[1 : n + 1], p[n + 1 : 2 * n + 1], p[2 * n + 1 :]
        A = np.diag((pp + pm) / 2 - p0)
        g = (pp - pm) / 4
        if len(iu):
            a_ij = (pij - pp[iu] - pp[ju] + p0) / 2
            A[iu, ju] = a_ij
            A[ju, iu] = a_ij
        Q = np.zeros((n + 1, n + 1))
        Q[:n, :n] = A
        Q[:n, n] = Q[n, :n] = g
        Q[n, n] = p0
        forms.append(Q)
    return forms[0], forms[1]


def solve_exact(
    ode: ReducedODE, t_end: float, n_grid: int = 2000
) -> tuple[np.ndarray, np.ndarray, Callable[[float], np.ndarray]]:
    """The exact flow on a uniform grid of ``n_grid`` steps over [0, t_end], and a dense solution.

    Returns ``(t, Y, dense)``: ``Y`` has a column per grid time in the layout of ``ode.y0``
    (motion states, then the dissipated energy and the work of sources); ``dense(t)`` gives
    the exact state at any ``t`` in [0, t_end] from the grid point below it.  One step's
    propagator serves the whole grid, so a grid point costs two small matrix products.
    """
    n = ode.n_motion
    J, b = state_space(ode)
    Jh = np.zeros((n + 1, n + 1))
    Jh[:n, :n] = J
    Jh[:n, n] = b
    Qd, Qs = _power_forms(ode, n)
    size = n + 1

    @functools.lru_cache(maxsize=64)
    def step(h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # Van Loan: expm([[-Jh^T, Q], [0, Jh]] h) = [[., F12], [0, F22]]; integral = F22^T F12
        big = np.zeros((2 * size, 2 * size))
        big[:size, :size] = -Jh.T
        big[size:, size:] = Jh
        big[:size, size:] = Qd
        Ed = scipy.linalg.expm(big * h)
        big[:size, size:] = Qs
        Es = scipy.linalg.expm(big * h)
        Phi = Ed[size:, size:]
        return Phi, Phi.T @ Ed[:size, size:], Phi.T @ Es[:size, size:]

    grid = np.linspace(0.0, t_end, n_grid + 1)
    Phi, Gd, Gs = step(float(grid[1] - grid[0]))
    W = np.empty((size, len(grid)))
    E = np.zeros((2, len(grid)))
    W[:, 0] = np.concatenate([ode.y0[:n], [1.0]])
    for k in range(1, len(grid)):
        w = W[:, k - 1]
        E[0, k] = E[0, k - 1] + w @ Gd @ w
        E[1, k] = E[1, k - 1] + w @ Gs @ w
        W[:, k] = Phi @ w

    def to_y(w: np.ndarray, e: np.ndarray) -> np.ndarray:
        y = np.zeros((len(ode.y0),) + w.shape[1:])
        y[:n] = w[:n]
        y[-2:] = e
        return y

    def dense(t: float) -> np.ndarray:
        k = int(min(max(np.searchsorted(grid, t, side="right") - 1, 0), len(grid) - 2))
        tau = float(t - grid[k])
        if tau == 0.0:
            return to_y(W[:, k], E[:, k])
        P, D, S = step(tau)
        w = W[:, k]
        return to_y(P @ w, E[:, k] + np.array([w @ D @ w, w @ S @ w]))

    return grid, to_y(W, E), dense
