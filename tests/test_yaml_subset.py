"""The fast reader of the common model-file shape (netsim.yaml_subset) gives exactly what the
general reader (libyaml's events) gives, or reads nothing: on the shipped models, the hostile
corpus, generated chains and random texts near the subset's edges, the data and every key's
line are equal, and every text the general reader refuses is left to it (so its message is
the one the user sees).  The errors of big models name the same FILE:LINE key.path either way,
and nodes and elements converted once for many equal ones are those converted one by one."""

from __future__ import annotations

import os
import pickle
import re
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import netsim
from netsim import spec
from netsim.errors import NetsimError
from netsim.yaml_subset import LineMap, parse_subset

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import chains  # noqa: E402  (benchmarks/chains.py)

CORPUS = sorted((ROOT / "tests" / "hostile" / "models").glob("*.yaml"))
MODELS = sorted((ROOT / "models").glob("*.yaml"))


def _general(text: str, source: str = "f.yaml"):
    """(data, lines) from libyaml's events, or the NetsimError it raises."""
    saved = spec.parse_subset
    spec.parse_subset = lambda text: None
    try:
        return spec.parse_yaml(text, source)
    except NetsimError as exc:
        return exc
    finally:
        spec.parse_subset = saved


def _same_or_declined(text: str) -> bool:
    """Check the subset against the general reader on ``text``; True if the subset read it."""
    ours = parse_subset(text)
    theirs = _general(text)
    if ours is None:
        return False
    assert not isinstance(theirs, NetsimError), f"the subset read what is refused: {theirs}"
    data, lines = ours
    assert data == theirs[0]
    assert _typed(data) == _typed(theirs[0])  # 1 and 1.0 and True are equal, not the same
    assert dict(lines) == dict(theirs[1])
    assert len(lines) == len(theirs[1])
    return True


def _typed(value):
    if isinstance(value, dict):
        return [(k, _typed(v)) for k, v in value.items()]  # the order of the keys too
    if isinstance(value, list):
        return [_typed(v) for v in value]
    return (type(value).__name__, repr(value))


SHAPES = [
    chains.mass_chain_yaml(30),
    chains.maxwell_chain_yaml(30),
    # block style, comments, quotes, CRLF, lists, nulls, numbers of every YAML 1.1 spelling
    "# a model\nname: m   # its name\ndescription: 'a: b, c'\nparameters:\n  k: 1e4 N/m\n"
    "  n: 0x1F\n  u: 1_000\n  o: 0o17\n  e: 1.5e+3\n  i: .inf\n  z: -0.0\n  y: yes\n  t: ~\n"
    "  d: 2001-12-14\n  s: \"x y\"\nnodes:\n\n  a:\n    mass: 1 kg\n    v0: -2.5\n  b:\n"
    "elements: {}\nlist: [1, -2, [3, [4]], {p: q}, 'r', \"s\"]\nsimulate: {t_end: 1 s}\n",
    "name: crlf\r\nnodes:\r\n  a: {mass: 1}\r\nsimulate: {t_end: 1}\r\n",
    "a:\n  b:\n    c:\n      d: {e: [f, {g: h}]}\n  i: j\nk:\n",
    "a: {x: 1,y: 2}\nb: { x: 1 , y: [ 1,2 ] }\nc: []\nd: [ ]\ne: {  }\n",
    "a: 'it''s'\nb: ['''', 'x''y', \"z'\"]\nc: {d: 'e, f: g'}\n",
]


@pytest.mark.parametrize("text", SHAPES, ids=range(len(SHAPES)))
def test_the_subset_reads_these_shapes_as_libyaml_does(text):
    assert _same_or_declined(text)


@pytest.mark.parametrize("path", MODELS + CORPUS, ids=lambda p: p.name)
def test_shipped_and_hostile_model_files(path):
    try:
        text = spec._read_text(path)
    except NetsimError:
        return  # refused before any YAML is read
    _same_or_declined(text)
    parsed = _general(text)
    if isinstance(parsed, NetsimError) or not isinstance(parsed[0], dict):
        return
    # the same data as PyYAML writes it (block mappings, leaves in flow style), as generated
    # big models are: inside the subset, but for text PyYAML quotes with escapes and lists of
    # mappings (a fit's provenance), which it writes as block sequences
    dumped = yaml.safe_dump(parsed[0], default_flow_style=None, sort_keys=False, width=10**6)
    read = _same_or_declined(dumped)
    assert read or path in CORPUS or "\\" in dumped or re.search(r"(?m)^ *- ", dumped), dumped


