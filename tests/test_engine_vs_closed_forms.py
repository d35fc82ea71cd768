"""Assembled-and-solved networks against the paper's closed forms (never the forms themselves).

Each case runs with the default method (the exact matrix exponential for these linear networks)
and with solve_ivp time-steppers at the default tolerances.
"""

import numpy as np
import pytest
from paper_networks import kelvin, maxwell, spring_mass

import netsim
from netsim import closed_forms as cf

M, V = 873.0, 9.86  # the paper's Ford Fiesta at 35 km/h
K_SM = cf.spring_mass_stiffness(0.52, V, M)
TOL = 1e-6  # of the maximum crush


def max_rel_error(res: netsim.Results, exact: np.ndarray, crush: float) -> float:
    return float(np.max(np.abs(res["car.x"] - exact)) / crush)


@pytest.mark.parametrize("method", ["auto", "LSODA", "DOP853"])
@pytest.mark.parametrize("k,m,v", [(K_SM, M, V), (100.0, 5.0, 10.0)])
def test_spring_mass(k, m, v, method):
    C, t_m = cf.spring_mass_max_crush(k, m, v)
    res = netsim.simulate(spring_mass(k, m, v), 3 * t_m, dt=t_m / 500, method=method)
    assert max_rel_error(res, cf.spring_mass_response(res.t, k, m, v).x, C) < TOL
    C_sim, t_sim = res.max_crush("car")
    assert C_sim == pytest.approx(C, rel=TOL)
    assert t_sim == pytest.approx(t_m, rel=TOL)
    assert np.max(np.abs(res["car.a"] - cf.spring_mass_response(res.t, k, m, v).a)) < TOL * v**2 / C


@pytest.mark.parametrize("method", ["auto", "LSODA", "Radau"])
@pytest.mark.parametrize("zeta", [0.07, 0.1, 1.0, 2.0])
@pytest.mark.parametrize("k,m,v", [(344150.0, M, V), (100.0, 5.0, 10.0)])
def test_kelvin(zeta, k, m, v, method):
    c = 2 * zeta * np.sqrt(k * m)
    C, t_m = cf.kelvin_max_crush(k, c, m, v)
    res = netsim.simulate(kelvin(k, c, m, v), 3 * t_m, dt=t_m / 500, method=method)
    assert max_rel_error(res, cf.kelvin_response(res.t, k, c, m, v).x, C) < TOL
    C_sim, t_sim = res.max_crush("car")
    assert C_sim == pytest.approx(C, rel=TOL)
    assert t_sim == pytest.approx(t_m, rel=1e-5)


def maxwell_cases():
    k, c = cf.maxwell_from_roots(-14.79, 21.06, M)  # section 7.2
    c_star = cf.transition_damping(k, M)
    yield "paper-7.2 (Delta<0)", k, c, M, V
    yield "transition (Delta=0)", k, c_star, M, V
    yield "over (Delta>0)", k, 0.5 * c_star, M, V
    yield "fig14 (Delta<0)", 100.0, 15.0, 5.0, 10.0
    yield "fig14 transition", 100.0, cf.transition_damping(100.0, 5.0), 5.0, 10.0
    yield "fig14 over", 100.0, 5.0, 5.0, 10.0


@pytest.mark.parametrize("method", ["auto", "LSODA", "Radau"])
@pytest.mark.parametrize("label,k,c,m,v", list(maxwell_cases()))
def test_maxwell(label, k, c, m, v, method):
    C, t_m = cf.maxwell_max_crush(k, c, m, v)
    if not np.isfinite(t_m):
        # No finite maximum: run over three times the time to reach 99 % of the final crush.
        t99 = next(
            t
            for t in np.linspace(0, 100, 200001)[1:]
            if cf.maxwell_response(t, k, c, m, v).x > 0.99 * C
        )
        t_m = t99
    res = netsim.simulate(maxwell(k, c, m, v), 3 * t_m, dt=t_m / 500, method=method)
    exact = cf.maxwell_response(res.t, k, c, m, v)
    assert max_rel_error(res, exact.x, C) < TOL, label
    assert np.max(np.abs(res["car.v"] - exact.v)) < TOL * v
    if "Delta<0" in label:
        C_sim, t_sim = res.max_crush("car")
        assert C_sim == pytest.approx(C, rel=TOL)
        assert t_sim == pytest.approx(t_m, rel=1e-5)
    else:
        assert res.events["crush_peak:car"].size == 0  # it never rebounds
        assert res["car.x"][-1] == pytest.approx(cf.maxwell_final_crush(v, m, c), rel=0.02)


