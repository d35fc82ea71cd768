"""Reduction of a network's DAE to an explicit ODE ``y' = f(t, y)`` (the numerical part).

The roles of the nodes come from :mod:`netsim.structure` (inertial, first-order, algebraic,
parked); the state layout from :mod:`netsim.layout`.  The zero-mass balances
``0 = F_Z(x, v, z, t)`` are solved inside the right-hand side for ``u = (v of first-order
nodes, x of algebraic nodes)`` by Newton's method with the elements' Jacobians; for linear
networks the Jacobian is factored once and one step is exact.  The energy quadratures are
integrated with the motion, so the balance is as accurate as the motion.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from netsim.assemble import DAE
from netsim.elements.base import small_dense
from netsim.errors import ReductionError, SolverError
from netsim.layout import StateLayout
from netsim.structure import Roles, check_structure, classify, names_of, quoted


class _Singular(Exception):
    """A factorisation met a (numerically) singular matrix."""


class DenseLU:
    """LU factors of a small dense matrix with the ``solve`` method of SuperLU."""

    def __init__(self, a: np.ndarray) -> None:
        with warnings.catch_warnings():  # a singular matrix is diagnosed by the caller
            warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
            self.lu, self.piv = scipy.linalg.lu_factor(a, check_finite=False)

    def solve(self, b: np.ndarray) -> np.ndarray:
        return scipy.linalg.lu_solve((self.lu, self.piv), b, check_finite=False)


class ReducedODE:
    """The explicit ODE of a DAE, with the maps back to every node's motion.

    Attributes: ``dae``, ``roles``, ``layout`` (the :class:`StateLayout` of ``y``), ``y0``
    (initial state).  ``park``: the DAE of one combination of element modes, in which
    zero-mass nodes that nothing acts on are parked (see :mod:`netsim.structure`); its
    initial values are the state reached, not the user's.
    """

    def __init__(self, dae: DAE, park: bool = False) -> None:
        self.dae = dae
        self.roles = r = classify(dae, park)
        check_structure(dae, r)
        n = dae.n_nodes
        self.nI, self.n1, self.n0 = len(r.inertial), len(r.first_order), len(r.algebraic)
        self.nz = dae.n_states
        self.layout = StateLayout(self.nI, self.n1, self.nz)
        self.n_motion = self.layout.n_motion
        self.linear = all(g.linear for g in dae.groups)
        self._Z = r.zero_mass
        # Mass matrix of inertial nodes: diagonal unless inerters couple nodes.
        M_II = dae.M[r.inertial][:, r.inertial].tocsc()
        off_diag = (M_II - sp.diags(M_II.diagonal())).count_nonzero()
        self._m_diag = M_II.diagonal() if off_diag == 0 else None
        self._M_lu = None if off_diag == 0 else _factor_mass(dae, r.inertial, M_II)
        self._alg_power = _check_algebraic_attachments(dae, r)
        # Selection matrices from y (motion part) and u to full node vectors.
        iy = np.arange(self.n_motion)
        self._Px = sp.csr_matrix(
            (
                np.ones(self.nI + self.n1),
                (
                    np.concatenate([r.inertial, r.first_order]),
                    np.concatenate([iy[: self.nI], iy[2 * self.nI :]]),
                ),
            ),
            shape=(n, self.n_motion),
        )
        self._Pv = sp.csr_matrix(
            (np.ones(self.nI), (r.inertial, iy[self.nI : 2 * self.nI])), shape=(n, self.n_motion)
        )
        nu = self.n1 + self.n0
        self._Eu_x = sp.csr_matrix(
            (np.ones(self.n0), (r.algebraic, self.n1 + np.arange(self.n0))), shape=(n, nu)
        )
        self._Eu_v = sp.csr_matrix(
            (np.ones(self.n1), (r.first_order, np.arange(self.n1))), shape=(n, nu)
        )
        self._u_lu = None
        self._u_lu_regular = None
        self._u_zero = np.zeros((nu, 1))
        self._Fu = None  # dF/du (all nodes), constant for linear networks
        self._jac_const = None
        z0 = dae.initial_states()
        x = dae.x0.copy()[:, None]
        v = np.where(dae.fixed, 0.0, dae.v0)[:, None]
        v[self._Z] = 0.0
        t0 = np.zeros(1)
        if nu:
            self._factor_u(x, v, z0[:, None], t0)
        guess = np.concatenate([dae.v0[r.first_order], dae.x0[r.algebraic]])[:, None]
        self._u_last = guess
        u0 = self._solve_u(t0, x, v, z0[:, None], guess)[:, 0]
        self._u_last = u0[:, None]
        self._check_initial(u0)
        self.y0 = self.layout.pack(
            dae.x0[r.inertial], dae.v0[r.inertial], dae.x0[r.first_order], z0, [0.0, 0.0]
        )

    def restart(self, x: np.ndarray, v: np.ndarray, z: np.ndarray, energies) -> np.ndarray:
        """Set ``y0`` to the state of node positions ``x`` [m], velocities ``v`` [m/s] (every
        node), internal states ``z`` and energies [J] reached at the end of a previous segment;
        parked nodes stay where they are.  Returns ``y0``."""
        r = self.roles
        self.dae.x0[r.parked] = x[r.parked]
        self._u_last = np.concatenate([v[r.first_order], x[r.algebraic]])[:, None]
        self.y0 = self.layout.pack(x[r.inertial], v[r.inertial], x[r.first_order], z, energies)
        return self.y0

    # -- building full node vectors from states (columns are instants) ----------------------
    def _split(self, Y: np.ndarray, t: np.ndarray):
        r, lay = self.roles, self.layout
        k = Y.shape[1]
        x = np.repeat(self.dae.x0[:, None], k, axis=1)
        v = np.zeros((self.dae.n_nodes, k))
        x[r.inertial] = Y[lay.x_I]
        v[r.inertial] = Y[lay.v_I]
        x[r.first_order] = Y[lay.x_Z1]
        for i, motion in self.dae.prescribed.items():
            x[i], v[i], _ = motion.at(t)
        return x, v, Y[lay.z]

    def _set_u(self, x, v, u):
        v[self.roles.first_order] = u[: self.n1]
        x[self.roles.algebraic] = u[self.n1 :]

    def _u_jacobian(self, x, v, z, t):
        jx, jv = self.dae.jacobians(x, v, z, t)
        r = self.roles
        if isinstance(jx, np.ndarray):
            return np.hstack([jv[:, r.first_order], jx[:, r.algebraic]]), jx, jv
        Fu = sp.hstack([jv[:, r.first_order], jx[:, r.algebraic]]).tocsr()
        return Fu, jx, jv

    def _factor_u(self, x, v, z, t, newton: bool = False):
        """LU of dF_Z/du at one instant; a singular one is a ReductionError naming nodes.

        ``newton``: the factor serves a Newton step of a nonlinear network during the run, where
        a singular Jacobian is a property of the iterate (yielding elements have no stiffness),
        not of the network: the last regular factor serves instead (a chord step).
        """
        Fu, _, _ = self._u_jacobian(x, v, z, t)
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
        if self.linear:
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
        Z = self._Z
        if dense is None:
            culprits = list(Z)
        else:
            null = np.abs(np.linalg.svd(dense)[2][-1])
            culprits = list(Z[null > 1e-8 * null.max()])
        names = names_of(self.dae, culprits)
        raise ReductionError(
            f"the force balances of zero-mass node(s) {quoted(names)} are singular: dampers or "
            "springs joining only zero-mass nodes leave their motion undetermined; add a mass, "
            "or a spring or damper to a fixed or massive node",
            names,
        )

    def _solve_u(self, t, x, v, z, guess):
        """Solve the zero-mass balances for u (n_u, k), in place in x and v; return u."""
        if self.n1 + self.n0 == 0:
            return np.zeros((0, x.shape[1]))
        u = np.array(guess, dtype=float)
        self._set_u(x, v, u)
        Z = self._Z
        if self.linear:
            u -= self._u_lu.solve(self.dae.forces(x, v, z, t)[Z])
            self._set_u(x, v, u)
            return u
        for j in range(x.shape[1]):  # Newton, one instant at a time
            xj, vj, zj, tj = x[:, j : j + 1], v[:, j : j + 1], z[:, j : j + 1], t[j : j + 1]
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
                    self._set_u(xj, vj, trial)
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
            x[:, j : j + 1], v[:, j : j + 1] = xj, vj
        return u

    def _check_initial(self, u0):
        dae, r = self.dae, self.roles
        for nodes, values, given, user, label, unit in (
            (r.first_order, u0[: self.n1], dae.v0_given, dae.v0, "v0", "m/s"),
            (r.algebraic, u0[self.n1 :], dae.x0_given, dae.x0, "x0", "m"),
        ):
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
        instants ``t`` (k,) with states ``Y`` (n_y, k)."""
        x, v, z = self._split(Y, np.asarray(t, dtype=float))
        if self.n1 + self.n0:
            if self.linear:
                # The balances are linear in u: one evaluation at u = 0, then correct F.
                k = Y.shape[1]
                self._set_u(x, v, np.zeros((len(self._Z), k)))
                F = self.dae.forces(x, v, z, t)
                du = -self._u_lu.solve(F[self._Z])
                self._set_u(x, v, du)
                return x, v, z, F + self._Fu @ du
            guess = self._u_last if Y.shape[1] == 1 else np.repeat(self._u_last, Y.shape[1], 1)
            u = self._solve_u(t, x, v, z, guess)
            self._u_last = u[:, -1:]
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
        r = self.roles
        diss, src = self.dae.powers(x, v, z, t)
        if self._alg_power:
            # a source on an algebraic node works at that node's velocity, which complete()
            # does not give: the derivative of its position along the motion (which does not
            # depend on it), by a central difference
            dY = self._motion_rates(t, Y, x, v, z, F, diss, src)
            h = 1e-6
            xp = self.complete(t + h, Y + h * dY)[0]
            xm = self.complete(t - h, Y - h * dY)[0]
            v[r.algebraic] = (xp[r.algebraic] - xm[r.algebraic]) / (2 * h)
            diss, src = self.dae.powers(x, v, z, t)
        return self._motion_rates(t, Y, x, v, z, F, diss, src)

    def _motion_rates(self, t, Y, x, v, z, F, diss, src) -> np.ndarray:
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
                v[r.first_order],
                self.dae.state_rates(x, v, z, t),
                diss[None, :],
                src[None, :],
            ]
        )

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """The ODE's right-hand side f(t, y) for solve_ivp."""
        return self.derivatives(np.array([t]), y[:, None])[:, 0]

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
        theorem); node motion is then x = Px y + Eu_x u, v = Pv y + Eu_v u.
        """
        if self._jac_const is not None:
            return self._jac_const
        tt = np.array([t])
        x, v, z, _ = self.complete(tt, y[:, None])
        Fu, jx, jv = (sp.csr_matrix(m) for m in self._u_jacobian(x, v, z, tt))
        r, Z = self.roles, self._Z
        if self.n1 + self.n0:
            Gy = (jx[Z] @ self._Px + jv[Z] @ self._Pv).tocsc()
            D = -spla.spsolve(Fu[Z].tocsc(), Gy)
            D = D.tocsr() if sp.issparse(D) else sp.csr_matrix(D.reshape(len(Z), -1))
            X = self._Px + self._Eu_x @ D
            V = self._Pv + self._Eu_v @ D
        else:
            X, V = self._Px, self._Pv
        dF = (jx @ X + jv @ V).tocsr()
        J = sp.vstack([V[r.inertial], self._minv(dF[r.inertial]), V[r.first_order]])
        n_rest = self.layout.size - self.n_motion
        J = sp.bmat([[J, None], [None, sp.csr_matrix((n_rest, n_rest))]]).tocsr()
        if self.linear:
            self._jac_const = J
        return J

    # -- outputs ---------------------------------------------------------------------------------
    def motion(self, t: np.ndarray, Y: np.ndarray, h: float = 1e-6):
        """(x, v, a, z) of every node at the k instants ``t`` with states ``Y`` (n_y, k).

        Velocities of algebraic nodes and accelerations of zero-mass nodes are derivatives along
        the trajectory, by a central difference over ``t +/- h`` with ``Y +/- h Y'`` (the path's
        second-order terms cancel, so the error is O(h^2)).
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
            if self.n0:
                v[r.algebraic] = self._velocity(t, Y, h)[r.algebraic]
            a[self._Z] = (vp[self._Z] - vm[self._Z]) / (2 * h)
        return x, v, a, z

    def _velocity(self, t, Y, h):
        x, v, _, _ = self.complete(t, Y)
        if self.n0:
            f = self.derivatives(t, Y)
            alg = self.roles.algebraic
            xp = self.complete(t + h, Y + h * f)[0]
            xm = self.complete(t - h, Y - h * f)[0]
            v[alg] = (xp[alg] - xm[alg]) / (2 * h)
        return v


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


def _check_algebraic_attachments(dae: DAE, roles: Roles) -> bool:
    """Refuse internal-state elements on algebraic nodes (their rates need the node's velocity,
    which the reduction eliminates); say whether a source works on one, or an element whose
    power is not that of a plain spring (a yielding spring dissipates at the node's
    velocity): see derivatives."""
    from netsim.elements.base import Element, TwoNodeElement

    algebraic = np.zeros(dae.n_nodes, dtype=bool)
    algebraic[roles.algebraic] = True
    power = False
    for g in dae.groups:
        touch = algebraic[g.nodes].any(axis=1)
        if not touch.any():
            continue
        if g.n_states:
            k = int(np.flatnonzero(touch)[0])
            nodes = [dae.node_names[i] for i in g.nodes[k] if algebraic[i]]
            raise ReductionError(
                f"element '{g.names[k]}' ({g.type_name}) has internal states and joins "
                f"zero-mass node(s) {quoted(nodes)} that only springs hold, whose velocity the "
                "reduction eliminates: give the node a small mass, or a damper",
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
