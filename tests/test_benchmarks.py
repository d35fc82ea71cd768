"""benchmarks/run.py keeps running: its quick mode prints the table (a few seconds)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def test_the_quick_benchmark_prints_its_table_of_ratios():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "benchmarks/run.py", "--quick", "--skip", "cold-start,maxwell"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    text = out.stdout
    for row in (
        "20-mass chain: whole process / hand-written solve_ivp",
        "20-mass chain: peak memory / hand-written",
        "20-mass chain: in-process solve / hand-written",
        "growth exponent p",
        "[sweep]",
        "[modelica]",
    ):
        assert row in text, (row, text)
    ratios = [float(r) for r in re.findall(r"\s(\d+\.\d+)x\s", text)]
    assert len(ratios) >= 4 and all(r > 0 for r in ratios), text
    errors = re.search(r"netsim ([\d.e+-]+), hand-written ([\d.e+-]+)", text)
    assert errors and float(errors.group(1)) < 1e-5 and float(errors.group(2)) < 1e-5, text


def test_the_hand_written_baselines_solve_the_benchmark_chains():
    """hand.py's ODEs against independent references: the mass chain's exact solution
    (expm_multiply of its matrix) and, for the Maxwell chain, the closed form of one unit (a
    mass on a Maxwell element: x'' = -(k/m) y, y' = v - (k/c) y with y the spring's
    deflection)."""
    import chains
    import hand
    from scipy.integrate import solve_ivp

    t, exact = chains.mass_chain_exact(5)
    sol = hand.solve("mass", 5)
    assert np.allclose(sol.t, t)
    assert np.abs(sol.y - exact).max() < 1e-5 * np.abs(exact).max()

    k, c, m = chains.K, chains.C, chains.M
    one = solve_ivp(
        lambda t, y: [y[1], -k / m * y[2], y[1] - k / c * y[2]],
        (0, chains.T_END),
        [0.0, chains.V0, 0.0],
        t_eval=sol.t,
        method="DOP853",
        rtol=1e-11,
        atol=1e-14,
    )
    maxwell = hand.solve("maxwell", 1)
    assert np.abs(maxwell.y[0] - one.y[0]).max() < 1e-5 * np.abs(one.y[0]).max()
