"""netsim linearize (issue 11): A, B, C, D, modes and characteristic polynomial of a network.

Every reference is written here from the physics (the paper's Eq. (14), M^-1 K of a chain, the
equation of motion of base excitation) or from the independent elimination and matrix
exponential of ``random_networks.reference``; none of them is netsim's own reduction.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from hypothesis import HealthCheck, assume, given, settings
from random_networks import reference, specs

import netsim
from netsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
PROFILE = dict(
    deadline=None,
    derandomize=os.environ.get("CI") == "true",
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
# the paper's Maxwell model (section 7.2): m = 873 kg, c = 19546 N s/m, k = 578171 N/m
M_PAPER, C_PAPER, K_PAPER = 873.0, 19546.0, 578171.0


def output(lin: netsim.Linearization, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(row of C, row of D) of an output."""
    i = lin.outputs.index(name)
    return lin.C[i], lin.D[i]


# -- single-mass models against their closed forms ------------------------------------------------
def test_spring_mass_natural_frequency_is_sqrt_k_over_m():
    lin = netsim.linearize(MODELS / "spring-mass.yaml")
    k, m = 313878.0, 873.0  # the paper's section 5.2 (Table 3), as in the model file
    assert lin.states == ["car.x", "car.v"] and lin.inputs == []
    assert lin.B.shape == (2, 0) and lin.D.shape == (6, 0)
    (mode,) = lin.modes
    assert mode.kind == "oscillatory"
    assert mode.omega_n == pytest.approx(math.sqrt(k / m), rel=1e-12)
    assert mode.f == pytest.approx(math.sqrt(k / m) / (2 * math.pi), rel=1e-12)
    assert mode.zeta == 0.0
    assert lin.exact
    np.testing.assert_allclose(lin.characteristic_polynomial, [1.0, 0.0, k / m], rtol=1e-12)
    assert lin.polynomial_text() == f"s^2 + {k / m:.6g}"


@pytest.mark.parametrize(
    "model, k, c, m",
    [("fig14-kelvin", 100.0, 15.0, 5.0), ("kelvin-raw", 297392.0, 3223.0, 873.0)],
)
def test_kelvin_frequency_and_damping_ratio(model, k, c, m):
    lin = netsim.linearize(MODELS / f"{model}.yaml")
    (mode,) = lin.modes
    assert mode.omega_n == pytest.approx(math.sqrt(k / m), rel=1e-12)
    assert mode.zeta == pytest.approx(c / (2 * math.sqrt(k * m)), rel=1e-12)
    zeta = c / (2 * math.sqrt(k * m))
    assert mode.omega_d == pytest.approx(math.sqrt(k / m) * math.sqrt(1 - zeta**2), rel=1e-12)
    assert mode.time_constant == pytest.approx(2 * m / c, rel=1e-12)
    np.testing.assert_allclose(lin.characteristic_polynomial, [1.0, c / m, k / m], rtol=1e-12)


def test_overdamped_kelvin_has_two_first_order_modes():
    """zeta > 1: two real eigenvalues, each a first-order mode with its time constant."""
    k, c, m = 100.0, 100.0, 1.0  # zeta = 5
    net = netsim.Network("overdamped").mass("car", m, v0=1.0).fixed("wall")
    net.spring("k", "car", "wall", k).damper("c", "car", "wall", c)
    lin = netsim.linearize(net)
    roots = np.sort(np.roots([1.0, c / m, k / m]).real)[::-1]  # slow first
    assert [md.kind for md in lin.modes] == ["real", "real"]
    for md, r in zip(lin.modes, roots):
        assert md.eigenvalue.real == pytest.approx(r, rel=1e-12) and md.eigenvalue.imag == 0
        assert md.zeta == 1.0 and md.time_constant == pytest.approx(-1 / r, rel=1e-12)
    assert math.sqrt(lin.modes[0].omega_n * lin.modes[1].omega_n) == pytest.approx(
        math.sqrt(k / m), rel=1e-12
    )
    assert "first-order, time constant" in lin.report()


