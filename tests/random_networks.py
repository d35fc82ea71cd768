"""Random linear networks for property tests, and an independent reference solution.

The reference does not use netsim's reduction: it writes the network's matrices from the
element list (M, C, K over all nodes), eliminates the zero-mass nodes itself with dense linear
algebra, and evaluates ``expm(A t) s0`` at every requested instant with scipy.linalg.expm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from hypothesis import strategies as st

import netsim


@dataclass
class Spec:
    masses: list[float]  # kg; nodes m0..
    v0: list[float]  # m/s of the masses
    n_zero: int  # zero-mass nodes z0..
    elements: list[tuple[str, int, int, float]]  # (kind, node a, node b, value); -1 is the wall

    def names(self) -> list[str]:
        return [f"m{i}" for i in range(len(self.masses))] + [f"z{i}" for i in range(self.n_zero)]

    def network(self) -> netsim.Network:
        net = netsim.Network("random")
        for i, (m, v) in enumerate(zip(self.masses, self.v0)):
            net.mass(f"m{i}", m, v0=v)
        for i in range(self.n_zero):
            net.node(f"z{i}")
        net.fixed("wall")
        names = [*self.names(), "wall"]
        for k, (kind, a, b, value) in enumerate(self.elements):
            getattr(net, kind)(f"e{k}", names[a], names[b], value)
        return net


@st.composite
def specs(draw, mass=(0.1, 2000.0), spring=(1e2, 1e7), damper=(1.0, 1e5), max_masses=8):
    """1..max_masses masses, 0..4 zero-mass nodes, springs and dampers on random pairs (trees,
    cycles, parallel elements), every node and the wall (index -1) reachable."""

    def log_uniform(lo, hi):
        return 10 ** draw(st.floats(np.log10(lo), np.log10(hi)))

    n_mass = draw(st.integers(1, max_masses))
    n_zero = draw(st.integers(0, 4))
    n = n_mass + n_zero
    masses = [log_uniform(*mass) for _ in range(n_mass)]
    # speeds of crash tests (0.01 to 20 m/s either way) or at rest: not the round-off range,
    # where a time-stepper's absolute tolerance, not the network, sets the error
    speed = st.one_of(st.just(0.0), st.floats(0.01, 20.0), st.floats(-20.0, -0.01))
    v0 = [draw(speed) for _ in range(n_mass)]
    elements = []

    def element(a, b):
        kind = draw(st.sampled_from(["spring", "damper"]))
        value = log_uniform(*(spring if kind == "spring" else damper))
        elements.append((kind, a, b, value))

    # a random tree through the wall, then extra elements (cycles, parallels)
    order = draw(st.permutations(list(range(n))))
    for k, node in enumerate(order):
        parent = -1 if k == 0 else draw(st.sampled_from([-1, *order[:k]]))
        element(node, parent)
    for _ in range(draw(st.integers(0, n + 2))):
        a = draw(st.integers(-1, n - 1))
        b = draw(st.sampled_from([i for i in range(-1, n) if i != a]))
        element(a, b)
    return Spec(masses, v0, n_zero, elements)


def matrices(spec: Spec):
    """M (diagonal), C, K over the free nodes (the wall eliminated: it is fixed at 0)."""
    n = len(spec.masses) + spec.n_zero
    C, K = np.zeros((n, n)), np.zeros((n, n))
    for kind, a, b, value in spec.elements:
        A = C if kind == "damper" else K
        for i, j, s in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
            if i >= 0 and j >= 0:
                A[i, j] += s * value
    M = np.diag(np.concatenate([spec.masses, np.zeros(spec.n_zero)]))
    return M, C, K


def reference(spec: Spec, times: np.ndarray):
    """Positions (n_free, len(times)) and velocities of every free node, and the energy
    dissipated by then (E0 - kinetic - stored), by the test's own elimination and expm.
    None when the zero-mass balances are singular (netsim must refuse those)."""
    M, C, K = matrices(spec)
    nm = len(spec.masses)
    n = M.shape[0]
    m_idx = np.arange(nm)
    z_idx = np.arange(nm, n)
    damped = z_idx[np.abs(C[np.ix_(z_idx, np.arange(n))]).sum(axis=1) > 0]
    alg = z_idx[np.abs(C[np.ix_(z_idx, np.arange(n))]).sum(axis=1) == 0]
    # algebraic nodes: K_aa x_a + K_a,rest x_rest = 0
    rest = np.concatenate([m_idx, damped])
    if len(alg):
        Kaa = K[np.ix_(alg, alg)]
        if np.linalg.cond(Kaa) > 1e12:
            return None
        Xa = -np.linalg.solve(Kaa, K[np.ix_(alg, rest)])  # x_alg = Xa x_rest
    else:
        Xa = np.zeros((0, len(rest)))
    # positions of all nodes from x_rest
    P = np.zeros((n, len(rest)))
    P[rest, np.arange(len(rest))] = 1.0
    P[alg] = Xa
    Keff = K @ P  # forces from x_rest (rows: all nodes)
    nd = len(damped)
    # damped zero-mass nodes: C_d,m v_m + C_dd v_d + Keff_d x_rest = 0
    Cdd = C[np.ix_(damped, damped)]
    if nd and np.linalg.cond(Cdd) > 1e12:
        return None
    # state s = [x_m, x_d, v_m]
    ns = 2 * nm + nd
    A = np.zeros((ns, ns))
    # v_d = -Cdd^-1 (C_dm v_m + Keff_d x_rest)
    if nd:
        Vd_x = -np.linalg.solve(Cdd, Keff[damped])
        Vd_v = -np.linalg.solve(Cdd, C[np.ix_(damped, m_idx)])
    else:
        Vd_x, Vd_v = np.zeros((0, nm + nd)), np.zeros((0, nm))
    A[:nm, nm + nd :] = np.eye(nm)  # x_m' = v_m
    A[nm : nm + nd, : nm + nd] = Vd_x
    A[nm : nm + nd, nm + nd :] = Vd_v
    # M a_m = -(Keff_m x_rest + C_mm v_m + C_md v_d)
    Cmd = C[np.ix_(m_idx, damped)]
    Fx = -(Keff[m_idx] + Cmd @ Vd_x)
    Fv = -(C[np.ix_(m_idx, m_idx)] + Cmd @ Vd_v)
    minv = 1.0 / np.diag(M)[m_idx]
    A[nm + nd :, : nm + nd] = minv[:, None] * Fx
    A[nm + nd :, nm + nd :] = minv[:, None] * Fv
    s0 = np.concatenate([np.zeros(nm + nd), spec.v0])
    S = np.column_stack([scipy.linalg.expm(A * t) @ s0 for t in times])
    X = P @ S[: nm + nd]
    V = np.zeros_like(X)
    V[m_idx] = S[nm + nd :]
    if nd:
        V[damped] = Vd_x @ S[: nm + nd] + Vd_v @ S[nm + nd :]
    masses = np.asarray(spec.masses)
    kinetic = 0.5 * np.sum(masses[:, None] * V[m_idx] ** 2, axis=0)
    stored = 0.5 * np.sum(X * (K @ X), axis=0)
    e0 = 0.5 * np.sum(masses * np.asarray(spec.v0) ** 2)
    return X, V, e0 - kinetic - stored, e0
