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
def specs(
    draw, mass=(0.1, 2000.0), spring=(1e2, 1e7), damper=(1.0, 1e5), max_masses=8, max_zero=4
):
    """1..max_masses masses, 0..max_zero zero-mass nodes, springs and dampers on random pairs
    (trees, cycles, parallel elements), every node and the wall (index -1) reachable."""

    def log_uniform(lo, hi):
        return 10 ** draw(st.floats(np.log10(lo), np.log10(hi)))

    n_mass = draw(st.integers(1, max_masses))
    n_zero = draw(st.integers(0, max_zero))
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


def reference(spec: Spec, times: np.ndarray, motion: bool = False):
    """Positions (n_free, len(times)) and velocities of every free node, and the energy
    dissipated by then (E0 - kinetic - stored), by the test's own elimination and expm.
    None when the zero-mass balances are singular (netsim must refuse those).  With
    ``motion``: (positions, velocities, accelerations) of every free node instead, the
    derivatives of the positions along the reduced system (every zero-mass node's too).

    Damped zero-mass nodes d obey ``C_dd v_d + C_dm v_m + Keff_d x_rest = 0``.  Where C_dd is
    singular (dampers joining only zero-mass nodes), its null space N (from an SVD; C_dd is
    symmetric) splits the balances: ``N^T`` of them hold no velocity (N^T C_dm = 0: no damper
    leads from those combinations to a mass), so they fix the positions ``b`` in
    ``x_d = W a + N b``, and the rest give the rates of ``a`` (W spans the range of C_dd)."""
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
    Cdd = C[np.ix_(damped, damped)]
    Cdm = C[np.ix_(damped, m_idx)]
    U, sv, _ = np.linalg.svd(Cdd) if nd else (np.zeros((0, 0)), np.zeros(0), None)
    rank = int(np.sum(sv > 1e-12 * max(sv.max(initial=0.0), 1e-300)))
    W, N = U[:, :rank], U[:, rank:]
    if nd and np.abs(N.T @ Cdm).max(initial=0.0) > 1e-9 * max(np.abs(Cdm).max(initial=0.0), 1):
        return None  # a velocity constraint on the masses: not a network netsim reduces
    # x_rest = R [x_m, a] + Rb b; the constraints N^T Keff_d x_rest = 0 give b = B [x_m, a]
    na = rank
    R = np.zeros((nm + nd, nm + na))
    R[:nm, :nm] = np.eye(nm)
    R[nm:, nm:] = W
    Rb = np.vstack([np.zeros((nm, nd - rank)), N])
    if nd - rank:
        Kc = N.T @ Keff[damped] @ Rb
        if np.linalg.cond(Kc) > 1e12:
            return None
        B = -np.linalg.solve(Kc, N.T @ Keff[damped] @ R)
    else:
        B = np.zeros((0, nm + na))
    Xr = R + Rb @ B  # x_rest from the reduced positions r = [x_m, a]
    # a' = -(W^T Cdd W)^-1 (W^T Cdm v_m + W^T Keff_d x_rest)
    Cw = W.T @ Cdd @ W
    if na:
        A_x = -np.linalg.solve(Cw, W.T @ Keff[damped] @ Xr)
        A_v = -np.linalg.solve(Cw, W.T @ Cdm)
    else:
        A_x, A_v = np.zeros((0, nm + na)), np.zeros((0, nm))
    # v_d = W a' + N b', b' = B [v_m, a'] (C_dd N = 0 and C_md N = 0: only W a' is damped)
    Bm, Ba = B[:, :nm], B[:, nm:]
    Vd_x = W @ A_x + N @ (Ba @ A_x)
    Vd_v = W @ A_v + N @ (Bm + Ba @ A_v)
    # state s = [x_m, a, v_m]
    ns = 2 * nm + na
    A = np.zeros((ns, ns))
    A[:nm, nm + na :] = np.eye(nm)  # x_m' = v_m
    A[nm : nm + na, : nm + na] = A_x
    A[nm : nm + na, nm + na :] = A_v
    # M a_m = -(Keff_m x_rest + C_mm v_m + C_md v_d)
    Cmd = C[np.ix_(m_idx, damped)]
    Fx = -(Keff[m_idx] @ Xr + Cmd @ Vd_x)
    Fv = -(C[np.ix_(m_idx, m_idx)] + Cmd @ Vd_v)
    minv = 1.0 / np.diag(M)[m_idx]
    A[nm + na :, : nm + na] = minv[:, None] * Fx
    A[nm + na :, nm + na :] = minv[:, None] * Fv
    s0 = np.concatenate([np.zeros(nm + na), spec.v0])
    S = np.column_stack([scipy.linalg.expm(A * t) @ s0 for t in times])
    X = P @ Xr @ S[: nm + na]
    if motion:  # x = P Xr r with r the first nm + na states: v = P Xr r', a = P Xr r''
        rate = A @ S
        return X, P @ Xr @ rate[: nm + na], P @ Xr @ (A @ rate)[: nm + na]
    V = np.zeros_like(X)
    V[m_idx] = S[nm + na :]
    if nd:
        V[damped] = Vd_x @ S[: nm + na] + Vd_v @ S[nm + na :]
    masses = np.asarray(spec.masses)
    kinetic = 0.5 * np.sum(masses[:, None] * V[m_idx] ** 2, axis=0)
    stored = 0.5 * np.sum(X * (K @ X), axis=0)
    e0 = 0.5 * np.sum(masses * np.asarray(spec.v0) ** 2)
    return X, V, e0 - kinetic - stored, e0