def test_maxwell_reduces_to_third_order_system_of_eq13():
    """Nobody wrote Eq. (13): the reducer finds three states (car x, v; joint x)."""
    k, c = cf.maxwell_from_roots(-14.79, 21.06, M)
    ode = netsim.reduce(netsim.assemble(maxwell(k, c, M, V)))
    assert ode.n_motion == 3
    assert [ode.dae.node_names[i] for i in ode.roles.first_order] == ["joint"]
    # The state matrix's eigenvalues are the roots of Eq. (14): s (s^2 + k/c s + k/m).
    A = ode.jac(0.0, ode.y0).toarray()[:3, :3]
    eig = np.sort_complex(np.linalg.eigvals(A))
    expected = np.sort_complex(np.roots([1, k / c, k / M, 0]))
    assert np.allclose(eig, expected, rtol=1e-9, atol=1e-9)


def test_fig14_maxwell_peaks_later_than_kelvin():
    k, c, m, v = 100.0, 15.0, 5.0, 10.0
    rk = netsim.simulate(kelvin(k, c, m, v), 3.0, dt=1e-3)
    rm = netsim.simulate(maxwell(k, c, m, v), 3.0, dt=1e-3)
    (_, tk), (_, tm) = rk.max_crush("car"), rm.max_crush("car")
    assert tm > tk
    assert tk == pytest.approx(cf.kelvin_max_crush(k, c, m, v)[1], rel=1e-6)
    assert tm == pytest.approx(cf.maxwell_max_crush(k, c, m, v)[1], rel=1e-6)


def test_algebraic_node_between_two_springs_is_one_spring():
    k1, k2 = 5e5, 8e5
    net = (
        netsim.Network()
        .mass("car", M, v0=V)
        .node("mid")
        .fixed("pole")
        .spring("k1", "car", "mid", k1)
        .spring("k2", "mid", "pole", k2)
    )
    ode = netsim.reduce(netsim.assemble(net))
    assert [ode.dae.node_names[i] for i in ode.roles.algebraic] == ["mid"]
    keq = k1 * k2 / (k1 + k2)
    C, t_m = cf.spring_mass_max_crush(keq, M, V)
    res = netsim.simulate(ode, 3 * t_m, dt=t_m / 300)
    exact = cf.spring_mass_response(res.t, keq, M, V)
    assert max_rel_error(res, exact.x, C) < TOL
    # the middle node sits where the force balance puts it, and moves with that velocity
    assert np.max(np.abs(res["mid.x"] - keq / k2 * exact.x)) < TOL * C
    assert np.max(np.abs(res["mid.v"] - keq / k2 * exact.v)) < 1e-5 * V


def test_two_dampers_in_series_are_first_order():
    c1, c2 = 2e4, 3e4
    net = (
        netsim.Network()
        .mass("car", M, v0=V)
        .node("mid")
        .fixed("pole")
        .damper("c1", "car", "mid", c1)
        .damper("c2", "mid", "pole", c2)
    )
    ode = netsim.reduce(netsim.assemble(net))
    assert [ode.dae.node_names[i] for i in ode.roles.first_order] == ["mid"]
    ceq = c1 * c2 / (c1 + c2)
    res = netsim.simulate(ode, 0.3, dt=1e-3)
    exact = V * M / ceq * (1 - np.exp(-ceq * res.t / M))
    assert np.max(np.abs(res["car.x"] - exact)) < TOL * V * M / ceq
    assert np.max(np.abs(res["mid.v"] - c1 / (c1 + c2) * res["car.v"])) < 1e-6 * V


def test_inerter_adds_inertia():
    k, m, b = 1e5, 500.0, 300.0
    net = (
        netsim.Network()
        .mass("car", m, v0=V)
        .fixed("pole")
        .spring("k", "car", "pole", k)
        .inerter("b", "car", "pole", b)
    )
    C, t_m = cf.spring_mass_max_crush(k, m + b, V)
    res = netsim.simulate(net, 3 * t_m, dt=t_m / 300)
    assert max_rel_error(res, cf.spring_mass_response(res.t, k, m + b, V).x, C) < TOL
    assert np.allclose(res["b.f"], b * res["car.a"], rtol=1e-9, atol=1e-9)


def test_modes_of_the_spring_mass_network():
    from netsim.linear import modes

    ode = netsim.reduce(netsim.assemble(spring_mass(K_SM, M, V)))
    eig, _ = modes(ode)
    assert np.allclose(np.sort(eig.imag), [-np.sqrt(K_SM / M), np.sqrt(K_SM / M)], rtol=1e-12)
    assert np.allclose(eig.real, 0, atol=1e-9)
