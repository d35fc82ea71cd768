"""Reading a time-stepper's step interpolants (scipy's OdeSolution) without evaluating every
state: the explicit Runge-Kutta interpolants stacked into arrays and evaluated row by row, as
scipy evaluates them.  A root search over thousands of brackets then costs a few numbers per
bracket and iteration, not every state of the network."""

from __future__ import annotations

import numpy as np

# the states and coefficients of a run's steps are stacked (copied) only up to this many numbers
STACK_VALUES = 16_000_000


class Pairs:
    """A time-stepper's dense output at instants ``tt``, indexed like a states array (rows,
    columns) but evaluated only where it is read: ``view[rows, columns]`` gives state
    ``rows[i]`` at ``tt[columns[i]]`` from the step interpolants of the explicit Runge-Kutta
    methods (RK45, RK23, DOP853) row by row; other interpolants, and ``view[:, columns]``, give
    the whole states.  A root search over thousands of brackets then costs a few numbers per
    bracket and iteration, not every state of the network."""

    def __init__(self, dense, tt: np.ndarray) -> None:
        self.dense, self.tt = dense, np.asarray(tt, dtype=float)

    def __getitem__(self, key):
        rows, cols = key
        if isinstance(rows, slice):
            return self.dense(self.tt[cols])
        rows, t = np.asarray(rows), self.tt[np.asarray(cols)]
        # one OdeSolution, or the pieces of a run restarted at breakpoints (_joined)
        pieces = getattr(self.dense, "pieces", None) or [self.dense]
        bounds = getattr(self.dense, "bounds", np.zeros(0))
        which = np.searchsorted(bounds, t, side="left")
        out = np.empty(len(t))
        for j in np.unique(which):
            here = np.flatnonzero(which == j)
            out[here] = rows_of(pieces[j], rows[here], t[here])
        return out


def rows_of(ode_solution, rows: np.ndarray, t: np.ndarray) -> np.ndarray:
    """State ``rows[i]`` at ``t[i]`` from a solve_ivp OdeSolution (ascending in time)."""
    ts, interps = getattr(ode_solution, "ts", None), getattr(ode_solution, "interpolants", ())
    if not len(interps) or ts[-1] < ts[0]:
        return ode_solution(t)[rows, np.arange(len(t))]
    seg = np.clip(np.searchsorted(ts, t, side="left") - 1, 0, len(interps) - 1)
    arrays = stacked(ode_solution)
    if arrays is not None:
        kind, t_old, h, y_old, coef = arrays
        return rk_rows(kind, t, t_old[seg], h[seg], y_old[seg, rows], coef[seg, rows])
    from scipy.integrate._ivp.rk import Dop853DenseOutput, RkDenseOutput

    out = np.empty(len(t))
    for k in np.unique(seg):  # step by step: a long run's coefficients are too many to stack
        here = np.flatnonzero(seg == k)
        f, r = interps[k], rows[here]
        if type(f) is RkDenseOutput:
            out[here] = rk_rows("rk", t[here], f.t_old, f.h, f.y_old[r], f.Q[r])
        elif type(f) is Dop853DenseOutput:
            out[here] = rk_rows("dop853", t[here], f.t_old, f.h, f.y_old[r], f.F.T[r])
        else:  # implicit methods' interpolants: whole states
            out[here] = f(t[here])[r, np.arange(len(here))]
    return out


def rk_rows(kind: str, t, t_old, h, y_old, c) -> np.ndarray:
    """An interpolant at points ``t`` of steps (``t_old``, ``h``), each point with its row's
    ``y_old`` and coefficients ``c`` (m, k), as scipy evaluates it.  For BDF ("bdf"), ``t_old``
    and ``h`` are each point's step's shifts and denominators (m, k), ``y_old`` the base."""
    if kind == "bdf":  # base + D [p_1, p_2, ...], p_j = prod_{i<=j} (t - shift_i) / denom_i
        p = np.cumprod((np.asarray(t, dtype=float)[:, None] - t_old) / h, axis=1)
        return y_old + np.sum(c * p, axis=1)
    x = (t - t_old) / h
    if kind == "rk":  # y_old + h Q [x, x^2, ...]
        powers = np.cumprod(np.repeat(np.atleast_1d(x)[:, None], c.shape[1], axis=1), axis=1)
        return y_old + h * np.sum(c * powers, axis=1)
    y = np.zeros(len(c))  # DOP853: the nested form of scipy's _call_impl
    for i in range(c.shape[1] - 1, -1, -1):
        y = (y + c[:, i]) * (x if (c.shape[1] - 1 - i) % 2 == 0 else 1 - x)
    return y + y_old


def stacked(ode_solution):
    """The step interpolants of an explicit Runge-Kutta or a BDF run stacked into arrays (once
    per OdeSolution): ("rk" or "dop853", t_old, h, y_old (steps, n), coefficients (steps, n,
    k)), or ("bdf", shifts (steps, k), denominators (steps, k), base (steps, n), coefficients
    (steps, n, k)) with k the highest order, lower orders padded with zero coefficients (see
    :func:`rk_rows`); None for other interpolants."""
    cached = getattr(ode_solution, "_netsim_stacked", False)
    if cached is not False:
        return cached
    from scipy.integrate._ivp.bdf import BdfDenseOutput
    from scipy.integrate._ivp.rk import Dop853DenseOutput, RkDenseOutput

    interps = ode_solution.interpolants
    kinds = {type(f) for f in interps}
    out = None
    explicit = kinds in ({RkDenseOutput}, {Dop853DenseOutput}, {BdfDenseOutput})
    # the states and up to 7 coefficients a step, copied: only while that stays small
    small = explicit and len(interps) * interps[0](interps[0].t).size * 8 <= STACK_VALUES
    if not small:
        pass  # implicit interpolants, or too many to copy: the caller goes step by step
    elif kinds == {RkDenseOutput}:
        # kept (n, steps, k) in memory, read (steps, n, k): the samples of every step at once
        # are then one product that gives them (n, steps, points), as the caller reads them
        t_old, h = np.array([f.t_old for f in interps]), np.array([f.h for f in interps])
        y_old = np.stack([f.y_old for f in interps], axis=1).T
        out = ("rk", t_old, h, y_old, np.stack([f.Q for f in interps], axis=1).transpose(1, 0, 2))
    elif kinds == {Dop853DenseOutput}:
        out = ("dop853", *_arrays(interps), np.stack([np.stack(f.F, axis=1) for f in interps]))
    else:
        out = _bdf_arrays(interps)
    ode_solution._netsim_stacked = out
    return out


def _arrays(interps) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (
        np.array([f.t_old for f in interps]),
        np.array([f.h for f in interps]),
        np.stack([f.y_old for f in interps]),
    )


def _bdf_arrays(interps) -> tuple:
    k = max(f.order for f in interps)
    B, n = len(interps), interps[0].D.shape[1]
    shift, denom = np.zeros((B, k)), np.ones((B, k))
    coef = np.zeros((B, k, n))  # kept (B, k, n) in memory: a step's product is one gemm
    for s, f in enumerate(interps):
        shift[s, : f.order], denom[s, : f.order] = f.t_shift, f.denom
        coef[s, : f.order] = f.D[1 : f.order + 1]
    base = np.stack([f.D[0] for f in interps])
    return "bdf", shift, denom, base, coef.transpose(0, 2, 1)
