"""Exact solution of linear time-invariant networks: state space, modes, matrix exponential.

A network whose elements are all linear, time-invariant and without internal states reduces to
``s' = J s + b`` for its motion states ``s``.  With ``w = [s, 1]`` that is ``w' = Jh w``, so
``w(t + h) = expm(Jh h) w(t)`` exactly, whatever the stiffness: ``Jh`` has the network's own
eigenvalues (and a zero), all with Re <= 0 for a passive network, so its exponential cannot
overflow, and a fast decay is simply a small number.

Every node's position is an affine map of the state, ``x = Cx w`` (the zero-mass balances are
linear), so velocities and accelerations are exact too: ``v = Cx Jh w``, ``a = Cx Jh^2 w``.

The energy quadratures (dissipated power and power of sources, quadratic forms ``w^T Q w``)
are integrated step by step with 6-point Gauss-Legendre rules on the exact flow.  The grid is
fine enough that every live mode turns by at most ``KAPPA`` radians a step, where the rule is
exact to round-off; the same samples, with the step's ends, carry an interpolating polynomial
of every event function that is exact to round-off too, so that events are located on the
exact flow at the cost of polynomial evaluations.  A fast mode is followed only while it is
alive (above ``TINY`` of its scale): after that the grid coarsens.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from netsim.errors import NetsimError
from netsim.reduce import ReducedODE

KAPPA = 0.2  # |lambda| h of the fastest live mode: 31 samples a period of an oscillation
TINY = 1e-16  # a mode below this fraction of its scale is dead: nothing can see it
MIN_STEPS = 2000  # at least this many steps over a run (output resolution of crossings)
MAX_POINTS = 500_000  # grid points; beyond, the run is refused (each event samples 8 a step)
GAP_RTOL = 1e-9  # steps equal to this are one step (uniform grids differ by round-off only)

_x, _w = np.polynomial.legendre.leggauss(6)
GL_NODES, GL_WEIGHTS = (_x + 1) / 2, _w / 2  # on [0, 1]
# Sample points of a step, in [0, 1]: its start, the Gauss nodes, its end.
NODES = np.concatenate([[0.0], GL_NODES, [1.0]])
_d = NODES[:, None] - NODES[None, :]
np.fill_diagonal(_d, 1.0)
BARY = 1.0 / np.prod(_d, axis=1)  # barycentric weights of polynomial interpolation on NODES


def is_lti(ode: ReducedODE) -> bool:
    """True when ``ode`` is linear, time-invariant (no prescribed motion, no source varying in
    time) and has no internal element states."""
    dae = ode.dae
    return (
        ode.linear
        and ode.nz == 0
        and not dae.prescribed
        and all(g.time_invariant for g in dae.groups)
    )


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


@dataclass
class LinearSystem:
    """``w' = Jh w`` with ``w = [s, 1]``; node positions ``Cx w`` [m].

    The powers (dissipated, and of sources) [W] are quadratic forms ``q^T P q`` of the node
    quantities ``q = G w = [x, v, 1]`` (free nodes), not of the state: node velocities are
    physical values of one scale, while a state's unit vector can mean a velocity of 1e8 m/s
    in a stiff mode, whose square would drown the form's small entries in round-off.
    """

    Jh: np.ndarray
    Cx: np.ndarray  # (n_nodes, n + 1)
    G: np.ndarray  # (2 n_free + 1, n + 1)
    Pd: np.ndarray  # dissipated power form on q
    Ps: np.ndarray  # power of sources form on q

    @property
    def Cv(self) -> np.ndarray:
        return self.Cx @ self.Jh

    @property
    def Ca(self) -> np.ndarray:
        return self.Cx @ self.Jh @ self.Jh

    def powers(self, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dissipated power, power of sources) [W] at states W (columns)."""
        q = self.G @ W
        return np.sum(q * (self.Pd @ q), axis=0), np.sum(q * (self.Ps @ q), axis=0)


def linear_system(ode: ReducedODE) -> LinearSystem:
    """The exact affine maps of an LTI network (see the module docstring)."""
    n = ode.n_motion
    J, b = state_space(ode)
    Jh = np.zeros((n + 1, n + 1))
    Jh[:n, :n] = J
    Jh[:n, n] = b
    # Columns: the state unit vectors, then the zero state (the affine part).
    Y = np.zeros((len(ode.y0), n + 1))
    Y[:n, :n] = np.eye(n)
    x = ode.complete(np.zeros(n + 1), Y)[0]
    Cx = x - x[:, n : n + 1]
    Cx[:, n] = x[:, n]
    free = np.flatnonzero(~ode.dae.fixed)
    G = np.vstack([Cx[free], (Cx @ Jh)[free], np.eye(n + 1)[n]])
    Pd, Ps = _power_forms(ode, free)
    return LinearSystem(Jh, Cx, G, Pd, Ps)


