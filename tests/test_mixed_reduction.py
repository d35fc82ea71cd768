"""Chains of zero-mass nodes that mix springs and dampers reduce (issue 10, "Two massless
joints reduce"): a floating group of first-order nodes gets a mixed first-order and algebraic
reduction, checked against hand-written reductions and an independent tiny-mass model."""

import numpy as np
import pytest
import scipy.linalg
from random_networks import Spec, reference
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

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
    """A mass on a chain of 2-4 zero-mass joints to the wall, each link a spring, a damper or
    both, but a spring at either end and a damper alone between two joints: so the joints that
    dampers join to it float.  Now and then a second mass hangs from a joint by a spring and
    from the wall by a spring and a damper."""
    n_joints = int(rng.integers(2, 5))
    kinds = list(rng.choice(["spring", "damper", "both"], size=n_joints + 1))
    kinds[0] = kinds[-1] = "spring"
    kinds[int(rng.integers(1, n_joints))] = "damper"
    masses, v0 = [float(rng.uniform(200, 1500))], [V0]
    if rng.random() < 0.5:
        masses.append(float(rng.uniform(5, 50)))
        v0.append(0.0)
    # node indices of random_networks.Spec: masses first, then joints; -1 is the wall
    chain = [0] + [len(masses) + i for i in range(n_joints)] + [-1]
    links = list(zip(kinds, chain[:-1], chain[1:]))
    if len(masses) == 2:
        joint = int(rng.choice(chain[1:-1]))
        links += [("spring", 1, joint), ("both", 1, -1)]
    elements = []
    for kind, a, b in links:
        for part in ["spring", "damper"] if kind == "both" else [kind]:
            value = 10 ** rng.uniform(4.5, 6) if part == "spring" else 10 ** rng.uniform(2.5, 4)
            elements.append((part, a, b, float(value)))
    return Spec(masses, v0, n_joints, elements)


@pytest.mark.parametrize("seed", range(6))
def test_random_mixed_chains_match_an_independent_elimination(seed):
    """Against random_networks.reference: the test suite's own elimination (an SVD of the
    joints' damping matrix splits off the position constraints) and expm."""
    spec = _random_chain(np.random.default_rng(seed))
    assert len(netsim.reduce(netsim.assemble(spec.network())).roles.roots) >= 1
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


def test_a_contact_that_closes_onto_the_chain_and_opens_again():
    """car -contact (gap 2 cm)- j1 -c- j2 -k2- wall.  Open, j1 and j2 are a floating group that
    nothing loads: they stay.  Closed, the chain is the example with the contact's k for k1
    (shifted by the gap): the Maxwell form of hand_reduction, from x = gap, v = V0, e = 0.  It
    opens where its force K (x - gap - e) falls through zero; then the car flies off at the
    velocity it has.  Hand-written: expm and a root bracket."""
    kc, gap = 1e6, 0.02
    net = (
        netsim.Network("contact-chain")
        .mass("car", M, v0=V0)
        .node("j1")
        .node("j2")
        .fixed("wall")
        .add("contact", "contact", "car", "j1", k=kc, gap=gap)
        .damper("c", "j1", "j2", C)
        .spring("k2", "j2", "wall", K2)
    )
    res = netsim.simulate(net, 0.2, dt=1e-3)
    assert [tr.new for tr in res.transitions] == ["closed", "open"]
    t_close = gap / V0
    K = kc * K2 / (kc + K2)
    A = np.array([[0.0, 1.0, 0.0], [-K / M, 0.0, K / M], [K / C, 0.0, -K / C]])

    def state(tau):  # (x - gap, v, e) a time tau after the contact closes
        return scipy.linalg.expm(A * tau) @ [0.0, V0, 0.0]

    def force(tau):
        s = state(tau)
        return K * (s[0] - s[2])

    taus = np.linspace(1e-6, 0.2, 2001)
    first = np.flatnonzero(np.array([force(tau) for tau in taus]) < 0)[0]
    tau_open = brentq(force, taus[first - 1], taus[first], xtol=1e-15)
    t_open = t_close + tau_open
    assert res.transitions[0].time == pytest.approx(t_close, rel=1e-9)
    assert res.transitions[1].time == pytest.approx(t_open, rel=1e-9)
    x_o, v_o, _ = state(tau_open)
    after = res.t > t_open
    assert np.allclose(res["car.v"][after], v_o, rtol=0, atol=1e-8 * V0)
    want = x_o + gap + v_o * (res.t[after] - t_open)
    assert np.allclose(res["car.x"][after], want, rtol=0, atol=1e-9)
    during = (res.t > t_close) & (res.t < t_open)
    s = np.column_stack([state(tau) for tau in res.t[during] - t_close])
    assert np.allclose(res["car.x"][during], s[0] + gap, rtol=0, atol=1e-9)
    assert np.allclose(res["j2.x"][during], K * (s[0] - s[2]) / K2, rtol=0, atol=1e-9)
    assert res.energy_balance_error < 1e-9


