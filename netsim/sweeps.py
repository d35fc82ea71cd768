"""Parameter sweeps: many variants of one model, one row of key figures each.

**Variants.** Each ``--vary NAME=START:STOP:N`` names a parameter as the model file's
``parameters`` section spells it (``k``) or a key path (``elements.spring.k``,
``nodes.car.mass``, ``nodes.car.v0``, ``nodes.car.x0``).  START and STOP are numbers in SI
units, or quantities with units (``k=100 kN/m:300 kN/m:5``), converted to the SI unit of the
key (of the key that first uses a named parameter).  N >= 1 values are spaced evenly from START
to STOP (both included; N = 1 gives START).  Several ``--vary`` give the full grid, their
cartesian product, the first one varying slowest.

With ``sample=N`` (``--sample N``) the variants are N random draws instead, every name drawn
independently, from a :func:`numpy.random.default_rng` seeded with ``seed`` (default 0, so a
sweep is reproducible by default), name by name in the order given:

* ``uniform``: uniform on [START, STOP];
* ``normal``: mean (START + STOP) / 2 and standard deviation (STOP - START) / 4, so that
  [START, STOP] is the mean +- 2 standard deviations (95 % of the draws).

A draw may fall where the model cannot run (a negative stiffness from a wide normal): that
variant fails like any other, with its message in ``error``.

**Each variant** is the model with the assignments ``NAME=VALUE`` (VALUE the SI float written
with ``repr``) applied by :meth:`netsim.spec.Model.with_overrides`, the mechanism ``--set`` and
:mod:`netsim.fit` use, and run by :func:`netsim.simulate` with the model's own ``simulate``
settings, except that the crush of every mass is located (a ``simulate.max_crush`` list is not
used: the columns are per mass).  So each row is what running that variant alone gives.

**Columns**, in order: one per varied name, spelled as given (its SI value); then for every
mass node of the model (``NODE``), in the model's order:

* ``NODE.max_crush`` [m]: the LARGEST crush over the run (:meth:`Results.max_crush`), not the
  first peak; the crush at the end of the run when it is still rising;
* ``NODE.t_max_crush`` [s]: its time;
* ``NODE.rebound_velocity`` [m/s]: the velocity at separation (+x toward the obstacle, so a
  rebound is negative; :meth:`Results.rebound`);
* ``NODE.t_separation`` [s]: its time, where the acceleration rises through zero after the
  maximum crush;
* ``NODE.peak_decel`` [m/s^2]: the largest deceleration, ``-min(a)`` over the output samples
  (:meth:`~netsim.results.Results.peak_decel`, as ``simulate`` reports it)
  (the model's ``simulate.dt``); positive for a crash, which decelerates the mass (a < 0);

then ``energy_balance_error`` [-] (:attr:`Results.energy_balance_error`) and ``error``: empty
for a variant that ran, else its one-line message (every result cell of that row is then
empty).  A quantity a run does not have (no separation within ``t_end``) is an empty cell; in
:class:`SweepResult` it is ``nan``.  Floats are written with ``repr``: they read back to the
same double.

**Where the variants run.** ``workers=1`` runs them in this process; ``workers=N > 1`` (default
``os.cpu_count()``) in N local processes; ``scheduler=ADDRESS`` on a Dask distributed cluster
(``dask.distributed.Client(ADDRESS)``; the optional extra ``netsim[dask]``).  The variants go
out in chunks; a worker rebuilds the model from its parsed text (a curve file the model names
must be readable at the same path on the workers) and runs each variant exactly as above, so
every path gives the same numbers to the last digit.
"""

from __future__ import annotations

import csv
import difflib
import itertools
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from netsim.blas import one_blas_thread
from netsim.errors import NetsimError

if TYPE_CHECKING:
    from netsim.spec import Model

