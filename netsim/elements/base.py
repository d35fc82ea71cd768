"""The element contract and the element-type registry.

Sign conventions (used everywhere in netsim)
---------------------------------------------
* One translational axis; +x points toward the obstacle.  Positions in m, velocities in m/s.
* A two-node element runs from node ``from`` to node ``to``.  Its deflection is
  ``d = x_from - x_to`` [m] (positive when ``from`` closes in on ``to``, i.e. compression when
  ``from`` is behind ``to``) and its deflection rate is ``rate = v_from - v_to`` [m/s].
* Its force ``f`` [N] is positive in compression: it pushes ``from`` toward -x and ``to``
  toward +x.  A car (``from``) pressing a spring into a pole (``to``) feels ``-f``.
* A one-node source adds its force ``F`` [N] to its node along +x.

The contract an element type fulfils (the assembler relies on nothing else)
--------------------------------------------------------------------------
An element type is a subclass of :class:`Element` that is instantiated once per network for
*all* instances of that type (arrays of parameters), so that a 100,000-element chain costs a few
vectorised numpy calls, never a Python loop per element.  A subclass declares:

1. ``type_name``: the name used in model files (``type: spring``).
2. ``ports``: the names of the nodes it connects, e.g. ``("from", "to")``.
3. ``parameters``: a tuple of :class:`Parameter` (name, SI unit, description, bounds, default).
4. ``rate_dependent`` / ``deflection_dependent``: whether its force depends on the deflection
   rate / the deflection.  The reducer uses these to classify zero-mass nodes.
5. ``linear``: True when its Jacobians are constant (the reducer then factors them once);
   ``time_invariant``: False when it depends explicitly on time (then no exact solution,
   unless its ``breakpoints()`` and ``inputs()`` say that it is a polynomial in t between
   breakpoints, as the force source does: see :func:`netsim.linear.input_degrees`).
6. ``n_states`` with ``initial_state`` and ``state_rate`` for internal states (hysteresis).
7. ``node_forces`` and ``jacobians``: the force it puts on every node and the derivatives of
   those forces with respect to node positions and velocities (sparse).
8. ``stored_energy``, ``dissipated_power``, ``source_power``: its share of the energy account.
9. ``mass_matrix``: its contribution to the network's mass matrix (inerters); none by default.
10. ``declared_outputs``: the outputs it reports, with units (``ELEMENT.NAME`` result columns),
    and ``declared_states``: its internal states, with units.
11. Optionally, **discrete modes** (contact open or closed, elastic or yielding): ``modes`` names
    them, ``held`` keeps each instance's mode and what its transitions remember (a permanent
    set, the largest deflection), ``start_modes`` sets them from the initial motion,
    ``guards`` gives ``n_guards`` functions per instance that trigger a transition when they
    fall through zero, and ``transition`` applies one.  Within a mode the law is smooth (and
    linear for a piecewise-linear element), so the run is a sequence of smooth segments; see
    :mod:`netsim.solve`.  ``depends`` says which instances act through deflection and rate in
    the present modes (an open contact acts through neither).
12. Optionally, **rigid joints**: ``joined`` names the instances that join their ``from`` and
    ``to`` nodes rigidly in the present modes (a stuck friction); the assembler contracts them
    as it does rigid links, at the nodes' present separation (:meth:`DAE.rejoined
    <netsim.assemble.DAE.rejoined>`), and ``bind`` gives the element the joints' forces,
    from the balance.  ``joins`` says which instances may ever do so (checked at assembly).
    Guards that need the accelerations (a joint's force) set ``guards_use_acceleration``;
    ``strict_guards`` makes a guard below zero at the start of a segment fire whatever its
    slope (a mode the motion does not admit there: a stuck friction beyond its static limit).

:class:`TwoNodeElement` implements 7-9 from a scalar constitutive law ``law(d, rate, z, t)``, so a
new spring or damper type is a parameter list and one or two formulas.  Third-party packages add
types through the ``netsim.elements`` entry-point group; see :func:`element_type`.
"""

from __future__ import annotations

import difflib
import functools
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp

from netsim.errors import NetsimError, warn


