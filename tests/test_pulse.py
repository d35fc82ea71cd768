"""Pulse reading, CFC filters, integration and key figures; their bad inputs."""

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from netsim import NetsimError
from netsim.cli import main
from netsim.pulse import analyse, butterworth, cfc_filter, read_pulse
from netsim.pulse.filters import CLASSES, cfc_corridor_db, cfc_response_db
from netsim.pulse.io import G
from netsim.pulse.metrics import asi, olc, thiv

ROOT = Path(__file__).resolve().parents[1]
NHTSA = ROOT / "data" / "nhtsa-10146"
SYNTH = ROOT / "data" / "synthetic"
DT = 1e-4


@pytest.mark.parametrize("cfc", CLASSES)
@pytest.mark.parametrize("standard", ["J211", "ISO6487"])
def test_cfc_response_inside_the_corridor(cfc, standard):
    # up to a quarter of the sampling rate: nearer Nyquist the bilinear transform's zero makes
    # the digital filter attenuate faster than the (analog) corridor, as it should
    f = np.logspace(-1, np.log10(0.25 / DT), 400)
    gain = cfc_response_db(cfc, DT, f, standard)
    lower, upper = cfc_corridor_db(cfc, f)
    assert np.all(gain <= upper + 1e-9) and np.all(gain >= lower - 1e-9)
    # about -3 dB at F_N for the low classes (the high ones feel the bilinear warping at 10 kHz)
    if cfc <= 180:
        assert cfc_response_db(cfc, DT, np.array([cfc * 5 / 3]), standard)[0] == pytest.approx(
            -3, abs=0.3
        )


