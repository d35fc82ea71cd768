"""Nodes, elements and the networkx graph that holds them: what a model *is*, before any equation.

Units are SI throughout (kg, m, m/s, N, N/m, N s/m); the unit-aware front end is
:mod:`netsim.spec`.  Signs: +x points toward the obstacle; see :mod:`netsim.elements.base`.
"""

from __future__ import annotations

import difflib
import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from netsim.curves import CurveError, form_of, key_path, read_curve
from netsim.elements import element_type
from netsim.elements.base import Element
from netsim.errors import KeyPathError, NetsimError
from netsim.timefunc import read_function
from netsim.units import to_si

if TYPE_CHECKING:
    import networkx as nx

Quantity = float | str  # an SI number, or a string with a unit such as "35 km/h"


def _si(value: Any, unit: str, node: str, what: str) -> float:
    """A node value in SI: numbers pass as they are, strings are converted with their unit."""
    if isinstance(value, str):
        try:
            return to_si(value, unit)
        except NetsimError as exc:
            raise NetsimError(f"node '{node}': {what}: {exc}") from None
    if isinstance(value, bool):
        raise NetsimError(f"node '{node}': {what} must be a number in {unit}, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise NetsimError(
            f"node '{node}': {what} must be a number in {unit} or a quantity such as "
            f"'10 {unit}', got {value!r}"
        ) from None


@dataclass
class Node:
    """A connection point on the axis.

    ``mass`` [kg] (0: a zero-mass node); ``fixed``: held at ``x0`` for all time (pole, barrier,
    ground); ``x0`` [m] and ``v0`` [m/s] initial position and velocity, ``None`` meaning "not
    given" (0 for masses and fixed nodes; computed for zero-mass nodes from their force balance,
    which is how netsim keeps their initial values consistent); ``prescribed``: a
    :class:`~netsim.motion.PrescribedMotion` that drives the node (a sled, a vehicle's measured
    motion), starting from ``x0`` and ``v0``.
    """

    name: str
    mass: float = 0.0
    fixed: bool = False
    x0: float | None = None
    v0: float | None = None
    prescribed: Any = None


@dataclass
class ElementInstance:
    """One element of a network: its type, the nodes on its ports and its SI parameters."""

    name: str
    type: type[Element]
    nodes: tuple[str, ...]
    params: dict[str, Any] = field(default_factory=dict)