# -- the paper's Maxwell model: Eq. (14) ----------------------------------------------------------
def test_maxwell_eigenvalues_are_the_roots_of_eq_14():
    """Eq. (14): s [s^2 + (k/c) s + k/m] = 0, roots 0 and a +- ib, a = -k/(2c),
    b = sqrt(k/m - (k/2c)^2) (section 6), with the paper's k, c, m (section 7.2)."""
    lin = netsim.linearize(MODELS / "maxwell.yaml")
    k, c, m = K_PAPER, C_PAPER, M_PAPER
    assert lin.states == ["car.x", "car.v", "joint.x"]  # the joint: a first-order state
    a = -k / (2 * c)
    b = math.sqrt(k / m - a**2)
    assert a == pytest.approx(-14.79, abs=5e-3) and b == pytest.approx(21.06, abs=5e-3)
    eq14 = np.array([0.0, a + 1j * b, a - 1j * b])
    got = sorted(lin.eigenvalues, key=lambda z: (abs(z), z.imag))
    want = sorted(eq14, key=lambda z: (abs(z), z.imag))
    scale = abs(a + 1j * b)
    for g, w in zip(got, want):
        assert abs(g - w) <= 1e-10 * (abs(w) if w else scale)
    # det(sI - A) = Eq. (14)'s left side, both monic, highest power first
    eq14_coeffs = np.array([1.0, k / c, k / m, 0.0])
    p = lin.characteristic_polynomial
    assert len(p) == 4 and p[0] == 1.0 and p[-1] == 0.0
    w = math.sqrt(k / m)  # each coefficient against its own scale, w^power
    np.testing.assert_allclose(p / w ** np.arange(4), eq14_coeffs / w ** np.arange(4), rtol=1e-10)
    kinds = sorted(md.kind for md in lin.modes)
    assert kinds == ["oscillatory", "zero"]


def test_maxwell_mode_shape_on_the_zero_mass_joint():
    """Eq. (8), m d'' = -c (d' - d'''), in a mode e^(lambda t): d'/d = 1 + m lambda / c on the
    joint; the permanent-set mode (lambda = 0) moves the car only."""
    lin = netsim.linearize(MODELS / "maxwell.yaml")
    osc = next(md for md in lin.modes if md.kind == "oscillatory")
    zero = next(md for md in lin.modes if md.kind == "zero")
    lam = osc.eigenvalue
    ratio = osc.shape["joint"] / osc.shape["car"]
    assert abs(ratio - (1 + M_PAPER * lam / C_PAPER)) <= 1e-10
    assert max(abs(v) for v in osc.shape.values()) == pytest.approx(1.0, rel=1e-14)
    assert osc.shape["pole"] == 0
    assert zero.shape == {"car": 1.0, "joint": 0.0, "pole": 0.0}
    assert zero.omega_n == 0.0 and zero.zeta is None


def test_maxwell_outputs_are_the_network_motion():
    """C by hand: the joint's velocity from its balance c (v - v_j) = k x_j, the car's
    acceleration from Eq. (8)."""
    lin = netsim.linearize(MODELS / "maxwell.yaml")
    k, c, m = K_PAPER, C_PAPER, M_PAPER
    np.testing.assert_allclose(output(lin, "joint.v")[0], [0.0, 1.0, -k / c], rtol=1e-12)
    np.testing.assert_allclose(output(lin, "car.a")[0], [0.0, 0.0, -k / m], rtol=1e-12)
    # a_j = d/dt (v - k x_j / c) = -k x_j / m - (k / c) (v - k x_j / c)
    np.testing.assert_allclose(
        output(lin, "joint.a")[0], [0.0, -k / c, -k / m + (k / c) ** 2], rtol=1e-12
    )
    assert not np.any(output(lin, "pole.a")[0])
    assert not np.any(lin.e) and not np.any(lin.g)


# -- multi-mass networks --------------------------------------------------------------------------
def test_two_mass_chain_against_eig_of_minv_k():
    """wall -k1- m1 -k2- m2: omega^2 and shapes are the eigenpairs of M^-1 K built here."""
    m1, m2, k1, k2 = 3.0, 1.5, 2.0e4, 7.0e3
    net = netsim.Network("chain").fixed("wall").mass("m1", m1, v0=1.0).mass("m2", m2, v0=1.0)
    net.spring("k1", "m1", "wall", k1).spring("k2", "m2", "m1", k2)
    lin = netsim.linearize(net)
    M = np.diag([m1, m2])
    K = np.array([[k1 + k2, -k2], [-k2, k2]])
    w2, vecs = scipy.linalg.eig(np.linalg.solve(M, K))
    order = np.argsort(w2.real)
    omegas = np.sqrt(w2.real[order])
    assert [md.kind for md in lin.modes] == ["oscillatory", "oscillatory"]
    for md, w, vec in zip(lin.modes, omegas, vecs[:, order].T):
        assert md.omega_n == pytest.approx(w, rel=1e-12)
        assert md.zeta == 0.0
        ref = vec.real / vec.real[np.argmax(np.abs(vec.real))]  # largest component 1
        got = np.array([md.shape["m1"], md.shape["m2"]])
        assert np.all(got.imag == 0)
        np.testing.assert_allclose(got.real, ref, atol=1e-12)
        assert md.shape["wall"] == 0.0