def _power_forms(ode: ReducedODE, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """P with p(q) = q^T P q for q = [x_free, v_free, 1], by polarisation: p at 0, +-e_i and
    e_i + e_j (exact: p is quadratic).  An element's power depends on its own nodes only, so
    only pairs of variables of nodes that share an element are probed."""
    dae = ode.dae
    nf = len(free)
    m = 2 * nf
    slot = np.full(dae.n_nodes, -1)
    slot[free] = np.arange(nf)
    pairs = set()
    for g in dae.groups:
        for nodes in g.nodes:
            own = [int(slot[i]) for i in nodes if slot[i] >= 0]
            var = own + [k + nf for k in own]
            pairs.update((a, b) for a in var for b in var if a < b)
    iu, ju = (
        (np.array(c, dtype=np.int64) for c in zip(*sorted(pairs)))
        if pairs
        else (
            np.zeros(0, dtype=np.int64),
            np.zeros(0, dtype=np.int64),
        )
    )
    eye = np.eye(m)
    Q = np.hstack([np.zeros((m, 1)), eye, -eye, eye[:, iu] + eye[:, ju]])
    k = Q.shape[1]
    x = np.repeat(dae.x0[:, None], k, axis=1)
    v = np.zeros((dae.n_nodes, k))
    x[free], v[free] = Q[:nf], Q[nf:]
    forms = []
    for p in dae.powers(x, v, np.zeros((0, k)), np.zeros(k)):
        p = np.asarray(p, dtype=float) * np.ones(k)
        p0, pp, pm, pij = p[0], p[1 : m + 1], p[m + 1 : 2 * m + 1], p[2 * m + 1 :]
        P = np.zeros((m + 1, m + 1))
        P[np.arange(m), np.arange(m)] = (pp + pm) / 2 - p0
        P[:m, m] = P[m, :m] = (pp - pm) / 4
        P[m, m] = p0
        a_ij = (pij - pp[iu] - pp[ju] + p0) / 2
        P[iu, ju] = P[ju, iu] = a_ij
        forms.append(P)
    return forms[0], forms[1]


def step_limits(Jh: np.ndarray, w0: np.ndarray, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """(times, steps): from ``times[i]`` on, steps of at most ``steps[i]`` [s] resolve every
    mode still alive.  A mode's amplitude in w, w' and w'' is bounded from its eigenvector and
    the initial state; it dies when that falls below TINY of the component's scale."""
    base = t_end / MIN_STEPS
    lam, V = np.linalg.eig(Jh)
    rate = np.abs(lam)
    try:
        cond = np.linalg.cond(V)
        alpha = np.linalg.solve(V, w0.astype(complex)) if cond < 1e12 else None
    except np.linalg.LinAlgError:
        alpha = None
    if alpha is None:  # defective beyond repair: follow every mode over the whole run
        death = np.where(rate > 0, np.inf, 0.0)
    else:
        amp = np.abs(V) * np.abs(alpha)[None, :]  # (component, mode)
        ratio = np.zeros(len(lam))
        for p in range(3):  # positions, velocities, accelerations alike
            ap = amp * rate[None, :] ** p
            scale = ap.sum(axis=1, keepdims=True) + 1e-300
            ratio = np.maximum(ratio, (ap / (TINY * scale)).max(axis=0))
        decay = -lam.real
        with np.errstate(divide="ignore"):
            death = np.where(
                ratio <= 1.0,
                0.0,
                np.where(
                    decay > 0, np.log(np.maximum(ratio, 1.0)) / np.maximum(decay, 1e-300), np.inf
                ),
            )
    cuts = np.unique(np.concatenate([[0.0], death[(death > 0) & (death < t_end)]]))
    steps = np.array(
        [min(base, KAPPA / max(rate[death > t].max(initial=0.0), 1e-300)) for t in cuts]
    )
    return cuts, steps


class TooManySteps(NetsimError):
    """The exact flow over the requested span would need more than ``MAX_POINTS`` steps."""


class ExactFlow:
    """The exact flow of an LTI network on a grid through the requested output times.

    ``t`` (grid, s), ``W`` (states ``w`` as columns), ``E`` (dissipated energy and work of
    sources [J], rows) at every grid time; ``samples(C)`` the values of linear functionals at
    the step ends and Gauss nodes of every step, for event location.
    """

    def __init__(
        self,
        ls: LinearSystem,
        w0: np.ndarray,
        t_end: float,
        outputs: np.ndarray,
        max_points: int = MAX_POINTS,
    ):
        self.ls = ls
        cuts, steps = step_limits(ls.Jh, w0, t_end)
        marks = np.unique(np.concatenate([outputs, cuts, [0.0, t_end]]))
        gaps = np.diff(marks)
        limit = steps[np.searchsorted(cuts, marks[:-1], side="right") - 1]
        q = np.maximum(1, np.ceil(gaps / limit * (1 - 1e-12))).astype(np.int64)
        total = int(q.sum()) + 1
        if total > max_points:
            fast = np.abs(np.linalg.eigvals(ls.Jh)).max()
            raise TooManySteps(
                f"the exact solution would need {total:,} steps (a mode of {fast:.3g} rad/s "
                f"stays alive over {t_end:g} s); shorten t_end, or choose a time-stepping "
                "method (--method LSODA)"
            )
        sub = np.repeat(gaps / q, q)  # every step's length
        self.t = np.concatenate([[0.0], marks[0] + np.cumsum(sub)])
        # put the marks (outputs) back bit for bit: cumulative sums drift by round-off
        ends = np.cumsum(q)
        self.t[ends] = marks[1:]
        self.h, self.group = _group_steps(sub)
        self._props = [self._propagators(h) for h in self.h]
        self.W = self._propagate(w0)
        self.E = self._energies()

    def _propagators(self, h: float) -> np.ndarray:
        """expm(Jh h tau) at the sample points tau of NODES (8, n+1, n+1)."""
        return np.stack([scipy.linalg.expm(self.ls.Jh * (h * tau)) for tau in NODES])

    def _propagate(self, w0: np.ndarray) -> np.ndarray:
        W = np.empty((len(w0), len(self.t)))
        W[:, 0] = w0
        # runs of equal steps: a block of B steps is one stacked product with Phi^1..Phi^B
        change = np.flatnonzero(np.diff(self.group)) + 1
        starts = np.concatenate([[0], change])
        stops = np.concatenate([change, [len(self.group)]])
        powers: dict[int, np.ndarray] = {}
        for lo, hi in zip(starts, stops):
            g = int(self.group[lo])
            if g not in powers:
                powers[g] = _powers(self._props[g][-1], 32)
            P = powers[g]
            k = lo
            while k < hi:
                m = min(len(P), hi - k)
                W[:, k + 1 : k + 1 + m] = (P[:m] @ W[:, k]).T
                k += m
        return W

    def step_values(self, C: np.ndarray) -> np.ndarray:
        """Functionals ``C w`` (rows of C) at the 8 sample points of every step: (r, steps, 8)."""
        r = C.shape[0]
        out = np.empty((r, len(self.group), len(NODES)))
        for g, props in enumerate(self._props):
            sel = np.flatnonzero(self.group == g)
            CP = np.einsum("ri,jik->rjk", C, props).reshape(r * len(NODES), -1)
            vals = (CP @ self.W[:, sel]).reshape(r, len(NODES), len(sel))
            out[:, sel, :] = vals.transpose(0, 2, 1)
        return out

    def _energies(self) -> np.ndarray:
        inc = np.zeros((2, len(self.group)))
        for g, props in enumerate(self._props):
            sel = np.flatnonzero(self.group == g)
            Ws = self.W[:, sel]
            for j, wt in enumerate(GL_WEIGHTS):
                pd, ps = self.ls.powers(props[j + 1] @ Ws)
                inc[:, sel] += (wt * self.h[g]) * np.vstack([pd, ps])
        return np.hstack([np.zeros((2, 1)), np.cumsum(inc, axis=1)])

    def at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W, E) at arbitrary times in the run: exact, from the grid point at or below."""
        times = np.asarray(times, dtype=float)
        k = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, len(self.t) - 1)
        W = self.W[:, k].copy()
        E = self.E[:, k].copy()
        for j in np.flatnonzero(times != self.t[k]):
            tau = times[j] - self.t[k[j]]
            w = self.W[:, k[j]]
            W[:, j] = scipy.linalg.expm(self.ls.Jh * tau) @ w
            E[:, j] += _energy_over(self.ls, w, tau)
        return W, E


def _energy_over(ls: LinearSystem, w: np.ndarray, tau: float) -> np.ndarray:
    """Both energy quadratures over [0, tau] from state w (tau within one grid step)."""
    out = np.zeros(2)
    for c, wt in zip(GL_NODES, GL_WEIGHTS):
        y = scipy.linalg.expm(ls.Jh * (c * tau)) @ w
        out += wt * tau * np.concatenate(ls.powers(y[:, None]))
    return out


def _powers(P: np.ndarray, count: int) -> np.ndarray:
    out = np.empty((count,) + P.shape)
    out[0] = P
    for j in range(1, count):
        out[j] = P @ out[j - 1]
    return out


def _group_steps(sub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct step lengths (equal to GAP_RTOL counts as equal) and each step's group."""
    order = np.argsort(sub, kind="stable")
    s = sub[order]
    new = np.concatenate([[True], s[1:] > s[:-1] * (1 + GAP_RTOL)])
    ids = np.cumsum(new) - 1
    group = np.empty(len(sub), dtype=np.int64)
    group[order] = ids
    h = np.bincount(ids, weights=s) / np.bincount(ids) if len(s) else s
    return h, group
