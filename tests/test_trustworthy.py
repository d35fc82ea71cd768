"""Regressions of the wrong answers and crashes a new user found (issues 7 and 8), each against
an independent reference: a closed form, or scipy.linalg.expm on a hand-written state space."""

import json
import tracemalloc

import numpy as np
import pytest
import scipy.linalg
from paper_networks import maxwell, stiff_network

import netsim
from netsim.cli import main

# -- issue 7 item 1: t_eval on the exact path ---------------------------------------------------


def oscillator() -> netsim.Network:
    return netsim.Network("q").mass("s", 250, v0=1).fixed("g").spring("k", "s", "g", k=16e3)


W = np.sqrt(16e3 / 250)  # rad/s; x(t) = sin(W t) / W


@pytest.mark.parametrize("method", ["exact", "LSODA"])
def test_non_uniform_t_eval_gives_the_values_at_those_instants(method):
    t_eval = [0.0, 0.01, 0.3]
    res = netsim.simulate(oscillator(), t_end=0.3, t_eval=t_eval, method=method)
    assert np.array_equal(res.t, t_eval)
    tol = 1e-13 if method == "exact" else 1e-8
    assert res["s.x"] == pytest.approx(np.sin(W * res.t) / W, abs=tol)  # 0, 0.009989, 0.0844


def test_a_short_t_eval_does_not_cut_the_run():
    """Outputs end at 0.1 s, but the run covers t_end: the crush peaks at 0.196 s."""
    res = netsim.simulate(oscillator(), t_end=0.3, t_eval=[0.0, 0.05, 0.1])
    C, t_m = res.max_crush("s")
    assert C == pytest.approx(1 / W, rel=1e-12)  # 0.125 m
    assert t_m == pytest.approx(np.pi / (2 * W), rel=1e-12)  # 0.196 s


def test_t_eval_outside_the_run_is_refused():
    with pytest.raises(netsim.NetsimError, match="within"):
        netsim.simulate(oscillator(), t_end=0.3, t_eval=[0.0, 0.4])
    with pytest.raises(netsim.NetsimError, match="increasing"):
        netsim.simulate(oscillator(), t_end=0.3, t_eval=[0.2, 0.1])


# -- issue 7 item 2: events on the exact path, a fast mode ------------------------------------


