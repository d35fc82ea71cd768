"""Invariants and a second method: the energy balance and the matrix exponential."""

import numpy as np
import pytest
import scipy.linalg
from paper_networks import stiff_network

import netsim


def two_mass_network(force=lambda t: -2000.0 * np.sin(40 * t)) -> netsim.Network:
    """Fore-frame and aft-frame masses, a Maxwell branch, a Kelvin link, springs in series,
    dampers in series around a zero-mass node, and an external force (default: varying)."""
    return (
        netsim.Network("energy")
        .mass("aft", 700.0, v0=10.0)
        .mass("fore", 173.0, v0=10.0)
        .node("joint")
        .node("mid")
        .node("dd")
        .fixed("pole")
        .spring("link_k", "aft", "fore", 2.0e6)
        .damper("link_c", "aft", "fore", 4.0e3)
        .damper("crush_c", "fore", "joint", 2.0e4)
        .spring("crush_k", "joint", "pole", 5.0e5)
        .spring("s1", "fore", "mid", 3.0e5)
        .spring("s2", "mid", "pole", 4.0e5)
        .damper("d1", "aft", "dd", 1.5e3)
        .damper("d2", "dd", "pole", 2.5e3)
        .force("brake", "aft", force)
    )


def test_energy_balance_several_masses_and_zero_mass_nodes():
    res = netsim.simulate(two_mass_network(), 0.3, dt=1e-4)
    e = res.energy
    assert res.energy_balance_error < 1e-6
    assert e["dissipated"][-1] > 0.1 * e["kinetic"][0]  # the dampers did real work
    assert abs(e["source_work"][-1]) > 1.0  # the source did too
    # dissipation is monotone, and the kinetic energy at t=0 is what the masses carry
    assert np.all(np.diff(e["dissipated"]) >= -1e-9)
    assert e["kinetic"][0] == pytest.approx(0.5 * 873.0 * 10.0**2)


def test_energy_balance_catches_a_wrong_law():
    """A damper that dissipates less than its law says must break the balance."""
    from netsim.elements.linear import Damper

    class LeakyDamper(Damper):
        type_name = "leaky-damper-test"

        def dissipated_power(self, x, v, z, t):
            return 0.9 * super().dissipated_power(x, v, z, t)

    net = (
        netsim.Network()
        .mass("car", 873.0, v0=9.86)
        .node("j")
        .fixed("pole")
        .add("c", LeakyDamper, "car", "j", c=2e4)
        .spring("k", "j", "pole", 5e5)
    )
    # the exact path and its Radau fallback both see the 10 % leak, so no result is returned
    with pytest.raises(netsim.AccuracyError, match="energy balance error 1.0"):
        netsim.simulate(net, 0.3)
    with pytest.raises(netsim.AccuracyError, match="try --method Radau"):
        netsim.simulate(net, 0.3, method="LSODA")


def state_space(masses, links, v0):
    """Hand-written M, C, K of a chain (independent of netsim's assembler)."""
    n = len(masses)
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    for i, j, k, c in links:  # j = None: to the fixed pole
        for mat, val in ((K, k), (C, c)):
            mat[i, i] += val
            if j is not None:
                mat[j, j] += val
                mat[i, j] -= val
                mat[j, i] -= val
    Minv = np.diag(1 / np.asarray(masses))
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    return A, np.concatenate([np.zeros(n), v0])


@pytest.mark.parametrize("method", ["auto", "Radau", "BDF", "DOP853"])
def test_linear_chain_matches_matrix_exponential(method):
    masses = [700.0, 120.0, 53.0]
    links = [(0, 1, 8e5, 3e3), (1, 2, 4e5, 1e3), (2, None, 6e5, 5e3)]
    net = netsim.Network("chain").fixed("pole")
    for i, m in enumerate(masses):
        net.mass(f"m{i}", m, v0=10.0)
    for i, j, k, c in links:
        b = "pole" if j is None else f"m{j}"
        net.spring(f"k{i}", f"m{i}", b, k).damper(f"c{i}", f"m{i}", b, c)
    A, y0 = state_space(masses, links, np.full(3, 10.0))
    res = netsim.simulate(net, 0.2, dt=1e-3, method=method, rtol=1e-10, atol=1e-13)
    worst = 0.0
    for k, t in enumerate(res.t):
        y = scipy.linalg.expm(A * t) @ y0
        worst = max(worst, max(abs(res[f"m{i}.x"][k] - y[i]) for i in range(3)))
    scale = max(np.max(np.abs(res[f"m{i}.x"])) for i in range(3))
    assert worst / scale < 1e-6


def test_stiff_network_needs_no_method_choice():
    """A 1 g mass between 1e6 N/m springs next to an 873 kg car: the default copes."""
    net = stiff_network()
    res = netsim.simulate(net, 0.3, dt=1e-3)
    assert res.info["method"] == "exact"  # linear: its 7 kHz mode costs the exact flow nothing
    # Nearly two 1e6 springs in series: the car sees 5e5 N/m.
    from netsim import closed_forms as cf

    C, t_m = cf.spring_mass_max_crush(5e5, 873.0, 9.86)
    c_sim, t_sim = res.max_crush("car")
    assert c_sim == pytest.approx(C, rel=1e-5)
    assert t_sim == pytest.approx(t_m, rel=1e-5)
    assert res.energy_balance_error < 1e-6


def test_stiff_network_time_stepper_agrees_with_exact():
    """The same stiff network, shorter run, through solve_ivp's DOP853: both methods agree."""
    net = stiff_network()
    ex = netsim.simulate(net, 0.01, dt=1e-4, method="exact")
    ts = netsim.simulate(net, 0.01, dt=1e-4, method="DOP853", rtol=1e-10, atol=1e-13)
    assert np.max(np.abs(ex["tiny.x"] - ts["tiny.x"])) < 1e-7 * np.max(np.abs(ex["tiny.x"]))
    assert np.max(np.abs(ex["car.v"] - ts["car.v"])) < 1e-8


def test_exact_energy_quadratures_with_constant_source():
    """Van Loan's integrals of the dissipated and source power close the energy balance."""
    net = two_mass_network(force=3000.0)  # a constant force keeps it time-invariant
    ex = netsim.simulate(net, 0.3, dt=1e-3, method="exact")
    ts = netsim.simulate(net, 0.3, dt=1e-3, method="Radau", rtol=1e-10, atol=1e-13)
    assert ex.energy_balance_error < 1e-10
    for key in ("dissipated", "source_work"):
        assert np.allclose(
            ex.energy[key], ts.energy[key], rtol=1e-6, atol=1e-6 * ex.energy["kinetic"][0]
        )
    assert ex.max_crush("fore") == pytest.approx(ts.max_crush("fore"), rel=1e-7)


def test_large_chain_assembles_sparse():
    """100,000 elements: assembly and reduction stay sparse (a dense n x n would need 80 GB)."""
    n = 50_000
    net = netsim.Network("big").fixed("n0")
    for i in range(1, n + 1):
        net.mass(f"n{i}", 1.0, v0=1.0)
        net.spring(f"k{i}", f"n{i}", f"n{i - 1}", 1e4).damper(f"c{i}", f"n{i}", f"n{i - 1}", 1.0)
    ode = netsim.reduce(netsim.assemble(net))
    assert len(ode.dae.groups[0]) + len(ode.dae.groups[1]) == 2 * n
    J = ode.jac(0.0, ode.y0)
    assert J.nnz < 10 * len(ode.y0)
    dy = ode.rhs(0.0, ode.y0)
    assert np.all(np.isfinite(dy))
