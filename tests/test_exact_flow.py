"""The exact path's propagation (issue 11): runs of equal steps filled by doubling, not step by
step, and still the exact flow at every requested instant.

The reference is independent of netsim's reduction and solver: ``random_networks.reference``
eliminates the zero-mass nodes itself and applies scipy.linalg.expm at each instant alone.
The output grids are random: a dt that does not divide t_end, non-uniform t_eval, and
t_eval whose gaps differ by round-off to a millionth (steps that the exact path takes as one
length, and must still land on exactly).
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from random_networks import reference, specs

import netsim
from netsim.linear import modes

TOL = 1e-11  # of the run's largest displacement (velocity: of the largest speed)
# ... and the round-off of a flow grows with the phase it turns: that of the fastest mode over
# the run, |lambda| t_end (the exponentials of Jh t are exact to round-off of Jh t itself)
PHASE_TOL = 1e-13


@st.composite
def grids(draw):
    """(t_end, dt, t_eval): a random run length with a random dt, a random non-uniform
    t_eval, or a t_eval of nearly equal gaps (relative jitter 1e-14 to 1e-6)."""
    t_end = 10 ** draw(st.floats(-2.5, np.log10(0.3)))
    kind = draw(st.sampled_from(["dt", "random", "jittered"]))
    if kind == "dt":
        return t_end, t_end / draw(st.floats(3.0, 3000.0)), None
    if kind == "random":
        pts = draw(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=40))
        return t_end, None, sorted({p * t_end for p in pts})
    n = draw(st.integers(2, 3000))
    jitter = 10 ** draw(st.floats(-14.0, -6.0))
    seed = draw(st.integers(0, 2**32 - 1))
    gaps = 1 + jitter * np.random.default_rng(seed).uniform(-1, 1, n)
    t = np.concatenate([[0.0], np.cumsum(gaps)])
    return t_end, None, t / t[-1] * t_end


def check_against_reference(spec, res, tol=TOL):
    ode = netsim.reduce(netsim.assemble(spec.network()))
    turned = np.abs(modes(ode)[0]).max(initial=0.0) * res.t[-1]  # radians of the fastest
    tol = max(tol, PHASE_TOL * turned)
    ref = reference(spec, res.t)
    assert ref is not None
    X, V = ref[0], ref[1]
    x_scale = max(np.max(np.abs(X)), 1e-300)
    v_scale = max(np.max(np.abs(V)), 1e-300)
    for i, name in enumerate(spec.names()):
        assert np.max(np.abs(res[f"{name}.x"] - X[i])) <= tol * x_scale, name
        if i < len(spec.masses):  # a mass's velocity is a state
            assert np.max(np.abs(res[f"{name}.v"] - V[i])) <= tol * v_scale, name


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(spec=specs(mass=(1.0, 2000.0), spring=(1e3, 1e6), damper=(1.0, 1e4)), grid=grids())
def test_exact_path_is_expm_at_every_requested_instant(spec, grid):
    t_end, dt, t_eval = grid
    try:
        res = netsim.simulate(spec.network(), t_end, dt=dt, t_eval=t_eval, method="exact")
    except netsim.ReductionError:
        assume(False)
    if t_eval is not None:
        assert np.array_equal(res.t, np.minimum(t_eval, t_end))
    check_against_reference(spec, res)
    assert res.energy_balance_error < 1e-10


def test_steps_that_drift_apart_by_round_off_still_land_on_their_instants():
    """Gaps that grow by 5e-10 of a step each: neighbours are equal to GAP_RTOL, so the exact
    path takes runs of them as one step length, but over 1500 steps they differ by far more.
    Grouping neighbours in a chain put every step in one group of their mean length, and late
    outputs a fraction of a step from where they belong (2e-4 of the crush here)."""
    net = netsim.Network("drift")
    net.mass("car", 1000.0, v0=10.0)
    net.fixed("wall")
    net.spring("k", "car", "wall", 4e5)
    net.damper("c", "car", "wall", 2e3)
    gaps = (1 + 5e-10) ** np.arange(1500)
    t = np.concatenate([[0.0], np.cumsum(gaps)])
    t_end = 0.2
    res = netsim.simulate(net, t_end, t_eval=t / t[-1] * t_end, method="exact")
    # the damped oscillator from rest at x = 0 with velocity v0 (underdamped: zeta = 0.05)
    m, k, c, v0 = 1000.0, 4e5, 2e3, 10.0
    zeta, wn = c / (2 * np.sqrt(k * m)), np.sqrt(k / m)
    wd = wn * np.sqrt(1 - zeta**2)
    x = v0 / wd * np.exp(-zeta * wn * res.t) * np.sin(wd * res.t)
    assert np.max(np.abs(res["car.x"] - x)) <= TOL * np.max(np.abs(x))


@pytest.mark.parametrize("steps", [1000, 100_000])
def test_doubling_keeps_a_long_undamped_run_exact(steps):
    """A spring-mass oscillating over 50 periods on a grid of many steps: runs of equal steps
    are filled by doubling (log2 of their length products), so the round-off stays that of a
    few products, against the closed form x = v0/w sin(w t)."""
    m, k, v0 = 873.0, 578171.0, 9.86
    w = np.sqrt(k / m)
    t_end = 50 * 2 * np.pi / w
    net = netsim.Network("oscillator")
    net.mass("car", m, v0=v0)
    net.fixed("wall")
    net.spring("k", "car", "wall", k)
    res = netsim.simulate(net, t_end, dt=t_end / steps, method="exact")
    x = v0 / w * np.sin(w * res.t)
    assert np.max(np.abs(res["car.x"] - x)) <= 1e-12 * (v0 / w)
    assert res.energy_balance_error < 1e-12


@pytest.mark.parametrize("budget", [None, 0])
def test_functionals_sampled_by_owner_are_each_one_carried_through_its_step(monkeypatch, budget):
    """flow.samples(C, steps, owner), which carries each functional through the propagators
    once (a 150-mass chain's exact run went from 29 s to 3 s), against the sample of each
    (functional, step) pair computed alone: C[o] (P_j W[:, first]) for every node j; with a
    budget of 0 pairs it goes step by step."""
    from netsim import linear

    if budget is not None:
        monkeypatch.setattr(linear, "OWNED_VALUES", budget)
    net = netsim.Network("chain").fixed("wall")
    for i in range(6):
        net.mass(f"m{i}", 1.0 + i, v0=1.0).spring(f"k{i}", f"m{i}", "wall" if i == 0 else
                                                  f"m{i - 1}", 1e4 * (1 + i))  # fmt: skip
        net.damper(f"c{i}", f"m{i}", "wall" if i == 0 else f"m{i - 1}", 3.0)
    ode = netsim.reduce(netsim.assemble(net))
    ls = linear.linear_system(ode)
    flow = ls.flow(ls.initial(ode.y0[: ode.n_motion]), 0.3, np.array([0.3]))
    st_ = flow.location
    rng = np.random.default_rng(3)
    C = rng.standard_normal((5, flow.W.shape[0]))
    steps = rng.integers(0, len(st_.first), 40)
    owner = rng.integers(0, len(C), 40)
    got = flow.samples(C, steps, owner)
    for k in range(40):
        props = st_.props[st_.kind[steps[k]]]
        w = flow.W[:, st_.first[steps[k]]]
        alone = [C[owner[k]] @ (props[j] @ w) for j in range(len(linear.NODES))]
        assert np.allclose(got[k], alone, rtol=1e-12, atol=1e-12 * np.abs(alone).max()), k
