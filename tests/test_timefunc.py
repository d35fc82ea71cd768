"""Time functions (netsim.timefunc) and the force source's F(t): each form against its closed
form, exact antiderivatives against hand integration, a free mass driven from a model file
against its closed-form motion, the energy account, the Python API, and bad input."""

import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
import yaml
from scipy.integrate import quad

import netsim
from netsim import spec, timefunc
from netsim.cli import main
from netsim.elements import base
from netsim.network import Network
from netsim.units import to_si

ROOT = Path(__file__).resolve().parents[1]
EV5 = ROOT / "data" / "nhtsa-10146" / "v10146.EV5"
G = 9.80665
A, S, D = -20 * G, 0.010, 0.080  # the half-sine, started at 10 ms: m/s^2, s, s
T = np.concatenate([np.linspace(-0.02, 0.15, 171), [S, S + D / 2, S + D]])


# -- the shapes against their closed forms -------------------------------------------------------
def _tau(t):
    return np.clip(t - S, 0.0, D)


def _inside(t):
    return (t >= S) & (t <= S + D)


# name -> (f(t), integral of f from 0 to t), written from the definitions in the issue
SHAPES = {
    "half-sine": (
        lambda t: np.where(_inside(t), A * np.sin(np.pi * _tau(t) / D), 0.0),
        lambda t: A * D / np.pi * (1 - np.cos(np.pi * _tau(t) / D)),
    ),
    "haversine": (
        lambda t: np.where(_inside(t), A * np.sin(np.pi * _tau(t) / D) ** 2, 0.0),
        lambda t: A / 2 * (_tau(t) - D / (2 * np.pi) * np.sin(2 * np.pi * _tau(t) / D)),
    ),
    "triangle": (
        lambda t: np.where(_inside(t), A * (1 - np.abs(2 * _tau(t) / D - 1)), 0.0),
        lambda t: np.where(
            _tau(t) <= D / 2, A * _tau(t) ** 2 / D, A * D / 2 - A * (D - _tau(t)) ** 2 / D
        ),
    ),
    "square": (lambda t: np.where(_inside(t), A, 0.0), lambda t: A * _tau(t)),
    "step": (lambda t: np.where(t >= S, A, 0.0), lambda t: A * np.maximum(t - S, 0.0)),
    "ramp": (
        lambda t: np.where(t >= S, A * _tau(t) / D, 0.0),
        lambda t: A * _tau(t) ** 2 / (2 * D) + A * np.maximum(t - S - D, 0.0),
    ),
}
CORNERS = {"triangle": [S, S + D / 2, S + D], "step": [S]}


def shape_mapping(name):
    out = {"shape": name, "amplitude": "-20 g", "start": "10 ms"}
    if name != "step":
        out["duration"] = "80 ms"
    return out


@pytest.mark.parametrize("name", list(SHAPES))
def test_shapes_against_their_closed_forms(name):
    f, integral = SHAPES[name]
    tf = timefunc.read_function(shape_mapping(name), "m/s^2")
    assert tf.unit == "m/s^2"
    assert np.max(np.abs(tf(T) - f(T))) < 1e-12 * abs(A)
    assert np.array_equal(tf.breakpoints, CORNERS.get(name, [S, S + D]))
    assert tf.piecewise_linear == (name not in ("half-sine", "haversine"))
    # exact antiderivative: the integral from 0 (before the start, so 0 there too)
    F = tf.antiderivative()
    assert np.max(np.abs(F(T) - integral(T))) < 1e-14 * abs(A)
    # the integral of the integral, against quadrature of the closed form
    X = F.antiderivative()
    for t in (0.03, S + D / 2, 0.12):
        ref = quad(integral, 0.0, t, points=[S, S + D / 2, S + D], epsabs=1e-14)[0]
        assert abs(X(t) - ref) < 1e-12 * abs(A)


def test_half_sine_derivative_and_scalar_calls():
    tf = timefunc.shape("half-sine", "-20 g", "80 ms", "10 ms", unit="m/s^2")
    t = np.linspace(S, S + D, 9)[:-1]
    assert np.allclose(tf.derivative()(t), A * np.pi / D * np.cos(np.pi * (t - S) / D))
    assert float(tf(S + D / 2)) == pytest.approx(A, rel=1e-15)
    assert tf(np.zeros((2, 3))).shape == (2, 3)


def test_antiderivative_anchored_elsewhere():
    tf = timefunc.shape("square", 2.0, 1.0, 0.0, unit="N")
    assert tf.antiderivative(t0=0.5)(np.array([0.0, 0.5, 2.0])) == pytest.approx([-1.0, 0, 1.0])