QUANTITIES = ("max_crush", "t_max_crush", "rebound_velocity", "t_separation", "peak_decel")
DISTRIBUTIONS = ("uniform", "normal")
MAX_VARIANTS = 1_000_000  # a grid beyond this is a typo (100:1e5:1e5 for 100:1e5:100), not a plan
CHUNKS_PER_WORKER = 8  # tasks per worker: balances the load, amortises each task's overhead
NODE_UNITS = {"mass": "kg", "x0": "m", "v0": "m/s"}


@dataclass(frozen=True)
class Vary:
    """One varied name: START and STOP [SI unit of the key] and the grid count (None when the
    variants are random draws)."""

    name: str
    start: float
    stop: float
    n: int | None = None

    def grid(self) -> np.ndarray:
        """The N evenly spaced values from START to STOP (both included)."""
        assert self.n is not None
        return np.linspace(self.start, self.stop, self.n)


@dataclass
class SweepResult:
    """The rows of a sweep: ``columns`` (see the module docstring) and one list of cells per
    variant, in variant order: floats (``nan`` where a run has no such quantity, or failed)
    and, last, the error message (``""`` for a variant that ran)."""

    columns: list[str]
    rows: list[list[float | str]]

    def __len__(self) -> int:
        return len(self.rows)

    def column(self, name: str) -> list[float | str]:
        """Every variant's cell of column ``name``."""
        if name not in self.columns:
            raise KeyError(f"no column '{name}' (have: {', '.join(self.columns)})")
        j = self.columns.index(name)
        return [row[j] for row in self.rows]

    def as_dicts(self) -> list[dict[str, float | str]]:
        """One ``{column: cell}`` per variant."""
        return [dict(zip(self.columns, row)) for row in self.rows]

    def to_dataframe(self):
        """A pandas DataFrame of the rows (pandas must be installed)."""
        try:
            import pandas as pd
        except ImportError:
            raise NetsimError("to_dataframe needs pandas: pip install pandas") from None
        return pd.DataFrame(self.rows, columns=self.columns)

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write the header and one line per variant: floats by ``repr``, nan as an empty
        cell.  (The CLI writes through a temporary file, so a failed write loses nothing.)"""
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.columns)
            for row in self.rows:
                w.writerow([cell_text(c) for c in row])


def cell_text(value: float | str) -> str:
    """How a cell is written: a string as it is, nan as empty, a float by ``repr``."""
    if isinstance(value, str):
        return value
    return "" if math.isnan(value) else repr(float(value))


# -- names and ranges -----------------------------------------------------------------------
def sweepable(model: Model) -> dict[str, str | None]:
    """Every name a sweep can vary in ``model`` -> its SI unit (None: unknown, for a named
    parameter no key of the model uses): the named parameters, every node's mass, x0 and v0,
    and every element's number parameters (not curves)."""
    from netsim.elements import element_types

    spec = model.spec
    types = element_types()
    keys: dict[str, str | None] = {}
    uses: dict[str, str] = {}  # parameter name -> unit of its first use
    for node, n in spec.nodes.items():
        for attr, unit in NODE_UNITS.items():
            keys[f"nodes.{node}.{attr}"] = unit
            raw = getattr(n, attr)
            if isinstance(raw, str):
                uses.setdefault(raw.strip(), unit)
    for name, el in spec.elements.items():
        for p in types[el.type].parameters:
            if p.kind == "curve":
                continue
            keys[f"elements.{name}.{p.name}"] = p.unit
            raw = getattr(el, p.name)
            if isinstance(raw, str):
                uses.setdefault(raw.strip(), p.unit)
    return {**{p: uses.get(p) for p in spec.parameters}, **keys}


def _si(text: str, unit: str | None) -> float:
    """A START or STOP: a number (SI) or a quantity in ``unit`` (any unit: its SI base)."""
    from netsim.units import registry, split_quantity, to_si

    if unit is not None:
        return to_si(text, unit)
    number, unit_text = split_quantity(text)
    if not unit_text:
        return number
    return float(registry().Quantity(number, unit_text).to_base_units().magnitude)


