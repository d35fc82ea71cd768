"""Coulomb friction with exact stick and slip modes (issue 10: "Friction stops exactly"),
against closed forms written here (never netsim against itself).

Conventions as in netsim: +x one way along the axis; the friction runs from the block
(``from``) to the ground, belt or cart (``to``), so its force ``f`` (compression positive)
pushes the block toward -x: ``m a_block = (other forces) - f``.  While it slips ``f = mu_k N
sign(v_block - v_to)``; while it sticks the two move together and ``f`` follows from the
block's balance.
"""

import csv
import textwrap
from pathlib import Path

import numpy as np
import pytest

import netsim
from netsim import timefunc
from netsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
BELT_MODEL = ROOT / "tests" / "friction" / "stick-slip-belt.yaml"
G = 9.81
STEPPERS = ("LSODA", "BDF", "RK45")


def block_on_ground(m=10.0, v0=3.0, mu_s=0.5, mu_k=0.3, N=None, F=None, **extra):
    net = (
        netsim.Network("block")
        .mass("block", m, v0=v0)
        .fixed("ground")
        .add(
            "fr",
            "friction",
            "block",
            "ground",
            mu_s=mu_s,
            mu_k=mu_k,
            N=m * G if N is None else N,
            **extra,
        )
    )
    if F is not None:
        net.add("push", "force", "block", F=F)
    return net


# -- a sliding block stops exactly ------------------------------------------------------------
@pytest.mark.parametrize("method", ["auto", *STEPPERS])
def test_a_sliding_block_stops_exactly_and_stays_stopped(method):
    """v = v0 - mu_k g t until t_stop = v0 / (mu_k g), x_stop = v0^2 / (2 mu_k g); then stuck:
    the velocity is exactly 0.0 (the block is contracted onto the ground), with no chatter."""
    m, v0, mu_k = 10.0, 3.0, 0.3
    res = netsim.simulate(block_on_ground(m, v0, mu_k=mu_k), 2.0, dt=1e-2, method=method)
    t_stop, x_stop = v0 / (mu_k * G), v0**2 / (2 * mu_k * G)
    assert [(tr.old, tr.new) for tr in res.transitions] == [("slip+", "stick")]
    assert res.transitions[0].time == pytest.approx(t_stop, rel=1e-9)
    after, before = res.t > t_stop, res.t < t_stop
    assert np.all(res["block.v"][after] == 0.0)
    assert np.all(res["block.a"][after] == 0.0)
    assert np.all(res["fr.f"][after] == 0.0)  # nothing else pushes it: no stick force
    assert np.all(res["fr.mode"][after] == 0) and np.all(res["fr.mode"][before] == 1)
    assert res["block.x"][-1] == pytest.approx(x_stop, rel=1e-9)
    tb = res.t[before]
    assert np.max(np.abs(res["block.v"][before] - (v0 - mu_k * G * tb))) < 1e-9 * v0
    assert np.all(res["fr.f"][before] == pytest.approx(mu_k * m * G, rel=1e-12))
    assert res.energy_balance_error < 1e-8
    # the heat is mu_k N times the slip distance: all the kinetic energy
    assert res.energy["dissipated"][-1] == pytest.approx(mu_k * m * G * x_stop, rel=1e-9)
    assert res.energy["dissipated"][-1] == pytest.approx(0.5 * m * v0**2, rel=1e-9)


@pytest.mark.parametrize("method", ["auto", "LSODA"])
def test_a_block_pushed_below_the_static_limit_stays_stuck_and_above_it_slips(method):
    m, mu_s, mu_k = 10.0, 0.5, 0.3
    N = m * G
    stuck = netsim.simulate(
        block_on_ground(m, 0.0, mu_s, mu_k, F=0.9 * mu_s * N), 1.0, dt=1e-2, method=method
    )
    assert np.all(stuck["block.v"] == 0.0) and np.all(stuck["block.x"] == 0.0)
    assert stuck.transitions == []
    # the stick force holds the push: 0 = F - f
    assert np.max(np.abs(stuck["fr.f"] - 0.9 * mu_s * N)) < 1e-12 * N
    for F in (1.2 * mu_s * N, -1.2 * mu_s * N):
        res = netsim.simulate(block_on_ground(m, 0.0, mu_s, mu_k, F=F), 1.0, dt=1e-2, method=method)
        a = (F - np.sign(F) * mu_k * N) / m
        assert np.max(np.abs(res["block.a"] - a)) < 1e-9 * abs(a)
        assert np.max(np.abs(res["block.x"] - a * res.t**2 / 2)) < 1e-9 * abs(a)
        assert np.all(res["fr.f"] == pytest.approx(np.sign(F) * mu_k * N, rel=1e-12))
        assert res.energy_balance_error < 1e-8


