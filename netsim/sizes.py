"""The size of a run's output, estimated before the run starts, and the limit on it.

The results table has one row per output time and one column per quantity: ``t``, ``NODE.x``,
``NODE.v``, ``NODE.a`` for every free node, ``ELEMENT.f`` for every element and ``ELEMENT.d`` for
every two-node element; five energy arrays ride along (kinetic, stored, dissipated,
source_work, balance).  Each value is a float64 of 8 bytes in memory (about 20 characters in a
CSV).  Rows:

* with ``t_eval``: ``len(t_eval)``;
* with ``dt`` [s]: ``floor(t_end / dt) + 1``, plus one for ``t_end`` itself when ``dt`` does not
  divide it: exactly what :func:`netsim.simulate` produces;
* with neither, one row per solver step, which no one knows before the run.  The estimate is
  then ``ROWS_PER_TIME_SCALE`` rows per fastest time scale of the network (``sqrt(m/k)``,
  ``m/c`` at a mass, ``c/k`` at a zero-mass node, from the elements' stiffnesses [N/m] and
  damping coefficients [N s/m]) over ``t_end``.  Measured on a spring-mass at the default
  rtol = 1e-9: LSODA 15, BDF 29, Radau 47, RK45 19, DOP853 2 rows per sqrt(m/k), so the
  estimate is conservative for all but RK23; it overstates the exact path, whose grid the
  solver knows (pass it as ``solver_rows``).

A run above ``MAX_VALUES`` values (80 MB of results in memory, about 200 MB as CSV; the run's
working arrays need a few times more) is refused before it starts unless the caller allows a
number of rows explicitly (``max_rows``, the CLI's ``--max-rows``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from netsim.errors import NetsimError

MAX_VALUES = 10_000_000
BYTES_PER_VALUE = 8
ENERGY_ARRAYS = 5
ROWS_PER_TIME_SCALE = 100
STIFFNESS_UNIT = "N/m"
DAMPING_UNIT = "N*s/m"


@dataclass(frozen=True)
class OutputSize:
    """``rows`` x ``columns`` of a run's results (``columns`` counts ``t``); ``known``: the
    rows are exact (``dt`` or ``t_eval``) rather than an estimate of the solver's steps."""

    rows: int
    columns: int
    known: bool = True

    @property
    def values(self) -> int:
        """Floats held in memory: the table and the energy arrays."""
        return self.rows * (self.columns + ENERGY_ARRAYS)

    @property
    def bytes(self) -> int:
        return self.values * BYTES_PER_VALUE

    def describe(self) -> str:
        rows = f"{self.rows:,} rows" if self.known else f"about {self.rows:,} rows (solver steps)"
        return (
            f"{rows} x {self.columns} columns = {self.values:,} values, "
            f"about {_bytes(self.bytes)} in memory"
        )


def _bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    raise AssertionError("unreachable")


@dataclass
class _Summary:
    """What the size estimate needs of a network: node masses [kg] and fixed flags, per-node
    sums of stiffness [N/m] and damping [N s/m] over the elements there, and the number of
    output columns the elements add."""

    mass: np.ndarray
    fixed: np.ndarray
    k: np.ndarray
    c: np.ndarray
    element_columns: int


def _summary(model: Any) -> _Summary:
    """The :class:`_Summary` of a :class:`~netsim.network.Network` or a
    :class:`~netsim.reduce.ReducedODE` (its assembled element groups, vectorised)."""
    if hasattr(model, "dae"):
        dae = model.dae
        n = dae.n_nodes
        k, c, cols = np.zeros(n), np.zeros(n), 0
        for g in dae.groups:
            nodes = np.asarray(g.nodes, dtype=int).reshape(len(g), -1)
            cols += len(g) * (2 if nodes.shape[1] == 2 else 1)
            for p in type(g).parameters:
                target = {STIFFNESS_UNIT: k, DAMPING_UNIT: c}.get(p.unit)
                values = g.p.get(p.name)
                if target is None or values is None or isinstance(values, list):
                    continue
                for port in range(nodes.shape[1]):
                    target += np.bincount(nodes[:, port], np.abs(values[:, 0]), n)
        return _Summary(np.asarray(dae.mass, float), np.asarray(dae.fixed, bool), k, c, cols)
    index = {name: i for i, name in enumerate(model.nodes)}
    n = len(index)
    k, c, cols = np.zeros(n), np.zeros(n), 0
    for el in model.elements.values():
        cols += 2 if len(el.nodes) == 2 else 1
        for p in el.type.parameters:
            target = {STIFFNESS_UNIT: k, DAMPING_UNIT: c}.get(p.unit)
            value = el.params.get(p.name)
            if target is None or not isinstance(value, int | float):
                continue
            for node in el.nodes:
                target[index[node]] += abs(value)
    nodes = list(model.nodes.values())
    return _Summary(
        np.array([nd.mass for nd in nodes], dtype=float),
        np.array([nd.fixed for nd in nodes], dtype=bool),
        k,
        c,
        cols,
    )


