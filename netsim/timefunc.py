"""Functions of time given by a user: shapes, tables, CSV files and measured pulses.

A parameter of ``kind="function"`` (the force source's ``F``; later a prescribed motion) takes a
constant or a time function ``f(t)`` of time ``t`` [s], in the SI unit the caller expects (N for
a force, m/s^2 for an acceleration).  In a model file a time function is one of these mappings,
every number with its unit (``g`` is the standard gravity where an acceleration is expected)::

    {shape: half-sine, amplitude: -20 g, duration: 80 ms, start: 0 s}
    {table: {t: [0 ms, 10 ms, 20 ms], value: [0 g, -5 g, 0 g]}, interpolation: linear, after: zero}
    {file: pulse.csv, t: time, value: ax, t_unit: ms, unit: g}
    {pulse: ../data/nhtsa-10146/v10146.EV5, curve: 93, cfc: 60, v0: 15.858 m/s}

* ``shape``: ``half-sine`` (``A sin(pi tau / D)``), ``haversine`` (``A sin^2(pi tau / D)``),
  ``triangle`` (0 to ``A`` at ``D/2``, back to 0 at ``D``), ``square`` (``A``); each is zero
  outside ``[start, start + duration]``.  ``step`` is ``A`` from ``start`` on (no duration);
  ``ramp`` rises linearly from 0 to ``A`` over the duration and holds ``A`` after.  ``tau = t -
  start``, ``start`` defaults to 0 s, ``duration`` must be > 0.
* ``table``: times strictly increasing, one value per time, at least 2 points;
  ``interpolation`` ``linear`` (default) or ``pchip`` (monotone cubic, no overshoot); before the
  first time the function holds the first value (an input that already had that value), after
  the last it holds the last value (``after: hold``, the default, as a curve holds its end
  values) or is zero (``after: zero``: a pulse that is over).
* ``file``: a table read from two columns of a CSV file (relative to the model file's folder),
  its units given by ``t_unit`` and ``unit``; ``interpolation`` and ``after`` as for a table.
  The file is read as a curve CSV is (:func:`netsim.curves.read_columns`: at most 10 MB, read
  once per version of the file).
* ``pulse``: a measured acceleration read and filtered as ``netsim pulse`` does (its options
  ``cfc``, ``standard``, ``v0``, ``curve``, ``channel``, ``time_col``, ``accel_col``,
  ``time_unit``, ``accel_unit``): the processed acceleration [m/s^2], linear between samples,
  its first sample's value before the record and zero after it.  :class:`PulseFunction` also
  gives the processed velocity and crush of ``netsim pulse`` (for a prescribed motion).

A function takes its values on the closed interval it is given on: a square is its amplitude
at both ``start`` and ``start + duration``, a table with ``after: zero`` its last value at its
last time, and zero only after it; at every other jump (a step) the value after the jump.

A top-level number is SI as everywhere in a model file; a number inside a time function needs
its unit (unless the expected unit is dimensionless).  In Python the same
mappings are accepted, as are the objects :func:`shape`, :func:`table`, :func:`from_file` and
:func:`from_pulse` build (SI numbers or quantity strings), or any callable of ``t`` [s].

Representation: ``f(t) = p(t) + sum of waves``, with ``p`` a piecewise polynomial
(:class:`scipy.interpolate.PPoly`, right-continuous) and each wave ``a cos(w tau) + b sin(w tau)``
on ``[s, e)``, whose ends are knots of ``p``.  Both are closed under integration (a wave
integrates to a wave plus a constant inside and after it), so :meth:`TimeFunction.antiderivative`
is exact for every form, and a prescribed acceleration integrates to velocity and position
with no drift.  Every refusal is a :class:`TimeFunctionError` whose ``path`` is the key path
inside the function (``("table", "t", 2)``).
"""

from __future__ import annotations

import difflib
import functools
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from scipy.interpolate import PPoly

from netsim.curves import read_columns, resolve
from netsim.errors import KeyPathError, NetsimError
from netsim.units import shorten, split_quantity, to_si, unit_factor

SHAPES = ("half-sine", "haversine", "triangle", "square", "step", "ramp")
INTERPOLATIONS = ("linear", "pchip")
AFTER = ("hold", "zero")
FORMS = ("shape", "table", "file", "pulse")
KEYS = {
    "shape": ("shape", "amplitude", "duration", "start"),
    "table": ("table", "interpolation", "after"),
    "file": ("file", "t", "value", "t_unit", "unit", "interpolation", "after"),
    "pulse": (
        "pulse",
        "cfc",
        "standard",
        "v0",
        "curve",
        "channel",
        "time_col",
        "accel_col",
        "time_unit",
        "accel_unit",
    ),
}
TABLE_COLUMNS = ("t", "value")
_MEANING = {
    "file": "the CSV file, e.g. file: pulse.csv",
    "t": "the column of the times, e.g. t: time",
    "value": "the column of the values, e.g. value: ax",
    "t_unit": "the unit of the times, e.g. t_unit: ms",
    "unit": "the unit of the values, e.g. unit: g",
}
MIN_POINTS = 2
ACCELERATION = "m/s^2"
PAD = 1.0  # s: width of the pieces before and after the knots (any width gives the same f)

