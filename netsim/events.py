"""Events of a run: their identities, and locating their crossings on a finished run.

Built-in events have typed identities, named in results as ``crush_peak:TARGET`` and
``rebound:NODE``:

* :class:`CrushPeak`: a maximum of a crush, where the target's velocity (a node: its position is
  its crush) or deflection rate (a two-node element: its deflection) falls through zero;
* :class:`Rebound`: where a mass's acceleration rises through zero (its velocity is at a
  minimum: after the maximum crush, the separation velocity of the paper's section 3).

Crossings are located on samples of a function along the run (a sign only counts once |g|
exceeds a noise floor, ``NOISE`` times its largest value, so a function hovering at round-off,
like the acceleration of a mass the crash has not reached yet, makes no crossings) and refined
in every bracket at once by the Illinois variant of regula falsi, down to ``XTOL`` of the run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

NOISE = 1e-9
XTOL = 1e-15
FTOL = 1e-14  # illinois: |f| at which a trial point is the root, relative to the bracket's
TIE = 1e-9  # peaks within this fraction of the crush scale are equal: the first one counts


@dataclass(frozen=True)
class CrushPeak:
    """Maxima of the crush of ``target`` (a node's position, an element's deflection) [m]."""

    target: str
    direction = -1.0

    @property
    def name(self) -> str:
        return f"crush_peak:{self.target}"


@dataclass(frozen=True)
class Rebound:
    """Minima of the velocity of mass ``node`` (its acceleration rises through zero)."""

    node: str
    direction = 1.0

    @property
    def name(self) -> str:
        return f"rebound:{self.node}"


@dataclass
class CrushHistory:
    """What a run found of one crush: every peak, and the crush at the run's two ends.

    ``peak_times`` [s], ``peak_values`` [m]; ``start`` and ``end``: (time [s], crush [m]).
    """

    target: str
    peak_times: np.ndarray
    peak_values: np.ndarray
    start: tuple[float, float]
    end: tuple[float, float]

    def largest(self) -> tuple[float, float, bool]:
        """(largest crush [m], its time [s], True when it is the run's end, still rising).

        The largest of the peaks and the two ends; peaks equal to ``TIE`` of the crush scale
        (an undamped oscillation repeats its peak) count as one, the first.
        """
        # on Python floats: a handful of values, asked of every mass (numpy's calls cost ten
        # times the arithmetic); the same operations, so the same result
        values = [self.start[1], *np.asarray(self.peak_values).tolist(), self.end[1]]
        scale = max(max(map(abs, values)), 1e-300)
        threshold = max(values) - TIE * scale
        k = next((i for i, v in enumerate(values) if v >= threshold), None)
        if k is None or any(v != v for v in values):  # nan, inf - inf: numpy's answer, as ever
            return self._largest_numpy()
        time = self.start[0] if k == 0 else self.end[0] if k == len(values) - 1 else None
        if time is None:
            time = self.peak_times[k - 1]
        return float(values[k]), float(time), k == len(values) - 1 and k > 0

    def _largest_numpy(self) -> tuple[float, float, bool]:
        values = np.concatenate([[self.start[1]], self.peak_values, [self.end[1]]])
        times = np.concatenate([[self.start[0]], self.peak_times, [self.end[0]]])
        scale = max(float(np.max(np.abs(values))), 1e-300)
        best = float(np.max(values))
        k = int(np.flatnonzero(values >= best - TIE * scale)[0])
        return float(values[k]), float(times[k]), k == len(values) - 1 and k > 0

    def first_peak(self) -> tuple[float, float]:
        """(crush [m], time [s]) of the first peak; (nan, nan) when the crush never peaks."""
        if len(self.peak_times) == 0:
            return float("nan"), float("nan")
        return float(self.peak_values[0]), float(self.peak_times[0])


def brackets(vals: np.ndarray, direction: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices (i, j) of consecutive significant samples between which ``vals`` changes sign
    in ``direction`` (+1 rising, -1 falling, 0 both)."""
    vals = np.asarray(vals, dtype=float)
    positive = vals > 0  # a significant sample is not zero
    # between two significant samples of opposite signs the raw sign changes at least once:
    # the brackets are the pairs of consecutive significant samples around the raw changes
    raw = np.flatnonzero(positive[1:] != positive[:-1])
    if len(raw) == 0:
        return raw, raw
    floor = NOISE * max(float(vals.max()), -float(vals.min()), 1e-300)
    if np.all(np.abs(vals[raw]) > floor) and np.all(np.abs(vals[raw + 1]) > floor):
        i, j = raw, raw + 1  # neighbours, both significant (a smooth function: all of them)
    else:
        sig = np.flatnonzero(np.abs(vals) > floor)
        k = np.unique(np.searchsorted(sig, raw, side="right"))  # sig[k - 1] <= raw < sig[k]
        k = k[(k > 0) & (k < len(sig))]
        i, j = sig[k - 1], sig[k]
        opposite = positive[i] != positive[j]
        i, j = i[opposite], j[opposite]
    if direction:
        along = positive[j] == (direction > 0)
        i, j = i[along], j[along]
    return i, j


def illinois(
    f: Callable[..., np.ndarray],
    a: np.ndarray,
    b: np.ndarray,
    fa: np.ndarray,
    fb: np.ndarray,
    xtol: float = XTOL,
    max_iter: int = 200,
    subset: bool = False,
    noise: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Roots of f in every bracket [a_k, b_k] at once (f(a) f(b) < 0), vectorised.

    ``f`` takes the array of trial points, one per bracket; with ``subset``, ``f(c, k)`` takes
    trial points ``c`` for the brackets ``k`` still open only (so that brackets that have
    converged cost nothing more).  ``noise``: per bracket, the |f| that round-off alone can
    give (a trial point that small is the root: closer, f has no sign left to follow).
    Illinois regula falsi converges superlinearly and never
    leaves its bracket; a bisection step every few iterations bounds the worst case.
    """
    a, b = np.array(a, dtype=float), np.array(b, dtype=float)
    fa, fb = np.array(fa, dtype=float), np.array(fb, dtype=float)
    tol = xtol * np.maximum(np.abs(b), b - a) + 1e-300
    # a trial value this small puts the root within ~1e-14 of the bracket of it (f is about
    # linear there): further steps only stall on round-off
    small = np.maximum(FTOL * np.maximum(np.abs(fa), np.abs(fb)), noise)
    side = np.zeros(len(a), dtype=np.int8)
    for it in range(max_iter):
        k = np.flatnonzero((b - a) > tol)
        if not len(k):
            break
        ak, bk, fak, fbk = a[k], b[k], fa[k], fb[k]
        with np.errstate(invalid="ignore", divide="ignore"):
            c = (ak * fbk - bk * fak) / (fbk - fak)
        bad = ~np.isfinite(c) | (c <= ak) | (c >= bk) | (it % 8 == 7)
        c = np.where(bad, 0.5 * (ak + bk), c)
        if subset:
            fc = np.asarray(f(c, k), dtype=float)
        else:
            full = a.copy()
            full[k] = c
            fc = np.asarray(f(full), dtype=float)[k]
        exact = np.abs(fc) <= small[k]
        left = np.sign(fc) == np.sign(fak)  # root in [c, b]
        sk = side[k]
        a[k] = np.where(exact | left, c, ak)
        b[k] = np.where(exact | ~left, c, bk)
        fa[k] = np.where(exact, 0.0, np.where(left, fc, np.where(sk == -1, fak / 2, fak)))
        fb[k] = np.where(exact, 0.0, np.where(left, np.where(sk == 1, fbk / 2, fbk), fc))
        side[k] = np.where(left, 1, -1)
    # the end with the smaller |f| (regula falsi may pin one end at the root)
    return np.where(np.abs(fa) <= np.abs(fb), a, b)


def illinois_one(
    f: Callable[[float], float],
    a: float,
    b: float,
    fa: float,
    fb: float,
    xtol: float = XTOL,
    max_iter: int = 200,
) -> float:
    """The root of f in one bracket [a, b], as :func:`illinois` finds it (the same steps), in
    plain floats: for a few brackets, numpy's cost per call exceeds the arithmetic many times."""
    tol = xtol * max(abs(b), b - a) + 1e-300
    small = FTOL * max(abs(fa), abs(fb))
    side = 0
    for it in range(max_iter):
        if not b - a > tol:
            break
        c = (a * fb - b * fa) / (fb - fa) if fb != fa else math.nan
        if not math.isfinite(c) or c <= a or c >= b or it % 8 == 7:
            c = 0.5 * (a + b)
        fc = f(c)
        if abs(fc) <= small:
            return c  # both ends move to c, whose |f| is then the smaller
        if (fc > 0) == (fa > 0) and (fc < 0) == (fa < 0):  # root in [c, b]
            a, fa = c, fc
            if side == 1:
                fb = fb / 2
            side = 1
        else:
            b, fb = c, fc
            if side == -1:
                fa = fa / 2
            side = -1
    return a if abs(fa) <= abs(fb) else b


def locate_user(
    g: Callable[[float, np.ndarray], float],
    direction: float,
    t_grid: np.ndarray,
    Y_grid: np.ndarray,
    dense: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """Crossing times of a user event ``g(t, y)`` (a Python function of one instant) on the
    samples ``t_grid``/``Y_grid``, refined on ``dense`` (states at an array of times)."""
    vals = np.array([g(t, Y_grid[:, k]) for k, t in enumerate(t_grid)])
    i, j = brackets(vals, direction)
    if len(i) == 0:
        return np.zeros(0)

    def f(ts: np.ndarray) -> np.ndarray:
        Y = dense(ts)
        return np.array([g(t, Y[:, k]) for k, t in enumerate(ts)])

    return illinois(f, t_grid[i], t_grid[j], vals[i], vals[j])


@dataclass(frozen=True)
class Transition:
    """A change of an element's discrete mode during a run: at ``time`` [s], ``element``
    went from mode ``old`` to mode ``new`` (names from its type's ``modes``)."""

    time: float
    element: str
    old: str
    new: str

    def as_dict(self) -> dict[str, float | str]:
        return {"t": self.time, "element": self.element, "old_mode": self.old, "new_mode": self.new}
