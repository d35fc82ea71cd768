"""Issue 9, "The measured test": models/barrier-crush-10146.yaml against NHTSA test 10146.

The model is a crush-spring built by ``netsim crush-curve`` from curve 93 at CFC 180, in
contact with the rigid barrier (it never pulls, so it is the contact).  The references are the
test's own figures from ``netsim pulse ... --cfc 180 --json`` (the same CFC class), and the
ranking is ``netsim compare`` over the whole record, 0 to 299.9 ms, against every linear model
of models/.  ``netsim fit`` of a crush-spring's k_unload and scale is checked on a pulse with a
closed form.
"""

import contextlib
import io
import json
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from netsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
EV5 = ROOT / "data" / "nhtsa-10146" / "v10146.EV5"
MODEL = ROOT / "models" / "barrier-crush-10146.yaml"
CURVE = ROOT / "models" / "barrier-crush-10146-curve.csv"
TEST = [str(EV5), "--curve", "93", "--cfc", "180"]
MASS = 1719.0  # kg, data/README.md
# the command the model's description names, which wrote its curve CSV
CRUSH_CURVE = (
    "netsim crush-curve data/nhtsa-10146/v10146.EV5 --curve 93 --cfc 180 --mass 1719 "
    "--out models/barrier-crush-10146-curve.csv"
)
# Every linear model of models/ (no element with modes, no nonlinear law).
LINEAR = [
    "spring-mass",
    "kelvin-filtered",
    "kelvin-raw",
    "maxwell",
    "maxwell-transition",
    "hybrid-parallel",
    "hybrid-series",
    "two-mass",
    "fig14-kelvin",
    "fig14-maxwell",
]


def run(argv: list[str]) -> tuple[int, str, str]:
    """``netsim ARGV`` in-process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def measured() -> dict:
    code, out, _ = run(["pulse", *TEST, "--json"])
    assert code == 0
    return json.loads(out)


@pytest.fixture(scope="module")
def compared(measured) -> dict:
    """The model as identified (--no-fit: k_unload and scale come from crush-curve), rated by
    netsim compare on the test's pulse at CFC 180 over the whole record."""
    code, out, _ = run(["compare", *TEST, str(MODEL), "--no-fit", "--json"])
    assert code == 0
    report = json.loads(out)
    # compare's reference is the pulse analysis that netsim pulse prints
    assert report["v0"] == measured["v0"]
    assert report["contact"] == [0.0, measured["t_separation"]]
    assert report["window"] == [0.0, pytest.approx(0.2999)]
    (row,) = report["ranking"]
    return row


def k_unload() -> float:
    """The model's k_unload [N/m]."""
    return float(yaml.safe_load(MODEL.read_text())["parameters"]["k_unload"].split()[0])


def test_every_linear_model_is_listed():
    """LINEAR is every model of models/ whose elements are all linear without modes."""
    from netsim import spec
    from netsim.elements import element_types

    types = element_types()
    found = []
    for path in sorted((ROOT / "models").glob("*.yaml")):
        kinds = [types[e.type] for e in spec.load(path).spec.elements.values()]
        if all(k.linear is True and not k.modes for k in kinds):
            found.append(path.stem)
    assert sorted(found) == sorted(LINEAR)


# -- the model is what netsim crush-curve gives ---------------------------------------------
def test_the_curve_is_what_the_described_command_writes(tmp_path):
    model = yaml.safe_load(MODEL.read_text())
    assert CRUSH_CURVE in " ".join(model["description"].split())
    out = tmp_path / "curve.csv"
    argv = CRUSH_CURVE.split()[1:]
    argv[argv.index("--out") + 1] = str(out)
    argv[1] = str(ROOT / argv[1])
    code, text, err = run([*argv, "--json"])
    assert code == 0
    assert "adds 2207 J (energy_clipped)" in err and "with scale 0.989892" in err
    assert out.read_bytes() == CURVE.read_bytes()
    figures = json.loads(text)
    assert k_unload() == pytest.approx(figures["k_unload"], rel=1e-7)
    absorbed, clipped = figures["energy_absorbed"], figures["energy_clipped"]
    assert model["parameters"]["scale"] == pytest.approx(absorbed / (absorbed + clipped), 1e-6)
    assert model["parameters"]["m"] == "1719 kg"
    assert model["elements"]["crush"]["type"] == "crush-spring"
    assert model["nodes"]["barrier"] == {"fixed": True}


