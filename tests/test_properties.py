"""Property tests over random linear networks, random output grids and run lengths.

Every example is checked against a reference that does not use netsim's reduction or solver
(``random_networks.reference``: the test's own elimination of the zero-mass nodes, and
scipy.linalg.expm at each requested instant), or against a second integration method.
"""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from random_networks import reference, specs

import netsim

CI = os.environ.get("CI") == "true"
PROFILE = dict(
    deadline=None,
    derandomize=CI,  # CI runs the same examples every time; a local run explores new ones
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@st.composite
def output_requests(draw):
    """(t_end, dt, t_eval): a random run length and either a random dt (not dividing t_end)
    or a random non-uniform t_eval."""
    t_end = 10 ** draw(st.floats(-2.5, np.log10(0.3)))
    if draw(st.booleans()):
        dt = t_end / draw(st.floats(3.0, 400.0))
        return t_end, dt, None
    pts = draw(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=25))
    return t_end, None, sorted({p * t_end for p in pts})


@settings(max_examples=25, **PROFILE)
@given(
    spec=specs(mass=(1.0, 2000.0), spring=(1e3, 1e6), damper=(1.0, 1e4)), request=output_requests()
)
def test_exact_and_lsoda_agree_at_every_requested_instant(spec, request):
    t_end, dt, t_eval = request
    net = spec.network()
    try:
        ex = netsim.simulate(net, t_end, dt=dt, t_eval=t_eval, method="exact")
    except netsim.ReductionError:
        assume(False)
    # tight tolerances: LSODA's global error grows with the number of periods in the run
    ls = netsim.simulate(net, t_end, dt=dt, t_eval=t_eval, method="LSODA", rtol=1e-11, atol=1e-14)
    assert np.array_equal(ex.t, ls.t)
    if t_eval is not None:
        assert np.array_equal(ex.t, np.asarray(t_eval))
    else:
        assert ex.t[-1] == t_end and np.allclose(np.diff(ex.t)[:-1], dt, rtol=1e-9)
    # relative to the network's largest displacement over the run (the independent reference
    # on a grid): a node that hardly moves, or an instant near 0, has no scale of its own
    ref = reference(spec, np.concatenate([ex.t, np.linspace(0.0, t_end, 201)]))
    assert ref is not None
    X = ref[0][:, : len(ex.t)]
    scale = max(np.max(np.abs(ref[0])), 1e-300)
    for i, name in enumerate(spec.names()):
        assert np.max(np.abs(ex[f"{name}.x"] - ls[f"{name}.x"])) <= 1e-7 * scale, name
        assert np.max(np.abs(ex[f"{name}.x"] - X[i])) <= 1e-9 * scale, name


@settings(max_examples=30, **PROFILE)
@given(spec=specs(max_masses=4), t_end=st.floats(0.02, 1.0))
def test_largest_crush_is_the_maximum_of_a_dense_sample(spec, t_end):
    """Every node's reported maximum crush is at least the maximum of a dense sample of the
    exact solution (the test's own expm; the sample also resolves transients far shorter than
    the run, on a geometric grid from 1e-9 t_end), and it is the solution's value at the
    reported time: nothing larger was missed, nothing was invented."""
    net = spec.network()
    names = spec.names()
    try:
        res = netsim.simulate(net, t_end, max_crush_of=names)
    except netsim.NetsimError:
        assume(False)
    times = np.union1d(np.linspace(0.0, t_end, 4001), np.geomspace(1e-9 * t_end, t_end, 2000))
    at = np.array([res.max_crush(name)[1] for name in names])
    ref = reference(spec, np.concatenate([times, at]))
    assume(ref is not None)
    X, X_at = ref[0][:, : len(times)], ref[0][:, len(times) :]
    for i, name in enumerate(names):
        C, t_c = res.max_crush(name)
        scale = max(np.max(np.abs(X[i])), 1e-12)
        assert C >= np.max(X[i]) - 1e-9 * scale, name  # nothing larger was missed
        assert C == pytest.approx(X_at[i, i], abs=1e-9 * scale), name  # the value there
        assert 0.0 <= t_c <= t_end


@settings(max_examples=200, **PROFILE)
@given(
    spec=specs(mass=(1e-3, 1e4), spring=(1e2, 1e8), damper=(1e-1, 1e6)),
    t_end=st.floats(1e-3, 10.0),
    n_out=st.integers(2, 30),
)
def test_default_path_is_right_or_says_why(spec, t_end, n_out):
    """The campaign of issue 8, wider: the default path either agrees with the independent
    reference (motion to 1e-6 of the largest displacement, energy account to 1e-6 of E0) or
    fails with a NetsimError.  It never returns a wrong or non-finite answer."""
    net = spec.network()
    t_eval = np.linspace(0.0, t_end, n_out)
    try:
        res = netsim.simulate(net, t_end, t_eval=t_eval)
    except netsim.NetsimError as exc:
        assert str(exc)  # a message, which the CLI prints on one line
        return
    # the scale of the run's displacements, on a grid that also resolves an early transient
    probe = np.concatenate([np.geomspace(1e-9 * t_end, t_end, 300), np.linspace(0, t_end, 300)])
    ref = reference(spec, np.concatenate([res.t, probe]))
    assert ref is not None, "netsim solved a network whose balances are singular"
    X, dissipated, e0 = ref[0][:, : len(res.t)], ref[2][: len(res.t)], ref[3]
    scale = max(np.max(np.abs(ref[0])), 1e-300)
    for i, name in enumerate(spec.names()):
        assert np.all(np.isfinite(res[f"{name}.x"]))
        assert np.max(np.abs(res[f"{name}.x"] - X[i])) <= 1e-6 * scale, name
    assert np.max(np.abs(res.energy["dissipated"] - dissipated)) <= 1e-6 * e0 + 1e-300


@settings(max_examples=12, **PROFILE)
@given(
    spec=specs(
        mass=(1.0, 2000.0), spring=(1e3, 1e6), damper=(1.0, 1e4), max_masses=20, max_zero=10
    ),
    t_end=st.floats(0.01, 0.3),
    n_out=st.integers(2, 40),
)
def test_networks_of_up_to_30_nodes(spec, t_end, n_out):
    """Random linear networks of up to 30 nodes (20 masses, 10 zero-mass nodes, cycles and
    parallel elements): the exact path and a time-stepper agree with the independent reference
    at every requested instant and their energy balances close; a network netsim refuses is
    one whose zero-mass balances the reference also finds singular, and the refusal names
    nodes."""
    net = spec.network()
    times = np.sort(
        np.concatenate([[0.0, t_end], np.random.default_rng(n_out).uniform(0, t_end, n_out)])
    )
    ref = reference(spec, times)
    try:
        ex = netsim.simulate(net, t_end, t_eval=times, method="exact")
    except netsim.ReductionError as exc:
        assert exc.nodes, str(exc)
        assert ref is None, f"refused a network the reference solves: {exc}"
        return
    assert ref is not None, "netsim solved a network whose balances are singular"
    st_ = netsim.simulate(net, t_end, t_eval=times, method="BDF", rtol=1e-10, atol=1e-13)
    X = ref[0]
    scale = max(np.max(np.abs(X)), 1e-300)
    for i, name in enumerate(spec.names()):
        assert np.max(np.abs(ex[f"{name}.x"] - X[i])) <= 1e-9 * scale, name
        assert np.max(np.abs(st_[f"{name}.x"] - X[i])) <= 1e-6 * scale, name
    assert ex.energy_balance_error < 1e-9 and st_.energy_balance_error < 1e-6
