"""The Hunt-Crossley and Lankarani-Nikravesh contact laws: the coefficient of restitution of a
drop against the value their damping was computed from, and against the test's own solve of
each law; the velocity at impact taken afresh at a second closing; the early opening where the
law would pull; the energy account; bad input.

Tolerance on the restitution, from the papers.  Hunt and Crossley (1975) obtain their damping
``3 (1 - e) / (2 v_i)`` by linearising in ``1 - e`` (valid for ``e`` near 1); Lankarani and
Nikravesh (1990) obtain ``3 (1 - e^2) / (4 v_i)`` from an energy balance that assumes the
energy lost small against the largest elastic energy (``e`` near 1, which they state).  Both are
exact to first order in ``1 - e``, so the restitution a free impact produces is
``e + O((1 - e)^2)``: the test allows ``1.5 (1 - e)^2`` (the coefficient is 0.90 / 0.95 for
Hunt-Crossley and 1.32 / 1.40 for Lankarani-Nikravesh at e = 0.9 / 0.95 with the Hertz exponent,
by the independent solve below), and checks that the error falls by the factor ~4 of a
second-order error from e = 0.9 to 0.95.  A damping wrong at first order (a factor off, a stale
velocity at impact) misses by ~(1 - e) and fails.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import netsim
from netsim.cli import main

LAWS = {  # D v_i as each paper defines it
    "hunt-crossley": lambda e: 1.5 * (1 - e),
    "lankarani-nikravesh": lambda e: 0.75 * (1 - e * e),
}
M, K, N = 2.0, 4e9, 1.5  # kg, N/m^1.5, Hertz
V0 = 1.5  # m/s
TOL = dict(rtol=1e-11, atol=1e-14)


def reference(law, e, force=0.0, x0=0.0, v0=V0, t_end=1.0, bounces=1, first_only=False):
    """The test's own event-driven solve of a ball (mass M at x, wall at 0) on the law, with a
    constant force ``force`` [N] along +x: per contact (closing time, velocity, opening time,
    velocity, penetration).  The velocity at impact is the one at each closing
    (``first_only``: the first one for every contact, the mistake the element must not
    make)."""
    out, t, y, v_i = [], 0.0, np.array([x0, v0]), None
    while len(out) < bounces:
        if y[0] < 0 or y[1] <= 0:  # flight until the ball reaches the wall
            s = solve_ivp(lambda t, y: [y[1], force / M], (t, t_end), y, events=_touch, **TOL)
            if not len(s.t_events[0]):
                break
            t, y = s.t_events[0][0], np.array([0.0, s.y_events[0][0][1]])
        v_i = y[1] if (v_i is None or not first_only) else v_i
        closing = (t, y[1])
        t, y = _contact(LAWS[law](e) / v_i, force, t, y, t_end)
        out.append((*closing, t, *y[::-1]))
    return out


def _touch(t, y):
    return y[0]


_touch.terminal, _touch.direction = True, 1.0


def _contact(D, force, t, y, t_end):
    """Integrate one contact with damping D from (t, y) to where p or 1 + D p' falls through
    zero: (time, state there)."""

    def rhs(t, y):
        p = max(y[0], 0.0)
        return [y[1], (force - K * p**N * (1 + D * y[1])) / M]

    def apart(t, y):
        return y[0]

    def pulls(t, y):
        return 1 + D * y[1]

    apart.terminal = pulls.terminal = True
    apart.direction = pulls.direction = -1.0
    s = solve_ivp(rhs, (t, t_end), y, events=[apart, pulls], method="DOP853", **TOL)
    t_hit, k = min((te[0], k) for k, te in enumerate(s.t_events) if len(te))
    return t_hit, s.y_events[k][0]


def ball(law, e, x0=0.0, v0=V0, force=None, **kw):
    net = netsim.Network("drop").mass("ball", M, x0=x0, v0=v0).fixed("wall")
    net.add("c", law, "ball", "wall", k=K, n=N, e=e, **kw)
    if force is not None:
        net.force("push", "ball", F=force)
    return net


@pytest.mark.parametrize("law", sorted(LAWS))
def test_restitution_of_a_drop_is_e_to_the_papers_accuracy(law):
    errors = {}
    for e in (0.9, 0.95):
        res = netsim.simulate(ball(law, e), 2e-3, dt=1e-5, **TOL)
        e_sim = -res["ball.v"][-1] / V0  # free flight after the contact: v is constant
        ((_, _, t_open, v_open, _),) = reference(law, e)
        assert e_sim == pytest.approx(-v_open / V0, rel=1e-8)  # the law, integrated right
        assert [(tr.old, tr.new) for tr in res.transitions] == [("closed", "open")]
        assert res.transitions[0].time == pytest.approx(t_open, rel=1e-7)
        errors[e] = e_sim - e
        assert 0 < errors[e] <= 1.5 * (1 - e) ** 2, (law, e, e_sim)
        # the energy account: kinetic energy lost = dissipated, and the balance closes
        assert res.energy["dissipated"][-1] == pytest.approx(
            0.5 * M * V0**2 * (1 - e_sim**2), rel=1e-8
        )
        assert res.energy_balance_error < 1e-8
    assert 3.0 < errors[0.9] / errors[0.95] < 5.0  # second order in 1 - e


@pytest.mark.parametrize("law", sorted(LAWS))
def test_velocity_at_impact_is_taken_at_each_closing(law):
    """A ball pushed back to the wall by a constant force bounces twice; its second contact's
    damping uses the second (slower) impact velocity."""
    e, F, x0 = 0.8, 2.0 * 9.81 * M, -0.02
    ref = reference(law, e, force=F, x0=x0, v0=0.0, bounces=2)
    stale = reference(law, e, force=F, x0=x0, v0=0.0, bounces=2, first_only=True)
    t_end = ref[1][2] + abs(ref[1][3]) * M / F  # the top of the flight before a third bounce
    res = netsim.simulate(ball(law, e, x0=x0, v0=0.0, force=F), t_end, dt=1e-4, **TOL)
    pairs = [(tr.old, tr.new) for tr in res.transitions]
    assert pairs == [("open", "closed"), ("closed", "open")] * 2
    times = [tr.time for tr in res.transitions]
    assert times == pytest.approx([t for c in ref for t in (c[0], c[2])], rel=1e-7)
    after = res.t > times[2]
    v2 = ref[1][1]
    assert v2 < 0.9 * ref[0][1]  # the second impact is slower than the first
    assert np.allclose(res["c.v_impact"][after], v2, rtol=1e-7)
    # the velocity after the second contact: coasting under F from the opening
    t = res.t[-1]
    v_sep = res["ball.v"][-1] - F / M * (t - times[3])
    assert v_sep == pytest.approx(ref[1][3], rel=1e-7)
    assert abs(stale[1][3] - ref[1][3]) > 1e4 * 1e-7 * abs(ref[1][3])  # the test can fail
    assert res.energy_balance_error < 1e-8


def test_a_driven_separation_lets_go_where_the_law_would_pull():
    """A pull of 20 kN (about the peak contact force) drags the ball out of the wall faster
    than 1/D: 1 + D p' falls through zero while the ball is still in the wall, and the contact
    opens there, at p' = -1/D, the energy still stored becoming heat.  (In a free impact it
    never does: over 0 < e <= 1, D v_sep stays below 0.73 for Hunt-Crossley and 0.50 for
    Lankarani-Nikravesh.)"""
    e, F = 0.3, -2e4
    res = netsim.simulate(ball("hunt-crossley", e, force=F), 1e-3, dt=1e-5, **TOL)
    ((_, _, t_open, v_open, p_open),) = reference("hunt-crossley", e, force=F)
    D = LAWS["hunt-crossley"](e) / V0
    assert v_open == pytest.approx(-1 / D, rel=1e-9)
    (tr,) = res.transitions
    assert tr.time == pytest.approx(t_open, rel=1e-7)
    assert p_open > 1e-3 * np.max(res["c.penetration"])  # still in the wall
    opened = res.t >= t_open
    assert np.all(res["c.f"][opened] == 0) and np.all(res.energy["stored"][opened] == 0)
    v_end = res["ball.v"][-1] - F / M * (res.t[-1] - t_open)
    assert v_end == pytest.approx(-1 / D, rel=1e-7)
    assert res.energy_balance_error < 1e-8


def test_a_closing_at_rest_takes_the_least_impact_velocity():
    """A ball at rest on the wall, pressed by a force: the contact closes at once with no
    velocity, so D uses v_min, and the ball settles at the static penetration (F/k)^(1/n)."""
    F = 1e4
    net = ball("lankarani-nikravesh", 0.5, v0=0.0, force=F, v_min=0.1)
    res = netsim.simulate(net, 0.02, dt=1e-4, **TOL)
    # closed from the start: the mode a run starts in is no transition
    assert res.transitions == [] and np.all(res["c.mode"] == 1)
    assert np.all(res["c.v_impact"] == 0.1)
    assert res["c.penetration"][-1] == pytest.approx((F / K) ** (1 / N), rel=1e-6)
    assert res.energy_balance_error < 1e-7


MODEL = """\
name: drop
nodes:
  ball: {mass: 2 kg, v0: 1.5 m/s}
  wall: {fixed: true}
elements:
  c:
    type: hunt-crossley
    from: ball
    to: wall
    k: 4e9
    e: 0.9
simulate: {t_end: 2 ms, dt: 0.01 ms}
"""


def test_model_file_runs(tmp_path, capsys):
    path = tmp_path / "drop.yaml"
    path.write_text(MODEL)
    assert main(["simulate", str(path), "--out", str(tmp_path / "out.csv")]) == 0


@pytest.mark.parametrize(
    "line, expected",
    [
        ("e: 1.2", "drop.yaml:11 elements.c.e: e must be <= 1, got 1.2"),
        ("e: 0", "drop.yaml:11 elements.c.e: e must be > 0"),
        ("e: 0.9\n    n: 0.5", "drop.yaml:12 elements.c.n: n must be >= 1"),
        ("e: 0.9\n    v_min: 0 m/s", "drop.yaml:12 elements.c.v_min: v_min must be > 0 m/s"),
        ("e: 0.9 m", "drop.yaml:11 elements.c.e: '0.9 m' has units of m"),
    ],
)
def test_bad_parameters(tmp_path, capsys, line, expected):
    path = tmp_path / "drop.yaml"
    path.write_text(MODEL.replace("e: 0.9", line))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert expected in err, err
