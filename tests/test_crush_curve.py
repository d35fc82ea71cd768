"""``netsim crush-curve``: the measured force-crush curve, its energies and its bad inputs."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from netsim.cli import main
from netsim.curves import read_curve as read_curve_file
from netsim.errors import NetsimWarning
from netsim.pulse import analyse, cfc_filter, read_pulse
from netsim.pulse.crush_curve import _strictly_increasing, crush_curve

ROOT = Path(__file__).resolve().parents[1]
EV5 = ROOT / "data" / "nhtsa-10146" / "v10146.EV5"
SYNTH = ROOT / "data" / "synthetic"
NEVER_STOPS = ROOT / "tests" / "hostile" / "data" / "never-stops.csv"
TEST_MASS = 1719.0  # kg, test 10146 (data/README.md)
MEASURED = [str(EV5), "--curve", "93", "--cfc", "180", "--mass", "1719"]
KEYS = {"max_crush", "energy_absorbed", "energy_returned", "restitution", "k_unload"}
EXTRAS = {"f_max", "permanent_crush", "energy_clipped", "t_max_crush", "t_separation"}
EXTRAS |= {"mass", "v0", "v0_source", "warnings"}


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("netsim: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


def read_curve(path: Path) -> tuple[list[str], dict[str, np.ndarray]]:
    """The CSV's header and its (crush, force) rows by branch, read with the csv module."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    head, body = rows[0], rows[1:]
    branches = [r[2] for r in body]
    # loading rows first, then unloading rows: each branch is one block, in time order
    assert branches == sorted(branches), "branches interleaved"
    out = {
        b: np.array([[float(r[0]), float(r[1])] for r in body if r[2] == b]).reshape(-1, 2)
        for b in ("loading", "unloading")
    }
    assert set(branches) <= set(out)
    return head, out


# -- a closed form: linear loading k, linear unloading along a stiffer k2 -------------------------
M, V0, K, K2 = 1000.0, 10.0, 1.0e6, 4.0e6  # kg, m/s, N/m, N/m
W, W2 = np.sqrt(K / M), np.sqrt(K2 / M)  # rad/s
C = V0 / W  # max crush of the undamped spring, m
X_P = C * (1 - K / K2)  # where the unloading line F = k2 (x - x_p) reaches zero force
T_M, T_SEP = np.pi / (2 * W), np.pi / (2 * W) + np.pi / (2 * W2)
DT = 1e-5


def bilinear_pulse(k2: float = K2) -> tuple[np.ndarray, np.ndarray]:
    """The deceleration [m/s^2] of a mass M at V0 on a spring K that unloads along K2.

    Loading, x = (V0/w) sin(w t): a = -V0 w sin(w t) up to t_m = pi / (2 w), x = C.  Unloading
    along F = K2 (x - x_p) with x_p = C (1 - K/K2): x - x_p = (C - x_p) cos(w2 (t - t_m)),
    a = -w2^2 (C - x_p) cos(w2 (t - t_m)), zero force at t_m + pi / (2 w2), then free flight
    (a = 0) at the rebound velocity -w2 (C - x_p) = -V0 sqrt(K/K2).
    """
    w2, x_p = np.sqrt(k2 / M), C * (1 - K / k2)
    t = np.arange(-0.005, 0.15, DT)
    a = np.zeros_like(t)
    load = (t >= 0) & (t <= T_M)
    unload = (t > T_M) & (t <= T_M + np.pi / (2 * w2))
    a[load] = -V0 * W * np.sin(W * t[load])
    a[unload] = -(w2**2) * (C - x_p) * np.cos(w2 * (t[unload] - T_M))
    return t, a


def test_an_unloading_softer_than_the_loading_is_flagged():
    # along K/2 the unloading returns the energy only at x_p = C (1 - 2) = -C, past zero crush
    t, a = bilinear_pulse(K / 2)
    with pytest.warns(NetsimWarning, match="only past zero crush"):
        cc = crush_curve(t, a, V0, M)
    assert cc.k_unload == pytest.approx(K / 2, rel=1e-6)
    assert cc.permanent_crush == pytest.approx(-C, rel=1e-6)
    assert any("only past zero crush" in w for w in cc.warnings)


