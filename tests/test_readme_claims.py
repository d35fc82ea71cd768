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


def _spy_solve_ivp(monkeypatch) -> dict:
    """Records the method, the number of states and whether the Jacobian is sparse of the
    scipy solver a run creates (solve_ivp's, or netsim.stepping's for a linear network)."""
    import scipy.integrate._ivp.ivp as ivp
    import scipy.sparse

    seen: dict = {}

    def spying(name, cls):
        def make(fun, t0, y0, t_bound, **kw):
            seen["method"], seen["states"] = name, len(y0)
            if "jac" in kw:
                jac = kw["jac"]
                seen["sparse"] = scipy.sparse.issparse(jac(t0, y0) if callable(jac) else jac)
            return cls(fun, t0, y0, t_bound, **kw)

        return make

    for name, cls in list(ivp.METHODS.items()):
        monkeypatch.setitem(ivp.METHODS, name, spying(name, cls))
    return seen


@pytest.mark.parametrize("rtol, explicit", [(1e-6, "RK45"), (1e-9, "DOP853")])
def test_auto_takes_an_explicit_method_on_a_large_network_that_is_not_stiff(
    monkeypatch, rtol, explicit
):
    """A 201-mass spring chain (404 states): its fastest mode is an undamped oscillation at
    2 sqrt(k/m) = 200 rad/s, which any method must follow, so no implicit method pays off."""
    seen = _spy_solve_ivp(monkeypatch)
    net = netsim.Network("chain")
    for i in range(201):
        net.mass(f"m{i}", 1.0, v0=1.0 if i == 0 else 0.0)
    net.fixed("wall")
    for i in range(200):
        net.spring(f"k{i}", f"m{i}", f"m{i + 1}", 1e4)
    net.spring("kw", "m200", "wall", 1e4)
    res = netsim.simulate(net, 0.01, dt=1e-3, rtol=rtol, atol=1e-9)
    assert res.info["method"] == explicit and seen["method"] == explicit
    # by hand: M = I, K tridiagonal (each mass between two springs, m0's end free)
    K = 2e4 * np.eye(201) - 1e4 * (np.eye(201, k=1) + np.eye(201, k=-1))
    K[0, 0] = 1e4
    omega = np.sqrt(np.linalg.eigvalsh(K))
    assert omega.max() == pytest.approx(200.0, rel=1e-3)  # the purely imaginary fastest mode
    assert res.info["method_reason"].startswith("not stiff: fastest mode")
    assert np.all(np.isfinite(res["m0.x"]))


def test_auto_takes_bdf_with_the_sparse_jacobian_on_a_stiff_network(monkeypatch):
    """A chain of 100 Maxwell elements (300 states): each zero-mass joint decays at about
    k/c = 1e5 1/s, four orders of magnitude faster than the run: stiff, so BDF with the sparse
    Jacobian."""
    seen = _spy_solve_ivp(monkeypatch)
    net = netsim.Network("maxwell-chain").fixed("wall")
    prev = "wall"
    for i in range(100):
        net.mass(f"m{i}", 1.0, v0=1.0).node(f"j{i}")
        net.damper(f"c{i}", f"m{i}", f"j{i}", 10.0).spring(f"k{i}", f"j{i}", prev, 1e6)
        prev = f"m{i}"
    res = netsim.simulate(net, 0.1, dt=1e-3, rtol=1e-6, atol=1e-9)
    assert res.info["method"] == "BDF"
    assert seen["method"] == "BDF" and seen["sparse"]
    assert res.info["method_reason"].startswith("stiff: a decay of")
    lam = np.linalg.eigvals(_maxwell_chain_matrix(100, m=1.0, c=10.0, k=1e6))
    assert np.max(-lam.real) == pytest.approx(1e5, rel=0.05)
    assert np.all(np.isfinite(res["m0.x"]))


def _maxwell_chain_matrix(n: int, m: float, c: float, k: float) -> np.ndarray:
    """s' = A s for s = (x_m, v_m, x_j), written by hand: joint i between mass i (damper) and
    the node before it (spring; mass i-1, or the wall at 0) has c (v_i - v_ji) = k (x_ji -
    x_prev); mass i feels -k (x_ji - x_prev) and, from the next element, +k (x_j(i+1) - x_i)."""
    X, V, Jn = 0, n, 2 * n
    A = np.zeros((3 * n, 3 * n))
    for i in range(n):
        A[X + i, V + i] = 1.0
        # joint: v_j = v_i - (k/c)(x_j - x_prev)
        A[Jn + i, V + i] = 1.0
        A[Jn + i, Jn + i] = -k / c
        if i:
            A[Jn + i, X + i - 1] = k / c
        # mass: a_i = -(k/m)(x_j - x_prev) + (k/m)(x_j(i+1) - x_i)
        A[V + i, Jn + i] = -k / m
        if i:
            A[V + i, X + i - 1] = k / m
        if i + 1 < n:
            A[V + i, Jn + i + 1] = k / m
            A[V + i, X + i] = -k / m
    return A