class Network:
    """A translational network under construction.

    Build it with :meth:`node` (or the shortcuts :meth:`mass`, :meth:`fixed`) and :meth:`add`
    (or :meth:`spring`, :meth:`damper`, :meth:`inerter`, :meth:`force`); every call validates
    its input and returns the network so calls chain::

        net = (Network("maxwell")
               .mass("car", 873, v0=9.86).node("joint").fixed("pole")
               .damper("c1", "car", "joint", c=19546).spring("k1", "joint", "pole", k=578171))

    :attr:`graph` is a ``networkx.MultiGraph``: nodes carry their :class:`Node` as ``data``,
    edges are two-node elements keyed by element name.
    """

    def __init__(self, name: str = "network", description: str = "") -> None:
        self.name = name
        self.description = description
        self.nodes: dict[str, Node] = {}
        self.elements: dict[str, ElementInstance] = {}

    # -- nodes ------------------------------------------------------------------------------
    def node(
        self,
        name: str,
        mass: Quantity = 0.0,
        fixed: bool = False,
        x0: Quantity | None = None,
        v0: Quantity | None = None,
        prescribed: dict[str, Any] | None = None,
    ) -> Network:
        """Add a node; ``mass`` [kg] >= 0, ``x0`` [m], ``v0`` [m/s] (see :class:`Node`).

        Each value is a number in SI units or a quantity string such as ``"250 kg"`` or
        ``"35 km/h"`` (converted, with its dimension checked, as in model files).
        ``prescribed``: ``{"acceleration": A}`` (or ``"velocity"``, ``"position"``), A a number
        or a callable of t [s] in SI, or a :mod:`netsim.timefunc` function: the node is
        driven, from ``x0`` and ``v0`` (see :mod:`netsim.motion`).
        """
        mass = _si(mass, "kg", name, "mass")
        x0 = None if x0 is None else _si(x0, "m", name, "x0")
        v0 = None if v0 is None else _si(v0, "m/s", name, "v0")
        if name in self.nodes or name in self.elements:
            raise NetsimError(f"duplicate name '{name}' (node and element names must be unique)")
        if not np.isfinite(mass) or mass < 0:
            raise NetsimError(f"node '{name}': mass must be >= 0 kg, got {mass}")
        if fixed and mass:
            raise NetsimError(f"node '{name}': a fixed node cannot carry a mass; drop one of them")
        if fixed and v0:
            raise NetsimError(f"node '{name}': a fixed node cannot move; remove v0")
        for label, value in (("x0", x0), ("v0", v0)):
            if value is not None and not np.isfinite(value):
                raise NetsimError(f"node '{name}': {label} must be finite, got {value}")
        motion = None
        if prescribed is not None:
            motion = _motion(name, prescribed, fixed, x0, v0)
            _check_no_impulse(name, motion, mass)
        self.nodes[name] = Node(name, float(mass), fixed, x0, v0, motion)
        return self

    def mass(
        self, name: str, mass: Quantity, x0: Quantity | None = None, v0: Quantity | None = None
    ) -> Network:
        """Add a node with ``mass`` [kg] > 0 (numbers in SI units, or quantity strings)."""
        mass = _si(mass, "kg", name, "mass")
        if not mass > 0:
            raise NetsimError(f"node '{name}': mass must be > 0 kg, got {mass}")
        return self.node(name, mass=mass, x0=x0, v0=v0)

    def fixed(self, name: str, x0: Quantity = 0.0) -> Network:
        """Add a node held at ``x0`` [m] (a number, or a quantity string such as ``"5 cm"``)."""
        return self.node(name, fixed=True, x0=x0)

    # -- elements -----------------------------------------------------------------------------
    def add(self, name: str, type: str | type[Element], *nodes: str, **params: Any) -> Network:
        """Add an element of ``type`` (a registered name or an Element subclass) on ``nodes``.

        Parameters are keyed by the type's parameter names: SI numbers or quantity strings in
        any unit of the right dimension (``k="578 kN/m"``); missing ones take their defaults,
        unknown ones are an error.
        """
        cls = element_type(type) if isinstance(type, str) else type
        self.check_place(name, cls, nodes)
        self.elements[name] = ElementInstance(
            name, cls, tuple(nodes), check_params(name, cls, params)
        )
        return self

    def check_place(self, name: str, cls: type[Element], nodes: tuple[str, ...]) -> None:
        """Refuse an element ``name`` of ``cls`` on ``nodes`` that cannot go in: a name taken,
        the wrong number of nodes, an unknown node, a node joined to itself."""
        if name in self.elements or name in self.nodes:
            raise NetsimError(f"duplicate name '{name}' (node and element names must be unique)")
        if len(nodes) != len(cls.ports):
            raise NetsimError(
                f"element '{name}' ({cls.type_name}) connects {len(cls.ports)} node(s) "
                f"({', '.join(cls.ports)}), got {len(nodes)}"
            )
        for port, node in zip(cls.ports, nodes):
            if node not in self.nodes:
                close = difflib.get_close_matches(str(node), list(self.nodes), n=1)
                hint = f"did you mean '{close[0]}'? " if close else ""
                known = ", ".join(self.nodes) or "none yet"
                raise NetsimError(
                    f"element '{name}' {port}: unknown node '{node}' ({hint}known: {known})"
                )
        if len(set(nodes)) != len(nodes):
            raise NetsimError(f"element '{name}' connects node '{nodes[0]}' to itself")

    def add_checked(
        self, name: str, cls: type[Element], nodes: tuple[str, ...], params: dict[str, Any]
    ) -> None:
        """Add an element whose place :meth:`check_place` has checked and whose ``params``
        are :func:`check_params`' SI values for an element of ``cls`` given the same values
        (a model file's many equal elements are converted and checked once)."""
        self.elements[name] = ElementInstance(name, cls, nodes, params)

    def add_like(self, name: str, like: Node) -> None:
        """Add a node ``name`` with the values of node ``like`` (which :meth:`node` checked;
        not a driven one), under a name not taken yet."""
        if name in self.nodes or name in self.elements:
            raise NetsimError(f"duplicate name '{name}' (node and element names must be unique)")
        self.nodes[name] = Node(name, like.mass, like.fixed, like.x0, like.v0)

    def spring(self, name: str, a: str, b: str, k: Quantity, length: Quantity = 0.0) -> Network:
        """Linear spring from ``a`` to ``b``: ``k`` [N/m], free ``length`` [m]."""
        return self.add(name, "spring", a, b, k=k, length=length)

    def damper(self, name: str, a: str, b: str, c: Quantity) -> Network:
        """Linear damper from ``a`` to ``b``: ``c`` [N s/m]."""
        return self.add(name, "damper", a, b, c=c)

    def inerter(self, name: str, a: str, b: str, inertance: Quantity) -> Network:
        """Inerter from ``a`` to ``b`` with ``inertance`` [kg] (its parameter ``b``)."""
        return self.add(name, "inerter", a, b, b=inertance)

    def force(self, name: str, node: str, F: Any) -> Network:
        """External force on ``node``: ``F`` [N] along +x, a constant, a time function (a
        :mod:`netsim.timefunc` object or mapping such as ``{"shape": "half-sine", "amplitude":
        "5 kN", "duration": "80 ms"}``) or a callable of t [s]."""
        return self.add(name, "force", node, F=F)

    # -- views ----------------------------------------------------------------------------------
    @property
    def graph(self) -> nx.MultiGraph:
        """The topology: node attribute ``data`` (a Node), edge attributes ``name``, ``data``."""
        import networkx as nx  # imported here: a plain simulation never needs it

        g = nx.MultiGraph(name=self.name)
        for node in self.nodes.values():
            g.add_node(node.name, data=node)
        for el in self.elements.values():
            first = el.nodes[0]
            for other in el.nodes[1:]:
                g.add_edge(first, other, key=el.name, name=el.name, data=el)
        return g

    def __repr__(self) -> str:
        return f"Network({self.name!r}, {len(self.nodes)} nodes, {len(self.elements)} elements)"


