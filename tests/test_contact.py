"""Contact and separation (issue 9): the `contact` element against closed forms and against
independent piecewise solutions written here (never netsim against itself).

Conventions as in netsim: +x toward the obstacle, positions from first contact, the contact's
force compression positive.  A mass m [kg] at V0 [m/s] meets a contact spring k [N/m] (and
damper c [N s/m]) at t = 0.  Tolerances are relative unless stated; the time-steppers are run
at the tolerances written next to each check (their own error, not netsim's, sets the bound).
"""

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import quad
from scipy.optimize import brentq

import netsim
from netsim import spec
from netsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
STEPPERS = ("LSODA", "RK45", "Radau", "BDF")
M, K, V0 = 873.0, 313878.0, 9.86  # the paper's spring-mass model (section 5.2)


def single_contact(m=M, k=K, v0=V0, c=0.0, gap=0.0):
    return (
        netsim.Network("contact")
        .mass("car", m, v0=v0)
        .fixed("pole")
        .add("c", "contact", "car", "pole", k=k, c=c, gap=gap)
    )


def modes(res):
    return [(tr.element, tr.old, tr.new) for tr in res.transitions]


# -- a mass hitting a contact spring ----------------------------------------------------------
@pytest.mark.parametrize("method", ["auto", *STEPPERS])
def test_spring_contact_separates_at_half_period_with_minus_v0(method):
    """m x'' = -k x while closed: x = V0/w sin(w t), w = sqrt(k/m); the force k x falls to zero
    at t = pi sqrt(m/k) with v = -V0, then the mass coasts.  Exact path: separation time to
    1e-12; the time-steppers run at rtol 1e-12, atol 1e-14, which gives 1e-9 on the time and
    the velocity (at the default rtol 1e-9 their velocity is off by up to 3e-8, BDF)."""
    opts = {} if method == "auto" else {"rtol": 1e-12, "atol": 1e-14}
    res = netsim.simulate(single_contact(), 0.3, dt=1e-3, method=method, **opts)
    assert res.info["method"] == ("exact" if method == "auto" else method)
    assert modes(res) == [("c", "closed", "open")]
    w = np.sqrt(K / M)
    T = np.pi / w
    t_s = res.transitions[0].time
    assert abs(t_s - T) <= (1e-12 if method == "auto" else 1e-9) * T
    t = res.t
    before, after = t < t_s, t > t_s
    C = V0 / w
    assert np.max(np.abs(res["car.x"][before] - C * np.sin(w * t[before]))) <= 1e-9 * C
    v = res["car.v"][after]
    assert np.max(np.abs(v + V0)) <= 1e-9 * V0
    assert np.all(v == v[0])  # no force acts: the velocity is constant, not nearly so
    assert np.max(np.abs(res["car.x"][after] + V0 * (t[after] - T))) <= 1e-9 * C
    assert np.all(res["c.f"][after] == 0.0) and np.all(res["c.mode"][after] == 0)
    assert np.all(res["c.mode"][before] == 1) and np.all(res["c.f"][before] >= 0)


# -- a mass hitting a Kelvin contact ----------------------------------------------------------
def kelvin_contact_closed_form(k, c, m, v0):
    """Separation of a mass from a Kelvin contact (spring k and damper c in parallel).

    While closed, m x'' + c x' + k x = 0, x(0) = 0, x'(0) = V: with w = sqrt(k/m),
    zeta = c / (2 sqrt(k m)) < 1, s = zeta w and wd = w sqrt(1 - zeta^2), the free response of
    the underdamped oscillator is (e.g. Rao, *Mechanical Vibrations*, section 2.6; the paper's
    Kelvin model, section 3, ref. [29])

        x(t)  = V / wd  e^{-s t} sin(wd t)
        x'(t) = V e^{-s t} (cos(wd t) - s / wd sin(wd t)).

    The contact force f = k x + c x' = V e^{-s t} [(k - c s) / wd sin(wd t) + c cos(wd t)]
    falls to zero where tan(wd t) = -c wd / (k - c s).  For k > c s (zeta^2 < 1/2) the right
    side is negative, so the first zero after the peak lies in wd t in (pi/2, pi):

        t_s = (pi - arctan(c wd / (k - c s))) / wd,

    where sin(wd t_s) > 0: the deflection x(t_s) is still positive, the car lets go before
    its crush returns to zero.  The energy the contact turns into heat is the damper's
    integral of c x'^2 over [0, t_s] plus the spring's k x(t_s)^2 / 2, which the opening
    lets go of.  Returns (t_s, x(t_s), x'(t_s), heat, x, x').
    """
    w = np.sqrt(k / m)
    zeta = c / (2 * np.sqrt(k * m))
    assert 0 < zeta**2 < 0.5
    s, wd = zeta * w, w * np.sqrt(1 - zeta**2)

    def x(t):
        return v0 / wd * np.exp(-s * t) * np.sin(wd * t)

    def xd(t):
        return v0 * np.exp(-s * t) * (np.cos(wd * t) - s / wd * np.sin(wd * t))

    t_s = (np.pi - np.arctan(c * wd / (k - c * s))) / wd
    heat = quad(lambda t: c * xd(t) ** 2, 0, t_s, epsabs=0, epsrel=1e-13)[0]
    heat += 0.5 * k * x(t_s) ** 2
    return t_s, x(t_s), xd(t_s), heat, x, xd