class _SkyHook(netsim.Element):
    """A damper from its one node to the ground: F = -c v [N] (c = 1e4 N s/m).  Its force
    depends on the node's absolute velocity, unlike any two-node element's."""

    type_name = "test-skyhook"
    ports = ("node",)
    rate_dependent = True

    def node_forces(self, x, v, z, t):
        out = np.zeros_like(x)
        out[self.nodes[:, 0]] = -1e4 * v[self.nodes[:, 0]]
        return out

    def jacobians(self, x, v, z, t):
        jv = np.zeros((self.n_nodes, self.n_nodes))
        jv[self.nodes[:, 0], self.nodes[:, 0]] = -1e4
        return np.zeros_like(jv), jv

    def dissipated_power(self, x, v, z, t):
        return np.sum(1e4 * v[self.nodes[:, 0]] ** 2, axis=0)


def test_a_group_held_by_an_absolute_damper_is_no_floating_group():
    """A one-port damper to the ground on j2 holds the group's common motion: its rate
    Jacobian does not sum to zero over the group, so j1 and j2 stay plain first-order (with a
    regular damping matrix), and the run matches the test's own elimination: the damping
    matrix C of (j1, j2), and (v_j1, v_j2) = C^-1 (the springs' forces on them)."""
    net = example().add("sky", _SkyHook, "j2")
    ode = netsim.reduce(netsim.assemble(net))
    assert len(ode.roles.roots) == 0 and ode.layout.n_first_order == 2
    res = netsim.simulate(net, 0.2, dt=1e-3)
    Cj = np.array([[C, -C], [-C, C + 1e4]])
    # s = (x, v, x1, x2): m v' = -k1 (x - x1); C (x1', x2') = (k1 (x - x1), -k2 x2)
    A = np.zeros((4, 4))
    A[0, 1] = 1.0
    A[1, 0], A[1, 2] = -K1 / M, K1 / M
    F = np.array([[K1, 0.0, -K1, 0.0], [0.0, 0.0, 0.0, -K2]])
    A[2:] = np.linalg.solve(Cj, F)
    S = np.column_stack([scipy.linalg.expm(A * tk) @ [0.0, V0, 0.0, 0.0] for tk in res.t])
    for i, key in enumerate(["car.x", "car.v", "j1.x", "j2.x"]):
        assert np.max(np.abs(res[key] - S[i])) <= 1e-9 * np.max(np.abs(S[i])), key
    assert res.energy_balance_error < 1e-9


def test_a_force_on_a_member_of_a_floating_group_works_at_its_true_velocity():
    """A constant push of 20 kN on j2: its work is F times j2's velocity, which the reduction
    does not carry (j2 holds its position relative to j1).  The time-stepper's energy account,
    which integrates that power along the run, closes, and its motion is the exact path's."""
    net = example().force("push", "j2", 2e4)
    ex = netsim.simulate(net, 0.2, dt=1e-3)
    ls = netsim.simulate(net, 0.2, dt=1e-3, method="LSODA", rtol=1e-11, atol=1e-14)
    assert ex.info["method"] == "exact" and ls.info["method"] == "LSODA"
    assert ls.energy_balance_error < 1e-8
    assert np.max(np.abs(ls.energy["source_work"] - ex.energy["source_work"])) <= 1e-7 * np.max(
        np.abs(ex.energy["source_work"])
    )
    for key in ("car.x", "j1.x", "j2.x", "j2.v"):
        assert np.max(np.abs(ls[key] - ex[key])) <= 1e-7 * np.max(np.abs(ex[key])), key