@pytest.mark.parametrize("method", ["auto", "LSODA"])
def test_a_block_on_a_slope_steeper_than_mu_s_slides_back_without_chatter(method):
    """Thrown up a 35 degree slope (tan 35 = 0.70 > mu_s = 0.5): it decelerates at
    (F - mu_k N) / m, stops at t1, and slides back at (F + mu_k N) / m at once, F = -m g sin,
    N = m g cos: one transition, slip+ to slip- (the stick it would need exceeds mu_s N)."""
    m, v0, mu_s, mu_k, th = 10.0, 2.0, 0.5, 0.4, np.radians(35.0)
    N, F = m * G * np.cos(th), -m * G * np.sin(th)
    net = block_on_ground(m, v0, mu_s, mu_k, N=N, F=F)
    res = netsim.simulate(net, 2.0, dt=1e-2, method=method)
    a1, a2 = (F - mu_k * N) / m, (F + mu_k * N) / m
    t1 = -v0 / a1
    assert [(tr.old, tr.new) for tr in res.transitions] == [("slip+", "slip-")]
    assert res.transitions[0].time == pytest.approx(t1, rel=1e-9)
    late = res.t > t1
    assert np.max(np.abs(res["block.v"][late] - a2 * (res.t[late] - t1))) < 1e-9
    assert res.energy_balance_error < 1e-8


# -- the stick-slip oscillator on a belt ------------------------------------------------------
M_B, K_B, V_B, MUS_B, MUK_B = 1.0, 100.0, 0.5, 0.6, 0.4


def stick_slip_reference(n_cycles: int):
    """The piecewise closed form of the block (mass m, spring k to the wall, x from the
    spring's rest) on the belt at V, starting stuck at x = 0.  Stuck: x = x_s + V t, until
    k x = mu_s N at x_s = mu_s N / k.  Slipping back (f = -mu_k N): u = x - x_e, x_e = mu_k N
    / k, is harmonic, u = R cos(w t - phi) with R cos phi = x_s - x_e, R sin phi = V / w; the
    velocity is V again at w t = pi + 2 phi, where u = -(x_s - x_e): x = 2 x_e - x_s, and the
    stick force k x is within mu_s N, so it sticks.  Returns [(time, mode entered, x)], and
    the slip's duration and slip distance (relative to the belt)."""
    N = M_B * G
    w = np.sqrt(K_B / M_B)
    xs, xe = MUS_B * N / K_B, MUK_B * N / K_B
    phi = np.arctan2(V_B / w, xs - xe)
    t_slip = (np.pi + 2 * phi) / w
    t_stick = 2 * (xs - xe) / V_B
    events, t = [], xs / V_B
    for _ in range(n_cycles):
        events.append((t, "slip-", xs))
        t += t_slip
        events.append((t, "stick", 2 * xe - xs))
        t += t_stick
    return events, t_slip, V_B * t_slip + 2 * (xs - xe), (w, xs, xe, phi)


def belt_network():
    return (
        netsim.Network("stick-slip")
        .mass("block", M_B, v0=V_B)
        .fixed("wall")
        .node("belt", prescribed={"velocity": V_B})
        .spring("k", "block", "wall", k=K_B)
        .add("fr", "friction", "block", "belt", mu_s=MUS_B, mu_k=MUK_B, N=M_B * G)
    )


