"""netsim sweep (issue 11): variants of a model, one CSV row of key figures each.

The rows must be what running each variant alone with netsim.simulate gives, to the last digit
written, on every path (in process, local processes, a Dask LocalCluster); the figures are
checked against the closed forms of the spring-mass model and against the sampled histories.
"""

from __future__ import annotations

import csv
import itertools
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import netsim
from netsim import closed_forms, spec
from netsim.cli import main

MODELS = Path(__file__).resolve().parents[1] / "models"
MAXWELL = str(MODELS / "maxwell.yaml")
SPRING_MASS = str(MODELS / "spring-mass.yaml")
QUANTITIES = ("max_crush", "t_max_crush", "rebound_velocity", "t_separation", "peak_decel")


def read_csv(path) -> tuple[list[str], list[dict[str, str]]]:
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames or []), list(reader)


def text(value: float) -> str:
    """The contract's cell: repr of the float, empty for a quantity the run does not have."""
    return "" if math.isnan(value) else repr(float(value))


def one_by_one(model_file: str, assignments: dict[str, float]) -> dict[str, str]:
    """The reference row: the variant built by --set-style assignments and run alone by
    netsim.simulate, its figures read from the Results by their documented meaning."""
    model = spec.load(model_file).with_overrides(
        [f"{k}={float(v)!r}" for k, v in assignments.items()]
    )
    net = model.network()
    res = netsim.simulate(net, **model.run_settings(net=net))
    row = {k: repr(float(v)) for k, v in assignments.items()}
    for m in res.masses:
        C, t_m = res.max_crush(m)
        v_r, t_r = res.rebound(m)
        row |= {
            f"{m}.max_crush": text(C),
            f"{m}.t_max_crush": text(t_m),
            f"{m}.rebound_velocity": text(v_r),
            f"{m}.t_separation": text(t_r),
            f"{m}.peak_decel": text(-np.min(res[f"{m}.a"])),
        }
    row["energy_balance_error"] = text(res.energy_balance_error)
    row["error"] = ""
    return row


