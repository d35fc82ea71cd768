"""Every kind of bad input: one line naming file, line or key path, and the fix; exit 2."""

import textwrap
from pathlib import Path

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
        ("mass: 873 kg", "mass: -873 kg", r"model.yaml:3 nodes.car.mass: mass must be > 0 kg"),
        ("mass: 873 kg", "mass: 0 kg", r"model.yaml:3 nodes.car.mass: mass must be > 0 kg"),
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
    # j0 between a spring from the car and an open elastic gap to the pole: its balance holds
    # no velocity while the gap is open
    text = GOOD.replace("  joint: {}", "  joint: {}\n  j0: {}").replace(
        "simulate:",
        "  front: {type: spring, from: car, to: j0, k: 1e5}\n"
        "  gap: {type: elastic-gap, from: j0, to: pole, k: 1e5, c: 1e3, gap: 5 cm}\nsimulate:",
    )
    err = run_bad(tmp_path, capsys, text)
    assert "singular" in err and "'j0'" in err


def test_two_massless_joints_between_springs_and_a_damper_simulate(tmp_path):
    """Refused as singular before issue 10: car -k- j0 -c- joint -k- pole now reduces."""
    text = (
        GOOD.replace("  joint: {}", "  joint: {}\n  j0: {}")
        .replace("from: car, to: joint", "from: j0, to: joint")
        .replace("simulate:", "  front: {type: spring, from: car, to: j0, k: 1e5}\nsimulate:")
    )
    path = tmp_path / "model.yaml"
    path.write_text(text)
    assert main(["simulate", str(path)]) == 0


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


# -- the whole file is checked at the boundary: validate and simulate refuse alike ----------------
def run_both(tmp_path, capsys, text, *extra):
    """The one-line error of ``validate`` and of ``simulate`` on ``text`` (they must agree)."""
    path = tmp_path / "model.yaml"
    path.write_text(textwrap.dedent(text))
    errors = []
    for command in (["validate", str(path)], ["simulate", str(path), *extra]):
        code = main(command)
        captured = capsys.readouterr()
        assert code == 2, (command, captured)
        assert captured.err.count("\n") == 1, captured.err
        assert "Traceback" not in captured.err
        errors.append(captured.err)
    assert errors[0] == errors[1]
    return errors[0]


@pytest.mark.parametrize(
    "old, new, expected",
    [
        (
            "dt: 1 ms}",
            "dt: 1 ms, method: Euler}",
            r"model.yaml:9 simulate.method: unknown method 'Euler' \(choose from auto, exact",
        ),
        ("dt: 1 ms}", "dt: 1 ms, method: lsoda}", r"did you mean 'LSODA'\?"),
        (
            "dt: 1 ms}",
            "dt: 1 ms, max_crush: [car, crash]}",
            r"model.yaml:9 simulate.max_crush.1: max_crush target 'crash' is not a node or a "
            r"two-node element \(did you mean 'crush'\?",
        ),
        ("dt: 1 ms}", "dt: 1 ms, rtol: true}", r"model.yaml:9 simulate.rtol: expected a number"),
        ("dt: 1 ms}", "dt: 1 ms, atol: .inf}", r"model.yaml:9 simulate.atol: .*finite"),
        ("dt: 1 ms}", "dt: 1 ms, atol: -1e-9}", r"model.yaml:9 simulate.atol: .*greater than 0"),
        ("t_end: 0.3 s", "t_end: -0.3 s", r"model.yaml:9 simulate.t_end: t_end must be a positive"),
        ("t_end: 0.3 s", "t_end: .nan", r"model.yaml:9 simulate.t_end: t_end must be a positive"),
        ("dt: 1 ms", "dt: 0 s", r"model.yaml:9 simulate.dt: dt must be a positive time"),
        ("dt: 1 ms", "dt: 1 s", r"model.yaml:9 simulate.dt: dt = 1 s is longer than t_end"),
        ("t_end: 0.3 s", "t_end: 0.3 kg", r"model.yaml:9 simulate.t_end: '0.3 kg' has units"),
        ("dt: 1 ms}", "dt: 1 ms, metod: LSODA}", r"model.yaml:9 simulate.metod: unknown key"),
        # booleans where numbers go, and numbers where booleans go
        ("mass: 873 kg", "mass: true", r"model.yaml:3 nodes.car.mass: expected a number, got true"),
        ("c: 19546 N\\*s/m", "c: yes", r"model.yaml:7 elements.damper.c: expected a number"),
        ("fixed: true", "fixed: 1", r"model.yaml:5 nodes.pole.fixed: expected true or false"),
        ("v0: 35 km/h", "v0: [35]", r"model.yaml:3 nodes.car.v0: expected a number, a quantity"),
        # names become NODE.x columns: non-empty, no '.'
        ("  car:  ", '  "":  ', r"model.yaml:3 nodes\.: name '' is not allowed"),
        ("  joint: {}", "  joint.a: {}", r"model.yaml:4 nodes.joint.a: name 'joint.a' is not"),
        ("  crush:  ", "  crush,2:  ", r"model.yaml:8 elements.crush,2: name 'crush,2' is not"),
        # a network without a mass has nothing to report
        (
            "  car:   {mass: 873 kg, v0: 35 km/h}",
            "  car:   {}",
            r"model.yaml:2 nodes: the network has no mass and no driven node: give at least one "
            r"node a mass",
        ),
    ],
)
def test_simulate_section_and_values_refused_by_validate_and_simulate(
    tmp_path, capsys, old, new, expected
):
    import re

    old = old.replace("\\*", "*")
    assert old in GOOD, old
    text = GOOD.replace(old, new)
    if new == "  car:   {}":
        text = text.replace("v0: 35 km/h", "")
    err = run_both(tmp_path, capsys, text)
    assert re.search(expected, err), err


