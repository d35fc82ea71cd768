"""The pydantic models of the model-file format: what :func:`netsim.spec.from_dict` validates
a model file against where :mod:`netsim.plainspec` does not (every file it refuses, and every
error message), ``netsim schema``, and the writing of a model back to YAML.

Imported only when needed: pydantic and these classes cost a short run about a tenth of its time.
The element models are generated from the element registry, each when first needed.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictBool,
    StrictFloat,
    StrictStr,
    WithJsonSchema,
    create_model,
)

from netsim import curves, timefunc
from netsim.elements import element_types
from netsim.plainspec import SIMULATE_DEFAULTS
from netsim.solve import METHODS
from netsim.spec import _no_bool_message, _port_field
from netsim.units import shorten


def _no_bool(value: Any) -> Any:
    # pydantic would read true as 1.0; a boolean where a number goes is a mistake
    if isinstance(value, bool):
        raise ValueError(_no_bool_message(value))
    return value


# strict members: a boolean is neither (pydantic's lax float would read true as 1.0), without a
# Python call per value; _describe_error says "expected a number, got true"
Quantity = Annotated[
    StrictFloat | StrictStr,
    Field(description="an SI number, a quantity string such as '35 km/h', or a parameter name"),
]
Tolerance = Annotated[float, Field(gt=0, allow_inf_nan=False), BeforeValidator(_no_bool)]


@functools.cache
def _table(form: curves.Form) -> Any:
    """The field type of a table of ``form`` (:mod:`netsim.curves`): a mapping, whose forms and
    values are read by netsim.curves when the network is built, with the lines."""

    def mapping(value: Any) -> Any:
        if not isinstance(value, dict):
            raise ValueError(
                f"a {form.noun} is a mapping: {form.example} or {{file: PATH}}, got "
                f"{shorten(value)}"
            )
        return value

    return Annotated[
        dict[str, Any], BeforeValidator(mapping), WithJsonSchema(curves.json_schema(form))
    ]


def _function(value: Any) -> Any:
    # a constant, or a time function's mapping, read by netsim.timefunc with the lines
    if isinstance(value, bool) or not isinstance(value, int | float | str | dict):
        got = str(value).lower() if isinstance(value, bool) else shorten(value)
        raise ValueError(
            "expected a number, a quantity such as '5 kN', a parameter name, or a time function "
            "{shape: ...}, {table: {t: [...], value: [...]}}, {file: PATH, ...} or "
            f"{{pulse: PATH, ...}}, got {got}"
        )
    return value


Function = Annotated[
    float | str | dict[str, Any],
    BeforeValidator(_function),
    WithJsonSchema(timefunc.JSON_SCHEMA),
]


class PrescribedSpec(BaseModel):
    """The motion that drives a node: exactly one of position, velocity or acceleration."""

    model_config = ConfigDict(extra="forbid")
    position: Function | None = Field(None, description="position [m] as a time function")
    velocity: Function | None = Field(None, description="velocity [m/s] as a time function")
    acceleration: Function | None = Field(
        None, description="acceleration [m/s^2] as a time function (g allowed; or a pulse)"
    )


class NodeSpec(BaseModel):
    """A node: a mass, a zero-mass joint (no mass given), a fixed obstacle or a driven node."""

    model_config = ConfigDict(extra="forbid")
    mass: Quantity | None = Field(None, description="mass [kg]; omitted: a zero-mass node")
    fixed: StrictBool = Field(False, description="held at x0 for all time (pole, barrier)")
    x0: Quantity | None = Field(None, description="initial position [m], +x toward the obstacle")
    v0: Quantity | None = Field(None, description="initial velocity [m/s], +x toward the obstacle")
    prescribed: PrescribedSpec | None = Field(
        None, description="driven: its motion given as a function of time (from x0 and v0)"
    )


class SimulateSpec(BaseModel):
    """How to run the model (every field can be overridden on the command line)."""

    model_config = ConfigDict(extra="forbid")
    t_end: Quantity = Field(description="end time [s], > 0")
    dt: Quantity | None = Field(
        None, description="output step [s], 0 < dt <= t_end; omitted: solver steps"
    )
    method: Literal[METHODS] = Field(
        SIMULATE_DEFAULTS["method"], description="solver; auto picks exact or LSODA"
    )
    rtol: Tolerance = Field(SIMULATE_DEFAULTS["rtol"], description="relative tolerance")
    atol: Tolerance = Field(SIMULATE_DEFAULTS["atol"], description="absolute tolerance")
    max_crush: list[str] | None = Field(
        None, description="nodes or elements whose maximum crush is located (default: masses)"
    )


def element_spec_models() -> dict[str, type[BaseModel]]:
    """One pydantic model per registered element type, generated from its declaration."""
    return {name: _spec_model(name, cls) for name, cls in element_types().items()}


@functools.cache
def _spec_model(name: str, cls: type) -> type[BaseModel]:
    # keyed on the type, so a type registered later under a name gets its own model
    fields: dict[str, Any] = {
        "type": (Literal[name], Field(description=(cls.__doc__ or "").strip().split("\n")[0]))
    }
    for port in cls.ports:
        fields[_port_field(port)] = (
            str,
            Field(alias=port, description=f"node on port '{port}'"),
        )
    for p in cls.parameters:
        default = ... if p.default is None else p.default
        if p.kind == "curve":
            form = curves.form_of(p)
            desc = f"{p.description} [{form.x} {form.unit}, force N]"
            fields[p.name] = (_table(form), Field(default, description=desc))
            continue
        if p.kind == "function":
            desc = f"{p.description} [{p.unit or '-'}]"
            fields[p.name] = (Function, Field(default, description=desc))
            continue
        desc = f"{p.description} [{p.unit or '-'}]"
        fields[p.name] = (Quantity, Field(default, description=desc))
    return create_model(
        f"{cls.__name__}Spec",
        __config__=ConfigDict(extra="forbid", populate_by_name=True),
        **fields,
    )


def model_spec_class(used: Iterable[Any] | None = None) -> type[BaseModel]:
    """The pydantic model of a whole model file (depends on the registered element types).

    ``used``: the element types a file names.  Its model then has only those types' models
    (each built when first needed, about a millisecond each, most of a small run's validation):
    it reads that file as the whole model does, an element of any other type being one of an
    unknown type for both.
    """
    models = element_types()
    if used is not None:
        names = sorted({t for t in used if isinstance(t, str) and t in models})
        if names:  # else every type: the error names none of them, but pydantic needs one
            models = {name: models[name] for name in names}
    return _model_class(tuple(_spec_model(name, cls) for name, cls in models.items()))


@functools.cache
def _model_class(union: tuple) -> type[BaseModel]:
    # discriminated even with one member: errors inside an element then name its type
    element = Annotated[_union(union), Field(discriminator="type")]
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