def test_bilinear_spring_against_its_closed_form():
    t, a = bilinear_pulse()
    cc = crush_curve(t, a, V0, M)
    f_max = K * C
    assert cc.max_crush == pytest.approx(C, rel=1e-7)
    assert cc.t_max_crush == pytest.approx(T_M, abs=1e-7)
    assert cc.t_separation == pytest.approx(T_SEP, abs=DT)  # the first sample of free flight
    assert cc.f_max == pytest.approx(f_max, rel=1e-7)
    assert cc.energy_absorbed == pytest.approx(0.5 * M * V0**2, rel=1e-7)  # = K C^2 / 2
    assert cc.energy_returned == pytest.approx(f_max**2 / (2 * K2), rel=1e-6)
    assert cc.restitution == pytest.approx(np.sqrt(K / K2), rel=1e-6)
    assert cc.k_unload == pytest.approx(K2, rel=1e-6)
    assert cc.permanent_crush == pytest.approx(X_P, rel=1e-6)
    # the curve itself: F = K x while loading, F = K2 (x - x_p) while unloading
    assert cc.loading.crush[0] == 0 and cc.loading.crush[-1] == cc.max_crush
    assert np.all(np.diff(cc.loading.crush) > 0)
    assert np.max(np.abs(cc.loading.force - K * cc.loading.crush)) < 1e-6 * f_max
    # (the last row is the first sample of free flight, a little past x_p: there F = 0)
    f_unload = np.maximum(K2 * (cc.unloading.crush - X_P), 0)
    assert np.max(np.abs(cc.unloading.force - f_unload)) < 1e-6 * f_max
    assert np.all(np.diff(cc.unloading.t) > 0) and np.all(np.diff(cc.unloading.crush) < 0)
    assert cc.unloading.force[-1] == pytest.approx(0, abs=1e-9 * f_max)


