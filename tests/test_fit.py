"""netsim fit recovers a known network's parameters from its noisy, ringing pulse."""

import json
from pathlib import Path

import pytest
import yaml

from netsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
PULSE = ROOT / "data" / "synthetic" / "maxwell-pole.csv"


def test_fit_recovers_k_and_c_within_2_percent(tmp_path, capsys):
    # start 30 % away from the truth (k = 578171 N/m, c = 19546 N s/m)
    model = yaml.safe_load((ROOT / "models" / "maxwell.yaml").read_text())
    model["elements"]["spring"]["k"] = "750 kN/m"
    model["elements"]["damper"]["c"] = "14 kN*s/m"
    start = tmp_path / "start.yaml"
    start.write_text(yaml.safe_dump(model))
    out = tmp_path / "fitted.yaml"
    assert (
        main(
            [
                "fit",
                str(start),
                "--data",
                str(PULSE),
                "--cfc",
                "180",
                "--params",
                "elements.spring.k,elements.damper.c",
                "--out",
                str(out),
                "--json",
            ]
        )
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    k = report["params"]["elements.spring.k"]["value"]
    c = report["params"]["elements.damper.c"]["value"]
    assert k == pytest.approx(578171.0, rel=0.02)
    assert c == pytest.approx(19546.0, rel=0.02)
    assert report["v0"] == pytest.approx(9.86)
    assert report["rms_crush"] < 1e-3
    fitted = yaml.safe_load(out.read_text())
    assert float(fitted["elements"]["spring"]["k"]) == pytest.approx(k)
    # the fitted file is a model file: it runs
    assert main(["simulate", str(out)]) == 0


def test_fit_named_parameters_and_errors(tmp_path, capsys):
    out = tmp_path / "f.yaml"
    assert (
        main(
            [
                "fit",
                str(ROOT / "models" / "hybrid-parallel.yaml"),
                "--data",
                str(PULSE),
                "--cfc",
                "180",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "k_parallel" in text and "c_series" in text and "+-" in text
    assert (
        main(
            [
                "fit",
                str(ROOT / "models" / "maxwell.yaml"),
                "--data",
                str(PULSE),
                "--params",
                "nope",
                "--out",
                str(tmp_path / "g.yaml"),
            ]
        )
        == 2
    )
    assert "cannot fit 'nope'" in capsys.readouterr().err
    assert (
        main(
            ["fit", str(ROOT / "models" / "maxwell.yaml"), "--data", str(PULSE), "--out", str(out)]
        )
        == 2
    )
    assert "exists" in capsys.readouterr().err