# -- tables -------------------------------------------------------------------------------------
TK = np.array([0.0, 0.010, 0.025, 0.040, 0.070])  # s
VK = np.array([0.0, -5.0, -12.0, -3.0, 2.0]) * G  # m/s^2
TABLE = {
    "table": {"t": [f"{1e3 * t:g} ms" for t in TK], "value": [f"{v / G:g} g" for v in VK]},
}


def hand_integrals(t, after):
    """(V, X): the integral from 0 and its integral of the linear interpolation of (TK, VK),
    the last value held (``after`` "hold") or zero after it; by the formulas of a quadratic
    and a cubic on each segment, written out here."""
    V = X = 0.0
    knots = []
    for i in range(len(TK) - 1):
        knots.append((TK[i], V, X, VK[i], (VK[i + 1] - VK[i]) / (TK[i + 1] - TK[i])))
        h, v, s = TK[i + 1] - TK[i], VK[i], (VK[i + 1] - VK[i]) / (TK[i + 1] - TK[i])
        V, X = V + v * h + s * h * h / 2, X + V * h + v * h * h / 2 + s * h**3 / 6
    last = VK[-1] if after == "hold" else 0.0
    knots.append((TK[-1], V, X, last, 0.0))
    Vs, Xs = [], []
    for tt in t:
        t0, V0, X0, v, s = [k for k in knots if k[0] <= tt][-1]
        h = tt - t0
        Vs.append(V0 + v * h + s * h * h / 2)
        Xs.append(X0 + V0 * h + v * h * h / 2 + s * h**3 / 6)
    return np.array(Vs), np.array(Xs)


@pytest.mark.parametrize("after", ["hold", "zero"])
def test_linear_table_values_and_exact_integrals(after):
    tf = timefunc.read_function({**TABLE, "after": after}, "m/s^2")
    t = np.linspace(0.0, 0.1, 301)
    last = VK[-1] if after == "hold" else 0.0
    expected = np.where(t <= TK[-1], np.interp(t, TK, VK), last)
    assert np.max(np.abs(tf(t) - expected)) < 1e-12
    assert np.array_equal(tf(TK), VK)  # its own points, the last one too with after: zero
    assert tf(-1.0) == VK[0]  # before the first time: the first value
    assert tf.piecewise_linear and np.array_equal(tf.breakpoints, TK)
    V, X = hand_integrals(t, after)
    F = tf.antiderivative(unit="m/s")
    assert np.max(np.abs(F(t) - V)) < 1e-13
    assert np.max(np.abs(F.antiderivative(unit="m")(t) - X)) < 1e-15
    assert not F.piecewise_linear


def test_linear_pieces_of_a_table():
    tf = timefunc.read_function({**TABLE, "after": "zero"}, "m/s^2")
    edges, values, slopes = tf.linear_pieces(0.005, 0.1)
    assert np.array_equal(edges, [0.005, *TK[1:], 0.1])
    assert np.allclose(values, [VK[0] + (VK[1] - VK[0]) / 2, *VK[1:-1], 0.0])
    assert np.allclose(slopes, [*(np.diff(VK) / np.diff(TK)), 0.0])
    with pytest.raises(ValueError):
        timefunc.shape("half-sine", 1.0, 1.0).linear_pieces(0.0, 1.0)


def test_pchip_table():
    tf = timefunc.read_function({**TABLE, "interpolation": "pchip"}, "m/s^2")
    assert np.allclose(tf(TK), VK, rtol=0, atol=1e-12)
    t = np.linspace(0.0, 0.07, 701)
    seg = np.searchsorted(TK, t, side="right").clip(1, len(TK) - 1)
    lo, hi = np.minimum(VK[seg - 1], VK[seg]), np.maximum(VK[seg - 1], VK[seg])
    assert np.all((tf(t) >= lo - 1e-9) & (tf(t) <= hi + 1e-9))  # no overshoot between points
    assert not tf.piecewise_linear
    F = tf.antiderivative()
    for b in (0.017, 0.05, 0.09):
        assert abs(F(b) - quad(tf, 0, b, points=TK, epsabs=1e-13)[0]) < 1e-11


# -- CSV files and measured pulses --------------------------------------------------------------
ACCEL_TYPE = "test-accel-force"


