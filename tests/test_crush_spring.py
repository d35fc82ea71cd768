"""The crush-spring: a loading curve with elastic unloading, against closed forms.

A linear loading curve ``F = k1 d`` with unloading stiffness ``k_u`` is the bilinear
hysteresis loop: the car loads on ``k1`` to the maximum crush ``C = V sqrt(m/k1)`` at
``t_m = (pi/2) sqrt(m/k1)``, unloads on ``k_u`` and separates a quarter period of ``k_u`` later
with ``v = -F_max / sqrt(m k_u)``; the energy dissipated is the loop's area ``F_max d_p / 2``,
with the permanent crush ``d_p = C - F_max / k_u``.  A curve that ends at ``d1`` holds its last
force beyond: loading on ``k1`` to ``d1``, then at constant force (the elasto-plastic closed
form of tests/test_nonlinear.py), and the loop's area is ``F1 (C - d1/2) - F1^2 / (2 k_u)``.
"""

import json

import numpy as np
import pytest

import netsim
from netsim.cli import main

M, V, K1, KU = 873.0, 9.86, 4e5, 4e6
METHODS = ["auto", "LSODA", "RK45", "Radau", "BDF"]


def crush_net(curve, ku=KU):
    return (
        netsim.Network("crush")
        .mass("car", M, v0=V)
        .fixed("barrier")
        .add("zone", "crush-spring", "car", "barrier", curve=curve, k_unload=ku)
    )


def rel(method: str) -> float:
    return 1e-10 if method == "auto" else 1e-6


@pytest.mark.parametrize("method", METHODS)
def test_linear_loading_is_the_bilinear_loop(method):
    res = netsim.simulate(crush_net(([0.0, 2.0], [0.0, 2.0 * K1])), 0.3, dt=1e-4, method=method)
    C, t_m = V * np.sqrt(M / K1), np.pi / 2 * np.sqrt(M / K1)
    f_max = K1 * C
    t_s = t_m + np.pi / 2 * np.sqrt(M / KU)
    d_p = C - f_max / KU
    tr = res.transitions
    assert [(x.old, x.new) for x in tr] == [("loading", "unloading"), ("unloading", "open")]
    assert tr[0].time == pytest.approx(t_m, rel=rel(method))
    assert tr[1].time == pytest.approx(t_s, rel=rel(method))
    assert res.max_crush("car") == pytest.approx((C, t_m), rel=rel(method))
    assert res.rebound("car") == pytest.approx((-f_max / np.sqrt(M * KU), t_s), rel=rel(method))
    after = res.t > t_s
    assert np.all(res["zone.f"][after] == 0.0) and np.all(res["zone.mode"][after] == 2)
    assert res["zone.permanent_crush"][-1] == pytest.approx(d_p, rel=1e-6)
    assert res["zone.max_deflection"][-1] == pytest.approx(C, rel=1e-6)
    assert res.energy["dissipated"][-1] == pytest.approx(0.5 * f_max * d_p, rel=1e-6)
    # auto: LSODA on the (nonlinear) loading segment, exact on the unloading one
    assert res.energy_balance_error < (1e-8 if method == "auto" else 1e-6)


@pytest.mark.parametrize("method", ["auto", "Radau"])
def test_curve_held_beyond_its_end_is_elastic_plastic_loading(method):
    d1 = 0.2
    F1 = K1 * d1
    res = netsim.simulate(crush_net(([0.0, d1], [0.0, F1])), 0.3, dt=1e-4, method=method)
    w = np.sqrt(K1 / M)
    t1 = np.arcsin(d1 * w / V) / w
    v1 = V * np.cos(w * t1)
    t_m = t1 + v1 * M / F1
    C = d1 + M * v1**2 / (2 * F1)
    assert res.max_crush("car") == pytest.approx((C, t_m), rel=1e-6)
    assert res.rebound("car")[0] == pytest.approx(-F1 / np.sqrt(M * KU), rel=1e-6)
    area = F1 * (C - d1 / 2) - F1**2 / (2 * KU)
    assert res.energy["dissipated"][-1] == pytest.approx(area, rel=1e-6)
    assert res.energy_balance_error < 1e-6


def test_scale_multiplies_the_forces():
    net = (
        netsim.Network("crush")
        .mass("car", M, v0=V)
        .fixed("barrier")
        .add(
            "zone",
            "crush-spring",
            "car",
            "barrier",
            curve=([0, 2], [0, 2 * K1]),
            k_unload=KU,
            scale=2.0,
        )
    )
    res = netsim.simulate(net, 0.2, dt=1e-4)
    assert res.max_crush("car")[0] == pytest.approx(V * np.sqrt(M / (2 * K1)), rel=1e-9)


