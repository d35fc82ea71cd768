"""The occupant model (issue 10): models/occupant-10146.yaml runs from its file on the measured
pulse, its vehicle moves exactly as ``netsim pulse`` processes curve 93, and the figures it
reports (chest deceleration, forward excursion relative to the vehicle, restraint contact
time) agree with independent computations from the pulse and the output columns.  The 3 ms
clip is also checked against its closed form on a half-sine."""

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import brentq

import netsim
from netsim.cli import main
from netsim.results import cumulative_clip

ROOT = Path(__file__).parents[1]
MODEL = ROOT / "models" / "occupant-10146.yaml"
DATA = ROOT / "data" / "nhtsa-10146" / "v10146.EV5"
V0 = 57.09 / 3.6  # m/s, the model's (and the EV5 header's) impact speed
SLACK = 0.05  # m


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One run of the model file through the CLI: (columns, netsim pulse's CSV, the JSON
    output, what simulate printed)."""
    out = tmp_path_factory.mktemp("occupant")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["simulate", str(MODEL), "--out", str(out / "r.json")]) == 0
    argv = ["pulse", str(DATA), "--curve", "93", "--cfc", "60", "--out", str(out / "p.csv")]
    assert main(argv) == 0
    res = json.loads((out / "r.json").read_text())
    r = {k: np.array(v) for k, v in res.items() if isinstance(v, list) and k != "transitions"}
    p = np.genfromtxt(out / "p.csv", delimiter=",", names=True)
    return r, p, res, printed.getvalue()


def test_the_vehicle_moves_as_netsim_pulse_processes_curve_93(run):
    r, p, _, _ = run
    on = np.isin(np.round(p["t_s"], 9), np.round(r["t"], 9))
    assert on.sum() == len(r["t"])  # every output time is a pulse sample
    assert np.max(np.abs(r["vehicle.x"] - p["x_m"][on])) < 1e-9
    assert np.max(np.abs(r["vehicle.v"] - p["v_ms"][on])) < 1e-9


def test_restraint_contact_time_is_where_the_free_occupant_takes_up_the_slack(run):
    """Before contact nothing acts on the occupant: x = V0 t.  The belt closes where
    V0 t - x_vehicle(t) = slack, x_vehicle from netsim pulse's own x and v (a cubic Hermite
    between its samples)."""
    _, p, res, _ = run
    x_veh = CubicHermiteSpline(p["t_s"], p["x_m"], p["v_ms"])
    t_ref = brentq(lambda t: V0 * t - x_veh(t) - SLACK, 1e-3, 0.1, xtol=1e-14)
    closings = [tr for tr in res["transitions"] if tr["element"] == "belt"]
    assert closings[0]["old_mode"] == "open" and closings[0]["new_mode"] == "closed"
    assert closings[0]["t"] == pytest.approx(t_ref, abs=1e-7)  # 0.1 us; the time-stepper's rtol
    assert 0.025 < t_ref < 0.04


def test_forward_excursion_is_the_largest_occupant_travel_relative_to_the_vehicle(run):
    r, _, res, _ = run
    rel = r["occupant.x"] - r["vehicle.x"]  # both start at 0
    reported = res["summary"]["belt"]["max_crush"]
    # located between the output times, so at least the sampled largest and within what a
    # parabola through the samples allows (dt = 0.1 ms)
    i = int(np.argmax(rel))
    assert rel[i] <= reported <= rel[i] + 1e-6
    assert res["summary"]["belt"]["t_max_crush"] == pytest.approx(r["t"][i], abs=1e-4)
    assert 0.3 < reported < 0.7  # m: slack plus the belt's stretch, a plausible excursion


def test_chest_deceleration_peak_and_3ms_clip_from_the_occupant_acceleration(run):
    r, _, res, _ = run
    s = res["summary"]["occupant"]
    dec = -r["occupant.a"]
    assert s["peak_decel"] == np.max(dec) and s["t_peak_decel"] == r["t"][np.argmax(dec)]
    # the clip by brute force: the 3 ms-th longest time above, on a fine resampling
    tf = np.linspace(r["t"][0], r["t"][-1], 2_000_001)
    fine = np.sort(np.interp(tf, r["t"], dec))[::-1]
    k = int(round(3e-3 / (tf[1] - tf[0])))
    assert s["clip_3ms"] == pytest.approx(fine[k], abs=1e-3 * np.max(dec) / 9.80665)
    assert s["clip_3ms"] < s["peak_decel"]


def test_the_summary_names_the_three_figures_as_the_readme_shows(run):
    *_, printed = run
    summary, wrote = printed.rsplit("wrote ", 1)
    assert "r.json (2001 rows" in wrote
    readme = (ROOT / "README.md").read_text()
    shown = readme.split("$ netsim simulate models/occupant-10146.yaml\n", 1)[1].split("```")[0]
    assert summary == shown
    assert "peak decel [g]" in summary and "3 ms clip [g]" in summary
    assert "\nbelt " in summary  # the excursion's row
    assert "belt            open          closed" in summary


@pytest.mark.parametrize("T", [0.02, 0.08])
def test_3ms_clip_of_a_half_sine_is_its_closed_form(T):
    """A free mass pushed by a half-sine force decelerates as a half-sine, -a = A sin(pi t/T):
    it is above L for T (1 - 2 asin(L/A) / pi), which is 3 ms at L = A cos(3 pi ms / (2 T))."""
    A, m = 300.0, 2.0  # m/s^2, kg
    net = netsim.Network("push").mass("m", m, v0=5.0)
    net.force("F", "m", F={"shape": "half-sine", "amplitude": f"{-A * m} N", "duration": f"{T} s"})
    res = netsim.simulate(net, T + 0.01, dt=T / 2000)
    assert res.clip("m") == pytest.approx(A * np.cos(3e-3 * np.pi / (2 * T)), rel=1e-5)
    peak, t_peak = res.peak_decel("m")
    assert peak == pytest.approx(A, rel=1e-6) and t_peak == pytest.approx(T / 2, abs=T / 2000)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-50, 50), min_size=2, max_size=40),
    st.floats(1e-4, 1e-2),
    st.floats(0.05, 0.95),
)
def test_cumulative_clip_against_brute_force(values, dt, share):
    t = np.arange(len(values)) * dt
    s = np.array(values)
    duration = share * t[-1]
    level = cumulative_clip(t, s, duration)
    # the definition: the largest level above which the signal spends the duration (the
    # time above may jump at a plateau, so test both sides of the level)
    tf = np.linspace(0, t[-1], 400_001)
    fine = np.interp(tf, t, s)
    grid = t[-1] / 400_000
    eps = 1e-6 * (np.ptp(s) + 1.0)
    assert np.mean(fine >= level - eps) * t[-1] >= duration - 2 * grid
    assert np.mean(fine >= level + eps) * t[-1] <= duration + 2 * grid


def test_cumulative_clip_of_a_record_shorter_than_the_duration_is_nan():
    assert np.isnan(cumulative_clip(np.array([0.0, 1e-3]), np.array([1.0, 2.0]), 3e-3))