class AccelForce(base.Element):
    """Test-only: the force ``m a(t)`` [N] on a node, ``a`` [m/s^2] a function of time."""

    type_name = ACCEL_TYPE
    ports = ("node",)
    parameters = (
        base.Parameter("m", "kg", "mass", positive=True),
        base.Parameter("a", "m/s^2", "acceleration", kind="function"),
    )

    def node_forces(self, x, v, z, t):
        f = np.array([np.broadcast_to(a(t) if callable(a) else a, t.shape) for a in self.p["a"]])
        scatter = sp.csr_matrix(
            (np.ones(len(self)), (self.nodes[:, 0], np.arange(len(self)))),
            shape=(self.n_nodes, len(self)),
        )
        return scatter @ (self.p["m"] * f)


@pytest.fixture
def accel_type(monkeypatch):
    monkeypatch.setitem(base._REGISTRY, ACCEL_TYPE, AccelForce)
    return AccelForce


def accel_model(folder: Path, a: str) -> Path:
    path = folder / "model.yaml"
    path.write_text(
        "name: driven\nnodes:\n  sled: {mass: 10 kg}\nelements:\n  drive:\n"
        f"    type: {ACCEL_TYPE}\n    node: sled\n    m: 10 kg\n    a: {a}\n"
        "simulate: {t_end: 0.1 s}\n"
    )
    return path


CSV = "# a pulse in ms and g\ntime_ms,ax_g,other\n" + "".join(
    f"{1e3 * t!r},{v / G!r},7\n" for t, v in zip(TK.tolist(), VK.tolist())
)


def test_csv_file_relative_to_the_model(accel_type, tmp_path, monkeypatch):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "a.csv").write_text(CSV)
    path = accel_model(
        tmp_path, "{file: data/a.csv, t: time_ms, value: ax_g, t_unit: ms, unit: g, after: zero}"
    )
    monkeypatch.chdir(ROOT)  # relative to the model's folder, not to the working directory
    tf = spec.load(path).network().elements["drive"].params["a"]
    assert np.allclose(tf(TK), VK, rtol=1e-15, atol=0)
    assert tf(TK[-1] + 1e-6) == 0.0 and np.allclose(tf.breakpoints, TK)


def test_pulse_is_netsim_pulses_processed_motion(accel_type, tmp_path, capsys):
    """The pulse form's acceleration, velocity and crush against what `netsim pulse --out`
    writes for the same options (EV5 curve 93, CFC 60)."""
    (tmp_path / "data").mkdir()
    for name in ("v10146.EV5", "v10146.093"):
        shutil.copy(EV5.parent / name, tmp_path / "data" / name)
    out = tmp_path / "pulse.csv"
    assert main(["pulse", str(EV5), "--curve", "93", "--cfc", "60", "--out", str(out)]) == 0
    capsys.readouterr()
    t, a, v, x = np.loadtxt(out, delimiter=",", skiprows=1).T
    path = accel_model(tmp_path, "{pulse: data/v10146.EV5, curve: 93, cfc: 60}")
    tf = spec.load(path).network().elements["drive"].params["a"]
    assert isinstance(tf, timefunc.PulseFunction) and tf.unit == "m/s^2"
    assert np.max(np.abs(tf(t) - a)) < 1e-12 * np.max(np.abs(a))
    assert np.array_equal(tf.breakpoints, t)
    after = t >= 0
    assert np.max(np.abs(tf.velocity()(t) - v)) < 1e-9  # v0 before contact, as netsim pulse
    assert np.max(np.abs(tf.crush()(t[after]) - x[after])) < 1e-9
    assert tf.v0 == pytest.approx(15.858, abs=1e-3) and tf.v0_source == "file header"
    # the acceleration integrated exactly gives the same velocity
    dv = tf.antiderivative(0.0, unit="m/s")(t[after])
    assert np.max(np.abs(tf.v0 + dv - v[after])) < 1e-9


# -- the force source in a model file -------------------------------------------------------------
M, V0, F0, DF = 10.0, 1.0, 2000.0, 0.080  # kg, m/s, N, s
FORCE_MODEL = """\
name: pushed
parameters: {F_peak: 2 kN}
nodes:
  block: {mass: 10 kg, v0: 1 m/s}
elements:
  push:
    type: force
    node: block
    F: {shape: half-sine, amplitude: F_peak, duration: 80 ms, start: 0 s}
simulate: {t_end: 0.2 s, dt: 1 ms}
"""


