"""Prescribed motion of a node: its position, velocity and acceleration as functions of time.

One of them is given (``position`` [m], ``velocity`` [m/s] or ``acceleration`` [m/s^2]), as a
number, a callable of t [s] in SI, or a time function of :mod:`netsim.timefunc`; the others
follow.  Integrals start from the node's ``v0`` and ``x0`` (0 where not given) and are exact
quadratures, not a numerical integration along the run: the velocity and position reached at
every breakpoint of the function (where it is not smooth) are accumulated once, and within a
piece ``v(t) = v(b) + int_b^t a`` and ``x(t) = x(b) + v(b) (t - b) + int_b^t (t - s) a(s) ds``
by 12-point Gauss-Legendre rules (exact for polynomial pieces up to degree 23: tables, ramps,
steps; to round-off for a half-sine).  A prescribed acceleration is thus integrated as given,
with no drift.  Derivatives of a given position or velocity use the function's own
``derivative()`` where it has one, else central differences.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from netsim.errors import NetsimError
from netsim.timefunc import describe, polynomial_degree

KINDS = ("position", "velocity", "acceleration")
MAX_PIECE = 1e-3  # [s] a plain callable (no breakpoints known) is integrated in pieces this long
_gx, _gw = np.polynomial.legendre.leggauss(12)
_GX, _GW = (_gx + 1) / 2, _gw / 2  # on [0, 1]


def _vectorised(fn: Callable) -> Callable[[np.ndarray], np.ndarray]:
    def f(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        try:
            out = np.asarray(fn(t), dtype=float)
        except (TypeError, ValueError):
            out = None
        if out is not None and out.shape == t.shape:
            return out
        return np.array([float(fn(float(tk))) for tk in t.ravel()]).reshape(t.shape)

    return f


class _Integrated:
    """v(t) = v0 + int_0^t f and x(t) = x0 + v0 t + int_0^t (t - s) f(s) ds of a function f."""

    def __init__(self, f: Callable, breaks: np.ndarray, x0: float, v0: float) -> None:
        self.f, self.x0, self.v0 = f, x0, v0
        self.breaks = np.unique(np.concatenate([[0.0], breaks[breaks > 0]]))
        self.plain = len(breaks) == 0
        self.V = np.array([v0])
        self.X = np.array([x0])

    def _extend(self, t_max: float) -> None:
        """Accumulate v and x at every breakpoint up to t_max."""
        b = self.breaks
        if self.plain and b[-1] < t_max:  # pieces of MAX_PIECE for a function without breaks
            more = np.arange(b[-1] + MAX_PIECE, t_max + 2 * MAX_PIECE, MAX_PIECE)
            self.breaks = b = np.concatenate([b, more])
        todo = np.flatnonzero(b[:-1] < t_max)
        k0 = len(self.V) - 1
        if len(todo) == 0 or todo[-1] < k0:
            return
        lo, hi = b[k0 : todo[-1] + 1], b[k0 + 1 : todo[-1] + 2]
        dv, dx = self._pieces(lo, hi)
        V, X = list(self.V), list(self.X)
        for j in range(len(lo)):
            X.append(X[-1] + V[-1] * (hi[j] - lo[j]) + dx[j])
            V.append(V[-1] + dv[j])
        self.V, self.X = np.array(V), np.array(X)

    def _pieces(self, b: np.ndarray, t: np.ndarray):
        """(int_b^t f, int_b^t (t - s) f(s) ds) for every pair (b, t) within one piece."""
        h = t - b
        s = b[:, None] + h[:, None] * _GX[None, :]
        fs = self.f(s.ravel()).reshape(s.shape)
        return h * np.sum(_GW * fs, axis=1), h * h * np.sum(_GW * (1 - _GX) * fs, axis=1)

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(x, v) at the instants t [s]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        self._extend(float(np.max(t, initial=0.0)))
        k = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, len(self.V) - 1)
        b = self.breaks[k]
        dv, dx = self._pieces(b, t)
        return self.X[k] + self.V[k] * (t - b) + dx, self.V[k] + dv


def _derivative(fn, f: Callable) -> Callable:
    own = getattr(fn, "derivative", None)
    if own is not None:
        return _vectorised(own())

    def d(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        h = 1e-7 * np.maximum(1e-3, np.abs(t))
        return (f(t + h) - f(t - h)) / (2 * h)

    return d


@dataclass
class PrescribedMotion:
    """x(t), v(t), a(t) [m, m/s, m/s^2] of a driven node; ``breakpoints`` [s]: instants where
    the motion is not smooth (a time-stepper stops there instead of stepping across).

    ``degree``: the degree in t of the position x(t) between breakpoints when it is a
    polynomial there (a linear acceleration table gives 3, a constant velocity 1), else None (a
    half-sine, a plain callable): the exact path takes only polynomial pieces.  ``label``: what
    was given, for messages (``acceleration (half-sine)``).
    """

    kind: str
    at: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
    breakpoints: np.ndarray
    degree: int | None = None
    label: str = ""


def is_pulse(fn: Any) -> bool:
    """True for a measured pulse (:class:`~netsim.timefunc.PulseFunction`, duck-typed: it
    has the velocity and crush of ``netsim pulse``)."""
    return hasattr(fn, "velocity") and hasattr(fn, "crush")


def prescribed_motion(kind: str, fn, x0: float = 0.0, v0: float = 0.0) -> PrescribedMotion:
    """The motion of a node whose ``kind`` (position, velocity or acceleration) is ``fn``."""
    if kind not in KINDS:
        raise NetsimError(f"prescribed motion must be one of {', '.join(KINDS)}, got '{kind}'")
    if not callable(fn):
        value = float(fn)
        fn = np.polynomial.Polynomial([value])
    label = f"{kind} ({describe(fn)})"
    if kind == "acceleration" and is_pulse(fn):
        # a measured pulse: drive with netsim pulse's own processed velocity (and so its crush)
        kind, fn = "velocity", fn.velocity()
    breaks = np.asarray(getattr(fn, "breakpoints", np.zeros(0)), dtype=float)
    if isinstance(fn, np.polynomial.Polynomial):
        breaks = np.zeros(0)
    f = _vectorised(fn)
    if kind == "acceleration":
        integ = _Integrated(f, breaks, x0, v0)

        def at(t):
            x, v = integ.at(t)
            return x, v, f(np.atleast_1d(t))

    elif kind == "velocity":
        integ = _Integrated(f, breaks, 0.0, x0)  # its "velocity" x0 + int f is the position
        df = _derivative(fn, f)

        def at(t):
            t = np.atleast_1d(np.asarray(t, dtype=float))
            return integ.at(t)[1], f(t), df(t)

    else:
        df = _derivative(fn, f)
        own = getattr(fn, "derivative", None)
        ddf = _derivative(own(), df) if own is not None else _derivative(None, df)

        def at(t):
            t = np.atleast_1d(np.asarray(t, dtype=float))
            return f(t), df(t), ddf(t)

    degree = polynomial_degree(fn)
    if degree is not None:  # x is fn integrated KINDS.index(kind) times
        degree += KINDS.index(kind)
    return PrescribedMotion(kind, at, breaks, degree, label)
