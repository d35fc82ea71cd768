"""Validation of the common model file without pydantic, to the same values.

pydantic and the classes of :mod:`netsim.schema` cost a short ``netsim simulate`` about a tenth
of its run (their import, and a model class per element type), and a big model a Python
object per node and element.  :func:`plain_spec` validates the usual shape of a model file
itself: the sections and keys of :mod:`netsim.schema`, quantities that are numbers or text,
nodes that are not driven, elements whose parameters are all quantities (no curve, no time
function), tolerances given as numbers.  It gives the values pydantic gives (an integer
becomes a float, a default its value), in :class:`Plain` objects with the attributes of the
pydantic models; or None, for anything else, and :func:`netsim.spec.from_dict` asks pydantic,
which reads it or says what is wrong, as ever (tests/test_plainspec.py compares the two).

Defaults live in the element registry and in :data:`SIMULATE_DEFAULTS` (which
:class:`netsim.schema.SimulateSpec` uses too).
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable
from typing import Any

from netsim.elements import element_types
from netsim.solve import METHODS

SIMULATE_DEFAULTS: dict[str, Any] = {
    "dt": None,
    "method": "auto",
    "rtol": 1e-9,
    "atol": 1e-12,
    "max_crush": None,
}
MODEL_KEYS = frozenset(("name", "description", "parameters", "nodes", "elements", "simulate",
                        "fitted"))  # fmt: skip
NODE_KEYS = frozenset(("mass", "fixed", "x0", "v0", "prescribed"))
SIMULATE_KEYS = frozenset(("t_end", *SIMULATE_DEFAULTS))


_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


class _Decline(Exception):
    """Not the common shape: pydantic validates it."""


class Plain:
    """The field values of one validated mapping as attributes, as its pydantic model holds
    them.  ``model_dump`` has pydantic (imported then) validate and dump the same input, so it
    gives what the pydantic model would.  Nodes and elements (a big model's million) are
    :func:`_slotted` subclasses: a few slots, no ``__dict__``."""

    __slots__ = ("_model", "_given")
    _fields: tuple[str, ...] = ()

    def model_dump(self, **options: Any) -> dict[str, Any]:
        return self._model().model_validate(self._given).model_dump(**options)

    def fields(self) -> dict[str, Any]:
        if self._fields:
            return {k: getattr(self, k) for k in self._fields}
        return dict(vars(self))

    def __eq__(self, other: object) -> bool:
        # equal to a Plain, or to a pydantic model, of the same field values
        mine = self.fields()
        if isinstance(other, Plain):
            return mine == other.fields()
        declared = getattr(type(other), "model_fields", None)
        if declared is None:
            return NotImplemented
        # compared as lists are (an object equals itself: a nan field too), as pydantic does
        return declared.keys() == mine.keys() and [getattr(other, k) for k in mine] == list(
            mine.values()
        )

    __hash__ = None  # type: ignore[assignment]  (mutable, as pydantic's models)

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in self.fields().items())
        return f"Plain({fields})"


class _Open(Plain):
    """A Plain with a ``__dict__``: the model file's and its ``simulate`` section's."""

    def __init__(self, model: Callable[[], Any], given: dict[str, Any], values: dict) -> None:
        self._model, self._given = model, given
        self.__dict__.update(values)


@functools.cache
def _slotted(fields: tuple[str, ...]) -> type[Plain]:
    """A Plain of ``fields`` in slots, made by ``make(model, given, values in field order)``."""
    cls = type("Plain", (Plain,), {"__slots__": fields, "_fields": fields})
    setters = tuple(getattr(cls, f).__set__ for f in fields)

    def make(model: Callable[[], Any], given: dict[str, Any], values: list) -> Plain:
        obj = object.__new__(cls)
        obj._model, obj._given = model, given
        for put, value in zip(setters, values):
            put(obj, value)
        return obj

    cls.make = staticmethod(make)
    return cls


_NODE = _slotted(("mass", "fixed", "x0", "v0", "prescribed"))


def plain_spec(data: Any) -> Plain | None:
    """The validated spec of the model file ``data``, or None where pydantic must say."""
    try:
        return _model(data)
    except _Decline:
        return None


def _model(data: Any) -> Plain:
    if type(data) is not dict or not data.keys() <= MODEL_KEYS:
        raise _Decline
    name = data.get("name")
    description = data.get("description", "")
    if type(name) is not str or type(description) is not str:
        raise _Decline
    parameters = _mapping(data.get("parameters", {}))
    nodes = _mapping(data.get("nodes"))
    elements = _mapping(data.get("elements", {}))
    fitted = data.get("fitted")
    if fitted is not None:
        fitted = dict(_mapping(fitted))
    values = {
        "name": name,
        "description": description,
        "parameters": {k: _quantity(v) for k, v in parameters.items()},
        "nodes": {k: _node(v) for k, v in nodes.items()},
        "elements": _elements(elements),
        "simulate": _simulate(data.get("simulate")),
        "fitted": fitted,
    }
    used = {el.type for el in values["elements"].values()}
    return _Open(lambda: _schema().model_spec_class(used), data, values)


def _schema():
    from netsim import schema  # pydantic: only when a dump is asked for

    return schema


def _mapping(value: Any) -> dict[str, Any]:
    if type(value) is not dict or not all(type(k) is str for k in value):
        raise _Decline
    return value


def _quantity(value: Any) -> float | str:
    kind = type(value)
    if kind is float or kind is str:
        return value
    if kind is int:  # pydantic's strict float takes an integer, as a float
        try:
            return float(value)
        except OverflowError:  # pydantic says "a valid number"
            raise _Decline from None
    raise _Decline


def _optional(given: dict[str, Any], key: str) -> float | str | None:
    value = given.get(key)
    return None if value is None else _quantity(value)


def _node(given: Any) -> Plain:
    if type(given) is not dict or not given.keys() <= NODE_KEYS:
        raise _Decline
    if given.get("prescribed") is not None:  # a driven node's motion: pydantic reads it
        raise _Decline
    fixed = given.get("fixed", False)
    if type(fixed) is not bool:
        raise _Decline
    values = [_optional(given, "mass"), fixed, _optional(given, "x0"), _optional(given, "v0"),
              None]  # fmt: skip
    return _NODE.make(_node_model, given, values)


def _node_model() -> Any:
    return _schema().NodeSpec


def _elements(given: dict[str, Any]) -> dict[str, Plain]:
    kinds: dict[str, tuple] = {}  # type name -> what its elements are read with
    out = {}
    for name, el in given.items():
        if type(el) is not dict:
            raise _Decline
        type_name = el.get("type")
        kind = kinds.get(type_name) if type(type_name) is str else None
        if kind is None:
            kind = kinds[type_name] = _kind(type_name)
        allowed, ports, quantities, model, make = kind
        if not el.keys() <= allowed:
            raise _Decline
        values = [type_name]
        for port in ports:
            node = el.get(port)
            if type(node) is not str:
                raise _Decline
            values.append(node)
        for param, default in quantities:
            value = el.get(param)
            if value is None:
                if default is None or param in el:  # missing and required, or given as null
                    raise _Decline
                values.append(default)
            else:
                values.append(_quantity(value))
        out[name] = make(model, el, values)
    return out


def _kind(type_name: Any) -> tuple:
    """(keys allowed, ports, (parameter, default) pairs, the pydantic model, the maker of its
    Plain) of elements of ``type_name``; an unknown type, or one with a curve or a time function, is
    pydantic's to read."""
    from netsim.spec import _port_field

    cls = element_types().get(type_name) if type(type_name) is str else None
    if cls is None or any(p.kind in ("curve", "function") for p in cls.parameters):
        raise _Decline
    quantities = tuple((p.name, p.default) for p in cls.parameters)
    allowed = frozenset(("type", *cls.ports, *(p.name for p in cls.parameters)))
    fields = ("type", *map(_port_field, cls.ports), *(p.name for p in cls.parameters))
    model = functools.partial(_element_model, type_name, cls)
    return allowed, cls.ports, quantities, model, _slotted(fields).make


def _element_model(type_name: str, cls: type) -> Any:
    return _schema()._spec_model(type_name, cls)


def _simulate(given: Any) -> Plain:
    if type(given) is not dict or "t_end" not in given or not given.keys() <= SIMULATE_KEYS:
        raise _Decline
    method = given.get("method", SIMULATE_DEFAULTS["method"])
    if type(method) is not str or method not in METHODS:
        raise _Decline
    max_crush = given.get("max_crush")
    if max_crush is not None:
        if type(max_crush) is not list or not all(type(x) is str for x in max_crush):
            raise _Decline
        max_crush = list(max_crush)
    values = {
        "t_end": _quantity(given["t_end"]),
        "dt": _optional(given, "dt"),
        "method": method,
        "rtol": _tolerance(given.get("rtol", SIMULATE_DEFAULTS["rtol"])),
        "atol": _tolerance(given.get("atol", SIMULATE_DEFAULTS["atol"])),
        "max_crush": max_crush,
    }
    return _Open(lambda: _schema().SimulateSpec, given, values)


def _tolerance(value: Any) -> float:
    # a number, or a decimal number's text: YAML 1.1 reads 1e-6 as text (its floats have a dot),
    # which pydantic's lax float reads as the number (both round it correctly)
    if type(value) is str and _DECIMAL.fullmatch(value):
        value = float(value)
    if type(value) not in (int, float):
        raise _Decline
    try:
        value = float(value)
    except OverflowError:
        raise _Decline from None
    if not (math.isfinite(value) and value > 0):
        raise _Decline
    return value