def free_mass(t):
    """A free mass m pushed by F0 sin(pi t / DF) for t < DF, from v0: v = v0 + int F / m and
    x = int v, integrated by hand."""
    tau = np.minimum(t, DF)
    c = F0 * DF / (np.pi * M)
    v = V0 + c * (1 - np.cos(np.pi * tau / DF))
    x = V0 * t + c * (tau - DF / np.pi * np.sin(np.pi * tau / DF)) + 2 * c * (t - tau)
    return x, v


def test_mass_driven_by_a_half_sine_force_from_a_model_file(tmp_path):
    path = tmp_path / "pushed.yaml"
    path.write_text(FORCE_MODEL)
    model = spec.load(path)
    net = model.network()
    F = net.elements["push"].params["F"]
    assert isinstance(F, timefunc.TimeFunction) and F.unit == "N"
    res = netsim.simulate(net, **model.run_settings())
    x, v = free_mass(res.t)
    vmax = V0 + 2 * F0 * DF / (np.pi * M)
    assert np.max(np.abs(res["block.v"] - v)) < 1e-7 * vmax
    assert np.max(np.abs(res["block.x"] - x)) < 1e-7 * np.max(x)
    assert np.max(np.abs(res["push.f"] - F0 * np.sin(np.pi * np.minimum(res.t, DF) / DF))) < 1e-9
    # the source's work is the kinetic energy it added (a free mass): closed form
    work = 0.5 * M * (v**2 - V0**2)
    assert np.max(np.abs(res.energy["source_work"] - work)) < 1e-6 * work[-1]
    assert res.energy_balance_error < 1e-8
    assert res.info["method"] != "exact"  # a time-varying source: a time-stepper


def test_force_breakpoints():
    net = (
        Network("two")
        .mass("a", 1.0)
        .mass("b", 1.0)
        .force("f1", "a", {"shape": "square", "amplitude": "1 N", "duration": "1 s"})
        .force("f2", "b", timefunc.table([0.5, 2.0], [0.0, 1.0], unit="N"))
        .force("f3", "b", lambda t: 1.0)
        .force("f4", "a", "3 N")
    )
    from netsim.assemble import assemble

    (group,) = assemble(net).groups
    assert np.array_equal(group.breakpoints(), [0.0, 0.5, 1.0, 2.0])
    assert group.breakpoints().dtype == float
    (constant,) = assemble(Network("c").mass("a", 1.0).force("f", "a", 2.0)).groups
    assert len(constant.breakpoints()) == 0


def test_python_api_forms_agree():
    mapping = {"shape": "haversine", "amplitude": "2 kN", "duration": "80 ms"}
    obj = timefunc.shape("haversine", 2000.0, 0.08, unit="N")
    forms = [mapping, obj, lambda t: 2000.0 * math.sin(math.pi * min(t, 0.08) / 0.08) ** 2]
    runs = []
    for F in forms:
        net = Network("p").mass("block", M, v0=V0).force("push", "block", F)
        runs.append(netsim.simulate(net, 0.12, dt=1e-3))
    for res in runs[1:]:
        assert np.max(np.abs(res["block.v"] - runs[0]["block.v"])) < 1e-8
    # a callable's unit cannot be checked; a time function's is
    with pytest.raises(netsim.NetsimError, match=r"element 'push' \(force\): F: the time func"):
        Network("p").mass("b", M).force("push", "b", timefunc.shape("step", "1 g", unit="m/s^2"))
    with pytest.raises(netsim.NetsimError, match=r"push' \(force\): F.table.t\[1\]: times must"):
        Network("p").mass("b", M).force(
            "push", "b", {"table": {"t": ["1 s", "0 s"], "value": ["1 N", "2 N"]}}
        )
    with pytest.raises(timefunc.TimeFunctionError, match=r"'1 kg' has units of kg") as info:
        timefunc.table([0, 1], ["1 kg", "1 N"], unit="N")
    assert info.value.path == ("value", 0)


def test_written_model_round_trips_its_time_functions(tmp_path):
    """spec.from_network writes a time function as its mapping (SI values with units), and the
    file reads back to the same function."""
    net = (
        Network("p")
        .mass("block", M, v0=V0)
        .force("push", "block", timefunc.shape("triangle", "2 kN", "80 ms", "5 ms", unit="N"))
        .force("pull", "block", timefunc.table([0.0, 0.01, 0.03], [0.0, -100.0, 0.0], unit="N"))
    )
    path = tmp_path / "written.yaml"
    path.write_text(spec.from_network(net, 0.1).to_yaml(path))
    back = spec.load(path).network()
    t = np.linspace(-0.01, 0.1, 111)
    for name in ("push", "pull"):
        assert np.array_equal(back.elements[name].params["F"](t), net.elements[name].params["F"](t))
    with pytest.raises(netsim.NetsimError, match="cannot be written to YAML"):
        spec.from_network(Network("q").mass("b", 1.0).force("f", "b", lambda t: t), 1.0)


