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
    # a 20 % scale error costs at most 0.2 / 0.5 of the magnitude score (the warping may pair
    # points of closer value and forgive some of it)
    assert scaled.phase == 1 and 1 - 0.2 / 0.5 - 0.01 <= scaled.magnitude < 0.95
    assert scaled.slope == pytest.approx(1 - 0.2 / 2, abs=1e-3)  # L1 slope error 0.2
    assert scaled.corridor < 1
    far = iso18571(T, REF, REF + 2.0)
    assert far.corridor == 0
    assert 0 <= far.overall < iso18571(T, REF, 1.05 * REF).overall <= 1


@pytest.mark.parametrize("case", ["shift", "scale", "noise", "far", "lag+scale"])
def test_iso18571_matches_the_reference_implementation(case):
    """objective-rating-metrics implements ISO/TS 18571 (test-only dependency)."""
    rating = pytest.importorskip("objective_rating_metrics.rating")
    t = np.arange(0, 0.1, 1e-4)
    ref = np.sin(np.pi * t / 0.1) * (1 + 0.3 * np.sin(60 * t))
    cmp = {
        "shift": np.sin(np.pi * (t - 0.006) / 0.1) * (t >= 0.006),
        "scale": 1.2 * ref,
        "noise": ref + 0.05 * np.sin(900 * t),
        "far": ref + 0.8,
        "lag+scale": 0.8 * np.sin(np.pi * (t - 0.01) / 0.1) * (t > 0.01),
    }[case]
    mine = iso18571(t, ref, cmp)
    theirs = rating.ISO18571(np.column_stack([t, ref]), np.column_stack([t, cmp]))
    assert mine.corridor == pytest.approx(theirs.corridor_rating(-1), abs=1e-9)
    assert mine.phase == pytest.approx(theirs.phase_rating(-1), abs=1e-9)
    assert mine.magnitude == pytest.approx(theirs.magnitude_rating(-1), abs=1e-6)
    assert mine.slope == pytest.approx(theirs.slope_rating(-1), abs=1e-6)
    assert mine.overall == pytest.approx(theirs.overall_rating(-1), abs=1e-6)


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


def test_compare_passes_max_nfev_rtol_atol_to_its_fits(capsys):
    pulse = ROOT / "data" / "synthetic" / "maxwell-pole.csv"
    args = ["compare", str(pulse), str(ROOT / "models" / "elastoplastic.yaml"), "--cfc", "180"]
    args += ["--max-nfev", "1", "--rtol", "1e-6", "--atol", "1e-9", "--json"]
    assert main(args) == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert [r["model"] for r in report["ranking"]] == ["elastoplastic"]
    assert any("elastoplastic: the fit stopped at --max-nfev 1" in w for w in report["warnings"])
    assert "netsim: warning: elastoplastic:" in captured.err
    assert main([*args[:5], "--rtol", "-1"]) == 2
    assert "--rtol must be a positive number" in capsys.readouterr().err