@pytest.mark.parametrize("method", ["auto", *STEPPERS])
def test_kelvin_contact_separates_where_its_force_vanishes(method):
    """models/kelvin-contact.yaml (the paper's Kelvin model, section 5.1) against the closed
    form above.  Exact path: separation time and velocity to 1e-12, the energy balance across
    the opening to 1e-9.  Time-steppers at the default rtol 1e-9: time and velocity to 1e-8,
    the balance and the heat to 10 rtol of the impact energy (measured: BDF 6.6e-9, the
    others below 6e-10)."""
    model = spec.load(MODELS / "kelvin-contact.yaml")
    net = model.network()
    m, v0 = net.nodes["car"].mass, net.nodes["car"].v0
    k, c = (net.elements["contact"].params[p] for p in ("k", "c"))
    assert (m, v0, k, c) == (873.0, 9.86, 344150.0, 2427.0)  # the paper's Table 2 model
    t_s, x_s, v_s, heat, x, xd = kelvin_contact_closed_form(k, c, m, v0)
    assert x_s > 0.1 * v0 / np.sqrt(k / m)  # lets go while still well compressed
    res = netsim.simulate(net, **{**model.run_settings(), "method": method})
    exact = method == "auto"
    assert res.info["method"] == ("exact" if exact else method)
    assert modes(res) == [("contact", "closed", "open")]
    tol = 1e-12 if exact else 1e-8
    assert abs(res.transitions[0].time - t_s) <= tol * t_s
    t = res.t
    before, after = t < t_s, t > t_s
    assert abs(res["car.v"][-1] - v_s) <= tol * abs(v_s)
    assert np.all(res["car.v"][after] == res["car.v"][-1])
    # it separates still compressed: the crush after the opening is x_s + v_s (t - t_s) > 0
    coast = x_s + v_s * (t[after] - t_s)
    assert np.max(np.abs(res["car.x"][after] - coast)) <= 10 * tol * np.max(np.abs(coast))
    assert res["contact.penetration"][before][-1] > 0.9 * x_s
    assert np.max(np.abs(res["car.x"][before] - x(t[before]))) <= 10 * tol * x_s
    assert np.max(np.abs(res["car.v"][before] - xd(t[before]))) <= 10 * tol * v0
    assert np.all(res["contact.f"][after] == 0.0) and np.all(res["contact.mode"][after] == 0)
    # energy: the balance closes across the opening, the heat is the closed form's
    E0 = 0.5 * m * v0**2
    bound = 1e-9 if exact else 10 * res.info["rtol"]
    balance = res.energy["balance"]
    assert np.max(np.abs(balance - E0)) <= bound * E0
    i = int(np.flatnonzero(before)[-1])
    assert abs(balance[i + 1] - balance[i]) <= bound * E0  # the rows either side of the event
    assert abs(res.energy["dissipated"][-1] - heat) <= bound * E0
    assert abs(heat - (E0 - 0.5 * m * v_s**2)) <= 1e-12 * E0  # the reference is consistent
    assert np.all(res.energy["stored"][after] == 0.0)