def parse_vary(text: str, model: Model, sampling: bool = False) -> Vary:
    """``NAME=START:STOP:N`` (with ``sampling``: ``NAME=START:STOP``) as a :class:`Vary`;
    a NetsimError that names the option for anything else."""
    label = f"--vary '{text}'"
    name, sep, rng = text.partition("=")
    name = name.strip()
    form = "NAME=START:STOP" if sampling else "NAME=START:STOP:N"
    if not sep or not name:
        raise NetsimError(f"write {form}, e.g. --vary k=1e5:3e5{'' if sampling else ':5'}", label)
    known = sweepable(model)
    if name not in known:
        raise NetsimError(_unknown(model, name, known), label)
    parts = rng.split(":")
    if len(parts) != (2 if sampling else 3):
        if sampling and len(parts) == 3:
            raise NetsimError(
                f"with --sample the variants are random draws and --sample gives their number: "
                f"write {form} (drop ':{parts[2].strip()}')",
                label,
            )
        raise NetsimError(
            f"write {form} with {'two' if sampling else 'three'} ':'-separated fields "
            f"(e.g. {name}=1e5:3e5{'' if sampling else ':5'}), got {len(parts)}",
            label,
        )
    unit = known[name]
    ends = []
    for what, field in zip(("START", "STOP"), parts[:2]):
        try:
            value = _si(field, unit)
        except NetsimError as exc:
            raise NetsimError(f"{what} {exc.message}", label) from None
        if not math.isfinite(value):
            raise NetsimError(f"{what} must be a finite number, got {field.strip()!r}", label)
        ends.append(value)
    n = None
    if not sampling:
        n = _count(parts[2], "N", label)
    return Vary(name, ends[0], ends[1], n)


def _count(text: Any, what: str, label: str) -> int:
    """A number of variants or workers ``what``: an integer >= 1 (else a NetsimError at
    ``label``)."""
    try:
        n = int(str(text).strip())
    except ValueError:
        raise NetsimError(f"{what} must be a whole number >= 1, got {text!r}", label) from None
    if n < 1:
        raise NetsimError(f"{what} must be at least 1, got {n}", label)
    return n


def _unknown(model: Model, name: str, known: Mapping[str, str | None]) -> str:
    """Why ``name`` cannot be varied, with the closest names."""
    parts = name.split(".")
    if len(parts) == 3 and parts[0] == "elements" and parts[1] in model.spec.elements:
        from netsim.elements import element_types

        el = model.spec.elements[parts[1]]
        params = {p.name: p for p in element_types()[el.type].parameters}
        if parts[2] in params and params[parts[2]].kind == "curve":
            return (
                f"'{name}' is a curve, not a number: vary a number that scales it (such as a "
                "crush-spring's scale)"
            )
    # a bare element parameter (c) most likely means the key that ends in it (elements.damper.c)
    tail = name.rsplit(".", 1)[-1]
    close = [k for k in known if "." in k and k.rsplit(".", 1)[-1] == tail]
    close += [c for c in difflib.get_close_matches(name, list(known), n=3) if c not in close]
    close = close[:3]
    hint = f"did you mean {' or '.join(repr(c) for c in close)}? " if close else ""
    named = ", ".join(model.spec.parameters) or "none"
    return (
        f"'{name}' is neither a parameter of {model.source} nor a key path such as "
        f"{next(iter(k for k in known if '.' in k), 'nodes.car.v0')} ({hint}parameters: {named})"
    )


