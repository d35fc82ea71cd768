"""Force-deflection curves as element parameters (kind="curve"): the forms a user gives them in,
their checks, and a run of a curve element against a hand-written solve."""

import os
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

import netsim
from netsim import spec
from netsim.cli import main
from netsim.elements import base

ROOT = Path(__file__).resolve().parents[1]
PULSE = ROOT / "data" / "synthetic" / "maxwell-pole.csv"
TYPE = "test-curve-spring"

M, V0 = 1000.0, 10.0
D = np.array([0.0, 0.1, 0.3, 0.6])  # m
F = np.array([0.0, 150e3, 200e3, 400e3])  # N


class CurveSpring(base.TwoNodeElement):
    """Test-only: ``f = curve(d)`` [N], linear interpolation of a loading curve, held at its
    end values outside it (0 N below the first point: compression only)."""

    type_name = TYPE
    parameters = (base.Parameter("curve", "", "loading curve", kind="curve"),)
    deflection_dependent = True
    linear = False

    def __init__(self, names, nodes, params, n_nodes):
        # netsim.assemble stacks every non-function parameter into one array; kind="curve"
        # promises one (2, n) array per instance, so take them apart (a list stays a list)
        super().__init__(names, nodes, {**params, "curve": list(params["curve"])}, n_nodes)

    def law(self, d, rate, z, t):
        return np.vstack([np.interp(d[i], c[0], c[1]) for i, c in enumerate(self.p["curve"])])

    def law_jacobian(self, d, rate, z, t):
        slopes = []
        for i, c in enumerate(self.p["curve"]):
            s = np.diff(c[1]) / np.diff(c[0])
            j = np.searchsorted(c[0], d[i], side="right") - 1
            inside = (j >= 0) & (j < len(s))
            slopes.append(np.where(inside, s[np.clip(j, 0, len(s) - 1)], 0.0))
        return np.vstack(slopes), 0.0

    def stored_energy(self, x, z):
        d = self.A @ x
        return sum(_integral(c, d[i]) for i, c in enumerate(self.p["curve"]))


