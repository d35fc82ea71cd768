"""netsim fit recovers a known network's parameters from its noisy, ringing pulse."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import netsim
from netsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
PULSE = ROOT / "data" / "synthetic" / "maxwell-pole.csv"
NONLINEAR = ROOT / "data" / "synthetic" / "nonlinear-pole.csv"
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def test_fit_recovers_k_and_c_within_2_percent(tmp_path, capsys):
    # start 30 % away from the truth (k = 578171 N/m, c = 19546 N s/m)
    model = yaml.safe_load((ROOT / "models" / "maxwell.yaml").read_text())
    model["elements"]["spring"]["k"] = "750 kN/m"
    model["elements"]["damper"]["c"] = "14 kN*s/m"
    start = tmp_path / "start.yaml"
    start.write_text(yaml.safe_dump(model))
    out = tmp_path / "fitted.yaml"
    assert (
        main(
            [
                "fit",
                str(start),
                "--data",
                str(PULSE),
                "--cfc",
                "180",
                "--params",
                "elements.spring.k,elements.damper.c",
                "--out",
                str(out),
                "--json",
            ]
        )
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    k = report["params"]["elements.spring.k"]["value"]
    c = report["params"]["elements.damper.c"]["value"]
    assert k == pytest.approx(578171.0, rel=0.02)
    assert c == pytest.approx(19546.0, rel=0.02)
    assert report["v0"] == pytest.approx(9.86)
    assert report["rms_crush"] < 1e-3
    fitted = yaml.safe_load(out.read_text())
    assert float(fitted["elements"]["spring"]["k"]) == pytest.approx(k)
    # the fitted file is a model file: it runs
    assert main(["simulate", str(out)]) == 0


def test_fit_named_parameters_and_errors(tmp_path, capsys):
    out = tmp_path / "f.yaml"
    assert (
        main(
            [
                "fit",
                str(ROOT / "models" / "hybrid-parallel.yaml"),
                "--data",
                str(PULSE),
                "--cfc",
                "180",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "k_parallel" in text and "c_series" in text and "+-" in text
    assert (
        main(
            [
                "fit",
                str(ROOT / "models" / "maxwell.yaml"),
                "--data",
                str(PULSE),
                "--params",
                "nope",
                "--out",
                str(tmp_path / "g.yaml"),
            ]
        )
        == 2
    )
    assert "cannot fit 'nope'" in capsys.readouterr().err
    assert (
        main(
            ["fit", str(ROOT / "models" / "maxwell.yaml"), "--data", str(PULSE), "--out", str(out)]
        )
        == 2
    )
    assert "exists" in capsys.readouterr().err


# -- issue 7 items 9-11 and issue 8 item 16: fits that finish, say when they mean nothing ------
G = 9.80665
DT = 1e-4


def spring_mass_pulse(k: float, m: float, v0: float, t_end: float):
    """Closed form of a mass on a linear spring: a = -v0 w sin(w t) [m/s^2] from contact."""
    t = np.arange(-50, round(t_end / DT) + 1) * DT
    w = np.sqrt(k / m)
    return t, np.where(t >= 0, -v0 * w * np.sin(w * np.maximum(t, 0)), 0.0)


def elastoplastic_pulse(k: float, F_y: float, m: float, v0: float):
    """Closed form of a mass on an elastic-perfectly-plastic spring, through separation:
    elastic to the yield deflection F_y / k, then a constant force F_y to rest, then elastic
    unloading; returns (t, a, t_separation)."""
    w = np.sqrt(k / m)
    x_y = F_y / k
    t_y = np.arcsin(x_y * w / v0) / w
    v_y = v0 * np.cos(w * t_y)
    t_p = t_y + m * v_y / F_y
    t_sep = t_p + np.pi / (2 * w)
    t = np.arange(-50, round((t_sep + 0.01) / DT) + 1) * DT
    a = np.select(
        [t < 0, t < t_y, t < t_p],
        [0.0, -v0 * w * np.sin(w * np.clip(t, 0, None)), -F_y / m],
        -(w**2) * x_y * np.cos(w * (t - t_p)),
    )
    return t, a, t_sep


def write_pulse(path: Path, t, a, v0: float, mass: float) -> Path:
    rows = "\n".join(f"{ti:.6f},{ai / G:.12g}" for ti, ai in zip(t, a))
    path.write_text(f"# v0: {v0} m/s\n# mass: {mass} kg\nt_s,a_g\n{rows}\n")
    return path


SPRING_MASS = """
name: named-spring-mass
description: a car of m = 873 kg at v0 = 9.86 m/s on a spring k (stale once fitted)
parameters: {m: 873 kg, v0: 9.86 m/s, k: 300 kN/m}
nodes:
  car: {mass: m, v0: v0}
  wall: {fixed: true}
