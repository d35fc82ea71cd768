"""Model files: pydantic models of the YAML format, the one place defaults live.

A model file::

    name: maxwell-pole
    description: Ford Fiesta 873 kg into a rigid pole at 35 km/h (paper section 7.2)
    parameters: {m: 873 kg}                 # named values, usable wherever a quantity goes
    nodes:
      car:   {mass: m, v0: 35 km/h}
      joint: {}                             # zero-mass node
      pole:  {fixed: true}
    elements:
      damper: {type: damper, from: car, to: joint, c: 19546 N*s/m}
      crush:  {type: spring, from: joint, to: pole, k: 578171 N/m}
    simulate: {t_end: 0.3 s, dt: 0.1 ms}

Quantities are SI numbers, strings with units (converted by pint and checked for dimension)
or names from ``parameters``.  The element schema is generated from the element registry, so
every element type (built-in or from an entry point) documents its ports, parameters, units and
defaults in ``netsim schema`` without a second description anywhere.
"""

from __future__ import annotations

import difflib
import functools
import keyword
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model

from netsim.elements import element_types
from netsim.errors import NetsimError
from netsim.network import Network
from netsim.units import to_si

Quantity = Annotated[
    float | str,
    Field(description="an SI number, a quantity string such as '35 km/h', or a parameter name"),
]


class NodeSpec(BaseModel):
    """A node: a mass, a zero-mass joint (no mass given) or a fixed obstacle."""

    model_config = ConfigDict(extra="forbid")
    mass: Quantity | None = Field(None, description="mass [kg]; omitted: a zero-mass node")
    fixed: bool = Field(False, description="held at x0 for all time (pole, barrier)")
    x0: Quantity | None = Field(None, description="initial position [m], +x toward the obstacle")
    v0: Quantity | None = Field(None, description="initial velocity [m/s], +x toward the obstacle")


class SimulateSpec(BaseModel):
    """How to run the model (every field can be overridden on the command line)."""

    model_config = ConfigDict(extra="forbid")
    t_end: Quantity = Field(description="end time [s]")
    dt: Quantity | None = Field(None, description="output step [s]; omitted: solver steps")
    method: str = Field("auto", description="auto, exact, LSODA, BDF, Radau, RK45, DOP853")
    rtol: float = Field(1e-9, gt=0, description="relative tolerance")
    atol: float = Field(1e-12, gt=0, description="absolute tolerance")
    max_crush: list[str] | None = Field(
        None, description="nodes or elements whose maximum crush is located (default: masses)"
    )


def _port_field(port: str) -> str:
    return f"{port}_" if keyword.iskeyword(port) else port


def element_spec_models() -> dict[str, type[BaseModel]]:
    """One pydantic model per registered element type, generated from its declaration."""
    return _spec_models(tuple(element_types().items()))


@functools.cache
def _spec_models(types: tuple) -> dict[str, type[BaseModel]]:
    # keyed on the registry's content, so a type registered later gets its model too
    models = {}
    for name, cls in types:
        fields: dict[str, Any] = {
            "type": (Literal[name], Field(description=(cls.__doc__ or "").strip().split("\n")[0]))
        }
        for port in cls.ports:
            fields[_port_field(port)] = (
                str,
                Field(alias=port, description=f"node on port '{port}'"),
            )
        for p in cls.parameters:
            desc = f"{p.description} [{p.unit or '-'}]"
            default = ... if p.default is None else p.default
            fields[p.name] = (Quantity, Field(default, description=desc))
        models[name] = create_model(
            f"{cls.__name__}Spec",
            __config__=ConfigDict(extra="forbid", populate_by_name=True),
            **fields,
        )
    return models


def model_spec_class() -> type[BaseModel]:
    """The pydantic model of a whole model file (depends on the registered element types)."""
    return _model_class(tuple(element_spec_models().values()))


