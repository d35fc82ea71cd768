"""Chains of zero-mass nodes that mix springs and dampers reduce (issue 10, "Two massless
joints reduce"): a floating group of first-order nodes gets a mixed first-order and algebraic
reduction, checked against hand-written reductions and an independent tiny-mass model."""

import numpy as np
import pytest
import scipy.linalg
from random_networks import Spec, reference
from scipy.integrate import solve_ivp

import netsim

M, K1, C, K2, V0 = 873.0, 1.0e6, 2.0e4, 5.0e5, 10.0


def example() -> netsim.Network:
    """mass -k1- j1 -c- j2 -k2- wall (spring, joint, damper, joint, spring)."""
    return (
        netsim.Network("two-joints")
        .mass("car", M, v0=V0)
        .node("j1")
        .node("j2")
        .fixed("wall")
        .spring("k1", "car", "j1", K1)
        .damper("c", "j1", "j2", C)
        .spring("k2", "j2", "wall", K2)
    )


def hand_reduction(t: np.ndarray) -> dict[str, np.ndarray]:
    """The example reduced by hand.

    Balances (forces on each joint, +x): j1: k1 (x - x1) - c (x1' - x2') = 0 and
    j2: c (x1' - x2') - k2 x2 = 0.  Their sum holds no rate: k1 (x - x1) = k2 x2.  With the
    damper's deflection e = x1 - x2, x2 = k1 (x - e) / (k1 + k2) and both springs carry
    K (x - e), K = k1 k2 / (k1 + k2) (springs in series).  So the state is s = (x, v, e):
    x' = v, m v' = -K (x - e), c e' = K (x - e): a Maxwell element of K and c, solved here by
    the matrix exponential.  Every joint quantity follows: x2 = K (x - e) / k2, x1 = x2 + e,
    and their velocities from v and e'.
    """
    K = K1 * K2 / (K1 + K2)
    A = np.array([[0.0, 1.0, 0.0], [-K / M, 0.0, K / M], [K / C, 0.0, -K / C]])
    S = np.column_stack([scipy.linalg.expm(A * tk) @ [0.0, V0, 0.0] for tk in t])
    x, v, e = S
    e_rate = K / C * (x - e)
    x2 = K * (x - e) / K2
    v2 = K * (v - e_rate) / K2
    return {
        "car.x": x,
        "car.v": v,
        "car.a": -K / M * (x - e),
        "j1.x": x2 + e,
        "j2.x": x2,
        "j1.v": v2 + e_rate,
        "j2.v": v2,
        "c.f": C * e_rate,
        "k1.f": K * (x - e),
    }


PERIOD = 2 * np.pi / np.sqrt(K1 * K2 / (K1 + K2) / M)


@pytest.mark.parametrize("method, tol", [("auto", {}), ("LSODA", {"rtol": 1e-12, "atol": 1e-15})])
def test_two_massless_joints_reduce_and_match_the_hand_reduction(method, tol):
    t_end = 3 * PERIOD
    res = netsim.simulate(example(), t_end, dt=t_end / 600, method=method, **tol)
    assert res.info["method"] == ("exact" if method == "auto" else "LSODA")
    ref = hand_reduction(res.t)
    for key, want in ref.items():
        scale = np.max(np.abs(want))
        assert np.max(np.abs(res[key] - want)) <= 1e-9 * scale, key
    assert res.energy_balance_error < 1e-9


def test_the_layout_of_a_floating_group():
    """One first-order state for two first-order nodes: j2's position relative to j1 (the
    group's root, its first node), whose position is algebraic."""
    ode = netsim.reduce(netsim.assemble(example()))
    names = ode.dae.node_names
    assert [names[i] for i in ode.roles.first_order] == ["j1", "j2"]
    assert [names[i] for i in ode.roles.roots] == ["j1"]
    assert ode.layout.n_first_order == 1 and ode.layout.size == 2 + 1 + 2
    y = ode.y0.copy()
    y[ode.layout.x_Z1] = 0.01  # x_j2 - x_j1 = 1 cm, the car at rest at 0
    x = ode.complete(np.zeros(1), y[:, None])[0][:, 0]
    assert x[names.index("j2")] - x[names.index("j1")] == pytest.approx(0.01, rel=1e-12)
    # the sum of the joints' balances: k1 (x - x1) = k2 x2
    assert K1 * (0 - x[names.index("j1")]) == pytest.approx(K2 * x[names.index("j2")])