def test_moved_model_still_finds_its_csv_and_set_overrides(accel_type, tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "a.csv").write_text(CSV)
    path = accel_model(tmp_path, "{file: data/a.csv, t: time_ms, value: ax_g, t_unit: ms, unit: g}")
    (tmp_path / "out").mkdir()
    moved = tmp_path / "out" / "moved.yaml"
    moved.write_text(spec.load(path).to_yaml(moved))
    assert yaml.safe_load(moved.read_text())["elements"]["drive"]["a"]["file"] == "../data/a.csv"
    assert np.allclose(spec.load(moved).network().elements["drive"].params["a"](TK), VK)
    model = spec.load(path).with_overrides(["elements.drive.a.unit=m/s^2"])
    assert np.allclose(model.network().elements["drive"].params["a"](TK), VK / G)


def test_schema_describes_every_form(capsys):
    assert main(["schema"]) == 0
    prop = json.loads(capsys.readouterr().out)["$defs"]["ForceSpec"]["properties"]["F"]
    assert [f["title"] for f in prop["oneOf"]] == [
        "constant (SI)",
        "constant quantity or parameter name",
        "shape",
        "table",
        "table from a CSV file",
        "measured pulse (an acceleration)",
    ]


def test_g_is_the_standard_gravity_only_for_accelerations():
    assert to_si("-20 g", "m/s^2") == -20 * G
    assert to_si("20 g", "kg") == 0.02  # pint's gram elsewhere


def test_fit_refuses_a_time_function(tmp_path):
    from netsim.fit import current_value

    path = tmp_path / "pushed.yaml"
    path.write_text(FORCE_MODEL)
    with pytest.raises(netsim.NetsimError, match="is a function of time, not a number"):
        current_value(spec.load(path), "elements.push.F")


