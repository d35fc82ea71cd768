"""A time-stepper's run of a linear time-invariant network, streamed block of steps by block.

solve_ivp with dense output keeps every step's interpolant of every state until the run ends,
and the energies ride along as states, so the solver's error control and right-hand side pay
for them.  A linear time-invariant network without modes or user events is instead stepped
here by scipy's own solver classes (the ones solve_ivp drives: ``STREAMED``) on its motion
states only, ``s' = J s + b`` one sparse product, and the steps' interpolants are used in
blocks of about ``BLOCK_VALUES`` numbers, then dropped:

* the output states are interpolated at the output times, as solve_ivp's ``t_eval`` does;
* the dissipated energy and the sources' work are integrated over each step by Gauss-Legendre
  on the powers at points of each step's interpolant (see ``GAUSS_POINTS``), so the energy
  balance checks the motion the stepper produced;
* the crush peaks and rebounds are sampled at some of those points and at each step's end
  (see ``DETECT_POINTS``) and refined in the block by the Illinois method on the event's own
  polynomial, between the two samples where the sign changes.

A sign only counts where |g| exceeds the noise floor, ``NOISE`` times the event's largest value
over the run (see :mod:`netsim.events`), which is known only at the end.  So crossings are found
against the floor reached so far, with the largest |g| of the samples between consecutive
crossings (a plateau of one sign); at the end, plateaus below the final floor are dropped and
a crossing counts where the sign of the remaining plateaus changes.  A sample significant under
the final floor is significant under every earlier one, so no crossing is lost, and the run's
crossings are those of the samples taken all at once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from netsim.errors import SolverError
from netsim.events import NOISE, illinois
from netsim.interpolants import Pairs, rk_rows, stacked

EXPLICIT = ("RK45", "RK23", "DOP853")
STREAMED = (*EXPLICIT, "BDF")
BLOCK_VALUES = 1_000_000  # numbers of step interpolants used at once
ROUND_OFF = 1e-13  # relative round-off of an event function from an interpolant

# The powers are integrated over each step by Gauss-Legendre on points of their own: 3 points
# (exact to degree 5, as Boole's rule on 5) on steps whose interpolant is of degree 3 or 4;
# 8 on DOP853's, of degree 7 along which the powers are of degree 14 (Boole's rule was the
# weak link of its energy balance, a hundred times the motion's error, found in review).
GAUSS_POINTS = {"DOP853": 8}
DEFAULT_GAUSS_POINTS = 3
# The events are sampled at some of those points and at each step's end: every sample is an
# evaluation of every event on the stacked interpolants, and a step's error control resolves
# each mode it carries in a few samples (DOP853's long steps are sampled 4 times).
DETECT_POINTS = {"DOP853": (2, 4, 6)}
DEFAULT_DETECT_POINTS = (1,)  # the middle of 3


def _gauss(points: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(points)
    return (x + 1) / 2, w / 2


@dataclass
class Streamed:
    """What a streamed run gives back: output times [s] and states (layout of ``ode.y0``,
    energies [J] included), and per built-in event its crossings (times [s], values) and its
    value at the run's two ends."""

    t: np.ndarray
    Y: np.ndarray
    crossings: list[tuple[np.ndarray, np.ndarray]]
    first: np.ndarray
    last: np.ndarray
    t_end: float


def streamable(ode, method) -> bool:
    """True when :func:`run` can take this segment: linear and time invariant, no internal
    states, no modes, energies the last two states, and a method in ``STREAMED`` (LSODA's
    interpolant, of low order at times, would make the quadrature of the energies the weak
    link of its energy balance: LSODA keeps the energies as states, on solve_ivp)."""
    from netsim.linear import is_lti

    return (
        method in STREAMED
        and is_lti(ode)
        and not ode.dae.modal_groups
        and ode.layout.size == ode.n_motion + 2
    )


