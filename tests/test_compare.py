"""ISO/TS 18571 scores on curves with known answers, and netsim compare end to end."""

import json
from pathlib import Path

import numpy as np
import pytest

from netsim.cli import main
from netsim.compare import iso18571

ROOT = Path(__file__).resolve().parents[1]
T = np.linspace(0, 0.1, 1001)
REF = np.sin(np.pi * T / 0.1)


def test_identical_curves_score_one():
    r = iso18571(T, REF, REF)
    assert (r.corridor, r.phase, r.magnitude, r.slope, r.overall) == pytest.approx((1, 1, 1, 1, 1))


def test_each_score_reacts_to_its_own_defect():
    shifted = np.sin(np.pi * (T - 0.01) / 0.1) * (T >= 0.01)
    r = iso18571(T, REF, shifted)
    assert r.phase == pytest.approx(1 - 100 / 200, abs=0.02)  # 10 % of a 20 % allowance
    assert r.magnitude > 0.9  # once re-aligned the shapes agree
    scaled = iso18571(T, REF, 1.2 * REF)
    # a 20 % scale error is at most 0.2 / 0.5 of the magnitude score (the warping may pair
    # points of closer value and forgive some of it)
    assert scaled.phase == 1 and 1 - 0.2 / 0.5 - 0.01 <= scaled.magnitude < 0.95
    assert scaled.corridor < 1
    far = iso18571(T, REF, REF + 2.0)
    assert far.corridor == 0
    assert 0 <= far.overall < iso18571(T, REF, 1.05 * REF).overall <= 1


def test_compare_ranks_models(tmp_path, capsys):
    fig = tmp_path / "cmp.png"
    pulse = ROOT / "data" / "synthetic" / "maxwell-pole.csv"
    args = [
        "compare",
        str(pulse),
        str(ROOT / "models" / "spring-mass.yaml"),
        str(ROOT / "models" / "maxwell.yaml"),
        "--cfc",
        "180",
        "--plot",
        str(fig),
        "--json",
    ]
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    ranking = report["ranking"]
    assert [r["model"] for r in ranking] == ["maxwell", "spring-mass"]  # the truth wins
    best = ranking[0]
    assert best["iso18571_crush"]["overall"] > 0.99 and abs(best["crush_error"]) < 2e-3
    assert best["fitted"]["elements.spring.k"] == pytest.approx(578171, rel=0.02)
    assert {
        "score",
        "crush_error",
        "t_max_crush_error",
        "rms_crush",
        "rebound_error",
        "iso18571_crush",
        "iso18571_accel",
    } <= set(best)
    assert fig.stat().st_size > 20_000
