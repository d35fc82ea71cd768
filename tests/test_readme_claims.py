"""Claims of the README that no other test makes, each made here so that it can fail."""

import json
from pathlib import Path

import numpy as np
import pytest

import netsim
from netsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
MAXWELL = ROOT / "models" / "maxwell.yaml"


def test_json_output_adds_energy_events_summary_and_info(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["simulate", str(MAXWELL), "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert set(data["energy"]) == {"kinetic", "stored", "dissipated", "source_work", "balance"}
    assert len(data["energy"]["dissipated"]) == len(data["t"]) == 3001
    assert data["events"]["crush_peak:car"] == [pytest.approx(0.103657, abs=1e-6)]
    assert "rebound:car" in data["events"]
    assert data["summary"]["car"]["max_crush"] == pytest.approx(0.52309, abs=1e-5)
    assert data["info"]["method"] == "exact"


def test_check_exits_1_when_a_simulation_departs(capsys, monkeypatch):
    """``netsim check`` compares each simulation with its closed form: a wrong closed form
    (here the Maxwell maximum crush, 1 % too large) makes it fail with exit status 1."""
    from netsim import closed_forms

    real = closed_forms.maxwell_max_crush
    monkeypatch.setattr(
        closed_forms, "maxwell_max_crush", lambda *a: (real(*a)[0] * 1.01, real(*a)[1])
    )
    assert main(["check"]) == 1
    assert "depart from their closed forms" in capsys.readouterr().out
    monkeypatch.setattr(closed_forms, "maxwell_max_crush", real)
    assert main(["check"]) == 0


def test_a_failed_write_leaves_nothing_half_written(tmp_path, capsys, monkeypatch):
    """A results file that fails while being written leaves the old file as it was and no
    temporary file behind."""
    out = tmp_path / "r.csv"
    out.write_text("precious")

    def half(self, path):
        Path(path).write_text("t,car.x\n0,")
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(netsim.Results, "to_csv", half)
    code = main(["simulate", str(MAXWELL), "--out", str(out), "--force"])
    assert code == 2 and "No space left" in capsys.readouterr().err
    assert out.read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv"]


def test_zero_mass_node_x0_must_agree_with_its_balance():
    """Two springs in series: the joint's position follows from its balance."""

    def net(x0):
        return (
            netsim.Network()
            .mass("car", 873, x0=0.1, v0=9.86)
            .node("joint", x0=x0)
            .fixed("pole")
            .spring("k1", "car", "joint", 1e5)
            .spring("k2", "joint", "pole", 3e5)
        )

    with pytest.raises(netsim.ReductionError, match="x0 = 0.05 m is inconsistent") as info:
        netsim.simulate(net(0.05), 0.1)
    assert info.value.nodes == ["joint"]
    res = netsim.simulate(net(0.025), 0.1)  # k1 (0.1 - x) = k2 x: x = 0.025 m
    assert res["joint.x"][0] == pytest.approx(0.025)


def test_auto_uses_bdf_with_the_sparse_jacobian_above_400_states(monkeypatch):
    import scipy.integrate
    import scipy.sparse

    seen = {}
    real = scipy.integrate.solve_ivp

    def spy(fun, span, y0, method, **kw):
        seen["method"], seen["states"] = method, len(y0)
        seen["sparse"] = scipy.sparse.issparse(kw["jac"](0.0, y0))
        return real(fun, span, y0, method=method, **kw)

    monkeypatch.setattr(scipy.integrate, "solve_ivp", spy)
    net = netsim.Network("chain")
    for i in range(201):
        net.mass(f"m{i}", 1.0, v0=1.0 if i == 0 else 0.0)
    net.fixed("wall")
    for i in range(200):
        net.spring(f"k{i}", f"m{i}", f"m{i + 1}", 1e4)
    net.spring("kw", "m200", "wall", 1e4)
    res = netsim.simulate(net, 0.01, dt=1e-3, rtol=1e-6, atol=1e-9)
    assert res.info["method"] == "BDF"
    assert seen == {"method": "BDF", "states": 404, "sparse": True}
    assert np.all(np.isfinite(res["m0.x"]))