def _matvec(J: sp.csr_matrix, b: np.ndarray) -> Callable[[float, np.ndarray], np.ndarray]:
    """``s -> J s + b`` at the cost of the product alone: a small J dense, a large one through
    scipy's compiled CSR kernel (its operator dispatch costs more than the product itself on a
    chain of a thousand masses, evaluated thousands of times)."""
    n = J.shape[0]
    if n <= 64:
        D = J.toarray()
        return lambda t, s: D @ s + b
    try:
        from scipy.sparse._sparsetools import csr_matvec
    except ImportError:  # pragma: no cover - a scipy that moved its kernels
        return lambda t, s: J @ s + b
    indptr, indices, data = J.indptr, J.indices, J.data

    def f(t: float, s: np.ndarray) -> np.ndarray:
        out = b.copy()
        csr_matvec(n, n, indptr, indices, data, s, out)
        return out

    return f


def run(
    ode,
    table,
    t0: float,
    t_end: float,
    t_out: np.ndarray | None,
    method: str,
    rtol: float,
    atol: float,
    directions: np.ndarray,
    progress: Callable[[float], None] | None,
    max_calls: int,
    diverged: float,
) -> Streamed:
    """Step ``ode`` (see :func:`streamable`) from ``t0`` to ``t_end`` with solve_ivp's
    ``method``; ``table`` is the :class:`netsim.solve._EventTable` of the built-in events,
    ``directions`` their crossing directions (+1, -1, 0)."""
    from scipy.integrate._ivp.ivp import METHODS

    n = ode.n_motion
    J, b = table._J, table._b
    options = {"jac": J.tocsc()} if method == "BDF" else {}
    solver = METHODS[method](
        _matvec(J, b), t0, ode.y0[:n].copy(), t_end, rtol=rtol, atol=atol, **options
    )
    stream = _Stream(ode, table, t0, t_out, directions, method)
    while solver.status == "running":
        message = solver.step()
        if solver.status == "failed":
            raise SolverError(
                f"the solver ({method}) failed at t = {solver.t:.6g} s: {message}; try another "
                "--method, looser --rtol/--atol, or check the model's parameters"
            )
        y = solver.y
        if not (np.all(np.isfinite(y)) and np.max(np.abs(y), initial=0.0) < diverged):
            raise SolverError(
                f"the solution diverged at t = {solver.t:.6g} s (|state| beyond {diverged:g}); "
                "check the elements' parameters, or try --method Radau"
            )
        if solver.nfev > max_calls:
            raise SolverError(
                f"the solver ({method}) made {max_calls:,} evaluations and reached only "
                f"t = {solver.t:.6g} s; try another --method or looser --rtol/--atol"
            )
        stream.add(solver.dense_output(), solver.t_old, solver.t, y)
        if progress is not None:
            progress(solver.t)
    return stream.finish()