@dataclass(frozen=True)
class Parameter:
    """One parameter of an element type.

    ``unit`` is the SI unit the value is stored in (a pint-parsable string, ``""`` for
    dimensionless); ``positive`` forbids zero and negative values, ``minimum`` sets a lower bound.
    ``default=None`` makes the parameter required.  ``kind="function"`` accepts a constant or a
    callable of time (sources); ``kind="curve"`` a force-deflection table, an array (2, n) of
    deflections [m] (strictly increasing) over forces [N], read and checked by
    :mod:`netsim.curves`.
    """

    name: str
    unit: str
    description: str
    default: float | None = None
    positive: bool = False
    minimum: float | None = None
    kind: str = "number"

    def check(self, value: Any) -> str | None:
        """Return why ``value`` is not acceptable (``None`` when it is)."""
        if self.kind == "function" and callable(value):
            return None
        if self.kind == "curve":  # checked where it is read (netsim.curves)
            return None
        if not (math.isfinite(value) if type(value) is float else np.isfinite(value)):
            return f"{self.name} must be finite, got {value}"
        if (self.positive and value <= 0) or (self.minimum is not None and value < self.minimum):
            unit = f" {self.unit}" if self.unit else ""  # a coefficient has none
            if self.positive and value <= 0:
                return f"{self.name} must be > 0{unit}, got {value:g}"
            return f"{self.name} must be >= {self.minimum:g}{unit}, got {value:g}"
        return None


@dataclass(frozen=True)
class Output:
    """An output or internal state an element type declares: name, SI unit, meaning."""

    name: str
    unit: str
    description: str


DENSE_LIMIT = 64
_g8 = np.polynomial.legendre.leggauss(8)
_GAUSS8 = ((_g8[0] + 1) / 2, _g8[1] / 2)  # nodes and weights on [0, 1]


def small_dense(mat) -> np.ndarray | sp.csr_matrix:
    """Dense for small networks, where numpy's matmul is ~10x cheaper than a sparse one."""
    if isinstance(mat, np.ndarray):
        return mat
    return mat.toarray() if max(mat.shape) <= DENSE_LIMIT else mat.tocsr()


