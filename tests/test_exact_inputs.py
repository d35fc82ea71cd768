"""The exact path on inputs that change abruptly (issue 10): networks driven by force tables,
ramps and steps, prescribed accelerations, velocities and positions that are polynomials in t
between breakpoints run on the exact path, piece by piece, to round-off.

Each check is against a reference written here: the closed-form response of an oscillator to a
piecewise-linear force (Duhamel's integral of a ramp), the matrix exponential of a base-excited
Kelvin element and mass augmented with the base's motion (its own derivation, below), a
tight-tolerance solve_ivp that restarts at the breakpoints, and ``netsim pulse``'s processed
motion."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import netsim
from netsim.blas import one_blas_thread
from netsim.cli import main
from netsim.timefunc import from_pulse, shape, table

ROOT = Path(__file__).parents[1]
PULSE = ROOT / "data" / "nhtsa-10146" / "v10146.EV5"
SETTINGS = settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)


# -- a piecewise-linear force on a mass, spring and damper --------------------------------------
def force_pieces(ts, vs, after, t_end):
    """(starts, value at the start, slope) of the force table, read independently of netsim:
    the first value before the table, linear between its points, its last value (hold) or
    zero after it."""
    edges = np.unique(np.concatenate([[0.0], ts[(ts > 0) & (ts < t_end)], [t_end]]))
    a, b = edges[:-1], edges[1:]
    inside = (a >= ts[0]) & (b <= ts[-1])
    slope = np.where(inside, (np.interp(b, ts, vs) - np.interp(a, ts, vs)) / (b - a), 0.0)
    value = np.interp(a, ts, vs)
    if after == "zero":
        value = np.where(a >= ts[-1], 0.0, value)
    return edges, value, slope


def oscillator(m, k, c, edges, F0, s, times):
    """x, v of ``m x'' + c x' + k x = F(t)``, x(0) = v(0) = 0, with F = F0 + s (t - a) on each
    piece [a, b): the particular solution of a ramp is ``(F0 + s tau)/k - c s / k^2``, and the
    homogeneous one ``exp(-zeta w tau) (A cos(wd tau) + B sin(wd tau))`` takes up the
    difference at the piece's start (underdamped, zeta < 1)."""
    w = np.sqrt(k / m)
    zeta = c / (2 * np.sqrt(k * m))
    wd = w * np.sqrt(1 - zeta**2)

    def piece(x0, v0, F, sl, tau):
        xp0, vp = F / k - c * sl / k**2, sl / k
        A = x0 - xp0
        B = (v0 - vp + zeta * w * A) / wd
        e = np.exp(-zeta * w * tau)
        cs, sn = np.cos(wd * tau), np.sin(wd * tau)
        x = xp0 + vp * tau + e * (A * cs + B * sn)
        v = vp + e * ((-zeta * w * A + wd * B) * cs + (-zeta * w * B - wd * A) * sn)
        return x, v

    xs, vs_ = np.empty(len(times)), np.empty(len(times))
    x0 = v0 = 0.0
    k_of = np.clip(np.searchsorted(edges, times, side="right") - 1, 0, len(edges) - 2)
    for p in range(len(edges) - 1):
        sel = k_of == p
        xs[sel], vs_[sel] = piece(x0, v0, F0[p], s[p], times[sel] - edges[p])
        x0, v0 = piece(x0, v0, F0[p], s[p], edges[p + 1] - edges[p])
    return xs, vs_


@st.composite
def force_tables(draw):
    n = draw(st.integers(2, 7))
    gaps = draw(st.lists(st.floats(0.002, 0.03), min_size=n, max_size=n))
    start = draw(st.floats(0.0, 0.02))
    ts = start + np.cumsum(gaps) - gaps[0]
    vs = np.array(draw(st.lists(st.floats(-500.0, 500.0), min_size=n, max_size=n)))
    t_end = draw(st.floats(0.02, 0.2))
    after = draw(st.sampled_from(["hold", "zero"]))
    k = draw(st.floats(100.0, 5e4))
    c = draw(st.sampled_from([0.0, 1.0])) * draw(st.floats(0.0, 0.5)) * 2 * np.sqrt(k * 2.0)
    out = draw(st.sampled_from(["dt", "t_eval"]))
    dt = draw(st.floats(t_end / 300, t_end / 7))
    extra = draw(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=20, unique=True))
    return ts, vs, after, t_end, k, c, out, dt, np.array(extra)


