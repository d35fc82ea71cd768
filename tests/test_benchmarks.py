"""benchmarks/run.py keeps running: its quick mode prints the table (a few seconds); the
Modelica compilers it runs (extra ``bench``, skipped where not installed) solve the chain."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
COMPILERS = {
    "rumoca": ("rumoca bdf", "rumoca rk-like"),
    "pymoca": ("pymoca+CVODES", "pymoca+IDAS"),
}


def installed(name: str) -> bool:
    return importlib.util.find_spec(name) is not None


def run_quick(skip: str, env: dict[str, str]) -> str:
    out = subprocess.run(
        [sys.executable, "benchmarks/run.py", "--quick", "--skip", skip],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout


def modelica_errors(text: str) -> dict[str, float]:
    """{who: x error against the exact solution} of the [modelica] notes."""
    return {
        who: float(err)
        for who, err in re.findall(r"\[modelica\] ([^:]+): x error ([\d.e+-]+);", text)
    }


def test_the_quick_benchmark_prints_its_table_of_ratios():
    text = run_quick("cold-start,maxwell", {**os.environ, "PYTHONPATH": str(ROOT)})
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
    # the [modelica] part: netsim always, each compiler where it is installed
    expected = ["netsim"]
    for module, rows in COMPILERS.items():
        if installed(module) and installed("casadi" if module == "pymoca" else module):
            expected += rows
        else:
            assert f"[modelica] {module}" in text and "not installed" in text, text
    errors = modelica_errors(text)
    assert sorted(errors) == sorted(expected), text
    assert all(e < 1e-5 for e in errors.values()), text
    for who in expected:
        for figure in ("first result", "solve alone"):
            assert re.search(rf"\[modelica\] {re.escape(who)}: {figure} .* \d+\.\d+x", text), text


def test_the_quick_benchmark_runs_without_the_modelica_compilers(tmp_path):
    """CI installs only .[test]: packages that fail to import, first on the path, stand for
    rumoca, pymoca and casadi being absent even where they are installed."""
    for module in ("rumoca", "pymoca", "casadi"):
        (tmp_path / module).mkdir()
        (tmp_path / module / "__init__.py").write_text("raise ModuleNotFoundError('hidden')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    text = run_quick("cold-start,chain,maxwell,loading,sweep", env)
    assert "[modelica] rumoca not installed" in text, text
    assert "[modelica] pymoca or casadi not installed" in text, text
    assert modelica_errors(text).keys() == {"netsim"}, text


# a small chain, a tenth of the benchmark's time: the compilers against the exact solution
SMALL, SHORT = 5, 0.1  # masses, s


def small_chain():
    import chains

    times, exact = chains.mass_chain_exact(SMALL, t_end=SHORT)
    return chains.mass_chain_modelica(SMALL), ["x[1]", f"x[{SMALL}]"], times, exact[[0, SMALL - 1]]


def relative_error(x: np.ndarray, exact: np.ndarray) -> float:
    return float(np.abs(x - exact).max() / np.abs(exact).max())


@pytest.mark.parametrize("solver", ["bdf", "rk-like"])
def test_rumoca_solves_the_small_chain_to_its_exact_solution(solver):
    pytest.importorskip("rumoca")
    import compilers

    source, names, times, exact = small_chain()
    t, x = compilers.rumoca_solve(compilers.rumoca_compile(source), solver, names, t_end=SHORT)
    assert np.allclose(t, times)
    assert relative_error(x, exact) < 1e-5


def test_rumocas_default_solver_is_its_bdf_on_the_chain():
    """The benchmark table says rumoca's 'auto' picks BDF for the chain: the same numbers."""
    pytest.importorskip("rumoca")
    import compilers

    source, names, _, _ = small_chain()
    compiled = compilers.rumoca_compile(source)
    auto = compilers.rumoca_solve(compiled, "auto", names, t_end=SHORT)[1]
    assert np.array_equal(auto, compilers.rumoca_solve(compiled, "bdf", names, t_end=SHORT)[1])
    assert not np.array_equal(
        auto, compilers.rumoca_solve(compiled, "rk-like", names, t_end=SHORT)[1]
    )


@pytest.mark.parametrize("method", ["cvodes", "idas"])
def test_pymoca_and_casadi_solve_the_small_chain_to_its_exact_solution(method):
    pytest.importorskip("pymoca")
    pytest.importorskip("casadi")
    import compilers

    source, names, times, exact = small_chain()
    run = compilers.casadi_integrator(compilers.pymoca_dae(source), method, t_end=SHORT)
    t, x = compilers.casadi_solve(run, names)
    assert np.allclose(t, times)
    assert relative_error(x, exact) < 1e-5


def test_pymoca_reads_the_modelica_chain_as_the_exact_solutions_ode():
    """The ODE pymoca makes of chains.mass_chain_modelica (for loops and all) is y' = A y with
    the matrix of chains.mass_chain_matrix, whose exponential gives the exact solution."""
    pytest.importorskip("pymoca")
    ca = pytest.importorskip("casadi")
    import chains
    import compilers

    dae = compilers.pymoca_dae(chains.mass_chain_modelica(SMALL))
    assert dae.names == [f"{s}[{i}]" for s in "xv" for i in range(1, SMALL + 1)]
    assert np.array_equal(dae.x0, np.r_[np.zeros(SMALL), np.full(SMALL, chains.V0)])
    ode = compilers.explicit_ode(dae)
    matrix = np.array(ca.evalf(ca.jacobian(ode, dae.x)))
    assert np.allclose(matrix, chains.mass_chain_matrix(SMALL).toarray(), rtol=1e-12, atol=0)
    assert ca.is_linear(ode, dae.x)
    assert not np.any(np.array(ca.evalf(ca.substitute(ode, dae.x, ca.SX.zeros(dae.x.shape)))))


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
