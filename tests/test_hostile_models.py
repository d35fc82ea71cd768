"""Hostile model files through every command that reads one: no traceback, no hang, no blow-up.

Each file of ``tests/hostile/models/`` is one class of malformed or extreme input (the large
ones are generated here, in a temporary folder).  Every case runs in-process through
``netsim.cli.main`` and must exit with 0, 1 or 2 (these with 2 and a one-line error naming the
file, and its line where there is one), print no traceback, finish within TIME_LIMIT seconds
(a SIGALRM guard stops a hang) and peak below MEMORY_LIMIT bytes of Python allocations.
"""

from __future__ import annotations

import os
import re
import signal
import time
import tracemalloc
from pathlib import Path

import pytest

from netsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
CORPUS = Path(__file__).parent / "hostile" / "models"
DATA = ROOT / "data" / "synthetic" / "nonlinear-pole.csv"
TIME_LIMIT = 5.0  # s per command
GUARD = 20  # s: SIGALRM ends a hang well before the suite's own timeout
MEMORY_LIMIT = 200 * 2**20

# file -> what the one-line error says after "FILE" (a regex; ":LINE" where the file has one)
EXPECTED = {
    "latin1.yaml": r":2: not UTF-8 text \(byte 0xe9",
    "utf16.yaml": r": the file is UTF-16 text; save it as UTF-8",
    "utf16le-no-bom.yaml": r":1: binary data or UTF-16 text without a BOM",
    "binary.yaml": r":1: not UTF-8 text \(byte 0x89",
    "control-character.yaml": r":1: character U\+0007, which YAML does not allow",
    "complex-key.yaml": r":4 nodes.joint: a mapping key must be a name",
    "complex-key-explicit.yaml": r":4 nodes: a mapping key must be a name",
    "tag-float.yaml": r":3 nodes.car.mass: cannot read 'abc' as float",
    "tag-int.yaml": r":3 nodes.car.mass: cannot read '1.5e3' as int",
    "tag-timestamp.yaml": r":1: YAML tag '!!timestamp' is not allowed",
    "tag-python-name.yaml": r":1: YAML tag '!!python/name:os.system' is not allowed",
    "tag-python-object.yaml": r":1: YAML tag '!!python/object/apply:os.system' is not allowed",
    "tag-binary.yaml": r":1: YAML tag '!!binary' is not allowed",
    "tag-set.yaml": r":4: YAML tag '!!set' is not allowed",
    "tag-local.yaml": r":1: YAML tag '!include' is not allowed",
    "deep-nesting.yaml": r":4: nesting deeper than 20 levels",
    "deep-nesting-block.yaml": r":\d+: nesting deeper than 20 levels",
    "self-alias.yaml": r":4: YAML alias '\*j' is not allowed",
    "alias.yaml": r":5: YAML alias '\*j' is not allowed",
    "merge-key.yaml": r":5 nodes.pole.<<: unknown key '<<'",
    "huge-integer.yaml": r":3 nodes.car.mass: cannot read '9999.*' as int",
    "huge-float.yaml": r":3 nodes.car.mass: mass must be > 0 kg and finite, got inf",
    "integer-key.yaml": r":4 nodes.1: name '1' is not allowed",
    "duplicate-key.yaml": r":6 nodes.car: duplicate key 'car' \(first at line 3\)",
    "multi-document.yaml": r":10: YAML syntax error: expected a single document",
    "empty.yaml": r": a model file must be a mapping",
    "only-comments.yaml": r": a model file must be a mapping",
    "top-level-list.yaml": r": a model file must be a mapping",
    "top-level-scalar.yaml": r": a model file must be a mapping",
    "tab-indentation.yaml": r":4: YAML syntax error",
    "unclosed-flow.yaml": r":\d+: YAML syntax error",
    "power-tower.yaml": r":3 nodes.car.mass: cannot read '10\*\*10\*\*10 kg' as a quantity",
    "unit-expression.yaml": r":8 elements.crush.k: cannot read '578171 N/m \+ 3 N/m'",
    "unit-call.yaml": r":8 elements.crush.k: cannot read .* as a quantity",
    "parameter-power-tower.yaml": r":2 parameters.unused: cannot read '9\*\*9\*\*9 kg'",
    "method-unknown.yaml": r":9 simulate.method: unknown method 'Euler'",
    "max-crush-unknown.yaml": r":9 simulate.max_crush.0: max_crush target 'front' is not",
    "rtol-boolean.yaml": r":9 simulate.rtol: expected a number, got true",
    "atol-infinite.yaml": r":9 simulate.atol: .*finite",
    "t-end-negative.yaml": r":9 simulate.t_end: t_end must be a positive time",
    "t-end-missing.yaml": r":9 simulate.t_end: missing required key 't_end'",
    "dt-longer-than-t-end.yaml": r":9 simulate.dt: dt = 2 s is longer than t_end = 0.3 s",
    "mass-boolean.yaml": r":3 nodes.car.mass: expected a number, got true",
    "fixed-number.yaml": r":5 nodes.pole.fixed: expected true or false, got 2",
    "name-empty.yaml": r":3 nodes.: name '' is not allowed",
    "name-dotted.yaml": r":3 nodes.car.front: name 'car.front' is not allowed",
    "no-mass.yaml": r":2 nodes: the network has no mass",
    "all-fixed.yaml": r":2 nodes: the network has no mass",
    # refused when the run is checked (validate, simulate), not when the file is read
    "exact-nonlinear.yaml": r":7 simulate.method: method 'exact' needs a linear",
    "output-dt-1ns.yaml": r":9 simulate.dt: the output would have 300,000,001 rows",
    "output-dt-1fs.yaml": r":9 simulate.dt: the output would have 300,000,000,000,001 rows",
    "output-t-end-1000s.yaml": r":9 simulate.dt: the output would have 10,000,001 rows",
    # a good file: UTF-8 with a BOM and non-ASCII text
    "good-utf8-bom.yaml": None,
}
RUN_CHECKS = {"exact-nonlinear.yaml", "output-dt-1ns.yaml", "output-dt-1fs.yaml"}
RUN_CHECKS |= {"output-t-end-1000s.yaml", "good-utf8-bom.yaml"}


