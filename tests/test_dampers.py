"""The power-law damper and the force-velocity table damper against closed forms: a mass
coasting on the damper alone, ``m v' = -f(v)``; a table's forms, checks and bad input."""

import json

import numpy as np
import pytest

import netsim
from netsim import spec
from netsim.cli import main

M, V0 = 50.0, 10.0  # kg, m/s
TOL = dict(rtol=1e-11, atol=1e-13)


def coast(law: str, t_end: float, dt: float = 1e-4, **params) -> netsim.Results:
    net = netsim.Network("coast").mass("car", M, v0=V0).fixed("wall")
    net.add("d", law, "car", "wall", **params)
    return netsim.simulate(net, t_end, dt=dt, **TOL)


def test_quadratic_damper():
    """p = 2: m v' = -c v^2, so v = v0 / (1 + c v0 t / m), x = (m / c) ln(1 + c v0 t / m)."""
    c = 20.0
    res = coast("power-damper", 1.0, c=c, p=2.0)
    s = 1 + c * V0 * res.t / M
    assert np.max(np.abs(res["car.v"] - V0 / s)) < 1e-9 * V0
    assert np.max(np.abs(res["car.x"] - M / c * np.log(s))) < 1e-9
    assert np.allclose(res["d.f"], c * res["car.v"] ** 2, rtol=1e-12)
    assert res.energy["dissipated"][-1] == pytest.approx(0.5 * M * (V0**2 - (V0 / s[-1]) ** 2))
    assert res.energy_balance_error < 1e-9


def test_square_root_damper_stops_in_finite_time():
    """p = 1/2: d(sqrt v)/dt = -c / (2 m), so v = (sqrt(v0) - c t / (2 m))^2 until it stops at
    t* = 2 m sqrt(v0) / c, having gone x* = 2 m v0^(3/2) / (3 c); it stays there (the law is
    linear below 1e-6 m/s, which moves the stop by ~1e-10 m)."""
    c = 500.0
    t_stop = 2 * M * np.sqrt(V0) / c
    res = coast("power-damper", 2 * t_stop, dt=1e-3, c=c, p=0.5)
    t = res.t[res.t < 0.99 * t_stop]
    v = (np.sqrt(V0) - c * t / (2 * M)) ** 2
    x = 2 * M / (3 * c) * (V0**1.5 - (np.sqrt(V0) - c * t / (2 * M)) ** 3)
    x_stop = 2 * M * V0**1.5 / (3 * c)
    assert np.max(np.abs(res["car.v"][: len(t)] - v)) < 1e-8 * V0
    assert np.max(np.abs(res["car.x"][: len(t)] - x)) < 1e-8 * x_stop
    after = res.t > 1.01 * t_stop
    assert np.all(np.abs(res["car.v"][after]) < 1e-6)
    assert np.allclose(res["car.x"][after], x_stop, rtol=1e-9)
    assert res.energy_balance_error < 1e-9


def test_linear_power_law_and_linear_table_are_the_linear_damper():
    c = 400.0
    exact = V0 * np.exp(-c * np.arange(0, 0.5 + 1e-12, 1e-3) / M)
    power = coast("power-damper", 0.5, dt=1e-3, c=c, p=1.0)
    table = coast("damper-table", 0.5, dt=1e-3, table=([-1.0, 0.0, 2.0], [-c, 0.0, 2 * c]))
    for res in (power, table):
        assert np.max(np.abs(res["car.v"] - exact)) < 1e-9 * V0
        assert res.energy_balance_error < 1e-9


def test_two_slope_table_interpolated_and_extrapolated():
    """Slope c2 from v1 = 2 m/s up, c1 below: f = c2 v + b with b = (c1 - c2) v1 above v1
    (the table ends at 5 m/s, v0 = 10 m/s: extrapolated there), so
    v = (v0 + b/c2) exp(-c2 t/m) - b/c2 down to v1 at t1, then v = v1 exp(-c1 (t - t1)/m)."""
    c1, c2, v1 = 800.0, 200.0, 2.0
    table = {
        "rate": ["-1 m/s", "0 m/s", f"{v1} m/s", "18 km/h"],
        "force": [-c1, 0.0, c1 * v1, f"{(c1 * v1 + c2 * 3) / 1e3} kN"],
    }
    res = coast("damper-table", 0.5, dt=1e-4, table=table)
    b = (c1 - c2) * v1
    t1 = M / c2 * np.log((V0 + b / c2) / (v1 + b / c2))
    t = res.t
    v = np.where(
        t < t1,
        (V0 + b / c2) * np.exp(-c2 * t / M) - b / c2,
        v1 * np.exp(-c1 * (t - t1) / M),
    )
    assert np.max(np.abs(res["car.v"] - v)) < 1e-8 * V0
    assert res.energy_balance_error < 1e-9