# -- bad input: one line with file:line and the key path, exit 2 ------------------------------
def run_bad(path: Path, capsys) -> str:
    code = main(["validate", str(path)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err.strip()


def force_model(tmp_path: Path, F: str) -> Path:
    (tmp_path / "f.csv").write_text("t_ms,F_kN\n0,0\n10,5\n5,0\n")
    path = tmp_path / "model.yaml"
    path.write_text(FORCE_MODEL.replace(FORCE_MODEL.splitlines()[8], f"    F: {F}"))
    return path


HS = "shape: half-sine, amplitude: 2 kN, duration: 80 ms"
FORCE_CASES = [
    # a table whose time does not increase
    (
        "{table: {t: [0 ms, 20 ms, 10 ms], value: [0 N, 1 N, 2 N]}}",
        r"model.yaml:9 elements.push.F.table.t\[2\]: times must be strictly increasing: point 2 "
        r"has 0.01 s after 0.02 s",
    ),
    (
        "{file: f.csv, t: t_ms, value: F_kN, t_unit: ms, unit: kN}",
        r"model.yaml:9 elements.push.F.file: .*f.csv:4: times must be strictly increasing",
    ),
    # without units
    ("{shape: half-sine, amplitude: 2000, duration: 80 ms}", r"F.amplitude: 2000 has no unit"),
    ("{table: {t: [0, 10 ms], value: [0 N, 1 N]}}", r"F.table.t\[0\]: 0 has no unit.*'0 ms'"),
    ("{table: {t: [0 s, 1 s], value: [0 N, '5']}}", r"F.table.value\[1\]: '5' has no unit"),
    ("{file: f.csv, t: t_ms, value: F_kN, unit: kN}", r"F.t_unit: missing 't_unit'"),
    # with the wrong units
    ("{shape: half-sine, amplitude: 2 kg, duration: 80 ms}", r"F.amplitude: '2 kg' has units"),
    (
        "{shape: half-sine, amplitude: -20 g, duration: 80 ms}",
        r"F.amplitude: '-20 g' has units of g .*expected N .*\(g is the gravity only where an "
        r"acceleration goes\)",
    ),
    ("{shape: half-sine, amplitude: 2 kN, duration: 80 N}", r"F.duration: '80 N' has units"),
    ("{file: f.csv, t: t_ms, value: F_kN, t_unit: kN, unit: kN}", r"F.t_unit: 'kN' has units"),
    ("{pulse: x.csv}", r"F.pulse: a pulse is a measured acceleration \[m/s\^2\], but this val"),
    # unknown shape, with the closest one
    (
        f"{{{HS.replace('half-sine', 'half_sine')}}}",
        r"F.shape: unknown shape 'half_sine' \(did you mean 'half-sine'\? choose from",
    ),
    ("{shape: sine, amplitude: 1 N, duration: 1 s}", r"F.shape: unknown shape 'sine'"),
    # unknown keys
    (f"{{{HS}, durration: 1 s}}", r"F.durration: unknown key .*did you mean 'duration'\?"),
    ("{shpe: half-sine}", r"F.shpe: unknown key 'shpe' \(did you mean 'shape'\?\): a time func"),
    (f"{{{HS}, after: zero}}", r"F.after: 'after' belongs to a table time function, not to a sh"),
    (
        "{table: {t: [0 s, 1 s], values: [0 N, 1 N]}}",
        r"F.table.values: unknown key .*did you mean 'value'\?",
    ),
    (f"{{{HS}, table: {{}}}}", r"F.table: a time function has one of shape, table, file, pulse"),
    ("{table: {t: [0 s, 1 s], value: [0 N, 1 N]}, after: stop}", r"F.after: unknown after"),
    # missing file or column
    ("{file: nope.csv, t: t, value: F, t_unit: s, unit: N}", r"F.file: no such file '.*nope.csv'"),
    (
        "{file: f.csv, t: t_ms, value: F_N, t_unit: ms, unit: kN}",
        r"F.value: .*f.csv: no column 'F_N' \(did you mean 'F_kN'\? columns: t_ms, F_kN\)",
    ),
    ("{file: f.csv, value: F_kN, t_unit: ms, unit: kN}", r"F.t: missing 't' \(the column"),
    # negative or missing duration, and a step's
    ("{shape: square, amplitude: 1 kN, duration: -80 ms}", r"F.duration: duration must be > 0 s"),
    ("{shape: ramp, amplitude: 1 kN}", r"F.duration: missing 'duration'"),
    ("{shape: step, amplitude: 1 kN, duration: 1 s}", r"F.duration: a step takes no duration"),
    ("{shape: ramp, duration: 1 s}", r"F.amplitude: missing 'amplitude'"),
    # tables too short or uneven, and not a time function at all
    ("{table: {t: [0 s], value: [0 N]}}", r"F.table.t: a table needs at least 2 points, got 1"),
    ("{table: {t: [0 s, 1 s], value: [0 N]}}", r"F.table.value: 2 time\(s\) but 1 value\(s\)"),
    ("{table: [0 s, 1 s]}", r"F.table: table is a mapping of two lists"),
    ("[1, 2]", r"model.yaml:9 elements.push.F: expected a number, a quantity"),
    ("true", r"elements.push.F: expected a number, .* got true"),
    ("{amplitude: 1 N}", r"F: a time function is \{shape: ...\}, .*got the keys amplitude"),
]


@pytest.mark.parametrize("F, expected", FORCE_CASES)
def test_bad_time_functions_of_a_force(tmp_path, capsys, F, expected):
    err = run_bad(force_model(tmp_path, F), capsys)
    assert re.search(expected, err), err


PULSE_CASES = [
    ("{pulse: nope.EV5}", r"a.pulse: no such file or folder '.*nope.EV5' \(a relative path"),
    ("{pulse: EV5, curve: 93, cfc: 61}", r"a.cfc: cfc 61 is not a channel class"),
    ("{pulse: EV5, curve: 93, v0: 15}", r"a.v0: 15 has no unit"),
    ("{pulse: EV5, curve: 93, v0: -15 m/s}", r"a.v0: v0 must be > 0 m/s"),
    ("{pulse: EV5, curve: 93, standard: J212}", r"a.standard: unknown standard 'J212' \(did"),
    ("{pulse: EV5, curve: 7}", r"a.pulse: .*v10146.EV5: .*7"),
    ("{pulse: EV5, cfc: 60, unit: g}", r"a.unit: 'unit' belongs to a file time function"),
    ("{shape: step, amplitude: 2 kN}", r"a.amplitude: '2 kN' has units of kN"),
]


@pytest.mark.parametrize("a, expected", PULSE_CASES)
def test_bad_pulses(accel_type, tmp_path, capsys, a, expected):
    path = accel_model(tmp_path, a.replace("EV5,", f"{EV5},"))
    err = run_bad(path, capsys)
    assert re.search(r"model.yaml:9 elements.drive." + expected, err), err
