"""The measured force-crush curve of a test: loading, unloading and their energies (all SI).

Definitions (the pulse's conventions, :mod:`netsim.pulse.metrics`: +x toward the obstacle,
time zero at first contact, the car decelerates so ``a < 0`` while it is pushed back):

* force ``F = -m a`` [N], positive in compression, from the test mass ``m`` [kg] and the
  (filtered) acceleration ``a`` [m/s^2]; crush ``x`` [m] is the pulse analysis's, the double
  integral of ``a`` from ``v0`` and zero crush at contact.
* **loading branch**: from contact (t = 0) to the maximum crush (``t_max_crush``, where the
  velocity first reaches 0).  Its crush is strictly increasing, so a ``crush-spring`` can read
  it as a table: a measured ``x(t)`` increases while ``v > 0``, and a sample whose crush does not
  exceed every one before it (a tie in floating point) is dropped.
* **unloading branch**: from the maximum crush to separation (``t_separation``, where the force
  first falls to zero after the maximum), in time order.
* ``energy_absorbed`` [J] = integral of F dx over the loading branch (the work of the crush,
  ``m v0^2 / 2`` minus the kinetic energy left at maximum crush, which is 0 when the car stops);
  ``energy_returned`` [J] = -integral of F dx over the unloading branch (positive: the elastic
  energy given back, ``m v_r^2 / 2`` with the rebound velocity ``v_r``); both by the trapezoidal
  rule over the measured forces of the rows written, so they are the areas of the tables
  (the loading table's after the clipping below adds ``energy_clipped`` to it).
* **negative forces on the loading branch** (the accelerometer's structure ringing: test 10146
  curve 93 at CFC 180 dips to -149 kN near 0.33 m of crush) are written as 0 N in the CSV,
  since a crush-spring's loading curve cannot pull (:mod:`netsim.curves` refuses negative
  forces) and a measured ringing is not a property of the crush zone.  ``energy_clipped`` [J]
  >= 0 is the area that adds to the loading table (its area is ``energy_absorbed +
  energy_clipped``), and a warning names it: a crush-spring reading the table absorbs the
  measured energy at the maximum crush with ``scale = energy_absorbed / (energy_absorbed +
  energy_clipped)``.  The branches in :class:`CrushCurve` and the energies keep the measured
  forces; :meth:`CrushCurve.table` is the loading curve as written.
* ``restitution`` [-] = sqrt(energy_returned / energy_absorbed), which is |v_r| / v0 for a rigid
  barrier.
* ``f_max`` [N]: the loading branch's force *at maximum crush* (not its peak force), the top of
  the unloading; ``k_unload`` [N/m] = f_max^2 / (2 energy_returned): the stiffness of a linear
  unloading from (max_crush, f_max) that returns the measured energy, so that a crush-spring
  unloading along it leaves with the measured rebound velocity; ``permanent_crush`` [m] =
  max_crush - f_max / k_unload, where that line reaches zero force.

A figure the record does not reach (no stop, no unloading, no separation) is NaN here, ``None``
in :meth:`CrushCurve.figures`, and named in :attr:`CrushCurve.warnings`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from netsim.errors import NetsimError, warn
from netsim.pulse.metrics import Analysis, analyse

LOADING = "loading"
UNLOADING = "unloading"
CSV_HEADER = ("crush", "force", "branch")  # [m], [N], loading or unloading


@dataclass
class Branch:
    """One branch of the curve: time [s], crush [m] and force [N] (compression positive)."""

    t: np.ndarray
    crush: np.ndarray
    force: np.ndarray


@dataclass
class CrushCurve:
    """A measured force-crush curve and its figures (SI; see the module docstring)."""

    mass: float
    v0: float
    loading: Branch
    unloading: Branch
    max_crush: float
    t_max_crush: float
    t_separation: float
    f_max: float
    energy_absorbed: float
    energy_returned: float
    restitution: float
    k_unload: float
    permanent_crush: float
    energy_clipped: float = 0.0
    warnings: list[str] = field(default_factory=list)

    FIGURES: ClassVar[tuple[str, ...]] = (
        "max_crush",
        "energy_absorbed",
        "energy_returned",
        "restitution",
        "k_unload",
        "f_max",
        "permanent_crush",
        "energy_clipped",
        "t_max_crush",
        "t_separation",
    )

    def figures(self) -> dict[str, float | None]:
        """The figures (SI) for JSON: a figure that is not reached is ``None``."""
        out = {}
        for name in self.FIGURES:
            value = float(getattr(self, name))
            out[name] = value if np.isfinite(value) else None
        return out

    def table(self) -> np.ndarray:
        """The loading curve as a crush-spring reads it, (2, n): crush [m] strictly increasing,
        force [N] with the negative measured forces at 0 (see the module docstring)."""
        return np.vstack([self.loading.crush, _clipped(self.loading.force)])

    def rows(self) -> list[tuple[float, float, str]]:
        """The CSV rows (crush [m], force [N], branch): loading (as :meth:`table`), then
        unloading (as measured), in time order."""
        crush, force = self.table()
        return [(float(x), float(f), LOADING) for x, f in zip(crush, force)] + [
            (float(x), float(f), UNLOADING)
            for x, f in zip(self.unloading.crush, self.unloading.force)
        ]


def crush_curve(t: np.ndarray, a: np.ndarray, v0: float | None, mass: float) -> CrushCurve:
    """The force-crush curve of a (filtered) pulse: ``t`` [s], ``a`` [m/s^2], ``v0`` [m/s]
    (``None``: estimated as :func:`netsim.pulse.analyse` does), test mass ``mass`` [kg]."""
    return from_analysis(analyse(t, a, v0), mass)


def from_analysis(res: Analysis, mass: float) -> CrushCurve:
    """The force-crush curve of an analysed pulse (its ``t``, ``a``, ``x``, maximum crush and
    separation), for the test mass ``mass`` [kg]."""
    if not (np.isfinite(mass) and mass > 0):
        raise NetsimError(f"the test mass must be > 0 kg, got {mass:g}")
    t, a, x = res.t, res.a, res.x
    t_m, C = res.t_max_crush, res.max_crush

    def force(ti: float) -> float:
        return float(-mass * np.interp(ti, t, a)) + 0.0  # + 0.0: no -0.0 in the outputs

    top = (t_m, C, force(t_m))
    body = (t >= 0) & (t < t_m)
    # contact itself, where the integration starts: zero crush by definition
    start = [] if np.any(t == 0) else [(0.0, 0.0, force(0.0))]
    loading = _branch(start, t[body], x[body], -mass * a[body], [top])
    keep = _strictly_increasing(loading.crush)
    loading = Branch(loading.t[keep], loading.crush[keep], loading.force[keep])
    f_max = top[2]
    absorbed = float(np.trapezoid(loading.force, loading.crush))
    clipped = float(np.trapezoid(_clipped(loading.force), loading.crush)) - absorbed
    warnings: list[str] = []
    negative = np.flatnonzero(loading.force < 0)
    if len(negative):
        lo, hi = loading.crush[negative[0]], loading.crush[negative[-1]]
        scale = absorbed / (absorbed + clipped)
        warnings.append(
            f"the measured loading force is negative (down to {loading.force.min() / 1e3:.4g} kN)"
            f" at {len(negative)} of its rows between {lo:.4g} m and {hi:.4g} m of crush: the "
            f"CSV has them at 0 N (a crush-spring cannot pull), which adds {clipped:.4g} J "
            f"(energy_clipped) to the table's area; a crush-spring reading it absorbs the "
            f"measured energy with scale {scale:.6g}"
        )

    t_sep = res.t_separation
    if np.isfinite(t_sep) and t_sep > t_m:
        between = (t > t_m) & (t < t_sep)
        # separation's crush integrates the velocity as linear from the last sample to the
        # rebound velocity, as the pulse analysis does (the trapezoidal rule)
        j = int(np.searchsorted(t, t_sep, side="right")) - 1
        x_sep = float(x[j] + 0.5 * (t_sep - t[j]) * (res.v[j] + res.rebound_velocity))
        end = (t_sep, x_sep, force(t_sep))
        unloading = _branch([top], t[between], x[between], -mass * a[between], [end])
        returned = float(-np.trapezoid(unloading.force, unloading.crush))
    else:
        empty = np.empty(0)
        unloading = Branch(empty, empty, empty)
        returned = float("nan")
        warnings.append(
            f"no unloading branch: the record ends before the car moves back from its largest "
            f"crush (at {t_m * 1e3:.1f} ms), so energy returned, restitution, k_unload and "
            "permanent crush are not reached"
        )
    restitution = k_unload = permanent = float("nan")
    if np.isfinite(returned):
        if absorbed > 0 and returned >= 0:
            restitution = float(np.sqrt(returned / absorbed))
        if f_max > 0 and returned > 0:
            k_unload = f_max**2 / (2 * returned)
            permanent = C - f_max / k_unload
            if permanent < 0:
                warnings.append(
                    f"the linear unloading from the force at maximum crush ({f_max:.4g} N) "
                    f"returns the measured energy ({returned:.4g} J) only past zero crush "
                    f"(permanent crush {permanent:.4g} m): check the mass and the filter"
                )
        else:
            warnings.append(
                f"the force at maximum crush ({f_max:.4g} N) or the energy returned "
                f"({returned:.4g} J) is not positive: k_unload and permanent crush are not defined"
            )
    for message in warnings:
        warn(message, stacklevel=2)
    return CrushCurve(
        mass=float(mass),
        v0=res.v0,
        loading=loading,
        unloading=unloading,
        max_crush=C,
        t_max_crush=t_m,
        t_separation=t_sep,
        f_max=f_max,
        energy_absorbed=absorbed,
        energy_returned=returned,
        restitution=restitution,
        k_unload=k_unload,
        permanent_crush=permanent,
        energy_clipped=clipped,
        warnings=[*res.warnings, *warnings],
    )


def _clipped(force: np.ndarray) -> np.ndarray:
    """``force`` [N] with its negative values at 0 (``+ 0.0``: no -0.0 in the outputs)."""
    return np.maximum(force, 0.0) + 0.0


def _branch(head: list, t: np.ndarray, x: np.ndarray, f: np.ndarray, tail: list) -> Branch:
    """Samples with interpolated end points (lists of (t, x, f)) before and after them."""
    ends = [np.array(p, dtype=float).reshape(-1, 3) for p in (head, tail)]
    return Branch(
        np.concatenate([ends[0][:, 0], t, ends[1][:, 0]]),
        np.concatenate([ends[0][:, 1], x, ends[1][:, 1]]),
        np.concatenate([ends[0][:, 2], f, ends[1][:, 2]]),
    )


def _strictly_increasing(x: np.ndarray) -> np.ndarray:
    """Mask of the samples to keep so that ``x`` strictly increases and ends at its last value
    (the maximum crush): each kept sample exceeds every one before it and is below the last."""
    before = np.maximum.accumulate(np.concatenate([[-np.inf], x[:-1]]))
    keep = (x > before) & (x < x[-1])
    keep[-1] = True
    return keep