class _Stream:
    """The blocks of a run's steps, and what is carried from one block to the next."""

    def __init__(self, ode, table, t0: float, t_out, directions: np.ndarray, method: str) -> None:
        self.ode, self.table, self.t_out = ode, table, t_out
        self.gauss = _gauss(GAUSS_POINTS.get(method, DEFAULT_GAUSS_POINTS))
        self.detect = np.array(DETECT_POINTS.get(method, DEFAULT_DETECT_POINTS))
        self.per_step = len(self.detect) + 1  # event samples a step (the last its end)
        self.affine = _affine(table)
        self.maps = ode.motion_maps()
        self.directions = directions
        self.partner = _partners(table, directions)
        self.grazes: list[tuple] = []  # per block: (event, time, value, least |v| of the dip)
        self.size = ode.layout.size
        y0 = ode.y0
        self.E = y0[ode.layout.energies].copy()  # energies at the end of the last step [J]
        self.steps: list = []  # (interpolant, t_old, t_new, y_new) of the present block
        g0, self.first = table.values(np.array([t0]), y0[:, None])
        g0 = g0[:, 0]
        self.first = self.first[:, 0]
        self.scale = np.abs(g0)
        self.edge_g = g0.copy()  # each event at the end of the last block
        # the sign of the last significant sample (0: none yet)
        self.prev_sign = np.sign(g0).astype(np.int8)
        self.carry = np.abs(g0)  # the largest |g| since the last crossing
        self.found: list[tuple] = []  # per block: crossings (see _detect)
        self.out_t: list[np.ndarray] = []
        self.out_Y: list[np.ndarray] = []
        if t_out is None or np.any(t_out == t0):
            self.out_t.append(np.array([t0]))
            self.out_Y.append(y0[:, None].copy())
        self.t_last = t0
        self.y_last = y0[: ode.n_motion].copy()

    def add(self, interp, t_old: float, t_new: float, y_new: np.ndarray) -> None:
        self.steps.append((interp, t_old, t_new, y_new.copy()))
        width = self.ode.n_motion * 8  # an interpolant's coefficients, at most
        if len(self.steps) * width >= BLOCK_VALUES:
            self._block()

    # -- one block -------------------------------------------------------------------------
    def _block(self) -> None:
        from scipy.integrate import OdeSolution

        steps, self.steps = self.steps, []
        if not steps:
            return
        interps = [s[0] for s in steps]
        t_old = np.array([s[1] for s in steps])
        t_new = np.array([s[2] for s in steps])
        y_new = np.stack([s[3] for s in steps])  # (B, n)
        sol = _Padded(OdeSolution(np.concatenate([[t_old[0]], t_new]), interps), self.size)
        h = t_new - t_old
        B, n = y_new.shape
        theta, weight = self.gauss
        Sg = _at_fractions(sol, t_old, h, theta)  # (n, B, points)
        tg = (t_old[:, None] + theta[None, :] * h[:, None]).ravel()
        Pg = self._powers(tg, Sg.reshape(n, -1)).reshape(2, B, -1)
        gained = (Pg @ weight) * h  # (2, B) [J]

        E_start = self._energies(gained)
        self._outputs(sol, t_old, t_new, h, y_new, E_start)
        # the event samples: some of the Gauss points, then the step's end
        S = np.empty((n, B, self.per_step))
        S[:, :, :-1] = Sg[:, :, self.detect]
        S[:, :, -1] = y_new.T
        frac = np.append(theta[self.detect], 1.0)
        ts = (t_old[:, None] + frac[None, :] * h[:, None]).ravel()
        ts[self.per_step - 1 :: self.per_step] = t_new  # the step's end exactly
        self._detect(sol, ts, S.reshape(n, -1), t_old, h)
        self.t_last, self.y_last = float(t_new[-1]), y_new[-1]

    def _full(self, S: np.ndarray) -> np.ndarray:
        """Motion states (n, k) padded with zero rows to the layout of ``ode.y0``."""
        out = np.zeros((self.size, S.shape[1]))
        out[: S.shape[0]] = S
        return out

    def _powers(self, t: np.ndarray, S: np.ndarray) -> np.ndarray:
        """(dissipated power, sources' power) [W] at instants ``t`` of motion states S, (2, k)."""
        ode = self.ode
        if self.maps is not None:  # node motion affine in the states: two sparse products
            X, x_c, V, v_c = self.maps
            x, v = X @ S + x_c[:, None], V @ S + v_c[:, None]
            return np.vstack(ode.dae.powers(x, v, np.zeros((0, S.shape[1])), t))
        return ode.derivatives(t, self._full(S))[ode.layout.energies]

    def _energies(self, gained: np.ndarray) -> np.ndarray:
        """Energies [J] at the start of each step of the block, from the energies each step
        gained (2, B); advances ``self.E``."""
        ends = self.E[:, None] + np.cumsum(gained, axis=1)
        starts = np.hstack([self.E[:, None], ends[:, :-1]])
        self.E = ends[:, -1].copy()
        return starts.T

    def _outputs(self, sol, t_old, t_new, h, y_new, E_start) -> None:
        """The output states in the block: at the requested times (interpolated; the energies
        to the instant by Gauss-Legendre on the part of its step before it), or at every step's
        end."""
        n = self.ode.n_motion
        if self.t_out is None:
            Y = np.empty((self.size, len(t_new)))
            Y[:n] = y_new.T
            E_end = np.vstack([E_start[1:], self.E[None, :]])
            Y[n:] = E_end.T
            self.out_t.append(t_new.copy())
            self.out_Y.append(Y)
            return
        tt = self.t_out[(self.t_out > t_old[0]) & (self.t_out <= t_new[-1])]
        if not len(tt):
            return
        step = np.minimum(np.searchsorted(t_new, tt, side="left"), len(t_new) - 1)
        u = (tt - t_old[step]) / h[step]  # the fraction of its step each output time is at
        theta, weight = self.gauss
        frac = np.hstack([u[:, None] * theta[None, :], u[:, None]])  # Gauss points, the instant
        S = _at_fractions(sol, t_old, h, frac, step)  # (n, outputs, points + 1)
        tq = (t_old[step, None] + frac[:, :-1] * h[step, None]).ravel()
        P = self._powers(tq, S[:, :, :-1].reshape(n, -1)).reshape(2, len(tt), -1)
        Y = np.empty((self.size, len(tt)))
        Y[:n] = S[:, :, -1]
        Y[n:] = E_start[step].T + (P @ weight) * (u * h[step])
        self.out_t.append(tt)
        self.out_Y.append(Y)

    def _detect(self, sol, ts, S, t_old, h) -> None:
        """Sign changes of the events on the block's samples (motion states S at instants
        ts), refined where they match the event's direction; plateaus' largest |g| kept for the
        final floor.  Most events have none in a block (a node the wave has not reached, or one
        moving one way): their rows only update the floor, the plateau and the last sign."""
        if not len(self.first):  # no built-in events (simulate(max_crush_of=[]))
            return
        if self.affine is not None and stacked(sol) is not None:
            Rg, g0 = self.affine[:2]
            G = Rg @ S + g0[:, None]
        else:
            G, _ = self.table.values(ts, self._full(S))
        absG = np.abs(G)
        top = absG.max(axis=1, initial=0.0)
        self.scale = np.maximum(self.scale, top)
        floor = NOISE * np.maximum(self.scale, 1e-300)
        pos, neg = G > floor[:, None], G < -floor[:, None]
        prev = self.prev_sign
        # no crossing: every sample significant of the sign before (or the first sign), or none
        all_pos = pos.all(axis=1) & (prev >= 0)
        all_neg = neg.all(axis=1) & (prev <= 0)
        quiet = all_pos | all_neg | ~(pos.any(axis=1) | neg.any(axis=1))
        q = np.flatnonzero(quiet)
        self.carry[q] = np.maximum(self.carry[q], top[q])
        prev[q] = np.where(all_pos[q], 1, np.where(all_neg[q], -1, prev[q]))
        busy = np.flatnonzero(~quiet)
        if len(busy):
            F = pos[busy].view(np.int8) - neg[busy].view(np.int8)  # +1, -1, 0: insignificant
            self._crossings(sol, ts, t_old, busy, G[busy], absG[busy], F, G)
        self.edge_g = G[:, -1].copy()

    def _crossings(self, sol, ts, t_old, ev, G, absG, F, G_all) -> None:
        """The crossings of events ``ev`` on their samples G (|G| ``absG``, significant signs
        F; ``G_all`` every event's), refined; their plateaus' tops and last signs updated."""
        n_ev, width = G.shape
        # the sign of the last significant sample up to each one (the one before the block
        # first), forward-filled across insignificant samples where a row has them
        F = np.hstack([self.prev_sign[ev, None], F])
        holes = np.flatnonzero((F == 0).any(axis=1))
        if len(holes):
            sub = F[holes]
            at = np.where(sub != 0, np.arange(width + 1), 0)
            np.maximum.accumulate(at, axis=1, out=at)
            F[holes] = np.take_along_axis(sub, at, axis=1)
        # a crossing at each significant sample whose sign differs from the last one's
        kl, c = np.nonzero((F[:, 1:] != F[:, :-1]) & (F[:, :-1] != 0))
        g_c = G[kl, c]
        # the largest |g| of each plateau: from the row's start (or a crossing) to the next
        starts = np.concatenate([np.arange(n_ev) * width, kl * width + c])
        kind = np.concatenate([np.zeros(n_ev, dtype=np.int8), np.ones(len(kl), dtype=np.int8)])
        order = np.lexsort((kind, starts))
        starts, kind = starts[order], kind[order]
        length = np.diff(np.append(starts, n_ev * width))
        top = np.where(length > 0, np.maximum.reduceat(absG.ravel(), starts), 0.0)
        # each crossing's plateau before it is the segment before its own start
        where = np.flatnonzero(kind == 1)
        before_top = top[where - 1].copy()
        first = kind[where - 1] == 0  # the row's first crossing: with what came before
        carry = self.carry[ev]
        before_top[first] = np.maximum(before_top[first], carry[kl[first]])
        row_seg = np.flatnonzero(kind == 0)
        last_seg = np.append(row_seg[1:], len(starts)) - 1  # each row's last segment
        has = last_seg > row_seg
        self.carry[ev] = np.where(has, top[last_seg], np.maximum(carry, top[row_seg]))
        self.prev_sign[ev] = F[:, -1]
        k = ev[kl]  # the events of the crossings
        # refine the crossings in the event's direction, between the last sample of the other
        # sign and the next one (all in one step of this block)
        d = self.directions[k]
        match = (d == 0) | (np.sign(g_c) == d)
        # a mass's acceleration crossing either way may hide a dip of its velocity through 0
        # between two samples (a graze): those are refined too, and looked into below
        refine = match | (self.partner[k] >= 0)
        roots, values = np.full(len(k), np.nan), np.full(len(k), np.nan)
        ml, mc = kl[refine], c[refine]
        mk = ev[ml]
        if len(mk):
            # the bracket: the last sample of the other sign before the crossing, and the next
            lo = mc - 1
            sign = np.sign(G[ml, mc])
            other = np.sign(G[ml, np.maximum(lo, 0)]) == -sign
            far = np.flatnonzero((lo >= 0) & ~other)  # insignificant samples in between
            if len(far):
                rows = G[ml[far]]
                before = np.arange(width)[None, :] < mc[far, None]
                opposite = (np.sign(rows) == -sign[far, None]) & before
                last = width - 1 - np.argmax(opposite[:, ::-1], axis=1)
                lo[far] = np.where(opposite.any(axis=1), last, -1)
            t_lo = np.where(lo >= 0, ts[np.maximum(lo, 0)], t_old[0])
            g_lo = np.where(lo >= 0, G[ml, np.maximum(lo, 0)], self.edge_g[mk])
            hi = lo + 1
            t_hi, g_hi = ts[hi], G[ml, hi]
            # no sign left at the block's start: the change was in a stretch of noise before
            flat = (lo < 0) & (np.sign(g_lo) == np.sign(g_hi))
            r = np.where(flat, t_old[0], t_lo)
            go = np.flatnonzero(~flat & (g_lo != 0))
            step = np.maximum(hi, 0) // self.per_step  # the step each bracket lies in
            arrays = stacked(sol) if self.affine is not None else None
            if arrays is not None:  # the events' own polynomials on each bracket's step
                form, starts, hs, y_old, coef = arrays
                Rg, g0, Rv, v0 = self.affine
                gy, gc = _poly(Rg, g0, mk, step, y_old, coef)

                def g(tt, j):
                    s, jj = step[go[j]], go[j]
                    return rk_rows(form, tt, starts[s], hs[s], gy[jj], gc[jj])

                def value(tt):
                    vy, vc = _poly(Rv, v0, mk, step, y_old, coef)
                    return rk_rows(form, tt, starts[step], hs[step], vy, vc)

            else:

                def g(tt, j):
                    ids = np.arange(len(j))
                    return self.table.values(tt, Pairs(sol, tt), mk[go[j]], ids)[0]

                def value(tt):
                    return self.table.values(tt, Pairs(sol, tt), mk, np.arange(len(mk)))[1]

            if len(go):
                r[go] = illinois(
                    g,
                    t_lo[go],
                    t_hi[go],
                    g_lo[go],
                    g_hi[go],
                    subset=True,
                    noise=ROUND_OFF * self.scale[mk[go]],
                )
            v = value(r)
            if arrays is not None:
                self._grazes(G_all, mk, lo, hi, r, v, step, t_lo, t_hi, arrays)
            keep = match[refine]
            roots[match], values[match] = r[keep], v[keep]
        self.found.append((k, np.sign(g_c), before_top, roots, values))

    def _grazes(self, G_all, ev, lo, hi, t_star, v_star, step, t_lo, t_hi, arrays) -> None:
        """Crush peaks between two samples of a mass's velocity of one sign: its acceleration
        crosses 0 between them (events ``ev``, at ``t_star`` within [t_lo, t_hi]) where the
        velocity ``v_star`` has the other sign, so the velocity falls through 0 before the
        extremum (a minimum) or after it (a maximum).  Refined on the velocity's polynomial;
        kept at the end where the dip and the samples around it rise above the final floor."""
        crush = self.partner[ev]
        inside = (crush >= 0) & np.isfinite(t_star)  # [lo, hi]: two samples in a row
        j = np.flatnonzero(inside)
        if not len(j):
            return
        kc, lo_j, hi_j = crush[j], lo[j], hi[j]
        # a bracket from the block's start: its sample is the last block's end (edge_g)
        v_lo = np.where(lo_j >= 0, G_all[kc, np.maximum(lo_j, 0)], self.edge_g[kc])
        v_hi, v_s = G_all[kc, hi_j], v_star[j]
        before = (v_lo > 0) & (v_hi > 0) & (v_s < 0)  # a minimum below 0: falls before it
        after = (v_lo < 0) & (v_hi < 0) & (v_s > 0)  # a maximum above 0: falls after it
        j, kc = j[before | after], kc[before | after]
        if not len(j):
            return
        first = before[before | after]
        v_lo, v_hi, v_s = v_lo[before | after], v_hi[before | after], v_star[j]
        a = np.where(first, t_lo[j], t_star[j])
        b = np.where(first, t_star[j], t_hi[j])
        g_a, g_b = np.where(first, v_lo, v_s), np.where(first, v_s, v_hi)
        form, starts, hs, y_old, coef = arrays
        Rg, g0, Rv, v0 = self.affine
        st = step[j]
        gy, gc = _poly(Rg, g0, kc, st, y_old, coef)

        def g(tt, i):
            return rk_rows(form, tt, starts[st[i]], hs[st[i]], gy[i], gc[i])

        root = illinois(g, a, b, g_a, g_b, subset=True, noise=ROUND_OFF * self.scale[kc])
        xy, xc = _poly(Rv, v0, kc, st, y_old, coef)
        x = rk_rows(form, root, starts[st], hs[st], xy, xc)
        least = np.minimum(np.minimum(np.abs(v_lo), np.abs(v_hi)), np.abs(v_s))
        self.grazes.append((kc, root, x, least))

    # -- the end ---------------------------------------------------------------------------
    def finish(self) -> Streamed:
        self._block()
        n_ev = len(self.first)
        end_state = self._full(self.y_last[:, None])
        _, last = self.table.values(np.array([self.t_last]), end_state)
        floor = NOISE * np.maximum(self.scale, 1e-300)
        crossings = _with_grazes(_kept(self.found, self.carry, floor, n_ev), self.grazes, floor)
        return Streamed(
            np.concatenate(self.out_t),
            np.hstack(self.out_Y),
            crossings,
            self.first,
            last[:, 0],
            self.t_last,
        )


