"""The streamed time-stepper run of linear time-invariant networks (netsim.stepping): no dense
output kept, energies by quadrature, events located block by block.

Checked against references that do not use netsim's solver: the test's own elimination and
scipy.linalg.expm (random_networks.reference), a dense sample of that exact solution for the
largest crush, and the exact path's event lists (matrix exponential and its own root search)
for every node, with blocks of every size down to one step."""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from random_networks import reference, specs

import netsim
from netsim import stepping

PROFILE = dict(
    deadline=None,
    derandomize=os.environ.get("CI") == "true",
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


@settings(max_examples=20, **PROFILE)
@given(
    spec=specs(mass=(1.0, 2000.0), spring=(1e3, 1e5), damper=(1e2, 1e4), max_masses=8, max_zero=2),
    t_end=st.floats(0.01, 0.2),
    n_out=st.integers(1, 30),
    grid=st.sampled_from(["dt", "t_eval", "steps"]),
    method=st.sampled_from(["RK45", "DOP853", "BDF"]),
    tiny_blocks=st.booleans(),
)
def test_streamed_runs_agree_with_the_reference(
    monkeypatch, spec, t_end, n_out, grid, method, tiny_blocks
):
    """Every node's motion at every requested instant (a random dt, a random non-uniform
    t_eval, or the solver's own steps), the energy dissipated, and every node's largest crush
    (at least the largest value of a dense sample of the exact solution, and that solution's
    value at the reported time)."""
    if tiny_blocks:  # one step a block: every crossing and plateau spans block boundaries
        monkeypatch.setattr(stepping, "BLOCK_VALUES", 1)
    net = spec.network()
    names = spec.names()
    rng = np.random.default_rng(n_out)
    dt = t_end / (n_out + 0.37) if grid == "dt" else None
    t_eval = None
    if grid == "t_eval":
        t_eval = np.unique(np.concatenate([[t_end], rng.uniform(0.0, t_end, n_out)]))
    try:
        res = netsim.simulate(
            net,
            t_end,
            dt=dt,
            t_eval=t_eval,
            method=method,
            rtol=1e-10,
            atol=1e-13,
            max_crush_of=names,
        )
    except netsim.ReductionError:
        assume(False)
    if t_eval is not None:
        assert np.array_equal(res.t, t_eval)
    elif grid == "steps":  # the solver's own steps, from the start to the end
        assert res.t[0] == 0.0 and res.t[-1] == t_end and np.all(np.diff(res.t) > 0)
    dense = np.linspace(0.0, t_end, 3001)
    at = np.array([res.max_crush(name)[1] for name in names])
    ref = reference(spec, np.concatenate([res.t, dense, at]))
    assert ref is not None
    k, d = len(res.t), len(dense)
    X, diss, e0 = ref[0], ref[2], ref[3]
    scale = max(np.max(np.abs(X)), 1e-12)
    for i, name in enumerate(names):
        assert np.max(np.abs(res[f"{name}.x"] - X[i, :k])) <= 1e-7 * scale, name
        C, t_c = res.max_crush(name)
        assert C >= np.max(X[i, k : k + d]) - 1e-7 * scale, name  # nothing larger missed
        assert C == pytest.approx(X[i, k + d + i], abs=1e-7 * scale), name
    assert np.max(np.abs(res.energy["dissipated"] - diss[:k])) <= 1e-7 * e0 + 1e-300
    # BDF's global error (order at most 5) is larger: 1.8e-7 on a random network at rtol 1e-10
    assert res.energy_balance_error < (1e-6 if method == "BDF" else 1e-7)
    # every node's velocity and acceleration (zero-mass nodes held by springs alone came out
    # 0 from the maps' own velocities, found in review).  Not DOP853's between its steps: its
    # interpolant (scipy's) is off by up to 1e-5 on a stiff component even at rtol 1e-10, for
    # the motion states themselves (its steps' ends are right), as solve_ivp's t_eval is
    if method == "DOP853" and grid != "steps":
        return
    _, V, A = reference(spec, res.t, motion=True)
    v_scale, a_scale = max(np.max(np.abs(V)), 1e-12), max(np.max(np.abs(A)), 1e-12)
    for i, name in enumerate(names):
        assert np.max(np.abs(res[f"{name}.v"] - V[i])) <= 1e-7 * v_scale, name
        assert np.max(np.abs(res[f"{name}.a"] - A[i])) <= 1e-6 * a_scale, name


def _chain(n: int) -> netsim.Network:
    """n masses in a row, spring and damper between neighbours, the first against a wall and
    the only one moving: the others are at rest until the wave reaches them (their velocities
    start at round-off, which must make no crossings)."""
    net = netsim.Network("chain").fixed("wall")
    for i in range(n):
        net.mass(f"m{i}", 1.0 + 0.1 * i, v0=1.0 if i == 0 else 0.0)
        prev = "wall" if i == 0 else f"m{i - 1}"
        net.spring(f"k{i}", f"m{i}", prev, 1e4 * (1 + 0.05 * i))
        net.damper(f"c{i}", f"m{i}", prev, 2.0)
    return net


@pytest.mark.parametrize("block", [None, 1, 3000])
@pytest.mark.parametrize("method", ["RK45", "DOP853", "BDF"])
def test_every_peak_and_rebound_of_every_node_is_the_exact_paths(monkeypatch, block, method):
    """A chain of 12 masses over 0.4 s (many peaks each): the crush peaks and rebounds of every
    mass equal the exact path's (matrix exponential), one for one, whatever the block size."""
    if block is not None:
        monkeypatch.setattr(stepping, "BLOCK_VALUES", block)
    net = _chain(12)
    ex = netsim.simulate(net, 0.4, dt=1e-3, method="exact")
    st_ = netsim.simulate(net, 0.4, dt=1e-3, method=method, rtol=1e-11, atol=1e-14)
    assert st_.info["method"] == method
    tol = 1e-6 if method == "BDF" else 1e-7  # BDF's global error, at most order 5, is larger
    for i in range(12):
        node = f"m{i}"
        t_ex, x_ex = ex.crush_peaks(node)
        t_st, x_st = st_.crush_peaks(node)
        assert len(t_ex) >= 3 and len(t_st) == len(t_ex), node
        assert np.allclose(t_st, t_ex, atol=1e-8), node
        assert np.allclose(x_st, x_ex, rtol=tol, atol=1e-12), node
        (t_r, v_r), (t_re, v_re) = st_.rebounds[node], ex.rebounds[node]
        assert len(t_r) == len(t_re) and np.allclose(t_r, t_re, atol=tol), node
        assert np.allclose(v_r, v_re, rtol=tol, atol=1e-12), node
        assert st_.max_crush(node) == pytest.approx(ex.max_crush(node), rel=tol)
        assert st_.rebound(node) == pytest.approx(ex.rebound(node), rel=10 * tol)
    assert np.allclose(st_.energy["dissipated"], ex.energy["dissipated"], rtol=1e-8, atol=1e-12)


def test_the_streamed_path_keeps_no_dense_output(monkeypatch):
    """The run never asks solve_ivp (and so never keeps a dense output of every step): the
    steps are taken by scipy's solver class directly, and dropped block by block."""
    import scipy.integrate

    def refuse(*args, **kwargs):
        raise AssertionError("solve_ivp called")

    monkeypatch.setattr(scipy.integrate, "solve_ivp", refuse)
    res = netsim.simulate(_chain(70), 0.05, dt=1e-3, rtol=1e-6, atol=1e-9)
    assert res.info["method"] in stepping.EXPLICIT


@pytest.mark.parametrize("rtol", [1e-7, 1e-9])
def test_dop853_energy_is_as_accurate_as_its_motion(rtol):
    """DOP853's long steps (up to ~3 rad of the mode) and degree-7 interpolant: its powers are
    integrated exactly along the interpolant (Gauss-Legendre, 8 points), so the dissipated
    energy is within the motion's own error of the exact path's, and the run is accepted
    (Boole's rule on the event samples was 100 times worse and had it refused, found in
    review)."""
    net = (
        netsim.Network("osc")
        .mass("m", 1.0, v0=1.0)
        .fixed("g")
        .spring("k", "m", "g", k=1e4)
        .damper("c", "m", "g", c=100.0)
    )
    ref = netsim.simulate(net, 0.5, dt=1e-3, method="exact")
    res = netsim.simulate(net, 0.5, dt=1e-3, method="DOP853", rtol=rtol, atol=1e-12)
    x_err = np.max(np.abs(res["m.x"] - ref["m.x"])) / np.max(np.abs(ref["m.x"]))
    e_err = np.max(np.abs(res.energy["dissipated"] - ref.energy["dissipated"])) / ref.energy_scale
    assert e_err <= max(x_err, 10 * rtol * 1e-2)
    assert res.energy_balance_error < 100 * rtol


@pytest.mark.parametrize("method", ["RK45", "BDF"])
def test_a_run_without_builtin_events_is_the_exact_paths_motion(method):
    """max_crush_of=[]: no crush peak or rebound is located (the stepper raised IndexError on
    a block with no events, found in review); the motion and the energy still agree with the
    exact path."""
    net = _chain(8)
    ex = netsim.simulate(net, 0.2, dt=1e-3, method="exact")
    res = netsim.simulate(net, 0.2, dt=1e-3, method=method, rtol=1e-10, atol=1e-13,
                          max_crush_of=[])  # fmt: skip
    assert res.info["method"] == method and not res.crush and not res.rebounds
    tol = 1e-6 if method == "BDF" else 1e-8
    for i in range(8):
        scale = np.max(np.abs(ex[f"m{i}.x"])) + 1e-12
        assert np.max(np.abs(res[f"m{i}.x"] - ex[f"m{i}.x"])) <= tol * scale, i
    assert np.allclose(res.energy["dissipated"], ex.energy["dissipated"], rtol=tol, atol=1e-12)
    assert res.energy_balance_error < 1e-7


def test_the_finite_check_reads_blocks_and_loose_columns():
    """simulate refuses a result that is not finite: a NaN in a column that is a row of a
    block, in a column of its own, or in a block's row that is no column (ignored)."""
    from netsim.solve import _all_finite

    block = np.ones((3, 5))
    rows = [block[0], block[2]]
    assert _all_finite([np.ones(4), *rows])
    block[1, 2] = np.nan  # a row no column shows
    assert _all_finite([np.ones(4), *rows])
    block[2, 4] = np.inf
    assert not _all_finite([np.ones(4), *rows])
    assert not _all_finite([np.array([1.0, np.nan]), np.ones((2, 2))[0]])


@pytest.mark.parametrize("method", ["RK45", "DOP853", "BDF"])
def test_nodes_held_by_springs_alone_move_as_the_closed_form(method):
    """A mass on two springs in series (k1, k2) to a wall, with a spring hanging free from
    it: x_car = v0/w sin(w t) with w = sqrt(k1 k2 / (k1 + k2) / m); the joint moves k1 / (k1 +
    k2) of the car's motion and the free spring's tip with the car.  Their velocities and
    accelerations came out 0 on the streamed path (found in review)."""
    m, k1, k2, v0 = 10.0, 1e4, 3e4, 2.0
    net = (netsim.Network("series").mass("car", m, v0=v0).fixed("wall").node("j").node("tip")
           .spring("s1", "car", "j", k=k1).spring("s2", "j", "wall", k=k2)
           .spring("s3", "tip", "car", k=5e3))  # fmt: skip
    res = netsim.simulate(net, 0.05, dt=1e-3, method=method, rtol=1e-10, atol=1e-13)
    w = np.sqrt(k1 * k2 / (k1 + k2) / m)
    t = res.t
    car = {"x": v0 / w * np.sin(w * t), "v": v0 * np.cos(w * t), "a": -v0 * w * np.sin(w * t)}
    share = {"car": 1.0, "j": k1 / (k1 + k2), "tip": 1.0}
    for node, f in share.items():
        for q, scale in (("x", v0 / w), ("v", v0), ("a", v0 * w)):
            err = np.max(np.abs(res[f"{node}.{q}"] - f * car[q]))
            assert err <= 1e-7 * scale, (node, q, err)


@pytest.mark.parametrize("block", [None, 1])
@pytest.mark.parametrize("method, rtol", [("RK45", 1e-6), ("DOP853", 1e-6), ("DOP853", 1e-9)])
def test_grazing_peaks_between_two_samples_are_found(monkeypatch, method, rtol, block):
    """The README's 7 kHz network (1 g between 1e6 N/m springs, next to an 873 kg car): the
    tiny mass's velocity dips through 0 and back between two samples of a step (a graze) at
    its first peaks; its acceleration crosses 0 there, and the velocity at that instant has
    the other sign.  Every one of the 71 peaks of the first 10 ms equals the exact path's
    (the samples alone missed up to 23 of them, the first peak among them), with blocks of
    one step too (a graze right after a block's start was skipped, found in review); the
    mass named twice in max_crush_of has its peaks once (they came twice)."""
    if block is not None:
        monkeypatch.setattr(stepping, "BLOCK_VALUES", block)
    net = (netsim.Network("stiff").mass("car", 873.0, v0=9.86).mass("tiny", 1e-3).fixed("pole")
           .spring("k1", "car", "tiny", 1e6).spring("k2", "tiny", "pole", 1e6))  # fmt: skip
    ex = netsim.simulate(net, 0.01, dt=1e-4, method="exact")
    res = netsim.simulate(net, 0.01, dt=1e-4, method=method, rtol=rtol, atol=rtol * 1e-3,
                          max_crush_of=["tiny", "car", "tiny"])  # fmt: skip
    t_ex, x_ex = ex.crush_peaks("tiny")
    t_st, x_st = res.crush_peaks("tiny")
    assert len(t_ex) == 71 and len(t_st) == 71
    assert np.allclose(t_st, t_ex, atol=1e-7)
    assert np.allclose(x_st, x_ex, rtol=0.0, atol=10 * rtol * np.abs(x_ex).max())
    assert res.first_peak("tiny")[1] == pytest.approx(ex.first_peak("tiny")[1], abs=1e-7)
