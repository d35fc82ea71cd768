"""Quantity strings (a strict grammar before pint) and the output-size estimate."""

import math
import time

import numpy as np
import pytest

import netsim
from netsim import sizes, units
from netsim.errors import NetsimError


@pytest.mark.parametrize(
    "text, unit, expected",
    [
        ("35 km/h", "m/s", 35 / 3.6),
        ("873 kg", "kg", 873.0),
        ("19.5 kN*s/m", "N*s/m", 19500.0),
        ("19.5 kN s/m", "N*s/m", 19500.0),
        ("19.5 kN·s/m", "N*s/m", 19500.0),
        ("80 ms", "s", 0.08),
        ("9.81 m/s^2", "m/s^2", 9.81),
        ("9.81 m/s**2", "m/s^2", 9.81),
        ("2 N/(m*s)", "kg/s^3", 2.0),
        ("3 1/s", "1/s", 3.0),
        ("4 m^-1", "1/m", 4.0),
        ("5 µm", "m", 5e-6),
        ("-3.5e-2 m", "m", -0.035),
        (".5 t", "kg", 500.0),
        ("10kg", "kg", 10.0),
        ("1e5", "N/m", 1e5),
        (2, "m", 2.0),
    ],
)
def test_quantities_within_the_grammar(text, unit, expected):
    assert units.to_si(text, unit) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(
    "text",
    [
        "10**10**10 kg",  # pint would evaluate the power tower for ever
        "10 kg**10**10",
        "2 kg^10",  # powers are small integers
        "1 " + "kg*" * 33_000 + "kg",  # a 100,000-character unit
        "1" + "0" * 100_000 + " kg",
        "1e5000 kg",
        "3 kg + 5 kg",
        "kg",
        "1 __import__('os')",
        "1 ((((kg))))",
        "1 (kg",
        "1 kg/",
        "1 2 kg",
        "nan kg",
    ],
)
def test_quantities_outside_the_grammar_are_refused_fast(text):
    start = time.perf_counter()
    with pytest.raises(NetsimError, match="quantity") as err:
        units.to_si(text, "kg")
    assert time.perf_counter() - start < 0.1
    assert len(str(err.value)) < 250  # the value is shortened in the message


def test_unit_errors_name_the_dimension_and_offset_units():
    with pytest.raises(NetsimError, match=r"'5 kg' has units of kg .*expected N/m"):
        units.to_si("5 kg", "N/m")
    with pytest.raises(NetsimError, match="unknown unit 'kilogramz'"):
        units.to_si("5 kilogramz", "kg")
    with pytest.raises(NetsimError, match="offset"):
        units.to_si("5 degC", "K")


def test_units_are_parsed_once(monkeypatch):
    units._factor.cache_clear()
    ureg = units.registry()
    calls = []
    real = ureg.parse_units

    def counting(text, *a, **k):
        calls.append(text)
        return real(text, *a, **k)

    monkeypatch.setattr(ureg, "parse_units", counting)
    for i in range(50):
        assert units.to_si(f"{i} kN*s/m", "N*s/m") == pytest.approx(1000.0 * i)
        assert units.to_si(f"{i} lbf", "N") == pytest.approx(4.4482216152605 * i)
    assert calls.count("kN*s/m") == 0  # a common unit: read without pint at all
    assert calls.count("lbf") == 1  # pint, once


# -- output size -------------------------------------------------------------------------------
def _network():
    return (
        netsim.Network("q")
        .mass("car", 250, v0=1)
        .node("joint")
        .fixed("wall")
        .damper("c", "car", "joint", c=4e3)
        .spring("k", "joint", "wall", k=16e3)
        .force("push", "car", F=10.0)
    )


@pytest.mark.parametrize(
    "dt, t_end", [(1e-3, 0.3), (7e-4, 0.3), (0.08, 0.26), (0.05, 0.3), (0.3, 0.3), (1e-4, 1.0)]
)
def test_estimated_rows_and_columns_are_what_a_run_writes(dt, t_end):
    net = _network()
    res = netsim.simulate(net, t_end, dt=dt)
    size = sizes.estimate_output(net, t_end, dt)
    assert size.known
    assert size.rows == len(res.t)
    assert size.columns == len(res.names)
    assert size.values == len(res.t) * (len(res.names) + len(res.energy))
    ode = netsim.reduce(netsim.assemble(net))
    assert sizes.estimate_output(ode, t_end, dt) == size
    assert sizes.estimate_output(net, t_end, t_eval=[0, 0.1, 0.2]).rows == 3