@pytest.mark.parametrize("method", ["auto", "RK45"])
def test_a_stick_slip_oscillator_on_a_belt_matches_its_piecewise_closed_form(method):
    events, t_slip, slip_distance, (w, xs, xe, phi) = stick_slip_reference(3)
    t_end = 2.0  # inside the fourth stick
    assert events[-1][0] < t_end < events[-1][0] + 2 * (xs - xe) / V_B
    res = netsim.simulate(belt_network(), t_end, dt=1e-3, method=method)
    got = [(tr.time, tr.new) for tr in res.transitions]
    assert [m for _, m in got] == [m for _, m, _ in events]
    for (t_got, _), (t_ref, _, x_ref) in zip(got, events):
        assert abs(t_got - t_ref) < 1e-8 * t_ref
        # the position there, from the stuck block's exact motion with the belt
        i = np.searchsorted(res.t, t_ref)
        x_got = np.interp(t_ref, res.t[i - 1 : i + 1], res["block.x"][i - 1 : i + 1])
        assert abs(x_got - x_ref) < 2e-3 * V_B * 1e-3 + 1e-8  # linear between outputs
    t, x, v = res.t, res["block.x"], res["block.v"]
    # stuck: exactly the belt's velocity; slipping: the harmonic motion of the reference
    stick = res["fr.mode"] == 0
    assert np.all(v[stick] == V_B)
    for (t0, mode, _), nxt in zip(events, [*events[1:], (t_end, None, None)]):
        if mode != "slip-":
            continue
        inside = (t > t0) & (t < nxt[0])
        tau = t[inside] - t0
        u = (xs - xe) * np.cos(w * tau) + V_B / w * np.sin(w * tau)
        assert np.max(np.abs(x[inside] - (xe + u))) < 1e-8 * xs
        assert np.all(res["fr.f"][inside] == pytest.approx(-MUK_B * M_B * G, rel=1e-12))
    # the stick force is the spring's pull, from the block's balance: 0 = -k x - f
    assert np.max(np.abs(res["fr.f"][stick] + K_B * x[stick])) < 1e-9 * K_B * xs
    assert np.max(np.abs(res["fr.f"][stick])) <= MUS_B * M_B * G * (1 + 1e-9)
    # energy: the belt's work goes into the spring and the heat, mu_k N times the slip
    assert res.energy_balance_error < 1e-8
    heat = 3 * MUK_B * M_B * G * slip_distance
    assert res.energy["dissipated"][-1] == pytest.approx(heat, rel=1e-8)
    # the belt's reaction while stuck: it drags the block against the spring
    assert np.max(np.abs(res["belt.f"][stick] - K_B * x[stick])) < 1e-9 * K_B * xs


# -- two masses: a box on a cart ---------------------------------------------------------------
@pytest.mark.parametrize("method", ["auto", "LSODA", "RK45"])
def test_a_box_on_a_cart_sticks_until_its_inertia_needs_more_than_mu_s_N(method):
    """Cart M on a spring k to the wall, box m on it, both at v0: stuck, they are one body
    of M + m, x = (v0 / w) sin(w t), w^2 = k / (M + m), a = -v0 w sin(w t); the box's balance
    gives the stick force f = -m a.  It slips (slip+: the box runs ahead of the braking
    cart) once m v0 w sin(w t) = mu_s N: t* = asin(mu_s N / (m v0 w)) / w."""
    M, m, k, v0, mu_s, mu_k = 20.0, 5.0, 2000.0, 1.0, 0.3, 0.2
    N = m * G
    net = (
        netsim.Network("box-on-cart")
        .mass("cart", M, v0=v0)
        .mass("box", m, v0=v0)
        .fixed("wall")
        .spring("k", "cart", "wall", k=k)
        .add("fr", "friction", "box", "cart", mu_s=mu_s, mu_k=mu_k, N=N)
    )
    res = netsim.simulate(net, 0.3, dt=1e-3, method=method)
    w = np.sqrt(k / (M + m))
    t_star = np.arcsin(mu_s * N / (m * v0 * w)) / w
    tr = res.transitions[0]
    assert (tr.old, tr.new) == ("stick", "slip+")
    assert tr.time == pytest.approx(t_star, rel=1e-12 if method == "auto" else 1e-8)
    stuck = res.t < t_star
    t = res.t[stuck]
    assert np.all(res["box.v"][stuck] == res["cart.v"][stuck])
    f_ref = m * v0 * w * np.sin(w * t)
    tol = 1e-12 if method == "auto" else 1e-7
    assert np.max(np.abs(res["fr.f"][stuck] - f_ref)) < tol * mu_s * N
    assert np.max(np.abs(res["fr.f"][stuck] + m * res["cart.a"][stuck])) < tol * mu_s * N
    # slipping: the box decelerates at mu_k g alone
    slip = (res.t > t_star) & (res["fr.mode"] == 1)
    assert slip.sum() > 10
    assert np.max(np.abs(res["box.a"][slip] + mu_k * G)) < 1e-9
    assert res.energy_balance_error < 1e-8


