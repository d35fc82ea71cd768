"""Time of a sweep of the paper's Maxwell model (models/maxwell.yaml), in this process and on
local processes, against a hand-written LSODA loop over the same variants, measured in the
same run.

The variants vary the spring's k over 400-700 kN/m (a grid); every run covers 0-0.3 s on the
file's 0.1 ms output grid.  The two in-process figures are measured in alternating blocks of
the grid (``--blocks``, 10 by default: the hand-written loop on a block, then netsim's sweep of
the same block), so that load on the machine that comes and goes falls on both alike.  The
hand-written loop is ``solve_ivp(method="LSODA")`` of the reduced ODE (car position and
velocity, joint position: ``m v' = -k x_j``, ``x_j' = v - k x_j / c``) at netsim's default
tolerances (rtol 1e-9, atol 1e-12), with the maximum crush taken as the largest sample: no
events, no energy, no results table.

Usage: ``python benchmarks/sweep_maxwell.py [--variants 1000 10000] [--workers N]
[--blocks B]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import netsim  # noqa: E402

MODEL = str(ROOT / "models" / "maxwell.yaml")
M, C, V0 = 873.0, 19546.0, 9.86


def hand_written(ks: np.ndarray) -> float:
    """Seconds for LSODA runs of the Maxwell ODE, one per k, crush taken from the samples."""
    t = np.linspace(0.0, 0.3, 3001)
    t0 = time.perf_counter()
    for k in ks:

        def f(_t, y, k=k):
            x, v, xj = y
            return [v, -k * xj / M, v - k * xj / C]

        sol = solve_ivp(f, (0.0, 0.3), [0.0, V0, 0.0], "LSODA", t, rtol=1e-9, atol=1e-12)
        float(np.max(sol.y[0]))
    return time.perf_counter() - t0


def swept(ks: np.ndarray, workers: int) -> float:
    """Seconds for netsim.sweep over the grid of len(ks) values from ks[0] to ks[-1]."""
    t0 = time.perf_counter()
    res = netsim.sweep(MODEL, {"elements.spring.k": (ks[0], ks[-1], len(ks))}, workers=workers)
    elapsed = time.perf_counter() - t0
    assert len(res) == len(ks) and not any(res.column("error"))
    return elapsed


def in_process(n: int, blocks: int) -> tuple[float, float]:
    """(hand-written, netsim in this process) seconds for n variants, in alternating blocks."""
    hand = one = 0.0
    for ks in np.array_split(np.linspace(4e5, 7e5, n), min(blocks, n)):
        hand += hand_written(ks)
        one += swept(ks, 1)
    return hand, one


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variants", type=int, nargs="+", default=[1000, 10000])
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--blocks", type=int, default=10, help="alternating blocks (see above)")
    args = p.parse_args()
    print(f"Maxwell sweep over k, {os.cpu_count()} cores")
    print(f"{'variants':>9} {'hand LSODA':>11} {'in process':>11} {f'{args.workers} workers':>11}")
    for n in args.variants:
        hand, one = in_process(n, args.blocks)
        many = swept(np.linspace(4e5, 7e5, n), args.workers)
        print(f"{n:>9} {hand:>10.2f}s {one:>10.2f}s {many:>10.2f}s")
        print(
            f"{'':>9} {'per run':>11} {one / n * 1e3:>9.2f}ms {many / n * 1e3:>9.2f}ms"
            f"   (hand-written {hand / n * 1e3:.2f} ms; in process = {one / hand:.2f} x it)"
        )


if __name__ == "__main__":
    main()