class _Padded:
    """A block's OdeSolution whose whole states come padded to the layout of ``ode.y0`` (the
    energy rows zero: no event reads them), read row by row as :class:`Pairs` does."""

    def __init__(self, sol, size: int) -> None:
        self.sol, self.size = sol, size
        self.ts, self.interpolants = sol.ts, sol.interpolants

    def __call__(self, t) -> np.ndarray:
        S = self.sol(t)
        out = np.zeros((self.size, S.shape[1]))
        out[: S.shape[0]] = S
        return out


def _kept(found: list[tuple], carry: np.ndarray, floor: np.ndarray, n_ev: int):
    """Each event's (times, values) of the crossings that separate plateaus above its final
    ``floor`` of opposite signs: at each such change, the first crossing after the last
    plateau kept (it was refined when it is in the event's direction)."""
    if found:
        k, sign, top, roots, values = (np.concatenate(col) for col in zip(*found))
    else:
        k = np.zeros(0, dtype=np.int64)
        sign = top = roots = values = np.zeros(0)
    order = np.argsort(k, kind="stable")  # blocks in time order, events grouped
    k, sign, top, roots, values = k[order], sign[order], top[order], roots[order], values[order]
    # the plateaus of each event: before each crossing, and after the last (carry)
    counts = np.bincount(k, minlength=n_ev)
    lead = np.concatenate([[0], np.cumsum(counts)[:-1]])  # each event's first crossing
    m = len(k)
    p_event = np.concatenate([k, np.arange(n_ev)])
    p_top = np.concatenate([top, carry])
    # the sign of each plateau: the sign before crossing j is minus its sign after; the last
    # plateau has the sign after the event's last crossing
    p_sign = np.concatenate([-sign, np.zeros(n_ev)])
    with_any = counts > 0
    p_sign[m + np.flatnonzero(with_any)] = sign[lead[with_any] + counts[with_any] - 1]
    # the plateau's place in its event's sequence: crossing j's plateau comes right before it
    p_rank = np.concatenate([np.arange(m) - lead[k], counts])
    order = np.lexsort((p_rank, p_event))
    p_event, p_top, p_sign, p_rank = p_event[order], p_top[order], p_sign[order], p_rank[order]
    kept = np.flatnonzero((p_top > floor[p_event]) & (p_sign != 0))
    a, b = kept[:-1], kept[1:]
    change = (p_event[a] == p_event[b]) & (p_sign[a] != p_sign[b])
    # the crossing right after kept plateau a is crossing number p_rank[a] of its event
    ev, rank = p_event[a[change]], p_rank[a[change]]
    pick = lead[ev] + rank
    real = np.isfinite(roots[pick])  # in the event's direction
    ev, pick = ev[real], pick[real]  # grouped by event, in time order within each
    ends = np.cumsum(np.bincount(ev, minlength=n_ev)).tolist()
    roots, values = roots[pick], values[pick]
    # slices, not np.split: its Python loop costs ten times as much per event
    return [(roots[a:b], values[a:b]) for a, b in zip([0, *ends[:-1]], ends)]