# -- what it must show: the measured test ----------------------------------------------------
def test_maximum_crush_within_1_cm_and_its_time_within_2_ms(compared):
    assert abs(compared["crush_error"]) < 0.01
    assert abs(compared["t_max_crush_error"]) < 0.002


def test_separation_within_5_ms_and_rebound_within_0_3_m_s(compared):
    assert abs(compared["t_separation_error"]) < 0.005
    assert abs(compared["rebound_error"]) < 0.3


def top_force() -> float:
    """scale F(C) [N]: the crush-spring's force at the top of its curve, the CSV's last
    loading row (the model stops there: scale makes it absorb the test's energy there)."""
    rows = [ln.split(",") for ln in CURVE.read_text().splitlines()[1:]]
    f_max = [float(r[1]) for r in rows if r[2] == "loading"][-1]
    return yaml.safe_load(MODEL.read_text())["parameters"]["scale"] * f_max


def test_the_unloading_is_the_linear_closed_form(measured, compared):
    """From its largest crush the crush-spring unloads along k_unload: the car leaves after a
    quarter period (pi/2) sqrt(m/k) at f_top / sqrt(k m), f_top = scale F(C)."""
    t_m = measured["t_max_crush"] + compared["t_max_crush_error"]
    t_sep = measured["t_separation"] + compared["t_separation_error"]
    v_r = measured["rebound_velocity"] + compared["rebound_error"]
    assert t_sep - t_m == pytest.approx(np.pi / 2 * np.sqrt(MASS / k_unload()), rel=1e-6)
    assert -v_r == pytest.approx(top_force() / np.sqrt(k_unload() * MASS), rel=1e-6)


def test_a_linear_unloading_does_not_give_both_the_time_and_the_speed(measured, compared):
    """The model's description: the k_unload that unloads in the test's time (from the model's
    top to the test's separation) leaves 0.8 m/s too fast; the tolerances leave a band of k
    1.4 wide (a separation within 5 ms needs k <= k_late, a rebound within 0.3 m/s k >= k_slow),
    and the energy-equivalent k_unload lies in it."""
    t_m = measured["t_max_crush"] + compared["t_max_crush_error"]
    v_r = abs(measured["rebound_velocity"])

    def k_for(duration: float) -> float:
        return MASS * (np.pi / 2 / duration) ** 2

    k_time = k_for(measured["t_separation"] - t_m)
    assert top_force() / np.sqrt(k_time * MASS) - v_r > 0.8
    k_late = k_for(measured["t_separation"] - 0.005 - t_m)
    k_slow = (top_force() / (v_r + 0.3)) ** 2 / MASS
    assert k_slow < k_unload() < k_late < 1.5 * k_slow


# -- netsim compare over the whole record ----------------------------------------------------
@pytest.fixture(scope="module")
def linear_ranking() -> list[dict]:
    """Every linear model, each fitted to the crush over the contact, rated over the record."""
    argv = ["compare", *TEST, *(str(ROOT / "models" / f"{n}.yaml") for n in LINEAR), "--json"]
    code, out, _ = run(argv)  # stderr: parameters at their search bounds, as warnings
    assert code == 0
    report = json.loads(out)
    assert report["window"] == [0.0, pytest.approx(0.2999)]
    assert sorted(r["model"] for r in report["ranking"]) == sorted(LINEAR)
    return report["ranking"]