# -- a clearance ---------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["auto", "LSODA"])
def test_positive_gap_shifts_the_motion_by_gap_over_v0(method):
    """With a clearance g the mass flies free to x = g, reached at t_c = g / V0 (the contact
    closes there), then moves as the gap-free contact delayed by t_c: x = g + V0/w sin(w (t -
    t_c)), opening at t_c + pi/w at x = g, then coasting back at -V0.  Exact path: both
    transition times to 1e-12 and the motion to 1e-12 of the crush; LSODA at the default
    tolerances (rtol 1e-9): 1e-8 and 1e-8."""
    g = 0.05
    res = netsim.simulate(single_contact(gap=g), 0.3, dt=1e-3, method=method)
    assert modes(res) == [("c", "open", "closed"), ("c", "closed", "open")]
    w = np.sqrt(K / M)
    t_c, t_o = g / V0, g / V0 + np.pi / w
    tol = 1e-12 if method == "auto" else 1e-8
    assert abs(res.transitions[0].time - t_c) <= tol * t_c
    assert abs(res.transitions[1].time - t_o) <= tol * t_o
    t, C = res.t, V0 / w
    ref = np.select([t < t_c, t < t_o], [V0 * t, g + C * np.sin(w * (t - t_c))], g - V0 * (t - t_o))
    assert np.max(np.abs(res["car.x"] - ref)) <= tol * C
    assert np.all(res["c.mode"] == ((t > t_c) & (t < t_o)))
    assert np.all(res["c.f"][(t < t_c) | (t > t_o)] == 0.0)
    assert res.max_crush("car")[0] == pytest.approx(g + C, rel=tol)
    assert res.max_crush("car")[1] == pytest.approx(t_c + np.pi / (2 * w), rel=tol)


# -- zero-mass nodes held only through a contact ------------------------------------------------
K1, K2 = 6e5, 3e5  # the car's front spring and the plate's contact [N/m]


def plate_reference(t):
    """A massless plate between springs k1 (to the car) and k2 (to the pole) in series: the
    car sees k = k1 k2 / (k1 + k2) and the plate sits at x_p = k1 / (k1 + k2) x_car.  Both
    forces are k x_car, which falls to zero at T = pi / w with the car at -V0.  Returns (T,
    car x, plate x, plate v while in contact)."""
    k = K1 * K2 / (K1 + K2)
    w = np.sqrt(k / M)
    share = K1 / (K1 + K2)
    x = V0 / w * np.sin(w * t)
    return np.pi / w, x, share * x, share * V0 * np.cos(w * t)


@pytest.mark.parametrize("method", ["auto", "LSODA"])
def test_massless_plate_behind_a_contact_follows_the_car_after_it_opens(method):
    """car -spring k1- plate (zero mass) -contact k2- pole: once the contact opens, the plate
    is held by the car's spring alone, which must then carry no force, so the plate moves with
    the car (x_p = x_car = -V0 (t - T), v_p = -V0).  Runs (is not refused) on every path."""
    net = (
        netsim.Network("plate")
        .mass("car", M, v0=V0)
        .node("plate")
        .fixed("pole")
        .spring("front", "car", "plate", k=K1)
        .add("c", "contact", "plate", "pole", k=K2)
    )
    res = netsim.simulate(net, 0.3, dt=1e-3, method=method)
    t = res.t
    T, x_car, x_p, v_p = plate_reference(t)
    opened = [tr for tr in res.transitions if tr.new == "open"]
    assert [(tr.element, tr.old) for tr in opened] == [("c", "closed")]
    tol = 1e-12 if method == "auto" else 1e-8
    assert abs(opened[0].time - T) <= tol * T
    before, after = t < T, t > T
    C = V0 * np.sqrt(M * (K1 + K2) / (K1 * K2))
    assert np.max(np.abs(res["plate.x"][before] - x_p[before])) <= tol * C
    assert np.max(np.abs(res["plate.v"][before] - v_p[before])) <= tol * V0
    assert np.max(np.abs(res["plate.x"][after] + V0 * (t[after] - T))) <= tol * C
    assert np.max(np.abs(res["plate.v"][after] + V0)) <= tol * V0
    assert np.max(np.abs(res["front.f"][after])) <= tol * K1 * C
    assert np.all(res["c.f"][after] == 0.0)