def _timeout(signum, frame):
    raise TimeoutError(f"no answer within {GUARD} s")


@pytest.fixture(scope="module", autouse=True)
def warm():
    """Imports, the pint registry and the pulse reader outside the measured runs."""
    main(["validate", str(ROOT / "models" / "maxwell.yaml")])
    main(["pulse", str(DATA), "--cfc", "180", "--json"])


def run(argv: list[str], capsys) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of one command, asserting the time and memory bounds."""
    capsys.readouterr()
    previous = signal.signal(signal.SIGALRM, _timeout)
    signal.alarm(GUARD)
    tracemalloc.start()
    start = time.perf_counter()
    try:
        code = main(argv)
    finally:
        elapsed = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    out, err = capsys.readouterr()
    assert code in (0, 1, 2), (argv, code)
    assert "Traceback" not in out + err, err
    assert elapsed < TIME_LIMIT, (argv, elapsed)
    assert peak < MEMORY_LIMIT, (argv, peak)
    return code, out, err


def commands(path: Path, tmp_path: Path, reads_only: bool) -> list[list[str]]:
    """Every command that reads a model file; fit and compare where the file fails on reading
    (on a readable file they would run a whole fit)."""
    out = [["validate", str(path)], ["simulate", str(path), "--out", str(tmp_path / "r.csv")]]
    if reads_only:
        out += [
            ["fit", str(path), "--data", str(DATA), "--cfc", "180", "--out", str(tmp_path / "f")],
            ["compare", str(DATA), str(path), "--cfc", "180", "--no-fit"],
        ]
    return out


def check_refused(path: Path, expected: str, tmp_path: Path, capsys, reads_only=True) -> None:
    for argv in commands(path, tmp_path, reads_only):
        code, out, err = run(argv, capsys)
        assert code == 2, (argv, out, err)
        assert err.count("\n") == 1, err
        assert re.match(rf"netsim: error: {re.escape(str(path))}{expected}", err), (argv, err)
    assert not (tmp_path / "r.csv").exists() and not (tmp_path / "f").exists()


def test_the_corpus_is_complete():
    assert sorted(p.name for p in CORPUS.glob("*.yaml")) == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_hostile_model_file(name, tmp_path, capsys):
    path = CORPUS / name
    if EXPECTED[name] is None:
        for argv in commands(path, tmp_path, reads_only=False):
            assert run(argv, capsys)[0] == 0, argv
        return
    check_refused(path, EXPECTED[name], tmp_path, capsys, reads_only=name not in RUN_CHECKS)


GOOD = (CORPUS / "good-utf8-bom.yaml").read_text(encoding="utf-8-sig")


@pytest.fixture(scope="module")
def big(tmp_path_factory):
    """Generated cases, too large to keep in the repository."""
    folder = tmp_path_factory.mktemp("big")
    line = "# " + "x" * 77 + "\n"
    files = {}
    files["comments-50MB.yaml"] = line * (50 * 2**20 // len(line))
    files["comments-9MB.yaml"] = line * (9 * 2**20 // len(line))
    laughs = ['lol0: &lol0 "lol"'] + [
        f"lol{i}: &lol{i} [{', '.join([f'*lol{i - 1}'] * 10)}]" for i in range(1, 10)
    ]  # 10^9 "lol"s once expanded
    files["billion-laughs.yaml"] = "\n".join(laughs) + "\n" + GOOD
    files["unit-100k.yaml"] = GOOD.replace("k: 578171 N/m", "k: 1 " + "N*" * 50_000 + "m")
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


@pytest.mark.parametrize(
    "name, expected",
    [
        ("comments-50MB.yaml", r": more than 10 MB: too large for a model file"),
        ("comments-9MB.yaml", r": a model file must be a mapping"),
        ("billion-laughs.yaml", r":2: YAML alias '\*lol0' is not allowed"),
        ("unit-100k.yaml", r":9 elements.crush.k: quantity '1 N\*N.*' is 100003 characters long"),
    ],
)
def test_generated_hostile_model_file(big, name, expected, tmp_path, capsys):
    check_refused(big / name, expected, tmp_path, capsys)


@pytest.mark.parametrize(
    "path, expected",
    [
        ("/dev/zero", ": is a device, not a model file"),
        ("/dev/null", ": is a device, not a model file"),
        ("FOLDER", ": cannot read model file: Is a directory"),
        ("MISSING", ": cannot read model file: No such file or directory"),
    ],
)
def test_special_paths(path, expected, tmp_path, capsys):
    if not os.path.exists(path) and path.startswith("/dev/"):
        pytest.skip(f"no {path} here")
    target = {"FOLDER": tmp_path / "folder", "MISSING": tmp_path / "missing.yaml"}.get(path)
    if path == "FOLDER":
        target.mkdir()
    check_refused(Path(target or path), expected, tmp_path, capsys)


def test_a_large_valid_model_file_is_read_in_one_fast_pass(tmp_path):
    """5,000 masses in a chain: one YAML pass (libyaml where present) and units parsed once
    each (the two pure-Python passes and a pint parse per value took 9 s here)."""
    import yaml

    from netsim import spec

    assert spec._Loader.__name__ == ("_CLoader" if yaml.__with_libyaml__ else "_PythonLoader")
    n = 5000
    lines = ["name: chain", "nodes:", "  wall: {fixed: true}"]
    lines += [f"  m{i}: {{mass: 1 kg, v0: 1 m/s}}" for i in range(n)]
    lines += ["elements:"]
    lines += [
        f"  k{i}: {{type: spring, from: m{i}, to: {'wall' if i == 0 else f'm{i - 1}'}, "
        "k: 100 kN/m}"
        for i in range(n)
    ]
    lines += ["simulate: {t_end: 10 ms, dt: 1 ms}"]
    path = tmp_path / "chain.yaml"
    text = "\n".join(lines) + "\n"
    path.write_text(text)
    # against a baseline measured in the same run (a loaded machine slows both alike): PyYAML's
    # own safe loader on the same text, which builds the values and nothing else
    start = time.perf_counter()
    yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    baseline = time.perf_counter() - start
    start = time.perf_counter()
    model = spec.load(path)
    net = model.network()
    elapsed = time.perf_counter() - start
    assert len(net.nodes) == n + 1 and net.elements[f"k{n - 1}"].params["k"] == 1e5
    assert model.where("elements", f"k{n - 1}", "k") == f"{path}:{2 * n + 4} elements.k{n - 1}.k"
    assert elapsed < 4.0 * baseline, (elapsed, baseline)


@pytest.mark.parametrize(
    "name",
    ["deep-nesting.yaml", "self-alias.yaml", "tag-python-name.yaml", "complex-key.yaml"]
    + ["multi-document.yaml", "tag-float.yaml", "duplicate-key.yaml"],
)
def test_the_pure_python_parser_refuses_alike(name, monkeypatch):
    """Without libyaml the same limits hold, with the same messages."""
    from netsim import spec

    path = CORPUS / name
    with pytest.raises(spec.NetsimError) as fast:
        spec.load(path)
    monkeypatch.setattr(spec, "_Loader", spec._PythonLoader)
    with pytest.raises(spec.NetsimError) as slow:
        spec.load(path)
    assert str(slow.value) == str(fast.value)
    assert spec.load(CORPUS / "good-utf8-bom.yaml").spec.name == "maxwell-pole"
