"""The paper's printed numbers, reproduced by netsim's closed forms and by simulation.

Where netsim's exact value differs from the paper's rounding, or a printed value contradicts
the paper's own formulas, the assertion is on netsim's value and the comment says why.
"""

import pytest
from paper_networks import kelvin, maxwell, spring_mass

import netsim
from netsim import closed_forms as cf

M = 873.0


def simulated_crush(net: netsim.Network, t_end: float) -> tuple[float, float]:
    return netsim.simulate(net, t_end).max_crush("car")


def test_raw_data_kelvin_section3_table1():
    k = cf.kelvin_stiffness(2.9375, M)
    c = cf.kelvin_damping(2.9375, 0.1, M)
    assert round(k) == 297392  # paper: 297392 N/m
    assert round(c) == 3223  # paper: 3223 N s/m
    C, t_m = simulated_crush(kelvin(k, c, M, 10.8), 0.3)  # raw data: V0 = 10.8 m/s
    assert (C, t_m) == pytest.approx(cf.kelvin_max_crush(k, c, M, 10.8), rel=1e-7)
    assert round(C * 100) == 50  # Table 1: 50 cm
    assert round(t_m * 1000) == 80  # Table 1: 80 ms


def test_filtered_data_kelvin_section51_table2():
    k, c = 344150.0, 2427.0
    assert cf.kelvin_zeta(k, c, M) == pytest.approx(0.0700, abs=1e-4)  # the zeta = 0.07 case
    assert k / (4 * 3.14159265358979**2 * M) == pytest.approx(3.16**2, rel=1e-3)  # f = 3.16 Hz
    C, t_m = simulated_crush(kelvin(k, c, M, 9.86), 0.3)
    assert (C, t_m) == pytest.approx(cf.kelvin_max_crush(k, c, M, 9.86), rel=1e-7)
    assert round(t_m * 1000) == 76  # Table 2: 76 ms
    # Table 2 prints 43 cm, but the paper's own k, c and V0 = 9.86 m/s give 44.7 cm.
    assert C == pytest.approx(0.44696, abs=1e-5)


def test_spring_mass_section52_table3():
    k = cf.spring_mass_stiffness(0.52, 9.86, M)
    assert round(k) == 313878  # paper: 313878 N/m (Eq. 7)
    C, t_m = simulated_crush(spring_mass(k, M, 9.86), 0.3)
    assert C == pytest.approx(0.52, rel=1e-7)  # Table 3: 52 cm
    assert t_m == pytest.approx(cf.spring_mass_max_crush(k, M, 9.86)[1], rel=1e-7)
    assert round(t_m * 1000) == 83  # paper: 0.083 s
    assert round(cf.transition_damping(k, M)) == 8277  # section 6: c* = 8277 N s/m


def test_maxwell_transition_damping_section71():
    k, c_star = cf.maxwell_transition_from_omega(37.52, M)
    # Paper: k = 1228966 N/m; it prints "37.24^2 * 873" but 37.24^2 * 873 = 1210692, so the
    # printed 37.24 is a typo for the omega = 37.52 rad/s it states just before.
    assert int(k) == 1228966
    assert round(c_star) == 16377  # paper: 16377 N s/m
    # Paper: omega = 37.52 rad/s from C = 0.52 m and V = 9.86 m/s.  Eq. (18) tends to 2V/omega,
    # so omega = 2 * 9.86 / 0.52 = 37.92 rad/s; 37.52 gives a final crush of 52.6 cm, not 52.
    assert cf.maxwell_transition_omega(0.52, 9.86) == pytest.approx(37.923, abs=1e-3)
    res = netsim.simulate(maxwell(k, c_star, M, 9.86), 0.6, dt=1e-3)
    exact = cf.maxwell_response(res.t, k, c_star, M, 9.86).x
    assert abs(res["car.x"] - exact).max() < 1e-6 * 0.52
    assert res.events["crush_peak:car"].size == 0  # no rebound at c = c*
    # "approximately t_m = 0.2 s": by 0.2 s the crush is within 0.3 % of its asymptote
    x_02 = float(cf.maxwell_response(0.2, k, c_star, M, 9.86).x)
    assert x_02 / cf.maxwell_final_crush(9.86, M, c_star) == pytest.approx(0.9974, abs=1e-4)
    assert round(res["car.x"][-1] * 100) == 53  # 2 * 9.86 / 37.52 = 0.5256 m


def test_complete_maxwell_section72():
    k, c = cf.maxwell_from_roots(-14.79, 21.06, M)
    assert round(c) == 19546  # paper: 19546 N s/m
    # Paper: k = 578171 N/m, which is -2a times the *rounded* c (29.58 * 19546 = 578171);
    # -2a times the exact c = 19545.63 N s/m gives 578160 N/m.
    assert round(k) == 578160
    C, t_m = simulated_crush(maxwell(k, c, M, 9.86), 0.3)
    assert (C, t_m) == pytest.approx(cf.maxwell_max_crush(k, c, M, 9.86), rel=1e-7)
    assert round(C * 100) == 52  # paper: 52 cm
    assert round(t_m * 1000) == 104  # paper: 104 ms
    # Section 8 calls this "about 27 % of divergence": that is (104 - 76) / 104, relative to
    # the model; relative to the test's 76 ms the model is 36 % late.
    assert (t_m - 0.076) / t_m == pytest.approx(0.27, abs=0.01)
    assert (t_m - 0.076) / 0.076 == pytest.approx(0.36, abs=0.01)
