"""Locating crossings (maximum crush, rebound) on a finished run's dense solution.

solve_ivp's own event search brackets each root between the step's two end values and then
searches the interpolant; a function that hovers at round-off level around zero (the
acceleration of a mass the crash wave has not reached yet) makes those disagree and the search
fail.  Here a sign only counts once |g| exceeds a noise floor (``NOISE`` times its largest value
over the run), and the bracket is refined by bisection on the dense solution down to
``XTOL`` of the step (bisection, not Brent: it needs no derivative smoothness and no scipy.optimize
import, and 50 halvings cost a few milliseconds).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

NOISE = 1e-9
XTOL = 1e-15


def bisect(f: Callable[[float], float], a: float, b: float) -> float:
    """A root of f in [a, b] where f(a) and f(b) have opposite signs."""
    fa = f(a)
    width = b - a
    while b - a > XTOL * max(width, abs(b)):
        mid = 0.5 * (a + b)
        fm = f(mid)
        if fm == 0.0:
            return mid
        if (fm > 0) == (fa > 0):
            a, fa = mid, fm
        else:
            b = mid
    return 0.5 * (a + b)


def locate(
    g: Callable[[float, np.ndarray], float],
    direction: float,
    t_grid: np.ndarray,
    Y_grid: np.ndarray,
    dense: Callable[[float], np.ndarray],
    vals: np.ndarray | None = None,
) -> list[float]:
    """Times where ``g(t, y(t))`` crosses zero in ``direction`` (+1 rising, -1 falling, 0 both).

    ``t_grid``/``Y_grid`` are the solver's steps (columns of states); ``dense(t)`` the state at
    any time in the run; ``vals`` the values of g on the grid when already known.
    """
    if vals is None:
        vals = np.array([g(t, Y_grid[:, k]) for k, t in enumerate(t_grid)])
    floor = NOISE * max(float(np.max(np.abs(vals), initial=0.0)), 1e-300)
    roots: list[float] = []
    last_k, last_sign = None, 0
    for k, val in enumerate(vals):
        if abs(val) <= floor:
            continue
        sign = 1 if val > 0 else -1
        if last_sign and sign != last_sign and (direction == 0 or sign == np.sign(direction)):
            a, b = t_grid[last_k], t_grid[k]
            fa, fb = g(a, dense(a)), g(b, dense(b))
            if fa * fb < 0:
                roots.append(bisect(lambda t: g(t, dense(t)), a, b))
            else:  # the interpolant disagrees with the step values: keep the nearer end
                roots.append(b if abs(fb) < abs(fa) else a)
        last_k, last_sign = k, sign
    return roots
