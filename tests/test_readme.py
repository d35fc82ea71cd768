"""The README's Python examples run, and its error examples are what netsim prints."""

import os
import re
from pathlib import Path

import pytest

from netsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_python_blocks_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    os.symlink(ROOT / "models", tmp_path / "models")
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert len(blocks) >= 2
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    # the element type the README adds is usable from a model file at once
    net = (
        namespace["netsim"]
        .Network()
        .mass("car", 873, v0=9.86)
        .fixed("pole")
        .add("s", "power-spring", "car", "pole", k=3e5, n=1.0)
    )
    res = namespace["netsim"].simulate(net, 0.2)
    C, _ = res.max_crush("car")
    assert C == pytest.approx(9.86 / (3e5 / 873) ** 0.5, rel=1e-6)  # n = 1: a linear spring
    assert res.energy_balance_error < 1e-6


@pytest.mark.parametrize(
    "bad, line",
    [
        (
            "to: pole",
            "elements.crush.to: unknown node 'pol' (did you mean 'pole'? known: car, joint, pole)",
        ),
        (
            "k: 578171 N/m",
            "elements.crush.k: '578171 kg' has units of kg ([mass]), expected N/m "
            "([mass] / [time] ** 2)",
        ),
    ],
)
def test_error_examples(tmp_path, capsys, bad, line):
    text = """\
name: m
nodes:
  car:   {mass: 873 kg, v0: 35 km/h}
  joint: {}
  pole:  {fixed: true}
elements:
  damper: {type: damper, from: car, to: joint, c: 19546 N*s/m}
  crush:  {type: spring, from: joint, to: pole, k: 578171 N/m}
simulate: {t_end: 0.3 s}
"""
    wrong = {"to: pole": "to: pol", "k: 578171 N/m": "k: 578171 kg"}[bad]
    (tmp_path / "model.yaml").write_text(text.replace(bad, wrong))
    assert main(["simulate", str(tmp_path / "model.yaml")]) == 2
    err = capsys.readouterr().err
    assert f"model.yaml:8 {line}" in err
    assert f"model.yaml:8 {line}" in README