elements:
  spring: {type: spring, from: car, to: wall, k: k}
simulate: {t_end: 0.2 s, dt: 1 ms}
"""


def test_fitted_file_writes_named_parameters_and_records_its_provenance(tmp_path, capsys):
    from netsim import spec

    # the test: 1200 kg at 12 m/s on k = 1e6 N/m; the model file says 873 kg at 9.86 m/s
    k, m, v0 = 1.0e6, 1200.0, 12.0
    pulse = write_pulse(tmp_path / "p.csv", *spring_mass_pulse(k, m, v0, 0.12), v0, m)
    model = tmp_path / "sm.yaml"
    model.write_text(SPRING_MASS)
    out = tmp_path / "fitted.yaml"
    assert main(["fit", str(model), "--data", str(pulse), "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["params"]["k"]["value"] == pytest.approx(k, rel=1e-3)
    data = yaml.safe_load(out.read_text())
    # the test's mass and speed are written through the named parameters the nodes use
    assert data["nodes"]["car"] == {"mass": "m", "fixed": False, "v0": "v0"}
    assert float(data["parameters"]["m"]) == pytest.approx(m)
    assert float(data["parameters"]["v0"]) == pytest.approx(v0)
    assert float(data["parameters"]["k"]) == pytest.approx(report["params"]["k"]["value"])
    assert data["elements"]["spring"]["k"] == "k"
    assert "873" not in data["description"] and str(pulse) in data["description"]
    rec = data["fitted"]
    assert rec["data"] == str(pulse) and rec["channel"] == "a_g" and rec["filter"] == "none"
    assert rec["target"] == "x" and rec["node"] == "car" and rec["model"] == str(model)
    assert rec["window_s"][1] == pytest.approx(np.pi / np.sqrt(k / m), abs=2 * DT)
    assert rec["params"]["k"]["stderr"] == report["params"]["k"]["stderr"]
    assert rec["rms_crush_m"] == report["rms_crush"] < 1e-4
    assert rec["mass_kg"] == m and rec["v0_m_s"] == v0
    # it loads, validates and runs; --set m=... acts on it: C = v0 sqrt(m / k) (Eq. 7)
    assert main(["validate", str(out)]) == 0
    capsys.readouterr()
    assert main(["simulate", str(out), "--set", f"m={2 * m}"]) == 0
    fitted = spec.load(out)
    for mass in (m, 2 * m):  # what --set does
        res = netsim.simulate(fitted.with_overrides([f"m={mass}"]).network(), 0.2, dt=1e-4)
        assert max(res["car.x"]) == pytest.approx(v0 * np.sqrt(mass / k), rel=2e-3)
    assert "fitted" in json.loads(_schema(capsys))["properties"]


def _schema(capsys) -> str:
    capsys.readouterr()
    assert main(["schema"]) == 0
    return capsys.readouterr().out


def test_elastoplastic_fit_recovers_the_closed_form(tmp_path):
    """The fit (exact segments between the yield switches) against the closed form."""
    from netsim import spec
    from netsim.fit import fit
    from netsim.pulse import analyse, read_pulse

    k, F_y, m, v0 = 8.0e5, 1.5e5, 1200.0, 12.0
    t, a, t_sep = elastoplastic_pulse(k, F_y, m, v0)
    pulse = read_pulse(write_pulse(tmp_path / "ep.csv", t, a, v0, m))
    data = analyse(pulse.t, pulse.a, pulse.v0)
    assert data.t_separation == pytest.approx(t_sep, abs=2 * DT)
    model = spec.load(ROOT / "models" / "elastoplastic.yaml")  # starts at 500 kN/m, 120 kN
    res = fit(model, data, mass=m)
    assert res.values["k"] == pytest.approx(k, rel=2e-3)
    assert res.values["F_y"] == pytest.approx(F_y, rel=2e-3)
    assert res.rms_crush < 1e-4 and res.method == "exact" and res.converged
    assert res.evaluations < 100 and not res.warnings
    assert all(res.identifiable.values()) and not any(res.at_bound.values())


def test_elastoplastic_fit_of_the_issue_finishes_in_seconds(tmp_path):
    """Issue 7 item 9: this command ran for more than 500 s; it takes about 3 s (2-core
    machine under load), because one evaluation stalled LSODA at the yield switch."""
    out = tmp_path / "ep.yaml"
    cmd = [sys.executable, "-m", "netsim.cli", "fit", str(ROOT / "models" / "elastoplastic.yaml")]
    cmd += ["--data", str(NONLINEAR), "--cfc", "180", "--out", str(out), "--json"]
    start = time.monotonic()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=120)
    elapsed = time.monotonic() - start
    assert proc.returncode == 0, proc.stderr
    assert elapsed < 40
    report = json.loads(proc.stdout)
    assert report["converged"] and report["evaluations"] < 200
    assert proc.stderr == ""  # no progress bar when stderr is not a terminal
    assert main(["simulate", str(out)]) == 0


def test_compare_with_elastoplastic_finishes(tmp_path):
    """Issue 7 item 9: compare with elastoplastic among its models ran for 14 minutes."""
    cmd = [sys.executable, "-m", "netsim.cli", "compare", str(NONLINEAR)]
    cmd += [str(ROOT / "models" / f) for f in ("spring-mass.yaml", "elastoplastic.yaml")]
    cmd += ["--cfc", "180", "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=120)
    assert proc.returncode == 0, proc.stderr
    ranking = json.loads(proc.stdout)["ranking"]
    assert [r["model"] for r in ranking] == ["elastoplastic", "spring-mass"]


def test_fit_progress_only_on_a_terminal(tmp_path, monkeypatch, capsys):
    pulse = write_pulse(tmp_path / "p.csv", *spring_mass_pulse(1e6, 1200, 12, 0.12), 12, 1200)
    args = ["fit", str(ROOT / "models" / "spring-mass.yaml"), "--data", str(pulse), "--force"]
    args += ["--out", str(tmp_path / "f.yaml")]
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "fitting spring-mass" in err and "iteration" in err and "cost" in err
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    assert main(args) == 0
    assert capsys.readouterr().err == ""


def test_max_nfev_rtol_atol(tmp_path, capsys):
    from netsim import spec
    from netsim.fit import fit
    from netsim.pulse import analyse, read_pulse

    t, a, _ = elastoplastic_pulse(8.0e5, 1.5e5, 1200.0, 12.0)
    path = write_pulse(tmp_path / "ep.csv", t, a, 12.0, 1200.0)
    model = ROOT / "models" / "elastoplastic.yaml"
    base = ["fit", str(model), "--data", str(path), "--out", str(tmp_path / "f.yaml"), "--force"]
    opts = ["--max-nfev", "2", "--rtol", "1e-5", "--atol", "1e-8", "--json"]
    assert main(base + opts) == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert not report["converged"] and (report["rtol"], report["atol"]) == (1e-5, 1e-8)
    assert any("--max-nfev 2" in w for w in report["warnings"])
    assert "netsim: warning:" in captured.err
    # each iteration's Jacobian adds one run per parameter, then the optimum's central one
    assert report["evaluations"] <= 2 + 2 * 2 + 2 * 2 + 1
    pulse = read_pulse(path)
    res = fit(spec.load(model), analyse(pulse.t, pulse.a, 12.0), max_nfev=2, rtol=1e-5)
    assert not res.converged and res.rtol == 1e-5
    for bad in (["--rtol", "0"], ["--atol", "-1"], ["--max-nfev", "0"]):
        assert main(base + bad) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and bad[0] in err


def test_parameter_at_its_bound_is_flagged_not_reported(tmp_path, capsys):
    """Issue 7 item 10: a Kelvin model on a pure spring-mass test drives c to its bound."""
    pulse = write_pulse(tmp_path / "p.csv", *spring_mass_pulse(1e6, 1200, 12, 0.12), 12, 1200)
    model = ROOT / "models" / "kelvin-filtered.yaml"
    args = ["fit", str(model), "--data", str(pulse), "--out", str(tmp_path / "f.yaml")]
    assert main([*args, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    c, k = report["params"]["elements.damper.c"], report["params"]["elements.spring.k"]
    assert c["at_bound"]
    assert c["value"] == pytest.approx(c["initial"] * np.exp(-6), rel=1e-6)
    assert k["value"] == pytest.approx(1e6, rel=1e-3) and k["identifiable"] and not k["at_bound"]
    assert any("elements.damper.c" in w and "search bound" in w for w in report["warnings"])
    assert main([*args, "--force"]) == 0
    text = capsys.readouterr().out
    assert "warning: elements.damper.c = " in text and "(at bound)" in text
    fitted = yaml.safe_load((tmp_path / "f.yaml").read_text())
    assert fitted["fitted"]["warnings"] == report["warnings"]


def test_strongly_correlated_parameters_are_flagged(tmp_path):
    """Two springs in series act as one: only their series stiffness is seen."""
    from netsim import spec
    from netsim.fit import fit
    from netsim.pulse import analyse, read_pulse

    model = spec.from_dict(
        {
            "name": "two-springs",
            "parameters": {"k1": 1.5e6, "k2": 4.0e6},
            "nodes": {"car": {"mass": 1200, "v0": 12}, "j": {"mass": 0.5}, "wall": {"fixed": True}},
            "elements": {
                "s1": {"type": "spring", "from": "car", "to": "j", "k": "k1"},
                "s2": {"type": "spring", "from": "j", "to": "wall", "k": "k2"},
            },
            "simulate": {"t_end": 0.2},
        }
    )
    pulse = read_pulse(
        write_pulse(tmp_path / "p.csv", *spring_mass_pulse(1e6, 1200, 12, 0.12), 12, 1200)
    )
    res = fit(model, analyse(pulse.t, pulse.a, 12.0), max_nfev=20)  # the valley is long
    assert abs(res.correlation["k1"]["k2"]) > 0.99
    assert not res.identifiable["k1"] and not res.identifiable["k2"]
    assert any("not separately identifiable" in w for w in res.warnings)
    series = 1 / (1 / res.values["k1"] + 1 / res.values["k2"])
    assert series == pytest.approx(1e6, rel=5e-3)


def test_fit_ending_on_failed_evaluations_is_an_error(tmp_path, monkeypatch, capsys):
    """Issue 7 item 10: runs that fail get a penalty; an optimum against it is no result."""
    from netsim.elements import base

    class Fragile(netsim.TwoNodeElement):
        """A spring whose law breaks (NaN) above 8e5 N/m."""

        type_name = "fragile-spring"
        parameters = (netsim.Parameter("k", "N/m", "stiffness", positive=True),)
        deflection_dependent = True

        def law(self, d, rate, z, t):
            return d * (np.nan if self.p["k"] > 8e5 else self.p["k"])

    monkeypatch.setitem(base._REGISTRY, "fragile-spring", Fragile)
    model = tmp_path / "fragile.yaml"
    model.write_text(SPRING_MASS.replace("type: spring", "type: fragile-spring"))
    pulse = write_pulse(tmp_path / "p.csv", *spring_mass_pulse(1e6, 1200, 12, 0.12), 12, 1200)
    out = tmp_path / "f.yaml"
    assert main(["fit", str(model), "--data", str(pulse), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("netsim: error: the fit ended against values where the model cannot")
    assert err.count("\n") == 1 and "raising k" in err and not out.exists()


def test_meaningless_fits_do_not_exit_0(tmp_path, capsys):
    """Issue 8 item 16: a 9 ms record, a held mass, a held speed, an undetermined parameter."""
    t, a = spring_mass_pulse(1e6, 1200, 12, 0.009)
    short = write_pulse(tmp_path / "short.csv", t, a, 12, 1200)
    maxwell = str(ROOT / "models" / "maxwell.yaml")
    out = tmp_path / "f.yaml"
    assert main(["fit", maxwell, "--data", str(short), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "ends at 9.0 ms" in err and "maximum crush" in err
    assert err.count("netsim: error") == 1 and "Traceback" not in err
    assert not out.exists()
    full = write_pulse(tmp_path / "p.csv", *spring_mass_pulse(1e6, 1200, 12, 0.12), 12, 1200)
    base = ["fit", maxwell, "--data", str(full), "--out", str(out)]
    for params, says in (
        ("m", "mass of node 'car' is held at the test's mass, 1200 kg"),
        ("nodes.car.v0", "v0 of node 'car' is held at the test's impact speed 12 m/s"),
        ("v0", "v0 of node 'car' is held at the test's impact speed"),
        ("elements.damper.c,nodes.car.mass", "mass of node 'car' is held"),
    ):
        assert main([*base, "--params", params]) == 2
        err = capsys.readouterr().err
        assert says in err and err.count("\n") == 1
    # with the model's own masses a mass can be fitted, but a spring-mass sees only k / m
    spring_mass = str(ROOT / "models" / "spring-mass.yaml")
    args = ["fit", spring_mass, "--data", str(full), "--out", str(out), "--model-mass"]
    assert main([*args, "--params", "nodes.car.mass,elements.spring.k"]) == 1
    err = capsys.readouterr().err
    assert "do not determine nodes.car.mass, elements.spring.k" in err and "combination" in err
    assert not out.exists()


def test_compare_lists_a_model_whose_fit_fails_and_exits_1(tmp_path, capsys):
    t, a = spring_mass_pulse(1e6, 1200, 12, 0.009)
    short = write_pulse(tmp_path / "short.csv", t, a, 12, 1200)
    args = ["compare", str(short), str(ROOT / "models" / "maxwell.yaml"), "--json"]
    assert main(args) == 1
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert report["ranking"] == [] and report["failed"][0]["model"] == "maxwell"
    assert "maximum crush" in captured.err
