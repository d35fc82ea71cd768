"""The row-by-row evaluation of a time-stepper's dense output that the root searches use
(netsim.interpolants.Pairs): equal to scipy's own evaluation of the whole state, on every
method, on runs restarted at breakpoints, for the stacked and the step-by-step paths."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from netsim import interpolants, solve


def _run(method):
    A = np.array([[0.0, 1.0, 0.0], [-400.0, -2.0, 30.0], [0.0, 5.0, -40.0]])
    return solve_ivp(
        lambda t, y: A @ y, (0.0, 0.7), [1.0, 0.0, -0.5], method=method, dense_output=True
    )


@pytest.mark.parametrize("method", ["RK45", "RK23", "DOP853", "BDF", "LSODA", "Radau"])
@pytest.mark.parametrize("budget", [interpolants.STACK_VALUES, 1])
def test_rows_at_points_equal_scipys_dense_output(method, budget, monkeypatch):
    monkeypatch.setattr(interpolants, "STACK_VALUES", budget)  # 1: never stacked
    sol = _run(method)
    rng = np.random.default_rng(3)
    tt = np.sort(rng.uniform(0.0, 0.7, 400))
    rows = rng.integers(0, 3, 400)
    cols = rng.permutation(400)
    view = interpolants.Pairs(sol.sol, tt)
    want = sol.sol(tt)[rows, cols]
    assert np.allclose(view[rows, cols], want, rtol=1e-13, atol=1e-15)
    assert np.array_equal(view[:, cols], sol.sol(tt[cols]))


def test_rows_of_a_run_restarted_at_breakpoints():
    pieces = []
    y0 = [1.0, 0.0, -0.5]
    for a, b in ((0.0, 0.2), (0.2, 0.45), (0.45, 0.7)):
        p = solve_ivp(lambda t, y: [y[1], -400 * y[0], -y[2]], (a, b), y0, dense_output=True)
        pieces.append(p)
        y0 = p.y[:, -1]
    joined = solve._joined(pieces)
    tt = np.linspace(0.0, 0.7, 301)
    rows = np.arange(301) % 3
    cols = np.arange(301)
    assert np.allclose(
        interpolants.Pairs(joined.sol, tt)[rows, cols], joined.sol(tt)[rows, cols], rtol=1e-13
    )
