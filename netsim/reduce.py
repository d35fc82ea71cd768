"""Reduction of a network's DAE to an explicit ODE ``y' = f(t, y)`` (the numerical part).

The roles of the nodes come from :mod:`netsim.structure` (inertial, first-order, algebraic,
floating groups of first-order nodes, parked, linked); the state layout from
:mod:`netsim.layout`.  The zero-mass balances ``0 = F_Z(x, v, z, t)`` are solved inside the
right-hand side for ``u = (w, x_R, x_A)``: the velocities of the first-order states (relative
to their root in a floating group), the positions of the floating groups' roots and those of
the algebraic nodes, by Newton's method with the elements' Jacobians; for linear networks the
Jacobian is factored once and one step is exact.  The energy quadratures are
integrated with the motion, so the balance is as accurate as the motion.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from netsim.assemble import DAE
from netsim.elements.base import small_dense
from netsim.errors import ReductionError, SolverError
from netsim.layout import StateLayout
from netsim.memo import StructureMemo
from netsim.structure import (
    Roles,
    check_structure,
    classify,
    names_of,
    quoted,
    roles_key,
)


class _Singular(Exception):
    """A factorisation met a (numerically) singular matrix."""


class DenseLU:
    """LU factors of a small dense matrix with the ``solve`` method of SuperLU (LAPACK's getrf
    and getrs called directly: scipy.linalg's wrappers cost several times the work at the size
    of the zero-mass balances)."""

    def __init__(self, a: np.ndarray) -> None:
        # a singular matrix (info > 0) is diagnosed by the caller, from the factor's diagonal
        self.lu, self.piv, _ = scipy.linalg.lapack.dgetrf(np.asarray(a, dtype=float))

    def solve(self, b: np.ndarray) -> np.ndarray:
        return scipy.linalg.lapack.dgetrs(self.lu, self.piv, np.asarray(b, dtype=float))[0]


class ReducedODE:
    """The explicit ODE of a DAE, with the maps back to every node's motion.

    Attributes: ``dae``, ``roles``, ``layout`` (the :class:`StateLayout` of ``y``), ``y0``
    (initial state).  ``park``: the DAE of one combination of element modes, in which
    zero-mass nodes that nothing acts on are parked (see :mod:`netsim.structure`); its
    initial values are the state reached, not the user's.

    The zero-mass unknowns are ``u = (w, x_R, x_A)``: ``w`` the velocities of the first-order
    states (for a member of a floating group, relative to its root: the rate of its state),
    ``x_R`` the positions of the floating groups' roots (each moves its whole group) and ``x_A``
    those of the algebraic nodes.
    """

    def __init__(self, dae: DAE, park: bool = False) -> None:
        self.dae = dae
        r = classify(dae, park)
        z0 = dae.initial_states()
        if len(r.roots):
            r = _confirm_groups(dae, r, z0)
        self.roles = r
        check_structure(dae, r)
        n = dae.n_nodes
        self.nI, self.n1, self.n0 = len(r.inertial), len(r.first_order), len(r.algebraic)
        S = self._S = r.first_order_states
        self.nS, self.nR = len(S), len(r.roots)
        self.nz = dae.n_states
        self.layout = StateLayout(self.nI, self.nS, self.nz)
        self.n_motion = self.layout.n_motion
        self.linear = all(g.linear for g in dae.groups)
        self._Z = r.zero_mass
        # the zero-mass balances are linear in u when every element on a zero-mass node is
        # (a nonlinear element elsewhere does not depend on u): one exact step, factored once
        on_z = np.zeros(n, dtype=bool)
        on_z[self._Z] = True
        owner = dae.links.master if dae.links is not None else np.arange(n)
        self._u_linear = all(g.linear for g in dae.groups if on_z[owner[g.nodes]].any())
        # members of floating groups among the states, and their roots' places in x_R
        self._mem = np.flatnonzero(r.root_of[S] >= 0)
        self._mem_nodes = S[self._mem]
        self._mem_root = np.searchsorted(r.roots, r.root_of[self._mem_nodes])
        # nodes whose velocity complete() does not give (it is a derivative along the motion)
        self._implicit = np.concatenate([r.algebraic, r.roots, self._mem_nodes])
        # Mass matrix of inertial nodes: diagonal unless inerters couple nodes.
        self._m_diag, M_II = _inertial_mass(dae.M, r.inertial)
        self._M_lu = None if M_II is None else _factor_mass(dae, r.inertial, M_II)
        self._alg_power = _check_algebraic_attachments(dae, r, self._implicit)
        # Selection matrices from y (motion part) and u to full node vectors.
        self._Px, self._Pv, self._Eu_x, self._Eu_v, self._Eu = _selections(r, n)
        nu = self.nS + self.nR + self.n0
        self._u_lu = None
        self._u_lu_regular = None
        self._Fu = None  # dF/du (all nodes), constant for linear networks
        self._jxv: tuple | None = None  # (dF/dx, dF/dv) of a linear network (see _factor_u)
        self._jac_const = None
        self._maps: tuple | None = None  # (X, V) of the node motion, with _jac_const
        self._lean: tuple | None = None  # see _lean_parts: computed on the first rhs call
        x = dae.x0.copy()[:, None]
        v = np.where(dae.fixed, 0.0, dae.v0)[:, None]
        v[self._Z] = 0.0
        t0 = np.zeros(1)
        q0 = self._states_q(dae.x0)
        x[S, 0] = q0
        if nu:
            self._factor_u(x, v, z0[:, None], t0)
        guess = self._unknowns(dae.x0, dae.v0)
        self._u_last = guess
        u0 = self._solve_u(t0, x, v, z0[:, None], guess)[:, 0]
        self._u_last = u0[:, None]
        self.y0 = self.layout.pack(dae.x0[r.inertial], dae.v0[r.inertial], q0, z0, [0.0, 0.0])
        self._check_initial(u0)

    def _unknowns(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """u (n_u, 1) of node positions x [m] and velocities v [m/s] (n_nodes,)."""
        r = self.roles
        w = v[self._S].copy()
        w[self._mem] -= v[r.root_of[self._mem_nodes]]
        return np.concatenate([w, x[r.roots], x[r.algebraic]])[:, None]

    def _states_q(self, x: np.ndarray) -> np.ndarray:
        """The first-order states of node positions x [m] (n_nodes,): positions, relative to
        their root for members of floating groups."""
        q = x[self._S].copy()
        q[self._mem] -= x[self.roles.root_of[self._mem_nodes]]
        return q

    def restart(self, x: np.ndarray, v: np.ndarray, z: np.ndarray, energies) -> np.ndarray:
        """Set ``y0`` to the state of node positions ``x`` [m], velocities ``v`` [m/s] (every
        node), internal states ``z`` and energies [J] reached at the end of a previous segment;
        parked nodes stay where they are.  Returns ``y0``."""
        r = self.roles
        self.dae.x0[r.parked] = x[r.parked]
        # the elements' held values (a permanent set) may have changed since: b with them
        self._lean = None
        self._u_last = self._unknowns(x, v)
        self.y0 = self.layout.pack(x[r.inertial], v[r.inertial], self._states_q(x), z, energies)
        return self.y0

    # -- building full node vectors from states (columns are instants) ----------------------
    def _split(self, Y: np.ndarray, t: np.ndarray):
        """(x, v, z) from the states; members of floating groups hold their relative positions
        (``_set_u`` adds their root's), and the zero-mass velocities are not yet set."""
        r, lay = self.roles, self.layout
        k = Y.shape[1]
        x = np.repeat(self.dae.x0[:, None], k, axis=1)
        v = np.zeros((self.dae.n_nodes, k))
        x[r.inertial] = Y[lay.x_I]
        v[r.inertial] = Y[lay.v_I]
        x[self._S] = Y[lay.x_Z1]
        for i, motion in self.dae.prescribed.items():
            x[i], v[i], _ = motion.at(t)
        return x, v, Y[lay.z]

    def _set_u(self, x, v, u, q):
        """Write u into the node vectors; ``q``: the relative positions of the floating groups'
        members (their states).  A root's velocity stays 0 and its members' are relative to it:
        the rate elements of a floating group see only relative velocities."""
        r = self.roles
        v[self._S] = u[: self.nS]
        xR = u[self.nS : self.n1]
        x[r.roots] = xR
        x[self._mem_nodes] = q + xR[self._mem_root]
        x[r.algebraic] = u[self.n1 :]

    def _u_jacobian(self, x, v, z, t):
        jx, jv = self.dae.jacobians(x, v, z, t)
        if isinstance(jx, np.ndarray):  # a small network: the selections are dense too
            Ex, Ev = self._Eu[:2]
            return jx @ Ex + jv @ Ev, jx, jv
        return (jx @ self._Eu_x + jv @ self._Eu_v).tocsr(), jx, jv

    def _factor_u(self, x, v, z, t, newton: bool = False):
        """LU of dF_Z/du at one instant; a singular one is a ReductionError naming nodes.

        ``newton``: the factor serves a Newton step of a nonlinear network during the run, where
        a singular Jacobian is a property of the iterate (yielding elements have no stiffness),
        not of the network: the last regular factor serves instead (a chord step).
        """
        Fu, jx, jv = self._u_jacobian(x, v, z, t)
        if self.linear:  # constant: motion_jacobian takes them from here
            self._jxv = (jx, jv)
        Ju = Fu[self._Z]
        scale = max(1.0, float(abs(Ju).max()))
        try:
            lu = self._lu(Ju, scale)
            self._u_lu_regular = lu
        except _Singular:
            if not (newton and self._u_lu_regular is not None):
                dense = Ju if isinstance(Ju, np.ndarray) else Ju.toarray()
                self._raise_singular(dense if dense.shape[0] <= 2000 else None)
            return self._u_lu_regular
        if self._u_linear:
            self._u_lu, self._Fu = lu, small_dense(Fu)
        self._u_scale = scale  # size of the balances' terms per unit of u
        return lu

    @staticmethod
    def _lu(Ju, scale: float):
        if isinstance(Ju, np.ndarray):
            lu = DenseLU(Ju)
            diag = np.abs(np.diag(lu.lu))
        else:
            Ju = Ju.tocsc()
            try:
                lu = spla.splu(Ju)
                diag = np.abs(lu.U.diagonal())
            except RuntimeError:
                diag = np.zeros(1)
        if not (np.all(np.isfinite(diag)) and diag.min() > 1e-12 * scale):
            raise _Singular
        return lu

    def _raise_singular(self, dense):
        r = self.roles
        # the unknown each column of dF_Z/du belongs to: a root's column moves its group
        cols = np.concatenate([self._S, r.roots, r.algebraic])
        if dense is None:
            culprits = list(self._Z)
        else:
            null = np.abs(np.linalg.svd(dense)[2][-1])
            hit = cols[null > 1e-8 * null.max()]
            groups = np.isin(r.root_of, hit[np.isin(hit, r.roots)])
            culprits = sorted(set(hit) | set(np.flatnonzero(groups)))
        names = names_of(self.dae, culprits)
        raise ReductionError(
            f"the force balances of zero-mass node(s) {quoted(names)} are singular: they cannot "
            "be solved for the nodes' motion (elements with no stiffness or damping there, in "
            "the present state?); add a mass, or a spring or damper to a fixed or massive node",
            names,
        )

    def _solve_u(self, t, x, v, z, guess):
        """Solve the zero-mass balances for u (n_u, k), in place in x and v; return u."""
        if self.n1 + self.n0 == 0:
            return np.zeros((0, x.shape[1]))
        q = x[self._mem_nodes].copy()
        u = np.array(guess, dtype=float)
        self._set_u(x, v, u, q)
        Z = self._Z
        if self._u_linear:
            u -= self._u_lu.solve(self.dae.forces(x, v, z, t)[Z])
            self._set_u(x, v, u, q)
            return u
        for j in range(x.shape[1]):  # Newton, one instant at a time
            xj, vj, zj, tj = x[:, j : j + 1], v[:, j : j + 1], z[:, j : j + 1], t[j : j + 1]
            qj = q[:, j : j + 1]
            g = self.dae.forces(xj, vj, zj, tj)[Z]
            for _ in range(60):
                lu = self._factor_u(xj, vj, zj, tj, newton=True)
                # round-off of the balances: their terms are about |dF/du| |u| in size
                tol = 1e-11 * self._u_scale * max(1.0, float(np.max(np.abs(u[:, j]))))
                if np.max(np.abs(g)) <= tol:
                    break
                step = lu.solve(g)
                norm = np.max(np.abs(g))
                for _ in range(20):  # backtrack: a kinked law can make a full step overshoot
                    trial = u[:, j : j + 1] - step
                    self._set_u(xj, vj, trial, qj)
                    g_new = self.dae.forces(xj, vj, zj, tj)[Z]
                    if np.max(np.abs(g_new)) <= norm:  # flat (yielding) stretches: move on
                        break
                    step = step / 2
                u[:, j : j + 1] = trial
                g = g_new
                if np.max(np.abs(g)) <= tol:
                    break
            else:
                raise SolverError(
                    f"t = {tj[0]:.6g} s: Newton's method on the zero-mass balances did not "
                    "converge; check the nonlinear elements' laws, or add small masses"
                )
        return u

    def _check_initial(self, u0):
        """Refuse a given x0 or v0 of a zero-mass node that its force balance contradicts."""
        dae, r = self.dae, self.roles
        plain = np.flatnonzero(r.root_of[self._S] < 0)  # the states not in a floating group
        checks = [
            (self._S[plain], u0[plain], dae.v0_given, dae.v0, "v0", "m/s"),
            (r.roots, u0[self.nS : self.n1], dae.x0_given, dae.x0, "x0", "m"),
            (r.algebraic, u0[self.n1 :], dae.x0_given, dae.x0, "x0", "m"),
        ]
        grouped = np.flatnonzero(r.root_of >= 0)
        if dae.v0_given[grouped].any():  # their velocity is a derivative along the motion
            v = self.motion(np.zeros(1), self.y0[:, None])[1][:, 0]
            checks.append((grouped, v[grouped], dae.v0_given, dae.v0, "v0", "m/s"))
        for nodes, values, given, user, label, unit in checks:
            for i, val in zip(nodes, values):
                if given[i] and abs(user[i] - val) > 1e-9 * max(1.0, abs(val)):
                    raise ReductionError(
                        f"node '{dae.node_names[i]}': {label} = {user[i]:g} {unit} is "
                        f"inconsistent with its force balance, which gives {val:.6g} {unit} "
                        f"(a zero-mass node's {label} follows from the network): remove {label}",
                        [dae.node_names[i]],
                    )

    # -- the ODE --------------------------------------------------------------------------------
    def complete(self, t: np.ndarray, Y: np.ndarray):
        """Node positions, velocities (n_nodes, k), internal states and node forces at the k
        instants ``t`` (k,) with states ``Y`` (n_y, k).

        The velocities of algebraic nodes are 0 here, and those of a floating group's members
        relative to its root (see :meth:`_set_u`): :meth:`motion` gives the motion's own."""
        x, v, z = self._split(Y, np.asarray(t, dtype=float))
        if self.n1 + self.n0:
            if self._u_linear:
                # The balances are linear in u: one evaluation at u = 0, then correct F.
                k = Y.shape[1]
                q = x[self._mem_nodes].copy()
                self._set_u(x, v, np.zeros((len(self._Z), k)), q)
                F = self.dae.forces(x, v, z, t)
                du = -self._u_lu.solve(F[self._Z])
                self._set_u(x, v, du, q)
                self.dae.follow(x, v)
                return x, v, z, F + self._Fu @ du
            guess = self._u_last if Y.shape[1] == 1 else np.repeat(self._u_last, Y.shape[1], 1)
            u = self._solve_u(t, x, v, z, guess)
            self._u_last = u[:, -1:]
        self.dae.follow(x, v)
        return x, v, z, self.dae.forces(x, v, z, t)

    def accelerations(self, F: np.ndarray) -> np.ndarray:
        """Accelerations [m/s^2] of the inertial nodes from the node forces (n_nodes, k)."""
        FI = F[self.roles.inertial]
        if self._m_diag is not None:
            return FI / self._m_diag[:, None]
        return self._M_lu.solve(FI)

    def derivatives(self, t: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """dY/dt at k instants (columns)."""
        x, v, z, F = self.complete(t, Y)
        w = v[self._S].copy()  # the rates of the first-order states
        diss, src = self.dae.powers(x, v, z, t)
        if self._alg_power:
            # a source on an algebraic node (or a member of a floating group) works at that
            # node's velocity, which complete() does not give: the derivative of its position
            # along the motion (which does not depend on it), by a central difference
            dY = self._motion_rates(t, x, v, w, z, F, diss, src)
            h = 1e-6
            xp = self.complete(t + h, Y + h * dY)[0]
            xm = self.complete(t - h, Y - h * dY)[0]
            imp = self._implicit
            v[imp] = (xp[imp] - xm[imp]) / (2 * h)
            self.dae.follow(x, v)
            diss, src = self.dae.powers(x, v, z, t)
        return self._motion_rates(t, x, v, w, z, F, diss, src)

    def _motion_rates(self, t, x, v, w, z, F, diss, src) -> np.ndarray:
        r = self.roles
        if self.dae.prescribed:
            a = np.zeros_like(x)
            for i, motion in self.dae.prescribed.items():
                a[i] = motion.at(t)[2]
            src = src + self.dae.driven_power(v, a, F)
        return np.vstack(
            [
                v[r.inertial],
                self.accelerations(F),
                w,
                self.dae.state_rates(x, v, z, t),
                diss[None, :],
                src[None, :],
            ]
        )

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """The ODE's right-hand side f(t, y) for solve_ivp."""
        if self._lean is None:
            self._lean = self._lean_parts()
        if self._lean:
            # a linear time-invariant network of masses (every node a state or at rest): the
            # motion rates are one sparse product; only the powers ask the elements
            J, b = self._lean
            tt = np.array([t])
            x, v, z = self._split(y[:, None], tt)
            diss, src = self.dae.powers(x, v, z, tt)
            return np.concatenate([J @ y[: self.n_motion] + b, diss, src])
        return self.derivatives(np.array([t]), y[:, None])[:, 0]

    def _lean_parts(self):
        """(J, b) of ``s' = J s + b`` when :meth:`rhs` may use them (else ()): linear, time
        invariant, no internal states, every free node inertial (no zero-mass unknowns, whose
        velocities the powers would need), no rigid links, and energies the last two states."""
        dae = self.dae
        ok = (
            self.linear
            and self.nz == 0
            and not dae.prescribed
            and dae.links is None
            and self.n1 + self.n0 == 0
            and len(self.roles.first_order) == 0
            and not self._alg_power
            and all(g.time_invariant for g in dae.groups)
            and self.layout.size == self.n_motion + 2
        )
        if not ok:
            return ()
        n = self.n_motion
        J = self.jac(0.0, self.y0)[:n, :n].tocsr()
        b = self.derivatives(np.zeros(1), np.zeros((len(self.y0), 1)))[:n, 0]
        return J, b

    def _minv(self, mat: sp.csr_matrix) -> sp.csr_matrix:
        if self._m_diag is not None:
            return (sp.diags(1.0 / self._m_diag) @ mat).tocsr()
        r = self.roles
        M_II = self.dae.M[r.inertial][:, r.inertial].tocsc()
        return sp.csr_matrix(spla.spsolve(M_II, mat.tocsc()))

    @property
    def has_jacobian(self) -> bool:
        """Analytic Jacobians are written for networks without internal element states."""
        return self.nz == 0

    def jac(self, t: float, y: np.ndarray) -> sp.csr_matrix:
        """Sparse Jacobian of :meth:`rhs` (energy quadratures get zero rows: nothing uses them).

        With u(y) the zero-mass unknowns, du/dy = -(dF_Z/du)^-1 dF_Z/dy (implicit function
        theorem); node motion is then x = Px y + Eu_x u, v = Pv y + Eu_v u (no balance depends
        on the velocity of a floating group as a whole, which v leaves out).
        """
        if self._jac_const is not None:
            return self._jac_const
        tt = np.array([t])
        x, v, z, _ = self.complete(tt, y[:, None])
        Fu, jx, jv = (sp.csr_matrix(m) for m in self._u_jacobian(x, v, z, tt))
        r, Z = self.roles, self._Z
        if self.n1 + self.n0:
            Gy = (jx[Z] @ self._Px + jv[Z] @ self._Pv).tocsr()
            D = -_sparse_solve(Fu[Z], Gy)
            X = self._Px + self._Eu_x @ D
            V = self._Pv + self._Eu_v @ D
        else:
            X, V = self._Px, self._Pv
        dF = (jx @ X + jv @ V).tocsr()
        J = sp.vstack([V[r.inertial], self._minv(dF[r.inertial]), V[self._S]])
        n_rest = self.layout.size - self.n_motion
        J = sp.bmat([[J, None], [None, sp.csr_matrix((n_rest, n_rest))]]).tocsr()
        if self.linear:
            self._jac_const, self._maps = J, (X.tocsr(), V.tocsr())
        return J

    def motion_maps(self):
        """(X, x_c, V, v_c) with node positions ``x = X s + x_c`` [m] and velocities
        ``v = V s + v_c`` [m/s] (as :meth:`complete` gives them) of the motion states s, for a
        linear time-invariant network without rigid links or sources on algebraic nodes;
        else None.  The powers along a run then cost two sparse products."""
        from netsim.linear import is_lti

        if not is_lti(self) or self.dae.links is not None or self._alg_power:
            return None
        if getattr(self, "_maps", None) is None:
            self.jac(0.0, self.y0)
        X, V = self._maps
        x, v, _, _ = self.complete(np.zeros(1), np.zeros((self.layout.size, 1)))
        return X, x[:, 0], V, v[:, 0]

    def motion_jacobian(self, t: float = 0.0) -> np.ndarray:
        """The motion block of :meth:`jac` at ``t`` [s] and ``y0`` as a dense array
        (n_motion, n_motion) [1/s, 1/s^2]: built dense for small networks, where the elements'
        Jacobians are dense (the exact path asks for it once a run, and the sparse assembly
        costs a millisecond at the size of the paper's models)."""
        n = self.n_motion
        if self._jxv is not None and self._Fu is not None:  # linear: taken at the start
            (jx, jv), Fu = self._jxv, self._Fu
        else:
            tt = np.array([float(t)])
            x, v, z, _ = self.complete(tt, self.y0[:, None])
            Fu, jx, jv = self._u_jacobian(x, v, z, tt)
        if not isinstance(jx, np.ndarray):
            return self.jac(t, self.y0)[:n, :n].toarray()
        Ex, Ev, Px, Pv = (m.toarray() if sp.issparse(m) else m for m in self._Eu)
        if self.n1 + self.n0:
            Z = self._Z
            D = -np.linalg.solve(Fu[Z], jx[Z] @ Px + jv[Z] @ Pv)
            Px, Pv = Px + Ex @ D, Pv + Ev @ D
        dF = jx @ Px + jv @ Pv
        r = self.roles
        if self._m_diag is not None:
            acc = dF[r.inertial] / self._m_diag[:, None]
        else:
            acc = self._M_lu.solve(dF[r.inertial])
        return np.vstack([Pv[r.inertial], acc, Pv[self._S]])

    # -- outputs ---------------------------------------------------------------------------------
    def motion(self, t: np.ndarray, Y: np.ndarray, h: float = 1e-6):
        """(x, v, a, z) of every node at the k instants ``t`` with states ``Y`` (n_y, k).

        Velocities of algebraic nodes and of floating groups' members, and accelerations of
        zero-mass nodes, are derivatives along the trajectory, by a central difference over
        ``t +/- h`` with ``Y +/- h Y'`` (the path's second-order terms cancel, so the error is
        O(h^2)).  Linked nodes move with their masters.
        """
        x, v, z, F = self.complete(t, Y)
        a = np.zeros_like(x)
        r = self.roles
        if len(r.inertial):
            a[r.inertial] = self.accelerations(F)
        for i, motion in self.dae.prescribed.items():
            a[i] = motion.at(t)[2]
        if self.n0 or self.n1:
            f = self.derivatives(t, Y)
            vp = self._velocity(t + h, Y + h * f, h)
            vm = self._velocity(t - h, Y - h * f, h)
            if len(self._implicit):
                v[self._implicit] = self._velocity(t, Y, h)[self._implicit]
            a[self._Z] = (vp[self._Z] - vm[self._Z]) / (2 * h)
        self.dae.follow(x, v, a)
        return x, v, a, z

    def _velocity(self, t, Y, h):
        x, v, _, _ = self.complete(t, Y)
        if len(self._implicit):
            f = self.derivatives(t, Y)
            imp = self._implicit
            xp = self.complete(t + h, Y + h * f)[0]
            xm = self.complete(t - h, Y - h * f)[0]
            v[imp] = (xp[imp] - xm[imp]) / (2 * h)
        return v


def _sparse_solve(A: sp.spmatrix, B: sp.csr_matrix, block: int = 256) -> sp.csr_matrix:
    """A^-1 B for a square sparse A and a sparse B of many columns, sparse: a diagonal A
    (every zero-mass node's balance its own unknown, as in a Maxwell chain) by scaling the
    rows, otherwise an LU applied to blocks of ``block`` dense columns (scipy's spsolve takes
    a sparse right-hand side one column at a time, in Python: seconds for a thousand)."""
    A = sp.csr_matrix(A)
    diag = A.diagonal()
    if A.nnz == np.count_nonzero(diag) and np.all(diag != 0):
        return (sp.diags(1.0 / diag) @ B).tocsr()
    lu = spla.splu(A.tocsc())
    B = B.tocsc()
    parts = [
        sp.csc_matrix(lu.solve(B[:, lo : lo + block].toarray()))
        for lo in range(0, B.shape[1], block)
    ]
    return sp.hstack(parts, format="csr") if parts else sp.csr_matrix(B.shape)


_SELECTIONS: StructureMemo[tuple] = StructureMemo()  # by roles (see _selections)


def _selections(r: Roles, n: int) -> tuple:
    """(Px, Pv, Eu_x, Eu_v, (Eu_x, Eu_v, Px, Pv) dense when small) of roles ``r`` on ``n``
    nodes: the maps from the motion states and from the zero-mass unknowns u to every node's
    position and velocity.  They depend on the roles only: built once per roles
    (:mod:`netsim.memo`: a sweep's variants share them; nobody writes into them)."""
    return _SELECTIONS(n, lambda: (n, *roles_key(r)), lambda: _build_selections(r, n))


def _build_selections(r: Roles, n: int) -> tuple:
    S = r.first_order_states
    nI, nS, nR, n0 = len(r.inertial), len(S), len(r.roots), len(r.algebraic)
    n1 = len(r.first_order)
    n_motion = 2 * nI + nS
    mem_nodes = S[r.root_of[S] >= 0]
    mem_root = np.searchsorted(r.roots, r.root_of[mem_nodes])
    iy = np.arange(n_motion)
    Px = sp.csr_matrix(
        (
            np.ones(nI + nS),
            (np.concatenate([r.inertial, S]), np.concatenate([iy[:nI], iy[2 * nI :]])),
        ),
        shape=(n, n_motion),
    )
    Pv = sp.csr_matrix((np.ones(nI), (r.inertial, iy[nI : 2 * nI])), shape=(n, n_motion))
    nu = nS + nR + n0
    xR = nS + np.arange(nR)
    Eu_x = sp.csr_matrix(
        (
            np.ones(nR + len(mem_nodes) + n0),
            (
                np.concatenate([r.roots, mem_nodes, r.algebraic]),
                np.concatenate([xR, xR[mem_root], n1 + np.arange(n0)]),
            ),
        ),
        shape=(n, nu),
    )
    Eu_v = sp.csr_matrix((np.ones(nS), (S, np.arange(nS))), shape=(n, nu))
    return Px, Pv, Eu_x, Eu_v, tuple(small_dense(m) for m in (Eu_x, Eu_v, Px, Pv))


def _inertial_mass(M: sp.csr_matrix, inertial: np.ndarray):
    """(diagonal of the inertial nodes' mass matrix [kg], None) when it is diagonal (no inerter
    joins two of them), else (None, the matrix as CSC)."""
    M = M.tocsr()
    n = M.shape[0]
    rows, cols = np.repeat(np.arange(n), np.diff(M.indptr)), M.indices
    on = np.zeros(n, dtype=bool)
    on[inertial] = True
    coupled = (rows != cols) & (M.data != 0) & on[rows] & on[cols]
    if not coupled.any():
        diagonal = np.zeros(n)
        np.add.at(diagonal, rows[rows == cols], M.data[rows == cols])
        return diagonal[inertial], None
    return None, M[inertial][:, inertial].tocsc()


def _factor_mass(dae: DAE, inertial: np.ndarray, M_II: sp.csc_matrix):
    """LU of the inertial nodes' mass matrix; singular when an inerter joins nodes without
    mass of their own (their common motion has no inertia): refused, naming them."""
    try:
        return spla.splu(M_II)
    except RuntimeError:
        no_mass = [dae.node_names[i] for i in inertial if dae.mass[i] <= 0]
        raise ReductionError(
            f"node(s) {quoted(no_mass)} have inertia only through an inerter, which resists "
            "their relative motion but not their common one, so the mass matrix is singular: "
            "give one of them a mass",
            no_mass,
        ) from None


def _check_algebraic_attachments(dae: DAE, roles: Roles, implicit: np.ndarray) -> bool:
    """Refuse internal-state elements on the ``implicit`` nodes, whose velocity the reduction
    eliminates (algebraic nodes, and members of floating groups as a whole): their rates need
    it.  Say whether
    a source works on one, or an element whose power is not that of a plain spring or damper (a
    yielding spring dissipates at the node's velocity): see derivatives."""
    from netsim.elements.base import Element, TwoNodeElement

    algebraic = np.zeros(dae.n_nodes, dtype=bool)
    algebraic[implicit] = True
    power = False
    for g in dae.groups:
        # an element between members of one floating group sees only their relative motion,
        # which the reduction carries (a one-node element, a source, acts on the absolute one)
        group = roles.root_of[g.nodes]
        inside = (group[:, 0] >= 0) & np.all(group == group[:, :1], axis=1) & (group.shape[1] > 1)
        touch = algebraic[g.nodes].any(axis=1) & ~inside
        if not touch.any():
            continue
        if g.n_states:
            k = int(np.flatnonzero(touch)[0])
            nodes = [dae.node_names[i] for i in g.nodes[k] if algebraic[i]]
            raise ReductionError(
                f"element '{g.names[k]}' ({g.type_name}) has internal states and joins "
                f"zero-mass node(s) {quoted(nodes)} whose velocity the reduction eliminates "
                "(only springs hold them, or dampers that join only zero-mass nodes): give the "
                "node a small mass, or a damper to a mass or a fixed node",
                nodes,
            )
        cls = type(g)
        power = (
            power
            or cls.source_power is not Element.source_power
            or cls.dissipated_power
            not in (Element.dissipated_power, TwoNodeElement.dissipated_power)
        )
    return power


def _confirm_groups(dae: DAE, roles: Roles, z0: np.ndarray) -> Roles:
    """Keep the floating groups whose rate elements see only relative velocities, as every
    two-node element does: the balances' Jacobian dF/dv sums to zero over each group's columns
    (at the initial state).  A group that fails (an element type whose law depends on absolute
    velocities) is plain first-order."""
    x = dae.x0[:, None].copy()
    v = np.where(dae.fixed, 0.0, dae.v0)[:, None]
    _, jv = dae.jacobians(x, v, z0[:, None], np.zeros(1))
    jv = sp.csr_matrix(jv)
    members = np.flatnonzero(roles.root_of >= 0)
    G = sp.csr_matrix(
        (np.ones(len(members)), (members, np.searchsorted(roles.roots, roles.root_of[members]))),
        shape=(dae.n_nodes, len(roles.roots)),
    )
    # per group: the largest row sum over its columns, against the size of their entries
    common = abs(jv @ G).max(axis=0).toarray().ravel()
    scale = (abs(jv) @ G).max(axis=0).toarray().ravel()
    failed = roles.roots[common > 1e-12 * np.maximum(scale, 1e-300)]
    return roles.without_groups(failed) if len(failed) else roles


def reduce(dae: DAE) -> ReducedODE:
    """Classify, check and reduce ``dae``; raises ReductionError naming the nodes at fault.

    A network with discrete modes is checked as a whole (every element acting), then reduced
    in its initial modes, with the zero-mass nodes that nothing acts on in them parked.
    """
    if not dae.modal_groups:
        return ReducedODE(dae)
    whole = dae.with_every_element_acting()
    check_structure(whole, classify(whole))
    return ReducedODE(dae, park=True)