def _partners(table, directions: np.ndarray) -> np.ndarray:
    """For each event, the crush event of the same mass when it is that mass's rebound (its
    acceleration: the velocity's rate), else -1."""
    out = np.full(len(table.p), -1)
    zero = table.ode.dae.n_nodes
    crush = np.flatnonzero(~table.rebound & (table.q == zero) & (directions < 0))
    of_node = dict(zip(table.p[crush].tolist(), crush.tolist()))
    for k in np.flatnonzero(table.rebound):
        out[k] = of_node.get(int(table.p[k]), -1)
    return out


def _with_grazes(crossings: list, grazes: list[tuple], floor: np.ndarray) -> list:
    """``crossings`` (per event: times, values) with the grazes whose dip rises above the
    event's final ``floor``, in time order."""
    if not grazes:
        return crossings
    ev, times, values, least = (np.concatenate(col) for col in zip(*grazes))
    keep = least > floor[ev]
    for k in np.unique(ev[keep]):
        mine = keep & (ev == k)
        t = np.concatenate([crossings[k][0], times[mine]])
        v = np.concatenate([crossings[k][1], values[mine]])
        order = np.argsort(t, kind="stable")
        crossings[k] = (t[order], v[order])
    return crossings


def _affine(table):
    """Each built-in event's function and value as affine maps of the motion states s:
    ``g = Rg s + g0``, ``value = Rv s + v0`` (sparse, one row per event), or None when one
    needs the network evaluated.  A crush of node p (less node q) reads v and x rows, a node at
    rest contributing 0 and its position; a rebound's acceleration is the row of J s + b."""
    rows = np.arange(len(table.p))
    if not len(rows) or not table._direct(rows).all():
        return None
    n = table.ode.n_motion
    gi, gj, gd, vi, vj, vd = ([] for _ in range(6))
    g0, v0 = np.zeros(len(rows)), np.zeros(len(rows))
    crush = ~table.rebound
    for node, sign in ((table.p, 1.0), (table.q, -1.0)):
        vr, xr = table._vrow[node], table._xrow[node]
        on = crush & (vr >= 0)
        gi.append(rows[on]), gj.append(vr[on]), gd.append(np.full(on.sum(), sign))
        on = crush & (xr >= 0)
        vi.append(rows[on]), vj.append(xr[on]), vd.append(np.full(on.sum(), sign))
        rest = crush & (xr < 0)
        v0[rest] += sign * table._x_still[node[rest]]
    reb = rows[table.rebound]
    if len(reb):
        vr = table._vrow[table.p[reb]]
        Jr = table._J[vr].tocoo()
        gi.append(reb[Jr.row]), gj.append(Jr.col), gd.append(Jr.data)
        g0[reb] = table._b[vr]
        vi.append(reb), vj.append(vr), vd.append(np.ones(len(reb)))

    def matrix(i, j, d):
        shape = (len(rows), n)
        return sp.csr_matrix((np.concatenate(d), (np.concatenate(i), np.concatenate(j))), shape)

    return matrix(gi, gj, gd), g0, matrix(vi, vj, vd), v0