def test_filter_matches_its_response_on_a_sine():
    t = np.arange(0, 1, DT)
    for f in (20.0, 300.0, 900.0):
        y = cfc_filter(np.sin(2 * np.pi * f * t), DT, 180)
        mid = slice(len(t) // 4, 3 * len(t) // 4)
        expected = 10 ** (cfc_response_db(180, DT, np.array([f]))[0] / 20)
        assert np.max(np.abs(y[mid])) == pytest.approx(expected, rel=2e-3)


def test_filter_against_crashmetrics():
    """An independent implementation of SAE J211 (test-only dependency)."""
    crashmetrics = pytest.importorskip("crashmetrics.signals")
    rng = np.random.default_rng(0)
    t = np.arange(0, 0.2, DT)
    x = np.sin(2 * np.pi * 40 * t) * 30 + rng.normal(0, 5, len(t))
    for cfc in CLASSES:
        ours = cfc_filter(x, DT, cfc)
        theirs = crashmetrics.cfc_filter(t, x, cfc)
        mid = slice(200, -200)  # the two pad the ends differently
        assert np.max(np.abs(ours[mid] - theirs[mid])) < 1e-6 * np.max(np.abs(x))


def test_butterworth_zero_phase():
    t = np.arange(0, 1, DT)
    x = np.sin(2 * np.pi * 10 * t)
    y = butterworth(x, DT, 3, 300)
    assert np.max(np.abs(y[1000:-1000] - x[1000:-1000])) < 1e-4  # no lag, no loss at 10 Hz
    with pytest.raises(NetsimError, match="Nyquist"):
        butterworth(x, DT, 3, 6000)


def half_sine(peak_g=30.0, width=0.1, v0=10.0):
    t = np.arange(-0.01, 0.2, DT)
    a = np.where((t >= 0) & (t <= width), -peak_g * G * np.sin(np.pi * t / width), 0.0)
    return t, a


def test_half_sine_figures_by_hand():
    peak, w, v0 = 30.0, 0.1, 10.0
    t, a = half_sine(peak, w, v0)
    A = peak * G
    dv = 2 * A * w / np.pi  # area of the half sine
    res = analyse(t, a, v0)
    assert res.delta_v == pytest.approx(min(dv, v0) + max(dv - v0, 0), rel=1e-4)
    # v(t) = v0 - A w/pi (1 - cos(pi t/w)) = 0  ->  t_m
    t_m = w / np.pi * np.arccos(1 - v0 * np.pi / (A * w))
    assert res.t_max_crush == pytest.approx(t_m, rel=1e-4)
    x_m = v0 * t_m - A * w / np.pi * (t_m - w / np.pi * np.sin(np.pi * t_m / w))
    assert res.max_crush == pytest.approx(x_m, rel=1e-5)
    assert res.rebound_velocity == pytest.approx(v0 - dv, rel=1e-4)  # a is back to 0 at w
    assert res.t_separation == pytest.approx(w, abs=2 * DT)
    assert res.restitution == pytest.approx((dv - v0) / v0, rel=1e-3)
    assert res.asi == pytest.approx(
        np.max(np.convolve(np.abs(a), np.ones(500) / 500)) / (12 * G), rel=1e-6
    )


def test_olc_by_hand_on_a_constant_deceleration():
    """Constant deceleration D: the occupant's relative travel is D t^2/2 while free."""
    D, v0 = 200.0, 15.0
    t = np.arange(0, 0.2, 1e-5)
    a = -D * np.ones_like(t)
    res = analyse(t, a, v0)
    t1 = np.sqrt(2 * 0.065 / D)
    # phase 2: occupant decelerates at OLC from t1 until it moves with the vehicle;
    # relative travel after t1: (D t1)(tau) + (D - OLC) tau^2/2 with tau = D t1/(OLC - D)
    # = 0.235 m  ->  OLC = D + (D t1)^2 / (2 * 0.235)
    assert res.olc == pytest.approx(D + (D * t1) ** 2 / (2 * 0.235), rel=2e-3)
    # THIV: relative travel D t^2/2 = 0.6 m
    assert res.thiv == pytest.approx(D * np.sqrt(2 * 0.6 / D), rel=1e-3)
    assert olc(t, res.v, res.x, v0) == res.olc and thiv(t, a) == res.thiv
    assert asi(t, a) == pytest.approx(D / (12 * G))
    assert asi(t, a, a * 0, a * 0) == pytest.approx(D / (12 * G))


def test_nhtsa_curve_93(capsys):
    assert main(["pulse", str(NHTSA / "v10146.EV5"), "--curve", "93", "--cfc", "60", "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)
    keys = {
        "v0",
        "max_crush",
        "t_max_crush",
        "rebound_velocity",
        "t_separation",
        "restitution",
        "delta_v",
        "olc",
    }
    assert keys <= set(fig)
    assert fig["v0"] == pytest.approx(57.09 / 3.6)  # from the header
    assert 0.6 < fig["max_crush"] < 0.9 and 0.06 < fig["t_max_crush"] < 0.09
    assert -4 < fig["rebound_velocity"] < -1 and 0.05 < fig["restitution"] < 0.3
    assert 20 * G < fig["olc"] < 40 * G  # an NCAP frontal pulse's OLC is 20-40 g
    # the curve file alone finds its header beside it
    assert read_pulse(NHTSA / "v10146.093").v0 == pytest.approx(57.09 / 3.6)


def test_speed_estimated_from_the_pulse_overshoots():
    """Integrating to rest over-states V0 by the rebound speed (the paper's 39 vs 35 km/h)."""
    p = read_pulse(NHTSA / "v10146.093")
    raw = analyse(p.t, p.a)
    filtered = analyse(p.t, cfc_filter(p.a, p.dt, 60))
    measured = analyse(p.t, cfc_filter(p.a, p.dt, 60), p.v0)
    assert raw.v0 > p.v0 * 1.08 and filtered.v0 > p.v0 * 1.08
    assert raw.v0 == pytest.approx(p.v0 - measured.rebound_velocity, rel=0.05)
    assert "at rest" in raw.v0_source


def test_synthetic_maxwell_pulse_recovers_crush(capsys):
    assert main(["pulse", str(SYNTH / "maxwell-pole.csv"), "--cfc", "180", "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)
    from netsim import closed_forms as cf

    C, t_m = cf.maxwell_max_crush(578171.0, 19546.0, 873.0, 9.86)
    assert abs(fig["max_crush"] - C) < 0.01
    assert abs(fig["t_max_crush"] - t_m) < 0.001


def test_processed_csv_and_plot(tmp_path, capsys):
    out, fig = tmp_path / "p.csv", tmp_path / "p.png"
    assert (
        main(
            [
                "pulse",
                str(SYNTH / "maxwell-pole.csv"),
                "--butter",
                "3,300",
                "--out",
                str(out),
                "--plot",
                str(fig),
            ]
        )
        == 0
    )
    head = out.read_text().splitlines()[0]
    assert head == "t [s],a [m/s2],v [m/s],x [m]"
    assert fig.stat().st_size > 20_000


def test_isomme_reader():
    path = ROOT / "data" / "isomme_example" / "Channel"
    with pytest.raises(NetsimError, match="'Nm' is not an acceleration"):
        read_pulse(path / "test.001")
    with pytest.raises(NetsimError, match="no channel '200'"):
        read_pulse(path, channel="200")


def test_isomme_acceleration_channel(tmp_path):
    folder = tmp_path / "Channel"
    folder.mkdir()
    (folder / "t.chn").write_text(
        "Number of channels          :1\nName of channel 001         :10VEHC0000ACXP\n"
    )
    values = "\n".join(f"{v:.6f}" for v in -20 * np.sin(np.linspace(0, np.pi, 500)))
    (folder / "t.001").write_text(
        "Channel code                :10VEHC0000ACXP\n"
        "Sampling interval           :0.0002\n"
        "Unit                        :g\n"
        "Time of first sample        :0.0\n" + values + "\n"
    )
    p = read_pulse(folder, channel="10VEHC0000ACXP")
    assert p.dt == pytest.approx(2e-4) and p.a.min() == pytest.approx(-20 * G, rel=1e-4)


def write(tmp_path, text):
    path = tmp_path / "pulse.csv"
    path.write_text(textwrap.dedent(text))
    return path


@pytest.mark.parametrize(
    "body, message",
    [
        ("t,a\n" + "".join(f"{i * 1e-4},{-1}\n" for i in range(5)), "only 5 samples"),
        (
            "t,a\n" + "".join(f"{i * 1e-4},{'' if i == 30 else -1}\n" for i in range(50)),
            "non-finite value.*sample 31",
        ),
        (
            "t,a\n" + "".join(f"{(i if i != 20 else 19.5) * 1e-4},-1\n" for i in range(50)),
            "not uniformly sampled",
        ),
        (
            "t,a\n" + "".join(f"{(i if i != 20 else 18) * 1e-4},-1\n" for i in range(50)),
            "not increasing at sample 21",
        ),
    ],
)
def test_bad_pulses(tmp_path, capsys, body, message):
    path = write(tmp_path, body)
    assert main(["pulse", str(path), "--v0", "10"]) == 2
    err = capsys.readouterr().err
    import re

    assert re.search(message, err) and err.count("\n") == 1 and "pulse.csv" in err


def test_bad_pulse_options(tmp_path, capsys):
    good = write(tmp_path, "t,a\n" + "".join(f"{i * 1e-4},{-1}\n" for i in range(100)))
    for args, message in (
        (["--accel-col", "acc"], "no acceleration column 'acc' (columns: t, a)"),
        (["--accel-unit", "N"], "unit 'N' is not an acceleration"),
        (["--v0", "10 kg"], "--v0"),
        (["--butter", "three"], "write ORDER,HZ"),
    ):
        assert main(["pulse", str(good), "--v0", "10", *args]) == 2 or "--v0" in args
        assert message in capsys.readouterr().err
    assert main(["pulse", str(tmp_path / "none.csv")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["pulse", str(NHTSA / "v10146.EV5"), "--curve", "999"]) == 2
    assert "no curve 999" in capsys.readouterr().err