def fine_velocity(t_end: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The stiff network's velocity of 'tiny' every h [s], by the test's own state space and
    scipy.linalg.expm (blocks of powers of one step)."""
    m1, m2, k = 873.0, 1e-3, 1e6
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-k / m1, k / m1, 0, 0], [k / m2, -2 * k / m2, 0, 0]])
    n = int(round(t_end / h))
    P = scipy.linalg.expm(A * h)
    powers = [np.eye(4)]
    for _ in range(1000):
        powers.append(P @ powers[-1])
    stack = np.array(powers[1:])
    s = np.array([0.0, 0.0, 9.86, 0.0])
    out = [s[3]]
    while len(out) <= n:
        block = stack @ s
        out.extend(block[:, 3])
        s = block[-1]
    v = np.array(out[: n + 1])
    return np.arange(n + 1) * h, v


def test_every_maximum_of_a_fast_mode_is_found():
    """'tiny' (1 g between 1e6 N/m springs, 7 kHz) peaks about 70 times in 10 ms; its first
    peak at 0.14 ms is a graze (the velocity dips to -3e-5 m/s for 0.16 us)."""
    res = netsim.simulate(stiff_network(), 0.3, dt=1e-3, max_crush_of=["tiny"])
    _, times = res.crush_peaks("tiny")
    t, v = fine_velocity(0.01, 1e-8)
    falls = t[1:][(v[:-1] > 0) & (v[1:] <= 0)]
    mine = times[times <= 0.01]
    assert len(mine) == len(falls) >= 70
    assert np.max(np.abs(mine - falls)) < 1e-8  # each within the reference's spacing
    assert res.first_peak("tiny")[1] == pytest.approx(1.4042e-4, rel=1e-3)


def test_stiff_network_costs_the_exact_path_few_steps():
    """The README's "stiffness costs nothing": the exact path follows the 7 kHz mode with at
    most ~35 steps a period (not a time-stepper's thousands), so its cost is bounded."""
    from netsim.linear import KAPPA, ExactFlow, linear_system

    ode = netsim.reduce(netsim.assemble(stiff_network()))
    ls = linear_system(ode)
    w0 = np.append(ode.y0[: ode.n_motion], 1.0)
    flow = ExactFlow(ls, w0, 0.3, np.linspace(0, 0.3, 301))
    omega = np.abs(np.linalg.eigvals(ls.Jh)).max()
    periods = 0.3 * omega / (2 * np.pi)
    assert len(flow.t) <= 1.01 * periods * 2 * np.pi / KAPPA + 400


def test_fast_damped_modes_die_and_the_grid_coarsens():
    """A 1 kg car on a 1e6 N s/m damper: its 1e6 1/s decay needs fine steps for 40 us only."""
    from netsim.linear import MIN_STEPS, ExactFlow, linear_system

    net = (
        netsim.Network("d")
        .mass("car", 1.0, v0=1.0)
        .fixed("wall")
        .damper("c", "car", "wall", 1e6)
        .spring("k", "car", "wall", 1e3)
    )
    ode = netsim.reduce(netsim.assemble(net))
    flow = ExactFlow(linear_system(ode), np.append(ode.y0[:2], 1.0), 2.0, np.array([0.0, 2.0]))
    assert len(flow.t) < MIN_STEPS + 400


# -- issue 7 item 3: maximum crush is the largest ----------------------------------------------


def two_in_a_row() -> netsim.Network:
    return (
        netsim.Network("row")
        .mass("rear", 3000.0, v0=10.0)
        .mass("front", 1000.0, v0=10.0)
        .fixed("wall")
        .spring("link", "rear", "front", 1e5)
        .spring("crush", "front", "wall", 1e6)
    )


def two_in_a_row_reference(t: np.ndarray) -> np.ndarray:
    """Front position by the test's own state space [x_rear, x_front, v_rear, v_front]."""
    m1, m2, k1, k2 = 3000.0, 1000.0, 1e5, 1e6
    A = np.array(
        [[0, 0, 1, 0], [0, 0, 0, 1], [-k1 / m1, k1 / m1, 0, 0], [k1 / m2, -(k1 + k2) / m2, 0, 0]]
    )
    s0 = np.array([0, 0, 10.0, 10.0])
    return np.array([(scipy.linalg.expm(A * ti) @ s0)[1] for ti in t])


@pytest.mark.parametrize("method", ["auto", "LSODA"])
def test_maximum_crush_is_the_largest_and_the_first_peak_is_separate(method):
    res = netsim.simulate(two_in_a_row(), 0.3, dt=1e-4, method=method)
    C, t_m = res.max_crush("front")
    P, t_p = res.first_peak("front")
    x = two_in_a_row_reference(np.linspace(0.2, 0.26, 6001))
    k = int(np.argmax(x))
    assert C == pytest.approx(x[k], abs=1e-8) and C == pytest.approx(0.4407, abs=1e-4)
    assert t_m == pytest.approx(0.2 + k * 1e-5, abs=1e-5)
    assert P == pytest.approx(0.318524, abs=1e-6) and t_p == pytest.approx(0.05038, abs=1e-5)
    assert C > P and np.max(res["front.x"]) <= C + 1e-12


def test_summary_plot_and_json_agree_on_the_maximum(tmp_path, capsys, monkeypatch):
    model = tmp_path / "row.yaml"
    model.write_text(
        "name: row\nnodes:\n  rear: {mass: 3000 kg, v0: 10 m/s}\n"
        "  front: {mass: 1000 kg, v0: 10 m/s}\n"
        "  wall: {fixed: true}\nelements:\n  link: {type: spring, from: rear, to: front, k: 1e5}\n"
        "  crush: {type: spring, from: front, to: wall, k: 1e6}\nsimulate: {t_end: 0.3, dt: 1e-4}\n"
    )
    marked = {}
    import netsim.plot

    real = netsim.plot.plot_columns
    monkeypatch.setattr(
        netsim.plot, "plot_columns", lambda *a, **k: (marked.update(k["marks"]), real(*a, **k))
    )
    out, fig = tmp_path / "r.json", tmp_path / "r.png"
    assert main(["simulate", str(model), "--out", str(out), "--plot", str(fig)]) == 0
    text = capsys.readouterr().out
    row = next(line for line in text.splitlines() if line.startswith("front"))
    assert row.split()[1:5] == ["0.440719", "237.31", "0.318524", "50.38"]
    summary = json.loads(out.read_text())["summary"]["front"]
    assert summary["max_crush"] == pytest.approx(0.440719, abs=1e-6)
    assert summary["t_max_crush"] == pytest.approx(0.23731, abs=1e-5)
    assert summary["first_peak"] == pytest.approx(0.318524, abs=1e-6)
    assert marked["front.x"] == pytest.approx((summary["t_max_crush"], summary["max_crush"]))


def test_undamped_repeating_peaks_report_the_first():
    res = netsim.simulate(oscillator(), t_end=2.0)
    assert res.max_crush("s")[1] == pytest.approx(np.pi / (2 * W), rel=1e-12)
    assert len(res.crush_peaks("s")[1]) == 3


def test_a_crush_still_rising_at_the_end_says_so():
    res = netsim.simulate(oscillator(), t_end=0.1)
    C, t_m = res.max_crush("s")
    assert t_m == 0.1 and res.max_crush_at_end("s")
    assert C == pytest.approx(np.sin(W * 0.1) / W, rel=1e-12)
    assert np.isnan(res.rebound("s")[0]) and np.isnan(res.first_peak("s")[0])


# -- issue 7 item 4: dt that does not divide t_end ---------------------------------------------


@pytest.mark.parametrize("method", ["exact", "Radau"])
def test_dt_that_does_not_divide_t_end(method):
    res = netsim.simulate(oscillator(), t_end=0.3, dt=0.7e-3, method=method)
    assert res.t[-1] == 0.3 and len(res.t) == 430  # 0, 0.7 ms, ..., 299.6 ms, then 300 ms
    assert np.allclose(np.diff(res.t)[:-1], 0.7e-3, rtol=1e-9, atol=0)
    tol = 1e-13 if method == "exact" else 1e-8
    assert np.max(np.abs(res["s.x"] - np.sin(W * res.t) / W)) < tol


def test_cli_dt_that_does_not_divide_t_end(tmp_path, capsys):
    from pathlib import Path

    model = Path(__file__).resolve().parents[1] / "models" / "maxwell.yaml"
    out = tmp_path / "r.csv"
    assert main(["simulate", str(model), "--set", "simulate.dt=0.7ms", "--out", str(out)]) == 0
    assert "430 rows" in capsys.readouterr().out


# -- issue 7 item 7: the crush of an element ----------------------------------------------------


def test_max_crush_of_an_element_is_its_deflection():
    k, c, m, v = 578171.0, 19546.0, 873.0, 9.86
    res = netsim.simulate(maxwell(k, c, m, v), 0.6, max_crush_of=["car", "k"])
    D, t_d = res.max_crush("k")
    # the spring's deflection peaks with its force, when the car's deceleration does
    assert t_d == pytest.approx(res.first_peak("k")[1])
    d_fine = netsim.simulate(maxwell(k, c, m, v), 0.6, dt=1e-5)["k.d"]
    assert np.max(d_fine) <= D <= np.max(d_fine) + 1e-8  # second order in the 10 us spacing
    with pytest.raises(netsim.NetsimError, match="max_crush_of"):
        res.max_crush("c")  # not located: a clear error, not KeyError: 'c.x'


# -- sign conventions ---------------------------------------------------------------------------


def test_sign_conventions():
    """As in the Modelica Standard Library's sign-convention example: a compressed spring
    pushes (f > 0), a positive force accelerates its node toward +x, and the car hitting the
    pole decelerates (a < 0)."""
    res = netsim.simulate(oscillator(), t_end=0.05, dt=1e-3)
    assert np.all(res["k.d"][1:] > 0) and np.all(res["k.f"][1:] > 0)  # compressed, pushing
    assert np.all(res["s.a"][1:] < 0)  # the car (moving +x into the pole) decelerates
    pushed = netsim.Network("f").mass("m", 2.0).force("F", "m", 10.0)
    r = netsim.simulate(pushed, 1.0, dt=0.1)
    assert r["m.a"] == pytest.approx(5.0) and r["m.x"][-1] == pytest.approx(2.5)
    pulled = (
        netsim.Network("t")
        .fixed("wall")
        .mass("m", 1.0, x0=0.0, v0=-1.0)
        .spring("k", "wall", "m", 100.0)  # from wall to m: d = x_wall - x_m, m moving away
    )
    r = netsim.simulate(pulled, 0.05, dt=1e-3)
    assert np.all(r["k.d"][1:] > 0) and np.all(r["k.f"][1:] > 0)  # compressed: m went -x


# -- issue 8 item 1: the exact path stays exact -----------------------------------------------


def part_on_car(c: float) -> netsim.Network:
    return (
        netsim.Network("p")
        .mass("car", 40.0, v0=10.0)
        .mass("part", 0.2, v0=10.0)
        .fixed("wall")
        .spring("k", "car", "wall", 1e5)
        .damper("c", "part", "car", c)
        .spring("kp", "part", "car", 1.5e5)
    )


@pytest.mark.parametrize("c", [3e4, 4e4, 6e4])
def test_exact_path_on_a_stiff_damped_part(c):
    """Once wrong by 2.2 %, NaN, or with a dissipated energy of -2.6e13 J."""
    res = netsim.simulate(part_on_car(c), 0.4, dt=0.4e-3)
    m1, m2, k, kp = 40.0, 0.2, 1e5, 1.5e5
    A = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [-(k + kp) / m1, kp / m1, -c / m1, c / m1],
            [kp / m2, -kp / m2, c / m2, -c / m2],
        ]
    )
    S = np.array([scipy.linalg.expm(A * t) @ [0, 0, 10.0, 10.0] for t in res.t]).T
    assert np.max(np.abs(res["car.x"] - S[0])) < 1e-10 * np.max(np.abs(S[0]))
    e0 = 0.5 * 40.2 * 100
    stored = 0.5 * k * S[0] ** 2 + 0.5 * kp * (S[1] - S[0]) ** 2
    dissipated = e0 - 0.5 * m1 * S[2] ** 2 - 0.5 * m2 * S[3] ** 2 - stored
    assert np.max(np.abs(res.energy["dissipated"] - dissipated)) < 1e-9 * e0


