"""netsim.plainspec validates the usual model file without pydantic, to exactly the values
pydantic gives, or leaves the file to pydantic: on the shipped models, the hostile corpus and
random data near every rule of the schema (wrong types, booleans, big integers, numbers as
text, unknown keys, aliases, curves, driven nodes), the spec is pydantic's or None, never a
different one, and a file pydantic refuses is never accepted.  A usual run imports no
pydantic at all."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from netsim import plainspec, schema, spec
from netsim.elements import element_types
from netsim.errors import NetsimError
from netsim.plainspec import Plain, plain_spec

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import chains  # noqa: E402  (benchmarks/chains.py)

FILES = sorted((ROOT / "models").glob("*.yaml")) + sorted(
    (ROOT / "tests" / "hostile" / "models").glob("*.yaml")
)


def _canon(value):
    """Field values with their types, from a pydantic model or a Plain alike."""
    if isinstance(value, Plain):
        return ("model", {k: _canon(v) for k, v in value.fields().items()})
    fields = getattr(type(value), "model_fields", None)
    if fields is not None:
        return ("model", {k: _canon(getattr(value, k)) for k in fields})
    if isinstance(value, dict):
        return ("dict", [(k, _canon(v)) for k, v in value.items()])
    if isinstance(value, list):
        return ("list", [_canon(v) for v in value])
    return (type(value).__name__, repr(value))


def _pydantic(data):
    """pydantic's spec of ``data``, or None where it refuses it."""
    from pydantic import ValidationError

    elements = data.get("elements") if isinstance(data, dict) else None
    used = (
        [el.get("type") for el in elements.values() if isinstance(el, dict)]
        if isinstance(elements, dict)
        else None
    )
    try:
        return schema.model_spec_class(used).model_validate(data)
    except ValidationError:
        return None


def _same_or_declined(data) -> bool:
    ours = plain_spec(data)
    theirs = _pydantic(data)
    if ours is None:
        return False
    assert theirs is not None, "plainspec accepted what pydantic refuses"
    assert _canon(ours) == _canon(theirs)
    if "nan" not in repr(_canon(ours)):  # nan is not equal to nan, in pydantic's models too
        assert ours == theirs and theirs == ours
    return True


def test_the_fields_and_defaults_are_the_schemas():
    assert plainspec.MODEL_KEYS == set(schema.model_spec_class().model_fields)
    assert plainspec.NODE_KEYS == set(schema.NodeSpec.model_fields)
    fields = schema.SimulateSpec.model_fields
    assert plainspec.SIMULATE_KEYS == set(fields)
    for key, default in plainspec.SIMULATE_DEFAULTS.items():
        assert fields[key].default == default


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_model_files(path):
    try:
        data, _ = spec.parse_yaml(spec._read_text(path), str(path))
    except NetsimError:
        return
    read = _same_or_declined(data)
    if path.parent == ROOT / "models" and read:
        model = spec.from_dict(data, str(path))
        assert isinstance(model.spec, Plain)
        # a dump (what to_yaml writes, what --set changes) is pydantic's own
        assert model.to_dict() == schema.model_spec_class(
            {e["type"] for e in data.get("elements", {}).values()}
        ).model_validate(data).model_dump(by_alias=True, exclude_none=True, mode="json")


def test_most_shipped_models_are_read_without_pydantic():
    read = []
    for path in sorted((ROOT / "models").glob("*.yaml")):
        data, _ = spec.parse_yaml(spec._read_text(path), str(path))
        read.append(_same_or_declined(data))
    assert sum(read) >= len(read) - 3, read  # a curve, a pulse, a driven node: pydantic's


def test_a_generated_chain():
    data = yaml.safe_load(chains.mass_chain_yaml(50))
    assert _same_or_declined(data)
    data = yaml.safe_load(chains.maxwell_chain_yaml(50))
    assert _same_or_declined(data)


# -- random data near every rule ------------------------------------------------------------------
VALUES = st.sampled_from(
    [0, 1, -3, 2**53 + 1, 10**300, 10**400, 0.0, -0.0, 1.5, -2.5e-3, math.inf, math.nan, True,
     False, None, "1 kg", "35 km/h", "k", "", " 2 m", "1e-6", "1e-06", "+1e-6", " 1e-6", "1_0",
     "1.", ".5", "0x10", "inf", "nan", "0.0", "-1e-6", "1e-400", "1e400", [1], {"a": 1}, [],
     ["n1"], ["n1", 2]]
)  # fmt: skip
KEYS = st.sampled_from(["mass", "fixed", "x0", "v0", "prescribed", "k", "c", "b", "length",
                        "type", "from", "from_", "to", "extra", "t_end", "dt", "method",
                        "rtol", "atol", "max_crush", "F"])  # fmt: skip
TYPES = st.sampled_from([*element_types(), "sprng", 3, None])


