"""The Bouc-Wen spring against independent references: the closed-form area of its steady
loop under a prescribed sinusoidal deflection (the dissipated energy it reports, and the
geometric area of its force-deflection loop), a netsim run against the test's own integration
of the Bouc-Wen equation, and the energy account."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import netsim
from netsim.assemble import assemble
from netsim.cli import main

F_Y, D_Y = 5e4, 0.01  # N, m
K = F_Y / D_Y


def element(**params):
    """The bouc-wen group of a one-element network ('a' moving, 'w' fixed), to call its
    methods under a prescribed motion."""
    net = netsim.Network("bw").mass("a", 1.0).fixed("w")
    net.add("bw", "bouc-wen", "a", "w", F_y=F_Y, d_y=D_Y, **params)
    (group,) = assemble(net).groups
    return group


def steady_loop_area(alpha: float, d0: float) -> float:
    """Closed form, for A = 1, beta = gamma = 0.5, n = 1 (the defaults).  Loading (rate > 0):
    dz/dd = 1/d_y while z < 0 and (1 - z)/d_y while z > 0, so from (-d0, -z_m) z rises
    linearly to 0 at d1 = -d0 + z_m d_y, then z = 1 - exp(-(d - d1)/d_y); the loop closes when
    z(d0) = z_m, i.e. z_m = 1 - exp(-(2 d0/d_y - z_m)).  Unloading is the loading branch
    mirrored (z(d) -> -z(-d)), so the area is (1 - alpha) k d_y times twice the integral of z
    along loading: -z_m^2 d_y / 2 over the linear part and (2 d0 - z_m d_y) - z_m d_y over the
    exponential one."""
    z_m = brentq(lambda z: z - 1 + np.exp(-(2 * d0 / D_Y - z)), 0.0, 1.0, xtol=1e-15)
    integral = -(z_m**2) * D_Y / 2 + 2 * d0 - 2 * z_m * D_Y
    return 2 * (1 - alpha) * K * D_Y * integral


# amplitude [d_y], periods: z forgets its start by about exp(-(2 d0 - z_m d_y) / d_y) each
# half period, so the last of these periods is a closed loop to round-off
@pytest.mark.parametrize("alpha, amplitude, periods", [(0.1, 3.0, 3), (0.0, 1.5, 7)])
def test_loop_area_over_a_prescribed_sine_is_the_dissipated_energy(alpha, amplitude, periods):
    """d = d0 sin(w t): over the last period (z has forgotten its start) the work of the force
    (the loop's area), the loop's geometric area and the dissipated energy the element
    reports are the closed form, and its stored energy is back where it was."""
    g = element(alpha=alpha)
    d0, w = amplitude * D_Y, 2 * np.pi * 5.0
    period = 2 * np.pi / w

    def motion(t):
        x = np.array([[d0 * np.sin(w * t)], [0.0]])
        v = np.array([[d0 * w * np.cos(w * t)], [0.0]])
        return x, v

    def rhs(t, y):
        x, v = motion(t)
        z = y[:1].reshape(1, 1, 1)
        tt = np.array([t])
        d, rate = x[0], v[0]
        return [
            float(g.state_rate(x, v, z, tt)[0, 0, 0]),
            float(g.dissipated_power(x, v, z, tt)[0]),
            float(g.law(d[None], rate[None], z, tt)[0, 0] * rate[0]),  # f d'
        ]

    s = solve_ivp(
        rhs,
        (0, periods * period),
        [0.0, 0.0, 0.0],
        method="DOP853",
        rtol=1e-12,
        atol=1e-15,
        dense_output=True,
    )
    t = np.linspace((periods - 1) * period, periods * period, 4001)
    z, E, W = s.sol(t)
    x = np.vstack([d0 * np.sin(w * t), np.zeros_like(t)])
    f = g.law(x[:1], None, z.reshape(1, 1, -1), t)[0]
    loop = np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(x[0]))  # the closed (d, f) loop, trapezoids
    stored = g.stored_energy(x[:, [0, -1]], z[[0, -1]].reshape(1, 1, 2))
    area = steady_loop_area(alpha, d0)
    assert W[-1] - W[0] == pytest.approx(area, rel=1e-9)
    assert E[-1] - E[0] == pytest.approx(area, rel=1e-9)
    assert loop == pytest.approx(area, rel=1e-6)  # 4000 trapezoids
    assert abs(stored[1] - stored[0]) < 1e-9 * area
    v = np.vstack([d0 * w * np.cos(w * t), np.zeros_like(t)])
    power = g.dissipated_power(x, v, z.reshape(1, 1, -1), t)
    assert np.all(power >= 0) and np.max(power) > 0  # beta >= |gamma|: none comes back


def reference(m, v0, force, t, alpha, A, beta, gamma, n):
    """The test's own integration of a mass m on a Bouc-Wen spring to a wall, pushed by
    force(t): x, v, z, the spring force f and the work W done on the spring at times t."""

    def rhs(tt, y):
        x, v, z, _ = y
        f = alpha * K * x + (1 - alpha) * K * D_Y * z
        dz = (A * v - beta * abs(v) * abs(z) ** (n - 1) * z - gamma * v * abs(z) ** n) / D_Y
        return [v, (force(tt) - f) / m, dz, f * v]

    s = solve_ivp(
        rhs, (0, t[-1]), [0.0, v0, 0.0, 0.0], t_eval=t, method="DOP853", rtol=1e-12, atol=1e-15
    )
    x, v, z, W = s.y
    return x, v, z, alpha * K * x + (1 - alpha) * K * D_Y * z, W


def test_a_run_matches_an_independent_integration_and_closes_its_balance():
    """A 100 kg mass hits the spring at 2 m/s and is then shaken by a sinusoidal force: several
    hysteresis loops with A != 1, n = 2 and beta != gamma."""
    m, v0 = 100.0, 2.0
    shape = dict(alpha=0.05, A=2.0, beta=1.2, gamma=0.6, n=2.0)

    def force(t):
        return 6e4 * np.sin(2 * np.pi * 12.0 * t)

    net = netsim.Network("bw").mass("car", m, v0=v0).fixed("wall").force("shake", "car", force)
    net.add("bw", "bouc-wen", "car", "wall", F_y=F_Y, d_y=D_Y, **shape)
    res = netsim.simulate(net, 0.15, dt=1e-3, rtol=1e-10, atol=1e-14)
    x, v, z, f, work = reference(m, v0, force, res.t, **shape)
    assert np.max(np.abs(res["bw.f"] - f)) < 1e-7 * np.max(np.abs(f))
    assert np.max(np.abs(res["bw.z"] - z)) < 1e-7
    assert np.max(np.abs(res["car.x"] - x)) < 1e-7 * np.max(np.abs(x))
    assert np.max(np.abs(z)) > 0.9  # it yields, loop after loop
    assert np.sum(np.diff(np.sign(v)) != 0) >= 4
    assert res.energy_balance_error < 1e-8
    assert res.info["energy_checked"]
    assert np.all(np.diff(res.energy["dissipated"]) >= -1e-9 * res.energy_scale)
    # what the work done on the spring left behind, by the reference: the dissipated energy
    held = shape["alpha"] * K * x**2 / 2 + (1 - shape["alpha"]) * K * D_Y**2 * z**2 / (
        2 * shape["A"]
    )
    assert res.energy["dissipated"][-1] == pytest.approx(work[-1] - held[-1], rel=1e-7)


MODEL = """\
name: bw
nodes:
  car: {mass: 100 kg, v0: 2 m/s}
  wall: {fixed: true}
elements:
  bw: {type: bouc-wen, from: car, to: wall, F_y: 50 kN, d_y: 1 cm, alpha: 0.05}
simulate: {t_end: 50 ms, dt: 1 ms}
"""


def test_model_file_runs(tmp_path):
    path = tmp_path / "bw.yaml"
    path.write_text(MODEL)
    assert main(["simulate", str(path), "--out", str(tmp_path / "out.csv")]) == 0
    header = (tmp_path / "out.csv").read_text().splitlines()
    assert any("bw.z" in line for line in header[:5])


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ("alpha: 0.05", "alpha: 1.5", "bw.yaml:6 elements.bw.alpha: alpha must be <= 1, got 1.5"),
        ("d_y: 1 cm", "d_y: 0 cm", "bw.yaml:6 elements.bw.d_y: d_y must be > 0 m"),
        ("alpha: 0.05", "alpha: 0.05, n: -1", "bw.yaml:6 elements.bw.n: n must be > 0"),
        ("alpha: 0.05", "alpha: 0.05, beta: -0.5", "bw.yaml:6 elements.bw.beta: beta must be >= 0"),
        (
            "alpha: 0.05",
            "alpha: 0.05, beta: 0.1, gamma: -0.5",
            "bw.yaml:6 elements.bw: element 'bw' (bouc-wen): beta + gamma = -0.4: it must be > 0",
        ),
    ],
)
def test_bad_parameters(tmp_path, capsys, old, new, expected):
    path = tmp_path / "bw.yaml"
    path.write_text(MODEL.replace(old, new))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert expected in err, err


@pytest.mark.parametrize("alpha, amplitude", [(0.1, 3.0), (0.0, 1.5)])
def test_a_simulated_loop_over_a_prescribed_sine_deflection_is_the_dissipated_energy(
    alpha, amplitude
):
    """netsim itself drives the spring: a prescribed node ('ram', acceleration -d0 w^2 sin w t
    from v0 = d0 w, so x = d0 sin w t) against a wall.  Over the last of 5 periods the area of
    the (d, f) loop from the output columns, the dissipated energy netsim reports, and the
    closed form agree.  (An unrelated mass on a spring gives the model the mass it needs.)"""
    d0, w = amplitude * D_Y, 2 * np.pi * 5.0
    period = 2 * np.pi / w
    net = (
        netsim.Network("ram")
        .node("ram", v0=d0 * w, prescribed={"acceleration": lambda t: -d0 * w * w * np.sin(w * t)})
        .fixed("wall")
        .mass("dummy", 1.0)
        .spring("hold", "dummy", "wall", k=1e3)
    )
    net.add("bw", "bouc-wen", "ram", "wall", F_y=F_Y, d_y=D_Y, alpha=alpha)
    n = 4000
    res = netsim.simulate(net, 5 * period, dt=period / n, method="DOP853", rtol=1e-11, atol=1e-14)
    last = slice(len(res.t) - n - 1, len(res.t))
    d, f = res["bw.d"][last], res["bw.f"][last]
    assert np.max(np.abs(d - d0 * np.sin(w * res.t[last]))) < 1e-9 * d0  # the deflection driven
    loop = np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(d))
    dissipated = res.energy["dissipated"][last]
    area = steady_loop_area(alpha, d0)
    assert dissipated[-1] - dissipated[0] == pytest.approx(area, rel=1e-7)
    assert loop == pytest.approx(area, rel=1e-6)  # 4000 trapezoids
    assert res.energy_balance_error < 1e-8
