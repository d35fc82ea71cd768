"""The model-file path at scale: one pass over libyaml's events gives PyYAML's own values and
the lines of its composer's nodes; refusals keep their order and place; quantity strings are
converted once (the same values as pint's); node lookups by name are dicts."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from netsim import spec, units
from netsim.errors import NetsimError

ROOT = Path(__file__).resolve().parents[1]
MODELS = sorted(p.name for p in (ROOT / "models").glob("*.yaml"))
SAMPLE = """\
name: sample
description: "quoted: text"   # a comment
parameters: {m: 873 kg, v0: '9.86 m/s', n: 3, ratio: 0.5, flag: true, none: null, big: 1e5}
nodes:
  car: {mass: m, v0: v0}
  joint: {}
  pole:
    fixed: true
    x0: -0.25
elements:
  damper: {type: damper, from: car, to: joint, c: 19546 N*s/m}
  spring:
    type: spring
    from: joint
    to: pole
    k: 578171
lists:
  - [1, 2.5, -3]
  - {a: [x, 'y', "z"], b: ~}
  - - nested
    - [deeper, [deepest]]
simulate: {t_end: 0.3 s, dt: 0.1 ms}
"""


def _reference_lines(text: str) -> dict[tuple, int]:
    """Key path -> line of every key and item, from PyYAML's own composer (node marks)."""
    out: dict[tuple, int] = {}

    def walk(node, path):
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                out[(*path, key.value)] = key.start_mark.line + 1
                walk(value, (*path, key.value))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                out[(*path, i)] = item.start_mark.line + 1
                walk(item, (*path, i))

    walk(yaml.compose(text, Loader=yaml.SafeLoader), ())
    return out


@pytest.mark.parametrize("loader", ["_CLoader", "_PythonLoader"])
@pytest.mark.parametrize(
    "name", ["sample", *sorted(p.name for p in (ROOT / "models").glob("*.yaml"))]
)
def test_one_pass_gives_pyyamls_values_and_its_composers_lines(name, loader, monkeypatch):
    if not hasattr(spec, loader):
        pytest.skip("PyYAML without libyaml")
    monkeypatch.setattr(spec, "_Loader", getattr(spec, loader))
    text = SAMPLE if name == "sample" else (ROOT / "models" / name).read_text()
    data, lines = spec.parse_yaml(text, name)
    assert data == yaml.safe_load(text)  # keys are names: none of these reads as a bool
    assert lines == _reference_lines(text)


def test_a_refusal_of_the_stream_comes_before_one_of_the_data():
    """As when the document was composed before it was built: an alias on line 4 is reported
    although a duplicate key comes first; alone, the duplicate key is reported at its line."""
    with pytest.raises(NetsimError, match=r"^f:4: YAML alias '\*q'"):
        spec.parse_yaml("a: 1\na: 2\nb: &q 1\nc: *q\n", "f")
    with pytest.raises(NetsimError, match=r"^f:2 a: duplicate key 'a' \(first at line 1\)"):
        spec.parse_yaml("a: 1\na: 2\nb: &q 1\n", "f")
    with pytest.raises(NetsimError, match=r"^f:2: YAML syntax error: found duplicate anchor"):
        spec.parse_yaml("a: &x 1\nb: &x 2\n", "f")
    with pytest.raises(NetsimError, match=r"^f:3 x.1: cannot read 'abc' as int"):
        spec.parse_yaml("x:\n  - 1\n  - !!int abc\n", "f")


def test_the_lines_of_a_large_model_file_are_those_of_its_keys(tmp_path):
    n = 3000
    body = [f"  m{i}: {{mass: 1 kg, v0: 1 m/s}}" for i in range(n)]
    text = "name: chain\nnodes:\n  wall: {fixed: true}\n" + "\n".join(body)
    text += "\nelements:\n  k: {type: spring, from: m0, to: wall, k: -5 N/m}\n"
    text += "simulate: {t_end: 1 s}\n"
    path = tmp_path / "chain.yaml"
    path.write_text(text)
    with pytest.raises(NetsimError) as err:
        spec.load(path).network()
    assert str(err.value).startswith(f"{path}:{n + 5} elements.k.k: k must be > 0 N/m")


def _best(fn, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.process_time()
        fn()
        best = min(best, time.process_time() - start)
    return best


def test_parsing_is_faster_than_pyyamls_own_c_loader():
    """The line map and the values in one pass over the C parser's events, against PyYAML's
    CSafeLoader (C composer, values only) on the same 10,000-element text, measured in the same
    run: the two pure-Python passes took about as long as it (ratio 1.0), one pass 0.2-0.4."""
    if not yaml.__with_libyaml__:
        pytest.skip("PyYAML without libyaml")
    n = 5000
    text = "nodes:\n" + "".join(f"  n{i}: {{mass: 1 kg, v0: 1 m/s}}\n" for i in range(n))
    text += "elements:\n" + "".join(
        f"  k{i}: {{type: spring, from: n{i}, to: n{i + 1}, k: k}}\n" for i in range(n)
    )
    ours = _best(lambda: spec.parse_yaml(text, "chain"))
    theirs = _best(lambda: yaml.load(text, Loader=yaml.CSafeLoader))
    assert ours < 0.6 * theirs, (ours, theirs)


def test_quantity_strings_are_converted_once_to_pints_values():
    ureg = units.registry()
    for text, unit in [("19.5 kN*s/m", "N*s/m"), ("35 km/h", "m/s"), ("-20 g", "m/s^2")]:
        units._text_to_si.cache_clear()
        first = units.to_si(text, unit)
        assert units.to_si(f"{text}", unit) == first  # from the cache now
        assert units._text_to_si.cache_info().hits >= 1
        number, unit_text = text.split(" ", 1)
        unit_text = "standard_gravity" if unit_text == "g" else unit_text
        expected = ureg.Quantity(float(number), unit_text).to(unit).magnitude
        assert first == pytest.approx(expected, rel=1e-15)
    for _ in range(2):  # a failure is not cached: it is raised again, with its message
        with pytest.raises(NetsimError, match="expected m"):
            units.to_si("5 kg", "m")


def test_nodes_are_found_by_name_in_constant_time():
    """Results and event targets look every node up by name: a list's index() made that
    O(n^2) (20,000 nodes: seconds); a dict makes it O(n), so 10x the nodes cost about 10x."""
    import netsim
    from netsim.results import Snapshot

    def build(n):
        net = netsim.Network("chain").fixed("n0")
        for i in range(1, n + 1):
            net.mass(f"n{i}", 1.0).spring(f"k{i}", f"n{i}", f"n{i - 1}", 1.0)
        ode = netsim.reduce(netsim.assemble(net))
        return ode, [f"n{i}" for i in range(1, n + 1)]

    small, large = build(2000), build(20000)
    assert large[0].dae.index("n17") == 17
    with pytest.raises(ValueError):
        large[0].dae.index("nowhere")

    def check(case):
        ode, names = case
        for name in names:
            Snapshot.check_target(ode, name)
        assert [ode.dae.index(nm) for nm in names[:3]] == [1, 2, 3]

    ratio = _best(lambda: check(large)) / max(_best(lambda: check(small)), 1e-6)
    assert ratio < 30, ratio  # linear: 10; quadratic: 100
    assert np.array_equal(large[0].dae.mass[1:4], [1.0, 1.0, 1.0])