def _motion(name: str, prescribed: Any, fixed: bool, x0, v0):
    from netsim.motion import KINDS, PrescribedMotion, is_pulse, prescribed_motion

    if fixed:
        raise NetsimError(
            f"node '{name}': a node cannot be both fixed and prescribed; drop one of them"
        )
    if isinstance(prescribed, PrescribedMotion):
        return prescribed
    if not (isinstance(prescribed, dict) and len(prescribed) == 1):
        raise NetsimError(
            f"node '{name}': prescribed must give exactly one of {', '.join(KINDS)}, "
            f"e.g. {{'acceleration': -200.0}}, got {prescribed!r}"
        )
    ((kind, fn),) = prescribed.items()
    if kind in KINDS and isinstance(fn, dict | str):  # a time function's mapping, or '5 m/s'
        unit = {"position": "m", "velocity": "m/s", "acceleration": "m/s^2"}[kind]
        try:
            fn = read_function(fn, unit, what=kind)
        except KeyPathError as exc:
            raise NetsimError(
                f"node '{name}': prescribed.{key_path((kind, *exc.path))}: {exc.message}"
            ) from None
    if kind not in KINDS:
        close = difflib.get_close_matches(str(kind), KINDS, n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise NetsimError(
            f"node '{name}': prescribed '{kind}' is not a motion ({hint}one of {', '.join(KINDS)})"
        )
    pulse = is_pulse(fn)
    motion = prescribed_motion(kind, fn, x0 or 0.0, v0 or 0.0)
    # a velocity or position given as a function fixes v0 (and x0) itself: a different value
    # given with it would silently not be the motion the user meant (a pulse's own v0)
    x_start, v_start, _ = (float(q[0]) for q in motion.at(np.zeros(1)))
    for key, given, start in (("x0", x0, x_start), ("v0", v0, v_start)):
        if given is not None and abs(given - start) > 1e-9 * max(1.0, abs(start)):
            unit = "m" if key == "x0" else "m/s"
            raise KeyPathError(
                f"node '{name}': {key} = {given:.10g} {unit}, but its prescribed motion starts "
                f"with {key} = {start:.10g} {unit} (drop {key}, or make the motion start there"
                + ("; a pulse takes its impact speed as {pulse: ..., v0: ...})" if pulse else ")"),
                (key,),
            )
    return motion


@functools.cache
def _declared(cls: type[Element]) -> dict[str, Any]:
    """The parameters of an element type by name (a type's declaration never changes)."""
    return {p.name: p for p in cls.parameters}


def _check_no_impulse(name: str, motion: Any, mass: float) -> None:
    """Refuse a driven position that jumps (an infinite velocity), and a driven velocity that
    jumps on a node with mass (an infinite force on it): no run can take either, and its
    energy check would fail without saying why.  The jumps are looked for at the motion's
    breakpoints, between the values just before and at each."""
    breaks = np.asarray(getattr(motion, "breakpoints", ()), dtype=float)
    if not len(breaks):
        return
    before = motion.at(np.nextafter(breaks, -np.inf))
    at = motion.at(breaks)
    for q, what, fix in (
        (
            0,
            "position",
            "give it as a velocity or an acceleration, which integrate to a continuous position",
        ),
        (1, "velocity", "give it as an acceleration, or drive a node without mass"),
    ):
        if q == 1 and not mass:
            continue
        jump = np.abs(np.asarray(at[q]) - np.asarray(before[q]))
        scale = max(float(np.max(np.abs(at[q]), initial=0.0)), 1e-300)
        k = int(np.argmax(jump))
        if jump[k] > 1e-6 * scale:
            raise NetsimError(
                f"node '{name}': its prescribed {what} jumps by {jump[k]:.6g} at t = "
                f"{breaks[k]:.6g} s, an impulse no run can take; {fix}"
            )


def check_params(name: str, cls: type[Element], given: dict[str, Any]) -> dict[str, Any]:
    """Complete ``given`` with defaults and check names and bounds; return the SI values.

    A ``kind="curve"`` parameter takes a mapping ``{deflection: [...], force: [...]}`` (a
    force-rate table: ``{rate: [...], force: [...]}``) or ``{file: PATH}`` (relative to the
    working directory), an array-like (2, n) or a pair ``(abscissae, forces)`` in SI, and
    becomes a float array (2, n) (:mod:`netsim.curves`).
    A ``kind="function"`` parameter takes a constant, a time function's mapping (files relative
    to the working directory) or object, whose unit is checked, or any callable of t [s]
    (:mod:`netsim.timefunc`).
    """
    declared = _declared(cls)
    if not given.keys() <= declared.keys():
        extra = sorted(set(given) - set(declared))
        raise NetsimError(
            f"element '{name}' ({cls.type_name}): unknown parameter '{extra[0]}' "
            f"(parameters: {', '.join(declared) or 'none'})"
        )
    out: dict[str, Any] = {}
    for pname, par in declared.items():
        if pname in given:
            value = given[pname]
        elif par.default is not None:
            value = par.default
        else:
            raise NetsimError(
                f"element '{name}' ({cls.type_name}): missing parameter '{pname}' "
                f"({par.description}, {par.unit})"
            )
        if par.kind == "curve":
            try:
                value = read_curve(value, form=form_of(par))
            except CurveError as exc:
                raise NetsimError(
                    f"element '{name}' ({cls.type_name}): {key_path((pname, *exc.path))}: "
                    f"{exc.message}"
                ) from None
        elif par.kind == "function":
            try:
                value = read_function(value, par.unit, what=pname)
            except KeyPathError as exc:
                raise NetsimError(
                    f"element '{name}' ({cls.type_name}): {key_path((pname, *exc.path))}: "
                    f"{exc.message}"
                ) from None
        elif type(value) is float:
            pass  # SI already (a model file's values come so)
        elif isinstance(value, str):
            try:
                value = to_si(value, par.unit)
            except NetsimError as exc:
                raise NetsimError(f"element '{name}' ({cls.type_name}): {pname}: {exc}") from None
        else:
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise NetsimError(
                    f"element '{name}' ({cls.type_name}): {pname} must be a number in "
                    f"{par.unit}, got {value!r}"
                ) from None
        problem = par.check(value)
        if problem:
            raise NetsimError(f"element '{name}' ({cls.type_name}): {problem}")
        out[pname] = value
    problem = cls.check_values(out)
    if problem:
        raise NetsimError(f"element '{name}' ({cls.type_name}): {problem}")
    return out