Convert = Callable[[Any, str], float]  # (value, SI unit) -> float, raising NetsimError


class TimeFunctionError(KeyPathError):
    """A time function that cannot be used; ``path`` is where in it (``("table", "t", 2)``)."""


@dataclass(frozen=True)
class Wave:
    """``a cos(w (t - s)) + b sin(w (t - s))`` for ``s <= t < e``, zero elsewhere; ``w`` [rad/s],
    ``a`` and ``b`` in the function's unit."""

    s: float
    e: float
    a: float
    b: float
    w: float

    def __call__(self, t: np.ndarray) -> np.ndarray:
        tau = t - self.s
        inside = (t >= self.s) & (t < self.e)
        return np.where(inside, self.a * np.cos(self.w * tau) + self.b * np.sin(self.w * tau), 0.0)

    @property
    def integral(self) -> float:
        """Its integral over [s, e]."""
        d = self.e - self.s
        return (self.a * math.sin(self.w * d) + self.b * (1.0 - math.cos(self.w * d))) / self.w


class TimeFunction:
    """A function ``f(t)`` of time ``t`` [s] in the SI unit ``unit``, vectorised over ``t``.

    ``breakpoints`` [s]: the instants where ``f`` is not smooth (a shape's corners and ends, a
    table's points, a step's start), sorted; a time-stepper stops at them instead of stepping
    across.  ``piecewise_linear``: ``f`` is linear between its breakpoints (linear tables,
    step, ramp, square, triangle), so an exact path can take it segment by segment
    (:meth:`linear_pieces`).  ``mapping``: the model-file form that builds it, with SI values
    (None for a derived function such as an antiderivative).  ``closed_end``: ``(t_e, value)``
    where the function jumps to zero just after ``t_e`` (a square's end, a table's last point
    with ``after: zero``), so that ``f(t_e)`` is the value before the jump.
    """

    def __init__(
        self,
        poly: PPoly,
        waves: Sequence[Wave] = (),
        *,
        unit: str = "",
        breakpoints: np.ndarray | None = None,
        mapping: dict[str, Any] | None = None,
        closed_end: tuple[float, float] | None = None,
    ) -> None:
        self.poly = poly
        self.closed_end = closed_end
        self.waves = tuple(waves)
        self.unit = unit
        knots = poly.x[1:-1] if breakpoints is None else breakpoints
        self.breakpoints = np.unique(np.asarray(knots, dtype=float))
        self.breakpoints.flags.writeable = False
        self.mapping = mapping

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        """``f(t)`` [unit], the shape of ``t``."""
        t = np.asarray(t, dtype=float)
        out = self.poly(t)
        for w in self.waves:
            out = out + w(t)
        if self.closed_end is not None:
            out = np.where(t == self.closed_end[0], self.closed_end[1], out)
        return out

    def least(self) -> float:
        """The least value of ``f`` over all t [unit]: exact on polynomial pieces (their ends and
        the roots of their slope); with waves (half-sines), also sampled 200 times a period."""
        p = self.poly
        t = np.concatenate([p.x[np.isfinite(p.x)], self.breakpoints])
        slope_roots = p.derivative().roots(extrapolate=False)
        t = np.concatenate([t, slope_roots[np.isfinite(slope_roots)]])
        for w in self.waves:
            n = max(2, int(200 * (w.e - w.s) * w.w / (2 * np.pi)) + 2)
            t = np.concatenate([t, np.linspace(w.s, w.e, n, endpoint=False)])
        t = np.concatenate([t, np.nextafter(t, -np.inf), np.nextafter(t, np.inf)])
        return float(np.min(self(t), initial=np.inf))

    def __repr__(self) -> str:
        what = (self.mapping or {}).get("shape") or next(
            (k for k in FORMS if k in (self.mapping or {})), "derived"
        )
        return f"TimeFunction({what}, unit={self.unit!r}, {len(self.breakpoints)} breakpoints)"

    @property
    def piecewise_linear(self) -> bool:
        return not self.waves and bool(np.all(self.poly.c[:-2] == 0.0))

    def antiderivative(self, t0: float = 0.0, unit: str = "") -> TimeFunction:
        """``F(t) = integral of f from t0 to t``, exact (in ``unit``, e.g. m/s for an
        acceleration in m/s^2; default: this unit times s)."""
        poly = self.poly.antiderivative()
        c = poly.c.copy()
        starts = poly.x[:-1]
        waves = []
        for w in self.waves:
            # integral of the wave from s: a wave (-b/w, a/w) plus b/w inside and its whole
            # integral after e; s and e are knots, so the constants go piece by piece
            c[-1, (starts >= w.s) & (starts < w.e)] += w.b / w.w
            c[-1, starts >= w.e] += w.integral
            waves.append(Wave(w.s, w.e, -w.b / w.w, w.a / w.w, w.w))
        out = TimeFunction(
            type(poly)(c, poly.x),
            waves,
            unit=unit or _times(self.unit, "s"),
            breakpoints=self.breakpoints,
        )
        out.poly.c[-1] -= out(t0)  # the same constant off every piece: F(t0) = 0
        return out

    def derivative(self, unit: str = "") -> TimeFunction:
        """``f'(t)`` between breakpoints (a jump of ``f`` adds no impulse), in ``unit``
        (default: this unit per s)."""
        waves = [Wave(w.s, w.e, w.b * w.w, -w.a * w.w, w.w) for w in self.waves]
        return TimeFunction(
            self.poly.derivative(),
            waves,
            unit=unit or _times(self.unit, "1/s"),
            breakpoints=self.breakpoints,
        )

    def linear_pieces(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pieces of a piecewise-linear ``f`` on [t0, t1]: ``edges`` [s] (m + 1,), and the
        value (right limit) at the start of each piece and its slope [unit/s] (m,), so that
        ``f(t) = value[i] + slope[i] (t - edges[i])`` for ``edges[i] <= t < edges[i + 1]``."""
        if not self.piecewise_linear:
            raise ValueError("linear_pieces needs a piecewise-linear time function")
        inner = self.breakpoints[(self.breakpoints > t0) & (self.breakpoints < t1)]
        edges = np.concatenate([[t0], inner, [t1]])
        # the polynomial is right-continuous: the value at each piece's start is its right limit
        return edges, self.poly(edges[:-1]), self.derivative()(edges[:-1])

    def to_mapping(self) -> dict[str, Any]:
        """The model-file form of this function (SI values with their units)."""
        if self.mapping is None:
            raise NetsimError("a derived time function (an integral) has no model-file form")
        return dict(self.mapping)


class PulseFunction(TimeFunction):
    """A measured pulse as a time function: the processed acceleration ``a(t)`` [m/s^2].

    ``pulse``: the :class:`~netsim.pulse.Pulse` as read; ``a``: the filtered samples [m/s^2];
    ``v0`` [m/s]: the impact speed given, else the file header's, else None (estimated by
    :attr:`analysis`).  The acceleration is linear between samples, so integrated exactly its
    velocity equals ``netsim pulse``'s ``v`` at every sample (both are the trapezoidal rule).
    """

    def __init__(
        self, pulse: Any, a: np.ndarray, v0: float | None, v0_source: str, mapping: dict
    ) -> None:
        t = np.asarray(pulse.t, dtype=float)
        poly = _table_poly(t, a, "linear", "zero")
        super().__init__(
            poly,
            unit=ACCELERATION,
            breakpoints=t,
            mapping=mapping,
            closed_end=(float(t[-1]), float(a[-1])),
        )
        self.pulse, self.a, self.v0, self.v0_source = pulse, a, v0, v0_source

    @functools.cached_property
    def analysis(self) -> Any:
        """``netsim pulse``'s :class:`~netsim.pulse.Analysis` of this pulse (t, a, v, x and the
        key figures), computed once."""
        from netsim.pulse import analyse

        return analyse(self.pulse.t, self.a, self.v0, v0_source=self.v0_source)

    def velocity(self) -> TimeFunction:
        """The vehicle's velocity [m/s] of ``netsim pulse``: ``v0`` up to contact (t = 0), its
        processed ``v`` at every sample from t = 0 on, linear between, held after the record."""
        res = self.analysis
        after = res.t >= 0
        t, v = res.t[after], res.v[after]
        if t[0] > 0:  # netsim pulse starts its integral exactly at t = 0, at v0
            t, v = np.concatenate([[0.0], t]), np.concatenate([[res.v0], v])
        return TimeFunction(_table_poly(t, v, "linear", "hold"), unit="m/s", breakpoints=t)

    def crush(self) -> TimeFunction:
        """The crush [m] of ``netsim pulse``: the exact integral of :meth:`velocity` from t = 0,
        which is the trapezoidal rule ``netsim pulse`` uses, so it equals its ``x`` at every
        sample (to round-off)."""
        return self.velocity().antiderivative(0.0, unit="m")


# -- building the forms -------------------------------------------------------------------------
def _piecewise(knots: Sequence[float], c: np.ndarray, before: float, after: float) -> PPoly:
    """A PPoly with the pieces ``c`` (PPoly layout, (k, n)) on ``knots`` (n + 1,), constant
    ``before`` the first knot and ``after`` the last: a piece of width PAD on each side, whose
    polynomial PPoly extrapolates."""
    x = np.asarray(knots, dtype=float)
    c = np.atleast_2d(np.asarray(c, dtype=float))
    full = np.zeros((c.shape[0], c.shape[1] + 2))
    full[:, 1:-1] = c
    full[-1, 0], full[-1, -1] = before, after
    from scipy.interpolate import PPoly  # imported on first use: it costs a cold start 0.3 s

    return PPoly(full, np.concatenate([[x[0] - PAD], x, [x[-1] + PAD]]))


def _table_poly(t: np.ndarray, v: np.ndarray, interpolation: str, after: str) -> PPoly:
    last = float(v[-1]) if after == "hold" else 0.0
    if interpolation == "pchip":
        from scipy.interpolate import PchipInterpolator

        p = PchipInterpolator(t, v)
        return _piecewise(p.x, p.c, float(v[0]), last)
    slopes = np.diff(v) / np.diff(t)
    return _piecewise(t, np.vstack([slopes, v[:-1]]), float(v[0]), last)


def _si(value: Any, unit: str, *path: Any) -> float:
    """A Python argument (SI number or quantity string) in ``unit``; errors name ``path``."""
    try:
        return to_si(value, unit)
    except NetsimError as exc:
        raise TimeFunctionError(exc.message, path) from None


def shape(
    name: str,
    amplitude: float | str,
    duration: float | str | None = None,
    start: float | str = 0.0,
    unit: str = "",
) -> TimeFunction:
    """The shape ``name`` (one of :data:`SHAPES`) of ``amplitude`` [unit] and ``duration`` [s]
    from ``start`` [s]; numbers are SI, strings quantities (see the module docstring)."""
    if name not in SHAPES:
        raise TimeFunctionError(_unknown("shape", name, SHAPES), ("shape",))
    A, s = _si(amplitude, unit, "amplitude"), _si(start, "s", "start")
    if name == "step":
        if duration is not None:
            raise TimeFunctionError(
                "a step takes no duration: it is the amplitude from start on (remove duration, "
                "or use square for a pulse of finite length)",
                ("duration",),
            )
        D = 0.0
    elif duration is None:
        raise TimeFunctionError(
            f"missing 'duration' (the length of the {name}, e.g. duration: 80 ms)", ("duration",)
        )
    else:
        D = _si(duration, "s", "duration")
    for key, val in (("amplitude", A), ("start", s), ("duration", D)):
        if not math.isfinite(val):
            raise TimeFunctionError(f"{key} must be finite, got {val:g}", (key,))
    if name != "step" and not D > 0:
        raise TimeFunctionError(f"duration must be > 0 s, got {D:g} s", ("duration",))
    e = s + D
    waves: tuple[Wave, ...] = ()
    end = None
    if name == "half-sine":
        poly = _piecewise([s, e], [[0.0]], 0.0, 0.0)
        waves = (Wave(s, e, 0.0, A, math.pi / D),)
    elif name == "haversine":  # A sin^2(pi tau / D) = A/2 - A/2 cos(2 pi tau / D)
        poly = _piecewise([s, e], [[A / 2]], 0.0, 0.0)
        waves = (Wave(s, e, -A / 2, 0.0, 2 * math.pi / D),)
    elif name == "triangle":
        poly = _piecewise([s, s + D / 2, e], [[2 * A / D, -2 * A / D], [0.0, A]], 0.0, 0.0)
    elif name == "square":
        poly = _piecewise([s, e], [[A]], 0.0, 0.0)
        end = (e, A)
    elif name == "step":
        poly = _piecewise([s], np.zeros((1, 0)), 0.0, A)
    else:  # ramp
        poly = _piecewise([s, e], [[A / D], [0.0]], 0.0, A)
    mapping: dict[str, Any] = {"shape": name, "amplitude": _text(A, unit), "start": _text(s, "s")}
    if name != "step":
        mapping["duration"] = _text(D, "s")
    return TimeFunction(poly, waves, unit=unit, mapping=mapping, closed_end=end)


def table(
    t: Sequence[float | str],
    value: Sequence[float | str],
    interpolation: str = "linear",
    after: str = "hold",
    unit: str = "",
) -> TimeFunction:
    """A table of times ``t`` [s] (strictly increasing) and values [unit] (SI numbers or
    quantity strings), interpolated and extended as the module docstring says."""
    ts = np.array([_si(x, "s", "t", i) for i, x in enumerate(t)], dtype=float)
    vs = np.array([_si(x, unit, "value", i) for i, x in enumerate(value)], dtype=float)
    return _table(ts, vs, interpolation, after, unit, lambda key, i: ((key, i), ""))


def _table(
    t: np.ndarray,
    v: np.ndarray,
    interpolation: str,
    after: str,
    unit: str,
    locate: Callable[[str, int], tuple[tuple, str]],
    mapping: dict[str, Any] | None = None,
) -> TimeFunction:
    """The checked table; ``locate(key, i)`` gives the key path and message prefix of point
    ``i`` of column ``key`` ("t" or "value")."""
    for key, allowed, given in (
        ("interpolation", INTERPOLATIONS, interpolation),
        ("after", AFTER, after),
    ):
        if given not in allowed:
            raise TimeFunctionError(_unknown(key, given, allowed), (key,))
    if len(t) != len(v):
        path, prefix = locate("value", min(len(t), len(v)))
        raise TimeFunctionError(
            f"{prefix}{len(t)} time(s) but {len(v)} value(s): give one value per time",
            _list(path),
        )
    if len(t) < MIN_POINTS:
        path, prefix = locate("t", 0)
        raise TimeFunctionError(
            f"{prefix}a table needs at least {MIN_POINTS} points, got {len(t)}", _list(path)
        )
    for key, row, u in (("t", t, "s"), ("value", v, unit)):
        bad = np.flatnonzero(~np.isfinite(row))
        if len(bad):
            path, prefix = locate(key, int(bad[0]))
            raise TimeFunctionError(
                f"{prefix}{key} {row[bad[0]]} {u} is not finite: every entry of a table must be "
                "a finite number",
                path,
            )
    steps = np.flatnonzero(np.diff(t) <= 0)
    if len(steps):
        i = int(steps[0]) + 1
        path, prefix = locate("t", i)
        raise TimeFunctionError(
            f"{prefix}times must be strictly increasing: point {i} has {t[i]:g} s after "
            f"{t[i - 1]:g} s (sort the points, or drop the repeated one)",
            path,
        )
    if mapping is None:
        mapping = {
            "table": {"t": [_text(x, "s") for x in t], "value": [_text(x, unit) for x in v]},
            "interpolation": interpolation,
            "after": after,
        }
    return TimeFunction(
        _table_poly(t, v, interpolation, after),
        unit=unit,
        breakpoints=t,
        mapping=mapping,
        closed_end=(float(t[-1]), float(v[-1])) if after == "zero" else None,
    )


def from_file(
    file: str,
    t: str,
    value: str,
    t_unit: str,
    unit: str,
    *,
    expected: str,
    interpolation: str = "linear",
    after: str = "hold",
    folder: str | Path | None = None,
    given_keys: set | None = None,
) -> TimeFunction:
    """A table from the columns ``t`` (in ``t_unit``, e.g. ms) and ``value`` (in ``unit``,
    e.g. g) of the CSV ``file`` (relative to ``folder``; None: the working directory), as a
    function in the SI unit ``expected`` (e.g. m/s^2), which ``unit`` must measure.
    ``given_keys``: the keys the user wrote (a missing column is blamed on its key)."""
    factors = []
    for key, given, goal in (("t_unit", t_unit, "s"), ("unit", unit, expected)):
        try:
            factors.append(1.0 if not goal and not given else unit_factor(given, goal))
        except NetsimError as exc:
            raise TimeFunctionError(exc.message, (key,)) from None
    keys = set(given_keys) if given_keys is not None else {"t", "value"}
    cols = read_columns(
        file,
        folder,
        {"t": t, "value": value},
        keys,
        what="time function CSV",
        example="t,value",
        error=TimeFunctionError,
    )
    mapping = {
        "file": os.path.abspath(resolve(file.strip(), folder)),
        "t": t,
        "value": value,
        "t_unit": t_unit,
        "unit": unit,
        "interpolation": interpolation,
        "after": after,
    }
    return _table(
        cols.rows[0] * factors[0],
        cols.rows[1] * factors[1],
        interpolation,
        after,
        expected,
        lambda key, i: cols.locate(i),
        mapping,
    )


def from_pulse(
    path: str,
    cfc: int | None = None,
    v0: float | str | None = None,
    *,
    standard: str = "J211",
    curve: int | None = None,
    channel: str | None = None,
    time_col: str | None = None,
    accel_col: str | None = None,
    time_unit: str | None = None,
    accel_unit: str | None = None,
    folder: str | Path | None = None,
) -> PulseFunction:
    """A measured pulse read (:func:`netsim.pulse.read_pulse`, options as ``netsim pulse``'s)
    and filtered to channel class ``cfc`` (None: unfiltered); ``v0`` [m/s] the impact speed
    (default: the file's, else estimated).  Read once per version of the file."""
    from netsim.pulse.filters import CLASSES, FACTORS

    if not isinstance(path, str) or not path.strip():
        raise TimeFunctionError(f"pulse must be the path of a pulse file, got {shorten(path)}")
    if cfc is not None and (isinstance(cfc, bool) or cfc not in CLASSES):
        raise TimeFunctionError(
            f"cfc {shorten(cfc)} is not a channel class of SAE J211 / ISO 6487: choose "
            f"{', '.join(map(str, CLASSES))}",
            ("cfc",),
        )
    if standard not in FACTORS:
        raise TimeFunctionError(_unknown("standard", standard, tuple(FACTORS)), ("standard",))
    speed = None
    if v0 is not None:
        speed = _si(v0, "m/s", "v0")
        if not (math.isfinite(speed) and speed > 0):
            raise TimeFunctionError(f"v0 must be > 0 m/s, got {speed:g} m/s", ("v0",))
    p = resolve(path.strip(), folder)
    if not p.exists():
        hint = "" if Path(path).is_absolute() else " (a relative path starts at the model's folder)"
        raise TimeFunctionError(f"no such file or folder '{p}'{hint}", ("pulse",))
    options = (
        ("curve", curve),
        ("channel", channel),
        ("time_col", time_col),
        ("accel_col", accel_col),
        ("time_unit", time_unit),
        ("accel_unit", accel_unit),
    )
    return _read_pulse(os.path.abspath(p), _versions(p), cfc, standard, speed, options)


def _versions(p: Path) -> tuple:
    """(name, modification time, size) of the file and its siblings of the same stem (an EV5
    header and its curve files), so that a changed file is read again."""
    files = [p] if p.is_dir() else sorted(p.parent.glob(f"{p.stem}.*"))
    out = []
    for f in files:
        try:
            st = os.stat(f)
        except OSError:
            continue
        out.append((f.name, st.st_mtime_ns, st.st_size))
    return tuple(out)


@functools.lru_cache(maxsize=16)
def _read_pulse(
    src: str, versions: tuple, cfc: int | None, standard: str, v0: float | None, options: tuple
) -> PulseFunction:
    from netsim.pulse import cfc_filter, read_pulse

    try:
        pulse = read_pulse(src, **dict(options))
    except NetsimError as exc:
        raise TimeFunctionError(str(exc), ("pulse",)) from None
    a = pulse.a
    if cfc is not None:
        try:
            a = cfc_filter(a, pulse.dt, cfc, standard)
        except NetsimError as exc:
            raise TimeFunctionError(f"{src}: {exc.message}", ("cfc",)) from None
    a.flags.writeable = False
    source = "given" if v0 is not None else ("file header" if pulse.v0 else "")
    speed = v0 if v0 is not None else (pulse.v0 or None)
    mapping: dict[str, Any] = {"pulse": src, "standard": standard}
    if cfc is not None:
        mapping["cfc"] = cfc
    if v0 is not None:
        mapping["v0"] = _text(v0, "m/s")
    mapping.update({k: v for k, v in options if v is not None})
    return PulseFunction(pulse, a, speed, source, mapping)


# -- reading a model file's value ---------------------------------------------------------------
def read_function(
    value: Any,
    unit: str,
    folder: str | Path | None = None,
    convert: Convert = to_si,
    what: str = "",
) -> float | Callable:
    """A ``kind="function"`` parameter's value in the SI ``unit``: a constant (a number, SI, or
    a quantity string), a :class:`TimeFunction` (from one of the mappings, or given), or a
    plain callable of t [s] (Python only; its unit cannot be checked).

    ``folder``: where relative files start (None: the working directory); ``convert`` reads one
    quantity (the model file's resolves parameter names); ``what`` names the parameter in
    messages.  Raises :class:`TimeFunctionError` with the key path inside the mapping.
    """
    if isinstance(value, np.generic):  # an entry of a numpy array: its Python value
        value = value.item()
    if isinstance(value, TimeFunction):
        if not same_dimension(value.unit, unit):
            raise TimeFunctionError(
                f"the time function gives {value.unit or 'no unit'}, but {what or 'this'} is in "
                f"{unit or 'no unit'}"
            )
        return value
    if callable(value):
        return value
    if isinstance(value, Mapping):
        return _from_mapping(value, unit, folder, convert)
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        got = str(value).lower() if isinstance(value, bool) else shorten(value)
        raise TimeFunctionError(
            f"expected a number in {unit or 'no unit'}, a quantity such as '10 {unit}', or a "
            f"time function {{shape: ...}}, {{table: ...}}, {{file: ...}} or {{pulse: ...}}, got "
            f"{got}"
        )
    try:
        return float(convert(value, unit))
    except NetsimError as exc:
        raise TimeFunctionError(exc.message) from None


def _from_mapping(
    value: Mapping, unit: str, folder: str | Path | None, convert: Convert
) -> TimeFunction:
    forms = [k for k in FORMS if k in value]
    every = sorted({k for keys in KEYS.values() for k in keys})
    if not forms:
        unknown = [k for k in value if k not in every]
        close = difflib.get_close_matches(str(unknown[0]), every, n=1) if unknown else []
        hint = f"unknown key '{unknown[0]}' (did you mean '{close[0]}'?): " if close else ""
        raise TimeFunctionError(
            f"{hint}a time function is {{shape: ...}}, {{table: {{t: [...], value: [...]}}}}, "
            f"{{file: PATH, ...}} or {{pulse: PATH, ...}}; got the keys "
            f"{', '.join(map(str, value)) or 'none'}",
            (unknown[0],) if unknown else (),
        )
    if len(forms) > 1:
        raise TimeFunctionError(
            f"a time function has one of {', '.join(FORMS)}, not both '{forms[0]}' and "
            f"'{forms[1]}'; remove one",
            (forms[1],),
        )
    form = forms[0]
    for key in value:
        if key not in KEYS[form]:
            owner = next((f for f in FORMS if key in KEYS[f]), None)
            if owner is None:
                raise TimeFunctionError(_unknown_key(key, list(KEYS[form])), (key,))
            raise TimeFunctionError(
                f"'{key}' belongs to a {owner} time function, not to a {form} one (keys of a "
                f"{form}: {', '.join(KEYS[form])})",
                (key,),
            )

    def quantity(key: Any, target: str, *path: Any) -> float:
        return _quantity(_at(value, key, *path), target, (key, *path), convert)

    def word(key: str, default: str | None, allowed: Sequence[str] | None = None) -> str:
        given = value.get(key, default)
        if given is None:
            raise TimeFunctionError(f"missing '{key}' ({_MEANING.get(key, key)})", (key,))
        if not isinstance(given, str) or not given.strip():
            raise TimeFunctionError(f"{key} must be a name, got {shorten(given)}", (key,))
        if allowed is not None and given.strip() not in allowed:
            raise TimeFunctionError(_unknown(key, given, allowed), (key,))
        return given.strip()

    if form == "shape":
        name = value["shape"]
        if not isinstance(name, str) or name.strip() not in SHAPES:
            raise TimeFunctionError(_unknown("shape", name, SHAPES), ("shape",))
        if "amplitude" not in value:
            raise TimeFunctionError(
                f"missing 'amplitude' (the peak of the {name.strip()}, in {unit or 'no unit'})",
                ("amplitude",),
            )
        return shape(
            name.strip(),
            quantity("amplitude", unit),
            quantity("duration", "s") if "duration" in value else None,
            quantity("start", "s") if "start" in value else 0.0,
            unit,
        )
    interpolation = word("interpolation", "linear", INTERPOLATIONS)
    after = word("after", "hold", AFTER)
    if form == "table":
        rows = value["table"]
        if not isinstance(rows, Mapping):
            raise TimeFunctionError(
                "table is a mapping of two lists, e.g. table: {t: [0 ms, 10 ms], value: [0 "
                f"{unit}, 1 {unit}]}}, got {shorten(rows)}",
                ("table",),
            )
        for key in rows:
            if key not in TABLE_COLUMNS:
                raise TimeFunctionError(_unknown_key(key, list(TABLE_COLUMNS)), ("table", key))
        lists = []
        for key, target in (("t", "s"), ("value", unit)):
            items = rows.get(key)
            if items is None:
                raise TimeFunctionError(
                    f"missing '{key}' (a table gives t: and value: lists, e.g. t: [0 ms, 10 ms])",
                    ("table", key),
                )
            if isinstance(items, str | bytes) or not isinstance(items, Sequence | np.ndarray):
                raise TimeFunctionError(
                    f"{key} must be a list of quantities in {target or 'no unit'}, got "
                    f"{shorten(items)}",
                    ("table", key),
                )
            lists.append(np.array([quantity("table", target, key, i) for i in range(len(items))]))
        return _table(
            lists[0], lists[1], interpolation, after, unit, lambda k, i: (("table", k, i), "")
        )
    if form == "file":
        names = {k: word(k, None) for k in ("t", "value", "t_unit", "unit")}
        return from_file(
            value["file"],
            names["t"],
            names["value"],
            names["t_unit"],
            names["unit"],
            expected=unit,
            interpolation=interpolation,
            after=after,
            folder=folder,
            given_keys=set(value),
        )
    if not same_dimension(ACCELERATION, unit):
        raise TimeFunctionError(
            f"a pulse is a measured acceleration [{ACCELERATION}], but this value is in "
            f"{unit or 'no unit'}; give a table or a file of the right unit",
            ("pulse",),
        )
    options: dict[str, Any] = {}
    for key in ("channel", "time_col", "accel_col", "time_unit", "accel_unit"):
        if key in value:
            options[key] = word(key, None)
    for key in ("curve", "cfc"):
        if key in value:
            n = value[key]
            if isinstance(n, bool) or not isinstance(n, int):
                raise TimeFunctionError(f"{key} must be a whole number, got {shorten(n)}", (key,))
            options[key] = n
    return from_pulse(
        value["pulse"],
        v0=quantity("v0", "m/s") if "v0" in value else None,
        standard=word("standard", "J211"),
        folder=folder,
        **options,
    )


def _list(path: tuple) -> tuple:
    """The key path of the list a point's path ``(..., "t", 2)`` is in."""
    return path[:-1] if path and isinstance(path[-1], int) else path


def _at(value: Mapping, key: Any, *path: Any) -> Any:
    out = value[key]
    for p in path:
        out = out[p]
    return out


def _quantity(item: Any, unit: str, path: tuple, convert: Convert) -> float:
    """One number of a time function in ``unit``: it must carry a unit (unless ``unit`` is
    dimensionless) or name a parameter."""
    if isinstance(item, np.generic):
        item = item.item()
    if unit and not isinstance(item, bool) and _bare_number(item):
        example = "g" if same_dimension(unit, ACCELERATION) else ("ms" if unit == "s" else unit)
        raise TimeFunctionError(
            f"{shorten(item)} has no unit: every number of a time function carries its unit "
            f"(write e.g. '{item} {example}')",
            path,
        )
    try:
        return float(convert(item, unit))
    except NetsimError as exc:
        raise TimeFunctionError(exc.message, path) from None
    except (TypeError, ValueError):
        raise TimeFunctionError(
            f"expected a quantity in {unit or 'no unit'} such as '1 {unit}', got {shorten(item)}",
            path,
        ) from None


def _bare_number(item: Any) -> bool:
    if isinstance(item, int | float):
        return True
    if not isinstance(item, str):
        return False
    try:
        return not split_quantity(item)[1]
    except NetsimError:
        return False


# -- helpers ----------------------------------------------------------------------------------
def polynomial_degree(fn: Any) -> int | None:
    """The degree in t of ``fn`` between its breakpoints when it is a polynomial there: a
    :class:`TimeFunction` without waves (tables, files, pulses, ``triangle``, ``square``,
    ``step``, ``ramp``; 3 for a pchip table), a numpy ``Polynomial``, 0 for a number; None
    otherwise (a half-sine or haversine, a plain callable, whose form is not known)."""
    if isinstance(fn, int | float) and not isinstance(fn, bool):
        return 0
    if isinstance(fn, np.polynomial.Polynomial):
        return int(fn.degree())
    if isinstance(fn, TimeFunction) and not fn.waves:
        used = np.flatnonzero(np.any(fn.poly.c != 0.0, axis=1))
        return int(fn.poly.c.shape[0] - 1 - used[0]) if len(used) else 0
    return None


def describe(fn: Any) -> str:
    """What ``fn`` is, as a model file names it: its shape (``half-sine``) or form (``table``,
    ``file``, ``pulse``), else ``constant``, ``time function`` (a derived one) or ``Python
    callable``."""
    if isinstance(fn, TimeFunction):
        mapping = fn.mapping or {}
        return mapping.get("shape") or next((k for k in FORMS if k in mapping), "time function")
    if isinstance(fn, np.polynomial.Polynomial) or not callable(fn):
        return "constant"
    return "Python callable"


def same_dimension(a: str, b: str) -> bool:
    """Whether SI unit texts ``a`` and ``b`` measure the same quantity ("" is dimensionless)."""
    if not a or not b:
        return a == b
    try:
        unit_factor(a, b)
    except NetsimError:
        return False
    return True


def _times(unit: str, factor: str) -> str:
    if not unit:
        return "s" if factor == "s" else "1/s"
    return f"({unit})*{factor}" if factor == "s" else f"({unit})/s"


def _text(value: float, unit: str) -> str:
    """A quantity string that reads back to exactly ``value`` [unit]."""
    return f"{float(value)!r} {unit}" if unit else repr(float(value))


def _unknown(key: str, given: Any, allowed: Sequence[str]) -> str:
    norm = str(given).strip().lower().replace("_", "-").replace(" ", "-")
    close = difflib.get_close_matches(norm, list(allowed), n=1, cutoff=0.5)
    hint = f"did you mean '{close[0]}'? " if close else ""
    return f"unknown {key} {shorten(given)} ({hint}choose from {', '.join(allowed)})"


def _unknown_key(key: Any, allowed: Sequence[str]) -> str:
    close = difflib.get_close_matches(str(key), list(allowed), n=1)
    hint = f"did you mean '{close[0]}'? " if close else ""
    return f"unknown key '{key}' in a time function ({hint}allowed: {', '.join(allowed)})"


#: The JSON Schema of a ``kind="function"`` value in a model file (``netsim schema``).
_TIME_UNIT = {"type": "string", "description": "a time with its unit, e.g. '80 ms'"}
_QUANTITY = {"type": "string", "description": "a quantity with its unit, e.g. '-20 g' or '5 kN'"}
JSON_SCHEMA: dict[str, Any] = {
    "description": "a constant or a function of time t [s], every number inside a time "
    "function with its unit",
    "oneOf": [
        {"title": "constant (SI)", "type": "number"},
        {"title": "constant quantity or parameter name", "type": "string"},
        {
            "title": "shape",
            "type": "object",
            "properties": {
                "shape": {"enum": list(SHAPES)},
                "amplitude": _QUANTITY,
                "duration": {**_TIME_UNIT, "description": "length, > 0 (not for a step)"},
                "start": {**_TIME_UNIT, "default": "0 s"},
            },
            "required": ["shape", "amplitude"],
            "additionalProperties": False,
        },
        {
            "title": "table",
            "type": "object",
            "properties": {
                "table": {
                    "type": "object",
                    "properties": {
                        "t": {
                            "type": "array",
                            "minItems": MIN_POINTS,
                            "items": _TIME_UNIT,
                            "description": "times, strictly increasing",
                        },
                        "value": {"type": "array", "minItems": MIN_POINTS, "items": _QUANTITY},
                    },
                    "required": list(TABLE_COLUMNS),
                    "additionalProperties": False,
                },
                "interpolation": {"enum": list(INTERPOLATIONS), "default": "linear"},
                "after": {"enum": list(AFTER), "default": "hold"},
            },
            "required": ["table"],
            "additionalProperties": False,
        },
        {
            "title": "table from a CSV file",
            "type": "object",
            "properties": {
                "file": {"type": "string", "description": "CSV, relative to the model's folder"},
                "t": {"type": "string", "description": "column of the times"},
                "value": {"type": "string", "description": "column of the values"},
                "t_unit": {"type": "string", "description": "unit of the times, e.g. ms"},
                "unit": {"type": "string", "description": "unit of the values, e.g. g or kN"},
                "interpolation": {"enum": list(INTERPOLATIONS), "default": "linear"},
                "after": {"enum": list(AFTER), "default": "hold"},
            },
            "required": ["file", "t", "value", "t_unit", "unit"],
            "additionalProperties": False,
        },
        {
            "title": "measured pulse (an acceleration)",
            "type": "object",
            "properties": {
                "pulse": {
                    "type": "string",
                    "description": "CSV, NHTSA .EV5 or ISO-MME, relative to the model's folder",
                },
                "cfc": {"enum": [60, 180, 600, 1000], "description": "filter class (none: raw)"},
                "standard": {"enum": ["J211", "ISO6487"], "default": "J211"},
                "v0": {"type": "string", "description": "impact speed, e.g. '15.858 m/s'"},
                "curve": {"type": "integer", "description": "EV5 curve number"},
                "channel": {"type": "string", "description": "ISO-MME channel"},
                "time_col": {"type": "string"},
                "accel_col": {"type": "string"},
                "time_unit": {"enum": ["s", "ms"]},
                "accel_unit": {"type": "string"},
            },
            "required": ["pulse"],
            "additionalProperties": False,
        },
    ],
}