class Element:
    """Base of every element type: all instances of one type in one network.

    ``names``: instance names; ``nodes``: integer array (n_instances, len(ports)) of node
    indices into the network's node list; ``params``: parameter name -> values in SI units,
    stored in ``self.p`` as columns of shape (n_instances, 1) (a list of callables for
    ``kind="function"`` parameters); ``n_nodes``: number of nodes in the network.

    Every method works on *k instants at once*: node vectors ``x``, ``v``, ``a`` have shape
    (n_nodes, k), ``t`` has shape (k,), internal states ``z`` shape (n_instances, n_states, k),
    so that laws written with numpy broadcasting serve the right-hand side (k = 1) and the
    evaluation of a whole output grid alike.
    """

    type_name: ClassVar[str] = ""
    ports: ClassVar[tuple[str, ...]] = ()
    parameters: ClassVar[tuple[Parameter, ...]] = ()
    rate_dependent: ClassVar[bool] = False
    deflection_dependent: ClassVar[bool] = False
    linear: ClassVar[bool] = True
    n_states: ClassVar[int] = 0
    declared_outputs: ClassVar[tuple[Output, ...]] = (Output("f", "N", "force"),)
    declared_states: ClassVar[tuple[Output, ...]] = ()
    modes: ClassVar[tuple[str, ...]] = ()
    n_guards: ClassVar[int] = 0
    guards_use_acceleration: ClassVar[bool] = False
    strict_guards: ClassVar[bool] = False

    @property
    def time_invariant(self) -> bool:
        """False when the law depends explicitly on time (a source given as a function of t)."""
        return True

    def __init__(
        self, names: list[str], nodes: np.ndarray, params: dict[str, Any], n_nodes: int
    ) -> None:
        self.names = names
        self.nodes = nodes
        self.p = {
            k: v if isinstance(v, list) else np.asarray(v, dtype=float).reshape(-1, 1)
            for k, v in params.items()
        }
        self.n_nodes = n_nodes
        # the discrete state of every instance (mode index and what transitions remember)
        self.held: dict[str, np.ndarray] = {"mode": np.zeros(len(names), dtype=np.int64)}

    def __len__(self) -> int:
        return len(self.names)

    @classmethod
    def check_values(cls, params: dict[str, Any]) -> str | None:
        """Why one instance's SI parameter values (checked one by one already) do not make a
        sound element together; None when they do."""
        return None

    # -- discrete modes (optional; see the module docstring) ------------------------------------
    @property
    def modal(self) -> bool:
        return bool(self.modes)

    @property
    def mode(self) -> np.ndarray:
        """Index into ``modes`` of every instance's present mode, (n_instances,)."""
        return self.held["mode"]

    def depends(self) -> tuple[np.ndarray, np.ndarray]:
        """(deflection-dependent, rate-dependent) per instance in the present modes, bools."""
        n = len(self)
        return (
            np.full(n, self.deflection_dependent, dtype=bool),
            np.full(n, self.rate_dependent, dtype=bool),
        )

    def joined(self) -> np.ndarray:
        """Instances that join their first two nodes rigidly in the present modes, bools."""
        return np.zeros(len(self), dtype=bool)

    @classmethod
    def joins(cls, params: dict[str, Any]) -> bool:
        """Whether an instance of SI parameter values ``params`` may ever join its nodes."""
        return False

    def start_modes(self, x: np.ndarray, v: np.ndarray) -> None:
        """Set ``held`` from the initial node positions and velocities (n_nodes,)."""

    def guards(self, x: np.ndarray, v: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Guard functions of the present modes, (n_instances, n_guards, k): a transition
        happens where one falls through zero.  Piecewise-linear types give guards affine in
        the node motion, so the exact path locates them exactly."""
        return np.ones((len(self), self.n_guards, x.shape[-1]))

    def transition(self, i: int, guard: int, x: np.ndarray, v: np.ndarray) -> float:
        """Apply the transition of instance ``i`` whose ``guard`` fell through zero at node
        positions ``x`` and velocities ``v`` (n_nodes,); return the energy [J] its stored
        energy loses at the switch (booked as dissipated, so the balance closes)."""
        raise NotImplementedError

    # -- internal states ----------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """Initial internal states, shape (n_instances, n_states)."""
        return np.zeros((len(self), self.n_states))

    def state_rate(self, x: np.ndarray, v: np.ndarray, z: np.ndarray, t: float) -> np.ndarray:
        return np.zeros_like(z)

    # -- forces on nodes (n_nodes, k) and their sparse Jacobians ------------------------------
    def node_forces(self, x: np.ndarray, v: np.ndarray, z: np.ndarray, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def jacobians(
        self, x: np.ndarray, v: np.ndarray, z: np.ndarray, t: np.ndarray
    ) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """d(node_forces)/dx and d(node_forces)/dv at one instant (k = 1): sparse matrices,
        or dense arrays for small networks (the assembler accepts both)."""
        zero = sp.csr_matrix((self.n_nodes, self.n_nodes))
        return zero, zero

    # -- per-instance outputs and energy account -------------------------------------------------
    def outputs(
        self, x: np.ndarray, v: np.ndarray, a: np.ndarray, z: np.ndarray, t: float
    ) -> dict[str, Any]:
        """Per-instance outputs by suffix: ``"f"`` force [N], ``"d"`` deflection [m]."""
        return {}

    def stored_energy(self, x: np.ndarray, z: np.ndarray) -> np.ndarray | float:
        """Potential energy held by all instances [J], shape (k,)."""
        return 0.0

    def dissipated_power(self, x, v, z, t) -> np.ndarray | float:
        """Power turned into heat by all instances [W] (>= 0 for passive elements), (k,)."""
        return 0.0

    def source_power(self, x, v, z, t) -> np.ndarray | float:
        """Power delivered to the network from outside [W], shape (k,)."""
        return 0.0

    def mass_matrix(self) -> sp.csr_matrix | None:
        """This type's contribution to the mass matrix [kg], (n_nodes, n_nodes); None: none."""
        return None

    def energy_accounted(self) -> bool:
        """Whether ``stored_energy``, ``dissipated_power`` and ``source_power`` cover the law."""
        return True


class TwoNodeElement(Element):
    """An element between nodes ``from`` and ``to`` with a law ``f = law(d, rate, z, t)``.

    ``d = x_from - x_to`` [m], ``rate = v_from - v_to`` [m/s], ``f`` [N] positive in compression
    (see the module docstring).  Subclasses write :meth:`law` and, for speed and exact Newton
    steps, :meth:`law_jacobian`; the default Jacobian is a central difference.
    """

    ports: ClassVar[tuple[str, ...]] = ("from", "to")
    declared_outputs: ClassVar[tuple[Output, ...]] = (
        Output("f", "N", "force, compression positive"),
        Output("d", "m", "deflection x_from - x_to"),
    )

    def __init__(
        self, names: list[str], nodes: np.ndarray, params: dict[str, Any], n_nodes: int
    ) -> None:
        super().__init__(names, nodes, params, n_nodes)
        n = len(names)
        # A maps node positions to deflections: d = A @ x.  Node forces are -A.T @ f.
        if max(n, n_nodes) <= DENSE_LIMIT:  # small: dense from the start, as small_dense gives
            own = np.arange(n)
            self.A = np.zeros((n, n_nodes))
            self.A[own, nodes[:, 0]] = 1.0
            self.A[own, nodes[:, 1]] -= 1.0
            self.AT = self.A.T.copy()
        else:
            rows = np.repeat(np.arange(n), 2)
            vals = np.tile([1.0, -1.0], n)
            self.A = sp.csr_matrix((vals, (rows, nodes[:, :2].ravel())), shape=(n, n_nodes))
            self.AT = self.A.T.tocsr()

    @functools.cached_property
    def A_sparse(self) -> sp.csr_matrix:
        """``A`` as a sparse matrix (n_instances, n_nodes)."""
        return sp.csr_matrix(self.A)

    def law(self, d: np.ndarray, rate: np.ndarray, z: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Force [N] (compression positive) from deflection [m] and rate [m/s], (n, k)."""
        raise NotImplementedError

    def law_jacobian(
        self, d: np.ndarray, rate: np.ndarray, z: np.ndarray, t: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(df/dd, df/drate) per instance, broadcastable to d's shape."""
        h_d = 1e-7 * np.maximum(1.0, np.abs(d))
        h_r = 1e-7 * np.maximum(1.0, np.abs(rate))
        dfd = (self.law(d + h_d, rate, z, t) - self.law(d - h_d, rate, z, t)) / (2 * h_d)
        dfr = (self.law(d, rate + h_r, z, t) - self.law(d, rate - h_r, z, t)) / (2 * h_r)
        return dfd, dfr

    def node_forces(self, x: np.ndarray, v: np.ndarray, z: np.ndarray, t: np.ndarray) -> np.ndarray:
        return -(self.AT @ self.law(self.A @ x, self.A @ v, z, t))

    def jacobians(
        self, x: np.ndarray, v: np.ndarray, z: np.ndarray, t: np.ndarray
    ) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        d, rate = self.A @ x, self.A @ v
        dfd, dfr = self.law_jacobian(d, rate, z, t)
        dfd = np.broadcast_to(dfd, d.shape)[:, 0]
        dfr = np.broadcast_to(dfr, d.shape)[:, 0]
        if isinstance(self.A, np.ndarray):  # small network: dense is far cheaper
            return -(self.AT * dfd) @ self.A, -(self.AT * dfr) @ self.A
        A = self.A_sparse
        return -(A.T @ sp.diags(dfd) @ A).tocsr(), -(A.T @ sp.diags(dfr) @ A).tocsr()

    def outputs(
        self, x: np.ndarray, v: np.ndarray, a: np.ndarray, z: np.ndarray, t: float
    ) -> dict[str, Any]:
        d = self.A @ x
        return {"f": self.law(d, self.A @ v, z, t), "d": d}

    # A law that depends on the deflection only stores energy, one that depends on the rate
    # only dissipates it: the defaults below cover both, so a new spring or damper type needs
    # no energy code.  A law of both, or with internal states, must write its own.
    def _pure(self, kind: str) -> bool:
        if self.n_states:
            return False
        if kind == "spring":
            return self.deflection_dependent and not self.rate_dependent
        return self.rate_dependent and not self.deflection_dependent

    def stored_energy(self, x: np.ndarray, z: np.ndarray) -> np.ndarray | float:
        """Integral of the law over the deflection from 0 [J] (Gauss-Legendre, 8 points: exact
        for polynomial laws up to degree 15), for laws of the deflection only."""
        if not self._pure("spring"):
            return 0.0
        d = self.A @ x
        total = np.zeros(d.shape[-1])
        for node, weight in zip(*_GAUSS8):
            total += weight * np.sum(self.law(node * d, 0.0 * d, z, None) * d, axis=0)
        return total

    def dissipated_power(self, x, v, z, t) -> np.ndarray | float:
        """``f * rate`` [W] for laws of the rate only."""
        if not self._pure("damper"):
            return 0.0
        rate = self.A @ v
        return np.sum(self.law(self.A @ x, rate, z, t) * rate, axis=0)

    def energy_accounted(self) -> bool:
        """Whether the energy methods cover this type's law; where they do not, the energy
        balance of a run is reported but not enforced."""
        cls = type(self)
        own = (
            cls.stored_energy is not TwoNodeElement.stored_energy
            or cls.dissipated_power is not TwoNodeElement.dissipated_power
        )
        return own or self._pure("spring") or self._pure("damper") or not (
            self.deflection_dependent or self.rate_dependent
        )


# ---------------------------------------------------------------------------------------------
# Registry
# ---------------------------------------------------------------------------------------------
_REGISTRY: dict[str, type[Element]] = {}
_ENTRY_POINTS_LOADED = False
ENTRY_POINT_GROUP = "netsim.elements"


def register(cls: type[Element]) -> type[Element]:
    """Class decorator: make ``cls`` available under ``cls.type_name``."""
    if not cls.type_name:
        raise TypeError(f"{cls.__name__} has no type_name")
    _REGISTRY[cls.type_name] = cls
    return cls


def _load_entry_points() -> None:
    # Loaded on first lookup of an unknown name, so start-up pays nothing when unused.
    global _ENTRY_POINTS_LOADED
    if _ENTRY_POINTS_LOADED:
        return
    _ENTRY_POINTS_LOADED = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        # One broken or rogue plugin must not take every command down: skip it and say why.
        dist = getattr(getattr(ep, "dist", None), "name", None) or "unknown distribution"
        label = f"plugin '{ep.name} = {getattr(ep, 'value', '?')}' (from {dist})"
        try:
            cls = ep.load()
        except Exception as exc:  # anything a plugin's import can raise, SyntaxError included
            reason = (str(exc).strip().splitlines() or [""])[0]
            warn(f"{label} skipped: it fails to load ({type(exc).__name__}: {reason})")
            continue
        if not (isinstance(cls, type) and issubclass(cls, Element)):
            warn(f"{label} skipped: it is not a netsim.elements.Element subclass")
            continue
        name = cls.type_name or ep.name
        taken = _REGISTRY.get(name)
        if taken is not None and taken is not cls:
            warn(
                f"{label} refused: type name '{name}' is already taken by "
                f"{taken.__module__}.{taken.__qualname__}; rename the plugin's type_name"
            )
            continue
        _REGISTRY[name] = cls


def element_types() -> dict[str, type[Element]]:
    """All registered element types, built-in and from entry points, by type name."""
    _load_entry_points()
    return dict(sorted(_REGISTRY.items()))


def element_type(name: str) -> type[Element]:
    """The element class registered as ``name``; a NetsimError suggests the closest name."""
    if name not in _REGISTRY:
        _load_entry_points()
    if name in _REGISTRY:
        return _REGISTRY[name]
    close = difflib.get_close_matches(name, list(_REGISTRY), n=1)
    hint = f"did you mean '{close[0]}'?" if close else f"known: {', '.join(sorted(_REGISTRY))}"
    raise NetsimError(f"unknown element type '{name}' ({hint})")