@SETTINGS
@given(force_tables())
def test_a_force_table_on_a_spring_mass_and_a_kelvin_element_matches_duhamel(case):
    ts, vs, after, t_end, k, c, out, dt, extra = case
    m = 2.0
    F = table(list(ts), list(vs), after=after, unit="N")
    net = netsim.Network("osc").mass("m", m).node("wall", fixed=True)
    net.spring("k", "m", "wall", k=k).add("push", "force", "m", F=F)
    if c > 0:
        net.damper("c", "m", "wall", c=c)
    if out == "dt":
        kwargs = {"dt": dt}
    else:  # random instants, and every breakpoint inside the run exactly
        inner = ts[(ts > 0) & (ts < t_end)]
        kwargs = {"t_eval": np.unique(np.concatenate([extra * t_end, inner, [t_end]]))}
    res = netsim.simulate(net, t_end, **kwargs)
    assert res.info["method"] == "exact"
    edges, F0, s = force_pieces(ts, vs, after, t_end)
    # the spring pushes back: the wall is at x = 0, the spring's force is k (x_m - 0)
    x, v = oscillator(m, k, c, edges, F0, s, res.t)
    scale_x, scale_v = np.max(np.abs(x)) + 1e-300, np.max(np.abs(v)) + 1e-300
    assert np.max(np.abs(res["m.x"] - x)) <= 1e-10 * scale_x
    assert np.max(np.abs(res["m.v"] - v)) <= 1e-10 * scale_v
    assert res.energy_balance_error < 1e-10


def test_the_oscillator_reference_is_a_solution():
    """The closed form above solves its equation (else the test above proves nothing)."""
    m, k, c = 2.0, 3000.0, 20.0
    edges = np.array([0.0, 0.01, 0.025, 0.06])
    F0, s = np.array([0.0, 100.0, -50.0]), np.array([1e4, -1e4, 0.0])

    def rhs(t, y):
        p = min(np.searchsorted(edges, t, side="right") - 1, 2)
        return [y[1], (F0[p] + s[p] * (t - edges[p]) - k * y[0] - c * y[1]) / m]

    times = np.linspace(0, 0.06, 13)
    ref = solve_ivp(
        rhs,
        (0, 0.06),
        [0, 0],
        t_eval=times,
        rtol=1e-12,
        atol=1e-15,
        method="DOP853",
        first_step=1e-6,
        max_step=1e-4,
    )
    x, v = oscillator(m, k, c, edges, F0, s, times)
    assert np.max(np.abs(ref.y[0] - x)) < 1e-9 * np.max(np.abs(x))


# -- a base whose acceleration is a table, under a Kelvin element and a mass ------------------
@one_blas_thread  # 6 x 6 exponentials: a multi-threaded BLAS costs more than it computes
def base_reference(m, k, c, ts, acc, x0, v0, times):
    """(x_m, v_m, x_b, v_b) at ``times``: per piece of the base acceleration ``a_b = a + j tau``,
    z = [x_m, v_m, x_b, v_b, a_b, j] obeys z' = A z with
    x_m' = v_m, m v_m' = -k (x_m - x_b) - c (v_m - v_b), x_b' = v_b, v_b' = a_b, a_b' = j, j' = 0,
    so z(a + tau) = expm(A tau) z(a) (the matrix exponential of this test's own system)."""
    A = np.zeros((6, 6))
    A[0, 1] = 1
    A[1, :4] = [-k / m, -c / m, k / m, c / m]
    A[2, 3] = A[3, 4] = A[4, 5] = 1
    edges = np.unique(np.concatenate([[0.0], ts[ts > 0], [max(times[-1], ts[-1]) + 1]]))
    z = np.array([x0, v0, x0, v0, 0.0, 0.0])
    out = np.empty((4, len(times)))
    for p in range(len(edges) - 1):
        a, b = edges[p], edges[p + 1]
        inside = (a >= ts[0]) & (b <= ts[-1])
        j = (np.interp(b, ts, acc) - np.interp(a, ts, acc)) / (b - a) if inside else 0.0
        z[4], z[5] = np.interp(a, ts, acc), j
        sel = (times >= a) & (times < b)
        for i in np.flatnonzero(sel):
            out[:, i] = (scipy.linalg.expm(A * (times[i] - a)) @ z)[:4]
        z = scipy.linalg.expm(A * (b - a)) @ z
    return out


def base_network(acc_fn, m=10.0, k=4e4, c=150.0, v0=5.0):
    return (
        netsim.Network("base")
        .node("base", v0=v0, prescribed={"acceleration": acc_fn})
        .mass("m", m, v0=v0)
        .spring("k", "m", "base", k=k)
        .damper("c", "m", "base", c=c)
    )