def run(argv: list[str], capsys) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_grid_of_two_names_equals_one_by_one_runs(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    code, stdout, stderr = run(
        [
            "sweep",
            MAXWELL,
            "--vary",
            "elements.spring.k=400 kN/m:700 kN/m:3",  # units accepted, SI in the CSV
            "--vary",
            "m=800:900:2",
            "--workers",
            "1",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert code == 0, stderr
    assert stderr == ""  # no bar when stderr is not a terminal
    assert "6 variants" in stdout
    header, rows = read_csv(out)
    assert header == ["elements.spring.k", "m"] + [f"car.{q}" for q in QUANTITIES] + [
        "energy_balance_error",
        "error",
    ]
    grid = list(itertools.product(np.linspace(4e5, 7e5, 3), np.linspace(800, 900, 2)))
    assert len(rows) == len(grid)
    for row, (k, m) in zip(rows, grid):
        assert row == one_by_one(MAXWELL, {"elements.spring.k": k, "m": m})


def test_max_crush_over_k_matches_the_closed_form():
    ks = np.linspace(2e5, 4e5, 3)
    res = netsim.sweep(SPRING_MASS, {"elements.spring.k": (2e5, 4e5, 3)}, workers=1)
    m, v = 873.0, 9.86
    for k, row in zip(ks, res.as_dicts()):
        C, t_m = closed_forms.spring_mass_max_crush(k, m, v)
        w = closed_forms.spring_mass_omega(k, m)
        assert row["elements.spring.k"] == k
        assert row["car.max_crush"] == pytest.approx(C, rel=1e-9)
        assert row["car.t_max_crush"] == pytest.approx(t_m, rel=1e-9)
        # elastic: it leaves at -V when the spring lets go, half a period after contact
        assert row["car.rebound_velocity"] == pytest.approx(-v, rel=1e-9)
        assert row["car.t_separation"] == pytest.approx(np.pi / w, rel=1e-9)
        # a = -V w sin(w t), sampled every 0.1 ms: its peak V w to (w dt / 2)^2 / 2
        assert row["car.peak_decel"] == pytest.approx(v * w, rel=(w * 1e-4 / 2) ** 2)
        assert row["energy_balance_error"] < 1e-9
        assert row["error"] == ""


def test_max_crush_is_the_largest_crush_not_the_first_peak():
    """Mass a of bouncing-masses peaks at 29.6 mm first and 32.5 mm a second later."""
    model = str(MODELS / "bouncing-masses.yaml")
    [row] = netsim.sweep(model, ["nodes.a.v0=1:1:1"], workers=1).as_dicts()
    ref = spec.load(model)
    net = ref.network()
    r = netsim.simulate(net, **ref.run_settings(net=net))
    x, t = r["a.x"], r.t
    k = int(np.argmax(x))
    assert row["a.max_crush"] >= x[k] > 1.05 * r.first_peak("a")[0]
    assert row["a.max_crush"] == pytest.approx(x[k], rel=1e-3)
    assert abs(row["a.t_max_crush"] - t[k]) <= t[1] - t[0]
    assert row["a.t_max_crush"] > r.first_peak("a")[1] + 1.0


def test_sample_is_reproducible_with_its_seed_and_differs_with_another():
    vary = {"elements.spring.k": (4e5, 7e5), "m": ("800 kg", "900 kg")}
    a = netsim.sweep(MAXWELL, vary, sample=4, dist="normal", seed=7, workers=1)
    b = netsim.sweep(MAXWELL, vary, sample=4, dist="normal", seed=7, workers=1)
    c = netsim.sweep(MAXWELL, vary, sample=4, dist="normal", seed=8, workers=1)
    assert a.rows == b.rows
    assert a.column("m") != c.column("m")
    # the documented rule: mean (START+STOP)/2, sd (STOP-START)/4, names drawn in order
    rng = np.random.default_rng(7)
    assert a.column("elements.spring.k") == list(rng.normal(5.5e5, 0.75e5, 4))
    assert a.column("m") == list(rng.normal(850.0, 25.0, 4))
    u = netsim.sweep(MAXWELL, vary, sample=20, seed=1, workers=1).column("m")  # uniform
    assert min(u) >= 800 and max(u) <= 900 and max(u) - min(u) > 30


def test_a_failing_variant_gets_its_message_and_the_others_go_on(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    code, stdout, stderr = run(
        ["sweep", MAXWELL, "--vary", "elements.spring.k=-1e5:5e5:3", "--out", str(out)], capsys
    )
    assert code == 0, stderr
    assert "1 failed" in stdout
    _, rows = read_csv(out)
    assert [r["elements.spring.k"] for r in rows] == ["-100000.0", "200000.0", "500000.0"]
    assert "k must be > 0" in rows[0]["error"] and "--vary elements.spring.k" in rows[0]["error"]
    assert rows[0]["car.max_crush"] == "" and rows[0]["energy_balance_error"] == ""
    for r, k in zip(rows[1:], (2e5, 5e5)):
        assert r == one_by_one(MAXWELL, {"elements.spring.k": k})


def test_local_processes_give_the_in_process_rows(tmp_path, capsys):
    files = []
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}.csv"
        argv = ["sweep", MAXWELL, "--vary", "elements.damper.c=1.5e4:2.5e4:5", "--vary"]
        argv += ["nodes.car.v0=8:10:2", "--workers", workers, "--out", str(out)]
        assert run(argv, capsys)[0] == 0
        files.append(out.read_text())
    assert files[0] == files[1]
    assert len(files[0].splitlines()) == 11


def test_dask_local_cluster_equals_one_by_one():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        res = netsim.sweep(
            MAXWELL,
            ["elements.spring.k=4e5:7e5:2", "m=800:900:2"],
            scheduler=cluster.scheduler_address,
        )
    grid = list(itertools.product(np.linspace(4e5, 7e5, 2), np.linspace(800, 900, 2)))
    for row, (k, m) in zip(res.rows, grid):
        got = dict(zip(res.columns, (c if isinstance(c, str) else text(c) for c in row)))
        assert got == one_by_one(MAXWELL, {"elements.spring.k": k, "m": m})


def test_scheduler_without_dask_names_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "dask", None)
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    out = tmp_path / "s.csv"
    argv = ["sweep", MAXWELL, "--vary", "m=800:900:2", "--scheduler", "tcp://127.0.0.1:8786"]
    code, _, err = run(argv + ["--out", str(out)], capsys)
    assert code == 2
    assert err.count("\n") == 1 and "pip install 'netsim[dask]'" in err
    assert not out.exists()


@pytest.mark.parametrize(
    "vary, extra, expected",
    [
        (["c=1:2:3"], [], "did you mean 'elements.damper.c'"),
        (["elements.sprng.k=1:2:3"], [], "did you mean 'elements.spring.k'"),
        (["m=800:900"], [], "three ':'-separated fields"),
        (["m800:900:3"], [], "write NAME=START:STOP:N"),
        (["m=800:900:0"], [], "N must be at least 1"),
        (["m=800:900:two"], [], "N must be a whole number"),
        (["m=8 m:900:2"], [], "START '8 m' has units of m"),
        (["m=800:900:3"], ["--dist", "normal"], "--dist: random draws need --sample N"),
        (["m=800:900:3"], ["--seed", "3"], "--seed: random draws need --sample N"),
        (["m=800:900:3"], ["--sample", "4"], "drop ':3'"),
        (["m=800:900"], ["--sample", "0"], "--sample: the number of draws must be at least 1"),
        (["m=800:900:3", "m=1:2:2"], [], "'m' is varied twice"),
        (["m=800:900:3"], ["--workers", "0"], "--workers: the number of workers must be"),
        (["m=800:900"], ["--sample", "3", "--seed", "-1"], "--seed: the seed must be"),
        (["m=800:900:2"], ["--workers", "2", "--scheduler", "x:1"], "not both"),
        (["elements.spring.k=1:2:1001", "m=1:2:1000"], [], "more than 1,000,000"),
    ],
)
def test_bad_requests_are_one_line_exit_2(vary, extra, expected, tmp_path, capsys):
    out = tmp_path / "s.csv"
    argv = ["sweep", MAXWELL] + [a for v in vary for a in ("--vary", v)] + extra
    code, _, err = run(argv + ["--out", str(out)], capsys)
    assert code == 2
    assert err.startswith("netsim: error: ") and err.count("\n") == 1
    assert expected in err, err
    assert not out.exists()


def test_out_is_never_the_model_or_an_existing_file(tmp_path, capsys):
    model = tmp_path / "maxwell.yaml"
    model.write_text(Path(MAXWELL).read_text())
    before = model.read_text()
    argv = ["sweep", str(model), "--vary", "m=800:900:2", "--out"]
    code, _, err = run(argv + [str(model), "--force"], capsys)
    assert code == 2 and "is the model file itself" in err and err.count("\n") == 1
    code, _, err = run(argv + [str(tmp_path / "MAXWELL.yaml")], capsys)  # not a .csv
    assert code == 2 and "write .csv" in err
    assert model.read_text() == before
    existing = tmp_path / "old.csv"
    existing.write_text("keep me")
    code, _, err = run(argv + [str(existing)], capsys)
    assert code == 2 and "--force" in err and existing.read_text() == "keep me"
    assert run(argv + [str(existing), "--force"], capsys)[0] == 0
    assert existing.read_text().startswith("m,car.max_crush")


def test_a_file_the_model_reads_is_refused_as_out(tmp_path, capsys):
    model = MODELS / "barrier-crush-10146.yaml"
    curve = MODELS / "barrier-crush-10146-curve.csv"
    before = curve.read_bytes()
    argv = ["sweep", str(model), "--vary", "nodes.car.v0=10:11:2", "--out", str(curve), "--force"]
    code, _, err = run(argv, capsys)
    assert code == 2 and "a file the model reads" in err
    assert curve.read_bytes() == before


def test_every_mass_has_its_columns():
    res = netsim.sweep(str(MODELS / "two-mass.yaml"), {"m_aft": (600, 700, 2)}, workers=1)
    assert res.columns[:1] == ["m_aft"]
    assert res.columns[1:11] == [f"{n}.{q}" for n in ("aft", "fore") for q in QUANTITIES]
    assert all(row[-1] == "" for row in res.rows)


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="lists processes by /proc")
def test_an_interrupted_sweep_stops_its_workers_and_writes_nothing(tmp_path):
    import os
    import signal
    import subprocess
    import time

    out = tmp_path / "interrupted.csv"
    root = str(Path(__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=root)
    argv = [sys.executable, "-m", "netsim.cli", "sweep", MAXWELL, "--workers", "2"]
    argv += ["--vary", "elements.spring.k=4e5:7e5:5000", "--out", str(out)]
    proc = subprocess.Popen(argv, env=env, stderr=subprocess.PIPE, start_new_session=True)
    time.sleep(2.0)  # the workers are in their first chunks
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the terminal signals the whole group
    assert proc.wait(timeout=20) == 130
    assert proc.stderr.read().decode().strip() == "netsim: interrupted"
    time.sleep(0.2)
    left = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
        except OSError:
            continue
        if str(out).encode() in cmd:
            left.append(pid)
    assert left == []
    assert list(tmp_path.iterdir()) == []  # no output, no temporary file