CLEAN = st.sampled_from(
    [0, 1, -3, 2**53 + 1, 10**300, 0.0, -0.0, 1.5, -2.5e-3, math.inf, math.nan, "1 kg", "k",
     "", " 2 m", "1e-6", "0x10"]
)  # fmt: skip
TOLERANCES = st.sampled_from([1, 1e-6, 2.5, "1e-6", "1e-06", "1E-6", "+1e-6", "1.", ".5", "5",
                              "1.5e+3", "00.5"])  # fmt: skip
PLAIN_TYPES = [n for n, c in element_types().items()
               if all(p.kind not in ("curve", "function") for p in c.parameters)]  # fmt: skip


@st.composite
def nodes(draw, clean):
    node = {}
    for key in draw(st.lists(st.sampled_from(["mass", "fixed", "x0", "v0"]), unique=True)):
        fixed = st.booleans() if clean else st.sampled_from([True, False, 1, None])
        node[key] = draw(fixed if key == "fixed" else CLEAN if clean else VALUES)
    if not clean and draw(st.integers(0, 9)) == 0:
        node[draw(KEYS)] = draw(VALUES)
    if not clean and draw(st.integers(0, 14)) == 0:
        node["prescribed"] = draw(st.sampled_from([None, {"velocity": 1.0}]))
    return node


@st.composite
def elements(draw, clean):
    kind = draw(st.sampled_from(PLAIN_TYPES) if clean else TYPES)
    el = {"type": kind}
    cls = element_types().get(kind) if isinstance(kind, str) else None
    if cls is not None:
        for port in cls.ports:
            if clean or draw(st.integers(0, 12)):
                name = st.sampled_from(["n1", "n2", "wall"])
                el[port] = draw(name if clean or draw(st.integers(0, 9)) else VALUES)
        for p in cls.parameters:
            if draw(st.booleans()) or (p.default is None and (clean or draw(st.integers(0, 9)))):
                el[p.name] = draw(CLEAN if clean else st.one_of(VALUES, st.floats(0.1, 1e6)))
    if not clean and draw(st.integers(0, 9)) == 0:
        el[draw(KEYS)] = draw(VALUES)
    return el


@st.composite
def simulates(draw, clean):
    sim = {}
    if clean or draw(st.integers(0, 9)):
        sim["t_end"] = draw(st.one_of(CLEAN if clean else VALUES, st.sampled_from([1.0, "1 s"])))
    for key in draw(st.lists(st.sampled_from(["dt", "method", "rtol", "atol", "max_crush"]),
                             unique=True)):  # fmt: skip
        if key == "method":
            methods = ["auto", "RK45", "exact", "LSODA"] + ([] if clean else ["rk45", 3])
            sim[key] = draw(st.sampled_from(methods))
        elif clean and key in ("rtol", "atol"):
            sim[key] = draw(TOLERANCES)
        elif clean and key == "max_crush":
            sim[key] = draw(st.lists(st.sampled_from(["n1", "e1"]), max_size=2))
        else:
            sim[key] = draw(CLEAN if clean else VALUES)
    if not clean and draw(st.integers(0, 9)) == 0:
        sim[draw(KEYS)] = draw(VALUES)
    return sim


@st.composite
def models(draw):
    """Model data: half of them clean (each value of a type the schema takes, what
    plainspec reads), the others near every rule."""
    clean = draw(st.booleans())
    data = {}
    if clean or draw(st.integers(0, 19)):
        data["name"] = "m" if clean else draw(st.sampled_from(["m", "m", 3, None]))
    if draw(st.booleans()):
        data["description"] = "d" if clean else draw(st.sampled_from(["d", "", None, 1]))
    if draw(st.booleans()):
        values = CLEAN if clean else VALUES
        data["parameters"] = draw(st.dictionaries(st.sampled_from(["k", "c", "m"]), values,
                                                  max_size=3))  # fmt: skip
    if clean or draw(st.integers(0, 19)):
        data["nodes"] = draw(st.dictionaries(st.sampled_from(["n1", "n2", "wall"]),
                                             nodes(clean), max_size=3))  # fmt: skip
    if draw(st.booleans()):
        data["elements"] = draw(st.dictionaries(st.sampled_from(["e1", "e2", "e3"]),
                                                elements(clean), max_size=3))  # fmt: skip
    if clean or draw(st.integers(0, 19)):
        data["simulate"] = draw(simulates(clean))
    if draw(st.integers(0, 9)) == 0:
        fitted = [None, {"model": "x"}] + ([] if clean else [{1: 2}, [1]])
        data["fitted"] = draw(st.sampled_from(fitted))
    if not clean and draw(st.integers(0, 19)) == 0:
        data[draw(st.sampled_from(["extra", "node", 1]))] = 1
    return data