@st.composite
def accel_tables(draw):
    n = draw(st.integers(2, 9))
    gaps = draw(st.lists(st.floats(0.001, 0.02), min_size=n - 1, max_size=n - 1))
    ts = draw(st.floats(0.0, 0.01)) + np.concatenate([[0.0], np.cumsum(gaps)])
    acc = np.array(draw(st.lists(st.floats(-300.0, 300.0), min_size=n, max_size=n)))
    t_end = draw(st.floats(0.03, 0.12))
    times = np.sort(np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=3, max_size=15))))
    return ts, acc, t_end, np.unique(np.concatenate([times * t_end, [t_end]]))


@SETTINGS
@given(accel_tables())
def test_a_base_acceleration_table_under_a_kelvin_element_matches_its_exponential(case):
    ts, acc, t_end, times = case
    m, k, c, v0 = 10.0, 4e4, 150.0, 5.0
    times = np.unique(np.concatenate([times, ts[(ts > 0) & (ts < t_end)]]))  # and breakpoints
    res = netsim.simulate(
        base_network(table(list(ts), list(acc), unit="m/s^2")), t_end, t_eval=times
    )
    assert res.info["method"] == "exact"
    ref = base_reference(m, k, c, ts, acc, 0.0, v0, res.t)
    for row, key in enumerate(["m.x", "m.v", "base.x", "base.v"]):
        assert np.max(np.abs(res[key] - ref[row])) <= 1e-10 * np.max(np.abs(ref[row])), key
    # the relative motion (what the Kelvin element feels) to the same accuracy of its own scale
    rel, rel_ref = res["m.x"] - res["base.x"], ref[0] - ref[2]
    floor = 1e-13 * np.max(np.abs(ref[0]))  # round-off of the positions themselves
    assert np.max(np.abs(rel - rel_ref)) <= 1e-9 * np.max(np.abs(rel_ref)) + floor
    assert res.energy_balance_error < 1e-10


def test_a_base_acceleration_table_matches_a_tight_solve_ivp_that_restarts_at_breakpoints():
    m, k, c, v0 = 10.0, 4e4, 150.0, 5.0
    ts = np.array([0.0, 0.004, 0.011, 0.017, 0.03, 0.041])
    acc = np.array([0.0, -150.0, -220.0, -40.0, -90.0, 0.0])
    times = np.linspace(0, 0.08, 37)
    res = netsim.simulate(
        base_network(table(list(ts), list(acc), unit="m/s^2")), 0.08, t_eval=times
    )

    def rhs(t, y):  # y = [x_m, v_m, x_b, v_b]
        a_b = np.interp(t, ts, acc)
        return [y[1], (-k * (y[0] - y[2]) - c * (y[1] - y[3])) / m, y[3], a_b]

    y, out = np.array([0.0, v0, 0.0, v0]), []
    edges = np.concatenate([ts, [0.08]])
    for a, b in zip(edges[:-1], edges[1:]):
        sel = times[(times >= a) & (times < b)]
        sol = solve_ivp(rhs, (a, b), y, rtol=1e-12, atol=1e-15, method="DOP853", dense_output=True)
        out.append(sol.sol(sel)) if len(sel) else None
        y = sol.y[:, -1]
    ref = np.hstack(out + [y[:, None]])
    for row, key in enumerate(["m.x", "m.v", "base.x", "base.v"]):
        assert np.max(np.abs(res[key] - ref[row])) <= 1e-10 * np.max(np.abs(ref[row])), key


@pytest.mark.parametrize(
    "kind, fn, unit",
    [
        ("velocity", {"t": [0.0, 0.01, 0.02, 0.05], "v": [5.0, 4.0, 1.0, 0.0]}, "m/s"),
        ("position", {"t": [0.0, 0.01, 0.02, 0.05], "v": [0.0, 0.03, 0.04, 0.05]}, "m"),
        ("acceleration", {"t": [0.0, 0.01, 0.02, 0.05], "v": [0.0, -90.0, -40.0, 0.0]}, "m/s^2"),
    ],
)
def test_every_kind_of_prescribed_table_runs_exactly_and_matches_a_tight_time_stepper(
    kind, fn, unit
):
    f = table(fn["t"], fn["v"], unit=unit)
    net = (
        netsim.Network("drive")
        # a velocity or position table gives the node's v0 itself (3 m/s for the position)
        .node(
            "base",
            v0=None if kind == "position" else (5.0 if kind == "velocity" else 0.0),
            prescribed={kind: f},
        )
        .mass("m", 10.0, v0=5.0 if kind == "velocity" else 0.0)
        .spring("k", "m", "base", k=4e4)
        .damper("c", "m", "base", c=150.0)
    )
    ex = netsim.simulate(net, 0.08, dt=1e-3)
    ref = netsim.simulate(net, 0.08, dt=1e-3, method="DOP853", rtol=1e-12, atol=1e-15)
    assert ex.info["method"] == "exact"
    for key in ("m.x", "m.v", "base.x", "base.v"):
        assert np.max(np.abs(ex[key] - ref[key])) <= 1e-8 * np.max(np.abs(ref[key])), key
    assert ex.energy_balance_error < 1e-10


