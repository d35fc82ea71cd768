"""Benchmarks, reported as ratios against baselines measured in the same run.

1. Cold start: ``netsim simulate models/maxwell.yaml`` (interpreter start included) against
   ``python -c "import scipy.integrate"``, the floor any solve_ivp-based tool pays, and against
   an empty interpreter.
2. Assembly scaling: assemble + reduce + one right-hand side of a mass-spring-damper chain of
   n = 1,000 ... 100,000 elements; time per element relative to the smallest chain (1.0 means
   linear in size).

Usage: ``python benchmarks/run.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def wall(cmd: list[str], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def cold_start(repeat: int) -> None:
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "r.csv")
        sim = wall(
            [
                py,
                "-m",
                "netsim.cli",
                "simulate",
                str(ROOT / "models" / "maxwell.yaml"),
                "--out",
                out,
                "--force",
            ],
            repeat,
        )
    empty = wall([py, "-c", "pass"], repeat)
    floor = wall([py, "-c", "import scipy.integrate"], repeat)
    print("cold start (median of", repeat, "runs)")
    print(f"  python -c pass                      {empty:6.3f} s")
    print(f"  python -c 'import scipy.integrate'  {floor:6.3f} s")
    print(
        f"  netsim simulate models/maxwell.yaml {sim:6.3f} s   "
        f"= {sim / floor:.2f} x the scipy.integrate import"
    )


def chain(n: int):
    import netsim

    net = netsim.Network("chain").fixed("n0")
    for i in range(1, n // 2 + 1):
        net.mass(f"n{i}", 1.0, v0=1.0)
        net.spring(f"k{i}", f"n{i}", f"n{i - 1}", 1e4).damper(f"c{i}", f"n{i}", f"n{i - 1}", 1.0)
    return net


def scaling() -> None:
    import netsim

    print("assembly scaling (build + assemble + reduce + Jacobian + one rhs)")
    base = None
    for n in (1_000, 10_000, 100_000):
        t0 = time.perf_counter()
        net = chain(n)
        t1 = time.perf_counter()
        ode = netsim.reduce(netsim.assemble(net))
        ode.jac(0.0, ode.y0)
        ode.rhs(0.0, ode.y0)
        t2 = time.perf_counter()
        per = (t2 - t1) / n
        base = base or per
        print(
            f"  n = {n:>7,} elements: build {t1 - t0:6.2f} s, assemble..rhs {t2 - t1:6.3f} s, "
            f"per element {per / base:5.2f} x the n = 1,000 chain"
        )


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    cold_start(args.repeat)
    scaling()
