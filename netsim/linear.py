"""Exact solution of linear time-invariant networks: state space, modes, matrix exponential.

A network whose elements are all linear, time-invariant and without internal states reduces to
``s' = J s + b`` for its motion states ``s``.  With ``w = [s, 1]`` that is ``w' = Jh w``, so
``w(t + h) = expm(Jh h) w(t)`` exactly, whatever the stiffness.  The energy quadratures
(dissipated power and the power of sources, quadratic forms ``w^T Q w`` of the state) are
integrated exactly too, with Van Loan's block matrix exponential (C. F. Van Loan, "Computing
integrals involving the matrix exponential", IEEE TAC 23, 1978).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import scipy.linalg
from scipy.optimize import brentq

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


def fastest_rate(ode: ReducedODE) -> float:
    """Largest |eigenvalue| of the state matrix [1/s]: how fast the fastest mode moves."""
    n = ode.n_motion
    if n == 0:
        return 0.0
    J = ode.jac(0.0, ode.y0).toarray()[:n, :n]
    return float(np.max(np.abs(np.linalg.eigvals(J))))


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
    ode: ReducedODE,
    t_end: float,
    t_eval: Sequence[float] | None,
    events: Sequence[Callable],
    n_grid: int = 2000,
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """Exact states at the output times, and event crossings.

    Returns ``(t, Y, t_events, y_events)`` in the layout of ``solve_ivp``: ``Y`` has a column per
    output time (motion states, then the two energy quadratures).  Events (callables with
    ``direction`` and ``terminal`` attributes, as for solve_ivp) are searched on a uniform grid of
    ``n_grid`` intervals plus the output times and located by Brent's method on the exact flow.
    """
    n = ode.n_motion
    J, b = state_space(ode)
    Jh = np.zeros((n + 1, n + 1))
    Jh[:n, :n] = J
    Jh[:n, n] = b
    Qd, Qs = _power_forms(ode, n)
    out_t = np.linspace(0.0, t_end, 1001) if t_eval is None else np.asarray(t_eval, dtype=float)
    grid = np.unique(np.concatenate([np.linspace(0.0, t_end, n_grid + 1), out_t]))
    cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def step(h: float):
        key = float(f"{h:.14e}")
        if key not in cache:
            size = n + 1
            # Van Loan: expm([[-Jh^T, Q], [0, Jh]] h) = [[., F12], [0, F22]], integral = F22^T F12
            big = np.zeros((2 * size, 2 * size))
            big[:size, :size] = -Jh.T
            big[size:, size:] = Jh
            big[:size, size:] = Qd
            Ed = scipy.linalg.expm(big * h)
            big[:size, size:] = Qs
            Es = scipy.linalg.expm(big * h)
            Phi = Ed[size:, size:]
            cache[key] = (Phi, Phi.T @ Ed[:size, size:], Phi.T @ Es[:size, size:])
        return cache[key]

    def full(w: np.ndarray, diss: float, work: float) -> np.ndarray:
        y = np.zeros(len(ode.y0))
        y[:n] = w[:n]
        y[-2], y[-1] = diss, work
        return y

    w = np.concatenate([ode.y0[:n], [1.0]])
    diss = work = 0.0
    states = [full(w, diss, work)]
    t_ev: list[list[float]] = [[] for _ in events]
    y_ev: list[list[np.ndarray]] = [[] for _ in events]
    g_prev = [ev(0.0, states[0]) for ev in events]
    stop_at = None
    for k in range(1, len(grid)):
        h = grid[k] - grid[k - 1]
        Phi, Gd, Gs = step(h)
        w_left, d_left, s_left = w, diss, work
        diss += float(w @ Gd @ w)
        work += float(w @ Gs @ w)
        w = Phi @ w
        y = full(w, diss, work)
        states.append(y)
        for j, ev in enumerate(events):
            g_now = ev(grid[k], y)
            crossed = (
                (g_prev[j] < 0 <= g_now)
                if ev.direction > 0
                else ((g_prev[j] > 0 >= g_now) if ev.direction < 0 else (g_prev[j] * g_now < 0))
            )
            if crossed and g_prev[j] != 0:

                def along(tau, ev=ev, wl=w_left, t0=grid[k - 1]):
                    return ev(t0 + tau, full(scipy.linalg.expm(Jh * tau) @ wl, 0.0, 0.0))

                tau = brentq(along, 0.0, h, xtol=1e-15, rtol=1e-13)
                Phi_t, Gd_t, Gs_t = step(tau)
                t_ev[j].append(grid[k - 1] + tau)
                y_ev[j].append(
                    full(
                        Phi_t @ w_left,
                        d_left + float(w_left @ Gd_t @ w_left),
                        s_left + float(w_left @ Gs_t @ w_left),
                    )
                )
                if ev.terminal:
                    stop_at = grid[k - 1] + tau
            g_prev[j] = g_now
        if stop_at is not None:
            break
    Y = np.array(states).T
    keep = np.isin(grid[: Y.shape[1]], out_t)
    t_out, Y_out = grid[: Y.shape[1]][keep], Y[:, keep]
    if stop_at is not None:
        mask = t_out <= stop_at
        t_out, Y_out = t_out[mask], Y_out[:, mask]
    return (
        t_out,
        Y_out,
        [np.array(t) for t in t_ev],
        [np.array(y).reshape(len(y), len(ode.y0)) for y in y_ev],
    )