@pytest.mark.parametrize("name", ["triangle", "square", "step", "ramp"])
def test_force_shapes_with_corners_run_exactly(name):
    m, k, c = 2.0, 3000.0, 15.0
    F = shape(name, 200.0, None if name == "step" else 0.03, 0.005, "N")
    net = netsim.Network("osc").mass("m", m).node("wall", fixed=True)
    net.spring("k", "m", "wall", k=k).damper("c", "m", "wall", c=c)
    net.add("push", "force", "m", F=F)
    res = netsim.simulate(net, 0.1, dt=1e-3)
    assert res.info["method"] == "exact"
    # the shapes as tables: knots at the corners, read off the function itself
    knots = np.unique(np.concatenate([[0.0], F.breakpoints, [0.1]]))
    edges, F0, s = force_pieces(knots, F(knots), "hold", 0.1)
    if name in ("square", "step"):  # jumps: the value after the start (and zero after the end)
        end = F.breakpoints[-1] if name == "square" else np.inf  # 0.005 + 0.03 in floats
        F0 = np.where((edges[:-1] >= 0.005) & (edges[:-1] < end), 200.0, 0.0)
        s = np.zeros_like(F0)
    x, _ = oscillator(m, k, c, edges, F0, s, res.t)
    assert np.max(np.abs(res["m.x"] - x)) <= 1e-10 * np.max(np.abs(x))
    assert res.energy_balance_error < 1e-10


# -- a contact closing under a piecewise-linear force ------------------------------------------
def test_a_contact_closes_under_a_force_table_exactly_where_the_free_flight_reaches_the_gap():
    m, gap = 3.0, 0.02
    ts, vs = [0.0, 0.01, 0.03], [0.0, 600.0, 150.0]
    F = table(ts, vs, unit="N")
    net = netsim.Network("push").mass("m", m).node("wall", fixed=True)
    net.add("push", "force", "m", F=F)
    net.add("stop", "contact", "m", "wall", k=2e5, c=300.0, gap=gap)
    res = netsim.simulate(net, 0.06, dt=1e-3)
    assert res.info["method"] == "exact"

    def x_free(t):  # the double integral of the table, piece by piece (exact for a ramp)
        x = v = 0.0
        for a, b, fa, fb in zip(ts[:-1], ts[1:], vs[:-1], vs[1:]):
            h = min(t, b) - a
            if h <= 0:
                break
            s = (fb - fa) / (b - a)
            x += v * h + fa * h**2 / (2 * m) + s * h**3 / (6 * m)
            v += fa * h / m + s * h**2 / (2 * m)
        if t > ts[-1]:
            h = t - ts[-1]
            x += v * h + vs[-1] * h**2 / (2 * m)
        return x

    t_close = brentq(lambda t: x_free(t) - gap, 1e-6, 0.06, xtol=1e-16, rtol=1e-15)
    closing = [tr.time for tr in res.transitions if tr.new == "closed"]
    assert closing[0] == pytest.approx(t_close, rel=1e-12)
    # after contact, the exact path agrees with a tight time-stepper
    ref = netsim.simulate(net, 0.06, dt=1e-3, method="DOP853", rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(res["m.x"] - ref["m.x"])) < 1e-8 * np.max(np.abs(ref["m.x"]))
    assert res.energy_balance_error < 1e-10


# -- a measured pulse --------------------------------------------------------------------------
def pulse_network():
    f = from_pulse(str(PULSE), curve=93, cfc=60)
    return (
        netsim.Network("occupant")
        .node("vehicle", v0=f.v0, prescribed={"acceleration": f})
        .mass("occupant", 75.0, v0=f.v0)
        .spring("belt", "occupant", "vehicle", k=5e4)
        .damper("belt_c", "occupant", "vehicle", c=1e3)
    )


