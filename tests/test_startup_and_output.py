"""The parts of a short ``netsim simulate`` outside the solve: what it imports, the 3 ms clip of
every mass at once, the summary's figures and the CSV it writes."""

from __future__ import annotations

import csv
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import netsim
from netsim.events import CrushHistory
from netsim.results import cumulative_clip

ROOT = Path(__file__).resolve().parents[1]


def _modules(code: str) -> set[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = [sys.executable, "-c", f"{code}\nimport sys\nprint(' '.join(sys.modules))"]
    out = subprocess.run(run, capture_output=True, text=True, env=env, check=True)
    return set(out.stdout.split())


def test_the_command_line_imports_only_what_a_command_needs():
    loaded = _modules("import netsim.cli; netsim.cli.build_parser()")
    for module in ("netsim.linearization", "netsim.sweeps", "netsim.closed_forms",
                   "netsim._version", "netsim.schema", "pydantic"):  # fmt: skip
        assert module not in loaded, module
    # ... and the package's names still come on first use, functions (not their modules)
    assert callable(netsim.reduce) and callable(netsim.assemble) and callable(netsim.linearize)
    assert netsim.__version__ and netsim.closed_forms.__name__ == "netsim.closed_forms"
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        netsim.nothing  # noqa: B018


def test_version_option_prints_the_installed_version(capsys):
    from netsim.cli import main

    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"netsim {netsim.__version__}\n"


def test_the_clip_of_a_signal_that_barely_rises_is_found_to_the_last_bit():
    """The level exceeded for the duration is 1e-300 (the plateau's): halving the interval
    [-1, 1] reached only 2^-200 in its 200 steps, and gave 0; the doubles' bisection finds it."""
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    s = np.array([-1.0, 1e-300, 1e-300, 1.0, 1e-300])  # the plateau, then a peak
    # at 1e-300 and above: the plateau (1 s) and the peak's two sides (1 s each); above any
    # higher level, the peak's sides alone (2 s at most)
    assert cumulative_clip(t, s, 2.5) == 1e-300
    many = cumulative_clip(t, np.array([s, 2 * s, -s]), 2.5)
    assert many[0] == 1e-300 and many[1] == 2e-300
    assert many[2] == pytest.approx(cumulative_clip(t, -s, 2.5), rel=1e-14)


def _chain(n: int = 30):
    net = netsim.Network("chain").fixed("wall")
    for i in range(1, n + 1):
        net.mass(f"n{i}", 1.0, v0=1.0).spring(f"k{i}", f"n{i}", "wall" if i == 1 else f"n{i - 1}",
                                              1e4)  # fmt: skip
    return netsim.simulate(net, 0.2, dt=1e-3)


def test_the_csv_is_what_csv_writer_writes(tmp_path):
    res = _chain()
    res.data["n1.x"] = res.data["n1.x"].copy()
    res.data["n1.x"][:4] = [np.nan, np.inf, -0.0, 1e-310]  # every spelling repr has
    ours = tmp_path / "ours.csv"
    res.to_csv(ours)
    reference = tmp_path / "reference.csv"
    with open(reference, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(res.names)
        for row in zip(*(res[n] for n in res.names)):
            w.writerow([repr(float(v)) for v in row])
    assert ours.read_bytes() == reference.read_bytes()


def test_the_largest_crush_is_found_once_and_again_for_a_new_history():
    res = _chain(3)
    first = res.max_crush("n1")
    assert res.max_crush_at_end("n1") is False and res.rebound("n1") == res.rebound("n1")
    h = res.crush["n1"]
    res.crush["n1"] = CrushHistory("n1", h.peak_times, h.peak_values * 2, h.start, h.end)
    assert res.max_crush("n1") == (2 * first[0], first[1])


def _many_masses(n: int):
    """A Results of ``n`` masses (a short record each) and the network summary() asks."""
    from types import SimpleNamespace

    from netsim.results import Results

    t = np.linspace(0.0, 0.01, 11)
    names = [f"m{i}" for i in range(n)]
    wave = np.sin(300 * t)
    res = Results(
        t=t,
        data={f"{m}.a": -wave for m in names},
        energy={k: np.ones(len(t)) for k in ("balance", "kinetic", "stored", "source_work",
                                              "dissipated")},  # fmt: skip
        masses=names,
        crush={m: CrushHistory(m, np.array([5e-3]), np.array([1.0]), (0.0, 0.0), (0.01, 0.5))
               for m in names},  # fmt: skip
        rebounds={m: (np.array([6e-3]), np.array([-0.3])) for m in names},
    )
    node = SimpleNamespace(prescribed=None)
    return res, SimpleNamespace(nodes={m: node for m in names}, elements={})


def test_the_summary_of_many_masses_shows_the_first_rows_and_the_json_has_all():
    """A chain of 10,000 masses printed 20,000 lines; the summary shows each table's first
    MAX_ROWS_SHOWN rows and says how many more there are, and the key figures (--out JSON,
    key summary) have every mass."""
    from netsim import cli

    res, net = _many_masses(250)
    lines = cli.summary("many", net, res).splitlines()
    shown = cli.MAX_ROWS_SHOWN
    rows = [ln.split()[0] for ln in lines if re.match(r"m\d+ ", ln)]
    assert rows == 2 * [f"m{i}" for i in range(shown)]
    assert f"... and {250 - shown:,} more (all of them in --out FILE.json, key summary)" in lines
    decel = "every node's acceleration in --out FILE.csv|FILE.json"
    assert f"... and {250 - shown:,} more ({decel})" in lines
    few, net_few = _many_masses(shown)
    assert not any(ln.startswith("...") for ln in cli.summary("few", net_few, few).splitlines())
    assert sorted(res.key_figures()) == sorted(f"m{i}" for i in range(250))


def test_the_key_figures_of_many_masses_cost_in_proportion():
    """They looked each target up in the list of masses: O(n^2), seconds at 10,000 masses; a
    set makes it O(n): ten times the masses, about ten times the time."""
    small, large = _many_masses(1000)[0], _many_masses(10000)[0]
    assert large.key_figures()["m9999"]["max_crush"] == 1.0

    def best(res) -> float:
        times = []
        for _ in range(3):
            start = time.process_time()
            res.key_figures()
            times.append(time.process_time() - start)
        return min(times)

    ratio = best(large) / max(best(small), 1e-6)
    assert ratio < 25, ratio  # linear: 10; quadratic: 100


def _largest_reference(h: CrushHistory):
    """The rule of CrushHistory.largest, on numpy arrays: the first of the values within TIE
    of the scale of the largest, among the start, the peaks and the end."""
    from netsim.events import TIE

    values = np.concatenate([[h.start[1]], h.peak_values, [h.end[1]]])
    times = np.concatenate([[h.start[0]], h.peak_times, [h.end[0]]])
    scale = max(float(np.max(np.abs(values))), 1e-300)
    k = int(np.flatnonzero(values >= float(np.max(values)) - TIE * scale)[0])
    return float(values[k]), float(times[k]), k == len(values) - 1 and k > 0


def test_the_largest_crush_on_python_floats_is_numpys():
    rng = np.random.default_rng(7)
    pool = [0.0, -0.0, 1.0, 1.0 + 1e-10, 1.0 - 1e-10, 2.0, -3.0, 1e-300, 5e-324, np.inf, -np.inf,
            np.nan]  # fmt: skip
    for _ in range(3000):
        n = int(rng.integers(0, 5))
        peaks = rng.choice(pool, size=n) * rng.choice([1.0, 1e-12, 1e12])
        start, end = (0.0, float(rng.choice(pool[:4]))), (1.0, float(rng.choice(pool[:6])))
        h = CrushHistory("x", np.sort(rng.uniform(0, 1, n)), peaks, start, end)
        try:
            expected = repr(_largest_reference(h))
        except IndexError:  # nan: no value is within TIE of the largest
            with pytest.raises(IndexError):
                h.largest()
            continue
        assert repr(h.largest()) == expected, h


def test_a_mass_that_never_decelerates_prints_zero_not_minus_zero():
    from netsim import cli

    res, net = _many_masses(2)
    res.data["m0.a"] = np.full(len(res.t), 1e-9)  # accelerates only: its decel rounds to 0
    text = cli.summary("still", net, res)
    row = [ln for ln in text.splitlines() if ln.startswith("m0 ")][-1]  # its deceleration row
    assert "-0.000" not in row and " 0.000" in row, row