def test_table_rebound_side_and_a_csv_in_other_units(tmp_path):
    """A rebound (extension) stroke uses the negative side of the table: a mass moving away
    from the wall at 10 m/s on a table read from a CSV in km/h and kN."""
    (tmp_path / "damper.csv").write_text("v_kmh,F_kN\n-72,-8\n0,0\n36,2\n")
    (tmp_path / "m.yaml").write_text(
        "name: rebound\n"
        "nodes:\n"
        "  car: {mass: 50 kg, v0: -10 m/s}\n"
        "  wall: {fixed: true}\n"
        "elements:\n"
        "  d:\n"
        "    type: damper-table\n"
        "    from: car\n"
        "    to: wall\n"
        "    table: {file: damper.csv, rate_col: v_kmh, force_col: F_kN, rate_unit: km/h, "
        "force_unit: kN}\n"
        "simulate: {t_end: 0.2 s, dt: 1 ms, rtol: 1e-11, atol: 1e-13}\n"
    )
    model = spec.load(tmp_path / "m.yaml")
    table = model.network().elements["d"].params["table"]
    assert np.allclose(table, [[-20.0, 0.0, 10.0], [-8e3, 0.0, 2e3]], rtol=1e-14)
    res = netsim.simulate(model.network(), 0.2, dt=1e-3, **TOL)
    c = 400.0  # 8 kN at 20 m/s
    assert np.max(np.abs(res["car.v"] - (-V0) * np.exp(-c * res.t / M))) < 1e-9 * V0
    assert np.all(res["d.f"] < 0)  # extension: the damper pulls (compression positive)
    # a network from Python written as a model file: the table inline, read back the same
    written = spec.from_network(model.network(), 0.2).to_dict()
    assert written["elements"]["d"]["table"] == {
        "rate": table[0].tolist(),
        "force": table[1].tolist(),
    }
    again = spec.from_dict(written, "<again>")
    assert np.array_equal(again.network().elements["d"].params["table"], table)


def test_schema_names_the_rate_table_form(capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)["$defs"]["DamperTableSpec"]["properties"]
    forms = schema["table"]["oneOf"]
    assert [f["title"] for f in forms] == ["inline table", "table from a CSV file"]
    assert set(forms[0]["properties"]) == {"rate", "force"}
    assert set(forms[1]["properties"]) == {
        "file",
        "rate_col",
        "force_col",
        "rate_unit",
        "force_unit",
    }


MODEL = """\
name: table
nodes:
  car: {mass: 50 kg, v0: 10 m/s}
  wall: {fixed: true}
elements:
  d:
    type: damper-table
    from: car
    to: wall
    table: {rate: [-1 m/s, 0 m/s, 1 m/s], force: [-1 kN, 0 N, 2 kN]}
simulate: {t_end: 0.1 s, dt: 1 ms}
"""


@pytest.mark.parametrize(
    "old, new, expected",
    [
        (
            "[-1 kN, 0 N, 2 kN]",
            "[-1 kN, 0 N, -2 kN]",
            "table.yaml:10 elements.d.table.force[2]: forces must never decrease: point 2 has "
            "-2000 N after 0 N",
        ),
        (
            "[-1 kN, 0 N, 2 kN]",
            "[-1 kN, 1 N, 2 kN]",
            "table.yaml:10 elements.d.table.force[1]: the force at rate 0 m/s is 1 N",
        ),
        (
            "[-1 m/s, 0 m/s, 1 m/s]",
            "[-1 m/s, 1 m/s, 0 m/s]",
            "table.yaml:10 elements.d.table.rate[2]: rates must be strictly increasing",
        ),
        (
            "[-1 m/s, 0 m/s, 1 m/s]",
            "[-1 m, 0 m/s, 1 m/s]",
            "table.yaml:10 elements.d.table.rate[0]: '-1 m' has units of m",
        ),
        (
            "{rate: [-1 m/s, 0 m/s, 1 m/s], force: [-1 kN, 0 N, 2 kN]}",
            "{deflection: [0 m, 1 m], force: [0 N, 2 kN]}",
            "table.yaml:10 elements.d.table.deflection: unknown key 'deflection' in a table",
        ),
        (
            "{rate: [-1 m/s, 0 m/s, 1 m/s], force: [-1 kN, 0 N, 2 kN]}",
            "5 kN",
            "table.yaml:10 elements.d.table: a table is a mapping: {rate: ",
        ),
    ],
)
def test_bad_tables(tmp_path, capsys, old, new, expected):
    path = tmp_path / "table.yaml"
    path.write_text(MODEL.replace(old, new))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert expected in err, err


@pytest.mark.parametrize(
    "params, expected",
    [
        (dict(c=10.0, p=0.0), "p must be > 0"),
        (dict(c=-1.0, p=1.0), "c must be > 0"),
    ],
)
def test_bad_power_law(params, expected):
    net = netsim.Network().mass("car", M).fixed("wall")
    with pytest.raises(netsim.NetsimError, match=expected):
        net.add("d", "power-damper", "car", "wall", **params)


def test_bad_table_in_python():
    net = netsim.Network().mass("car", M).fixed("wall")
    with pytest.raises(netsim.NetsimError, match=r"table\.force\[1\]: forces must never decrease"):
        net.add("d", "damper-table", "car", "wall", table=([0.0, 1.0, 2.0], [0.0, -1.0, 3.0]))