def _as_varies(vary: Any, model: Model, sampling: bool) -> list[Vary]:
    """The API's ``vary``: ``{NAME: (START, STOP, N)}`` (``(START, STOP)`` with ``sample``;
    START/STOP numbers in SI or quantity strings; or ``{NAME: "START:STOP:N"}``), a list of
    ``"NAME=START:STOP:N"`` texts, or Vary objects."""
    if isinstance(vary, Mapping):
        items: Iterable = (
            f"{k}={v}" if isinstance(v, str) else f"{k}={':'.join(map(_field, v))}"
            for k, v in vary.items()
        )
    elif isinstance(vary, str | Vary):
        items = [vary]
    else:
        items = vary
    out = [v if isinstance(v, Vary) else parse_vary(v, model, sampling) for v in items]
    if not out:
        raise NetsimError("nothing to vary: give at least one --vary NAME=START:STOP:N")
    seen = set()
    for v in out:
        if v.name in seen:
            raise NetsimError(f"'{v.name}' is varied twice: give each name once", "--vary")
        seen.add(v.name)
        if sampling != (v.n is None):
            raise NetsimError(
                f"'{v.name}': "
                + ("--sample gives the number of draws" if sampling else "a grid needs its N"),
                "--vary",
            )
    return out


def _field(x: Any) -> str:
    """One field of a range given in Python, as text that reads back to the same value."""
    if isinstance(x, int | np.integer) and not isinstance(x, bool):
        return str(int(x))
    if isinstance(x, float | np.floating):
        return repr(float(x))
    return str(x)


def variants(
    varies: Sequence[Vary], sample: int | None = None, dist: str = "uniform", seed: int = 0
) -> np.ndarray:
    """The variants' values (n_variants, len(varies)) [SI]: the grid, or ``sample`` draws."""
    if sample is None:
        total = math.prod(v.n for v in varies)
        if total > MAX_VARIANTS:
            raise NetsimError(
                f"the grid has {total:,} variants, more than {MAX_VARIANTS:,}: use fewer points "
                "or --sample N",
                "--vary",
            )
        return np.array(list(itertools.product(*(v.grid() for v in varies))), dtype=float)
    if dist not in DISTRIBUTIONS:
        raise NetsimError(
            f"unknown distribution '{dist}' (choose {' or '.join(DISTRIBUTIONS)})", "--dist"
        )
    if sample > MAX_VARIANTS:
        raise NetsimError(f"more than {MAX_VARIANTS:,} variants: sample fewer", "--sample")
    rng = np.random.default_rng(seed)
    cols = []
    for v in varies:
        if dist == "uniform":
            lo, hi = min(v.start, v.stop), max(v.start, v.stop)
            cols.append(rng.uniform(lo, hi, sample))
        else:
            cols.append(rng.normal((v.start + v.stop) / 2, abs(v.stop - v.start) / 4, sample))
    return np.column_stack(cols)


# -- one variant ----------------------------------------------------------------------------
def _masses(model: Model) -> list[str]:
    """The mass nodes whose key figures the runs report, in the order :func:`simulate`
    reports them (``Results.masses``): inertial nodes with mass."""
    from netsim.assemble import assemble
    from netsim.reduce import reduce

    ode = reduce(assemble(model.network()))
    dae = ode.dae
    return [dae.node_names[i] for i in ode.roles.inertial if dae.mass[i] > 0]


def run_variant(
    model: Model, names: Sequence[str], values: Sequence[float], masses: Sequence[str]
) -> list[float | str]:
    """The result cells of one variant (after the varied values): per mass its QUANTITIES,
    then the energy balance error, then the error message (``""``); see the module docstring.
    A variant the model refuses or that fails to run gets nan cells and its message: any
    exception, so that one variant cannot end a sweep of thousands (an unexpected one is
    written with its type, ``TypeError: ...``)."""
    from netsim.solve import simulate

    width = len(masses) * len(QUANTITIES) + 1
    try:
        variant = model.with_overrides([f"{n}={float(v)!r}" for n, v in zip(names, values)])
        net = variant.network()
        settings = variant.run_settings(net=net)
        settings.pop("max_crush_of", None)  # every mass is located: the columns are per mass
        res = simulate(net, **settings)
        cells: list[float | str] = []
        for m in masses:
            if m not in res.crush:  # a variant that made the node massless or fixed
                cells += [math.nan] * len(QUANTITIES)
                continue
            C, t_m = res.max_crush(m)
            v_r, t_r = res.rebound(m)
            cells += [C, t_m, v_r, t_r, res.peak_decel(m)[0]]
        return [float(c) for c in cells] + [res.energy_balance_error, ""]
    except NetsimError as exc:
        message = str(exc)
    except Exception as exc:  # one variant's failure, whatever it is, belongs in its row
        message = f"{type(exc).__name__}: {exc}"
    # an assignment's errors are located at '--set KEY' (Model.where); here it was --vary
    message = " ".join(message.replace("--set ", "--vary ").split())
    return [math.nan] * width + [message]


