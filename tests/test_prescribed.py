"""Prescribed motion of a node (issue 10): the driven node's motion is exact, the network it
drives matches closed forms, and the energy balance closes with the driver's power."""

import numpy as np
import pytest
from scipy.integrate import quad

import netsim

V0, A = 15.0, 200.0


def sled(method="auto"):
    net = (
        netsim.Network("sled")
        .node("sled", x0=0.0, v0=V0, prescribed={"acceleration": -A})
        .mass("dummy", 75.0, v0=V0)
        .add("belt", "contact", "dummy", "sled", k=1e5, c=2e3, gap=0.05)
    )
    return netsim.simulate(net, 0.1, dt=1e-3, method=method)


@pytest.mark.parametrize("method", ["auto", "Radau", "RK45"])
def test_a_sled_decelerates_exactly_and_its_dummy_closes_the_belt_gap(method):
    res = sled(method)
    t = res.t
    # x(t) = V0 t - A t^2 / 2 exactly: the motion is integrated as given, not stepped
    assert np.max(np.abs(res["sled.x"] - (V0 * t - A * t * t / 2))) < 1e-12
    assert np.max(np.abs(res["sled.v"] - (V0 - A * t))) < 1e-12
    assert np.all(res["sled.a"] == -A)
    # the dummy flies freely until the sled has slowed by the gap: A t^2 / 2 = 0.05 m
    tr = res.transitions
    assert tr[0].new == "closed"
    assert tr[0].time == pytest.approx(np.sqrt(2 * 0.05 / A), rel=1e-7)
    # the reaction is what holds the belt: equal and opposite to the belt's force on the sled
    assert np.max(np.abs(res["sled.f"] + res["belt.f"])) < 1e-9 * np.max(np.abs(res["belt.f"]))
    assert res.energy_balance_error < 1e-7


def half_sine(t, amp=-100.0, dur=0.05):
    t = np.asarray(t, dtype=float)
    return np.where((t >= 0) & (t < dur), amp * np.sin(np.pi * t / dur), 0.0)


def test_a_kelvin_mass_on_a_half_sine_base_matches_duhamel():
    """Base excitation: with u = x_m - x_b, u'' + 2 zeta w u' + w^2 u = -a_b(t), so (Duhamel's
    integral; e.g. Rao, Mechanical Vibrations, sec. 4.5) u(t) = -int_0^t g(t - s) a_b(s) ds
    with the impulse response g(t) = exp(-zeta w t) sin(w_d t) / w_d."""
    m, k, c = 10.0, 1e4, 50.0
    net = (
        netsim.Network("base")
        .node("base", prescribed={"acceleration": half_sine})
        .mass("m", m)
        .spring("k", "m", "base", k=k)
        .damper("c", "m", "base", c=c)
    )
    res = netsim.simulate(net, 0.2, t_eval=np.linspace(0, 0.2, 41))
    w = np.sqrt(k / m)
    z = c / (2 * np.sqrt(k * m))
    wd = w * np.sqrt(1 - z * z)

    def u(t):
        def g(s):
            return np.exp(-z * w * (t - s)) * np.sin(wd * (t - s)) / wd * half_sine(s)

        return -sum(
            quad(g, a, b, epsabs=1e-14, limit=200)[0]
            for a, b in ((0, min(t, 0.05)), (min(t, 0.05), t))
        )

    ref = np.array([u(t) for t in res.t])
    sim = res["m.x"] - res["base.x"]
    assert np.max(np.abs(sim - ref)) < 1e-8 * np.max(np.abs(ref))
    # the base's own motion: v = int a, exact
    v_end = 2 * 0.05 * -100.0 / np.pi
    assert res["base.v"][-1] == pytest.approx(v_end, rel=1e-12)
    assert res.energy_balance_error < 1e-7


def test_prescribed_and_fixed_is_refused():
    with pytest.raises(netsim.NetsimError, match="both fixed and prescribed"):
        netsim.Network().node("n", fixed=True, prescribed={"velocity": 1.0})
    with pytest.raises(netsim.NetsimError, match="did you mean 'acceleration'"):
        netsim.Network().node("n", prescribed={"acceleraton": 1.0})