def _random_chain(rng) -> Spec:
    """A mass on a chain of 2-4 zero-mass joints to the wall, now and then a second mass on
    the chain; each link a spring, a damper or both, one damper alone between two joints."""
    n_joints = int(rng.integers(2, 5))
    kinds = list(rng.choice(["spring", "damper", "both"], size=n_joints + 1))
    kinds[int(rng.integers(1, n_joints))] = "damper"  # between two joints
    kinds[0 if kinds[0] == "damper" else -1] = "spring"  # something holds the chain's position
    masses, v0 = [float(rng.uniform(200, 1500))], [V0]
    if rng.random() < 0.5:
        masses.append(float(rng.uniform(5, 50)))
        v0.append(0.0)
    # node indices of random_networks.Spec: masses first, then joints; -1 is the wall
    chain = [0] + [len(masses) + i for i in range(n_joints)] + [-1]
    if len(masses) == 2:
        chain.insert(int(rng.integers(2, n_joints + 1)), 1)
        kinds.insert(int(rng.integers(1, n_joints + 1)), "spring")
    elements = []
    for k, kind in enumerate(kinds):
        for part in ["spring", "damper"] if kind == "both" else [kind]:
            value = 10 ** rng.uniform(4.5, 6) if part == "spring" else 10 ** rng.uniform(2.5, 4)
            elements.append((part, chain[k], chain[k + 1], float(value)))
    return Spec(masses, v0, n_joints, elements)


@pytest.mark.parametrize("seed", range(6))
def test_random_mixed_chains_match_an_independent_elimination(seed):
    """Against random_networks.reference: the test suite's own elimination (an SVD of the
    joints' damping matrix splits off the position constraints) and expm."""
    spec = _random_chain(np.random.default_rng(seed))
    t = np.linspace(0.0, 0.2, 101)
    res = netsim.simulate(spec.network(), t[-1], t_eval=t)
    ref = reference(spec, t)
    assert ref is not None
    X, V = ref[0], ref[1]
    scale, speed = np.max(np.abs(X)), np.max(np.abs(V))
    damped = {i for kind, a, b, _ in spec.elements if kind == "damper" for i in (a, b)}
    for i, name in enumerate(spec.names()):
        assert np.max(np.abs(res[f"{name}.x"] - X[i])) <= 1e-9 * scale, (name, spec)
        if i < len(spec.masses) or i in damped:  # the reference's velocities
            assert np.max(np.abs(res[f"{name}.v"] - V[i])) <= 1e-6 * speed, (name, spec)
    assert res.energy_balance_error < 1e-9


def _gap_force(x, v, k=3e5, c=2e3, gap=0.05):
    """The elastic-gap law (see its docstring) between the car (from) and the wall."""
    p = x - gap
    f_c = k * np.maximum(p, 0.0)
    return f_c + np.clip(c * v, -f_c, f_c)


def test_a_floating_group_next_to_a_nonlinear_element():
    """The example with an elastic gap from the car to the wall: the zero-mass balances stay
    linear, the network is not (Newton's path).  Reference: the hand reduction above with the
    gap's force on the car, by solve_ivp at tight tolerances."""
    net = example().add("gap", "elastic-gap", "car", "wall", k=3e5, c=2e3, gap=0.05)
    t = np.linspace(0.0, 0.3, 301)
    res = netsim.simulate(net, t[-1], t_eval=t)
    K = K1 * K2 / (K1 + K2)

    def f(_, s):
        x, v, e = s
        return [v, (-K * (x - e) - _gap_force(x, v)) / M, K / C * (x - e)]

    ref = solve_ivp(f, (0, t[-1]), [0.0, V0, 0.0], t_eval=t, rtol=1e-12, atol=1e-15)
    x, e = ref.y[0], ref.y[2]
    scale = np.max(np.abs(x))
    assert np.max(np.abs(res["car.x"] - x)) <= 1e-7 * scale
    assert np.max(np.abs(res["j2.x"] - K * (x - e) / K2)) <= 1e-7 * scale
    assert np.max(np.abs(res["j1.x"] - res["j2.x"] - e)) <= 1e-7 * scale
    assert res.energy_balance_error < 1e-6


def test_initial_values_of_a_floating_group_are_checked():
    """The group's common position follows from its balances: a given x0 that contradicts
    them is refused, one that agrees is accepted; likewise a member's v0."""
    base = example()
    base.nodes["j1"].x0 = 0.02  # the springs would be loaded with the car at rest at 0
    with pytest.raises(netsim.ReductionError, match="'j1': x0 = 0.02 m is inconsistent"):
        netsim.reduce(netsim.assemble(base))
    ok = example()
    ok.nodes["j2"].x0 = 0.0
    # springs unloaded, so the damper is too: the joints move together, and k1 (v - v_j) =
    # k2 v_j (the rate of the sum of their balances)
    ok.nodes["j2"].v0 = K1 * V0 / (K1 + K2)
    netsim.reduce(netsim.assemble(ok))
    bad = example()
    bad.nodes["j2"].v0 = 3.0
    with pytest.raises(netsim.ReductionError, match="'j2': v0 = 3 m/s is inconsistent"):
        netsim.reduce(netsim.assemble(bad))
