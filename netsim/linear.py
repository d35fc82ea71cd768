"""Exact solution of linear networks: state space, modes, matrix exponential.

A network whose elements are all linear, time-invariant and without internal states reduces to
``s' = J s + b`` for its motion states ``s``.  With ``w = [s, 1]`` that is ``w' = Jh w``, so
``w(t + h) = expm(Jh h) w(t)`` exactly, whatever the stiffness: ``Jh`` has the network's own
eigenvalues (and a zero), all with Re <= 0 for a passive network, so its exponential cannot
overflow, and a fast decay is simply a small number.

Every node's position is an affine map of the state, ``x = Cx w`` (the zero-mass balances are
linear), so velocities and accelerations are exact too: ``v = Cx Jh w``, ``a = Cx Jh^2 w``.

The grid runs through every output time; its steps are filled without a loop over them: a
run of equal steps by doubling (``Phi^(2^j)`` applied to the states known so far, log2 of the
run's length products), each state landing on its grid time to round-off.  The energy
quadratures (dissipated power and power of sources, quadratic forms of the node quantities)
are integrated on every step with 6-point Gauss-Legendre rules on the exact flow.  The grid is
fine enough that every live mode turns by at most ``KAPPA`` radians a step, where the rule is
exact to round-off.  Events are located on steps of their own (:attr:`ExactFlow.location`,
whole runs of grid steps as long as ``KAPPA`` allows, at least ``MIN_LOCATION_STEPS`` over a
run): the samples at each one's Gauss nodes and ends carry an interpolating polynomial of every
event function that is exact to round-off too, so that events are located on the exact flow at
the cost of polynomial evaluations.  A fast mode is followed only while it is alive (above
``TINY`` of its scale): after that the grid coarsens.

A linear network driven by inputs that are polynomials in t between breakpoints (force tables,
ramps, steps, squares and triangles; prescribed nodes whose acceleration is such a table or a
measured pulse, or whose velocity or position is) is solved exactly too, piece by piece
(:class:`DrivenSystem`, :class:`DrivenFlow`): within a piece the inputs' part of the equations
is a polynomial whose coefficients join the state as integrator states, so the flow is again
one matrix exponential, and at each breakpoint the coefficients are reset to the next piece's.
Its energy quadratures integrate the network's own powers (sources, drivers of prescribed
nodes, dissipation) at the same Gauss nodes.  Half-sines, haversines and Python callables are
not polynomials: :func:`exact_problem` says so, and the time-steppers take them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from netsim.errors import NetsimError
from netsim.memo import StructureMemo
from netsim.reduce import ReducedODE

KAPPA = 0.2  # |lambda| h of the fastest live mode: 31 samples a period of an oscillation
TINY = 1e-16  # a mode below this fraction of its scale is dead: nothing can see it
MIN_STEPS = 2000  # at least this many steps over a run (output resolution of crossings)
MIN_LOCATION_STEPS = 128  # events are located on at least this many steps over a run
OWNED_VALUES = 2_000_000  # (functional, step) pairs sampled at once, 8 numbers each
MAX_POINTS = 500_000  # grid points; beyond, the run is refused (each event samples 8 a step)
GAP_RTOL = 1e-9  # steps equal to this are one step (uniform grids differ by round-off only)
EPS = float(np.finfo(float).eps)
SQUARED = 8  # Phi^(2^j) below j = SQUARED by squaring (2^j round-offs), above by expm
SECOND_ORDER = 1e-8  # |Jh delta| above which the flow's Taylor series over delta takes 2 terms
BLOCK_VALUES = 1 << 20  # numbers computed at once for the energy quadratures (memory bound)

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
    J = ode.motion_jacobian()
    b = ode.derivatives(np.zeros(1), np.zeros((len(ode.y0), 1)))[:n, 0]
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

    def initial(self, s0: np.ndarray) -> np.ndarray:
        """``w`` of the motion states ``s0``."""
        return np.concatenate([s0, [1.0]])

    def flow(
        self, w0: np.ndarray, t_end: float, outputs: np.ndarray, max_points: int = MAX_POINTS
    ) -> ExactFlow:
        """The exact flow from ``w0`` over [0, t_end] through ``outputs`` (local times [s])."""
        return ExactFlow(self, w0, t_end, outputs, max_points)

    def motion(self, t: np.ndarray, W: np.ndarray):
        """(x, v, a) of every node at local times ``t`` [s] with states ``W`` (columns)."""
        return self.Cx @ W, self.Cv @ W, self.Ca @ W


def linear_system(ode: ReducedODE) -> LinearSystem:
    """The exact affine maps of an LTI network (see the module docstring)."""
    n = ode.n_motion
    # Columns: the state unit vectors, then the zero state (the affine part, which gives b as
    # state_space does: the motion rates there).
    Y = np.zeros((len(ode.y0), n + 1))
    Y[:n, :n] = np.eye(n)
    x, v, _, F = ode.complete(np.zeros(n + 1), Y)
    r = ode.roles
    Jh = np.zeros((n + 1, n + 1))
    Jh[:n, :n] = ode.motion_jacobian()
    Jh[:n, n] = np.concatenate(
        [v[r.inertial, n], ode.accelerations(F[:, n:])[:, 0], v[r.first_order_states, n]]
    )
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
    Q, iu, ju = _PROBES(
        dae.n_nodes,
        lambda: (dae.n_nodes, free.tobytes(), *(g.nodes.tobytes() for g in dae.groups)),
        lambda: _probes(dae, free),
    )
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


_PROBES: StructureMemo[tuple] = StructureMemo()  # see _probes


def _probes(dae, free: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Q, iu, ju) of :func:`_power_forms`: the probe points (columns: 0, +-e_i, e_i + e_j for
    the pairs (iu, ju) of variables of nodes that share an element), which depend on the
    structure alone (:mod:`netsim.memo`)."""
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
    return Q, iu, ju