def test_compare_rates_it_above_every_linear_model(linear_ranking, compared):
    """Rated by netsim compare on the same test, filter and window as the fitted linear
    models: ahead of the best of them by far, because after separation they pull the car
    back into the barrier (rebound errors of 8 to 13 m/s) while it coasts."""
    assert compared["score"] > max(r["score"] for r in linear_ranking) + 0.3
    rebounds = [r["rebound_error"] for r in linear_ranking if r["rebound_error"] is not None]
    assert all(abs(e) > 5 for e in rebounds if np.isfinite(e))


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("NETSIM_SLOW"), reason="set NETSIM_SLOW=1 (minutes)")
def test_one_compare_with_every_model_fitted_ranks_it_first():
    """The literal claim: one netsim compare, every model fitted to the crush over the
    contact, the crush-spring's k_unload and scale included, rated 0 to 299.9 ms."""
    models = [str(MODEL), *(str(ROOT / "models" / f"{n}.yaml") for n in LINEAR)]
    code, out, _ = run(["compare", *TEST, *models, "--json"])
    assert code == 0
    ranking = json.loads(out)["ranking"]
    assert ranking[0]["model"] == "barrier-crush-10146"
    assert {r["model"] for r in ranking[1:]} == set(LINEAR)
    assert ranking[0]["score"] > ranking[1]["score"] + 0.3
    # the model's description: the fit to the crush over the contact stiffens the unloading
    mine = ranking[0]
    assert mine["fitted"]["k_unload"] == pytest.approx(31.27e6, rel=0.01)
    assert mine["fitted"]["k_unload"] > k_unload()
    assert mine["fitted"]["scale"] == pytest.approx(0.98841, rel=1e-3)
    assert mine["t_separation_error"] == pytest.approx(-0.0051, abs=2e-4)
    assert mine["rebound_error"] == pytest.approx(0.21, abs=0.02)


# -- netsim fit fits a crush-spring ----------------------------------------------------------
M, V0, K, K2 = 1000.0, 10.0, 1.0e6, 4.0e6  # kg, m/s, N/m, N/m


def bilinear_pulse(path: Path) -> None:
    """A mass M at V0 on a linear loading K that unloads along K2, as a pulse CSV: loading
    x = (V0/w) sin(w t) to t_m = pi / (2 w); unloading x - x_p = (C - x_p) cos(w2 (t - t_m))
    to zero force a quarter period of w2 later; then free flight (a = 0)."""
    w, w2 = np.sqrt(K / M), np.sqrt(K2 / M)
    C, t_m = V0 / w, np.pi / (2 * w)
    x_p = C * (1 - K / K2)
    t = np.arange(-0.005, 0.15, 1e-4)
    a = np.zeros_like(t)
    load = (t >= 0) & (t <= t_m)
    unload = (t > t_m) & (t <= t_m + np.pi / (2 * w2))
    a[load] = -V0 * w * np.sin(w * t[load])
    a[unload] = -(w2**2) * (C - x_p) * np.cos(w2 * (t[unload] - t_m))
    rows = "\n".join(f"{ti!r},{ai!r}" for ti, ai in zip(t.tolist(), a.tolist()))
    path.write_text(f"# v0: {V0} m/s\nt [s],a [m/s2]\n{rows}\n")


CRUSH_MODEL = f"""name: crush
parameters: {{k_unload: 3 MN/m, scale: 1.2}}
nodes:
  car: {{mass: {M} kg, v0: {V0} m/s}}
  wall: {{fixed: true}}
elements:
  crush: {{type: crush-spring, from: car, to: wall, k_unload: k_unload, scale: scale,
          curve: {{deflection: [0 m, 1 m], force: [0 N, {K / 1e3} kN]}}}}
simulate: {{t_end: 0.15 s}}
"""


