"""Identification formulas against the paper and against networks with known parameters."""

import numpy as np
import pytest
from paper_networks import kelvin, maxwell

import netsim
from netsim import closed_forms as cf
from netsim import identify

M, V = 873.0, 9.86


def test_spring_mass_and_transition_against_the_paper():
    assert identify.spring_mass(0.52, V, M)["k"] == pytest.approx(313878.37, abs=0.01)
    tr = identify.maxwell_transition(0.52, V, M)
    assert tr["omega"] == pytest.approx(37.923, abs=1e-3)
    assert tr["c"] == pytest.approx(np.sqrt(tr["k"] * M) / 2)


def test_kelvin_from_frequency_against_the_paper():
    p = identify.kelvin_from_frequency(2.9375, 0.1, M)
    assert round(p["k"]) == 297392 and round(p["c"]) == 3223


@pytest.mark.parametrize("zeta", [0.05, 0.2, 0.6, 1.5])
def test_kelvin_from_crush_recovers_a_simulated_network(zeta):
    k = 3.2e5
    c = 2 * zeta * np.sqrt(k * M)
    C, t_m = netsim.simulate(kelvin(k, c, M, V), 0.5).max_crush("car")
    p = identify.kelvin_from_crush(C, t_m, V, M)
    assert p["k"] == pytest.approx(k, rel=1e-6)
    assert p["c"] == pytest.approx(c, rel=1e-6)


def test_kelvin_refuses_the_pole_test():
    with pytest.raises(identify.IdentificationError, match="no Kelvin model exceeds 2/pi"):
        identify.kelvin_from_crush(0.52, 0.076, V, M)


def test_zeta_from_restitution_matches_a_simulated_kelvin():
    k, zeta = 3.2e5, 0.15
    c = 2 * zeta * np.sqrt(k * M)
    res = netsim.simulate(kelvin(k, c, M, V), 0.5)
    # The Kelvin model's velocity after half a damped period is -V e
    wd = np.sqrt(k / M) * np.sqrt(1 - zeta**2)
    t_half = np.pi / wd
    v_half = float(cf.kelvin_response(t_half, k, c, M, V).v)
    e = -v_half / V
    assert identify.zeta_from_restitution(e) == pytest.approx(zeta, rel=1e-9)
    assert res.energy_balance_error < 1e-9
    with pytest.raises(identify.IdentificationError):
        identify.zeta_from_restitution(1.5)


def test_maxwell_fit_of_eq19_recovers_k_and_c():
    k, c = 578171.0, 19546.0
    res = netsim.simulate(maxwell(k, c, M, V), 0.2, dt=1e-4)
    p = identify.maxwell_fit(res.t, res["car.x"], V, M)
    assert p["k"] == pytest.approx(k, rel=1e-6)
    assert p["c"] == pytest.approx(c, rel=1e-6)