def step_limits(
    Jh: np.ndarray, w0: np.ndarray, t_end: float, min_steps: int | None = MIN_STEPS
) -> tuple[np.ndarray, np.ndarray]:
    """(times, steps): from ``times[i]`` on, steps of at most ``steps[i]`` [s] resolve every
    mode still alive (``KAPPA`` radians a step of the fastest; no more than t_end /
    ``min_steps``, unless None).  A mode's amplitude in w, w' and w'' is bounded from its
    eigenvector and the initial state; it dies when that falls below TINY of the component's
    scale."""
    base = t_end / min_steps if min_steps else np.inf
    lam, V = np.linalg.eig(Jh)
    rate = np.abs(lam)
    try:
        sv = np.linalg.svd(V, compute_uv=False)  # its condition number: sv[0] / sv[-1]
        good = sv[-1] > 1e-12 * sv[0]
        alpha = np.linalg.solve(V, w0.astype(complex)) if good else None
    except np.linalg.LinAlgError:
        alpha = None
    if alpha is None:  # defective beyond repair: follow every mode over the whole run
        death = np.where(rate > 0, np.inf, 0.0)
    else:
        amp = np.abs(V) * np.abs(alpha)[None, :]  # (component, mode)
        # positions, velocities, accelerations alike: (derivative, component, mode)
        ap = amp[None, :, :] * rate[None, None, :] ** np.arange(3)[:, None, None]
        scale = ap.sum(axis=2, keepdims=True) + 1e-300
        ratio = (ap / (TINY * scale)).max(axis=(0, 1))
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


