"""Crash pulses at the edges: filters' bounds, units from column names, figures not reached,
the processed CSV (issue 7 "small things", issue 8 items 11, 15, 16)."""

from __future__ import annotations

import csv
import json
import signal
from pathlib import Path

import numpy as np
import pytest

from netsim import NetsimError, NetsimWarning
from netsim.cli import main
from netsim.pulse import analyse, butterworth, cfc_filter, read_pulse
from netsim.pulse.io import G

ROOT = Path(__file__).resolve().parents[1]
PULSE = ROOT / "data" / "synthetic" / "maxwell-pole.csv"
HOSTILE = ROOT / "tests" / "hostile" / "data"
MODEL = ROOT / "models" / "spring-mass.yaml"


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("netsim: error: ") and err.count("\n") == 1, err
    return err


@pytest.fixture
def deadline():
    """Fail a call that takes more than 5 s (a hang would otherwise stop the suite)."""

    def expired(signum, frame):
        raise AssertionError("more than 5 s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, 5.0)
    yield
    signal.setitimer(signal.ITIMER_REAL, 0)
    signal.signal(signal.SIGALRM, previous)


# -- filters -----------------------------------------------------------------------------------
def test_cfc_accepts_only_the_standard_classes():
    x = np.sin(np.arange(500) * 0.01)
    for cfc in (7, 100, 179.9):
        with pytest.raises(NetsimError, match="not a channel class of SAE J211 / ISO 6487"):
            cfc_filter(x, 1e-4, cfc)
    assert np.all(np.isfinite(cfc_filter(x, 1e-4, 180)))


@pytest.mark.parametrize("dt", [1e-12, 1e-15, 1e-300, 5e-324])
def test_filters_at_an_absurd_sampling_rate(dt):
    x = np.sin(np.arange(500) * 0.01)
    with pytest.raises(NetsimError, match="more than 100000 times"):
        cfc_filter(x, dt, 60)
    with pytest.raises(NetsimError, match="more than 100000 times"):
        butterworth(x, dt, 3, 300)


def test_a_high_but_real_sampling_rate_still_filters():
    t = np.arange(0, 0.05, 1e-6)  # 1 MHz, CFC 60: 8000 times its design frequency
    y = cfc_filter(np.sin(2 * np.pi * 10 * t), 1e-6, 60)
    assert np.max(np.abs(y[10000:-10000] - np.sin(2 * np.pi * 10 * t)[10000:-10000])) < 1e-2


@pytest.mark.parametrize(
    "butter, message",
    [
        ("1000000,300", "order must be 1 to 12"),
        ("0,300", "order must be 1 to 12"),
        ("3,-300", "positive frequency"),
        ("3,nan", "positive frequency"),
        ("", "write ORDER,HZ"),
        ("3", "write ORDER,HZ"),
    ],
)
def test_bad_butterworth_options(capsys, deadline, butter, message):
    assert main(["pulse", str(PULSE), "--butter", butter]) == 2
    err = one_line_error(capsys)
    assert message in err and "--butter" in err


def test_butterworth_above_nyquist_names_the_file(capsys):
    assert main(["pulse", str(PULSE), "--butter", "3,6000"]) == 2
    err = one_line_error(capsys)
    assert "maxwell-pole.csv --butter 3,6000: cut-off 6000 Hz is above the Nyquist" in err


# -- masses and speeds that mean nothing ---------------------------------------------------------
@pytest.mark.parametrize("mass", ["0", "-5 kg", "0 t", "nan"])
def test_mass_option_must_be_positive(tmp_path, capsys, deadline, mass):
    argv = ["fit", str(MODEL), "--data", str(PULSE), "--mass", mass]
    assert main([*argv, "--out", str(tmp_path / "f.yaml")]) == 2
    assert "--mass: must be > 0 kg" in one_line_error(capsys)
    assert main(["compare", str(PULSE), str(MODEL), "--no-fit", "--mass", mass]) == 2
    assert "--mass: must be > 0 kg" in one_line_error(capsys)


def test_v0_option_must_be_positive(capsys):
    assert main(["pulse", str(PULSE), "--v0", "0 km/h"]) == 2
    assert "--v0: must be > 0 m/s" in one_line_error(capsys)


# -- CSV columns: units in the name, or none -------------------------------------------------------
@pytest.mark.parametrize(
    "time_name, factor",
    [
        ("Time (s) - Adams export", 1.0),
        ("t_s", 1.0),
        ("t [ms]", 1e-3),
        ("time_ms", 1e-3),
        ("Time (ms)", 1e-3),
        ("t [us]", 1e-6),
        ("samples ms export", 1.0),  # "ms" in a name is not a unit
    ],
)
def test_time_unit_from_the_column_name(tmp_path, time_name, factor):
    p = tmp_path / "p.csv"
    p.write_text(f"{time_name},a\n" + "".join(f"{i},{-1}\n" for i in range(50)))
    assert read_pulse(p).dt == pytest.approx(factor)


@pytest.mark.parametrize(
    "accel_name, factor", [("a [m/s2]", 1.0), ("a (m/s^2)", 1.0), ("a [g]", G), ("a", G)]
)
def test_acceleration_unit_from_the_column_name(tmp_path, accel_name, factor):
    p = tmp_path / "p.csv"
    p.write_text(f"t,{accel_name}\n" + "".join(f"{i * 1e-4},-2\n" for i in range(50)))
    assert read_pulse(p).a[0] == pytest.approx(-2 * factor)


def test_option_against_the_column_unit_warns(tmp_path):
    p = tmp_path / "p.csv"
    p.write_text("t,a [m/s2]\n" + "".join(f"{i * 1e-4},-2\n" for i in range(50)))
    with pytest.warns(NetsimWarning, match=r"says m/s2, read as g"):
        assert read_pulse(p, accel_unit="g").a[0] == pytest.approx(-2 * G)


def test_a_header_less_csv_keeps_its_first_row(tmp_path):
    p = tmp_path / "p.csv"
    p.write_text("".join(f"{i * 1e-4},{-i}\n" for i in range(50)))
    pulse = read_pulse(p)
    assert len(pulse.t) == 50 and pulse.t[0] == 0.0 and pulse.a[1] == pytest.approx(-G)
    with pytest.raises(NetsimError, match="no header row"):
        read_pulse(p, accel_col="a")


@pytest.mark.parametrize("sep", [";", "\t"])
def test_semicolon_and_tab_separated(tmp_path, sep):
    p = tmp_path / "p.csv"
    p.write_text(f"t{sep}a\n" + "".join(f"{i * 1e-4}{sep}-1,5\n" for i in range(50)))
    pulse = read_pulse(p)
    assert len(pulse.t) == 50 and pulse.a[0] == pytest.approx(-1.5 * G)


# -- figures the record does not reach -------------------------------------------------------------
def test_figures_not_reached_are_not_nan(capsys):
    path = HOSTILE / "never-stops.csv"
    assert main(["pulse", str(path), "--json"]) == 0
    out, err = capsys.readouterr()
    assert "nan" not in out.lower()
    fig = json.loads(out)
    assert fig["rebound_velocity"] is None and fig["t_separation"] is None
    assert fig["restitution"] is None and fig["olc"] is None
    assert fig["max_crush"] > 0 and any("never reaches 0" in w for w in fig["warnings"])
    assert "netsim: warning: the velocity never reaches 0" in err
    assert main(["pulse", str(path)]) == 0
    out = capsys.readouterr().out
    assert "nan" not in out.lower()
    assert "(not reached)" in out and "(largest in the record)" in out


@pytest.mark.filterwarnings("ignore::netsim.NetsimWarning")
def test_delta_v_far_from_v0_warns_about_the_unit():
    t = np.arange(-0.005, 0.15, 1e-4)
    dv, w = 12.0, 0.1
    a = np.where((t >= 0) & (t <= w), -dv * np.pi / (2 * w) * np.sin(np.pi * t / w), 0.0)
    assert analyse(t, a, 10.0).warnings == []  # in m/s2: plausible
    res = analyse(t, a * G, 10.0, v0_source="file header")  # m/s2 read as g
    assert "is 11.8 times the impact speed" in res.warnings[0]
    res = analyse(t, a / G, 10.0)  # g read as m/s2: it never stops, which is warned too
    assert any("check --accel-unit" in w for w in res.warnings)


# -- the processed pulse -----------------------------------------------------------------------
def test_processed_csv_has_units_and_no_pre_trigger_crush(tmp_path, capsys):
    out = tmp_path / "p.csv"
    assert main(["pulse", str(PULSE), "--cfc", "180", "--out", str(out)]) == 0
    with open(out) as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t [s]", "a [m/s2]", "v [m/s]", "x [m]"]
    t, a, v, x = (np.array([float(r[i]) for r in rows[1:]]) for i in range(4))
    assert t[0] < -0.019  # the file has 20 ms of pre-trigger
    assert np.all(x[t < 0] == 0.0) and np.all(v[t < 0] == pytest.approx(9.86))
    assert x.min() > -0.01  # it used to start at v0 t = -0.197 m
    # readable by netsim plot (units dropped from the names) and by netsim pulse (m/s2 kept)
    assert main(["plot", str(out), "--y", "x,v", "--out", str(tmp_path / "f.png")]) == 0
    again = read_pulse(out)
    assert np.allclose(again.a, a)
