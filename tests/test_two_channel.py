"""netsim fit on several channels at once, and the two-mass model of test 10146 (issue 10).

The references are independent of netsim's assembly: a two-mass chain's response is the matrix
exponential of its state matrix written out here, a spring-mass's is its closed form, and the
weighted cost of several channels is minimised here by scipy.
"""

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import yaml
from scipy.optimize import minimize_scalar

from netsim import spec
from netsim.cli import main
from netsim.fit import Channel, fit
from netsim.pulse import analyse, read_pulse

ROOT = Path(__file__).resolve().parents[1]
EV5 = ROOT / "data" / "nhtsa-10146" / "v10146.EV5"
TWO_MASS = ROOT / "models" / "two-mass-10146.yaml"
G = 9.80665
DT = 1e-4

# -- a two-mass chain with known parameters: barrier -(k1, c1)- fore -(k2, c2)- aft ------------
TRUTH = {"k1": 2.0e6, "c1": 2.0e4, "k2": 8.0e5, "c2": 1.0e4}
M_FORE, M_AFT, V0 = 300.0, 1200.0, 12.0

CHAIN = """
name: chain
description: barrier -(k1, c1)- fore -(k2, c2)- aft, both masses at v0 (one shared parameter)
parameters: {m_fore: 300 kg, m_aft: 1200 kg, v0: 10 m/s, k1: K1, c1: C1, k2: K2, c2: C2}
nodes:
  aft: {mass: m_aft, v0: v0}
  fore: {mass: m_fore, v0: v0}
  barrier: {fixed: true}
elements:
  front_spring: {type: spring, from: fore, to: barrier, k: k1}
  front_damper: {type: damper, from: fore, to: barrier, c: c1}
  link_spring: {type: spring, from: aft, to: fore, k: k2}
  link_damper: {type: damper, from: aft, to: fore, c: c2}
simulate: {t_end: 0.2 s, dt: 0.1 ms}
"""


def chain_accelerations(k1, c1, k2, c2, t_end=0.2):
    """Accelerations [m/s^2] of (fore, aft) at t from contact: s' = A s with the state
    s = (x_fore, x_aft, v_fore, v_aft), x toward the barrier, s(0) = (0, 0, V0, V0); each
    sample is expm(A t) s(0), so no step error accumulates."""
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2] = [-(k1 + k2) / M_FORE, k2 / M_FORE, -(c1 + c2) / M_FORE, c2 / M_FORE]
    A[3] = [k2 / M_AFT, -k2 / M_AFT, c2 / M_AFT, -c2 / M_AFT]
    t = np.arange(-50, round(t_end / DT) + 1) * DT
    s0 = np.array([0.0, 0.0, V0, V0])
    acc = np.zeros((len(t), 2))
    for i, ti in enumerate(t):
        if ti >= 0:
            acc[i] = (A @ scipy.linalg.expm(A * ti) @ s0)[2:]
    return t, acc[:, 0], acc[:, 1]


def write_channels(path: Path, t, columns: dict, v0=V0, mass=M_FORE + M_AFT) -> Path:
    """A CSV of acceleration columns in g with the header lines netsim reads v0 and mass from."""
    head = ",".join(["t_s", *columns])
    rows = "\n".join(
        ",".join([f"{ti:.6f}", *(f"{c[i] / G:.15g}" for c in columns.values())])
        for i, ti in enumerate(t)
    )
    path.write_text(f"# v0: {v0} m/s\n# mass: {mass} kg\n{head}\n{rows}\n")
    return path


def chain_model(tmp_path: Path, factor: float = 1.3) -> Path:
    text = CHAIN
    for name, value in TRUTH.items():
        text = text.replace(name.upper(), repr(value * factor))
    path = tmp_path / "chain.yaml"
    path.write_text(text)
    return path


