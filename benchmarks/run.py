"""netsim's benchmarks: a table of RATIOS against baselines measured in the same run.

Run from the repository root (any install of netsim; the benchmark-only extras with
``pip install -e .[bench]``)::

    python benchmarks/run.py            # the sizes of issue 11 (several minutes)
    python benchmarks/run.py --quick    # tiny sizes, a few seconds: does every part still run

Absolute times depend on the machine and its load, so every figure is a ratio to a baseline
timed in the same run, best of ``--repeat`` runs (whole processes: wall time; peak memory:
the kernel's ``ru_maxrss`` of each process):

1. cold start: ``netsim simulate models/maxwell.yaml`` against ``python -c "import
   scipy.integrate"``;
2. the chain of N masses (spring 1e4 N/m parallel to damper 10 N s/m, v0 = 1 m/s, 1 s,
   rtol 1e-6, atol 1e-9, output every 10 ms; benchmarks/chains.py) against the hand-written
   solve_ivp of benchmarks/hand.py: whole processes, the in-process solve alone, and peak
   memory; accuracy of both against the exact solution;
3. the chain of N Maxwell elements (zero-mass joints) against its hand-written reduction;
4. loading and assembly from YAML of chains of 10k, 100k and 1M elements, per stage, with
   each stage's growth exponent (time ~ size^p between the smallest and largest size);
5. [sweep] and [modelica] places: rumoca (a Modelica compiler with a Python interface, in the
   ``bench`` extra) runs the same chain when it is installed.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT))

import chains  # noqa: E402  (benchmarks/chains.py)

ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(HERE)])}
TIMEOUT = 600.0  # s for one process: a run past it is reported as such


class Table:
    """Rows of (what, netsim, baseline, ratio, issue 11's bound), printed as they come."""

    def __init__(self) -> None:
        print(f"{'benchmark':<58} {'netsim':>10} {'baseline':>10} {'ratio':>7}  bound")
        print("-" * 96)

    def row(self, what: str, ours: float, base: float, unit: str, bound: str = "") -> None:
        ratio = ours / base if base > 0 and math.isfinite(ours) else float("nan")
        print(
            f"{what:<58} {_fmt(ours, unit):>10} {_fmt(base, unit):>10} {ratio:>6.2f}x  {bound}",
            flush=True,
        )

    @staticmethod
    def note(text: str) -> None:
        print(f"  {text}", flush=True)


def _fmt(value: float, unit: str) -> str:
    if not math.isfinite(value):
        return "timeout"
    return f"{value:.3g} {unit}"


# Runs one command in a parent of its own, which prints the command's wall time [s] and peak
# RSS (the kernel's figure for children is the largest child so far: each needs a fresh parent)
_PROBE = """
import resource, subprocess, sys, time
start = time.perf_counter()
done = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
elapsed = time.perf_counter() - start
if done.returncode:
    sys.exit(done.stderr.decode()[-800:])
print(elapsed, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
"""


def process(cmd: list[str], repeat: int) -> tuple[float, float]:
    """(best wall time [s], largest peak RSS [MB]) of ``cmd`` run ``repeat`` times as a whole
    process (inf, nan past TIMEOUT)."""
    best, peak = math.inf, 0.0
    for _ in range(repeat):
        try:
            out = subprocess.run(
                [sys.executable, "-c", _PROBE, *cmd],
                env=ENV,
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=TIMEOUT,
            )
        except subprocess.TimeoutExpired:
            return math.inf, math.nan
        if out.returncode:
            raise RuntimeError(f"{' '.join(cmd)} failed: {out.stderr}")
        elapsed, rss = out.stdout.split()[-2:]
        best = min(best, float(elapsed))
        peak = max(peak, int(rss) / (2**20 if sys.platform == "darwin" else 2**10))  # MB
    return best, peak


def compile_bytecode() -> None:
    """Byte-compile netsim and the baselines' modules, as an install does (pip compiles what
    it installs; a checkout's first import writes ``__pycache__``): with
    PYTHONDONTWRITEBYTECODE set, as in some containers, every process would compile netsim's
    13,000 lines again (0.1 s of a short run) where numpy's and scipy's were compiled once."""
    import compileall

    for folder in (ROOT / "netsim", HERE):
        compileall.compile_dir(str(folder), quiet=1)


def in_process(fn, repeat: int) -> float:
    """Best wall time [s] of ``fn()`` over ``repeat`` calls."""
    best = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


# -- 1. cold start -------------------------------------------------------------------------------
def cold_start(table: Table, repeat: int) -> None:
    py = sys.executable
    sim, _ = process([py, "-m", "netsim.cli", "simulate", "models/maxwell.yaml"], repeat)
    floor, _ = process([py, "-c", "import scipy.integrate"], repeat)
    table.row(
        "cold start: netsim simulate models/maxwell.yaml / import scipy",
        sim,
        floor,
        "s",
        "<= 1.3",
    )


# -- 2., 3. chains against hand-written solve_ivp ------------------------------------------------
def chain(table: Table, kind: str, n: int, repeat: int, folder: Path) -> None:
    import hand
    import numpy as np

    import netsim
    from netsim import spec

    label = f"{n:,}-mass chain" if kind == "mass" else f"{n:,}-Maxwell chain"
    text = (chains.mass_chain_yaml if kind == "mass" else chains.maxwell_chain_yaml)(n)
    path = chains.write(folder / f"{kind}-{n}.yaml", text)
    py = sys.executable
    ours, ours_mb = process([py, "-m", "netsim.cli", "simulate", str(path)], repeat)
    base, base_mb = process([py, str(HERE / "hand.py"), kind, str(n)], repeat)
    # the bounds are for the 1,000-unit chains; the 10,000-mass chain need only finish
    # within 3 times the hand-written script
    small = n <= 1000
    bound = "<= 1.5" if small else "<= 3"
    table.row(f"{label}: whole process / hand-written solve_ivp", ours, base, "s", bound)
    table.row(f"{label}: peak memory / hand-written", ours_mb, base_mb, "MB", "<= 3" * small)
    if not math.isfinite(ours):
        return
    model = spec.load(path)
    net = model.network()
    settings = model.run_settings(net=net)
    runs = {}

    def ours_solve():
        runs["netsim"] = netsim.simulate(net, **settings)

    def hand_solve():
        runs["hand"] = hand.solve(kind, n)

    t_ours = in_process(ours_solve, repeat)
    t_hand = in_process(hand_solve, repeat)
    table.row(f"{label}: in-process solve / hand-written", t_ours, t_hand, "s", "<= 1.2" * small)
    # where the difference goes: the same run without locating any crush peak or rebound
    # (max_crush_of=[]): the motion, the outputs and the energy account only
    bare = in_process(lambda: netsim.simulate(net, max_crush_of=[], **settings), repeat)
    table.row(f"{label}: in-process, no peaks located / hand-written", bare, t_hand, "s")
    res, sol = runs["netsim"], runs["hand"]
    table.note(f"netsim chose {res.info.get('method', '?')}")
    x_ours = np.array([res["n1.x"], res[f"n{n}.x"]])
    x_hand = sol.y[[0, n - 1]]
    if kind == "mass":
        _, exact = chains.mass_chain_exact(n)
        x_exact = exact[[0, n - 1]]
        scale = np.abs(x_exact).max()
        table.note(
            f"max error of x on the grid against the exact solution (relative): netsim "
            f"{np.abs(x_ours - x_exact).max() / scale:.1e}, hand-written "
            f"{np.abs(x_hand - x_exact).max() / scale:.1e}"
        )
    else:
        scale = np.abs(x_hand).max()
        table.note(
            f"netsim against the hand-written reduction, x of the first and last mass: "
            f"{np.abs(x_ours - x_hand).max() / scale:.1e} (relative)"
        )


# -- 4. loading and assembly ---------------------------------------------------------------------
STAGES = ("parse", "validate", "network", "assemble", "reduce")


def loading(table: Table, sizes: list[int], repeat: int, folder: Path) -> None:
    """Best process time [s] of each stage of reading a chain of ``size`` elements."""
    from netsim import spec
    from netsim.assemble import assemble
    from netsim.reduce import reduce

    # 1M elements are about 70 MB of YAML: above the model file limit, lifted for this only
    spec.MAX_MODEL_BYTES = max(spec.MAX_MODEL_BYTES, 200 * 2**20)
    clock = time.process_time
    best: dict[int, dict[str, float]] = {}
    for size in sizes:
        path = chains.write(folder / f"load-{size}.yaml", chains.mass_chain_yaml(size // 2))
        for _ in range(repeat if size < 1_000_000 else 1):
            t = {"start": clock()}
            data, lines = spec.parse_yaml(spec._read_text(path), str(path))
            t["parse"] = clock()
            model = spec.from_dict(data, str(path), lines)
            t["validate"] = clock()
            net = model.network()
            t["network"] = clock()
            dae = assemble(net)
            t["assemble"] = clock()
            reduce(dae)
            t["reduce"] = clock()
            marks = list(t.values())
            times = dict(zip(STAGES, (b - a for a, b in zip(marks, marks[1:]))))
            times["total"] = marks[-1] - marks[0]
            mine = best.setdefault(size, times)
            for k, v in times.items():
                mine[k] = min(mine[k], v)
            del data, lines, model, net, dae
        path.unlink()
    small, large = sizes[0], sizes[-1]
    print()
    head = "".join(f"{s:>10}" for s in (*STAGES, "total"))
    print(f"loading + assembly from YAML, process time [s] (best of {repeat}){head}")
    for size in sizes:
        row = "".join(f"{best[size][s]:10.3f}" for s in (*STAGES, "total"))
        print(f"  {size:>9,} elements ({size // 2:,} masses){'':<27}{row}")
    expo = "".join(
        f"{math.log(best[large][s] / best[small][s]) / math.log(large / small):10.2f}"
        if best[small][s] > 0 and best[large][s] > 0
        else f"{'-':>10}"
        for s in (*STAGES, "total")
    )
    print(f"  growth exponent p (time ~ size^p), {small:,} -> {large:,}{'':<9}{expo}")
    target = 100_000 if 100_000 in best else large
    table.row(
        f"{target:,} elements: load + assemble (process time) / 2 s",
        best[target]["total"],
        2.0,
        "s",
        "<= 1 (issue: < 2 s)",
    )


# -- 5. marked places: sweeps and Modelica -------------------------------------------------------
def sweep(table: Table) -> None:
    # sweeps take minutes at the sizes: their own script, which times the hand-written
    # LSODA loop and netsim's sweep in alternating blocks
    table.note("[sweep] run python benchmarks/sweep_maxwell.py --variants 1000 10000")


def modelica(table: Table, n: int, repeat: int) -> None:
    """The mass chain in rumoca (``pip install rumoca``, extra ``bench``), side by side."""
    try:
        import rumoca
    except ImportError:
        table.note("[modelica] rumoca not installed (pip install -e .[bench]): skipped")
        return
    import hand
    import numpy as np

    source = chains.mass_chain_modelica(n)
    config = rumoca.SimConfig(rtol=chains.RTOL, atol=chains.ATOL)
    grid = {"t": (0.0, chains.T_END), "dt": chains.DT, "config": config}
    result = {}

    def first_result():
        model = rumoca.Session().loads(source, model="Chain")
        result["r"] = model.simulate(**grid)

    compiled = rumoca.Session().loads(source, model="Chain")
    first = in_process(first_result, repeat)
    solve = in_process(lambda: compiled.simulate(**grid), repeat)
    hand_t = in_process(lambda: hand.solve("mass", n), repeat)
    label = f"{n:,}-mass chain"
    table.row(f"[modelica] rumoca {label}: compile + solve / hand", first, hand_t, "s")
    table.row(f"[modelica] rumoca {label}: solve / hand-written", solve, hand_t, "s")
    r = result["r"]
    names = list(r.names)
    y = r.to_numpy()
    x = np.array([y[names.index("x[1]")], y[names.index(f"x[{n}]")]])
    _, exact = chains.mass_chain_exact(n)
    x_exact = exact[[0, n - 1]]
    error = np.abs(x - x_exact).max() / np.abs(x_exact).max()
    table.note(f"[modelica] rumoca's x against the exact solution: {error:.1e} (relative)")
    table.note("[modelica] pymoca (Modelica to CasADi): not wired in yet")


PARTS = ("cold-start", "chain", "maxwell", "loading", "sweep", "modelica")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes: a smoke test")
    ap.add_argument("--repeat", type=int, default=None, help="runs per figure (best taken)")
    ap.add_argument(
        "--skip", default="", help=f"comma-separated parts not to run ({', '.join(PARTS)})"
    )
    args = ap.parse_args(argv)
    skip = {p.strip() for p in args.skip.split(",") if p.strip()}
    if skip - set(PARTS):
        ap.error(f"--skip: unknown part(s) {', '.join(sorted(skip - set(PARTS)))}")
    repeat = args.repeat or (1 if args.quick else 3)
    compile_bytecode()
    masses = [20] if args.quick else [1_000, 10_000]
    sizes = [1_000, 3_000] if args.quick else [10_000, 100_000, 1_000_000]
    table = Table()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if "cold-start" not in skip:
            cold_start(table, repeat)
        if "chain" not in skip:
            for n in masses:
                chain(table, "mass", n, repeat if n <= 1_000 else 1, folder)
        if "maxwell" not in skip:
            chain(table, "maxwell", masses[0], repeat, folder)
        if "loading" not in skip:
            loading(table, sizes, repeat, folder)
        if "sweep" not in skip:
            sweep(table)
        if "modelica" not in skip:
            modelica(table, masses[0], repeat)


if __name__ == "__main__":
    main()