def test_uniform_chain_with_proportional_damping():
    """N masses m, each joined to the last (the first to the wall) by k in parallel with c:
    omega_j = 2 sqrt(k/m) sin((2j - 1) pi / (2 (2N + 1))) (fixed-free chain), and since the
    damping matrix is (c/k) K, zeta_j = c omega_j / (2 k)."""
    n_mass, m, k, c = 10, 1.0, 1.0e4, 10.0
    net = netsim.Network("chain").fixed("wall")
    prev = "wall"
    for i in range(n_mass):
        net.mass(f"m{i}", m, v0=1.0).spring(f"k{i}", f"m{i}", prev, k).damper(
            f"c{i}", f"m{i}", prev, c
        )
        prev = f"m{i}"
    lin = netsim.linearize(net)
    j = np.arange(1, n_mass + 1)
    omega = 2 * math.sqrt(k / m) * np.sin((2 * j - 1) * math.pi / (2 * (2 * n_mass + 1)))
    assert [md.kind for md in lin.modes] == ["oscillatory"] * n_mass
    np.testing.assert_allclose([md.omega_n for md in lin.modes], omega, rtol=1e-10)
    np.testing.assert_allclose([md.zeta for md in lin.modes], c * omega / (2 * k), rtol=1e-10)
    # the first mode: every mass moving the same way, the free end the most
    first = lin.modes[0].shape
    assert first[f"m{n_mass - 1}"] == 1.0 and all(first[f"m{i}"].real > 0 for i in range(n_mass))


def test_free_free_pair_has_an_exact_double_zero():
    """Two masses and a spring, no wall: a rigid-body motion (x and v: a Jordan chain of two),
    whose eigenvalues are 0 exactly, and omega^2 = k (1/m1 + 1/m2)."""
    m1, m2, k = 2.0, 5.0, 1.0e5
    net = netsim.Network("free").mass("a", m1, v0=1.0).mass("b", m2)
    net.spring("k", "a", "b", k)
    lin = netsim.linearize(net)
    w2 = k * (1 / m1 + 1 / m2)
    p = lin.characteristic_polynomial
    assert p[-1] == 0.0 and p[-2] == 0.0
    np.testing.assert_allclose(p[:3], [1.0, 0.0, w2], rtol=1e-12, atol=1e-12 * w2)
    zeros = [md for md in lin.modes if md.kind == "zero"]
    assert len(zeros) == 2
    assert zeros[0].shape == {"a": 1.0, "b": 1.0}  # the two move together
    (osc,) = [md for md in lin.modes if md.kind == "oscillatory"]
    assert osc.omega_n == pytest.approx(math.sqrt(w2), rel=1e-12)
    assert osc.shape["a"] == 1.0 and osc.shape["b"] == pytest.approx(-m1 / m2, rel=1e-12)


def test_floating_group_and_algebraic_nodes():
    """m -k1- j1 -c- j2 -k2- a -k3- wall, zero-mass joints: a Maxwell model whose spring is
    k1, k2 and k3 in series, so its polynomial is s (s^2 + (ks/c) s + ks/m); the algebraic
    node a sits where k2 and k3 balance (x_a = k2 x_j2 / (k2 + k3))."""
    m, k1, c, k2, k3 = 10.0, 1.0e4, 300.0, 5.0e3, 8.0e3
    net = netsim.Network("float").mass("m", m, v0=1.0).fixed("wall")
    for nd in ("j1", "j2", "a"):
        net.node(nd)
    net.spring("k1", "m", "j1", k1).damper("c", "j1", "j2", c)
    net.spring("k2", "j2", "a", k2).spring("k3", "a", "wall", k3)
    lin = netsim.linearize(net)
    ks = 1 / (1 / k1 + 1 / k2 + 1 / k3)
    w = math.sqrt(ks / m)
    want = np.array([1.0, ks / c, ks / m, 0.0])
    p = lin.characteristic_polynomial
    np.testing.assert_allclose(p / w ** np.arange(4), want / w ** np.arange(4), atol=1e-12)
    for md in lin.modes:
        if md.kind == "oscillatory":
            assert md.shape["a"] == pytest.approx(k2 / (k2 + k3) * md.shape["j2"], rel=1e-10)
    assert "j2.x-j1.x" in lin.states  # a member of the floating group: relative to its root


