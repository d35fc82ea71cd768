"""The elasto-plastic spring: yield as a mode, against closed forms on every method."""

import numpy as np
import pytest

import netsim

K, FY, M, V = 5e5, 1.2e5, 873.0, 9.86


def closed_form():
    """Elastic until k x = F_y, then constant force F_y to rest, then elastic rebound."""
    w = np.sqrt(K / M)
    t1 = np.arcsin(FY * w / (K * V)) / w
    v1 = V * np.cos(w * t1)
    t_m = t1 + v1 * M / FY
    C = FY / K + v1**2 * M / (2 * FY)
    rebound = -FY / np.sqrt(K * M)  # the elastic energy F_y^2 / 2k comes back as kinetic
    return C, t_m, rebound, t1


# Yield is a mode with exact switching times: the exact path (auto) and every time-stepper,
# the implicit BDF and Radau included, integrate smooth segments between the switches.
@pytest.mark.parametrize("method", ["auto", "DOP853", "BDF", "Radau", "LSODA"])
def test_elastoplastic_crush_and_rebound(method):
    net = (
        netsim.Network()
        .mass("car", M, v0=V)
        .fixed("pole")
        .add("s", "elastoplastic-spring", "car", "pole", k=K, F_y=FY)
    )
    res = netsim.simulate(net, 0.3, dt=1e-4, method=method)
    C, t_m, v_r, t_y = closed_form()
    assert res.info["method"] == ("exact" if method == "auto" else method)
    tr = res.transitions
    assert [(x.old, x.new) for x in tr] == [("elastic", "yielding+"), ("yielding+", "elastic")]
    assert tr[0].time == pytest.approx(t_y, rel=1e-12 if method == "auto" else 1e-7)
    assert tr[1].time == pytest.approx(t_m, rel=1e-12 if method == "auto" else 1e-7)
    # the permanent set: the crush less the elastic part F_y / k
    tight = 1e-9 if method == "auto" else 1e-7
    assert res["s.permanent_set"][-1] == pytest.approx(C - FY / K, rel=tight)
    C_sim, t_sim = res.max_crush("car")
    assert C_sim == pytest.approx(C, rel=1e-6)
    assert t_sim == pytest.approx(t_m, rel=1e-6)
    assert res.rebound("car")[0] == pytest.approx(v_r, rel=1e-6)
    assert np.max(np.abs(res["s.f"])) <= FY * (1 + 1e-12)
    # what the car loses is dissipated by yielding, except the elastic energy it gets back
    e = res.energy
    assert e["dissipated"][-1] == pytest.approx(0.5 * M * V**2 - 0.5 * M * v_r**2, rel=1e-6)
    assert res.energy_balance_error < 1e-6


def test_elastoplastic_behind_a_zero_mass_joint():
    """Newton on a nonlinear zero-mass balance with an internal state: the energy closes."""
    net = (
        netsim.Network()
        .mass("car", M, v0=V)
        .node("joint")
        .fixed("pole")
        .damper("c", "car", "joint", 4e4)
        .add("s", "elastoplastic-spring", "joint", "pole", k=K, F_y=FY)
    )
    res = netsim.simulate(net, 0.3, dt=1e-4)
    assert res.info["method"] == "exact"  # auto: every mode is linear
    assert res.energy_balance_error < 1e-6
    # the joint's balance: damper force equals spring force at every instant
    assert np.max(np.abs(res["c.f"] - res["s.f"])) < 1e-6 * FY
    assert res.max_crush("car")[0] > FY / K  # it yielded