@dataclass
class Steps:
    """Steps of a flow's grid: step k starts at grid point ``first[k]`` and lasts
    ``lengths[kind[k]]`` [s]; ``props[j]`` (8, n+1, n+1) are the exponentials of the kind-j
    length at the sample points NODES."""

    first: np.ndarray
    kind: np.ndarray
    lengths: np.ndarray
    props: list[np.ndarray]

    def time(self, t: np.ndarray, steps: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Local times [s] of the fractions ``tau`` of the steps ``steps`` on the grid ``t``."""
        return t[self.first[steps]] + tau * self.lengths[self.kind[steps]]


class TooManySteps(NetsimError):
    """The exact flow over the requested span would need more than ``MAX_POINTS`` steps."""


class ExactFlow:
    """The exact flow of an LTI network on a grid through the requested output times.

    ``t`` (grid, s), ``W`` (states ``w`` as columns), ``E`` (dissipated energy and work of
    sources [J], rows) at every grid time; ``sequences(C)`` and ``samples(C, steps)`` the
    values of linear functionals at the sample points of the location steps
    (:attr:`location`), for event location.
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
        self._limits = step_limits(ls.Jh, w0, t_end, None)  # KAPPA's alone: see location
        cuts, kappa = self._limits
        self._grid(cuts, np.minimum(kappa, t_end / MIN_STEPS), outputs, t_end, max_points)
        self._props = [self._propagators(h) for h in self.h]
        self.W = self._propagate(w0)
        self.E = self._energies()

    def _grid(self, cuts, steps, marks, t_end: float, max_points: int) -> None:
        """The grid ``t`` through every mark (and 0, t_end), its steps no longer than
        ``steps[i]`` from ``cuts[i]`` on; ``h`` the distinct step lengths, ``group`` each step's."""
        ls = self.ls
        marks = np.unique(np.concatenate([marks, cuts, [0.0, t_end]]))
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
        self.t_end = t_end
        if total == len(marks):  # every gap one step: the grid is the marks
            sub, self.t = gaps, marks
        else:
            sub = np.repeat(gaps / q, q)  # every step's length
            self.t = np.concatenate([[0.0], marks[0] + np.cumsum(sub)])
            # put the marks (outputs) back bit for bit: cumulative sums drift by round-off
            self.t[np.cumsum(q)] = marks[1:]
        self.h, self.group = _group_steps(sub)

    def _propagators(self, h: float) -> np.ndarray:
        """expm(Jh h tau) at the sample points tau of NODES (8, n+1, n+1); the first, tau = 0,
        the identity."""
        later = scipy.linalg.expm(self.ls.Jh[None, :, :] * (h * NODES[1:])[:, None, None])
        return np.concatenate([np.eye(self.ls.Jh.shape[0])[None], later])

    def _propagate(self, w0: np.ndarray, resets: dict[int, tuple[slice, np.ndarray]] | None = None):
        """States at every grid point from ``w0``; ``resets``: at grid point k, rows ``sl`` of
        the state take ``values`` (the inputs' coefficients of the piece that starts there).

        A run of equal steps is filled by doubling, not step by step: with its first m columns
        known, the next m are ``Phi^m`` times them, so a run of K steps costs log2(K) matrix
        products.  From ``j = SQUARED`` on, ``Phi^(2^j) = expm(Jh 2^j h)`` is an exponential of
        its own (one batched call per step length), not a power of Phi: a column is a product
        of at most log2(K) factors, each exact to about 2^SQUARED round-offs, so its round-off
        grows with log2(K), not with K as the powers of one rounded Phi would.  ``_runs``: the
        runs, (first, stop) steps.

        A step of a run may differ from its group's length ``h`` by up to GAP_RTOL of it: each
        grid time is reached from the run's start plus a whole
        number of steps ``h`` by the flow's Taylor series over the difference (second order:
        the difference is below GAP_RTOL K of a step, and a step turns no mode by more than
        KAPPA), so the states are those at the grid times to round-off."""
        resets = resets or {}
        W = np.empty((len(w0), len(self.t)))
        W[:, 0] = w0
        Jh = self.ls.Jh
        norm = float(np.abs(Jh).sum(axis=1).max(initial=0.0))
        if resets or len(self.h) > 1:
            change = np.union1d(np.flatnonzero(np.diff(self.group)) + 1, list(resets)).astype(int)
        else:  # one run
            change = np.zeros(0, dtype=int)
        starts = np.concatenate([[0], change]).tolist()
        runs = self._runs = list(zip(starts, change.tolist() + [len(self.group)]))
        longest: dict[int, int] = {}
        for lo, hi in runs:
            g = int(self.group[lo])
            longest[g] = max(longest.get(g, 0), hi - lo)
        doublings = self._doublings = {}  # per group, Phi^(2^j), j = 0, 1, ... (longest run)
        for g, most in longest.items():
            count = int(np.ceil(np.log2(most + 1)))
            sq = doublings[g] = [self._props[g][-1]]
            while len(sq) < min(count, SQUARED):  # squares of squares: SQUARED round-offs
                sq.append(sq[-1] @ sq[-1])
            powers = 2.0 ** np.arange(len(sq), count)
            if len(powers):
                sq += list(scipy.linalg.expm(Jh[None, :, :] * (self.h[g] * powers)[:, None, None]))
        for lo, hi in runs:
            g = int(self.group[lo])
            sq = doublings[g]
            done, need, j = 1, hi - lo + 1, 0  # columns lo .. lo + done - 1 are known
            while done < need:
                take = min(done, need - done)
                W[:, lo + done : lo + done + take] = sq[j] @ W[:, lo : lo + take]
                done += take
                j += 1
            h = self.h[g]
            delta = self.t[lo + 1 : hi + 1] - (self.t[lo] + h * np.arange(1, need))
            reach = float(np.abs(delta).max(initial=0.0)) * norm  # |Jh delta|
            if reach:
                block = W[:, lo + 1 : hi + 1]
                d1 = Jh @ block
                if reach > SECOND_ORDER:
                    d1 += (delta / 2) * (Jh @ d1)
                block += delta * d1
            if hi in resets:
                sl, values = resets[hi]
                W[sl, hi] = values
        return W

    @functools.cached_property
    def location(self) -> Steps:
        """The steps events are located on: each a whole number m of the grid's steps within a
        run of equal ones, m as large as ``KAPPA`` radians of the fastest live mode (at the
        run's start) and t_end / ``MIN_LOCATION_STEPS`` allow.  Their interpolants are exact to
        round-off for the same reason the grid's are; the grid's own steps may be far shorter
        (outputs, ``MIN_STEPS``), which locating on them would only pay for.  m is a power of
        two, whose whole step's exponential the doubling has (``_doublings``); the rest of a
        run (fewer than m steps) is located on its own grid steps, whose exponentials are
        known."""
        cuts, kappa = self._limits
        base = self.t_end / MIN_LOCATION_STEPS
        first, kind, keys = [], [], {(g, 0): g for g in range(len(self.h))}  # (group, log2 m)
        for lo, hi in self._runs:
            g = int(self.group[lo])
            h = self.h[g]
            limit = min(base, kappa[np.searchsorted(cuts, self.t[lo], side="right") - 1])
            # (limit / h may not even be finite: compared as lengths first)
            p = 0 if limit < 2 * h else int(np.log2(min(hi - lo, limit / h)))
            m = 1 << p
            full = (hi - lo) // m
            k = keys.setdefault((g, p), len(keys))
            first += [lo + m * np.arange(full), np.arange(lo + m * full, hi)]
            kind += [np.full(full, k), np.full(hi - lo - m * full, g)]
        lengths = np.array([self.h[g] * 2.0**p for g, p in keys])
        props = list(self._props)
        for g, p in list(keys)[len(self._props) :]:
            # at the Gauss nodes c 2^p h: the grid step's exponentials at c h, squared p times
            # (as the doubling squares its first powers), or their own exponentials
            if p <= SQUARED:
                gauss = self._props[g][1:-1]
                for _ in range(p):
                    gauss = gauss @ gauss
            else:
                gauss = scipy.linalg.expm(
                    self.ls.Jh[None, :, :] * (self.h[g] * 2.0**p * GL_NODES)[:, None, None]
                )
            props.append(np.concatenate([self._props[g][:1], gauss, self._doublings[g][p][None]]))
        return Steps(np.concatenate(first), np.concatenate(kind), lengths, props)

    def sequences(self, C: np.ndarray) -> np.ndarray:
        """The functionals ``C w`` (rows of C) in time order at the first 7 sample points of
        every location step (its start and Gauss nodes) and at the end of the last:
        (rows, 7 steps + 1)."""
        st = self.location
        r, n1 = C.shape
        out = np.empty((r, 7 * len(st.first) + 1))
        body = out[:, :-1].reshape(r, -1, 7)  # a view: row, step, node
        for k, props in enumerate(st.props):
            CP = np.einsum("in,jnm->ijm", C, props[:7]).reshape(r * 7, n1)  # (row, node)
            sel = slice(None) if len(st.lengths) == 1 else np.flatnonzero(st.kind == k)
            vals = self.W[:, st.first[sel]].T @ CP.T  # (steps, row node)
            body[:, sel, :] = vals.reshape(-1, r, 7).transpose(1, 0, 2)
        out[:, -1] = C @ (st.props[st.kind[-1]][-1] @ self.W[:, st.first[-1]])
        return out

    def samples(self, C: np.ndarray, steps: np.ndarray, owner=None) -> np.ndarray:
        """The functionals ``C[k] w`` (C: (K, n+1), or one row for all) at the 8 sample points
        of the location steps ``steps[k]`` (K,): (K, 8).  With ``owner`` (K,), functional
        ``C[owner[k]]`` for step ``steps[k]``: each functional is carried through the step's
        propagators once (R 8 n^2), not once per step it is asked at (K 8 n^2: 25 s of a
        150-mass chain's exact run, whose thousands of brackets share 300 functionals)."""
        st = self.location
        steps = np.asarray(steps, dtype=np.int64)
        if owner is not None:
            return self._owned_samples(C, steps, np.asarray(owner, dtype=np.int64))
        if C.ndim == 1:
            C = np.broadcast_to(C, (len(steps), self.W.shape[0]))
        kinds = st.kind[steps]
        if len(steps) and (kinds == kinds[0]).all():  # one kind of step (the common case)
            W = self.W[:, st.first[steps]]
            return np.einsum("kn,jnk->kj", C, st.props[kinds[0]] @ W)
        out = np.empty((len(steps), len(NODES)))
        for k in np.unique(kinds):
            sel = np.flatnonzero(kinds == k)
            W = self.W[:, st.first[steps[sel]]]
            out[sel] = np.einsum("kn,jnk->kj", C[sel], st.props[k] @ W)
        return out

    def _owned_samples(self, C: np.ndarray, steps: np.ndarray, owner: np.ndarray) -> np.ndarray:
        st = self.location
        out = np.empty((len(steps), len(NODES)))
        kinds = st.kind[steps]
        for k in np.unique(kinds):
            sel = np.flatnonzero(kinds == k)
            used, row = np.unique(owner[sel], return_inverse=True)
            first, col = np.unique(st.first[steps[sel]], return_inverse=True)
            if len(used) * len(first) > OWNED_VALUES:  # too many pairs: step by step
                W = self.W[:, st.first[steps[sel]]]
                out[sel] = np.einsum("kn,jnk->kj", C[owner[sel]], st.props[k] @ W)
                continue
            CP = np.einsum("rn,jnm->rjm", C[used], st.props[k])  # (functional, node, n+1)
            M = CP.reshape(-1, CP.shape[2]) @ self.W[:, first]  # (functional node, step)
            out[sel] = M.reshape(len(used), len(NODES), -1)[row, :, col]
        return out

    def _energies(self) -> np.ndarray:
        """Dissipated energy and work of sources [J] at every grid point: the Gauss rule on
        each step.  A power form P on the node quantities q = G w is diagonalised (on the
        quantities it holds), P = V diag(d) V^T, so that its power is sum_k d_k (V_k^T q)^2:
        the projections, of the scale of the node quantities, at the Gauss points of a block
        of steps are one product with W, and the powers one more."""
        ls = self.ls
        nodes, n1 = len(GL_NODES), self.W.shape[0]
        act = np.flatnonzero(np.any((ls.Pd != 0) | (ls.Ps != 0), axis=1))
        rows, coef = [], []
        for k, P in enumerate((ls.Pd, ls.Ps)):
            if not P.any():  # no such power (no damper, or no source)
                continue
            d, V = np.linalg.eigh(P[act][:, act])
            # below this, an eigenvalue is the round-off of a zero one (the form's null space)
            keep = np.abs(d) > len(act) * EPS * np.abs(d).max(initial=0.0)
            rows.append(V[:, keep].T @ ls.G[act])
            coef.append(np.zeros((2, int(keep.sum()))))
            coef[-1][k] = d[keep]
        if not rows:
            return np.zeros((2, len(self.t)))
        R = np.vstack(rows)  # (r, n+1): the projections
        # per form, the Gauss weight times the eigenvalue of every (node, projection) product
        Cw = (GL_WEIGHTS[:, None, None] * np.hstack(coef)[None, :, :]).transpose(1, 0, 2)
        Cw = Cw.reshape(2, -1)
        S = len(self.group)
        inc = np.empty((2, S))
        block = max(1, BLOCK_VALUES // (nodes * len(R)))
        for g, props in enumerate(self._props):
            RP = (R @ props[1 : nodes + 1]).reshape(-1, n1)  # (nodes r, n+1)
            if len(self.h) == 1:  # every step: slices, no gathering
                for lo in range(0, S, block):
                    y = RP @ self.W[:, lo : min(lo + block, S)]
                    inc[:, lo : lo + block] = Cw @ (y * y)
                continue
            every = np.flatnonzero(self.group == g)
            for lo in range(0, len(every), block):
                sel = every[lo : lo + block]
                y = RP @ self.W[:, sel]
                inc[:, sel] = Cw @ (y * y)
        inc *= np.diff(self.t)  # each step's own length (within GAP_RTOL of its group's)
        E = np.zeros((2, S + 1))
        np.cumsum(inc, axis=1, out=E[:, 1:])
        return E

    def _powers(self, t: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dissipated power, power of sources) [W] at local times t with states W."""
        return self.ls.powers(W)

    def at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W, E) at arbitrary times in the run: exact, from the grid point at or below."""
        times = np.asarray(times, dtype=float)
        if len(times) == len(self.t) and np.array_equal(times, self.t):  # the grid itself
            return self.W.copy(), self.E.copy()
        k = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, len(self.t) - 1)
        W = self.W[:, k].copy()
        E = self.E[:, k].copy()
        for j in np.flatnonzero(times != self.t[k]):
            tau = times[j] - self.t[k[j]]
            w = self.W[:, k[j]]
            W[:, j] = scipy.linalg.expm(self.ls.Jh * tau) @ w
            E[:, j] += self._energy_over(self.t[k[j]], w, tau)
        return W, E

    def _energy_over(self, t: float, w: np.ndarray, tau: float) -> np.ndarray:
        """Both energy quadratures over [t, t + tau] from state w there (within one step)."""
        out = np.zeros(2)
        for c, wt in zip(GL_NODES, GL_WEIGHTS):
            y = scipy.linalg.expm(self.ls.Jh * (c * tau)) @ w
            out += wt * tau * np.concatenate(self._powers(np.array([t + c * tau]), y[:, None]))
        return out


def _group_steps(sub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct step lengths and each step's group: a group holds the steps within GAP_RTOL
    of its shortest (not a chain of neighbours each that close: its steps stay that close to
    its mean length, which :meth:`ExactFlow._propagate` makes good)."""
    if len(sub) and sub.max() <= sub.min() * (1 + GAP_RTOL):  # a uniform grid: one group
        return np.array([sub.mean()]), np.zeros(len(sub), dtype=np.int64)
    order = np.argsort(sub, kind="stable")
    s = sub[order]
    ids = np.empty(len(s), dtype=np.int64)
    lo, k = 0, 0
    while lo < len(s):
        hi = int(np.searchsorted(s, s[lo] * (1 + GAP_RTOL), side="right"))
        ids[lo:hi] = k
        lo, k = hi, k + 1
    group = np.empty(len(sub), dtype=np.int64)
    group[order] = ids
    h = np.bincount(ids, weights=s) / np.bincount(ids) if len(s) else s
    return h, group


# -- networks driven by inputs that are polynomials in time between breakpoints ---------------
MAX_DEGREE = 5  # of an input between breakpoints (a pchip acceleration's position: 5)
RANK_TOL = 1e-12  # directions of the inputs' signals below this (of the largest) are round-off
FIT_TOL = 1e-9  # a sample off its piece's polynomial by more (of the signals' scale): refused
FLOOR = 1e-4  # a signal's variation is judged on at least this fraction of its size
TINY_PIECE = 1e-13  # a piece shorter than this fraction of the run holds its first value
LIFE = 2 * np.log(1 / TINY)  # decay lengths a mode that an input excites stays alive for
INPUTS = "the positions of prescribed nodes, and the forces of sources given as functions of time"


def input_degrees(dae) -> list[tuple[str, int | None]]:
    """Every input of ``dae`` that varies in time (prescribed nodes; element groups that are
    not time-invariant, through their ``inputs()``): (what it is, for messages; its degree in
    t between its breakpoints, None where it is not a polynomial there).  A prescribed node's
    degree is that of its position (a linear acceleration table: 3)."""
    out = [
        (f"node '{dae.node_names[i]}' (prescribed {m.label or m.kind})", m.degree)
        for i, m in dae.prescribed.items()
    ]
    for g in dae.groups:
        if g.time_invariant:
            continue
        if hasattr(g, "inputs"):
            out += g.inputs()
        else:
            out += [(f"element '{name}' ({g.type_name})", None) for name in g.names]
    return out


def input_breakpoints(dae) -> np.ndarray:
    """Sorted instants [s] where an input is not smooth (a new polynomial piece starts)."""
    parts = [np.asarray(m.breakpoints, dtype=float) for m in dae.prescribed.values()]
    parts += [
        np.asarray(g.breakpoints(), dtype=float)
        for g in dae.groups
        if not g.time_invariant and hasattr(g, "breakpoints")
    ]
    return np.unique(np.concatenate(parts)) if parts else np.zeros(0)


def exact_problem(ode: ReducedODE) -> str | None:
    """Why the exact path cannot solve ``ode`` (one line, with the fix), None when it can: a
    linear network without internal element states, time-invariant (:func:`is_lti`) or driven
    by inputs that are polynomials of degree <= ``MAX_DEGREE`` in t between breakpoints
    (piecewise-linear tables, triangle, square, step and ramp shapes, measured pulses,
    constants; not half-sines, haversines or Python callables)."""
    if not (ode.linear and ode.nz == 0):
        return (
            "method 'exact' needs a linear network without internal states (no nonlinear "
            "elements); use a solve_ivp method such as LSODA"
        )
    for what, degree in input_degrees(ode.dae):
        if degree is None:
            return (
                f"method 'exact' needs inputs that are polynomials in time between breakpoints, "
                f"and {what} is not; give it as a table (interpolation: linear), or use auto, "
                "LSODA or Radau"
            )
        if degree > MAX_DEGREE:
            return (
                f"method 'exact' takes inputs whose position is a polynomial of degree at most "
                f"{MAX_DEGREE} between breakpoints, and {what} has degree {degree}; give it with "
                "interpolation: linear, or use auto, LSODA or Radau"
            )
    return None


def is_driven(ode: ReducedODE) -> bool:
    """True when ``ode`` has inputs that vary in time (prescribed nodes, sources of t)."""
    return bool(ode.dae.prescribed) or not all(g.time_invariant for g in ode.dae.groups)


def exact_system(ode: ReducedODE, t0: float, t_end: float) -> LinearSystem | DrivenSystem:
    """The system the exact path propagates for ``ode`` on [t0, t_end] [s]: its
    :class:`LinearSystem` when time-invariant, else its :class:`DrivenSystem`."""
    return driven_system(ode, t0, t_end) if is_driven(ode) else linear_system(ode)


@dataclass
class DrivenSystem:
    """A linear network driven by inputs that are polynomials in t between breakpoints.

    With ``sigma(t) = [b(t), x(t)]`` the input-dependent parts of the state equation
    ``s' = J s + b(t)`` and of every node's position ``x = Cs s + x(t)`` (both at ``s = 0``),
    ``sigma(t) = sigma_ref + B c(t)``, where ``c`` (r,) are the coordinates of sigma's
    variation in the r directions it takes (about one a prescribed position or velocity and a
    source: the network is linear in its inputs).  Within a piece, ``c`` is a polynomial of
    degree D, so ``w = [s, c, c', ..., c^(D), 1]`` obeys ``w' = Jh w`` with a constant ``Jh``
    (the constant last, as in :class:`LinearSystem`): the motion is the matrix exponential of
    that augmented system, exact to round-off, and at each breakpoint only the coefficients
    ``c..c^(D)`` are reset to the next piece's (``chains``; s is continuous).  Positions are
    ``Cx w`` [m], velocities ``Cx Jh w`` [m/s].

    ``t0`` [s]: the segment's start (local time 0); ``edges`` [s]: absolute piece ends,
    ``t0`` first; ``chains`` (pieces, (D+1) r): the coefficients at each piece's start;
    ``eigenvalues`` [1/s]: those of J (the network's modes).
    """

    ode: ReducedODE
    Jh: np.ndarray
    Cx: np.ndarray
    t0: float
    edges: np.ndarray
    chains: np.ndarray
    eigenvalues: np.ndarray

    Cv = LinearSystem.Cv
    Ca = LinearSystem.Ca

    @property
    def chain_rows(self) -> slice:
        return slice(self.ode.n_motion, self.Jh.shape[0] - 1)

    def initial(self, s0: np.ndarray) -> np.ndarray:
        return np.concatenate([s0, self.chains[0], [1.0]])

    def flow(
        self, w0: np.ndarray, t_end: float, outputs: np.ndarray, max_points: int = MAX_POINTS
    ) -> DrivenFlow:
        return DrivenFlow(self, w0, t_end, outputs, max_points)

    def motion(self, t: np.ndarray, W: np.ndarray):
        """(x, v, a) of every node at local times ``t`` [s]: prescribed nodes as given, the
        masses' accelerations from the forces at that instant (an input's own value at a
        breakpoint, such as the last value of a table that ends with ``after: zero``)."""
        ode, dae = self.ode, self.ode.dae
        x, v, a = self.Cx @ W, self.Cv @ W, self.Ca @ W
        ta = self.t0 + np.asarray(t, dtype=float)
        for i, m in dae.prescribed.items():
            x[i], v[i], a[i] = m.at(ta)
        inertial = ode.roles.inertial
        if len(inertial) and W.shape[1]:
            F = dae.forces(x, v, np.zeros((0, W.shape[1])), ta)
            a[inertial] = ode.accelerations(F)
        dae.follow(x, v, a)
        return x, v, a

    def powers(self, t: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dissipated power, power of sources and drivers) [W] at local times ``t`` [s] with
        states W: the network's own, at the motion there (its quadratures' integrands)."""
        ode, lay = self.ode, self.ode.layout
        Y = np.zeros((len(ode.y0), W.shape[1]))
        Y[lay.motion] = W[: lay.n_motion]
        d = ode.derivatives(self.t0 + np.asarray(t, dtype=float), Y)
        return d[lay.E_dissipated], d[lay.W_sources]


def _signals(ode: ReducedODE, t: np.ndarray) -> np.ndarray:
    """``[b(t), x(t)]`` at the zero motion state, (n_motion + n_nodes, k)."""
    Y = np.zeros((len(ode.y0), len(t)))
    b = ode.derivatives(t, Y)[: ode.n_motion]
    return np.vstack([b, ode.complete(t, Y)[0]])


def driven_system(ode: ReducedODE, t0: float, t_end: float) -> DrivenSystem:
    """The :class:`DrivenSystem` of ``ode`` on [t0, t_end] [s] (see :func:`exact_problem` for
    the networks it takes).  Each piece's polynomial is read off ``D + 1`` samples of sigma at
    Chebyshev points of the piece (interpolation, exact for a polynomial of degree D), and
    checked at one more."""
    why = exact_problem(ode)
    if why:
        raise NetsimError(why)
    dae = ode.dae
    n = ode.n_motion
    D = max([d for _, d in input_degrees(dae)] + [0])
    breaks = input_breakpoints(dae)
    edges = np.concatenate([[t0], breaks[(breaks > t0) & (breaks < t_end)], [t_end]])
    h = np.diff(edges)
    xi = (1 - np.cos((2 * np.arange(D + 1) + 1) * np.pi / (2 * D + 2))) / 2
    check = xi[0] / 2  # before the first node: a point the interpolation does not see
    nodes = np.append(xi, check)
    T = edges[:-1, None] + h[:, None] * nodes[None, :]  # inside each piece: its own law
    sig = _signals(ode, T.ravel())
    ref = sig[:, 0].copy()
    S = sig - ref[:, None]
    # each signal on the scale of its variation, but not below the round-off of its values (a
    # position of 1000 m that moves by a micrometre)
    scale = np.maximum(
        np.max(np.abs(S), axis=1, initial=0.0),
        FLOOR * np.max(np.abs(sig), axis=1, initial=0.0),
    )
    scale[scale == 0] = 1.0  # a signal that is zero throughout: any scale
    S /= scale[:, None]
    U, sv, _ = np.linalg.svd(S, full_matrices=False)
    r = int(np.sum(sv > RANK_TOL * sv[0])) if len(sv) and sv[0] > 0 else 0
    U = U[:, :r]
    C = U.T @ S
    off = np.max(np.abs(S - U @ C), initial=0.0)
    C = C.reshape(r, len(h), D + 2)
    V = xi[:, None] ** np.arange(D + 1)[None, :]
    A = np.einsum("jk,rpk->rpj", np.linalg.inv(V), C[:, :, : D + 1])  # in tau / h
    miss = np.abs(A @ check ** np.arange(D + 1) - C[:, :, D + 1])
    off = max(off, float(np.max(miss, initial=0.0)))
    if off > FIT_TOL:
        p = int(np.unravel_index(np.argmax(miss), miss.shape)[1]) if miss.size else 0
        raise NetsimError(
            f"the network's inputs ({INPUTS}) are not polynomials of degree {D} between "
            f"{edges[p]:.6g} s and {edges[p + 1]:.6g} s (off by {off:.1e} of their scale); use "
            "a solve_ivp method such as LSODA"
        )
    tiny = h <= TINY_PIECE * (t_end - t0)
    A[:, tiny, 1:] = 0.0  # a sliver between two breakpoints a round-off apart: its value
    A[:, tiny, 0] = C[:, tiny, 0]
    fact = np.cumprod(np.concatenate([[1.0], np.arange(1, D + 1)]))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        deriv = A * fact / np.where(tiny, 1.0, h)[None, :, None] ** np.arange(D + 1)
    chains = deriv.transpose(1, 2, 0).reshape(len(h), (D + 1) * r)  # [c, c', ..., c^(D)]
    m = n + (D + 1) * r + 1
    J = ode.motion_jacobian(t0)
    B = scale[:, None] * U  # sigma - sigma_ref = B c
    Jh = np.zeros((m, m))
    Jh[:n, :n] = J
    Jh[:n, n : n + r] = B[:n]
    Jh[:n, -1] = ref[:n]
    for j in range(D):  # the chain: (c^(j))' = c^(j+1)
        lo = n + j * r
        Jh[lo : lo + r, lo + r : lo + 2 * r] = np.eye(r)
    # positions: Cs s from the unit states (minus the zero state), then the input's part
    Y = np.zeros((len(ode.y0), n + 1))
    Y[:n, :n] = np.eye(n)
    x = ode.complete(np.full(n + 1, t0), Y)[0]
    Cx = np.zeros((dae.n_nodes, m))
    Cx[:, :n] = x[:, :n] - x[:, n : n + 1]
    Cx[:, n : n + r] = B[n:]
    Cx[:, -1] = ref[n:]
    return DrivenSystem(ode, Jh, Cx, float(t0), edges, chains, np.linalg.eigvals(J))


def _driven_limits(
    eigenvalues: np.ndarray, t_end: float, last: float, min_steps: int | None = MIN_STEPS
):
    """(cuts, steps) as :func:`step_limits` gives, for a driven network: every mode may be
    excited anew at each breakpoint, so it lives until ``LIFE`` decay lengths after the last
    one, ``last`` [s] (local time)."""
    base = t_end / min_steps if min_steps else np.inf
    rate, decay = np.abs(eigenvalues), -eigenvalues.real
    with np.errstate(divide="ignore"):
        death = np.where(
            rate > 0, np.where(decay > 0, last + LIFE / np.maximum(decay, 1e-300), np.inf), 0.0
        )
    cuts = np.unique(np.concatenate([[0.0], death[(death > 0) & (death < t_end)]]))
    steps = np.array(
        [min(base, KAPPA / max(rate[death > t].max(initial=0.0), 1e-300)) for t in cuts]
    )
    return cuts, steps


class DrivenFlow(ExactFlow):
    """The exact flow of a :class:`DrivenSystem` from its ``t0`` (local time 0): the grid
    stops at every breakpoint of the inputs, where the inputs' coefficients are reset; the
    steps' exponentials are computed once per step length (a measured pulse, sampled
    uniformly, needs a handful).  The energy quadratures integrate the network's own powers
    at the Gauss nodes of every step."""

    def __init__(
        self,
        ls: DrivenSystem,
        w0: np.ndarray,
        t_end: float,
        outputs: np.ndarray,
        max_points: int = MAX_POINTS,
    ):
        self.ls = ls
        starts = ls.edges[1:-1] - ls.t0  # local times of the pieces after the first
        inside = starts < t_end
        starts = starts[inside]
        last = float(starts[-1]) if len(starts) else 0.0
        self._limits = _driven_limits(ls.eigenvalues, t_end, last, None)  # see location
        cuts, kappa = self._limits
        marks = np.concatenate([outputs, starts])
        self._grid(cuts, np.minimum(kappa, t_end / MIN_STEPS), marks, t_end, max_points)
        at = np.searchsorted(self.t, starts)
        sl = ls.chain_rows
        resets = {int(k): (sl, c) for k, c in zip(at, ls.chains[1:][inside])}
        self._props = [self._propagators(h) for h in self.h]
        self.W = self._propagate(w0, resets)
        self.E = self._energies()

    def _powers(self, t: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.ls.powers(t, W)

    def _energies(self) -> np.ndarray:
        # the network's powers at the Gauss nodes of every step, gathered over the groups of
        # equal steps into blocks of columns (one evaluation of the network per block)
        nodes = len(GL_NODES)
        inc = np.zeros((2, len(self.group)))
        steps = np.diff(self.t)
        block = max(1, 100_000 // max(self.W.shape[0], 1) // nodes)
        pending: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

        def flush() -> None:
            sel = np.concatenate([p[0] for p in pending])
            tg = np.concatenate([p[1] for p in pending]).ravel()
            Wg = np.concatenate([p[2] for p in pending], axis=1).reshape(self.W.shape[0], -1)
            pd, ps = self._powers(tg, Wg)
            hs = steps[sel]  # each step's own length (within GAP_RTOL of its group's)
            inc[0, sel] = (pd.reshape(-1, nodes) @ GL_WEIGHTS) * hs
            inc[1, sel] = (ps.reshape(-1, nodes) @ GL_WEIGHTS) * hs
            pending.clear()

        for g, props in enumerate(self._props):
            every = np.flatnonzero(self.group == g)
            for lo in range(0, len(every), block):
                sel = every[lo : lo + block]
                tg = self.t[sel, None] + self.h[g] * GL_NODES[None, :]
                Wg = np.einsum("jab,bk->akj", props[1 : nodes + 1], self.W[:, sel])
                pending.append((sel, tg, Wg))
                if sum(len(p[0]) for p in pending) >= block:
                    flush()
        if pending:
            flush()
        return np.hstack([np.zeros((2, 1)), np.cumsum(inc, axis=1)])