@pytest.mark.parametrize("kind", ["kelvin", "maxwell"])
def test_exact_path_with_a_very_fast_decay(kind):
    """A 1 kg car on a 1e6 N s/m damper and a 1000 N/m spring, 2 s: NaN before."""
    net = netsim.Network("n").mass("car", 1.0, v0=1.0).fixed("wall")
    if kind == "maxwell":
        net.node("j").damper("c", "car", "j", 1e6).spring("k", "j", "wall", 1e3)
    else:
        net.damper("c", "car", "wall", 1e6).spring("k", "car", "wall", 1e3)
    res = netsim.simulate(net, 2.0)
    assert res.info["method"] == "exact" and np.all(np.isfinite(res["car.x"]))
    if kind == "kelvin":
        # m x'' + c x' + k x = 0, x(0) = 0, v(0) = 1: x = (e^{l1 t} - e^{l2 t}) / (l1 - l2)
        l1, l2 = np.roots([1.0, 1e6, 1e3])
        x = (np.exp(l1 * res.t) - np.exp(l2 * res.t)) / (l1 - l2)
    else:
        # joint: c (v_car - v_j) = k x_j; car: m a = -k x_j; states [x_car, v_car, x_j]
        A = np.array([[0, 1, 0], [0, 0, -1e3], [0, 1, -1e-3]])
        x = np.array([(scipy.linalg.expm(A * t) @ [0, 1.0, 0])[0] for t in res.t])
    assert np.max(np.abs(res["car.x"] - x)) < 1e-10 * np.max(np.abs(x))