@pytest.mark.parametrize(
    "text",
    [
        "a: 1\na: 2\n",  # duplicate key
        "a: {b: 1, b: 2}\n",
        "a: &x 1\nb: *x\n",
        "a: !!int 1\n",
        "a: b\n  c: d\n",  # more indented after a value
        "a:\n    b: 1\n  c: 2\n",  # a dedent to no open mapping
        "a: b c\n d\n",  # a multi-line plain scalar
        "a:\n- 1\n",  # a block sequence
        "a: {b: 1}}\n",
        "a: {b: [1, 2}\n",
        "a: [1, 2,]\n",
        "a: 0b_\n",  # an int its constructor refuses
        "a: " + "9" * 5000 + "\n",
        "a: \"tab\\tx\"\n",
        "a: b # c 'd'\n",
        "a: x#y\n",
        "---\na: 1\n",
        "a: 1\n---\nb: 2\n",
        "\ta: 1\n",
        "a: 1\rb: 2\n",
        "a: caf\u00e9\n",
        "  a: 1\n",
        "",
        "# only a comment\n",
        "- a\n- b\n",
        "scalar\n",
        "a: -\n",
        "a: ? b\n",
        "a: {b}\n",
        "a b: 1\n",
        "a:b\n",
        "a: b: c\n",  # a colon and a blank in a plain scalar
        "a: b:c\n",
        "a: {b: c}: d\n",
        "a: [b: c]\n",
        "a: {b: c: d}\n",
        "a:\n" + "".join(f"{' ' * (i + 1)}k{i}:\n" for i in range(12)) + "             z: 1\n",
    ],
)
def test_what_the_subset_leaves_to_the_general_reader(text):
    assert parse_subset(text) is None
    _same_or_declined(text)


# -- random texts near the subset's edges -------------------------------------------------------
SCALARS = st.sampled_from(
    [
        "1", "-5", "+5", "1.5", "-.5", "1e4", "1.5e-3", "1.0e+3", "0x1F", "0o17", "0b101", "1_000",
        ".inf", "-.inf", ".nan", "~", "null", "Null", "NULL", "true", "True", "yes", "No", "off",
        "2001-12-14", "=", "<<", "a", "a b", "a  b", "n12", "k", "10 N*s/m", "35 km/h",
        "-20 m/s^2", "half-sine", "(1)", "/x", "a-", "_a", "x=1", "50%", "a;b", "<a>", "a.b",
    ]  # fmt: skip
)
ODD = st.sampled_from(
    [
        "-", "- a", "a:b", "a: b", "a#b", "a #b", "#a", "'q'", '"q"', "'a''b'", '"a\\"b"', "!x",
        "&a x", "*a", "|", ">", "%x", "@x", "`x", "?x", "a,b", "[a", "a]", "{a", "a}", "", " a",
        "a ", "\u00e9", "a\tb", ", ", ": ", "0b_",
    ]  # fmt: skip
)
KEYS = st.sampled_from(["a", "b", "k1", "from", "to", "type", "1", "yes", "x-y", "_z", "a.b"])


@st.composite
def flows(draw, clean: bool, depth: int = 0):
    sep = draw(st.sampled_from([", ", ",", " , ", ",  "]))
    colon = draw(st.sampled_from([": ", ":  "]))
    pad = draw(st.sampled_from(["", " "]))

    def item():
        if depth < 2 and draw(st.integers(0, 5)) == 0:
            return draw(flows(clean, depth + 1))
        odd = not clean and draw(st.integers(0, 3)) == 0
        return draw(ODD if odd else SCALARS)

    n = draw(st.integers(0, 4))
    if draw(st.booleans()):
        keys = draw(st.lists(KEYS, max_size=4, unique=clean))
        body = sep.join(f"{k}{colon}{item()}" for k in keys)
        return "{" + pad + body + pad + "}"
    return "[" + pad + sep.join(item() for _ in range(n)) + pad + "]"