def _integral(c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Integral of the interpolated curve from 0 to ``d`` [J]: exact (piecewise quadratic)."""

    def G(u):  # integral from the first point to u, with the end values held outside
        x, f = c
        knots = np.concatenate([[0.0], np.cumsum(np.diff(x) * (f[1:] + f[:-1]) / 2)])
        j = np.clip(np.searchsorted(x, u, side="right") - 1, 0, len(x) - 1)
        fu = np.interp(u, x, f)
        inner = knots[j] + (u - x[j]) * (f[j] + fu) / 2
        return np.where(
            u < x[0], f[0] * (u - x[0]), np.where(u > x[-1], knots[-1] + f[-1] * (u - x[-1]), inner)
        )

    return G(np.asarray(d)) - G(np.zeros(1))


@pytest.fixture
def curve_type(monkeypatch):
    monkeypatch.setitem(base._REGISTRY, TYPE, CurveSpring)
    return CurveSpring


def reference(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """m x'' = -F(x) by solve_ivp (DOP853, tight), F the linear interpolation of (D, F)."""
    sol = solve_ivp(
        lambda _, y: [y[1], -np.interp(y[0], D, F) / M],
        (0.0, t[-1]),
        [0.0, V0],
        method="DOP853",
        t_eval=t,
        rtol=1e-13,
        atol=1e-15,
    )
    return sol.y[0], sol.y[1]


def check_against_reference(res: netsim.Results) -> None:
    x, v = reference(res.t)
    assert np.max(np.abs(res["car.x"] - x)) < 1e-8 * np.max(np.abs(x))
    assert np.max(np.abs(res["car.v"] - v)) < 1e-8 * V0
    assert np.max(np.abs(res["crush.f"] - np.interp(x, D, F))) < 1e-7 * F.max()
    assert res.energy_balance_error < 1e-8


MODEL = """\
name: curve
nodes:
  car:  {mass: 1000 kg, v0: 10 m/s}
  wall: {fixed: true}
elements:
  crush:
    type: test-curve-spring
    from: car
    to: wall
    curve:
      deflection: [0 m, 10 cm, 0.3, 600 mm]
      force: [0 N, 150 kN, 200000, 0.4 MN]
simulate: {t_end: 0.1 s, dt: 0.1 ms, rtol: 1e-10, atol: 1e-13}
"""

CSV = """\
# written by hand: a loading branch in mm and kN, and an unloading branch that is not read
s_mm,F_kN,branch
0,0,loading
100,150,loading
300,200,loading
600,400,loading
600,400,unloading
500,0,unloading
"""

FILE_CURVE = (
    "curve: {file: data/c.csv, deflection_col: s_mm, force_col: F_kN, deflection_unit: mm, "
    "force_unit: kN}"
)


def write_model(folder: Path, text: str = MODEL, csv: str | None = CSV) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "model.yaml"
    path.write_text(text)
    if csv is not None:
        (folder / "data").mkdir(exist_ok=True)
        (folder / "data" / "c.csv").write_text(csv)
    return path


def with_file_curve(text: str = MODEL, curve: str = FILE_CURVE) -> str:
    block = re.search(r"    curve:\n(      .*\n)+", text).group()
    return text.replace(block, f"    {curve}\n")


# -- the run ------------------------------------------------------------------------------------
def test_model_file_inline_curve_against_a_hand_written_solve(curve_type, tmp_path):
    model = spec.load(write_model(tmp_path))
    net = model.network()
    assert np.array_equal(net.elements["crush"].params["curve"], np.vstack([D, F]))
    res = netsim.simulate(net, **model.run_settings())
    check_against_reference(res)
    assert res.max_crush("car")[0] > D[2]  # the run went over two kinks


def test_csv_curve_loading_branch_with_units(curve_type, tmp_path):
    path = write_model(tmp_path, with_file_curve())
    curve = spec.load(path).network().elements["crush"].params["curve"]
    assert np.allclose(curve, np.vstack([D, F]), rtol=1e-15)
    model = spec.load(path)
    check_against_reference(netsim.simulate(model.network(), **model.run_settings()))


def test_csv_default_columns_and_an_absolute_path(curve_type, tmp_path):
    csv = tmp_path / "elsewhere" / "curve.csv"
    csv.parent.mkdir()
    csv.write_text("crush,force\n" + "\n".join(f"{d},{f}" for d, f in zip(D, F)) + "\n")
    path = write_model(tmp_path / "m", with_file_curve(curve=f"curve: {{file: '{csv}'}}"), None)
    assert np.array_equal(spec.load(path).network().elements["crush"].params["curve"], [D, F])


def test_python_api_forms(curve_type, tmp_path, monkeypatch):
    def add(curve):
        net = netsim.Network().mass("car", M, v0=V0).fixed("wall")
        return net.add("crush", TYPE, "car", "wall", curve=curve)

    forms = [
        (D, F),  # a pair in SI
        (np.array([0, 100, 300, 600]) / 1000, np.array([0, 150, 200, 400]) * 1000),
        np.vstack([D, F]),  # an array (2, n)
        [D.tolist(), F.tolist()],
        {"deflection": ["0 m", "10 cm", 0.3, "600 mm"], "force": [0, "150 kN", 2e5, "0.4 MN"]},
    ]
    for form in forms:
        assert np.allclose(add(form).elements["crush"].params["curve"], [D, F], rtol=1e-15)
    # a CSV mapping in Python starts at the working directory
    write_model(tmp_path)
    monkeypatch.chdir(tmp_path)
    mapping = yaml.safe_load(FILE_CURVE)["curve"]
    net = add(mapping)
    assert np.allclose(net.elements["crush"].params["curve"], [D, F], rtol=1e-15)
    check_against_reference(netsim.simulate(net, 0.1, dt=1e-4, rtol=1e-10, atol=1e-13))
    # and a network built in Python writes its curve inline, in SI
    text = spec.from_network(net, 0.1).to_yaml()
    assert yaml.safe_load(text)["elements"]["crush"]["curve"] == {
        "deflection": D.tolist(),
        "force": F.tolist(),
    }


def test_two_instances_with_curves_of_different_lengths(curve_type):
    net = (
        netsim.Network()
        .mass("car", M, v0=V0)
        .node("joint")
        .fixed("wall")
        .add("front", TYPE, "car", "joint", curve=(D, F))
        .add("rear", TYPE, "joint", "wall", curve=([0.0, 1.0], [0.0, 1e6]))
    )
    netsim.simulate(net, 0.05)


# -- what must survive a copy of the spec -----------------------------------------------------
def test_set_overrides_keep_the_curve(curve_type, tmp_path):
    path = write_model(tmp_path, with_file_curve())
    model = spec.load(path).with_overrides(["nodes.car.mass=900 kg"])
    assert model.to_dict()["elements"]["crush"]["curve"]["file"] == "data/c.csv"
    assert np.allclose(model.network().elements["crush"].params["curve"], [D, F])
    # the curve itself can be replaced from the command line
    (tmp_path / "data" / "d.csv").write_text("crush,force\n0,0\n1,5\n")
    other = spec.load(path).with_overrides(["elements.crush.curve={file: data/d.csv}"])
    assert other.network().elements["crush"].params["curve"].tolist() == [[0, 1], [0, 5]]
    bad = spec.load(path).with_overrides(["elements.crush.curve={file: data/none.csv}"])
    with pytest.raises(netsim.NetsimError, match=r"^--set elements\.crush\.curve\.file: no such"):
        bad.network()


def test_a_model_written_elsewhere_still_finds_its_csv(curve_type, tmp_path):
    model = spec.load(write_model(tmp_path / "a", with_file_curve()))
    out = tmp_path / "b" / "c" / "out.yaml"
    out.parent.mkdir(parents=True)
    out.write_text(model.to_yaml(out))
    assert yaml.safe_load(out.read_text())["elements"]["crush"]["curve"]["file"] == (
        "../../a/data/c.csv"
    )
    assert np.allclose(spec.load(out).network().elements["crush"].params["curve"], [D, F])


def test_fit_writes_a_model_elsewhere_that_runs(curve_type, tmp_path, capsys, monkeypatch):
    """netsim fit of a model with a CSV curve, its result written in another folder: the
    fitted model file still finds the CSV."""
    text = with_file_curve().replace("  wall: {fixed: true}", "  wall: {fixed: true}\n  j: {}")
    text = text.replace("    to: wall\n", "    to: j\n")
    text = text.replace(
        "elements:\n",
        "parameters: {c: 20 kN*s/m}\nelements:\n  damper: {type: damper, "
        "from: j, to: wall, c: c}\n",
    )
    text = text.replace("v0: 10 m/s", "v0: 9.86 m/s")
    path = write_model(tmp_path / "models", text)
    out = tmp_path / "results" / "fitted.yaml"
    out.parent.mkdir()
    argv = ["fit", str(path), "--data", str(PULSE), "--cfc", "180", "--mass", "1000 kg"]
    code = main([*argv, "--max-nfev", "4", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    fitted = yaml.safe_load(out.read_text())
    assert fitted["elements"]["crush"]["curve"]["file"] == "../models/data/c.csv"
    monkeypatch.chdir(tmp_path)  # and from anywhere: the path starts at the file's folder
    assert main(["validate", str(out)]) == 0


def test_fit_refuses_a_curve_as_a_parameter(curve_type, tmp_path):
    from netsim.fit import current_value

    with pytest.raises(netsim.NetsimError, match="is a curve, not a number"):
        current_value(spec.load(write_model(tmp_path)), "elements.crush.curve")


# -- schema and validate -------------------------------------------------------------------------
def test_schema_describes_both_forms(curve_type, capsys):
    assert main(["schema"]) == 0
    out = capsys.readouterr().out
    import json

    schema = json.loads(out)["$defs"]["CurveSpringSpec"]["properties"]["curve"]
    titles = [form["title"] for form in schema["oneOf"]]
    assert titles == ["inline curve", "curve from a CSV file"]
    assert set(schema["oneOf"][1]["properties"]) == {
        "file",
        "deflection_col",
        "force_col",
        "deflection_unit",
        "force_unit",
    }


# -- bad input: one line, file:line and the key path, exit 2 -----------------------------------
def run_bad(tmp_path, capsys, text, csv=CSV, command="validate"):
    path = write_model(tmp_path, text, csv)
    code = main([command, str(path)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err.strip()


def inline(deflection: str, force: str) -> str:
    return MODEL.replace("[0 m, 10 cm, 0.3, 600 mm]", deflection).replace(
        "[0 N, 150 kN, 200000, 0.4 MN]", force
    )


INLINE_CASES = [
    # a single point
    ("[0 m]", "[0 N]", r"model.yaml:11 elements.crush.curve.deflection: a curve needs at least 2"),
    ("[]", "[]", r"model.yaml:11 elements.crush.curve.deflection: a curve needs at least 2"),
    # not monotone: the first offending index
    (
        "[0 m, 0.2 m, 0.1 m, 0.3 m]",
        "[0 N, 1 N, 2 N, 3 N]",
        r"model.yaml:11 elements.crush.curve.deflection\[2\]: deflections must be strictly "
        r"increasing: point 2 has 0.1 m after 0.2 m",
    ),
    (
        "[0 m, 0.2 m, 0.2 m]",
        "[0 N, 1 N, 2 N]",
        r"elements.crush.curve.deflection\[2\]: deflections must be strictly increasing",
    ),
    # lengths differ
    (
        "[0 m, 0.1 m, 0.2 m]",
        "[0 N, 1 N]",
        r"model.yaml:12 elements.crush.curve.force: 3 deflection\(s\) but 2 force\(s\)",
    ),
    # wrong units
    (
        "[0 m, 0.1 m]",
        "[0 N, 150 m]",
        r"model.yaml:12 elements.crush.curve.force\[1\]: '150 m' has units of m .*expected N",
    ),
    ("[0 m, 0.1 kg]", "[0 N, 1 N]", r"curve.deflection\[1\]: '0.1 kg' has units of kg"),
    ("[0 m, 0.1 m]", "[0 N, 1 furlongz]", r"curve.force\[1\]: unknown unit 'furlongz'"),
    ("[0 m, 0.1 m]", "[0 N, true]", r"curve.force\[1\]: expected a quantity in N, got True"),
    ("[0 m, 0.1 m]", "[0 N, [1]]", r"curve.force\[1\]: expected a number or a quantity"),
    ("[0 m, 0.1 m]", "[0 N, kk]", r"curve.force\[1\]: unknown parameter 'kk'"),
    # non-finite
    ("[0 m, 0.1 m]", "[0 N, .nan]", r"curve.force\[1\]: force nan N is not finite"),
    ("[0 m, .inf]", "[0 N, 1 N]", r"curve.deflection\[1\]: deflection inf m is not finite"),
    # negative forces
    (
        "[0 m, 0.1 m]",
        "[0 N, -5 kN]",
        r"model.yaml:12 elements.crush.curve.force\[1\]: force -5000 N at point 1 is negative",
    ),
    # not lists
    ("5 m", "[0 N, 1 N]", r"curve.deflection: deflection must be a list of quantities in m"),
]


@pytest.mark.parametrize("deflection, force, expected", INLINE_CASES)
def test_bad_inline_curves(curve_type, tmp_path, capsys, deflection, force, expected):
    assert re.search(expected, run_bad(tmp_path, capsys, inline(deflection, force)))


def test_bad_entry_in_a_block_list_names_its_line(curve_type, tmp_path, capsys):
    text = MODEL.replace(
        "      force: [0 N, 150 kN, 200000, 0.4 MN]\n",
        "      force:\n        - 0 N\n        - 150 kN\n        - 200 m\n        - 0.4 MN\n",
    )
    err = run_bad(tmp_path, capsys, text, command="simulate")
    assert (
        err.startswith("netsim: error: ") and "model.yaml:15 elements.crush.curve.force[2]:" in err
    )


MAPPING_CASES = [
    (
        "curve: {deflection: [0 m, 1 m], forse: [0 N, 1 N]}",
        r"model.yaml:10 elements.crush.curve.forse: unknown key 'forse' in a curve \(did you "
        r"mean 'force'\?",
    ),
    (
        "curve: {file: data/c.csv, force_column: F_kN}",
        r"curve.force_column: unknown key 'force_column' in a curve \(did you mean 'force_col'",
    ),
    ("curve: {deflection: [0 m, 1 m]}", r"curve.force: missing 'force'"),
    ("curve: {}", r"curve.deflection: missing 'deflection'"),
    (
        "curve: {file: data/c.csv, force: [0 N, 1 N]}",
        r"curve.force: a curve is read from file: or given by deflection: and force:, not both",
    ),
    (
        "curve: {deflection: [0 m, 1 m], force: [0 N, 1 N], force_unit: kN}",
        r"curve.force_unit: 'force_unit' applies to a curve read from a CSV file",
    ),
    ("curve: 5 kN", r"model.yaml:10 elements.crush.curve: a curve is a mapping"),
    ("curve: [[0, 1], [0, 1]]", r"elements.crush.curve: a curve is a mapping"),
    ("curve: {file: 5}", r"curve.file: file must be the path of a CSV file, got 5"),
    ("curve: {file: data/c.csv, force_col: 3}", r"curve.force_col: force_col must be a name"),
    # files
    (
        "curve: {file: data/none.csv}",
        r"model.yaml:10 elements.crush.curve.file: no such file '.*data/none.csv' \(a relative "
        r"path starts at the model's folder\)",
    ),
    ("curve: {file: data}", r"curve.file: .*data: is a folder"),
    (
        "curve: {file: data/c.csv}",
        r"model.yaml:10 elements.crush.curve.file: .*c.csv: no column 'crush' \(columns: s_mm, "
        r"F_kN, branch\); name the columns with deflection_col:",
    ),
    (
        "curve: {file: data/c.csv, deflection_col: s_mm, force_col: F_N}",
        r"curve.force_col: .*c.csv: no column 'F_N' \(did you mean 'F_kN'\? columns: s_mm, "
        r"F_kN, branch\)",
    ),
    (
        "curve: {file: data/c.csv, deflection_col: s_mm, force_col: F_kN, deflection_unit: kN}",
        r"curve.deflection_unit: 'kN' has units of kN .*expected m",
    ),
    (
        "curve: {file: data/c.csv, deflection_col: s_mm, force_col: F_kN, force_unit: 'N^^'}",
        r"curve.force_unit: cannot read 'N\^\^' as a unit",
    ),
]


@pytest.mark.parametrize("curve, expected", MAPPING_CASES)
def test_bad_curve_mappings(curve_type, tmp_path, capsys, curve, expected):
    assert re.search(expected, run_bad(tmp_path, capsys, with_file_curve(curve=curve)))


CSV_CASES = [
    # CSV content: the CSV's own line is named after the key path
    (
        "crush,force\n0,0\n0.2,1\n0.1,2\n",
        r"curve.file: .*c.csv:4: deflections must be strictly increasing: point 2 has 0.1 m "
        r"after 0.2 m",
    ),
    ("crush,force\n0,0\n", r"curve.file: .*c.csv:2: a curve needs at least 2 points, got 1"),
    ("crush,force\n", r"curve.file: .*c.csv: a curve needs at least 2 points, got 0"),
    ("", r"curve.file: .*c.csv: no header row and no data"),
    ("crush,force\n0,0\n0.1,-3\n", r"c.csv:3: force -3 N at point 1 is negative"),
    ("crush,force\n0,0\n0.1,abc\n", r"c.csv:3: 'abc' is not a number in column 'force'"),
    ("crush,force\n0,0\n0.1\n", r"c.csv:3: no value in column 'force'"),
    ("crush,force\n0,0\n0.1,inf\n", r"c.csv:3: force inf N is not finite"),
    (
        "crush,force,branch\n0.3,1,unloading\n0,0,unloaded\n",
        r"c.csv: no rows with branch 'loading' \(branches there: unloaded, unloading\)",
    ),
    ("crush,force\n\0\0\0,1\n", r"curve.file: .*c.csv: is not a text file"),
]


def test_a_huge_csv_is_refused_before_it_is_read(curve_type, tmp_path, capsys):
    text = with_file_curve(curve="curve: {file: data/c.csv}")
    path = write_model(tmp_path, text, "crush,force\n")
    os.truncate(tmp_path / "data" / "c.csv", 11 * 2**20)  # sparse: nothing is written
    code = main(["validate", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and "curve.file: " in err and "larger than the 10 MB" in err, err


@pytest.mark.parametrize("csv, expected", CSV_CASES)
def test_bad_csv_files(curve_type, tmp_path, capsys, csv, expected):
    text = with_file_curve(curve="curve: {file: data/c.csv}")
    assert re.search(expected, run_bad(tmp_path, capsys, text, csv=csv))


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_unreadable_csv(curve_type, tmp_path, capsys):
    path = write_model(tmp_path, with_file_curve(curve="curve: {file: data/c.csv}"))
    (tmp_path / "data" / "c.csv").chmod(0)
    try:
        code = main(["validate", str(path)])
    finally:
        (tmp_path / "data" / "c.csv").chmod(0o644)
    err = capsys.readouterr().err
    assert code == 2 and "curve.file: " in err and "cannot read" in err


def test_a_changed_csv_is_read_again(curve_type, tmp_path):
    path = write_model(tmp_path, with_file_curve(curve="curve: {file: data/c.csv}"), "")
    csv = tmp_path / "data" / "c.csv"
    csv.write_text("crush,force\n0,0\n1,5\n")
    assert spec.load(path).network().elements["crush"].params["curve"][1, 1] == 5.0
    csv.write_text("crush,force\n0,0\n1,7.5\n")
    assert spec.load(path).network().elements["crush"].params["curve"][1, 1] == 7.5


API_CASES = [
    (
        np.vstack([D, F]).T,
        r"curve: a curve array has 2 rows \(deflections, forces\), got shape "
        r"\(4, 2\): pass its transpose",
    ),
    (np.zeros(3), r"curve: a curve array has shape \(2, n\)"),
    (([0.0, 1.0, 2.0], [0.0, 1.0]), r"curve.force: 3 deflection\(s\) but 2 force\(s\)"),
    (([0.0, 1.0], [0.0, "1 m"]), r"curve.force\[1\]: '1 m' has units of m"),
    (np.array([[0.0, 1.0], [0.0, np.nan]]), r"curve.force\[1\]: force nan N is not finite"),
    ((np.array([1.0, 0.5]), np.array([0.0, 1.0])), r"curve.deflection\[1\]: deflections must"),
    ("0.1 m", r"curve: a curve is \{deflection"),
    (5.0, r"curve: a curve is \{deflection"),
    ({"deflection": [0, 1]}, r"curve.force: missing 'force'"),
    ({"file": "no/such.csv"}, r"curve.file: no such file 'no/such.csv'"),
]


@pytest.mark.parametrize("curve, expected", API_CASES)
def test_bad_curves_in_python(curve_type, curve, expected):
    net = netsim.Network().mass("car", M, v0=V0).fixed("wall")
    with pytest.raises(netsim.NetsimError) as info:
        net.add("crush", TYPE, "car", "wall", curve=curve)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"element 'crush' ({TYPE}): curve")
    assert re.search(expected, message), message