def test_two_channel_fit_recovers_the_parameters_of_a_two_mass_chain(tmp_path, capsys):
    """Both channels in one CSV: --accel-col after each --data picks that file's channel."""
    t, a_fore, a_aft = chain_accelerations(**TRUTH)
    data = write_channels(tmp_path / "test.csv", t, {"a_fore_g": a_fore, "a_aft_g": a_aft})
    model, out = chain_model(tmp_path), tmp_path / "fitted.yaml"
    args = ["fit", str(model), "--data", str(data), "--accel-col", "a_aft_g", "--node", "aft"]
    args += ["--data", str(data), "--accel-col", "a_fore_g", "--node", "fore", "--weight", "3"]
    assert main([*args, "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    for name, value in TRUTH.items():  # started 30 % off
        assert report["params"][name]["value"] == pytest.approx(value, rel=2e-4), name
    assert [(c["channel"], c["node"], c["weight"]) for c in report["channels"]] == [
        ("a_aft_g", "aft", 1.0),
        ("a_fore_g", "fore", 3.0),
    ]
    assert report["rms_crush"] < 1e-5 and report["v0"] == V0
    rec = yaml.safe_load(out.read_text())["fitted"]
    assert [(c["data"], c["channel"], c["node"]) for c in rec["channels"]] == [
        (str(data), "a_aft_g", "aft"),
        (str(data), "a_fore_g", "fore"),
    ]
    assert rec["mass_kg"] == M_FORE + M_AFT and rec["v0_m_s"] == V0 and "data" not in rec
    # The masses share the parameter v0: the test's speed is written into it.  It used to be
    # left at the model's 10 m/s, stale and unused, with numbers written into the nodes, so a
    # refit of the written file tried to fit that v0 and failed (exit 1).
    written = yaml.safe_load(out.read_text())
    assert written["nodes"]["aft"]["v0"] == written["nodes"]["fore"]["v0"] == "v0"
    assert float(written["parameters"]["v0"]) == V0
    assert main(["fit", str(out), *args[2:], "--out", str(tmp_path / "again.yaml")]) == 0
    capsys.readouterr()


SPRING_MASS = """
name: spring-mass
parameters: {m: 1200 kg, v0: 12 m/s, k: 1.2e6 N/m}
nodes:
  car: {mass: m, v0: v0}
  wall: {fixed: true}
elements:
  spring: {type: spring, from: car, to: wall, k: k}
simulate: {t_end: 0.2 s, dt: 1 ms}
"""


@pytest.mark.parametrize("weights", [(1.0, 1.0), (1.0, 4.0)])
def test_channels_residuals_stack_scaled_by_their_peaks_times_root_weights(
    tmp_path, capsys, weights
):
    """Two channels that no one k fits (k = 1e6 and 1.5e6 N/m): the fitted k minimises
    sum_i w_i sum_t ((x(k, t) - x_i(t)) / max|x_i|)^2 over the common window, with x(k, t) =
    v0 / w sin(w t) the spring-mass closed form (minimised here by scipy)."""
    m, v0 = 1200.0, 12.0
    files, channels = [], []
    for k in (1.0e6, 1.5e6):
        w = np.sqrt(k / m)
        t = np.arange(-50, 1201) * DT
        a = np.where(t >= 0, -v0 * w * np.sin(w * np.clip(t, 0, None)), 0.0)
        files.append(write_channels(tmp_path / f"k{k:g}.csv", t, {"a_g": a}, v0, m))
        p = read_pulse(files[-1])
        channels.append(analyse(p.t, p.a, p.v0))
    t_end = max(d.t_separation for d in channels)  # the softer spring's, the later

    def cost(k: float) -> float:
        total = 0.0
        for wt, d in zip(weights, channels):
            keep = (d.t >= 0) & (d.t <= t_end)
            x = v0 / np.sqrt(k / m) * np.sin(np.sqrt(k / m) * d.t[keep])
            total += wt * np.sum(((x - d.x[keep]) / np.max(np.abs(d.x[keep]))) ** 2)
        return total

    best = minimize_scalar(cost, bounds=(1.0e6, 1.5e6), method="bounded", options={"xatol": 1})
    model = tmp_path / "sm.yaml"
    model.write_text(SPRING_MASS)
    args = ["fit", str(model), "--params", "k", "--out", str(tmp_path / "f.yaml"), "--json"]
    for f, wt in zip(files, weights):
        args += ["--data", str(f), "--node", "car", "--weight", str(wt)]
    result = fit(
        spec.load(model),
        [Channel(d, "car", wt) for d, wt in zip(channels, weights)],
        ["k"],
        mass=m,
    )
    assert result.values["k"] == pytest.approx(best.x, rel=1e-5)
    assert 1.0e6 < result.values["k"] < 1.5e6
    assert result.window == (0.0, pytest.approx(t_end))
    assert main(args) == 0  # the command line stacks the same residual
    report = json.loads(capsys.readouterr().out)
    assert report["params"]["k"]["value"] == pytest.approx(best.x, rel=1e-5)


# -- the two-mass model of test 10146 -----------------------------------------------------------
def test_two_mass_10146_is_the_two_channel_fit_its_description_names(tmp_path, capsys):
    """Two masses summing to the test's 1719 kg, contact with the barrier, and values that are
    the optimum of the command in its description (re-run from them, the fit stays put)."""
    model = spec.load(TWO_MASS)
    net = model.network()
    masses = {n: nd.mass for n, nd in net.nodes.items() if nd.mass > 0}
    assert set(masses) == {"aft", "fore"} and sum(masses.values()) == pytest.approx(1719.0)
    contacts = {(e.from_, e.to) for e in model.spec.elements.values() if e.type == "contact"}
    assert {("aft", "barrier"), ("fore", "barrier")} <= contacts
    rec = model.spec.fitted
    assert [(c["channel"], c["node"], c["filter"]) for c in rec["channels"]] == [
        ("curve 93", "aft", "CFC 60 (J211)"),
        ("curve 95", "fore", "CFC 60 (J211)"),
    ]
    command = model.spec.description.split("by: netsim ")[1].split()
    assert command[:2] == ["fit", "models/two-mass-10146.yaml"]
    out = tmp_path / "again.yaml"
    argv = [str(ROOT / a) if a.startswith(("models/", "data/")) else a for a in command]
    argv[argv.index("--out") + 1] = str(out)
    assert main([*argv, "--json", "--max-nfev", "3"]) == 0
    report = json.loads(capsys.readouterr().out)
    for name, p in report["params"].items():
        assert p["value"] == pytest.approx(rec["params"][name]["value"], rel=1e-4), name
    assert report["converged"] and report["rms_crush"] < 3.5e-3


def compare(curve: int, node: str, models: list[Path], capsys) -> list[dict]:
    # rated over each channel's contact, the window the two-mass model was fitted over
    args = ["compare", str(EV5), *map(str, models), "--curve", str(curve), "--cfc", "60"]
    args += ["--window", "contact"]
    main([*args, "--node", node, "--keep-fitted", "--json"])
    return json.loads(capsys.readouterr().out)["ranking"]


def test_two_mass_model_rates_higher_on_curve_95_than_single_mass_models(capsys):
    """On the fore-frame's channel (curve 95) the two-mass model, as fitted to both channels,
    outranks the paper's single-mass models, each fitted to curve 95 itself (their best)."""
    singles = [ROOT / "models" / f"{m}.yaml" for m in ("spring-mass", "kelvin-filtered", "maxwell")]
    ranking = compare(95, "fore", [*singles, TWO_MASS], capsys)
    first, rest = ranking[0], ranking[1:]
    assert first["model"] == "two-mass-10146" and first["node"] == "fore" and first["as_fitted"]
    assert len(rest) == 3 and all(r["node"] == "car" and not r["as_fitted"] for r in rest)
    assert first["score"] > max(r["score"] for r in rest) + 0.02
    assert first["rms_crush"] < 4e-3 < min(r["rms_crush"] for r in rest)


def single_mass_models() -> list[Path]:
    out = []
    for path in sorted((ROOT / "models").glob("*.yaml")):
        net = spec.load(path).network()
        driven = any(nd.prescribed is not None for nd in net.nodes.values())
        # a vehicle model: one mass, and no motion given (not the occupant model)
        if sum(nd.mass > 0 for nd in net.nodes.values()) == 1 and not driven:
            out.append(path)
    return out


@pytest.mark.slow
def test_two_mass_model_ranks_first_on_both_channels_among_all_bundled_models(capsys):
    """Every linear single-mass model file in models/, fitted by compare to each channel
    itself (a model whose fit fails is left out of the ranking), against the two-mass model as
    fitted to both: first on curve 95 (the claim) and on curve 93 too.  (The crush model
    barrier-crush-10146, whose loading curve is curve 93 itself, is left out: it is built from
    that channel.)  About 30 s."""
    singles = [p for p in single_mass_models() if p.stem != "barrier-crush-10146"]
    assert len(singles) >= 8
    for curve, node in ((95, "fore"), (93, "aft")):
        ranking = compare(curve, node, [*singles, TWO_MASS], capsys)
        assert ranking[0]["model"] == "two-mass-10146", (curve, ranking[:2])
        assert ranking[0]["node"] == node and ranking[0]["as_fitted"]


# -- bad input: one line, exit 2, nothing written -----------------------------------------------
def refused(argv: list[str], capsys, *says: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("netsim: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for s in says:
        assert s in err, err
    return err


def test_node_the_model_lacks_is_refused_with_a_suggestion(tmp_path, capsys):
    out = tmp_path / "f.yaml"
    ev5 = str(EV5)
    two = ["fit", str(TWO_MASS), "--data", ev5, "--curve", "93", "--node", "aft"]
    refused(
        [*two, "--data", ev5, "--curve", "95", "--node", "froe", "--out", str(out)],
        capsys,
        "--node froe: ",
        "has no node 'froe' (did you mean 'fore'? its masses: aft, fore)",
    )
    refused(  # one channel too
        ["fit", str(TWO_MASS), "--data", ev5, "--curve", "93", "--node", "Aft", "--out", str(out)],
        capsys,
        "did you mean 'aft'?",
    )
    refused(
        [*two, "--data", ev5, "--curve", "95", "--node", "barrier", "--out", str(out)],
        capsys,
        "node 'barrier' of",
        "has no mass",
    )
    refused(
        ["compare", ev5, str(TWO_MASS), "--curve", "95", "--node", "forr"],
        capsys,
        "did you mean 'fore'?",
    )
    maxwell = str(ROOT / "models" / "maxwell.yaml")  # single masses only, none of them 'fore'
    refused(["compare", ev5, maxwell, "--curve", "95", "--node", "fore"], capsys, "no node 'fore'")
    assert not out.exists()


def test_node_count_must_match_data(tmp_path, capsys):
    out = ["--out", str(tmp_path / "f.yaml")]
    base = ["fit", str(TWO_MASS), "--data", str(EV5), "--curve", "93"]
    refused(
        [*base, "--data", str(EV5), "--curve", "95", "--node", "fore", *out],
        capsys,
        "2 --data files but 1 --node option: give one --node after each --data",
    )
    refused(
        [*base, "--node", "aft", "--node", "fore", "--data", str(EV5), "--curve", "95", *out],
        capsys,
        "--curve 93: 2 --node options follow it",
    )
    refused(
        ["fit", str(TWO_MASS), "--node", "aft", *base[2:], "--data", str(EV5), "--node", "x"],
        capsys,
        "--node aft: it comes before the first --data",
    )
    refused([*base, "--node", "aft", "--weight", "0", *out], capsys, "--weight: '0'")
    refused([*base, "--node", "aft", "--weight", "nan", *out], capsys, "positive number")


def test_data_files_with_different_v0_are_refused(tmp_path, capsys):
    t, a_fore, a_aft = chain_accelerations(**TRUTH)
    one = write_channels(tmp_path / "one.csv", t, {"a_aft_g": a_aft}, v0=12.0)
    two = write_channels(tmp_path / "two.csv", t, {"a_fore_g": a_fore}, v0=12.5)
    out = tmp_path / "f.yaml"
    argv = ["fit", str(chain_model(tmp_path)), "--data", str(one), "--node", "aft"]
    argv += ["--data", str(two), "--node", "fore", "--out", str(out)]
    refused(
        argv,
        capsys,
        f"--data {two}: its V0 12.5 m/s (file header) differs from V0 12 m/s (file header) "
        f"of --data {one} by 4.00%",
        "give --v0",
    )
    other = write_channels(tmp_path / "heavy.csv", t, {"a_fore_g": a_fore}, mass=1600)
    refused(
        [*argv[:6], "--data", str(other), "--node", "fore", "--out", str(out)],
        capsys,
        "test mass 1600 kg differs from 1500 kg",
    )
    assert not out.exists()
    # within the tolerance (0.05 %) they are one test's: the fit runs, held at the first V0
    near = write_channels(tmp_path / "near.csv", t, {"a_fore_g": a_fore}, v0=12.006)
    argv[argv.index(str(two))] = str(near)
    assert main([*argv, "--max-nfev", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["v0"] == 12.0


def test_options_before_the_first_data_apply_to_every_file(tmp_path, capsys):
    """--curve before the first --data is every file's default; after one, that file's."""
    out = tmp_path / "f.yaml"
    argv = ["fit", str(TWO_MASS), "--curve", "93", "--cfc", "60", "--data", str(EV5)]
    argv += ["--node", "aft", "--data", str(EV5), "--curve", "95", "--node", "fore"]
    assert main([*argv, "--out", str(out), "--max-nfev", "1", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [c["channel"] for c in report["channels"]] == ["curve 93", "curve 95"]
    # one --data: an option before it is its own, as before
    argv = ["fit", str(TWO_MASS), "--node", "fore", "--curve", "95", "--data", str(EV5)]
    assert main([*argv, "--out", str(out), "--force", "--max-nfev", "1", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["node"] == "fore" and "channels" not in report