def test_maxwell_over_a_million_seconds():
    res = netsim.simulate(maxwell(578171, 19546, 873, 9.86), 1e6)
    assert np.all(np.isfinite(res["car.x"])) and res.energy_balance_error < 1e-9
    assert res.max_crush("car")[0] == pytest.approx(0.52309, abs=1e-5)


# -- issue 8 item 2: a result that fails its checks is not a success ---------------------------


def test_numerical_warnings_are_collected_not_printed(recwarn):
    res = netsim.simulate(part_on_car(4e4), 0.4, dt=0.4e-3)
    assert isinstance(res.info["warnings"], list)
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_cli_exit_1_when_a_result_fails_its_checks(tmp_path, capsys, monkeypatch):
    """A damper type whose energy account leaks: the run is refused with exit 1."""
    from netsim.elements.linear import Damper

    class Leaky(Damper):
        type_name = "leaky-damper-cli-test"

        def dissipated_power(self, x, v, z, t):
            return 0.5 * super().dissipated_power(x, v, z, t)

    netsim.register(Leaky)
    model = tmp_path / "m.yaml"
    model.write_text(
        "name: leak\nnodes:\n  car: {mass: 873 kg, v0: 9.86 m/s}\n  pole: {fixed: true}\n"
        "elements:\n  c: {type: leaky-damper-cli-test, from: car, to: pole, c: 2e4}\n"
        "  k: {type: spring, from: car, to: pole, k: 5e5}\nsimulate: {t_end: 0.3}\n"
    )
    out = tmp_path / "r.csv"
    assert main(["simulate", str(model), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "energy balance error" in err
    assert not out.exists()


# -- issue 8 items 4, 5, 9: sizes, elasto-plastic joints, inerters ----------------------------


def test_memory_grows_linearly_with_the_number_of_masses():
    """2,000 masses with crush and rebound located for each: once 4.4 GB."""

    def chain(n):
        net = netsim.Network("chain")
        for i in range(n):
            net.mass(f"m{i}", 1.0, v0=1.0 if i == 0 else 0.0)
        net.fixed("wall")
        for i in range(n - 1):
            net.spring(f"k{i}", f"m{i}", f"m{i + 1}", 1e4)
            net.damper(f"c{i}", f"m{i}", f"m{i + 1}", 10.0)
        return net.spring("kw", f"m{n - 1}", "wall", 1e4)

    peaks = {}
    for n in (250, 1000):
        net = chain(n)
        tracemalloc.start()
        netsim.simulate(net, 0.02, dt=1e-3, rtol=1e-6, atol=1e-9)
        peaks[n] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peaks[1000] < 6 * peaks[250]  # linear: 4x, with margin; quadratic would be 16x


def test_elastoplastic_spring_behind_a_damped_joint():
    """car, crush spring, joint, damper, pole: once a hang (0.3 s) or a reshape crash (20 ms)."""
    net = (
        netsim.Network("ep")
        .mass("car", 873.0, v0=9.86)
        .node("joint")
        .fixed("pole")
        .add("crush", "elastoplastic-spring", "car", "joint", k=1e6, F_y=1e5)
        .damper("c", "joint", "pole", 5e4)  # the series force reaches 1.97e5 N elastic: it yields
    )
    short = netsim.simulate(net, 0.02, dt=1e-4)
    assert short.max_crush_at_end("car")
    res = netsim.simulate(net, 0.3, dt=1e-4)
    # the force never exceeds the yield force, and the energy account closes
    assert np.max(np.abs(res["crush.f"])) <= 1e5 * (1 + 1e-9)
    assert res.energy_balance_error < 1e-6
    # the joint has no mass: while the spring yields, the damper carries F_y too
    yielding = np.abs(res["crush.f"]) > 1e5 * (1 - 1e-9)
    assert yielding.any()
    assert np.allclose(res["c.f"][yielding], 1e5, rtol=1e-6)


@pytest.mark.parametrize("method", ["auto", "LSODA", "Radau"])
def test_elastoplastic_springs_in_series_yield_one_after_the_other(method):
    """Refused before yield became a mode; now the weaker spring yields while the other holds
    its force elastically.
    Closed form: the series stiffness k_s to F_b, then the constant force F_b to rest, then
    the elastic rebound on k_s."""
    m, v0, ka, fa, kb, fb = 873.0, 9.86, 1e6, 2e5, 2e6, 1.5e5
    net = (
        netsim.Network("ep")
        .mass("car", m, v0=v0)
        .node("joint")
        .fixed("pole")
        .add("a", "elastoplastic-spring", "car", "joint", k=ka, F_y=fa)
        .add("b", "elastoplastic-spring", "joint", "pole", k=kb, F_y=fb)
    )
    # to 0.25 s: the undamped rebound comes back to the same crush at 0.296 s
    res = netsim.simulate(net, 0.25, dt=1e-4, method=method)
    ks = ka * kb / (ka + kb)
    x1 = fb / ks
    crush = x1 + (0.5 * m * v0**2 - 0.5 * fb * x1) / fb
    assert res.max_crush("car")[0] == pytest.approx(crush, rel=1e-7)
    assert res.rebound("car")[0] == pytest.approx(-fb / np.sqrt(ks * m), rel=1e-7)
    assert [(t.element, t.new) for t in res.transitions] == [("b", "yielding+"), ("b", "elastic")]
    assert np.max(res["a.f"]) <= fb * (1 + 1e-9)  # a never yields
    assert res["b.permanent_set"][-1] == pytest.approx(crush - x1, rel=1e-7)
    assert res.energy_balance_error < 1e-7


def test_inerter_between_two_zero_mass_nodes_is_refused_with_the_nodes():
    net = (
        netsim.Network("i")
        .mass("car", 873.0, v0=9.86)
        .node("j1")
        .node("j2")
        .fixed("pole")
        .spring("k1", "car", "j1", 1e5)
        .inerter("b", "j1", "j2", 10.0)
        .spring("k2", "j2", "pole", 1e5)
    )
    with pytest.raises(netsim.ReductionError, match="inerter") as info:
        netsim.simulate(net, 0.3)
    assert info.value.nodes == ["j1", "j2"]


@pytest.mark.parametrize("method", ["auto", "Radau"])
def test_source_on_an_algebraic_node_does_its_work(method):
    """A constant force on the joint of two springs in series: the work it does is F x_j."""
    net = (
        netsim.Network("s")
        .mass("car", 873.0, v0=9.86)
        .node("j")
        .fixed("pole")
        .spring("k1", "car", "j", 1e5)
        .spring("k2", "j", "pole", 2e5)
        .force("F", "j", 5e3)
    )
    res = netsim.simulate(net, 0.3, dt=1e-3, method=method, rtol=1e-10, atol=1e-12)
    x_j = res["j.x"]
    assert x_j[0] == pytest.approx(5e3 / 3e5)  # the joint starts where its balance puts it
    assert res.energy["source_work"] == pytest.approx(5e3 * (x_j - x_j[0]), rel=1e-7, abs=1e-9)
    assert res.energy_balance_error < 1e-7


# -- found by trying the fixes as a new user ---------------------------------------------------


def test_api_times_take_units_and_zero_dt_is_refused():
    res = netsim.simulate(oscillator(), t_end="300 ms", dt="1 ms")
    assert len(res.t) == 301 and res.t[-1] == pytest.approx(0.3)
    with pytest.raises(netsim.NetsimError, match="dt must be a positive time, got 0 s"):
        netsim.simulate(oscillator(), t_end=0.3, dt=0)
    with pytest.raises(netsim.NetsimError, match="t_end: '0.3 kg' has units of kg"):
        netsim.simulate(oscillator(), t_end="0.3 kg")


def test_a_loose_result_is_flagged(tmp_path, capsys):
    """RK23 at rtol 1e-2 on the two masses: 6 % energy error, within its bound, but said."""
    res = netsim.simulate(two_in_a_row(), 0.3, dt=1e-4, method="RK23", rtol=1e-2, atol=1e-2)
    assert res.energy_balance_error > 1e-2
    assert any("no more accurate" in w for w in res.info["warnings"])


def test_output_that_cannot_be_created_is_refused_before_the_run(capsys):
    from pathlib import Path

    model = Path(__file__).resolve().parents[1] / "models" / "maxwell.yaml"
    assert main(["simulate", str(model), "--out", "/proc/netsim-test.csv"]) == 2
    captured = capsys.readouterr()
    assert "cannot write" in captured.err and captured.out == ""  # no table: nothing ran
