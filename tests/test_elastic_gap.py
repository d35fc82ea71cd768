"""The elastic-gap element (Modelica's ElastoGap): closed forms, an independent solve, energy."""

import re
import textwrap

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import netsim
from netsim.cli import main

M, K, V0 = 1000.0, 1e6, 10.0
W = np.sqrt(K / M)
RTOL, ATOL = 1e-11, 1e-13


def gap_network(c: float = 0.0, gap: float = 0.0) -> netsim.Network:
    """A car at x = 0 moving at V0 toward a wall through an elastic gap."""
    return (
        netsim.Network()
        .mass("car", M, v0=V0)
        .fixed("wall")
        .add("contact", "elastic-gap", "car", "wall", k=K, c=c, gap=gap)
    )


def events(gap: float) -> list[netsim.Event]:
    """Touch-down and lift-off: where the penetration x_car - gap rises / falls through 0."""

    def penetration(t, s):
        return s["car.x"] - gap

    return [
        netsim.Event("touch", penetration, direction=1.0),
        netsim.Event("lift", penetration, direction=-1.0),
    ]


def run(c=0.0, gap=0.0, t_end=0.2, method="auto"):
    ev = events(gap) if gap else events(gap)[1:]
    return netsim.simulate(
        gap_network(c, gap), t_end, dt=1e-4, method=method, rtol=RTOL, atol=ATOL, events=ev
    )


@pytest.mark.parametrize("method", ["auto", "DOP853", "Radau"])
def test_undamped_gap_separates_at_half_a_period_with_the_speed_reversed(method):
    """c = 0: x = V0/w sin(w t) while in contact; the penetration falls to zero at t = pi/w,
    with velocity -V0, and the car then coasts: x = -V0 (t - pi/w)."""
    res = run(method=method)
    t_sep = np.pi / W
    (lift,) = res.events["lift"]
    assert lift == pytest.approx(t_sep, rel=1e-10)
    contact = res.t < t_sep
    x_exact = np.where(contact, V0 / W * np.sin(W * res.t), -V0 * (res.t - t_sep))
    v_exact = np.where(contact, V0 * np.cos(W * res.t), -V0)
    assert np.max(np.abs(res["car.x"] - x_exact)) < 1e-9 * V0 / W
    assert np.max(np.abs(res["car.v"] - v_exact)) < 1e-9 * V0
    after = res.t > t_sep
    assert np.all(res["contact.f"][after] == 0.0)  # separated: exactly no force
    assert res["car.v"][-1] == pytest.approx(-V0, rel=1e-9)
    assert res.energy["dissipated"][-1] == 0.0


def reference(c: float, gap: float, t: np.ndarray):
    """The same law written out and solved by solve_ivp (DOP853, tight), independent of
    netsim's assembly and reduction: m x'' = -f(x - gap, v)."""

    def force(x, v):
        f_c = K * max(x - gap, 0.0)
        return f_c + min(max(c * v, -f_c), f_c)

    def rhs(_, y):
        return [y[1], -force(y[0], y[1]) / M]

    def lift(_, y):
        return y[0] - gap

    lift.direction = -1.0
    sol = solve_ivp(
        rhs,
        (0, t[-1]),
        [0.0, V0],
        method="DOP853",
        t_eval=t,
        rtol=1e-13,
        atol=1e-15,
        events=lift,
        dense_output=True,
    )
    f = np.array([force(x, v) for x, v in sol.y.T])
    return sol.y[0], sol.y[1], f, sol.t_events[0]


@pytest.mark.parametrize("method", ["auto", "Radau"])
def test_damped_gap_against_an_independent_solve(method):
    """c > 0 large enough that the clip acts at both ends of the contact: at touch-down the
    damping force is cut to the spring force (f = 2 k p), at lift-off the contact stops
    pushing (f = 0) before the penetration is back to zero."""
    c = 0.6 * 2 * np.sqrt(K * M)  # 60 % of critical
    res = run(c=c, method=method)
    x, v, f, lifts = reference(c, 0.0, res.t)
    scale_x = V0 / W
    assert np.max(np.abs(res["car.x"] - x)) < 1e-9 * scale_x
    assert np.max(np.abs(res["car.v"] - v)) < 1e-9 * V0
    assert np.max(np.abs(res["contact.f"] - f)) < 1e-9 * K * scale_x
    assert res.events["lift"] == pytest.approx(lifts, rel=1e-10)
    # the clip did act: at touch-down f = 2 k p, and some time in contact with f = 0
    early = (res.t > 0) & (res.t < 1e-3)
    assert np.allclose(res["contact.f"][early], 2 * K * res["car.x"][early], rtol=1e-6)
    in_contact = (res.t > 0) & (res.t < lifts[0])
    assert np.any(res["contact.f"][in_contact] < 1e-9 * K * scale_x)
    # it never pulls
    assert np.min(res["contact.f"]) >= 0.0
    # energy: the balance closes to the solver's tolerance, and what the car lost was dissipated
    assert res.energy_balance_error < 100 * RTOL
    lost = 0.5 * M * V0**2 - 0.5 * M * v[-1] ** 2
    assert res.energy["dissipated"][-1] == pytest.approx(lost, rel=1e-9)
    assert np.all(np.diff(res.energy["dissipated"]) >= -1e-9 * lost)  # dissipated power >= 0