def _poly(R, r0, ev, step, y_old, coef) -> tuple[np.ndarray, np.ndarray]:
    """The interpolant of ``R s + r0`` for event ``ev[j]`` on step ``step[j]``: its value at
    the step's start (j,) and its coefficients (j, K), as :func:`rk_rows` reads them."""
    rows = R[ev]
    owner = np.repeat(np.arange(len(ev)), np.diff(rows.indptr))
    at = step[owner]
    y = np.bincount(owner, rows.data * y_old[at, rows.indices], len(ev)) + r0[ev]
    terms = coef[at, rows.indices, :] * rows.data[:, None]
    c = np.stack([np.bincount(owner, terms[:, i], len(ev)) for i in range(coef.shape[2])], 1)
    return y, c


def _at_fractions(sol, t_old: np.ndarray, h: np.ndarray, theta: np.ndarray, steps=None):
    """Motion states at ``t_old + theta h`` of steps ``steps`` of ``sol`` (default: every
    step; ``theta`` (m,) for all of them or (len(steps), m) each), (n, B, m): the explicit
    Runge-Kutta and BDF interpolants stacked and evaluated at once, others step by step."""
    every = steps is None
    steps = np.arange(len(t_old)) if every else np.asarray(steps)
    theta = np.broadcast_to(theta, (len(steps), np.shape(theta)[-1]))
    arrays = stacked(sol)
    if arrays is None:
        parts = [sol.interpolants[i](t_old[i] + th * h[i]) for i, th in zip(steps, theta)]
        return np.stack(parts, axis=1)
    kind, shift, hs, y_old, coef = arrays  # y_old (B, n), coef (B, n, K)
    m = theta.shape[1]
    if kind == "bdf":  # base + D [p_1, p_2, ...]: the products of (t - shift_i) / denom_i
        t = (t_old[steps, None] + theta * h[steps, None])[:, None, :]
        p = np.cumprod((t - shift[steps, :, None]) / hs[steps, :, None], axis=1)  # (B, K, m)
        out = np.empty((len(steps), m, y_old.shape[1]))
        cT = coef.transpose(0, 2, 1)  # (B, K, n), contiguous (see interpolants._bdf_arrays)
        for j, s in enumerate(steps):  # B small products: numpy's batched matmul is slower
            out[j] = p[j].T @ cT[s]
        out += y_old[steps, None, :]
        return out.transpose(2, 0, 1)
    if kind == "rk":  # y_old + h Q [x, x^2, ...]
        K = coef.shape[2]
        if every:  # one product, in the caller's layout (see interpolants.stacked)
            by_state = coef.transpose(1, 0, 2)  # (n, B, K), contiguous
            n, B = by_state.shape[:2]
            powers = theta[0][None, :] ** np.arange(1, K + 1)[:, None]  # (K, m)
            out = (by_state.reshape(n * B, K) @ powers).reshape(n, B, -1)
            out *= hs[None, :, None]
            out += y_old.T[:, :, None]
            return out
        powers = theta[:, None, :] ** np.arange(1, K + 1)[None, :, None]  # (B, K, m)
        out = np.stack([coef[s] @ pw for s, pw in zip(steps, powers)])
        out *= hs[steps, None, None]
        out += y_old[steps][:, :, None]
        return out.transpose(1, 0, 2)
    y_old, coef = y_old[steps], coef[steps]
    K = coef.shape[2]  # DOP853's nested form, as scipy evaluates it
    th = theta[:, None, :]
    out = np.zeros((*y_old.shape, m))
    for i in range(K - 1, -1, -1):
        out = (out + coef[:, :, i, None]) * (th if (K - 1 - i) % 2 == 0 else 1 - th)
    out = out + y_old[:, :, None]
    return out.transpose(1, 0, 2)