@pytest.mark.parametrize("method", ["auto", "LSODA"])
def test_massless_plate_between_two_contacts_is_left_behind(method):
    """car -contact k1- plate (zero mass) -contact k2- pole: both contacts carry the same
    force, which falls to zero at T = pi / w; the plate, then held by nothing, stays where it
    was (x_p(T) = 0, at rest) while the car coasts back at -V0."""
    net = (
        netsim.Network("plate2")
        .mass("car", M, v0=V0)
        .node("plate")
        .fixed("pole")
        .add("c1", "contact", "car", "plate", k=K1)
        .add("c2", "contact", "plate", "pole", k=K2)
    )
    res = netsim.simulate(net, 0.3, dt=1e-3, method=method)
    t = res.t
    T, x_car, x_p, v_p = plate_reference(t)
    tol = 1e-12 if method == "auto" else 1e-8
    c1 = [tr for tr in res.transitions if tr.element == "c1"]
    assert [(tr.old, tr.new) for tr in c1] == [("closed", "open")]
    assert abs(c1[0].time - T) <= tol * T
    before, after = t < T, t > T
    C = V0 * np.sqrt(M * (K1 + K2) / (K1 * K2))
    assert np.max(np.abs(res["car.x"][before] - x_car[before])) <= tol * C
    assert np.max(np.abs(res["plate.x"][before] - x_p[before])) <= tol * C
    assert np.max(np.abs(res["plate.v"][before] - v_p[before])) <= tol * V0
    assert np.max(np.abs(res["plate.x"][after])) <= tol * C
    assert np.all(res["plate.v"][after] == 0.0)
    assert np.max(np.abs(res["car.v"][after] + V0)) <= tol * V0
    assert np.all(res["c1.f"][after] == 0.0)
    assert np.max(np.abs(res["c2.f"][after])) <= tol * K2 * C


@pytest.mark.parametrize("method", ["LSODA", "Radau"])
def test_two_contacts_that_let_go_together_both_open_on_the_time_steppers(method):
    net = (
        netsim.Network("plate2")
        .mass("car", M, v0=V0)
        .node("plate")
        .fixed("pole")
        .add("c1", "contact", "car", "plate", k=K1)
        .add("c2", "contact", "plate", "pole", k=K2)
    )
    res = netsim.simulate(net, 0.3, dt=1e-3, method=method)
    T = plate_reference(0.0)[0]
    opened = sorted(tr.element for tr in res.transitions if tr.new == "open")
    assert opened == ["c1", "c2"]
    assert np.all(res["c2.mode"][res.t > T] == 0)


def test_contact_pressed_from_the_start_through_a_massless_plate_records_no_transition():
    net = (
        netsim.Network("plate")
        .mass("car", M, v0=V0)
        .node("plate")
        .fixed("pole")
        .spring("front", "car", "plate", k=K1)
        .add("c", "contact", "plate", "pole", k=K2)
    )
    res = netsim.simulate(net, 0.3, dt=1e-3)
    assert res["c.mode"][0] == 1  # closed from the first instant (this holds) ...
    assert [tr.time for tr in res.transitions if tr.time == 0.0] == []  # ... so no event


