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
5. [sweep]: its own script, benchmarks/sweep_maxwell.py;
6. [modelica]: the N-mass chain in process in netsim and, where they are installed (the
   ``bench`` extra), in two Modelica compilers from the package index: rumoca (BDF and RK45)
   and pymoca to CasADi's CVODES and IDAS (benchmarks/compilers.py): time to the first result
   from the model's text, solve alone, and accuracy against the exact solution.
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


def modelica(table: Table, n: int, repeat: int, folder: Path) -> None:
    """The mass chain in Modelica compilers from the package index (rumoca; pymoca with
    CasADi's CVODES and IDAS; extra ``bench``), side by side with netsim, all in this process
    at the benchmark's tolerances and output grid: the time to the first result from the
    model's text (parse, compile, solve), the solve alone (compiled once), and the error of x
    of the first and last mass on the grid against the exact solution; times against the
    hand-written solve_ivp timed here. A compiler that is not installed is skipped."""
    import compilers
    import hand
    import numpy as np

    import netsim
    from netsim import spec

    names = ["x[1]", f"x[{n}]"]
    _, exact = chains.mass_chain_exact(n)
    x_exact = exact[[0, n - 1]]

    def error(x) -> str:
        return f"{np.abs(x - x_exact).max() / np.abs(x_exact).max():.1e}"

    hand_t = in_process(lambda: hand.solve("mass", n), repeat)
    table.note(
        f"[modelica] the {n:,}-mass chain in process, rtol {chains.RTOL:g}, atol "
        f"{chains.ATOL:g}, output every {chains.DT * 1e3:g} ms; first column: the compiler's "
        f"time; baseline: hand-written solve_ivp (RK45, x error "
        f"{error(hand.solve('mass', n).y[[0, n - 1]])} relative to max |x|)"
    )

    def side_by_side(who: str, first, solve, integrator: str) -> None:
        last = {}
        t_first = in_process(first, repeat)
        t_solve = in_process(lambda: last.update(run=solve()), repeat)
        table.row(f"[modelica] {who}: first result / hand solve_ivp", t_first, hand_t, "s")
        table.row(f"[modelica] {who}: solve alone / hand solve_ivp", t_solve, hand_t, "s")
        table.note(f"[modelica] {who}: x error {error(last['run'][1])}; {integrator}")

    path = chains.write(folder / f"modelica-mass-{n}.yaml", chains.mass_chain_yaml(n))

    def netsim_run(net, settings):
        res = netsim.simulate(net, **settings)
        return res, np.array([res["n1.x"], res[f"n{n}.x"]])

    def netsim_first():
        model = spec.load(path)
        net = model.network()
        return netsim_run(net, model.run_settings(net=net))

    model = spec.load(path)
    net = model.network()
    settings = model.run_settings(net=net)
    method = netsim_run(net, settings)[0].info.get("method", "?")
    side_by_side(
        "netsim",
        netsim_first,
        lambda: netsim_run(net, settings),
        f"from the YAML model file; netsim chose {method}",
    )

    source = chains.mass_chain_modelica(n)
    try:
        import rumoca
    except ImportError:
        table.note("[modelica] rumoca not installed (pip install -e .[bench]): skipped")
    else:
        compiled = compilers.rumoca_compile(source)
        for solver, integrator in (
            ("bdf", "diffsol's BDF, the one rumoca's default solver 'auto' picks"),
            ("rk-like", "rumoca's explicit adaptive RK45"),
        ):
            # rumoca's simulate lowers the DAE for its solver on every call: a run of 1/100
            # of an output step shows that share of the solve
            setup = in_process(
                lambda solver=solver: compilers.rumoca_solve(
                    compiled, solver, names, t_end=chains.DT / 100, dt=chains.DT / 100
                ),
                repeat,
            )
            side_by_side(
                f"rumoca {solver}",
                lambda solver=solver: compilers.rumoca_solve(
                    compilers.rumoca_compile(source), solver, names
                ),
                lambda solver=solver: compilers.rumoca_solve(compiled, solver, names),
                f"{integrator}; rumoca {rumoca.version()}; of the solve, {setup:.3g} s is "
                f"setup (a run of {chains.DT / 100 * 1e3:g} ms)",
            )
    try:
        import casadi
        import pymoca
    except ImportError:
        table.note("[modelica] pymoca or casadi not installed (pip install -e .[bench]): skipped")
        return
    dae = compilers.pymoca_dae(source)
    for method, integrator in (
        ("cvodes", "CVODES BDF + Newton (sparse LU) on the ODE solved out of pymoca's DAE"),
        ("idas", "IDAS BDF on pymoca's DAE as it is (x' and z algebraic; sparse QR)"),
    ):
        built = compilers.casadi_integrator(dae, method)
        side_by_side(
            f"pymoca+{method.upper()}",
            lambda method=method: compilers.casadi_solve(
                compilers.casadi_integrator(compilers.pymoca_dae(source), method), names
            ),
            lambda built=built: compilers.casadi_solve(built, names),
            f"{integrator}; pymoca {pymoca.__version__}, CasADi {casadi.__version__}",
        )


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
                chain(table, "mass", n, repeat, folder)
        if "maxwell" not in skip:
            chain(table, "maxwell", masses[0], repeat, folder)
        if "loading" not in skip:
            loading(table, sizes, repeat, folder)
        if "sweep" not in skip:
            sweep(table)
        if "modelica" not in skip:
            modelica(table, masses[0], repeat, folder)


if __name__ == "__main__":
    main()
