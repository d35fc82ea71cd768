"""The command line on the bundled models: simulate, check, validate, elements, schema, plot."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from netsim import closed_forms as cf
from netsim import spec
from netsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
MODELS = sorted((ROOT / "models").glob("*.yaml"))


def read_csv(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])}


def paper_closed_form(name, t, model):
    if not any(key in name for key in ("spring-mass", "kelvin", "maxwell")):
        return None
    net = model.network()
    m = net.nodes["car"].mass
    v = net.nodes["car"].v0
    els = net.elements
    spring = els["spring"] if "spring" in els else els["contact"]  # kelvin-contact: one element
    k = spring.params["k"]
    c = els["damper"].params["c"] if "damper" in els else spring.params.get("c")
    if name.startswith("spring-mass"):
        return cf.spring_mass_response(t, k, m, v).x
    if "kelvin" in name:
        return cf.kelvin_response(t, k, c, m, v).x
    return cf.maxwell_response(t, k, c, m, v).x


@pytest.mark.parametrize("path", MODELS, ids=[p.stem for p in MODELS])
def test_every_model_file_simulates(path, tmp_path, capsys):
    out = tmp_path / "r.csv"
    assert main(["simulate", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "max crush" in text and "energy balance error" in text
    data = read_csv(out)
    assert list(data)[0] == "t"
    model = spec.load(path)
    exact = paper_closed_form(path.stem, data["t"], model)
    if exact is not None:
        crush = np.max(exact)
        # a contact model is the paper's model while its contact is closed (after it opens the
        # car coasts: tests/test_contact.py checks that against its own piecewise solution)
        modes = [data[n] for n in data if n.endswith(".mode")]
        closed = np.all(modes, axis=0) if modes else np.ones(len(exact), dtype=bool)
        assert np.max(np.abs(data["car.x"] - exact)[closed]) < 1e-6 * crush
    for name in model.spec.nodes:
        if not model.spec.nodes[name].fixed:
            assert {f"{name}.x", f"{name}.v", f"{name}.a"} <= set(data)
    for name in model.spec.elements:
        assert {f"{name}.f", f"{name}.d"} <= set(data)


@pytest.mark.parametrize("method", ["LSODA", "Radau"])
def test_check_with_time_steppers(method, capsys):
    assert main(["check", "--method", method]) == 0
    assert "all simulations match their closed forms" in capsys.readouterr().out


def test_check_reproduces_the_paper(capsys):
    assert main(["check"]) == 0
    out = capsys.readouterr().out
    assert "all simulations match their closed forms" in out
    assert "DIFFERS" in out  # the paper's inconsistencies are marked
    assert main(["check", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    keys = {"quantity", "model", "unit", "paper", "closed_form", "simulated"}
    assert all(keys <= set(r) for r in rows)
    by = {(r["model"], r["quantity"]): r for r in rows}
    assert by[("Maxwell (sec. 7.2)", "t max crush")]["simulated"] == pytest.approx(
        0.10366, abs=1e-5
    )
    assert by[("spring-mass (sec. 5.2)", "k")]["paper"] == 313878
    assert not by[("Maxwell (sec. 7.2)", "k")]["paper_agrees"]
    sims = [r for r in rows if r["simulated"] is not None]
    assert len(sims) >= 12
    for r in sims:
        assert abs(r["simulated"] - r["closed_form"]) <= 1e-6 * abs(r["closed_form"])


def test_validate_elements_schema(capsys):
    assert main(["validate", str(ROOT / "models" / "maxwell.yaml")]) == 0
    assert "first-order: joint" in capsys.readouterr().out
    assert main(["elements"]) == 0
    out = capsys.readouterr().out
    assert "spring" in out and "[N/m]" in out and "damper" in out and "[N*s/m]" in out
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert {"name", "nodes", "elements", "simulate"} <= set(schema["properties"])


def test_simulate_json_plot_and_overrides(tmp_path, capsys):
    model = ROOT / "models" / "maxwell.yaml"
    out, fig = tmp_path / "r.json", tmp_path / "r.png"
    assert (
        main(
            [
                "simulate",
                str(model),
                "--out",
                str(out),
                "--plot",
                str(fig),
                "--set",
                "m=1000 kg",
                "simulate.t_end=0.2 s",
            ]
        )
        == 0
    )
    data = json.loads(out.read_text())
    assert data["t"][-1] == pytest.approx(0.2)
    C, t_m = cf.maxwell_max_crush(578171, 19546, 1000.0, 9.86)
    i = int(np.argmax(data["car.x"]))
    assert data["car.x"][i] == pytest.approx(C, rel=1e-4)
    assert fig.stat().st_size > 10_000
    assert "max crush" in capsys.readouterr().out


def test_plot_command(tmp_path):
    out = tmp_path / "r.csv"
    main(["simulate", str(ROOT / "models" / "kelvin-raw.yaml"), "--out", str(out)])
    assert main(["plot", str(out), "--y", "car.x,car.v", "--out", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 10_000


def test_yaml_round_trip(tmp_path):
    for path in MODELS:
        model = spec.load(path)
        # read as if in the model's place: a curve's relative file: starts at its folder
        again = spec.from_dict(yaml.safe_load(model.to_yaml()), str(path))
        assert again.spec == model.spec
        assert again.network().elements.keys() == model.network().elements.keys()


def test_python_network_to_yaml_and_back():
    from netsim import Network, simulate

    net = (
        Network("py")
        .mass("car", 873, v0=9.86)
        .node("joint")
        .fixed("pole")
        .damper("damper", "car", "joint", 19546)
        .spring("spring", "joint", "pole", 578171)
    )
    model = spec.from_network(net, t_end=0.3, dt=1e-3)
    reloaded = spec.from_dict(yaml.safe_load(model.to_yaml()))
    a = simulate(net, 0.3, dt=1e-3)
    b = simulate(reloaded.network(), **reloaded.run_settings())
    assert np.array_equal(a["car.x"], b["car.x"])


def test_console_script_cold_start_and_error_without_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "netsim.cli", "simulate", str(tmp_path / "missing.yaml")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and "missing.yaml" in proc.stderr


def test_simulate_cli_options(tmp_path):
    out = tmp_path / "r.csv"
    model = ROOT / "models" / "kelvin-raw.yaml"
    assert (
        main(
            [
                "simulate",
                str(model),
                "--t-end",
                "150 ms",
                "--method",
                "DOP853",
                "--rtol",
                "1e-10",
                "--atol",
                "1e-13",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    data = read_csv(out)
    assert data["t"][-1] == pytest.approx(0.15)
    k, c = 297392.0, 3223.0
    exact = cf.kelvin_response(data["t"], k, c, 873.0, 10.8).x
    assert np.max(np.abs(data["car.x"] - exact)) < 1e-7