def fit_bilinear(tmp_path: Path) -> tuple[dict, dict]:
    """netsim fit of CRUSH_MODEL (started 25 % and 20 % off) to the bilinear pulse: its JSON
    and the fitted file's parameters."""
    data, model, out = tmp_path / "bilinear.csv", tmp_path / "crush.yaml", tmp_path / "f.yaml"
    bilinear_pulse(data)
    model.write_text(CRUSH_MODEL)
    code, text, err = run(["fit", str(model), "--data", str(data), "--out", str(out), "--json"])
    assert code == 0, err
    return json.loads(text), yaml.safe_load(out.read_text())["parameters"]


def test_fit_recovers_k_unload_and_scale_of_a_crush_spring(tmp_path, monkeypatch):
    """netsim fit of a crush-spring's k_unload and scale, from 25 % and 20 % off.

    The fit ran a crush-spring through simulate, whose energy check fails at the fit's rtol
    on a measured curve (1.2e-5 against 1e-5 on test 10146) and whose retry (Radau at rtol
    1e-10) started from the first attempt's end state: an evaluation's maximum crush was
    1.167 m for 0.7508 m.  Here every acceptance check of simulate fails: the fit must not
    depend on them."""
    import netsim.solve

    monkeypatch.setattr(netsim.solve, "_fails", lambda *args: "forced to fail")
    fit, fitted = fit_bilinear(tmp_path)
    assert fit["params"]["k_unload"]["value"] == pytest.approx(K2, rel=1e-3)
    assert fit["params"]["scale"]["value"] == pytest.approx(1.0, rel=1e-4)
    assert fit["converged"] and fit["warnings"] == []
    assert fit["method"] == "LSODA+exact"  # the loading curve, then the linear unloading
    assert fitted["k_unload"] == pytest.approx(K2, rel=1e-3)


# -- compare --window ------------------------------------------------------------------------
POLE = ROOT / "data" / "synthetic" / "maxwell-pole.csv"


def compare_pole(*options: str, text: bool = False):
    """netsim compare of spring-mass (not fitted) on the synthetic pole pulse: its JSON, or
    the first line it prints."""
    argv = ["compare", str(POLE), str(ROOT / "models" / "spring-mass.yaml"), "--cfc", "180"]
    code, out, err = run([*argv, "--no-fit", *options, *([] if text else ["--json"])])
    assert code == 0, err
    return out.splitlines()[0] if text else json.loads(out)


def test_compare_rates_the_whole_record_by_default():
    """It rated only to the test's separation (the contact), where a model that stays on the
    barrier has not yet failed."""
    report = compare_pole()
    end = float(POLE.read_text().split()[-1].split(",")[0])  # the last sample's time [s]
    assert report["window"] == [0.0, pytest.approx(end, abs=1e-9)]
    contact = report["contact"][1]
    assert 0 < contact < 0.6 * end
    header = compare_pole(text=True)
    assert f"contact 0-{contact * 1e3:.1f} ms" in header and f"rated 0-{end * 1e3:.1f} ms" in header
    assert compare_pole("--window", "contact")["window"] == [0.0, contact]
    assert compare_pole("--window", "150 ms")["window"] == [0.0, 0.15]
    # a time up to one sample past the last is the end of the record (300 ms for 299.9 ms)
    assert compare_pole("--window", "250.09 ms")["window"] == report["window"]


@pytest.mark.parametrize(
    "value, message",
    [
        ("0", "--window 0: must be > 0 s"),
        ("-5 ms", "--window -5 ms: must be > 0 s"),
        ("300 kg", "--window 300 kg:"),
        ("soon", "--window soon:"),
        ("250.2 ms", "--window 250.2 ms: 250.2 ms is past the end of the record (250 ms)"),
    ],
)
def test_compare_window_bad_values(value, message, tmp_path):
    plot = tmp_path / "cmp.png"
    argv = ["compare", str(POLE), str(ROOT / "models" / "spring-mass.yaml"), "--no-fit"]
    code, out, err = run([*argv, "--window", value, "--plot", str(plot)])
    assert code == 2 and out == ""
    assert err.startswith(f"netsim: error: {message}") and err.count("\n") == 1, err
    assert "record" in err and "Traceback" not in err
    assert not plot.exists()
