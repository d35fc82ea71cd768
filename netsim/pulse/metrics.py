"""Integration of a pulse and the key figures of a crash (all SI).

Time zero is first contact.  Samples before it (pre-trigger) are filtered with the rest but not
integrated: there the vehicle moves at ``v0`` and its crush is 0 (nothing touches yet).

Key figures (positive crush toward the obstacle):

* ``max_crush`` C [m] and ``t_max_crush`` t_m [s]: first zero of the velocity (when the
  velocity never reaches 0 in the record: the largest crush in it, with a warning).
* ``rebound_velocity`` [m/s] (<= 0) and ``t_separation`` [s]: the velocity when the
  acceleration first returns to zero after t_m, i.e. the largest rebound speed (the paper's
  separation point); ``restitution`` = |rebound| / v0; ``delta_v`` = v0 - rebound.
* ``olc`` [m/s^2]: occupant load criterion.  A virtual occupant moves on at v0 until it has
  travelled 65 mm relative to the vehicle, then decelerates uniformly so that it stops
  relative to the vehicle after 300 mm; OLC is that deceleration.
* ``thiv`` [m/s]: theoretical head impact velocity from the longitudinal channel: the relative
  speed when a free-flying head has moved 0.6 m forward in the vehicle.  The full THIV (EN 1317)
  also needs the lateral acceleration (0.3 m lateral flight) and the yaw rate.
* ``asi`` [-]: acceleration severity index from 50 ms moving averages,
  max sqrt((ax/12g)^2 + (ay/9g)^2 + (az/10g)^2); with only the longitudinal channel it is
  max |ax| / 12 g.  Pass ``ay``, ``az`` (same sampling) for the full index.

A figure the record does not reach (no rebound before it ends, an occupant that never travels
65 mm, a record shorter than 50 ms for ASI) is NaN in :class:`Analysis`, ``None`` in
:meth:`Analysis.figures`, and named in :attr:`Analysis.warnings`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.integrate import cumulative_trapezoid

from netsim.errors import NetsimError, warn
from netsim.pulse.io import G

OLC_FREE = 0.065  # m, occupant free flight
OLC_TOTAL = 0.300  # m, free flight plus restraint
THIV_DX = 0.6  # m
ESTIMATED = "estimated: vehicle at rest at the end of the record"


@dataclass
class Analysis:
    """A processed pulse: arrays (t, a, v, x) and its key figures (SI)."""

    t: np.ndarray
    a: np.ndarray
    v: np.ndarray
    x: np.ndarray
    v0: float
    v0_source: str
    max_crush: float
    t_max_crush: float
    rebound_velocity: float
    t_separation: float
    restitution: float
    delta_v: float
    olc: float
    thiv: float
    asi: float
    warnings: list[str] = field(default_factory=list)

    def figures(self) -> dict[str, float | str | list[str] | None]:
        """The key figures (SI) for JSON: a figure that is not reached is ``None``."""
        d = asdict(self)
        for k in ("t", "a", "v", "x"):
            d.pop(k)
        return {k: None if isinstance(v, float) and not np.isfinite(v) else v for k, v in d.items()}


def integrate(t: np.ndarray, a: np.ndarray, v0: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity [m/s] and crush [m] from contact (t = 0) on; v0 and 0 before it."""
    after = t >= 0
    if after.sum() < 2:
        raise NetsimError("the pulse has no samples after time zero (first contact)")
    ta, aa = t[after], a[after]
    # start exactly at t = 0 (interpolating a) so a record that starts late or early is right
    t0_a = np.interp(0.0, t, a)
    tt = np.concatenate([[0.0], ta]) if ta[0] > 0 else ta
    at = np.concatenate([[t0_a], aa]) if ta[0] > 0 else aa
    vv = v0 + cumulative_trapezoid(at, tt, initial=0.0)
    xx = cumulative_trapezoid(vv, tt, initial=0.0)
    if ta[0] > 0:
        vv, xx = vv[1:], xx[1:]
    # before contact the vehicle moves at v0 but nothing is crushed yet
    v = np.where(after, 0.0, v0)
    x = np.zeros_like(t, dtype=float)
    v[after], x[after] = vv, xx
    return v, x


def estimate_v0(t: np.ndarray, a: np.ndarray) -> float:
    """Impact speed assuming the vehicle is at rest at the end of the record: -integral of a.

    This is the pulse's total velocity change: with rebound it over-states v0 by the rebound
    speed, and a sensor offset biases it in proportion to the record length.
    """
    after = t >= 0
    return float(-np.trapezoid(a[after], t[after]))


def _first_crossing(t, y, start, rising):
    idx = np.flatnonzero(t >= start)
    for k in idx[:-1]:
        y0, y1 = y[k], y[k + 1]
        if (rising and y0 < 0 <= y1) or (not rising and y0 > 0 >= y1):
            return float(t[k] + (t[k + 1] - t[k]) * (0 - y0) / (y1 - y0)), k
    return float("nan"), None


def olc(t: np.ndarray, v: np.ndarray, x: np.ndarray, v0: float) -> float:
    """Occupant load criterion [m/s^2] (see the module docstring)."""
    after = t >= 0
    t, v, x = t[after], v[after], x[after]
    rel = v0 * t - x  # occupant's travel relative to the vehicle in free flight
    t1, _ = _first_crossing(t, rel - OLC_FREE, 0.0, rising=True)
    if not np.isfinite(t1):
        return float("nan")

    def gap(k: int) -> tuple[float, float]:
        # uniform deceleration from t1 that brings the occupant to the vehicle's speed at t[k]
        dt = t[k] - t1
        dec = (v0 - v[k]) / dt
        x_occ = v0 * t[k] - 0.5 * dec * dt**2
        return x_occ - x[k] - OLC_TOTAL, dec

    for k in np.flatnonzero(t > t1):
        g, dec = gap(k)
        if g >= 0:
            return float(dec)
    return float("nan")