# -- a normal force that varies in time --------------------------------------------------------
@pytest.mark.parametrize("kind", ["shape", "callable"])
def test_a_ramped_normal_force_changes_the_stop_time(kind):
    """N ramps from 0 to N1 over T, then holds: v = v0 - (mu_k / m) int N, so the block stops
    (after T) where N1 T / 2 + N1 (t - T) = m v0 / mu_k: t = m v0 / (mu_k N1) + T / 2."""
    m, v0, mu_k, N1, T = 10.0, 3.0, 0.4, 98.1, 0.5
    if kind == "shape":
        N = timefunc.shape("ramp", amplitude=N1, duration=T, unit="N")
    else:

        def N(t):
            return N1 * min(max(t / T, 0.0), 1.0)

    res = netsim.simulate(block_on_ground(m, v0, 0.5, mu_k, N=N), 2.0, dt=1e-2)
    t_stop = m * v0 / (mu_k * N1) + T / 2
    assert t_stop > T
    assert [(tr.old, tr.new) for tr in res.transitions] == [("slip+", "stick")]
    assert res.transitions[0].time == pytest.approx(t_stop, rel=1e-8)
    assert np.all(res["block.v"][res.t > t_stop] == 0.0)
    assert np.max(np.abs(res["fr.N"] - N1 * np.clip(res.t / T, 0, 1))) < 1e-12 * N1
    assert res.energy["dissipated"][-1] == pytest.approx(0.5 * m * v0**2, rel=1e-8)
    assert res.energy_balance_error < 1e-8


def test_the_regularised_law_is_smooth_has_no_modes_and_closes_the_balance():
    m, v0, mu_k, v_reg = 10.0, 3.0, 0.3, 1e-3
    res = netsim.simulate(block_on_ground(m, v0, 0.5, mu_k, v_reg=v_reg), 2.0, dt=1e-2)
    assert res.transitions == [] and res.info["method"] == "LSODA"
    v = res["block.v"]
    assert np.max(np.abs(res["fr.f"] - mu_k * m * G * np.tanh(v / v_reg))) < 1e-9 * m * G
    assert np.all(res["fr.mode"] == 3)
    # it creeps to rest near the Coulomb stop time (within a few v_reg / (mu_k g))
    t_stop = v0 / (mu_k * G)
    assert np.all(np.abs(v[res.t > t_stop + 0.05]) < 1e-6)
    assert res.energy_balance_error < 1e-8


# -- bad input ----------------------------------------------------------------------------------
BELT = BELT_MODEL.read_text()