@st.composite
def documents(draw):
    """Texts of block mappings, flows and scalars; half of them clean (plain values, unique
    keys: what the subset reads), the others with odd values, repeated keys, a character
    inserted somewhere, comments and blanks where they may or may not be allowed."""
    clean = draw(st.booleans())
    lines: list[str] = []

    def block(indent: int, depth: int) -> None:
        for key in draw(st.lists(KEYS, min_size=1, max_size=4, unique=clean)):
            kind = draw(st.integers(0, 9 if not clean else 7))
            step = draw(st.sampled_from([2, 2, 2, 4, 1]))
            if kind <= 1 and depth < 3:
                lines.append(f"{' ' * indent}{key}:")
                block(indent + step, depth + 1)
            elif kind == 2:
                lines.append(f"{' ' * indent}{key}:")  # null
            elif kind <= 5:
                lines.append(f"{' ' * indent}{key}: {draw(flows(clean))}")
            elif kind <= 7:
                lines.append(f"{' ' * indent}{key}: {draw(SCALARS)}")
            else:
                lines.append(f"{' ' * indent}{key}: {draw(ODD)}")
            if draw(st.integers(0, 6)) == 0:
                lines.append(draw(st.sampled_from(["", "  ", "# c", "   # c"])))
            if draw(st.integers(0, 8)) == 0:
                lines[-1] += draw(st.sampled_from([" # c", "  "] if clean else [" #", "#c"]))

    block(0, 0)
    text = "\n".join(lines) + draw(st.sampled_from(["\n", "", "\n\n"]))
    if not clean and draw(st.booleans()):  # one character somewhere it may break the shape
        at = draw(st.integers(0, len(text)))
        text = text[:at] + draw(st.sampled_from(list(" \t:-#,{}[]'\"&*!\n"))) + text[at:]
    if draw(st.integers(0, 9)) == 0:
        text = text.replace("\n", "\r\n")
    return text