@pytest.mark.parametrize(
    "node, message",
    [
        ("{fixed: true, prescribed: {velocity: 1 m/s}}", "both fixed and prescribed"),
        ("{v0: 2 m/s, prescribed: {velocity: 1 m/s}}", "starts with v0 = 1 m/s"),
        ("{x0: 1 m, prescribed: {position: 2 m}}", "starts with x0 = 2 m"),
        (
            "{prescribed: {position: {shape: step, amplitude: 1 cm, start: 10 ms}}}",
            "its prescribed position jumps by 0.01 at t = 0.01 s",
        ),
        (
            "{mass: 5 kg, prescribed: {velocity: {shape: step, amplitude: 2 m/s, start: 10 ms}}}",
            "its prescribed velocity jumps by 2 at t = 0.01 s",
        ),
        ("{prescribed: {velocity: 1 m/s, position: 1 m}}", "exactly one of position"),
        ("{prescribed: {velocity: 1 kg}}", "prescribed.velocity"),
        (
            "{prescribed: {acceleration: {table: {t: [0 ms, 2 ms, 1 ms], "
            "value: [0 g, 1 g, 2 g]}}}}",
            "prescribed.acceleration.table.t",
        ),
    ],
)
def test_bad_prescribed_nodes_are_one_line_errors(tmp_path, capsys, node, message):
    from netsim.cli import main

    model = tmp_path / "m.yaml"
    model.write_text(
        f"name: m\nnodes:\n  sled: {node}\n  dummy: {{mass: 75 kg}}\n"
        "elements:\n  belt: {type: spring, from: dummy, to: sled, k: 1 kN/m}\n"
        "simulate: {t_end: 0.1 s, dt: 1 ms}\n"
    )
    assert main(["simulate", str(model)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "m.yaml:3 " in err and message in err, err


def test_the_api_takes_a_prescribed_motion_as_a_mapping():
    """As in a model file: a half-sine base deceleration given as a mapping with units; the
    base's velocity at the end is v0 - 2 A T / pi."""
    A, T = 20 * 9.80665, 0.08
    net = (
        netsim.Network("sled")
        .node(
            "base",
            v0=10.0,
            prescribed={
                "acceleration": {"shape": "half-sine", "amplitude": "-20 g", "duration": "80 ms"}
            },
        )
        .mass("m", 1.0, v0=10.0)
        .spring("k", "m", "base", k=1e4)
    )
    res = netsim.simulate(net, 0.1, dt=1e-3)
    assert res["base.v"][-1] == pytest.approx(10.0 - 2 * A * T / np.pi, rel=1e-12)
    with pytest.raises(netsim.NetsimError, match="prescribed.acceleration.amplitude: '-20' has no"):
        netsim.Network("s").node(
            "b",
            prescribed={
                "acceleration": {"shape": "half-sine", "amplitude": "-20", "duration": "80 ms"}
            },
        )


def test_a_component_test_at_constant_speed_needs_no_mass(tmp_path, capsys):
    """A ram driven at 2 m/s into a spring (1 MN/m) and a damper (1 kN s/m): the ram's force
    is k v t + c v, and a model file with a driven node but no mass runs."""
    from netsim.cli import main

    model = tmp_path / "component.yaml"
    model.write_text(
        "name: component\nnodes:\n  ram: {prescribed: {velocity: 2 m/s}}\n"
        "  wall: {fixed: true}\nelements:\n"
        "  k: {type: spring, from: ram, to: wall, k: 1 MN/m}\n"
        "  c: {type: damper, from: ram, to: wall, c: 1 kN*s/m}\n"
        "simulate: {t_end: 100 ms, dt: 10 ms}\n"
    )
    out = tmp_path / "r.csv"
    assert main(["simulate", str(model), "--out", str(out)]) == 0
    r = np.genfromtxt(out, delimiter=",", names=True)
    assert np.allclose(r["ramf"], 1e6 * 2.0 * r["t"] + 1e3 * 2.0, rtol=1e-12)
    assert "max crush" not in capsys.readouterr().out  # nothing but the ram moves