def run_bad(tmp_path, capsys, text):
    path = tmp_path / "model.yaml"
    path.write_text(textwrap.dedent(text))
    code = main(["simulate", str(path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize(
    "old, new, expected",
    [
        (
            "mu_s: 0.6",
            "mu_s: 0.3",
            r"model.yaml:12 elements.friction: .*mu_s = 0.3 is below mu_k = 0.4",
        ),
        (
            "mu_k: 0.4",
            "mu_k: -0.4",
            r"model.yaml:12 elements.friction.mu_k: mu_k must be >= 0, got -0.4",
        ),
        (
            "N: 9.81 N",
            "N: {shape: ramp, amplitude: 9.81, duration: 1 s}",
            r"model.yaml:12 elements.friction.N.amplitude: 9.81 has no unit",
        ),
        ("N: 9.81 N", "N: 9.81 m", r"model.yaml:12 elements.friction.N: '9.81 m' has units of m"),
        ("N: 9.81 N", "N: -9.81 N", r"model.yaml:12 elements.friction.N: N must be >= 0 N"),
        (
            "N: 9.81 N",
            "N: {table: {t: [0 s, 50 ms, 0.1 s], value: [10 N, -10 N, 10 N]}}",
            r"model.yaml:12 elements.friction: .*N: the normal force falls to -10 N",
        ),
        (
            "N: 9.81 N",
            "N: {shape: half-sine, amplitude: -10 N, duration: 0.1 s}",
            r"model.yaml:12 elements.friction: .*N: the normal force falls to -10 N",
        ),
        (
            "  spring:   {type: spring, from: block, to: wall, k: 100 N/m}",
            "  spring:   {type: friction, from: block, to: wall, mu_s: 0.6, mu_k: 0.4, N: 1 N}",
            r"model.yaml:12 elements.friction: friction 'friction' between 'block' and 'belt' "
            r"would join two fixed or prescribed nodes",
        ),
        (
            "friction: {type: friction, from: block,",
            "friction: {type: friction, from: wall,",
            r"model.yaml:12 elements.friction: friction 'friction' between 'wall' and 'belt' "
            r"would join two fixed or prescribed nodes",
        ),
        (
            "  wall:  {fixed: true}",
            "  wall:  {fixed: true}\n  joint: {}",
            None,  # the friction on joint: below
        ),
    ],
)
def test_bad_friction_input_is_one_line_with_its_place(tmp_path, capsys, old, new, expected):
    import re

    assert old in BELT
    text = BELT.replace(old, new)
    if expected is None:  # a friction on a zero-mass joint, which a spring holds to the block
        text = text.replace("from: block, to: wall", "from: block, to: joint").replace(
            "from: block, to: belt", "from: joint, to: belt"
        )
        expected = (
            r"model.yaml:13 elements.friction: friction 'friction' acts on zero-mass node 'joint'"
        )
    err = run_bad(tmp_path, capsys, text)
    assert re.search(expected, err), err


def test_friction_in_a_loop_of_rigid_links_is_refused():
    net = (
        netsim.Network("loop")
        .mass("a", 1.0)
        .mass("b", 1.0)
        .add("link", "rigid-link", "a", "b")
        .add("fr", "friction", "a", "b", mu_s=0.5, mu_k=0.4, N=10.0)
    )
    with pytest.raises(netsim.ReductionError, match="closes a loop of rigid links"):
        netsim.simulate(net, 1.0)


# -- the model file and the command line --------------------------------------------------------
def test_the_belt_model_file_runs_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "r.csv"
    assert main(["simulate", str(BELT_MODEL), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "6 mode transition(s)" in text
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    events, *_ = stick_slip_reference(3)
    first = next(r for r in rows if float(r["friction.mode"]) == 2)
    assert float(first["t"]) == pytest.approx(0.12)  # the first output after 117.72 ms
    assert events[0][0] == pytest.approx(0.11772, rel=1e-12)
    stuck = [r for r in rows if float(r["friction.mode"]) == 0]
    assert all(float(r["block.v"]) == 0.5 for r in stuck)


def test_netsim_elements_lists_friction_with_its_parameters_and_units(capsys):
    assert main(["elements"]) == 0
    out = capsys.readouterr().out
    block = out[out.index("\nfriction") :].split("\n\n")[0]
    for line in ("mu_s     [-]", "mu_k     [-]", "N        [N]", "v_reg    [m/s]"):
        assert line in block, block
    assert "modes: stick, slip+, slip-, regularised" in block


def test_a_python_normal_force_that_turns_negative_stops_the_run():
    """A callable N is only known as it is called: the run stops where it turns negative,
    rather than letting friction push the block along its slip."""
    net = netsim.Network("n").mass("m", 1.0, v0=1.0).fixed("w")
    net.add("fr", "friction", "m", "w", mu_s=0.5, mu_k=0.4, N=lambda t: 10.0 - 400.0 * t)
    with pytest.raises(netsim.NetsimError, match="normal force N.t. = .* is negative"):
        netsim.simulate(net, 0.1, dt=1e-3, method="RK45")