def _payload(model: Model) -> dict:
    """What a worker rebuilds the model from: plain data, picklable anywhere (the spec's
    pydantic class is built at run time, so a Model itself does not pickle)."""
    return {
        "data": model.to_dict(),
        "source": model.source,
        "lines": model.lines,
        "overridden": model.overridden,
    }


@one_blas_thread  # once for the chunk (each run's own limit is then free)
def _run_chunk(
    payload: dict, names: Sequence[str], masses: Sequence[str], values: np.ndarray
) -> list[list[float | str]]:
    """Run the variants ``values`` (k, len(names)) of the model in ``payload``: their cells."""
    from netsim.spec import from_dict

    model = from_dict(payload["data"], payload["source"], payload["lines"], payload["overridden"])
    return [run_variant(model, names, row, masses) for row in values]


def input_files(model: Model) -> list[str]:
    """The files the model reads: its own, and the curve and time-function files it names."""
    from netsim.curves import resolve
    from netsim.elements import element_types

    files = [] if model.source.startswith("<") else [model.source]
    types = element_types()
    for el in model.to_dict().get("elements", {}).values():
        for p in types[el["type"]].parameters:
            value = el.get(p.name)
            if p.kind in ("curve", "function") and isinstance(value, dict):
                file = value.get("pulse", value.get("file"))
                if isinstance(file, str):
                    files.append(str(resolve(file, model.folder)))
    return files


# -- the sweep ------------------------------------------------------------------------------
def sweep(
    model: Model | str | os.PathLike,
    vary: Any,
    *,
    sample: int | None = None,
    dist: str | None = None,
    seed: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool | Callable[[int], None] = False,
) -> SweepResult:
    """Run the variants of ``model`` (a Model or a model file) that ``vary`` describes and
    return their rows (see the module docstring for the variants, columns and paths).

    ``vary``: ``{NAME: (START, STOP, N)}`` or ``{NAME: "START:STOP:N"}`` (START, STOP numbers
    in SI, or quantity strings such as ``"100 kN/m"``), or a list of ``"NAME=START:STOP:N"``;
    with ``sample`` (a number of random draws) each range is ``(START, STOP)``.  ``dist``
    (``uniform``, the default, or ``normal``) and ``seed`` (default 0) need ``sample``.
    ``workers``: local processes (default ``os.cpu_count()``; 1 runs in this process);
    ``scheduler``: the address of a Dask distributed scheduler (needs ``netsim[dask]``).
    ``progress``: True for a tqdm bar on stderr, or a function called with the number of
    variants done after each chunk.

    Bad requests raise NetsimError before any variant runs; a variant that fails does not stop
    the sweep: its message is in its ``error`` cell.
    """
    from netsim import spec

    if not isinstance(model, spec.Model):
        model = spec.load(model)
    sampling = sample is not None
    if not sampling and (dist is not None or seed is not None):
        option = "--dist" if dist is not None else "--seed"
        raise NetsimError(
            "random draws need --sample N (the number of variants); without it --vary gives a grid",
            option,
        )
    if sampling:
        sample = _count(sample, "the number of draws", "--sample")
    varies = _as_varies(vary, model, sampling)
    if seed is not None and not (isinstance(seed, int | np.integer) and seed >= 0):
        raise NetsimError(f"the seed must be a whole number >= 0, got {seed!r}", "--seed")
    values = variants(varies, sample, dist or "uniform", 0 if seed is None else int(seed))
    if scheduler is None:
        workers = (
            (os.cpu_count() or 1)
            if workers is None
            else _count(workers, "the number of workers", "--workers")
        )
    elif workers is not None:
        raise NetsimError(
            "give --workers or --scheduler, not both (a cluster has its own)", "--workers"
        )
    names = [v.name for v in varies]
    masses = _masses(model)
    columns = names + [f"{m}.{q}" for m in masses for q in QUANTITIES]
    columns += ["energy_balance_error", "error"]
    update, close = _progress_bar(progress, len(values))
    try:
        if scheduler is not None:
            cells = _on_dask(scheduler, model, names, masses, values, update)
        elif workers == 1 or len(values) == 1:
            cells = _in_process(model, names, masses, values, update)
        else:
            cells = _on_processes(min(workers, len(values)), model, names, masses, values, update)
    finally:
        close()
    rows = [[float(x) for x in vals] + c for vals, c in zip(values, cells)]
    return SweepResult(columns, rows)


