"""Every kind of bad input: one line naming file, line or key path, and the fix; exit 2."""

import textwrap

import numpy as np
import pytest

from netsim.cli import main

GOOD = """\
name: maxwell-pole
nodes:
  car:   {mass: 873 kg, v0: 35 km/h}
  joint: {}
  pole:  {fixed: true}
elements:
  damper:  {type: damper, from: car, to: joint, c: 19546 N*s/m}
  crush:   {type: spring, from: joint, to: pole, k: 578171 N/m}
simulate: {t_end: 0.3 s, dt: 1 ms}
"""


def run_bad(tmp_path, capsys, text, *extra, status=2):
    path = tmp_path / "model.yaml"
    path.write_text(textwrap.dedent(text))
    code = main(["simulate", str(path), *extra])
    err = capsys.readouterr().err
    assert code == status
    assert err.count("\n") == 1, err  # one line
    assert "Traceback" not in err
    return err


def test_good_model_runs(tmp_path, capsys):
    path = tmp_path / "model.yaml"
    path.write_text(GOOD)
    assert main(["simulate", str(path)]) == 0


@pytest.mark.parametrize(
    "old, new, expected",
    [
        # YAML syntax error: the line is named
        ("  joint: {}", "  joint: {", r"model.yaml:\d+: YAML syntax error"),
        # unknown element type, with the closest name
        (
            "type: spring",
            "type: sprung",
            r"model.yaml:8 elements.crush.type: unknown element type "
            r"'sprung' \(did you mean 'spring'\?\)",
        ),
        # missing parameter
        (
            ", k: 578171 N/m",
            "",
            r"model.yaml:8 elements.crush.k: missing parameter 'k' "
            r"\(stiffness, N/m\)",
        ),
        # extra parameter
        (
            "c: 19546 N*s/m}",
            "c: 19546 N*s/m, k: 3}",
            r"model.yaml:7 elements.damper.k: unknown "
            r"parameter 'k' for a damper",
        ),
        # a unit of the wrong dimension
        (
            "k: 578171 N/m",
            "k: 578171 kg",
            r"model.yaml:8 elements.crush.k: '578171 kg' has units "
            r"of kg .*expected N/m",
        ),
        ("v0: 35 km/h", "v0: 35 km", r"model.yaml:3 nodes.car.v0: '35 km' has units"),
        # zero or negative values where meaningless
        ("mass: 873 kg", "mass: -873 kg", r"model.yaml:3 nodes.car: mass must be > 0 kg"),
        ("mass: 873 kg", "mass: 0 kg", r"model.yaml:3 nodes.car: mass must be > 0 kg"),
        ("k: 578171 N/m", "k: 0 N/m", r"model.yaml:8 elements.crush.k: k must be > 0"),
        ("c: 19546 N*s/m", "c: -5 N*s/m", r"model.yaml:7 elements.damper.c: c must be > 0"),
        # an element naming an undeclared node
        (
            "to: pole",
            "to: pol",
            r"model.yaml:8 elements.crush.to: unknown node 'pol' \(did you "
            r"mean 'pole'\? known: car, joint, pole\)",
        ),
        # duplicate names: a repeated YAML key, and a node and an element with one name
        (
            "  pole:  {fixed: true}",
            "  pole:  {fixed: true}\n  car: {mass: 1 kg}",
            r"model.yaml:6 nodes.car: duplicate key 'car' \(first at line 3\)",
        ),
        (
            "  crush: ",
            "  joint: ",
            r"model.yaml:8 elements.joint: 'joint' names both a node and "
            r"an element",
        ),
        # unknown parameter name used as a value
        ("mass: 873 kg", "mass: mm", r"model.yaml:3 nodes.car.mass: unknown parameter 'mm'"),
        # unknown top-level key
        ("simulate:", "simulat:", r"model.yaml:9 simulat: unknown key 'simulat'"),
    ],
)
def test_bad_model_file(tmp_path, capsys, old, new, expected):
    assert old in GOOD
    err = run_bad(tmp_path, capsys, GOOD.replace(old, new))
    import re

    assert re.search(expected, err), err


def test_singular_zero_mass_balances_name_nodes(tmp_path, capsys):
    text = (
        GOOD.replace("  joint: {}", "  joint: {}\n  j0: {}")
        .replace("from: car, to: joint", "from: j0, to: joint")
        .replace("simulate:", "  front: {type: spring, from: car, to: j0, k: 1e5}\nsimulate:")
    )
    err = run_bad(tmp_path, capsys, text)
    assert "singular" in err and "'joint'" in err and "'j0'" in err


def test_unreducible_network_names_nodes(tmp_path, capsys):
    text = GOOD.replace("  pole:  {fixed: true}", "  pole:  {fixed: true}\n  loose: {}")
    err = run_bad(tmp_path, capsys, text)
    assert "'loose'" in err and "no spring or damper" in err


def test_bad_set_and_cli_values(tmp_path, capsys):
    err = run_bad(tmp_path, capsys, GOOD, "--set", "nodes.nothing.v0=3")
    assert "--set 'nodes.nothing.v0=3'" in err
    err = run_bad(tmp_path, capsys, GOOD, "--t-end", "3 kg")
    assert "--t-end" in err and "expected s" in err
    err = run_bad(tmp_path, capsys, GOOD, "--method", "Euler")
    assert "unknown method 'Euler'" in err
    err = run_bad(tmp_path, capsys, GOOD, "--out", str(tmp_path / "r.txt"))
    assert "write .csv or .json" in err


def test_existing_output_needs_force(tmp_path, capsys):
    path = tmp_path / "model.yaml"
    path.write_text(GOOD)
    out = tmp_path / "r.csv"
    out.write_text("precious")
    assert main(["simulate", str(path), "--out", str(out)]) == 2
    assert "pass --force" in capsys.readouterr().err
    assert out.read_text() == "precious"
    assert main(["simulate", str(path), "--out", str(out), "--force"]) == 0
    assert out.read_text().startswith("t,car.x")


def test_solver_failure_and_non_finite_result():
    """A softening element whose force runs away: the run fails with what to try."""
    import netsim
    from netsim.elements.base import Parameter, TwoNodeElement

    class Runaway(TwoNodeElement):
        type_name = "runaway-test"
        parameters = (Parameter("k", "N/m^3", "cubic coefficient", positive=True),)
        deflection_dependent = True
        linear = False

        def law(self, d, rate, z, t):
            return -self.p["k"] * d**3  # pulls the mass in harder the further it goes

    net = (
        netsim.Network()
        .mass("car", 1.0, v0=10.0)
        .fixed("pole")
        .add("r", Runaway, "car", "pole", k=1e4)
    )
    with pytest.raises(netsim.SolverError, match="try"):
        with np.errstate(all="ignore"):
            netsim.simulate(net, 10.0)


def test_solver_failure_from_cli(tmp_path, capsys, monkeypatch):
    import netsim.solve

    def fail(*a, **k):
        raise netsim.SolverError("the solver (LSODA) failed at t = 0.1 s: boom; try --method Radau")

    monkeypatch.setattr(netsim.solve, "simulate", fail)
    err = run_bad(tmp_path, capsys, GOOD, status=1)  # a failed run, not a bad command
    assert "try --method Radau" in err