@functools.cache
def _model_class(union: tuple) -> type[BaseModel]:
    element = union[0] if len(union) == 1 else Annotated[_union(union), Field(discriminator="type")]
    return create_model(
        "ModelSpec",
        __config__=ConfigDict(extra="forbid"),
        __doc__="A netsim model file.",
        name=(str, Field(description="model name")),
        description=(str, Field("", description="what the model represents, with its source")),
        parameters=(dict[str, Quantity], Field(default_factory=dict, description="named values")),
        nodes=(dict[str, NodeSpec], Field(description="nodes by name")),
        elements=(dict[str, element], Field(default_factory=dict, description="elements by name")),
        simulate=(SimulateSpec, Field(description="run settings")),
        fitted=(
            dict[str, Any] | None,
            Field(
                None,
                description="provenance written by 'netsim fit': the data, channel, filter, "
                "window, target, standard errors and rms errors (SI); not read by simulate",
            ),
        ),
    )


def _union(types: tuple[type, ...]):
    out = types[0]
    for t in types[1:]:
        out = out | t
    return out


def json_schema() -> dict[str, Any]:
    """The JSON Schema of a model file (what ``netsim schema`` prints)."""
    return model_spec_class().model_json_schema(by_alias=True)


# ---------------------------------------------------------------------------------------------
# Loading with line numbers
# ---------------------------------------------------------------------------------------------
def _line_map(text: str, source: str) -> dict[tuple, int]:
    """Key path -> 1-based line of every mapping key; refuses duplicate keys."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{source}:{mark.line + 1}" if mark else source
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise NetsimError(
            f"YAML syntax error: {problem} (check indentation and quoting)", where
        ) from None
    lines: dict[tuple, int] = {}

    def walk(node, path):
        if isinstance(node, yaml.MappingNode):
            seen: dict[str, int] = {}
            for key, value in node.value:
                k = key.value
                line = key.start_mark.line + 1
                if k in seen:
                    raise NetsimError(
                        f"duplicate key '{k}' (first at line {seen[k]}); names must be unique",
                        f"{source}:{line} {'.'.join(map(str, (*path, k)))}",
                    )
                seen[k] = line
                lines[(*path, k)] = line
                walk(value, (*path, k))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                lines[(*path, i)] = item.start_mark.line + 1
                walk(item, (*path, i))

    if root is not None:
        walk(root, ())
    return lines


@dataclass
class Model:
    """A validated model file: its spec, where it came from, and the line of every key."""

    spec: BaseModel
    source: str = "<model>"
    lines: dict[tuple, int] | None = None

    def where(self, *path: Any) -> str:
        """``file:line key.path`` for error messages (the nearest enclosing key's line)."""
        lines = self.lines or {}
        p = tuple(path)
        while p and p not in lines:
            p = p[:-1]
        loc = f"{self.source}:{lines[p]}" if p in lines else self.source
        return f"{loc} {'.'.join(map(str, path))}" if path else loc

    # -- quantities ---------------------------------------------------------------------------
    def quantity(self, value: Any, unit: str, *path: Any) -> float:
        params = self.spec.parameters
        if isinstance(value, str) and value.strip() in params:
            value = params[value.strip()]
        try:
            return to_si(value, unit)
        except NetsimError as exc:
            if isinstance(value, str) and value.strip().isidentifier():
                close = difflib.get_close_matches(value.strip(), list(params), n=1)
                hint = (
                    f"did you mean '{close[0]}'?"
                    if close
                    else (f"declare it under parameters (known: {', '.join(params) or 'none'})")
                )
                raise NetsimError(
                    f"unknown parameter '{value}' ({hint})", self.where(*path)
                ) from None
            raise exc.located(self.where(*path)) from None

    # -- building -------------------------------------------------------------------------------
    def network(self) -> Network:
        """The :class:`Network` this file describes (SI values, checked)."""
        spec = self.spec
        net = Network(spec.name, spec.description)
        types = element_types()
        for name, node in spec.nodes.items():
            try:
                mass = (
                    0.0
                    if node.mass is None
                    else self.quantity(node.mass, "kg", "nodes", name, "mass")
                )
                x0 = None if node.x0 is None else self.quantity(node.x0, "m", "nodes", name, "x0")
                v0 = None if node.v0 is None else self.quantity(node.v0, "m/s", "nodes", name, "v0")
                if node.mass is not None and not mass > 0:
                    raise NetsimError(
                        f"mass must be > 0 kg, got {mass:g} (omit mass for a zero-mass node)"
                    )
                net.node(name, mass=mass, fixed=node.fixed, x0=x0, v0=v0)
            except NetsimError as exc:
                if exc.where:
                    raise
                raise NetsimError(exc.message, self.where("nodes", name)) from None
        for name, el in spec.elements.items():
            cls = types[el.type]
            ports = [getattr(el, _port_field(p)) for p in cls.ports]
            for port, node in zip(cls.ports, ports):
                if node not in spec.nodes:
                    close = difflib.get_close_matches(node, list(spec.nodes), n=1)
                    hint = f"did you mean '{close[0]}'? " if close else ""
                    raise NetsimError(
                        f"unknown node '{node}' ({hint}known: {', '.join(spec.nodes)})",
                        self.where("elements", name, port),
                    )
            params = {}
            for p in cls.parameters:
                raw = getattr(el, p.name)
                params[p.name] = self.quantity(raw, p.unit, "elements", name, p.name)
                problem = p.check(params[p.name])
                if problem:
                    raise NetsimError(problem, self.where("elements", name, p.name))
            try:
                net.add(name, cls, *ports, **params)
            except NetsimError as exc:
                raise NetsimError(exc.message, self.where("elements", name)) from None
        return net

    def run_settings(self) -> dict[str, Any]:
        """Keyword arguments of :func:`netsim.simulate` from the ``simulate`` section (SI)."""
        s = self.spec.simulate
        out: dict[str, Any] = {
            "t_end": self.quantity(s.t_end, "s", "simulate", "t_end"),
            "method": s.method,
            "rtol": s.rtol,
            "atol": s.atol,
        }
        if s.dt is not None:
            out["dt"] = self.quantity(s.dt, "s", "simulate", "dt")
        if s.max_crush is not None:
            out["max_crush_of"] = list(s.max_crush)
        return out

    # -- writing -------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return self.spec.model_dump(by_alias=True, exclude_none=True, mode="json")

    def to_yaml(self) -> str:
        """The model as YAML; loading it gives the same spec."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False, allow_unicode=True)

    def with_overrides(self, assignments: list[str]) -> Model:
        """A copy with ``NAME=VALUE`` assignments applied: a parameter name, or a dotted key
        path such as ``nodes.car.v0`` or ``simulate.t_end``."""
        data = self.to_dict()
        for item in assignments:
            name, sep, raw = item.partition("=")
            name = name.strip()
            if not sep or not name:
                raise NetsimError(f"--set '{item}': write NAME=VALUE, e.g. --set m='900 kg'")
            value = yaml.safe_load(raw) if raw.strip() else raw
            if name in data.get("parameters", {}):
                data["parameters"][name] = value
                continue
            keys = name.split(".")
            target = data
            for key in keys[:-1]:
                if not isinstance(target, dict) or key not in target:
                    known = ", ".join(data.get("parameters", {})) or "none"
                    raise NetsimError(
                        f"--set '{item}': '{name}' is neither a parameter (known: {known}) nor "
                        "a key path of the model such as nodes.car.v0"
                    )
                target = target[key]
            if not isinstance(target, dict):
                raise NetsimError(f"--set '{item}': '{name}' is not a key path of the model")
            target[keys[-1]] = value
        return from_dict(data, self.source, self.lines)


def _describe_error(err: dict[str, Any], data: dict[str, Any]) -> tuple[tuple, str]:
    """Turn one pydantic error into (key path, message with the fix)."""
    loc = list(err["loc"])
    kind = err["type"]
    # drop the discriminator tag pydantic inserts after elements.NAME
    if (
        len(loc) >= 3
        and loc[0] == "elements"
        and isinstance(loc[2], str)
        and loc[2] in element_types()
    ):
        el_type = loc.pop(2)
    else:
        el_type = None
    path = tuple(loc)
    field = str(loc[-1]) if loc else ""
    if kind == "union_tag_invalid":
        given = err.get("ctx", {}).get("tag", "?")
        close = difflib.get_close_matches(str(given), list(element_types()), n=1)
        hint = f"did you mean '{close[0]}'?" if close else f"known: {', '.join(element_types())}"
        return path + ("type",), f"unknown element type '{given}' ({hint})"
    if kind == "union_tag_not_found":
        return path, f"missing 'type' (one of: {', '.join(element_types())})"
    if el_type is not None:
        cls = element_types()[el_type]
        names = [p.name for p in cls.parameters]
        if kind == "missing":
            par = {p.name: p for p in cls.parameters}.get(field)
            what = f"parameter '{field}' ({par.description}, {par.unit})" if par else f"'{field}'"
            return path, f"missing {what} for a {el_type}"
        if kind == "extra_forbidden":
            close = difflib.get_close_matches(field, names + list(cls.ports), n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            return path, (
                f"unknown parameter '{field}' for a {el_type} ({hint}ports: "
                f"{', '.join(cls.ports)}; parameters: {', '.join(names)})"
            )
    if kind == "extra_forbidden":
        return path, f"unknown key '{field}' (see 'netsim schema' for the allowed keys)"
    if kind == "missing":
        return path, f"missing required key '{field}'"
    return path, f"{err['msg']} (got {err.get('input')!r})"


def from_dict(data: Any, source: str = "<model>", lines: dict[tuple, int] | None = None) -> Model:
    """Validate a parsed model file; errors name ``source:line key.path``."""
    if not isinstance(data, dict):
        raise NetsimError(
            "a model file must be a mapping with name, nodes, elements, simulate", source
        )
    try:
        spec = model_spec_class().model_validate(data)
    except ValidationError as exc:
        # An unknown key is usually a misspelt required one: report it first, with the hint.
        errors = exc.errors()
        rank = {"union_tag_invalid": 0, "extra_forbidden": 1}
        err = min(errors, key=lambda e: rank.get(e["type"], 2))
        path, message = _describe_error(err, data)
        if err["type"] == "extra_forbidden":
            missing = [
                str(e["loc"][-1])
                for e in errors
                if e["type"] == "missing" and e["loc"][:-1] == err["loc"][:-1]
            ]
            close = difflib.get_close_matches(str(err["loc"][-1]), missing, n=1)
            if close:
                message += f"; did you mean '{close[0]}'?"
        model = Model(None, source, lines)  # type: ignore[arg-type]
        raise NetsimError(message, model.where(*path)) from None
    names = set(spec.nodes)
    clash = sorted(names & set(spec.elements))
    model = Model(spec, source, lines)
    if clash:
        raise NetsimError(
            f"'{clash[0]}' names both a node and an element; rename one",
            model.where("elements", clash[0]),
        )
    return model


def load(path: str | Path) -> Model:
    """Read and validate a model file; every error is a one-line NetsimError with file:line."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise NetsimError(f"cannot read model file: {exc.strerror}", str(p)) from None
    lines = _line_map(text, str(p))
    data = yaml.safe_load(text)
    return from_dict(data, str(p), lines)


def from_network(net: Network, t_end: float, dt: float | None = None) -> Model:
    """A model file (SI numbers) for a network built in Python."""
    types = {cls: name for name, cls in element_types().items()}
    nodes: dict[str, Any] = {}
    for n in net.nodes.values():
        d: dict[str, Any] = {}
        if n.mass:
            d["mass"] = n.mass
        if n.fixed:
            d["fixed"] = True
        if n.x0 is not None:
            d["x0"] = n.x0
        if n.v0 is not None:
            d["v0"] = n.v0
        nodes[n.name] = d
    elements: dict[str, Any] = {}
    for el in net.elements.values():
        d = {"type": types[el.type]}
        d.update(dict(zip(el.type.ports, el.nodes)))
        for k, v in el.params.items():
            if callable(v):
                raise NetsimError(
                    f"element '{el.name}': a function of time cannot be written to YAML"
                )
            d[k] = v
        elements[el.name] = d
    sim: dict[str, Any] = {"t_end": t_end}
    if dt is not None:
        sim["dt"] = dt
    return from_dict(
        {
            "name": net.name,
            "description": net.description,
            "nodes": nodes,
            "elements": elements,
            "simulate": sim,
        }
    )