def thiv(t: np.ndarray, a: np.ndarray) -> float:
    """Longitudinal THIV [m/s]: relative speed of a free head after 0.6 m of forward flight."""
    after = t >= 0
    t, a = t[after], a[after]
    v_rel = -cumulative_trapezoid(a, t, initial=0.0)  # head keeps v0; the vehicle slows
    x_rel = cumulative_trapezoid(v_rel, t, initial=0.0)
    t_hit, _ = _first_crossing(t, x_rel - THIV_DX, 0.0, rising=True)
    return float(np.interp(t_hit, t, v_rel)) if np.isfinite(t_hit) else float("nan")


def asi(
    t: np.ndarray, ax: np.ndarray, ay: np.ndarray | None = None, az: np.ndarray | None = None
) -> float:
    """Acceleration severity index (see the module docstring)."""
    dt = float(t[1] - t[0])
    n = max(1, int(round(0.05 / dt)))
    if len(t) < n:
        return float("nan")
    kernel = np.ones(n) / n
    total = (np.convolve(ax, kernel, "valid") / (12 * G)) ** 2
    for comp, limit in ((ay, 9 * G), (az, 10 * G)):
        if comp is not None:
            total = total + (np.convolve(comp, kernel, "valid") / limit) ** 2
    return float(np.sqrt(total.max()))


def analyse(
    t: np.ndarray,
    a: np.ndarray,
    v0: float | None = None,
    *,
    v0_source: str = "given",
    ay: np.ndarray | None = None,
    az: np.ndarray | None = None,
) -> Analysis:
    """Integrate an (already filtered) pulse and compute its key figures."""
    if v0 is None:
        v0, v0_source = estimate_v0(t, a), ESTIMATED
    if not v0 > 0:
        raise NetsimError(f"impact speed must be > 0 m/s, got {v0:g}; give --v0")
    v, x = integrate(t, a, v0)
    t_m, k = _first_crossing(t, v, 0.0, rising=False)
    j_found = False
    if k is None:
        C = float(np.max(x))
        t_m = float(t[int(np.argmax(x))])
        v_r = t_sep = float("nan")
    else:
        # The trapezoidal rule integrates v and a as linear between samples, so the crush at
        # t_m (where that v is 0) and the velocity at separation (where that a is 0) are the
        # integrals over the part step, the extremes of x and v.  Interpolating x or v
        # linearly instead gives less than a sample of the record.
        C = float(x[k] + 0.5 * (t_m - t[k]) * v[k])
        t_sep, j = _first_crossing(t, a, t_m, rising=True)
        # separated: the acceleration comes back up (or already is) to 0 after t_m
        j_found = j is not None or bool(np.any(a[t >= t_m] >= 0))
        if j is None:  # the record ends during rebound: take its fastest point
            j = int(np.argmin(np.where(t >= t_m, v, np.inf)))
            t_sep, v_r = float(t[j]), float(v[j])
        else:
            v_r = float(v[j] + 0.5 * (t_sep - t[j]) * a[j])
    sep = -v_r if np.isfinite(v_r) else float("nan")
    res = Analysis(
        t=t,
        a=a,
        v=v,
        x=x,
        v0=float(v0),
        v0_source=v0_source,
        max_crush=C,
        t_max_crush=t_m,
        rebound_velocity=v_r,
        t_separation=t_sep,
        restitution=sep / v0,
        delta_v=v0 + sep,
        olc=olc(t, v, x, v0),
        thiv=thiv(t, a),
        asi=asi(t, a, ay, az),
    )
    res.warnings = _plausibility(res, no_stop=k is None, separated=j_found)
    for message in res.warnings:
        warn(message, stacklevel=2)  # the place that called analyse
    return res


UNIT_RATIO = 3.0  # the pulse's velocity change against V0 outside [1/3, 3]: a unit is wrong


def _plausibility(res: Analysis, no_stop: bool, separated: bool) -> list[str]:
    """What the user should know about figures the record does not give, or does not trust."""
    out = []
    t_end = res.t[-1] * 1e3
    if res.v0_source != ESTIMATED:  # an estimate agrees with the pulse by construction
        dv = -float(np.trapezoid(res.a[res.t >= 0], res.t[res.t >= 0]))
        ratio = dv / res.v0
        if not 1 / UNIT_RATIO <= ratio <= UNIT_RATIO:
            out.append(
                f"the pulse's velocity change ({dv:.3g} m/s) is {ratio:.3g} times the impact "
                f"speed ({res.v0:.3g} m/s, {res.v0_source}): check --accel-unit (g or m/s2), "
                "the time unit (--time-unit) and --v0"
            )
    if no_stop:
        out.append(
            f"the velocity never reaches 0 in the record (it ends at {t_end:.1f} ms with "
            f"v = {res.v[-1]:.3g} m/s): maximum crush is the largest in the record; rebound "
            "velocity, separation, restitution and delta-V are not reached"
        )
    elif not separated:
        out.append(
            f"the acceleration does not return to 0 after maximum crush before the record ends "
            f"({t_end:.1f} ms): rebound velocity and separation are the fastest rebound in "
            "the record"
        )
    missing = [
        name for name, value in (("OLC", res.olc), ("THIV", res.thiv)) if not np.isfinite(value)
    ]
    if missing:
        out.append(
            f"{' and '.join(missing)} not reached: the occupant's free flight (65 mm for OLC, "
            "0.6 m for THIV) does not end within the record"
        )
    if not np.isfinite(res.asi):
        out.append("ASI not computed: the record after contact is shorter than 50 ms")
    return out
