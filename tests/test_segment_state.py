"""A run over mode segments must leave the reduced network as it was given.

Two bugs in the run loop (netsim/solve.py, netsim/results.py; found while building
models/barrier-crush-10146.yaml, fixed; these are their regression tests):

* ``Results.from_segments`` sets every modal group's held state (its mode, a crush-spring's
  largest and permanent crush) to each segment's in turn, and leaves the last one's, after
  ``_run_segments`` has restored them: a second run of the same ReducedODE starts in the
  modes where the first one ended (a crush-spring "open" at 0.73 m of permanent crush).
* ``_run_segments`` caches the caller's ReducedODE under its starting modes; a run that comes
  back to those modes (a contact with a clearance: open, closed, open) restarts it, which
  overwrites its ``y0`` with the state reached.

The retry of ``simulate(method="auto")`` (Radau at rtol 1e-10, after a result fails its energy
check) runs the same ReducedODE again, so it silently starts from the first attempt's end: the
barrier-crush-10146 model at rtol 1e-7 reported a maximum crush of 1.167 m instead of 0.7508 m.

References are closed forms, not netsim: a mass m at V0 on a linear loading curve K unloading
along K2 reaches C = V0 sqrt(m/K) at t_m = (pi/2) sqrt(m/K) and separates (pi/2) sqrt(m/K2)
later at -V0 sqrt(K/K2); on a contact of stiffness K behind a clearance g it closes at g/V0
and opens pi sqrt(m/K) later.
"""

import numpy as np
import pytest
import yaml

import netsim.solve
from netsim.assemble import assemble
from netsim.reduce import reduce
from netsim.solve import simulate
from netsim.spec import from_dict

M, V0, K, K2, GAP = 1000.0, 10.0, 1.0e6, 4.0e6, 0.1  # kg, m/s, N/m, N/m, m
C = V0 * np.sqrt(M / K)
T_M = np.pi / 2 * np.sqrt(M / K)
T_SEP = T_M + np.pi / 2 * np.sqrt(M / K2)

CRUSH = f"""
name: bilinear
nodes:
  car: {{mass: {M} kg, v0: {V0} m/s}}
  wall: {{fixed: true}}
elements:
  crush: {{type: crush-spring, from: car, to: wall, k_unload: {K2} N/m,
          curve: {{deflection: [0 m, 1 m], force: [0 N, {K} N]}}}}
simulate: {{t_end: 0.2 s}}
"""
GAPPED = f"""
name: gapped
nodes:
  car: {{mass: {M} kg, v0: {V0} m/s}}
  wall: {{fixed: true}}
elements:
  contact: {{type: contact, from: car, to: wall, k: {K} N/m, gap: {GAP} m}}
simulate: {{t_end: 0.2 s}}
"""


def reduced(text: str):
    return reduce(assemble(from_dict(yaml.safe_load(text), "model.yaml", None).network()))


def separation(res, element: str) -> float:
    return next(tr.time for tr in res.transitions if tr.element == element and tr.new == "open")


def test_one_run_matches_the_closed_form():
    """The reference for the xfails below: a first run is right."""
    res = simulate(reduced(CRUSH), 0.2, dt=1e-3)
    assert res.max_crush("car")[0] == pytest.approx(C, rel=1e-7)
    assert separation(res, "crush") == pytest.approx(T_SEP, rel=1e-7)


def test_a_second_run_of_the_same_network_starts_from_its_initial_modes():
    ode = reduced(CRUSH)
    simulate(ode, 0.2, dt=1e-3)
    again = simulate(ode, 0.2, dt=1e-3)
    assert [tr.old for tr in again.transitions][:1] == ["loading"]
    assert again.max_crush("car")[0] == pytest.approx(C, rel=1e-7)


def test_a_run_that_returns_to_its_starting_modes_leaves_y0_alone():
    ode = reduced(GAPPED)
    y0 = ode.y0.copy()
    res = simulate(ode, 0.2, dt=1e-3)
    closed = next(tr.time for tr in res.transitions if tr.new == "closed")
    assert closed == pytest.approx(GAP / V0, rel=1e-9)
    assert separation(res, "contact") - closed == pytest.approx(np.pi * np.sqrt(M / K), 1e-7)
    assert np.array_equal(ode.y0, y0)


def test_the_retry_of_auto_starts_from_the_initial_state(monkeypatch):
    real, calls = netsim.solve._fails, []

    def first_attempt_fails(res, *args):
        # as an energy check fails on a measured curve at a loose rtol
        calls.append(res.info["method"])
        return "forced" if len(calls) == 1 else real(res, *args)

    monkeypatch.setattr(netsim.solve, "_fails", first_attempt_fails)
    res = simulate(reduced(CRUSH), 0.2, dt=1e-3)
    assert len(calls) == 2 and "fallback" in res.info
    assert res.max_crush("car")[0] == pytest.approx(C, rel=1e-7)
    assert separation(res, "crush") == pytest.approx(T_SEP, rel=1e-7)