def test_json_and_summary_list_the_transitions(tmp_path, capsys):
    model = tmp_path / "crush.yaml"
    model.write_text(
        "name: crush\n"
        "nodes:\n  car: {mass: 873 kg, v0: 9.86 m/s}\n  barrier: {fixed: true}\n"
        "elements:\n  zone: {type: crush-spring, from: car, to: barrier, k_unload: 4 MN/m,\n"
        "         curve: {deflection: [0 m, 2 m], force: [0 kN, 800 kN]}}\n"
        "simulate: {t_end: 0.3 s, dt: 0.1 ms}\n"
    )
    out = tmp_path / "out.json"
    assert main(["simulate", str(model), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "2 mode transition(s)" in printed and "loading" in printed and "open" in printed
    data = json.loads(out.read_text())
    assert [(t["element"], t["old_mode"], t["new_mode"]) for t in data["transitions"]] == [
        ("zone", "loading", "unloading"),
        ("zone", "unloading", "open"),
    ]
    assert data["transitions"][0]["t"] == pytest.approx(np.pi / 2 * np.sqrt(M / K1), rel=1e-9)
    assert "zone.permanent_crush" in data and "zone.mode" in data


@pytest.mark.parametrize(
    "entry, message",
    [
        ("k_unload: 0 N/m", "elements.zone.k_unload: k_unload must be > 0"),
        ("k_unload: -4 MN/m", "elements.zone.k_unload: k_unload must be > 0"),
        (
            "k_unload: 4 MN/m, curve: {deflection: [0 m, 0.2 m, 0.1 m], force: [0 N, 1 N, 2 N]}",
            "elements.zone.curve",
        ),
        ("k_unload: 4 MN/m, curve: {deflection: [0 m], force: [0 N]}", "elements.zone.curve"),
        (
            "k_unload: 4 MN/m, curve: {deflection: [0 m, 1 m], force: [0 m, 1 m]}",
            "elements.zone.curve",
        ),
        ("k_unload: 4 MN/m, curve: {file: nowhere.csv}", "elements.zone.curve"),
    ],
)
def test_bad_crush_springs_are_one_line_errors(tmp_path, capsys, entry, message):
    model = tmp_path / "crush.yaml"
    curve = "" if "curve" in entry else ", curve: {deflection: [0 m, 1 m], force: [0 N, 1 kN]}"
    model.write_text(
        "name: crush\n"
        "nodes:\n  car: {mass: 873 kg, v0: 9.86 m/s}\n  barrier: {fixed: true}\n"
        f"elements:\n  zone: {{type: crush-spring, from: car, to: barrier, {entry}{curve}}}\n"
        "simulate: {t_end: 0.3 s, dt: 0.1 ms}\n"
    )
    assert main(["simulate", str(model)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"crush.yaml:6 {message}" in err, err


def test_an_unloading_softer_than_the_curve_is_refused():
    """k_unload below the largest secant scale F(d)/d would unload to zero force at a negative
    crush and give back more energy than the crush took (restitution above 1)."""
    with pytest.raises(netsim.NetsimError, match="below the curve's largest secant stiffness"):
        crush_net(([0.0, 0.2], [0.0, 2e5]), ku=1e5)
    crush_net(([0.0, 0.2], [0.0, 2e5]), ku=1e6)  # equal to the secant: a purely elastic unload


@pytest.mark.parametrize(
    "element, message",
    [
        (
            "{type: crush-spring, from: car, to: barrier, k_unload: 4 MN/m, "
            "curve: {file: curve.csv, force_col: F}}",
            "elements.zone.curve",
        ),
        ("{type: contact, from: car, to: barrier, k: 0 N/m}", "elements.zone.k: k must be > 0"),
        ("{type: contact, from: car, to: barrier, k: -1 kN/m}", "elements.zone.k: k must be > 0"),
    ],
)
def test_unknown_curve_columns_and_non_positive_contact_stiffness(
    tmp_path, capsys, element, message
):
    (tmp_path / "curve.csv").write_text("crush,force,branch\n0,0,loading\n0.5,2e5,loading\n")
    model = tmp_path / "crush.yaml"
    model.write_text(
        "name: crush\n"
        "nodes:\n  car: {mass: 873 kg, v0: 9.86 m/s}\n  barrier: {fixed: true}\n"
        f"elements:\n  zone: {element}\n"
        "simulate: {t_end: 0.3 s, dt: 0.1 ms}\n"
    )
    assert main(["simulate", str(model)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"crush.yaml:6 {message}" in err, err
    if "force_col" in element:
        assert "'F'" in err and "crush, force, branch" in err, err
