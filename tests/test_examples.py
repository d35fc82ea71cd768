"""Every example script runs (as every Modelica example carries its experiment)."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_paper_figures(tmp_path):
    written = load("paper_figures").main(str(tmp_path))
    names = {p.name.split("-")[0] for p in written}
    assert names == {f"fig{n:02d}" for n in (5, 9, 11, 13, 14, 15, 17, 18)}
    assert all(p.stat().st_size > 20_000 for p in written)


def test_python_api_example(tmp_path, capsys):
    load("python_api").main(str(tmp_path / "hybrid.yaml"))
    out = capsys.readouterr().out
    assert "max crush" in out
    assert (tmp_path / "hybrid.yaml").exists()