NONLINEAR = """\
name: ep
nodes:
  car: {mass: 873 kg, v0: 9.86 m/s}
  pole: {fixed: true}
elements:
  crush: {type: elastic-gap, from: car, to: pole, k: 500 kN/m, c: 10 kN*s/m}
simulate: {t_end: 0.3 s, dt: 1 ms, method: exact}
"""


def test_exact_on_a_nonlinear_network_is_located(tmp_path, capsys):
    err = run_both(tmp_path, capsys, NONLINEAR)
    assert "model.yaml:7 simulate.method: method 'exact' needs a linear" in err
    assert "'crush' (elastic-gap)" in err
    path = tmp_path / "model.yaml"
    path.write_text(NONLINEAR.replace(", method: exact", ""))
    assert main(["simulate", str(path), "--method", "exact"]) == 2
    assert "netsim: error: --method: method 'exact' needs a linear" in capsys.readouterr().err


def test_a_network_without_mass_is_refused_by_compare(tmp_path, capsys):
    path = tmp_path / "model.yaml"
    path.write_text(GOOD.replace("{mass: 873 kg, v0: 35 km/h}", "{}"))
    data = Path(__file__).parents[1] / "data" / "synthetic" / "nonlinear-pole.csv"
    assert main(["compare", str(data), str(path), "--no-fit", "--cfc", "180"]) == 2
    err = capsys.readouterr().err
    assert "model.yaml:2 nodes: the network has no mass" in err and "Traceback" not in err


@pytest.mark.parametrize(
    "option, value, expected",
    [
        ("--t-end", "-1", "netsim: error: --t-end: t_end must be a positive time, got -1 s"),
        ("--rtol", "nan", "netsim: error: --rtol: "),
        ("--atol", "0", "netsim: error: --atol: "),
        ("--method", "Euler", "netsim: error: --method: unknown method 'Euler'"),
        ("--max-rows", "0", "netsim: error: --max-rows: must be a number of rows >= 1"),
    ],
)
def test_command_line_settings_are_checked_and_named(tmp_path, capsys, option, value, expected):
    err = run_bad(tmp_path, capsys, GOOD, option, value)
    assert err.startswith(expected), err