def output_columns(model: Any) -> int:
    """Columns of the results table of ``model`` (a Network or a ReducedODE), ``t`` included."""
    s = _summary(model)
    return 1 + 3 * int(np.count_nonzero(~s.fixed)) + s.element_columns


def fastest_time_scale(model: Any) -> float | None:
    """The shortest of ``sqrt(m/k)``, ``m/c`` (masses) and ``c/k`` (zero-mass nodes) [s] over
    the free nodes, with k [N/m] and c [N s/m] summed over the elements at each node; ``None``
    when the network has no such time scale."""
    s = _summary(model)
    m, k, c = s.mass[~s.fixed], s.k[~s.fixed], s.c[~s.fixed]
    with np.errstate(divide="ignore", invalid="ignore"):
        scales = np.concatenate(
            [
                np.sqrt(m / k)[(m > 0) & (k > 0)],
                (m / c)[(m > 0) & (c > 0)],
                (c / k)[(m == 0) & (k > 0) & (c > 0)],
            ]
        )
    scales = scales[np.isfinite(scales) & (scales > 0)]
    return float(scales.min()) if scales.size else None


def _count(ratio: float) -> int:
    """``round(ratio) + 1`` rows, saturating where a float would overflow an int."""
    if not math.isfinite(ratio) or ratio > 1e18:
        return 10**18
    return int(math.floor(ratio + 0.5)) + 1


def _grid_rows(t_end: float, dt: float) -> int:
    """Rows of :func:`netsim.solve.output_times`: 0, dt, 2 dt, ... and t_end itself when dt
    does not divide it (a shorter last step)."""
    ratio = t_end / dt
    if ratio > 1e9:  # far beyond any limit: the count need not be exact to the row
        return _count(ratio)
    n = math.floor(ratio * (1 + 1e-12))
    return n + 1 + (1 if t_end - n * dt > 1e-9 * dt else 0)


def estimate_output(
    model: Any,
    t_end: float,
    dt: float | None = None,
    t_eval: Sequence[float] | None = None,
    solver_rows: int | None = None,
) -> OutputSize:
    """The output size of simulating ``model`` (a Network or a ReducedODE) to ``t_end`` [s],
    with the output grid of :func:`netsim.simulate` (``t_eval``, else ``dt`` [s], else the
    solver's steps: ``solver_rows`` when the caller knows them, else the estimate of the module
    docstring).  Pure: nothing is assembled or run."""
    columns = output_columns(model)
    if t_eval is not None:
        return OutputSize(len(t_eval), columns)
    if dt is not None:
        return OutputSize(_grid_rows(t_end, dt), columns)
    if solver_rows is not None:
        return OutputSize(int(solver_rows), columns)
    tau = fastest_time_scale(model)
    rows = 2 if tau is None else _count(ROWS_PER_TIME_SCALE * t_end / tau)
    return OutputSize(rows, columns, known=False)


def check_output(size: OutputSize, max_rows: int | None = None) -> None:
    """Refuse an output above MAX_VALUES values, or above ``max_rows`` rows when the caller
    allows that many explicitly (a NetsimError naming the figures and the fix)."""
    if max_rows is not None:
        if not (isinstance(max_rows, int) and max_rows >= 1):
            raise NetsimError(f"max_rows must be a whole number >= 1, got {max_rows!r}")
        if size.rows <= max_rows:
            return
        limit = f"the {max_rows:,} rows allowed by --max-rows"
    elif size.values <= MAX_VALUES:
        return
    else:
        limit = f"netsim's limit of {MAX_VALUES:,} values"
    fix = (
        "use a larger dt or a shorter t_end"
        if size.known
        else "give dt (the output then has t_end/dt + 1 rows) or a shorter t_end"
    )
    raise NetsimError(
        f"the output would have {size.describe()}, above {limit}; {fix}, "
        f"or allow it with --max-rows {size.rows:d}"
    )