def test_a_measured_pulse_runs_exactly_and_agrees_with_the_time_stepper():
    net = pulse_network()
    start = time.perf_counter()
    ex = netsim.simulate(net, 0.15, dt=1e-3, method="exact")
    took = time.perf_counter() - start
    assert ex.info["method"] == "exact"
    assert took < 5.0  # 1500 breakpoints, one exponential a distinct step length: ~0.2 s
    ex = netsim.simulate(net, 0.03, dt=1e-3)
    assert ex.info["method"] == "exact"
    ref = netsim.simulate(net, 0.03, dt=1e-3, method="RK45", rtol=1e-10, atol=1e-13)
    for key in ("occupant.x", "occupant.v", "vehicle.f"):
        assert np.max(np.abs(ex[key] - ref[key])) <= 1e-7 * np.max(np.abs(ref[key])), key
    assert ex.energy_balance_error < 1e-10


MODEL = """\
name: occupant
nodes:
  vehicle: {{prescribed: {{acceleration: {{pulse: {data}, curve: 93, cfc: 60}}}}}}
  occupant: {{mass: 75 kg, v0: 57.09 km/h}}
elements:
  belt: {{type: contact, from: occupant, to: vehicle, k: 50 kN/m, c: 1 kN*s/m, gap: 5 cm}}
simulate: {{t_end: 0.12 s, dt: 1 ms, method: exact}}
"""


def test_a_pulse_driven_model_file_runs_exactly_with_netsim_pulses_vehicle_motion(tmp_path, capsys):
    model = tmp_path / "occupant.yaml"
    model.write_text(MODEL.format(data=PULSE))
    out = tmp_path / "r.csv"
    assert main(["simulate", str(model), "--out", str(out)]) == 0
    assert "method exact," in capsys.readouterr().out
    assert (
        main(
            ["pulse", str(PULSE), "--curve", "93", "--cfc", "60", "--out", str(tmp_path / "p.csv")]
        )
        == 0
    )
    r = np.genfromtxt(out, delimiter=",", names=True)
    p = np.genfromtxt(tmp_path / "p.csv", delimiter=",", names=True)
    on = np.isin(np.round(p["t_s"], 9), np.round(r["t"], 9))
    assert on.sum() == len(r["t"])
    assert np.max(np.abs(r["vehiclex"] - p["x_m"][on])) < 1e-9
    assert np.max(np.abs(r["vehiclev"] - p["v_ms"][on])) < 1e-9
    # the belt closes once the vehicle has slowed by the gap relative to the occupant
    assert np.max(r["beltmode"]) == 1


# -- inputs that are not polynomials -----------------------------------------------------------
HALF_SINE = """\
name: base
nodes:
  base: {prescribed: {acceleration: {shape: half-sine, amplitude: -20 g, duration: 40 ms}}}
  m: {mass: 10 kg}
elements:
  k: {type: spring, from: m, to: base, k: 40 kN/m}
simulate: {t_end: 0.1 s, dt: 1 ms, method: exact}
"""


def test_exact_on_a_half_sine_is_refused_in_one_line_naming_the_input(tmp_path, capsys):
    model = tmp_path / "model.yaml"
    model.write_text(HALF_SINE)
    assert main(["simulate", str(model)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("netsim: error: ")
    assert "model.yaml:7 simulate.method:" in err
    assert "node 'base' (prescribed acceleration (half-sine))" in err
    assert "table" in err and "LSODA" in err  # the fix
    model.write_text(HALF_SINE.replace(", method: exact", ""))
    assert main(["simulate", str(model), "--method", "exact"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("netsim: error: --method: method 'exact' needs inputs that are")
    # the Python API refuses it too, and auto takes a time-stepper
    net = base_network(shape("half-sine", -196.0, 0.04, 0.0, "m/s^2"))
    with pytest.raises(netsim.NetsimError, match="polynomials in time between breakpoints"):
        netsim.simulate(net, 0.1, dt=1e-3, method="exact")
    assert netsim.simulate(net, 0.1, dt=1e-3).info["method"] == "LSODA"


def test_a_python_callable_force_is_not_taken_for_a_polynomial():
    net = netsim.Network("osc").mass("m", 1.0).node("wall", fixed=True)
    net.spring("k", "m", "wall", k=100.0).add("push", "force", "m", F=lambda t: np.sin(t))
    with pytest.raises(netsim.NetsimError, match=r"force 'push' \(F: Python callable\)"):
        netsim.simulate(net, 0.1, dt=1e-2, method="exact")
    assert netsim.simulate(net, 0.1, dt=1e-2).info["method"] == "LSODA"