@pytest.mark.parametrize(
    "assignment, expected",
    [
        ("m=[1", "--set 'm=[1': cannot read the value: YAML syntax error"),
        ("nodes.car.v0={a: 1", "--set 'nodes.car.v0={a: 1': cannot read the value: YAML syntax"),
        ("nodes.car.v0=!!python/name:os.system", "YAML tag '!!python/name:os.system' is not"),
        ("nodes.car.mass=true", "--set nodes.car.mass: expected a number, got true"),
        ("simulate.method=Euler", "--set simulate.method: unknown method 'Euler'"),
    ],
)
def test_bad_set_values_are_one_line(tmp_path, capsys, assignment, expected):
    err = run_bad(tmp_path, capsys, GOOD, "--set", assignment)
    assert expected in err, err


# -- the output size is known before the run -----------------------------------------------------
MAXWELL = Path(__file__).parents[1] / "models" / "maxwell.yaml"


@pytest.mark.parametrize(
    "assignment, rows",
    [
        ("simulate.dt=1 ns", "300,000,001 rows"),
        ("simulate.dt=1e-15 s", "300,000,000,000,001 rows"),
        ("simulate.t_end=1000 s", "10,000,001 rows"),
    ],
)
def test_exploding_output_is_refused_before_the_run(tmp_path, capsys, assignment, rows):
    import time

    text = MAXWELL.read_text()
    start = time.perf_counter()
    err = run_bad(tmp_path, capsys, text, "--set", assignment)
    assert time.perf_counter() - start < 2.0
    key = assignment.split("=")[0]
    assert f"--set {key}: the output would have {rows} x 11 columns" in err, err
    assert "above netsim's limit of 10,000,000 values" in err and "--max-rows" in err


def test_max_rows_lifts_the_limit_and_sets_its_own(tmp_path, capsys, monkeypatch):
    from netsim import sizes

    path = tmp_path / "model.yaml"
    path.write_text(GOOD)  # 301 rows x 11 columns: t, x v a of 2 free nodes, f d of 2 elements
    monkeypatch.setattr(sizes, "MAX_VALUES", 1000)
    assert main(["simulate", str(path)]) == 2
    assert "model.yaml:9 simulate.dt: the output would have 301 rows x 11 columns" in (
        capsys.readouterr().err
    )
    assert main(["simulate", str(path), "--max-rows", "301"]) == 0
    capsys.readouterr()
    assert main(["simulate", str(path), "--max-rows", "300"]) == 2
    assert "above the 300 rows allowed by --max-rows" in capsys.readouterr().err


def test_validate_takes_max_rows_too(tmp_path, capsys, monkeypatch):
    from netsim import sizes

    path = tmp_path / "model.yaml"
    path.write_text(GOOD)
    monkeypatch.setattr(sizes, "MAX_VALUES", 1000)
    assert main(["validate", str(path)]) == 2
    assert "allow it with --max-rows 301" in capsys.readouterr().err
    assert main(["validate", str(path), "--max-rows", "301"]) == 0


STIFF_NO_DT = """\
name: stiff
nodes:
  car:  {mass: 873 kg, v0: 10 m/s}
  tiny: {mass: 1 g}
  pole: {fixed: true}
elements:
  crush: {type: spring, from: car, to: pole, k: 1e6 N/m}
  a:     {type: spring, from: car, to: tiny, k: 1e6 N/m}
  b:     {type: spring, from: tiny, to: pole, k: 1e6 N/m}
simulate: {t_end: 100 s}
"""


def test_without_dt_the_solver_steps_are_estimated(tmp_path, capsys):
    """The exact path's grid is known (it runs); a time-stepper's steps are estimated from the
    fastest time scale, sqrt(1 g / 2e6 N/m) = 22 us, and over 100 s that asks for dt."""
    path = tmp_path / "model.yaml"
    path.write_text(STIFF_NO_DT)
    assert main(["validate", str(path)]) == 0
    assert main(["simulate", str(path), "--method", "LSODA"]) == 2
    err = capsys.readouterr().err
    assert "model.yaml:10 simulate.t_end: the output would have about 447,213,596 rows" in err
    assert "give dt (the output then has t_end/dt + 1 rows)" in err