def test_gap_delays_contact_by_gap_over_v0():
    """A clearance g: free flight to x = g at t = g/V0, then the c = 0 contact of the first
    test, shifted in time by g/V0 and in position by g."""
    gap = 0.05
    res = run(gap=gap, t_end=0.25)
    delay = gap / V0
    assert res.events["touch"] == pytest.approx([delay], rel=1e-12)
    assert res.events["lift"] == pytest.approx([delay + np.pi / W], rel=1e-10)
    before = res.t <= delay
    assert np.all(res["contact.f"][before] == 0.0)
    assert np.allclose(res["car.x"][before], V0 * res.t[before], rtol=1e-12, atol=1e-15)
    base = run(t_end=0.25)
    shift = round(delay / 1e-4)  # the output grid has step 1e-4 s: the delay is 50 steps
    assert np.max(np.abs(res["car.x"][shift:] - gap - base["car.x"][:-shift])) < 1e-8 * V0 / W


def test_negative_gap_is_an_interference():
    """gap < 0: the bodies start pressed together; at rest, the car is pushed away at once."""
    net = (
        netsim.Network()
        .mass("car", M, v0=0.0)
        .fixed("wall")
        .add("contact", "elastic-gap", "car", "wall", k=K, gap=-0.01)
    )
    res = netsim.simulate(net, 0.2, dt=1e-4, rtol=RTOL, atol=ATOL)
    # released from a penetration of 1 cm: it leaves with the speed w * 1 cm
    assert res["car.v"][-1] == pytest.approx(-W * 0.01, rel=1e-8)
    assert res["contact.f"][0] == pytest.approx(K * 0.01)


def test_jacobian_matches_a_difference_quotient():
    from netsim.elements.contact import ElasticGap

    el = ElasticGap(
        ["a", "b", "c"],
        np.array([[0, 1], [0, 1], [0, 1]]),
        {"k": np.full(3, K), "c": np.full(3, 3e4), "gap": np.zeros(3)},
        2,
    )
    z = np.zeros((3, 0, 1))
    # inside the clip, at its top, at its bottom
    d = np.array([[0.01], [0.001], [0.001]])
    rate = np.array([[0.1], [5.0], [-5.0]])
    dfd, dfr = el.law_jacobian(d, rate, z, None)
    h = 1e-9
    num_d = (el.law(d + h, rate, z, None) - el.law(d - h, rate, z, None)) / (2 * h)
    num_r = (el.law(d, rate + h, z, None) - el.law(d, rate - h, z, None)) / (2 * h)
    assert np.allclose(dfd, num_d, rtol=1e-6) and np.allclose(dfr, num_r, rtol=1e-6, atol=1e-6)
    assert dfd[:, 0].tolist() == [K, 2 * K, 0.0] and dfr[:, 0].tolist() == [3e4, 0.0, 0.0]
    # out of contact: nothing
    assert el.law(np.array([[-0.1]] * 3), rate, z, None).tolist() == [[0.0]] * 3


MODEL = """\
name: gap
nodes:
  car:  {mass: 1000 kg, v0: 10 m/s}
  wall: {fixed: true}
elements:
  contact: {type: elastic-gap, from: car, to: wall, k: 1000 kN/m, c: 5 kN*s/m, gap: 2 cm}
simulate: {t_end: 0.2 s, dt: 1 ms}
"""


def test_model_file_runs(tmp_path, capsys):
    path = tmp_path / "gap.yaml"
    path.write_text(MODEL)
    assert main(["simulate", str(path)]) == 0


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ("k: 1000 kN/m", "k: 0 N/m", r"gap.yaml:6 elements.contact.k: k must be > 0 N/m, got 0"),
        ("k: 1000 kN/m", "k: -5 N/m", r"gap.yaml:6 elements.contact.k: k must be > 0 N/m"),
        ("c: 5 kN*s/m", "c: -1 N*s/m", r"gap.yaml:6 elements.contact.c: c must be >= 0 N\*s/m"),
        ("gap: 2 cm", "gap: 2 kg", r"gap.yaml:6 elements.contact.gap: '2 kg' has units of kg"),
    ],
)
def test_bad_parameters_are_refused_in_one_line(tmp_path, capsys, old, new, expected):
    path = tmp_path / "gap.yaml"
    path.write_text(MODEL.replace(old, new))
    assert main(["simulate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert re.search(expected, err), err


@pytest.mark.parametrize("k", [0.0, -1e6, "0 N/m"])
def test_non_positive_k_is_refused_in_python(k):
    with pytest.raises(netsim.NetsimError, match=r"k must be > 0 N/m") as info:
        netsim.Network().mass("car", M, v0=V0).fixed("wall").add(
            "contact", "elastic-gap", "car", "wall", k=k
        )
    assert "\n" not in str(info.value)


def test_docstring_states_law_units_sign_and_source():
    doc = textwrap.dedent(netsim.element_types()["elastic-gap"].__doc__)
    for word in ("N/m", "N s/m", "compression", "ElastoGap", "clip(c rate, -f_c, f_c)"):
        assert word in doc