def test_rigid_link_follower_moves_with_its_master():
    net = netsim.Network("linked").mass("m1", 1.0, v0=2.0).mass("m2", 3.0, v0=2.0)
    net.fixed("wall").add("link", "rigid-link", "m1", "m2").spring("k", "m2", "wall", 400.0)
    lin = netsim.linearize(net)
    (md,) = lin.modes
    assert md.omega_n == pytest.approx(math.sqrt(400.0 / 4.0), rel=1e-12)
    assert md.shape["m1"] == md.shape["m2"] == 1.0
    np.testing.assert_array_equal(output(lin, "m1.a")[0], output(lin, "m2.a")[0])


# -- inputs --------------------------------------------------------------------------------------
def test_force_and_base_excitation_inputs_by_hand():
    """m x'' = -k (x - x_b) - c (v - v_b) + F: B and D written from it."""
    m, k, c = 2.0, 100.0, 4.0
    net = netsim.Network("base").mass("m", m, v0=1.0)
    net.node("b", prescribed={"velocity": lambda t: 0.5 * np.cos(t)})
    net.spring("k", "m", "b", k).damper("c", "m", "b", c).force("push", "m", 3.0)
    lin = netsim.linearize(net)
    assert lin.inputs == ["push.F", "b.x", "b.v", "b.a"]
    np.testing.assert_allclose(lin.u0, [3.0, 0.0, 0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(lin.A, [[0, 1], [-k / m, -c / m]], rtol=1e-14)
    np.testing.assert_allclose(lin.B, [[0, 0, 0, 0], [1 / m, k / m, c / m, 0]], rtol=1e-14)
    np.testing.assert_allclose(output(lin, "m.a")[1], [1 / m, k / m, c / m, 0], rtol=1e-14)
    for q, col in (("x", 1), ("v", 2), ("a", 3)):  # the driven node is its own input
        row_c, row_d = output(lin, f"b.{q}")
        assert not np.any(row_c) and np.array_equal(row_d, np.eye(4)[col])
    assert lin.exact


def test_force_input_response_matches_the_simulation():
    """A half-sine force on the second mass of a damped chain: solve_ivp of x' = A x + B u(t)
    (this test's own integration of netsim's matrices) against netsim simulate."""
    F0, T = 2.0e3, 0.05

    def force(t):
        return np.where((t >= 0) & (t <= T), F0 * np.sin(np.pi * np.clip(t, 0, T) / T), 0.0)

    net = netsim.Network("forced").fixed("wall").mass("m1", 5.0, v0=1.0).mass("m2", 2.0)
    net.spring("k1", "m1", "wall", 3.0e4).damper("c1", "m1", "wall", 40.0)
    net.spring("k2", "m2", "m1", 1.0e4).damper("c2", "m2", "m1", 20.0)
    net.force("push", "m2", force)
    lin = netsim.linearize(net)
    assert lin.inputs == ["push.F"]
    t = np.linspace(0.0, 0.2, 81)
    sol = scipy.integrate.solve_ivp(
        lambda tt, x: lin.A @ x + lin.B[:, 0] * float(force(np.array(tt))) + lin.e,
        (0.0, 0.2),
        lin.x0,
        t_eval=t,
        rtol=1e-11,
        atol=1e-13,
        max_step=T / 20,
    )
    res = netsim.simulate(net, 0.2, t_eval=t, method="LSODA", rtol=1e-10, atol=1e-12)
    Y = lin.C @ sol.y + lin.D @ force(t)[None, :] + lin.g[:, None]
    for name in ("m1.x", "m2.x", "m1.v", "m2.v", "m2.a"):
        ref = Y[lin.outputs.index(name)]
        assert np.max(np.abs(res[name] - ref)) <= 1e-6 * np.max(np.abs(ref)), name


# -- nonlinear networks and modes -----------------------------------------------------------------
def test_nonlinear_damper_is_linearized_about_the_initial_state():
    """f = c |v|^p: at v0 its slope is c p |v0|^(p-1), so s^2 + (c p v0^(p-1)/m) s + k/m."""
    m, c, p, v0, k = 1.0, 10.0, 2.0, 2.0, 100.0
    net = netsim.Network("pd").mass("m", m, v0=v0).fixed("wall")
    net.add("pd", "power-damper", "m", "wall", c=c, p=p).spring("k", "m", "wall", k)
    lin = netsim.linearize(net)
    assert not lin.exact
    assert any("power-damper" in note for note in lin.notes)
    np.testing.assert_allclose(
        lin.characteristic_polynomial, [1.0, c * p * v0 ** (p - 1) / m, k / m], rtol=1e-12
    )
    assert "linearized about the initial state" in lin.report()


def test_contact_in_its_initial_mode():
    lin = netsim.linearize(MODELS / "kelvin-contact.yaml")
    assert lin.element_modes == {"contact": "closed"}
    assert lin.exact and any("initial modes" in note for note in lin.notes)
    k, c, m = 344150.0, 2427.0, 873.0
    (md,) = lin.modes
    assert md.omega_n == pytest.approx(math.sqrt(k / m), rel=1e-12)
    assert md.zeta == pytest.approx(c / (2 * math.sqrt(k * m)), rel=1e-12)


# -- random linear networks -----------------------------------------------------------------------
@settings(max_examples=25, **PROFILE)
@given(spec=specs(mass=(1.0, 2000.0), spring=(1e3, 1e6), damper=(1.0, 1e4), max_masses=6))
def test_random_networks_flow_of_a_matches_the_independent_reference(spec):
    """Every free node's position and every mass's velocity, C expm(A t) x0 from netsim's
    A and C, against the test's own elimination and expm (random_networks.reference)."""
    try:
        lin = netsim.linearize(spec.network())
    except netsim.NetsimError:
        assume(False)
    times = np.linspace(0.0, 0.1, 11)
    ref = reference(spec, times)
    assert ref is not None, "netsim linearized a network whose balances are singular"
    X, V = ref[0], ref[1]
    Y = np.column_stack([lin.C @ (scipy.linalg.expm(lin.A * t) @ lin.x0) for t in times])
    Y += lin.g[:, None]
    scale = max(np.max(np.abs(X)), 1e-300)
    vscale = max(np.max(np.abs(V[: len(spec.masses)])), 1e-300)
    for i, name in enumerate(spec.names()):
        assert np.max(np.abs(Y[lin.outputs.index(f"{name}.x")] - X[i])) <= 1e-8 * scale, name
        if i < len(spec.masses):
            got = Y[lin.outputs.index(f"{name}.v")]
            assert np.max(np.abs(got - V[i])) <= 1e-8 * vscale, name
    # no affine term (nothing is preloaded): zero up to the round-off of A's largest entries
    assert np.max(np.abs(lin.e)) <= 1e-14 * np.max(np.abs(lin.A))
    # the polynomial's roots are A's eigenvalues (a monic polynomial of the right degree)
    assert len(lin.characteristic_polynomial) == len(lin.states) + 1


# -- refusals -------------------------------------------------------------------------------------
def test_internal_states_are_refused():
    net = netsim.Network("bw").mass("m", 1.0, v0=2.0).fixed("wall")
    net.add("bw", "bouc-wen", "m", "wall", F_y=100.0, d_y=0.01)
    with pytest.raises(netsim.LinearizationError, match="internal states"):
        netsim.linearize(net)


def test_force_on_a_damped_zero_mass_node_is_refused():
    """Its acceleration would follow dF/dt, which is not an input."""
    net = netsim.Network("fz").mass("m", 1.0, v0=1.0).node("j").fixed("wall")
    net.damper("d", "m", "j", 10.0).spring("s", "j", "wall", 100.0).force("F", "j", 1.0)
    with pytest.raises(netsim.LinearizationError, match="node 'j'.*'F.F'"):
        netsim.linearize(net)


def test_not_a_network_is_refused():
    with pytest.raises(netsim.NetsimError, match="cannot linearize a int"):
        netsim.linearize(3)


# -- command line ---------------------------------------------------------------------------------
def test_cli_text_report(capsys):
    assert main(["linearize", str(MODELS / "maxwell.yaml")]) == 0
    out = capsys.readouterr().out
    assert "states x: car.x [m], car.v [m/s], joint.x [m]" in out
    assert "det(sI - A) = s^3 + 29.58 s^2 + 662.281 s" in out
    assert "omega_n [rad/s]" in out and "zeta" in out and "shape: car 1" in out
    assert "exact" in out


def test_cli_json_keys_and_values(capsys):
    assert main(["linearize", str(MODELS / "spring-mass.yaml"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("states", "inputs", "outputs", "A", "B", "C", "D", "eigenvalues", "modes"):
        assert key in data, key
    assert data["characteristic_polynomial"] == pytest.approx([1.0, 0.0, 313878.0 / 873.0])
    assert data["states"] == ["car.x", "car.v"] and data["inputs"] == []
    assert data["B"] == [[], []] and len(data["D"]) == 6
    assert sorted(e["imag"] for e in data["eigenvalues"]) == pytest.approx(
        [-math.sqrt(313878.0 / 873.0), math.sqrt(313878.0 / 873.0)], rel=1e-12
    )
    (mode,) = data["modes"]
    assert mode["omega_n"] == pytest.approx(math.sqrt(313878.0 / 873.0), rel=1e-12)
    assert mode["zeta"] == 0.0 and mode["shape"] == {"car": 1.0, "pole": 0.0}
    assert set(mode) >= {"omega_n", "f", "zeta", "shape"}


def test_cli_set_overrides_a_parameter(capsys):
    assert main(["linearize", str(MODELS / "maxwell.yaml"), "--set", "m=1000 kg", "--json"]) == 0
    p = json.loads(capsys.readouterr().out)["characteristic_polynomial"]
    assert p[2] == pytest.approx(K_PAPER / 1000.0, rel=1e-12)


def _run_cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "netsim.cli", "linearize", *args],
        capture_output=True,
        text=True,
        env=env,
    )


def test_cli_missing_file_one_line_exit_2(tmp_path):
    proc = _run_cli(str(tmp_path / "none.yaml"))
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("netsim: error: ")
    assert "none.yaml" in proc.stderr and "Traceback" not in proc.stderr


def test_cli_internal_states_refused_with_file_line(tmp_path, capsys):
    model = tmp_path / "bw.yaml"
    model.write_text(
        "name: bw\n"
        "nodes:\n"
        "  car: {mass: 1 kg, v0: 1 m/s}\n"
        "  wall: {fixed: true}\n"
        "elements:\n"
        "  hyst: {type: bouc-wen, from: car, to: wall, F_y: 100 N, d_y: 1 cm}\n"
        "simulate: {t_end: 1 s}\n"
    )
    assert main(["linearize", str(model)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert f"{model}:6 elements.hyst: element 'hyst' (bouc-wen) has internal states" in err


def test_cli_unreducible_refused_with_file_line(tmp_path, capsys):
    """The reducer's refusal, located at the first node it names."""
    model = tmp_path / "loose.yaml"
    model.write_text(
        "name: loose\n"
        "nodes:\n"
        "  car: {mass: 1 kg, v0: 1 m/s}\n"
        "  j1: {}\n"
        "  j2: {}\n"
        "  wall: {fixed: true}\n"
        "elements:\n"
        "  k: {type: spring, from: car, to: wall, k: 1 N/m}\n"
        "  s: {type: spring, from: j1, to: j2, k: 1 N/m}\n"
        "simulate: {t_end: 1 s}\n"
    )
    assert main(["linearize", str(model)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert err.startswith(f"netsim: error: {model}:4 nodes.j1: nodes 'j1', 'j2' form a subnetwork")


def test_cli_force_on_zero_mass_node_refused_with_file_line(tmp_path, capsys):
    model = tmp_path / "push.yaml"
    model.write_text(
        "name: push\n"
        "nodes:\n"
        "  car: {mass: 1 kg, v0: 1 m/s}\n"
        "  joint: {}\n"
        "  wall: {fixed: true}\n"
        "elements:\n"
        "  d: {type: damper, from: car, to: joint, c: 10 N*s/m}\n"
        "  s: {type: spring, from: joint, to: wall, k: 100 N/m}\n"
        "  push: {type: force, node: joint, F: 1 N}\n"
        "simulate: {t_end: 1 s}\n"
    )
    assert main(["linearize", str(model), "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert f"{model}:4 nodes.joint: the acceleration of zero-mass node 'joint'" in err