PROFILE = dict(
    deadline=None,
    derandomize=os.environ.get("CI") == "true",
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@settings(max_examples=250, **PROFILE)
@given(models())
def test_random_data_is_validated_as_pydantic_does_or_left_to_it(data):
    _same_or_declined(data)


def test_random_data_is_often_inside_the_common_shape():
    read = 0

    @settings(max_examples=150, **{**PROFILE, "derandomize": True})
    @given(models())
    def count(data):
        nonlocal read
        read += _same_or_declined(data)

    count()
    assert read > 50, read  # of 150: about half are clean


# -- the run that does not need pydantic --------------------------------------------------------
def _modules_after(argv: list[str]) -> set[str]:
    code = (
        "import sys\nfrom netsim.cli import main\n"
        f"code = main({argv!r})\nprint(' '.join(sorted(sys.modules)))\nsys.exit(code)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=ROOT, check=True)  # fmt: skip
    return set(out.stdout.split("\n")[-2].split())


def test_a_usual_simulate_imports_no_pydantic(tmp_path):
    """The maxwell model (the cold start of issue 11) and a chain: validated without pydantic,
    whose import alone was about a tenth of the run; a driven node's model still uses it."""
    path = chains.write(tmp_path / "chain.yaml", chains.mass_chain_yaml(20))
    for model in (str(ROOT / "models" / "maxwell.yaml"), str(path)):
        loaded = _modules_after(["simulate", model])
        assert "netsim.solve" in loaded and "pydantic" not in loaded, model
    driven = tmp_path / "driven.yaml"
    driven.write_text(
        "name: d\nnodes:\n  a: {mass: 1, prescribed: {velocity: 1.0}}\n  b: {mass: 1}\n"
        "elements:\n  k: {type: spring, from: a, to: b, k: 10}\nsimulate: {t_end: 0.1}\n"
    )
    assert "pydantic" in _modules_after(["simulate", str(driven)])


def test_overrides_of_a_plain_spec_are_pydantics():
    """--set and --t-end dump the spec (pydantic, imported then) and validate it again: the
    same model, the same errors."""
    model = spec.load(ROOT / "models" / "maxwell.yaml")
    assert isinstance(model.spec, Plain)
    again = model.with_overrides(["m=900 kg", "simulate.t_end=0.2 s"])
    assert again.spec.parameters["m"] == "900 kg" and again.spec.simulate.t_end == "0.2 s"
    assert model.run_settings({"t_end": "100 ms"})["t_end"] == pytest.approx(0.1)
    with pytest.raises(NetsimError, match=r"^--t-end: .*expected a number"):
        model.run_settings({"t_end": True})
    with pytest.raises(NetsimError, match=r"^--set nodes.car.mass: expected a number, got true"):
        model.with_overrides(["nodes.car.mass=true"])


def _base():
    return {
        "name": "m",
        "parameters": {"k": "2 kN/m"},
        "nodes": {"wall": {"fixed": True}, "n1": {"mass": 1.0, "v0": "1 m/s"}},
        "elements": {"s": {"type": "spring", "from": "n1", "to": "wall", "k": "k"}},
        "simulate": {"t_end": 1.0, "rtol": 1e-6},
    }


NEAR_MISSES = [
    ("nodes.n1.mass", v) for v in (True, None, "x", 10**400, [1], 3)
] + [
    ("nodes.wall.fixed", v) for v in (1, None, "true", False)
] + [
    ("nodes.n1.prescribed", v) for v in (None, {"velocity": 1.0})
] + [
    ("nodes.n1.extra", 1), ("elements.s.extra", 1), ("simulate.extra", 1), ("extra", 1),
    ("elements.s.k", None), ("elements.s.k", True), ("elements.s.k", 10**400),
    ("elements.s.length", None), ("elements.s.length", 0), ("elements.s.from", None),
    ("elements.s.from", 3), ("elements.s.from_", "n1"), ("elements.s.type", "sprng"),
    ("elements.s.type", 3), ("elements.s.type", "damper"), ("simulate.t_end", None),
    ("simulate.t_end", True), ("simulate.dt", None), ("simulate.dt", "1 ms"),
    ("simulate.method", "rk45"), ("simulate.method", "RK45"), ("simulate.method", None),
] + [
    ("simulate.rtol", v)
    for v in ("1_0", " 1e-6", "1e-6 ", "inf", "nan", 0, -1, True, "0x10", "1e-400", "1e400",
              float("inf"), 10**400, None, "1e-6", "5", 5)
] + [
    ("simulate.max_crush", v) for v in (("n1",), "n1", [1], ["n1"], None, [])
] + [
    ("description", None), ("description", 1), ("name", 3), ("name", None), ("fitted", {1: 2}),
    ("fitted", None), ("fitted", {"a": [1]}), ("parameters.k", None), ("parameters.k", True),
    ("parameters.k", [1]), ("parameters.k", 7), ("parameters", None), ("elements", None),
    ("elements", {}), ("nodes", None), ("nodes", []),
]  # fmt: skip


@pytest.mark.parametrize("key, value", NEAR_MISSES, ids=lambda x: repr(x)[:30])
def test_one_change_from_a_usual_model(key, value):
    """Each rule of the schema, one change from a model plainspec reads: pydantic's value, or
    left to pydantic (which refuses, or reads it)."""
    data = _base()
    target, *path = key.split(".")
    parent, leaf = data, target
    for part in path:
        parent, leaf = parent[leaf], part
    parent[leaf] = value
    _same_or_declined(data)
    assert _same_or_declined(_base())