@settings(
    max_examples=250,
    deadline=None,
    derandomize=os.environ.get("CI") == "true",
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(documents())
def test_random_texts_read_the_same_or_not_at_all(text):
    _same_or_declined(text)


def test_random_texts_are_mostly_inside_the_subset():
    """The random texts above test the subset only where it reads them: most of the plain
    ones must be read (else the comparison would be of declines alone)."""
    read = 0

    @settings(max_examples=150, deadline=None, derandomize=True)
    @given(documents())
    def count(text):
        nonlocal read
        read += _same_or_declined(text)

    count()
    assert read > 50, read  # of 150: about half are clean


# -- the line map and the messages of big models --------------------------------------------------
def test_the_line_map_answers_as_a_dict_does():
    text = "a:\n  b: {c: [1, {d: 2}], e: 3}\n  f: 4\ng: [x, y]\n"
    data, lines = parse_subset(text)
    reference = dict(_general(text)[1])
    assert isinstance(lines, LineMap)
    for path in [*reference, ("a", "b", "c", 1, "d"), ("g", 1)]:
        assert path in lines and lines[path] == reference[path]
    for missing in [("a", "b", "zz"), ("a", "b", "c", 2), ("a", "b", "c", 1, "d", 0), ("g", 2),
                    ("g", "x"), ("h",), ("a", "f", "x"), ()]:  # fmt: skip
        assert missing not in lines
        assert missing not in reference
    assert bool(lines) and len(lines) == len(reference)
    assert pickle.loads(pickle.dumps(lines)) == reference  # a sweep's workers get a dict


def _chain_with(tmp_path: Path, n: int, line: str, replacement: str) -> Path:
    text = chains.mass_chain_yaml(n)
    assert line in text
    path = tmp_path / "chain.yaml"
    path.write_text(text.replace(line, replacement, 1))
    return path


@pytest.mark.parametrize(
    "line, replacement, expected",
    [
        (
            "  k700: {type: spring, from: n700, to: n699, k: k}",
            "  k700: {type: spring, from: n700, to: n699, k: -5 N/m}",
            r":\d+ elements\.k700\.k: k must be > 0 N/m",
        ),
        (
            "  k700: {type: spring, from: n700, to: n699, k: k}",
            "  k700: {type: spring, from: n700, to: n700, k: k}",
            r":\d+ elements\.k700: element 'k700' connects node 'n700' to itself",
        ),
        (
            "  c700: {type: damper, from: n700, to: n699, c: c}",
            "  c700: {type: damper, from: n700, to: n0, c: c}",
            r":\d+ elements\.c700\.to: unknown node 'n0'",
        ),
        (
            "  c700: {type: damper, from: n700, to: n699, c: c}",
            "  c700: {type: damper, from: n700, to: n699, c: 10 kg}",
            r":\d+ elements\.c700\.c: .*N\*s/m",
        ),
        (
            "  c700: {type: damper, from: n700, to: n699, c: c}",
            "  c700: {type: damper, from: n700, to: n699, k: c}",
            r":\d+ elements\.c700\.k: unknown parameter 'k' for a damper",
        ),
        (
            "  n700: {mass: 1 kg, v0: 1 m/s}",
            "  n700: {mass: 1 kg, v0: 1 m}",
            r":\d+ nodes\.n700\.v0: ",
        ),
        (
            "  n700: {mass: 1 kg, v0: 1 m/s}",
            "  n700: {mass: true, v0: 1 m/s}",
            r":\d+ nodes\.n700\.mass: expected a number, got true",
        ),
        (
            "  n700: {mass: 1 kg, v0: 1 m/s}",
            "  n700: {mass: 1 kg, v0: 1 m/s}\n  n700: {mass: 1 kg}",
            r":\d+ nodes\.n700: duplicate key 'n700' \(first at line \d+\)",
        ),
    ],
)
def test_errors_of_a_big_model_name_the_same_place_on_both_paths(
    tmp_path, monkeypatch, line, replacement, expected
):
    """The same one-line message, FILE:LINE key.path, from the subset's line map and cached
    conversions as from the general reader and conversions one by one; the line is that of
    the changed entry in the file."""
    path = _chain_with(tmp_path, 1000, line, replacement)
    number = path.read_text().splitlines().index(replacement.split("\n")[-1]) + 1

    def message() -> str:
        with pytest.raises(NetsimError) as err:
            spec.load(path).network()
        return str(err.value)

    fast = message()
    monkeypatch.setattr(spec, "parse_subset", lambda text: None)
    general = message()
    assert fast == general
    assert fast.startswith(f"{path}:{number} "), fast
    assert re.match(re.escape(str(path)) + expected, fast), fast


def test_equal_elements_converted_once_are_those_converted_one_by_one():
    """Nodes and elements given the same values share one conversion; the network is the one
    the Python API builds element by element, -0.0 kept apart from 0.0."""
    nodes = {"wall": {"fixed": True}, "n1": {"mass": "2 kg", "x0": -0.0}}
    elements = {}
    for i in range(2, 8):
        nodes[f"n{i}"] = {"mass": "2 kg", "x0": 0.0 if i % 2 else -0.0, "v0": "1 m/s"}
    for i in range(1, 8):
        prev = "wall" if i == 1 else f"n{i - 1}"
        elements[f"k{i}"] = {"type": "spring", "from": f"n{i}", "to": prev, "k": "k"}
        elements[f"s{i}"] = {"type": "spring", "from": f"n{i}", "to": prev, "k": 5.0,
                             "length": 0.0 if i % 2 else -0.0}  # fmt: skip
        elements[f"c{i}"] = {"type": "damper", "from": f"n{i}", "to": prev, "c": "10 N*s/m"}
    model = spec.from_dict(
        {
            "name": "m",
            "parameters": {"k": "2 kN/m"},
            "nodes": nodes,
            "elements": elements,
            "simulate": {"t_end": 1.0},
        }
    )
    net = model.network()
    ref = netsim.Network("m").node("wall", fixed=True)
    for name, n in list(nodes.items())[1:]:
        ref.node(name, mass=2.0, x0=n["x0"], v0=1.0 if "v0" in n else None)
    for name, el in elements.items():
        params = {
            "k": {"k": 2000.0},
            "s": {"k": 5.0, "length": el.get("length")},
            "c": {"c": 10.0},
        }[name[0]]
        ref.add(name, el["type"], el["from"], el["to"], **params)
    assert list(net.nodes) == list(ref.nodes) and list(net.elements) == list(ref.elements)
    for name, node in net.nodes.items():
        assert repr(node) == repr(ref.nodes[name])
    for name, el in net.elements.items():
        other = ref.elements[name]
        assert (el.type, el.nodes) == (other.type, other.nodes)
        assert repr(el.params) == repr(other.params)  # repr: -0.0 is not 0.0
        assert el.params is not other.params
    shared = [el.params for el in net.elements.values()]
    assert len({id(p) for p in shared}) == len(shared)  # each element its own dict