# -- the Maxwell model with a contact ---------------------------------------------------------
def test_maxwell_contact_reduces_and_lets_go_where_the_maxwell_force_vanishes():
    """models/maxwell-contact.yaml: car -contact k- joint (zero mass) -damper c- pole.  While
    closed it is the paper's Maxwell model: with s = [x, v, x_j], m x'' = -k (x - x_j) and
    c x_j' = k (x - x_j) (the joint's balance), a linear system solved here by expm.  It opens
    where k (x - x_j) falls through zero (the paper's separation: acceleration zero after the
    peak), then the car coasts and the joint, held by the damper alone, stays put: its
    position is the permanent crush.  Exact path, to 1e-12 (time) and 1e-10 (motion)."""
    model = spec.load(MODELS / "maxwell-contact.yaml")
    net = model.network()
    m, v0 = net.nodes["car"].mass, net.nodes["car"].v0
    k, c = net.elements["spring"].params["k"], net.elements["damper"].params["c"]
    assert (m, v0, k, c) == (873.0, 9.86, 578171.0, 19546.0)  # the paper's section 7.2 model
    A = np.array([[0, 1, 0], [-k / m, 0, k / m], [k / c, 0, -k / c]])
    s0 = np.array([0.0, v0, 0.0])

    def state(t):
        return scipy.linalg.expm(A * t) @ s0

    def force(t):
        s = state(t)
        return k * (s[0] - s[2])

    grid = np.linspace(1e-3, 0.3, 300)
    f = np.array([force(t) for t in grid])
    i = int(np.flatnonzero((f[:-1] > 0) & (f[1:] <= 0))[0])
    t_s = brentq(force, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
    x_s, v_s, xj_s = state(t_s)
    # it rebounds, and lets go where the spring is relaxed (x = x_j): the damper keeps x_s
    assert v_s < 0 and 0.9 * v0 / np.sqrt(k / m) < x_s == pytest.approx(xj_s, abs=1e-12)
    res = netsim.simulate(net, **model.run_settings())
    assert res.info["method"] == "exact"
    assert modes(res) == [("spring", "closed", "open")]
    assert abs(res.transitions[0].time - t_s) <= 1e-12 * t_s
    t = res.t
    before, after = t < t_s, t > t_s
    ref = np.array([state(tt) for tt in t[before]]).T
    assert np.max(np.abs(res["car.x"][before] - ref[0])) <= 1e-10 * x_s
    assert np.max(np.abs(res["joint.x"][before] - ref[2])) <= 1e-10 * x_s
    assert np.max(np.abs(res["car.v"][after] - v_s)) <= 1e-10 * v0
    assert np.max(np.abs(res["car.x"][after] - (x_s + v_s * (t[after] - t_s)))) <= 1e-10 * x_s
    assert np.max(np.abs(res["joint.x"][after] - xj_s)) <= 1e-10 * x_s
    assert np.all(res["joint.v"][after] == 0.0) and np.all(res["spring.f"][after] == 0.0)
    v_r, t_r = res.rebound("car")
    assert (v_r, t_r) == (pytest.approx(v_s, rel=1e-10), pytest.approx(t_s, rel=1e-12))
    assert res.energy_balance_error <= 1e-9


# -- two masses whose contact closes and opens again and again --------------------------------
def bouncing_reference(model):
    """Transition times and motion of models/bouncing-masses.yaml, independently.

    State s = [x_a, x_b, v_a, v_b, 1].  Open: each mass on its own spring to its wall.  Closed:
    plus the contact's force f = k_c (x_a - x_b - gap) + c_c (v_a - v_b) (pushing a back, b
    on).  Each mode is linear in s, so s(t0 + tau) = expm(A tau) s(t0).  The guard of the open
    mode is the penetration x_a - x_b - gap (it closes where that rises through zero), of the
    closed mode f (it opens where f falls through zero).  Crossings are bracketed on a grid of
    0.1 ms (the fastest mode, 122 rad/s, turns 0.012 rad a step) and refined by brentq on the
    exact flow of the segment.  Returns the transitions [(t, old, new)], a function s(t), and
    the heat k_c p^2 / 2 let go at each opening."""
    net = model.network()
    ma, mb = net.nodes["a"].mass, net.nodes["b"].mass
    ka, kb = net.elements["spring_a"].params["k"], net.elements["spring_b"].params["k"]
    p = net.elements["contact"].params
    kc, cc, gap = p["k"], p["c"], p["gap"]
    t_end = model.run_settings()["t_end"]
    A_open = np.zeros((5, 5))
    A_open[0, 2] = A_open[1, 3] = 1.0
    A_open[2, 0], A_open[3, 1] = -ka / ma, -kb / mb
    contact_row = np.array([kc, -kc, cc, -cc, -kc * gap])  # f = row @ s
    A_closed = A_open.copy()
    A_closed[2] -= contact_row / ma
    A_closed[3] += contact_row / mb
    pen_row = np.array([1.0, -1.0, 0.0, 0.0, -gap])
    mats = {"open": A_open, "closed": A_closed}
    guards = {"open": -pen_row, "closed": contact_row}  # transition where it falls through 0
    h = 1e-4
    mode, t0 = "open", 0.0
    s0 = np.array([net.nodes["a"].x0 or 0.0, 0.0, net.nodes["a"].v0, 0.0, 1.0])
    pieces, transitions = [], []
    while True:
        A, row = mats[mode], guards[mode]
        step = scipy.linalg.expm(A * h)
        n = int(np.ceil((t_end - t0) / h))
        S = np.empty((n + 1, 5))
        S[0] = s0
        for j in range(n):
            S[j + 1] = step @ S[j]
        g = S @ row
        falls = np.flatnonzero((g[:-1] > 0) & (g[1:] <= 0))
        if len(falls) == 0:
            pieces.append((t0, np.inf, mode, s0))
            break
        j = int(falls[0])
        start = s0.copy()

        def guard(tau, A=A, row=row, start=start):
            return row @ scipy.linalg.expm(A * tau) @ start

        tau = brentq(guard, j * h, (j + 1) * h, xtol=1e-16, rtol=4 * np.finfo(float).eps)
        t1 = t0 + tau
        if t1 >= t_end:
            pieces.append((t0, np.inf, mode, s0))
            break
        pieces.append((t0, t1, mode, s0))
        s0 = scipy.linalg.expm(A * tau) @ start
        new = "closed" if mode == "open" else "open"
        transitions.append((t1, mode, new))
        mode, t0 = new, t1

    def at(t):
        for lo, hi, md, s in pieces:
            if lo <= t < hi:
                return scipy.linalg.expm(mats[md] * (t - lo)) @ s, md
        raise ValueError(t)

    energy = {"ma": ma, "mb": mb, "ka": ka, "kb": kb, "kc": kc, "gap": gap}
    return transitions, at, energy


@pytest.fixture(scope="module")
def bouncing():
    model = spec.load(MODELS / "bouncing-masses.yaml")
    return model, bouncing_reference(model)


def test_bouncing_masses_transitions_match_the_piecewise_exact_solution(bouncing):
    """At least two closings and two openings; every transition time to 1e-12 of t_end on the
    exact path, the motion to 1e-10 of the largest displacement at every output time, and the
    energy: the balance closes across every event to 1e-9, and the heat at the end is E0 minus
    the kinetic and stored energy of the reference's final state."""
    model, (ref, at, e) = bouncing
    closings = [t for t, old, new in ref if new == "closed"]
    openings = [t for t, old, new in ref if new == "open"]
    assert len(closings) >= 2 and len(openings) >= 2
    settings = model.run_settings()
    res = netsim.simulate(model.network(), **settings)
    assert res.info["method"] == "exact"
    t_end = settings["t_end"]
    got = [(tr.time, tr.old, tr.new) for tr in res.transitions]
    assert [(o, n) for _, o, n in got] == [(o, n) for _, o, n in ref]
    assert all(tr.element == "contact" for tr in res.transitions)
    err = max(abs(a[0] - b[0]) for a, b in zip(got, ref))
    assert err <= 1e-12 * t_end
    states = [at(t) for t in res.t]
    S = np.array([s for s, _ in states])
    scale = np.max(np.abs(S[:, :2]))
    assert np.max(np.abs(res["a.x"] - S[:, 0])) <= 1e-10 * scale
    assert np.max(np.abs(res["b.x"] - S[:, 1])) <= 1e-10 * scale
    assert np.all(res["contact.mode"] == [md == "closed" for _, md in states])
    assert np.all(res["contact.f"][res["contact.mode"] == 0] == 0.0)
    # energy across every event
    E0 = 0.5 * e["ma"] * res["a.v"][0] ** 2
    balance = res.energy["balance"]
    assert np.max(np.abs(balance - E0)) <= 1e-9 * E0
    assert res.energy_balance_error <= 1e-9
    s_end, md_end = states[-1]
    stored = 0.5 * e["ka"] * s_end[0] ** 2 + 0.5 * e["kb"] * s_end[1] ** 2
    if md_end == "closed":
        stored += 0.5 * e["kc"] * (s_end[0] - s_end[1] - e["gap"]) ** 2
    kinetic = 0.5 * e["ma"] * s_end[2] ** 2 + 0.5 * e["mb"] * s_end[3] ** 2
    assert abs(res.energy["dissipated"][-1] - (E0 - kinetic - stored)) <= 1e-9 * E0


def test_bouncing_masses_on_a_time_stepper(bouncing):
    """The same transitions on LSODA at rtol 1e-10, atol 1e-12: times to 1e-9 of t_end (its
    error accumulates over six impacts; measured 1.6e-10 s), the balance to 100 rtol
    (measured 2.1e-9)."""
    model, (ref, _, _) = bouncing
    settings = {**model.run_settings(), "method": "LSODA", "rtol": 1e-10, "atol": 1e-12}
    res = netsim.simulate(model.network(), **settings)
    got = [(tr.time, tr.old, tr.new) for tr in res.transitions]
    assert [(o, n) for _, o, n in got] == [(o, n) for _, o, n in ref]
    assert max(abs(a[0] - b[0]) for a, b in zip(got, ref)) <= 1e-9 * settings["t_end"]
    assert res.energy_balance_error <= 100 * settings["rtol"]


def test_bouncing_masses_transitions_in_json_and_printed_summary(bouncing, tmp_path, capsys):
    """`netsim simulate --out x.json` writes every transition under the key `transitions`
    ({t, element, old_mode, new_mode}) and prints each (time in ms, element, old, new)."""
    model, (ref, _, _) = bouncing
    out = tmp_path / "x.json"
    assert main(["simulate", str(MODELS / "bouncing-masses.yaml"), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    data = json.loads(out.read_text())
    rows = data["transitions"]
    assert [set(r) for r in rows] == [{"t", "element", "old_mode", "new_mode"}] * len(ref)
    for r, (t, old, new) in zip(rows, ref):
        assert (r["element"], r["old_mode"], r["new_mode"]) == ("contact", old, new)
        assert abs(r["t"] - t) <= 1e-12 * 2.0
    assert f"{len(ref)} mode transition(s):" in printed
    lines = printed.splitlines()
    for t, old, new in ref:
        assert any(ln.split() == [f"{t * 1e3:.6f}", "contact", old, new] for ln in lines)


@pytest.mark.parametrize(
    "name, roles",
    [
        ("kelvin-contact", "inertial: car, fixed: pole"),
        ("maxwell-contact", "inertial: car, first-order: joint, fixed: pole"),
        ("bouncing-masses", "inertial: a, b, fixed: wall_a, wall_b"),
    ],
)
def test_contact_models_validate(name, roles, capsys):
    assert main(["validate", str(MODELS / f"{name}.yaml")]) == 0
    assert roles in capsys.readouterr().out


# -- a grazing contact: the exact path does not miss a short closing ------------------------------
def grazing(eps):
    """Mass m = 1 kg on a spring k = 100 N/m to a wall, from rest position at V = 1 m/s, so
    its amplitude is A = V / w; a contact k_c = 1000 N/m to a stop at the clearance
    g = A / (1 + eps): the contact closes for a short while near each peak.  Closed form: it
    closes at t_c = arcsin(g / A) / w with v_c = V cos(w t_c); in contact the mass oscillates
    at W = sqrt((k + k_c) / m) about x_e = k_c g / (k + k_c), so u = x - x_e starts at
    u0 = g - x_e with rate v_c and returns to u0 (the contact force k_c (x - g) back to zero)
    after tau = 2 atan2(v_c / W, u0) / W, leaving at -v_c; the free arc above g it cut out
    lasts delta = (pi - 2 arcsin(g / A)) / w, so the motion repeats with the period
    P = 2 pi / w - delta + tau.  Returns (network, transition times within 2 s)."""
    m, k, v0, kc = 1.0, 100.0, 1.0, 1e3
    w, W = np.sqrt(k / m), np.sqrt((k + kc) / m)
    A = v0 / w
    g = A / (1 + eps)
    t_c = np.arcsin(g / A) / w
    v_c = v0 * np.cos(w * t_c)
    tau = 2 * np.arctan2(v_c / W, g * k / (k + kc)) / W
    P = 2 * np.pi / w - (np.pi - 2 * np.arcsin(g / A)) / w + tau
    times = sorted(t for n in range(4) for t in (t_c + n * P, t_c + tau + n * P) if t < 2.0)
    net = (
        netsim.Network("graze")
        .mass("a", m, v0=v0)
        .fixed("wall")
        .fixed("stop")
        .spring("s", "a", "wall", k=k)
        .add("c", "contact", "a", "stop", k=kc, gap=g)
    )
    return net, times


@pytest.mark.parametrize("eps", [1e-3, 1e-6, 1e-8])
def test_exact_path_finds_every_grazing_closing(eps):
    """Penetrations of 1e-3, 1e-6 and 1e-8 of the amplitude (contacts of 8.9 ms, 0.28 ms and
    28 us in a 0.63 s period, output steps of 10 ms): all 3 closings and 3 openings.  The
    time of a shallow crossing is ill-conditioned (the guard's slope there is sqrt(2 eps) of
    its scale): to 2e-14 / sqrt(eps) s (measured: 1.5e-13, 4.9e-12, 4.9e-11 s)."""
    net, ref = grazing(eps)
    res = netsim.simulate(net, 2.0, dt=1e-2)
    assert res.info["method"] == "exact"
    assert [tr.new for tr in res.transitions] == ["closed", "open"] * 3
    err = np.max(np.abs(np.array([tr.time for tr in res.transitions]) - ref))
    assert err <= 2e-14 / np.sqrt(eps)
    assert res.energy_balance_error <= 1e-9


@pytest.mark.parametrize("method", ["LSODA", "RK45", "Radau"])
def test_time_stepper_finds_a_grazing_closing(method):
    """solve_ivp's events compare signs at the stepper's own steps only (LSODA steps about
    6 ms here): a contact that closes for 0.28 ms (penetration 1e-6 of the amplitude) is
    found on the dense output, with its opening.  Dips below 10 rtol of the guard's range are
    within the stepper's own error and are not resolved (the exact path resolves 1e-8)."""
    net, ref = grazing(1e-6)
    res = netsim.simulate(net, 2.0, dt=1e-2, method=method)
    assert [tr.new for tr in res.transitions] == ["closed", "open"] * (len(ref) // 2)
    got = np.array([tr.time for tr in res.transitions])
    assert np.max(np.abs(got - np.array(ref))) < 2e-6  # s, of closings 2.8e-4 s long
    assert res.energy_balance_error < 1e-6


def test_a_stiff_contact_over_a_long_run_is_followed_in_windows_on_the_exact_path():
    """A ball pushed onto a stiff contact (k = 1e9 N/m) bounces over 4 s (632,000 steps of the
    fast mode over the run, more than the exact path takes at once): the fast mode lives only
    while it touches, so the exact path follows it over windows instead of refusing the run;
    every opening leaves at the speed the constant force gave it (elastic contact)."""
    net = (
        netsim.Network("ball")
        .node("ball", mass=1.0, x0=-0.05)
        .fixed("floor")
        .force("push", "ball", 10.0)
        .add("c", "contact", "ball", "floor", k=1e9)
    )
    res = netsim.simulate(net, 4.0, dt=1e-2)
    assert res.info["method"] == "exact"
    v_hit = np.sqrt(2 * 10.0 * 0.05)  # from rest over 5 cm at 10 m/s^2
    opens = [tr.time for tr in res.transitions if tr.new == "open"]
    assert len(opens) == 20
    # in contact it oscillates about p_e = F/k with w = sqrt(k/m), from p = 0 at v_hit: it
    # touches for (pi + 2 atan(p_e w / v_hit)) / w
    w = np.sqrt(1e9 / 1.0)
    touch = (np.pi + 2 * np.arctan(10.0 / 1e9 * w / v_hit)) / w
    period = 2 * v_hit / 10.0 + touch  # flight up and down, plus contact
    first = np.sqrt(2 * 0.05 / 10.0) + touch
    assert opens[:5] == pytest.approx(first + period * np.arange(5), rel=1e-9)
    assert res.energy_balance_error < 1e-9


def test_a_contact_that_carries_no_force_is_an_error_on_the_time_steppers_not_a_hang():
    """car -contact- joint (zero mass) -contact with a gap- pole: until the second contact
    closes, the first carries exactly no force (the joint is held by nothing else), and a
    time-stepper sees it switch back and forth at one instant; the exact path resolves it."""
    net = (
        netsim.Network()
        .mass("car", 100.0, v0=10.0)
        .node("joint")
        .fixed("pole")
        .add("c1", "contact", "car", "joint", k=1e6)
        .add("c2", "contact", "joint", "pole", k=3e6, gap=0.05)
    )
    res = netsim.simulate(net, 0.05, dt=1e-4)
    k_eq = 1e6 * 3e6 / 4e6
    t_sep = 0.005 + np.pi * np.sqrt(100.0 / k_eq)
    assert [t.time for t in res.transitions][-1] == pytest.approx(t_sep, rel=1e-12)
    with pytest.raises(netsim.SolverError, match="switch mode back and forth"):
        netsim.simulate(net, 0.05, dt=1e-4, method="BDF")