@one_blas_thread  # once for all the variants (each run's own limit is then free)
def _in_process(model, names, masses, values, update) -> list:
    """The variants in this process, in order."""
    cells = []
    for row in values:
        cells.append(run_variant(model, names, row, masses))
        update(1)
    return cells


def _chunks(n: int, workers: int) -> list[slice]:
    size = max(1, math.ceil(n / (workers * CHUNKS_PER_WORKER)))
    return [slice(i, min(i + size, n)) for i in range(0, n, size)]


def _on_processes(workers, model, names, masses, values, update) -> list:
    """The variants on ``workers`` local processes, chunk by chunk, in variant order."""
    import multiprocessing

    payload = _payload(model)
    jobs = [(s, payload, names, masses, values[s]) for s in _chunks(len(values), workers)]
    out: list = [None] * len(values)
    pool = multiprocessing.get_context().Pool(workers, initializer=_worker_signals)
    try:
        for s, cells in pool.imap_unordered(_run_job, jobs):
            out[s] = cells
            update(s.stop - s.start)
    except BaseException:
        # interrupted (Ctrl-C, SIGTERM) or failed: stop the workers now, mid-chunk
        pool.terminate()
        raise
    finally:
        pool.close()
        pool.join()
    return out


def _worker_signals() -> None:
    """Ctrl-C reaches the workers too: they ignore it, and the sweep's process, which gets it
    as well, ends them with terminate() (SIGTERM, at its default action: a forked worker
    inherits the CLI's handler, which would raise KeyboardInterrupt and print a traceback)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _run_job(job: tuple) -> tuple[slice, list]:
    s, payload, names, masses, values = job
    return s, _run_chunk(payload, names, masses, values)


def _on_dask(address, model, names, masses, values, update) -> list:
    """The variants on the Dask cluster at ``address``, chunk by chunk, in variant order."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise NetsimError(
            "--scheduler needs Dask: pip install 'netsim[dask]' (or 'dask[distributed]')",
            "--scheduler",
        ) from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise NetsimError(
            f"cannot reach the Dask scheduler '{address}': {exc}", "--scheduler"
        ) from None
    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        [payload] = client.scatter([_payload(model)], broadcast=True)
        out: list = [None] * len(values)
        futures = {}
        for s in _chunks(len(values), n_workers):
            fut = client.submit(_run_chunk, payload, names, masses, values[s], pure=False)
            futures[fut] = s
        for fut in as_completed(futures):
            s = futures[fut]
            out[s] = fut.result()
            update(s.stop - s.start)
        return out
    finally:
        client.close()


def _progress_bar(progress, total: int):
    """(update(n_done_now), close) for ``progress`` (see :func:`sweep`)."""
    if callable(progress):
        done = [0]

        def call(n: int) -> None:
            done[0] += n
            progress(done[0])

        return call, lambda: None
    if not progress:
        return (lambda n: None), lambda: None
    import sys

    from tqdm import tqdm

    bar = tqdm(total=total, desc="sweep", unit="variant", leave=False, file=sys.stderr)
    return bar.update, bar.close
