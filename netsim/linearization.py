"""A network as a linear state-space system: A, B, C, D, its modes and characteristic polynomial.

The reduced network (:mod:`netsim.reduce`) is written, about its initial state at t = 0, as::

    x' = A x + B u + e        (states x, inputs u)
    y  = C x + D u + g        (outputs y)

* **States** ``x``: the reduction's motion states (:mod:`netsim.layout`), in its order: the
  position ``NODE.x`` [m] of every inertial node, their velocities ``NODE.v`` [m/s], then the
  position ``NODE.x`` [m] of every first-order zero-mass node (a node a damper holds, such as
  the Maxwell model's joint).  A member of a floating group (zero-mass nodes that dampers join
  only to one another) holds its position relative to its group's root, ``NODE.x-ROOT.x`` [m].
  Algebraic zero-mass nodes (springs only) have no state: their positions follow from the
  states, and are outputs.
* **Inputs** ``u``: the force ``ELEMENT.F`` [N] of every ``force`` source (+x positive), then for
  every prescribed node its position ``NODE.x`` [m], velocity ``NODE.v`` [m/s] and acceleration
  ``NODE.a`` [m/s^2] (the three of one motion, so ``d/dt NODE.x = NODE.v``).  Without sources
  and prescribed nodes there are no inputs: B and D have zero columns.
* **Outputs** ``y``: the position ``NODE.x`` [m] of every node (fixed ones too), then every
  node's velocity ``NODE.v`` [m/s], then every node's acceleration ``NODE.a`` [m/s^2].  Zero-mass
  nodes' velocities and accelerations are derivatives along the linear flow (y = C x + D u is
  exact for them, not a finite difference).
* ``e`` and ``g`` are the affine terms (a spring's free length, a fixed node away from 0, and
  for a nonlinear network the linearization's constant): zero for most models.

Signs and units are those of the whole package (SI, +x toward the obstacle, a two-node
element's force positive in compression); A is in 1/s or 1/s^2 by entry, as the states' units
make it.

**Exact or linearized.**  For a linear network (springs, dampers, inerters, constant or
time-varying forces, prescribed motions) this is the network itself, exactly.  A network with
nonlinear elements is linearized about its initial state with the reduction's own Jacobian
(:meth:`netsim.reduce.ReducedODE.jac`): valid near t = 0 only, and the result says so.  A
network with discrete modes (a contact) is taken in its initial modes, which the result
names.  Refused, with the reason: elements with internal states (hysteresis: the reduction
has no Jacobian for them), element types that depend on time other than through ``force``
sources, and outputs that would need the rate of change of an input (a force on a zero-mass
node that a damper holds, whose acceleration follows dF/dt).

**Modes.**  Each eigenvalue ``lambda`` [1/s] of A is a mode: a complex pair ``lambda = -zeta
omega_n +- i omega_n sqrt(1 - zeta^2)`` is one oscillatory mode, with natural frequency
``omega_n = |lambda|`` [rad/s], ``f = omega_n / (2 pi)`` [Hz] and damping ratio ``zeta =
-Re(lambda) / |lambda|`` (0 undamped, < 0 growing).  A real eigenvalue is a first-order mode
(kind ``real``): its ``omega_n = |lambda|`` is a rate, its ``zeta`` is 1 (decaying) or -1
(growing), and its ``time_constant = -1 / lambda`` [s]; an overdamped second-order motion
(zeta > 1 as a pair) shows as two real modes.  A zero eigenvalue (kind ``zero``: a rigid-body
motion, or the Maxwell model's permanent set) has ``omega_n = 0`` and no zeta.  Eigenvalues
that are zero but for round-off are set to 0 (their number is the rank deficiency of A and of
its powers, i.e. the algebraic multiplicity of 0).  A mode's ``shape`` is its eigenvector
mapped onto every node's position (zero-mass nodes included; fixed and prescribed nodes 0),
scaled so that its largest component is 1 (complex for a damped mode whose nodes do not move
in phase; the imaginary part is ``shape_imag``).

**Characteristic polynomial** ``det(sI - A)``: coefficients highest power first (the leading
one is 1), formed from the eigenvalues.  For the paper's Maxwell model it is Eq. (14),
``s (s^2 + (k/c) s + k/m)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from netsim.blas import one_blas_thread
from netsim.elements.sources import Force
from netsim.errors import NetsimError, ReductionError
from netsim.reduce import ReducedODE

RANK_LIMIT = 600  # above this many states the multiplicity of 0 is not probed (costs n^3 each)
ZERO_FLOOR = 1e-12  # |lambda| or |Re lambda| below this fraction of the spectral radius: 0
SHAPE_REAL = 1e-9  # a normalised shape whose imaginary parts are below this is real
MATRICES_SHOWN = 8  # the text report prints A up to this many states


class LinearizationError(NetsimError):
    """The network cannot be written as a linear state-space system (the message says why)."""

    def __init__(self, message: str, element: str | None = None, node: str | None = None):
        self.element, self.node = element, node
        super().__init__(message)


@dataclass
class Mode:
    """One mode of A: a complex pair (its member with Im > 0), or a real eigenvalue.

    ``eigenvalue`` [1/s]; ``omega_n`` = |lambda| [rad/s]; ``f`` = omega_n / 2 pi [Hz];
    ``omega_d`` = |Im lambda| [rad/s] (damped frequency); ``zeta`` = -Re lambda / |lambda|
    (None for a zero eigenvalue); ``time_constant`` = -1 / Re lambda [s] (None when Re = 0;
    negative for a growing mode); ``kind``: ``oscillatory``, ``real`` or ``zero``; ``shape``:
    node -> position in the mode, largest component 1.
    """

    eigenvalue: complex
    omega_n: float
    f: float
    omega_d: float
    zeta: float | None
    time_constant: float | None
    kind: str
    shape: dict[str, complex]

    def as_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "eigenvalue": {"real": self.eigenvalue.real, "imag": self.eigenvalue.imag},
            "omega_n": self.omega_n,
            "f": self.f,
            "omega_d": self.omega_d,
            "zeta": self.zeta,
            "time_constant": self.time_constant,
            "shape": {k: v.real for k, v in self.shape.items()},
            "shape_imag": {k: v.imag for k, v in self.shape.items()},
        }


@dataclass
class Linearization:
    """``x' = A x + B u + e``, ``y = C x + D u + g`` about the initial state (module docstring).

    ``x0`` [state units] and ``u0`` [input units]: the initial state and the inputs' values at
    t = 0; ``exact``: True when the network is linear (in its initial modes); ``notes``: what
    was assumed (the initial modes, the linearization); ``element_modes``: element -> its
    initial mode, for elements with discrete modes.
    """

    name: str
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    units: dict[str, str]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    e: np.ndarray
    g: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    eigenvalues: np.ndarray
    modes: list[Mode]
    characteristic_polynomial: np.ndarray | None
    exact: bool
    notes: list[str] = field(default_factory=list)
    element_modes: dict[str, str] = field(default_factory=dict)

    def polynomial_text(self, digits: int = 6) -> str:
        """det(sI - A) written out, e.g. ``s^3 + 29.58 s^2 + 662.3 s``."""
        return polynomial_text(self.characteristic_polynomial, digits)

    def as_dict(self) -> dict[str, Any]:
        """The ``netsim linearize --json`` object (SI, plain lists)."""
        p = self.characteristic_polynomial
        return {
            "name": self.name,
            "exact": self.exact,
            "notes": self.notes,
            "element_modes": self.element_modes,
            "states": self.states,
            "inputs": self.inputs,
            "outputs": self.outputs,
            "units": self.units,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "D": self.D.tolist(),
            "e": self.e.tolist(),
            "g": self.g.tolist(),
            "x0": self.x0.tolist(),
            "u0": self.u0.tolist(),
            "eigenvalues": [{"real": z.real, "imag": z.imag} for z in self.eigenvalues.tolist()],
            "modes": [m.as_dict() for m in self.modes],
            "characteristic_polynomial": None if p is None else p.tolist(),
            "characteristic_polynomial_text": self.polynomial_text(),
        }

    def report(self) -> str:
        """The readable report ``netsim linearize`` prints."""
        n = len(self.states)
        how = (
            "exact (a linear network)"
            if self.exact
            else "linearized about the initial state (t = 0) with the reduction's Jacobian"
        )
        lines = [f"{self.name}: {n} states, {len(self.inputs)} inputs; {how}"]
        lines += [f"  note: {note}" for note in self.notes]
        lines.append("states x: " + ", ".join(f"{s} [{self.units[s]}]" for s in self.states))
        ins = ", ".join(f"{s} [{self.units[s]}]" for s in self.inputs) or "none (B, D: 0 columns)"
        lines.append(f"inputs u: {ins}")
        lines.append(f"outputs y: every node's x [m], v [m/s], a [m/s2] ({len(self.outputs)})")
        zero = "" if np.any(self.e) or np.any(self.g) else " (here e = g = 0)"
        lines.append(f"x' = A x + B u + e, y = C x + D u + g{zero}")
        if n <= MATRICES_SHOWN:
            lines.append("A =")
            width = max(len(s) for s in self.states)
            for s, row in zip(self.states, self.A):
                lines.append(f"  {s:<{width}}  " + "  ".join(f"{v:>12.6g}" for v in row))
        else:
            lines.append(f"A: {n} x {n} (see --json for A, B, C, D)")
        lines.append("modes (the eigenvalues of A; a complex pair is one mode):")
        lines.append(
            f"  {'#':>3}  {'eigenvalue [1/s]':<28}{'omega_n [rad/s]':>16}{'f [Hz]':>12}"
            f"{'zeta':>10}  kind"
        )
        for i, m in enumerate(self.modes, 1):
            lam = m.eigenvalue
            ev = f"{lam.real:.6g}" + (f" +/- {lam.imag:.6g}i" if lam.imag else "")
            zeta = "-" if m.zeta is None else f"{m.zeta:.6g}"
            kind = m.kind
            if m.kind == "real" and m.time_constant is not None:
                kind += f": first-order, time constant {m.time_constant:.6g} s"
            elif m.kind == "zero":
                kind += ": no restoring force (a rigid-body motion or a permanent set)"
            lines.append(f"  {i:>3}  {ev:<28}{m.omega_n:>16.6g}{m.f:>12.6g}{zeta:>10}  {kind}")
            shape = ", ".join(_shape_text(k, v) for k, v in m.shape.items())
            lines.append(f"       shape: {shape}")
        lines.append(f"det(sI - A) = {self.polynomial_text()}")
        p = self.characteristic_polynomial
        if p is not None:
            coeffs = ", ".join(f"{c:.10g}" for c in p)
            lines.append(f"  coefficients, highest power first: [{coeffs}]")
        return "\n".join(lines)


def _shape_text(node: str, value: complex) -> str:
    value = complex(value.real + 0.0, value.imag + 0.0)  # + 0.0: no -0 at a fixed node
    if value.imag == 0:
        return f"{node} {value.real:.4g}"
    sign = "+" if value.imag >= 0 else "-"
    return f"{node} {value.real:.4g}{sign}{abs(value.imag):.4g}i"


def polynomial_text(coeffs: np.ndarray | None, digits: int = 6) -> str:
    """A polynomial in s from its coefficients (highest power first), zero terms left out."""
    if coeffs is None:
        return "(not representable: its coefficients overflow)"
    deg = len(coeffs) - 1
    terms = []
    for i, c in enumerate(coeffs):
        if c == 0:
            continue
        power = deg - i
        mag = abs(c)
        var = "" if power == 0 else ("s" if power == 1 else f"s^{power}")
        num = f"{mag:.{digits}g}"
        body = var if (num == "1" and var) else (f"{num} {var}".strip())
        sign = "-" if c < 0 else "+"
        terms.append((sign, body))
    if not terms:
        return "0"
    first_sign, first = terms[0]
    text = ("-" if first_sign == "-" else "") + first
    return text + "".join(f" {s} {b}" for s, b in terms[1:])


# -- building -------------------------------------------------------------------------------------
def linearize(model: Any) -> Linearization:
    """The linear state-space form of a network about its initial state (module docstring).

    ``model``: a model file path, a :class:`netsim.spec.Model`, a :class:`netsim.Network`, a
    :class:`netsim.DAE` or a :class:`netsim.ReducedODE`.  Raises :class:`LinearizationError`
    (a NetsimError, located in the model file when there is one) for networks it cannot write
    so, and the reducer's ReductionError for networks that do not reduce.
    """
    from netsim import spec as spec_module
    from netsim.assemble import DAE, assemble
    from netsim.network import Network
    from netsim.reduce import reduce

    source = None
    if isinstance(model, (str, Path)):
        model = spec_module.load(model)
    if isinstance(model, spec_module.Model):
        source = model
        net = model.network()
    else:
        net = model
    try:
        if isinstance(net, ReducedODE):
            ode = net
        elif isinstance(net, DAE):
            ode = reduce(net)
        elif isinstance(net, Network):
            ode = reduce(assemble(net))
        else:
            raise NetsimError(
                f"cannot linearize a {type(net).__name__}: give a model file, a Model, a "
                "Network, a DAE or a ReducedODE"
            )
        return _linearize(ode)
    except LinearizationError as exc:
        if source is None:
            raise
        if exc.element:
            raise exc.located(source.where("elements", exc.element)) from None
        if exc.node:
            raise exc.located(source.where("nodes", exc.node)) from None
        raise exc.located(source.where()) from None
    except ReductionError as exc:
        if source is None or exc.where:
            raise
        nodes = [n for n in exc.nodes if n in source.spec.nodes]
        where = source.where("nodes", nodes[0]) if nodes else source.where()
        raise exc.located(where) from None


@one_blas_thread  # small dense matrices: threads cost more than they save (netsim.blas)
def _linearize(ode: ReducedODE) -> Linearization:
    dae, r = ode.dae, ode.roles
    names = dae.node_names
    n_nodes, n = dae.n_nodes, ode.n_motion
    for grp in dae.groups:
        if grp.n_states:
            raise LinearizationError(
                f"element '{grp.names[0]}' ({grp.type_name}) has internal states, for which the "
                "reduction has no Jacobian: netsim linearize takes networks without them "
                "(replace it, e.g. by a spring and a damper, to see the modes)",
                element=grp.names[0],
            )
        if not (grp.time_invariant or isinstance(grp, Force)):
            raise LinearizationError(
                f"element '{grp.names[0]}' ({grp.type_name}) depends on time, and is not a force "
                "source whose force can be an input: netsim linearize cannot write it as "
                "x' = A x + B u (give it as a force element, or a prescribed motion)",
                element=grp.names[0],
            )
    owner = dae.links.master if dae.links is not None else np.arange(n_nodes)

    # inputs: the forces of the sources, then x, v, a of each prescribed node
    inputs: list[str] = []
    units: dict[str, str] = {}
    u0: list[float] = []
    Fs_rows, Fs_cols = [], []  # where each force input acts (its node's owner)
    no_rate: list[int] = []  # inputs whose time derivative is no input (forces, accelerations)
    for grp in dae.groups:
        if not isinstance(grp, Force):
            continue
        values = grp.value(np.zeros(1))[:, 0]
        for i, el in enumerate(grp.names):
            col = len(inputs)
            inputs.append(f"{el}.F")
            units[inputs[-1]] = "N"
            u0.append(float(values[i]))
            Fs_rows.append(int(owner[grp.nodes[i, 0]]))
            Fs_cols.append(col)
            no_rate.append(col)
    presc = sorted(dae.prescribed)
    p_cols: dict[int, int] = {}
    for i in presc:
        p_cols[i] = len(inputs)
        xp, vp, ap = (float(np.asarray(q).ravel()[0]) for q in dae.prescribed[i].at(np.zeros(1)))
        for q, unit, val in (("x", "m", xp), ("v", "m/s", vp), ("a", "m/s^2", ap)):
            inputs.append(f"{names[i]}.{q}")
            units[inputs[-1]] = unit
            u0.append(val)
        no_rate.append(p_cols[i] + 2)
    m = len(inputs)
    u0_arr = np.array(u0, dtype=float)
    # d/dt u = T u where the inputs carry their own rates: x' = v, v' = a of a prescribed node
    T = np.zeros((m, m))
    for c in p_cols.values():
        T[c, c + 1] = T[c + 1, c + 2] = 1.0

    # states
    states: list[str] = []
    for i in r.inertial:
        states.append(f"{names[i]}.x")
        units[states[-1]] = "m"
    for i in r.inertial:
        states.append(f"{names[i]}.v")
        units[states[-1]] = "m/s"
    for i in r.first_order_states:
        root = r.root_of[i]
        states.append(f"{names[i]}.x" if root < 0 else f"{names[i]}.x-{names[root]}.x")
        units[states[-1]] = "m"
    outputs = [f"{nm}.{q}" for q in "xva" for nm in names]
    for o in outputs:
        units.setdefault(o, {"x": "m", "v": "m/s", "a": "m/s^2"}[o.rsplit(".", 1)[1]])

    # A: the reduction's Jacobian at the initial state (constant for a linear network)
    y0 = ode.y0
    A = ode.jac(0.0, y0).toarray()[:n, :n]
    t0 = np.zeros(1)
    x, v, z, _ = ode.complete(t0, y0[:, None])
    Fu, jx, jv = (sp.csr_matrix(mat) for mat in ode._u_jacobian(x, v, z, t0))
    # sensitivities of node positions (X) and of the velocities the reduction carries (V) to
    # the states and the inputs: x = Px y + Eu_x du, v = Pv y + Eu_v du, with the zero-mass
    # unknowns' du from their balances (implicit function theorem, as in ReducedODE.jac)
    Ux = sp.csr_matrix(
        (np.ones(len(presc)), (presc, [p_cols[i] for i in presc])), shape=(n_nodes, m)
    )
    Uv = sp.csr_matrix(
        (np.ones(len(presc)), (presc, [p_cols[i] + 1 for i in presc])), shape=(n_nodes, m)
    )
    Fs = sp.csr_matrix((np.ones(len(Fs_rows)), (Fs_rows, Fs_cols)), shape=(n_nodes, m))
    Px, Pv = ode._Px, ode._Pv
    Xs, Xu, Vu = Px, Ux, Uv
    Z = ode._Z
    if len(Z):
        lu = spla.splu(Fu[Z].tocsc())
        Gy = (jx[Z] @ Px + jv[Z] @ Pv).toarray()
        Gu = (jx[Z] @ Ux + jv[Z] @ Uv + Fs[Z]).toarray()
        Dy = -lu.solve(Gy) if Gy.size else np.zeros((len(Z), n))
        Du = -lu.solve(Gu) if Gu.size else np.zeros((len(Z), m))
        Xs = Px + ode._Eu_x @ Dy
        Xu, Vu = Ux + ode._Eu_x @ Du, Uv + ode._Eu_v @ Du
    Xs, Xu, Vu = (np.asarray(sp.csr_matrix(q).toarray()) for q in (Xs, Xu, Vu))
    dFu = jx @ Xu + jv @ Vu + Fs.toarray()
    inertial, first = r.inertial, r.first_order_states
    if m:
        accel = ode._minv(sp.csr_matrix(dFu[inertial])).toarray()
        B = np.vstack([Vu[inertial], accel, Vu[first]])
    else:
        B = np.zeros((n, 0))
    # following nodes move with their masters
    if dae.links is not None:
        sl = dae.links.slaves
        Xs[sl], Xu[sl] = Xs[dae.links.master[sl]], Xu[dae.links.master[sl]]
    # affine terms: what the linear form leaves of the reduction's own values at t = 0
    s0 = y0[:n]
    f0 = ode.rhs(0.0, y0)[:n]
    e = _residual(f0, (A, s0), (B, u0_arr))
    gx = _residual(x[:, 0], (Xs, s0), (Xu, u0_arr))
    # velocities and accelerations: derivatives of the positions along the linear flow
    Cv, Dv = Xs @ A, Xs @ B + Xu @ T
    Ca, Da = Cv @ A, Cv @ B + Dv @ T
    # a velocity needs the rate of every input a position depends on, an acceleration that of
    # every input a velocity depends on (the scale: the terms that form Dv, for round-off)
    _check_rates(Xu, np.zeros_like(Xu), no_rate, inputs, names, "velocity")
    scale = np.abs(Xs) @ np.abs(B) + np.abs(Xu) @ T
    _check_rates(Dv, scale, no_rate, inputs, names, "acceleration")
    C = np.vstack([Xs, Cv, Ca])
    D = np.vstack([Xu, Dv, Da])
    g_out = np.concatenate([gx, Xs @ e, Cv @ e])

    eig, vecs = _eigenvalues_and_vectors(A)
    modes = _modes(eig, vecs, Xs, names)
    poly = np.real(np.poly(eig)) if n else np.ones(1)
    poly = poly if np.all(np.isfinite(poly)) else None

    notes = []
    element_modes = {
        el: grp.modes[int(grp.mode[i])]
        for grp in dae.modal_groups
        for i, el in enumerate(grp.names)
    }
    if element_modes:
        notes.append(
            "in the initial modes ("
            + ", ".join(f"{k} {v}" for k, v in element_modes.items())
            + "): valid until an element changes mode"
        )
    nonlinear = [grp for grp in dae.groups if not grp.linear]
    if nonlinear:
        which = ", ".join(f"'{grp.names[0]}' ({grp.type_name})" for grp in nonlinear)
        notes.append(
            f"nonlinear element(s) {which}: the linearization holds near the initial state only"
        )
    if len(r.parked):
        notes.append(
            "parked zero-mass node(s) (nothing acts on them in these modes): "
            + ", ".join(names[i] for i in r.parked)
        )
    return Linearization(
        name=dae.name,
        states=states,
        inputs=inputs,
        outputs=outputs,
        units=units,
        A=A,
        B=B,
        C=C,
        D=D,
        e=e,
        g=g_out,
        x0=s0.copy(),
        u0=u0_arr,
        eigenvalues=eig,
        modes=modes,
        characteristic_polynomial=poly,
        exact=not nonlinear,
        notes=notes,
        element_modes=element_modes,
    )


def _residual(value: np.ndarray, *terms: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """``value - sum(M @ w for M, w in terms)``, with entries at round-off of the products'
    terms (1e-12 of ``|value| + sum |M| @ |w|``) set to 0: the affine term of a linear
    network is either a true constant or nothing."""
    out = value - sum(M @ w for M, w in terms)
    size = np.abs(value) + sum(np.abs(M) @ np.abs(w) for M, w in terms)
    out[np.abs(out) <= 1e-12 * size] = 0.0
    return out


def _check_rates(
    D: np.ndarray,
    scale: np.ndarray,
    no_rate: list[int],
    inputs: list[str],
    names: list[str],
    what: str,
) -> None:
    """Refuse a node's ``what`` (velocity or acceleration) that would need the rate of an
    input which is no input itself (dF/dt of a force, the jerk of a prescribed motion): the
    columns ``no_rate`` of ``D``, the direct part of the quantity below it (position or
    velocity), must be zero but for round-off of the terms that form it (``scale``)."""
    for j in no_rate:
        hit = np.flatnonzero(np.abs(D[:, j]) > 1e-9 * scale[:, j])
        if len(hit):
            node = names[int(hit[0])]
            raise LinearizationError(
                f"the {what} of zero-mass node '{node}' follows the rate of change of input "
                f"'{inputs[j]}', which is not an input of x' = A x + B u: give node '{node}' "
                "a mass, or put the force on a mass",
                node=node,
            )


def _zero_multiplicity(A: np.ndarray) -> int:
    """The algebraic multiplicity of the eigenvalue 0 of A: the rank deficiency of A^k, for k
    up to where it stops growing (a Jordan chain, e.g. a free body's x and v)."""
    n = A.shape[0]
    if n == 0 or n > RANK_LIMIT:
        return 0
    scale = np.abs(A).max()
    if scale == 0:
        return n
    S = A / scale
    P = S
    prev = 0
    for _ in range(n):
        null = n - np.linalg.matrix_rank(P)
        if null <= prev:
            break
        prev = null
        P = P @ S
    return prev


def _eigenvalues_and_vectors(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues [1/s] (those that are 0 but for round-off set to 0) and eigenvectors."""
    n = A.shape[0]
    if n == 0:
        return np.zeros(0, dtype=complex), np.zeros((0, 0), dtype=complex)
    lam, V = scipy.linalg.eig(A)
    lam = lam.astype(complex)
    rho = np.abs(lam).max()
    zeros = _zero_multiplicity(A)
    order = np.argsort(np.abs(lam), kind="stable")
    # a defective zero (a Jordan chain of k) is perturbed to about eps^(1/k) of rho
    snap = order[:zeros][np.abs(lam[order[:zeros]]) <= 1e-6 * rho]
    small = np.abs(lam) <= ZERO_FLOOR * rho
    lam[snap] = 0.0
    lam[small] = 0.0
    # an undamped mode's real part at round-off: zeta 0, not +-1e-31 (both of a pair alike)
    flat = (np.abs(lam.real) <= ZERO_FLOOR * rho) & (lam.imag != 0)
    lam[flat] = 1j * lam[flat].imag
    return lam, V


def _modes(lam: np.ndarray, V: np.ndarray, Xs: np.ndarray, names: list[str]) -> list[Mode]:
    out = []
    for k in range(len(lam)):
        z = complex(lam[k])
        if z.imag < 0:
            continue  # the conjugate of a pair, shown with it
        shape = Xs @ V[:, k]
        big = np.abs(shape).max(initial=0.0)
        if big == 0:  # the mode moves no node (cannot happen for a motion state: kept safe)
            shape = np.zeros(len(names), dtype=complex)
        else:
            top = int(np.argmax(np.abs(shape)))
            shape = shape / shape[top]
            shape[top] = 1.0  # exactly: a complex division of a number by itself may not be
            shape[np.abs(shape) <= SHAPE_REAL * 1e-3] = 0.0  # round-off of a node at rest
            if np.all(np.abs(shape.imag) <= SHAPE_REAL):
                shape = (shape.real + 0.0).astype(complex)  # + 0.0: no -0 at a fixed node
        w = abs(z)
        if w == 0:
            kind, zeta, tau = "zero", None, None
        elif z.imag == 0:
            kind, zeta, tau = "real", -math.copysign(1.0, z.real), -1.0 / z.real
        else:
            kind, zeta = "oscillatory", 0.0 - z.real / w  # 0.0 -: no -0 of an undamped mode
            tau = None if z.real == 0 else -1.0 / z.real
        out.append(
            Mode(
                eigenvalue=z,
                omega_n=w,
                f=w / (2 * math.pi),
                omega_d=abs(z.imag),
                zeta=zeta,
                time_constant=tau,
                kind=kind,
                shape={nm: complex(s) for nm, s in zip(names, shape)},
            )
        )
    out.sort(key=lambda md: (md.omega_n, md.kind))
    return out