def test_solver_steps_are_estimated_from_the_fastest_time_scale():
    net = _network()
    # car: sqrt(m/k) has no spring at the car; m/c = 250/4e3; joint: c/k = 4e3/16e3
    assert sizes.fastest_time_scale(net) == pytest.approx(min(250 / 4e3, 4e3 / 16e3))
    ode = netsim.reduce(netsim.assemble(net))
    assert sizes.fastest_time_scale(ode) == pytest.approx(sizes.fastest_time_scale(net))
    spring = netsim.Network().mass("m", 2.0, v0=1).fixed("g").spring("k", "m", "g", k=800.0)
    tau = math.sqrt(2.0 / 800.0)
    assert sizes.fastest_time_scale(spring) == pytest.approx(tau)
    est = sizes.estimate_output(spring, 100 * tau)
    assert not est.known
    for method in ("LSODA", "Radau", "RK45", "DOP853"):
        steps = len(netsim.simulate(spring, 100 * tau, method=method).t)
        assert steps <= est.rows, method  # conservative for the time-steppers


def test_the_limit_and_max_rows():
    small = sizes.OutputSize(1000, 11)
    sizes.check_output(small)
    big = sizes.OutputSize(10**6, 11)
    with pytest.raises(NetsimError, match=r"1,000,000 rows x 11 columns = 16,000,000 values, "):
        sizes.check_output(big)
    sizes.check_output(big, max_rows=10**6)
    with pytest.raises(NetsimError, match="above the 999,999 rows allowed by --max-rows"):
        sizes.check_output(big, max_rows=999_999)
    with pytest.raises(NetsimError, match="give dt"):
        sizes.check_output(sizes.OutputSize(10**7, 11, known=False))
    # no float overflow for absurd steps
    assert sizes.estimate_output(_network(), 1e300, 5e-324).rows == 10**18
    assert np.isfinite(sizes.estimate_output(_network(), 0.3, 1e-15).bytes)


def test_common_units_are_read_without_pint_and_agree_with_it():
    """The table of common units (netsim.units._SIMPLE) against pint itself, on random
    products, quotients and powers of them, in random targets; and anything else (a unit not
    in the table, parentheses, a wrong dimension) is left to pint."""
    import random

    from netsim import units

    ureg = units.registry()
    names = sorted(units._SIMPLE)
    targets = ["", "kg", "m", "s", "N", "N/m", "N*s/m", "m/s", "m/s^2", "J", "1/s", "N*s^2/m"]
    rng = random.Random(7)
    checked = 0
    for _ in range(3000):
        parts = [rng.choice(names) + rng.choice(["", "", "^2", "**3", "^-1"]) for _ in range(3)]
        ops = [rng.choice(["*", "/", " "]) for _ in range(2)]
        text = parts[0] + ops[0] + parts[1] + ops[1] + parts[2]
        for target in targets:
            fast = units._fast_factor(text, target)
            if fast is None:
                continue
            goal = ureg.parse_units(target) if target else ureg.dimensionless
            ref = ureg.Quantity(1.0, ureg.parse_units(text)).to(goal).magnitude
            assert fast == pytest.approx(ref, rel=1e-12), (text, target)
            checked += 1
    assert checked > 100
    assert units._fast_factor("g", "m/s^2") == 9.80665  # the gravity where an acceleration goes
    assert units._fast_factor("g", "kg") == 1e-3  # the gram elsewhere
    assert units._fast_factor("kg", "m") is None  # a wrong dimension: pint words the message
    assert units._fast_factor("(kN*s)/m", "N*s/m") is None
    assert units._fast_factor("lbf", "N") is None


def test_a_model_in_common_units_never_builds_pint(tmp_path):
    """Building pint's registry is half a second of a small model's cold start."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    code = (
        "import sys, netsim.cli\n"
        "netsim.cli.main(['simulate', sys.argv[1]])\n"
        "print('pint' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(root / "models" / "maxwell.yaml")],
        capture_output=True,
        text=True,
        env={**__import__("os").environ, "PYTHONPATH": str(root)},
        check=True,
    ).stdout
    assert out.strip().endswith("False"), out