def test_bilinear_spring_through_the_command(tmp_path, capsys):
    t, a = bilinear_pulse()
    data = tmp_path / "bilinear.csv"
    lines = [
        "# v0: 10 m/s",
        "t [s],a [m/s2]",
        *(f"{ti!r},{ai!r}" for ti, ai in zip(t.tolist(), a.tolist())),
    ]
    data.write_text("\n".join(lines) + "\n")
    out = tmp_path / "curve.csv"
    assert main(["crush-curve", str(data), "--mass", "1 t", "--out", str(out), "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)
    assert fig["k_unload"] == pytest.approx(K2, rel=1e-6)
    assert fig["restitution"] == pytest.approx(0.5, rel=1e-6)
    assert fig["mass"] == M and fig["v0"] == V0
    head, rows = read_curve(out)
    assert head == ["crush", "force", "branch"]
    load, unload = rows["loading"], rows["unloading"]
    # the table's area is the energy reported: what a crush-spring reading it absorbs
    assert np.trapezoid(load[:, 1], load[:, 0]) == pytest.approx(fig["energy_absorbed"], 1e-12)
    assert -np.trapezoid(unload[:, 1], unload[:, 0]) == pytest.approx(fig["energy_returned"], 1e-12)
    assert np.max(np.abs(load[:, 1] - K * load[:, 0])) < 1e-6 * K * C


# -- the measured test ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def measured():
    """Test 10146 curve 93 at CFC 180: the pulse analysis and the crush curve, in the API."""
    p = read_pulse(EV5, curve=93)
    res = analyse(p.t, cfc_filter(p.a, p.dt, 180), p.v0)
    with pytest.warns(NetsimWarning, match="loading force is negative"):
        return res, crush_curve(res.t, res.a, res.v0, TEST_MASS)


def test_measured_energies_are_the_kinetic_energies(measured):
    res, cc = measured
    m, v0 = TEST_MASS, res.v0
    v_at_max = float(np.interp(res.t_max_crush, res.t, res.v))
    # the work of the crush is the kinetic energy lost up to maximum crush...
    assert cc.energy_absorbed == pytest.approx(0.5 * m * (v0**2 - v_at_max**2), rel=1e-8)
    # ...and the work given back is the kinetic energy at separation
    assert cc.energy_returned == pytest.approx(0.5 * m * res.rebound_velocity**2, rel=1e-6)
    assert cc.restitution == pytest.approx(abs(res.rebound_velocity) / v0, rel=1e-6)
    assert cc.restitution == pytest.approx(res.restitution, rel=1e-6)
    # a linear unloading with k_unload from (C, f_max) leaves at the measured rebound velocity
    v_linear = cc.f_max / np.sqrt(cc.k_unload * m)
    assert v_linear == pytest.approx(abs(res.rebound_velocity), rel=1e-6)
    assert cc.permanent_crush == pytest.approx(cc.max_crush - cc.f_max / cc.k_unload, rel=1e-12)
    assert 0 < cc.permanent_crush < cc.max_crush
    # the figures are those of the pulse analysis, and f_max is the force where it ends
    assert (cc.max_crush, cc.t_max_crush) == (res.max_crush, res.t_max_crush)
    assert cc.t_separation == res.t_separation
    assert cc.f_max == pytest.approx(-m * np.interp(res.t_max_crush, res.t, res.a), rel=1e-12)
    assert cc.unloading.crush[0] == cc.loading.crush[-1] == cc.max_crush
    assert cc.unloading.force[0] == cc.f_max


@pytest.mark.parametrize(
    "argv",
    [MEASURED, *([str(f), "--cfc", "180", "--mass", "873"] for f in sorted(SYNTH.glob("*.csv")))],
    ids=["nhtsa-10146", *(f.stem for f in sorted(SYNTH.glob("*.csv")))],
)
def test_csv_columns_and_a_monotone_loading_branch(argv, tmp_path, capsys):
    out = tmp_path / "curve.csv"
    assert main(["crush-curve", *argv, "--out", str(out), "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)
    head, rows = read_curve(out)
    assert head == ["crush", "force", "branch"]
    load, unload = rows["loading"], rows["unloading"]
    assert load[0, 0] == 0 and np.all(np.diff(load[:, 0]) > 0)
    assert load[-1, 0] == fig["max_crush"] and load[-1, 1] == fig["f_max"]
    assert tuple(unload[0]) == tuple(load[-1])  # unloading starts at the top of loading
    assert np.all(np.diff(unload[:, 0]) < 0)  # the car moves back while it unloads
    assert abs(unload[-1, 1]) < 1e-9 * fig["f_max"]  # separation: the force is back to 0
    # a crush-spring reads the loading rows: forces >= 0, the negative ones written as 0
    assert np.all(load[:, 1] >= 0)
    area = fig["energy_absorbed"] + fig["energy_clipped"]
    assert np.trapezoid(load[:, 1], load[:, 0]) == pytest.approx(area, 1e-12)
    assert fig["energy_absorbed"] == pytest.approx(0.5 * fig["mass"] * fig["v0"] ** 2, rel=1e-7)
    assert read_curve_file({"file": str(out)}).shape == (2, len(load))


def test_json_has_the_issues_keys(tmp_path, capsys):
    out = tmp_path / "curve.csv"
    assert main(["crush-curve", *MEASURED, "--out", str(out), "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)
    assert set(fig) == KEYS | EXTRAS
    assert all(isinstance(fig[k], float) for k in KEYS | EXTRAS - {"v0_source", "warnings"})
    assert fig["mass"] == TEST_MASS
    # at CFC 180 the loading force dips below zero near 0.33 m of crush (see below)
    (warning,) = fig["warnings"]
    assert warning.startswith("the measured loading force is negative (down to -149.4 kN)")


def test_negative_loading_forces_are_written_as_zero(measured, tmp_path, capsys):
    """Curve 93 at CFC 180: the rows of negative force (the cross-member ringing) become
    0 N, the table gains their area, energy_clipped, and the warning gives the scale with
    which a crush-spring reading it absorbs the measured energy."""
    _, cc = measured
    negative = cc.loading.force < 0
    assert negative.sum() == 21 and cc.loading.force.min() < -1.4e5
    lo, hi = cc.loading.crush[negative][[0, -1]]
    assert 0.31 < lo < hi < 0.47
    # the area of the negative part alone, by the trapezoidal rule on the measured rows
    below = -np.trapezoid(np.minimum(cc.loading.force, 0.0), cc.loading.crush)
    assert cc.energy_clipped == pytest.approx(below, rel=1e-9) and 2000 < below < 2500
    crush, force = cc.table()
    assert np.array_equal(crush, cc.loading.crush)
    assert np.array_equal(force, np.where(negative, 0.0, cc.loading.force))
    assert not np.any(np.signbit(force))  # no -0.0 in the CSV
    out = tmp_path / "curve.csv"
    assert main(["crush-curve", *MEASURED, "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "energy clipped                   2.207 kJ" in cap.out
    scale = cc.energy_absorbed / (cc.energy_absorbed + cc.energy_clipped)
    assert "netsim: warning: the measured loading force is negative" in cap.err
    assert f"with scale {scale:.6g}" in cap.err and f"adds {below:.4g} J" in cap.err
    _, rows = read_curve(out)
    assert np.array_equal(rows["loading"][:, 1], force)
    assert np.trapezoid(force, crush) * scale == pytest.approx(cc.energy_absorbed, rel=1e-12)


def test_printed_table_and_plot(measured, tmp_path, capsys):
    _, cc = measured
    out, png = tmp_path / "curve.csv", tmp_path / "loop.png"
    assert main(["crush-curve", *MEASURED, "--out", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    for label, value in (
        ("maximum crush", f"{cc.max_crush:.4f} m "),
        ("energy absorbed", f"{cc.energy_absorbed / 1e3:.3f} kJ "),
        ("energy returned", f"{cc.energy_returned / 1e3:.3f} kJ "),
        ("restitution", f"{cc.restitution:.4f} - "),
        ("unloading stiffness", f"{cc.k_unload / 1e3:.1f} kN/m "),
        ("permanent crush", f"{cc.permanent_crush:.4f} m "),
        ("force at maximum crush", f"{cc.f_max / 1e3:.2f} kN "),
    ):
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(label))
        assert value in line, line
    assert f"wrote {out}" in text and f"wrote {png}" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_no_unloading_in_the_record(tmp_path, capsys):
    out = tmp_path / "curve.csv"
    argv = ["crush-curve", str(NEVER_STOPS), "--mass", "1000", "--out", str(out), "--json"]
    assert main(argv) == 0
    cap = capsys.readouterr()
    fig = json.loads(cap.out)
    for key in ("energy_returned", "restitution", "k_unload", "permanent_crush", "t_separation"):
        assert fig[key] is None, key
    assert "netsim: warning: no unloading branch" in cap.err
    _, rows = read_curve(out)
    assert len(rows["unloading"]) == 0 and np.all(np.diff(rows["loading"][:, 0]) > 0)


@pytest.mark.parametrize("name", ["nhtsa-10146", "nonlinear-pole", "maxwell-pole"])
def test_maximum_crush_and_rebound_are_the_extremes_of_the_record(name):
    # they were x and v interpolated linearly at t_m and t_separation: up to 1.8e-7 m below the
    # next sample's crush (the unloading branch rose above the maximum crush before it fell)
    # and 5e-6 m/s slower than a sample's rebound (the energy returned was 6e-5 off m v_r^2/2)
    p = read_pulse(EV5, curve=93) if name == "nhtsa-10146" else read_pulse(SYNTH / f"{name}.csv")
    res = analyse(p.t, cfc_filter(p.a, p.dt, 180), p.v0)
    t, v, a = res.t, res.v, res.a
    assert res.max_crush >= np.max(res.x)
    rebound = (t >= res.t_max_crush) & (t <= res.t_separation + p.dt)
    assert res.rebound_velocity <= np.min(v[rebound])
    # the trapezoidal rule's integrals (v, a linear in a step) to the zero, written by hand
    k = int(np.searchsorted(t, res.t_max_crush)) - 1
    assert res.max_crush == pytest.approx(res.x[k] + (res.t_max_crush - t[k]) * v[k] / 2, 1e-15)
    j = int(np.searchsorted(t, res.t_separation)) - 1
    v_r = v[j] + (res.t_separation - t[j]) * a[j] / 2
    assert res.rebound_velocity == pytest.approx(v_r, rel=1e-15)


def test_ties_in_crush_are_dropped_and_the_maximum_kept():
    x = np.array([0.0, 0.1, 0.1, 0.3, 0.2, 0.4, 0.5, 0.5])
    keep = _strictly_increasing(x)
    assert x[keep].tolist() == [0.0, 0.1, 0.3, 0.4, 0.5]
    assert keep[-1] and not keep[-2]  # the last row (the maximum crush itself) is the one kept


# -- bad input: one line, exit 2, nothing overwritten -----------------------------------------
@pytest.fixture
def not_read(monkeypatch):
    """Make reading the pulse an error, to show a check happens before the work."""
    import netsim.pulse

    def read(*a, **k):
        raise AssertionError("the pulse was read before the options were checked")

    monkeypatch.setattr(netsim.pulse, "read_pulse", read)


@pytest.mark.parametrize(
    "extra, message",
    [
        ([], "the following arguments are required: --mass"),
        (["--mass", "0"], "--mass: must be > 0 kg, got '0'"),
        (["--mass", "-1719 kg"], "--mass: must be > 0 kg"),
        (["--mass", "1719 m"], "expected kg"),
        (["--mass", "1719", "--plot", "{tmp}/loop.txt"], "--plot '{tmp}/loop.txt': write .png"),
    ],
)
def test_bad_options_fail_before_the_pulse_is_read(extra, message, tmp_path, capsys, not_read):
    out = tmp_path / "curve.csv"
    argv = ["crush-curve", str(EV5), "--curve", "93", "--out", str(out)]
    assert main([*argv, *(e.format(tmp=tmp_path) for e in extra)]) == 2
    assert message.format(tmp=tmp_path) in one_line_error(capsys)
    assert not out.exists()


def test_out_is_required_and_a_csv(tmp_path, capsys, not_read):
    assert main(["crush-curve", str(EV5), "--curve", "93", "--mass", "1719"]) == 2
    assert "required: --out" in one_line_error(capsys)
    for name in ("curve.json", "curve.txt", "curve"):
        bad = tmp_path / name
        argv = ["crush-curve", str(EV5), "--curve", "93", "--mass", "1719", "--out", str(bad)]
        assert main(argv) == 2
        assert f"--out '{bad}': write .csv" in one_line_error(capsys)
        assert not bad.exists()


def test_existing_out_needs_force_and_the_data_is_never_replaced(tmp_path, capsys, not_read):
    out = tmp_path / "curve.csv"
    out.write_text("keep me\n")
    assert main(["crush-curve", *MEASURED, "--out", str(out)]) == 2
    assert f"'{out}' exists; pass --force" in one_line_error(capsys)
    assert out.read_text() == "keep me\n"
    data = tmp_path / "pulse.csv"
    data.write_text("t,a\n0,0\n")
    assert main(["crush-curve", str(data), "--mass", "1", "--out", str(data), "--force"]) == 2
    assert "is the data file itself" in one_line_error(capsys)
    assert data.read_text() == "t,a\n0,0\n"


def test_existing_out_is_replaced_with_force(tmp_path, capsys):
    out = tmp_path / "curve.csv"
    out.write_text("old\n")
    assert main(["crush-curve", *MEASURED, "--out", str(out), "--force"]) == 0
    assert read_curve(out)[0] == ["crush", "force", "branch"]


def test_missing_data_file(tmp_path, capsys):
    missing = tmp_path / "nothere.csv"
    out = tmp_path / "curve.csv"
    assert main(["crush-curve", str(missing), "--mass", "1719", "--out", str(out)]) == 2
    assert str(missing) in one_line_error(capsys)
    assert not out.exists()
