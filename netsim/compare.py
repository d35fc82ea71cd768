"""Objective comparison of models with a test: the paper's section 8 made quantitative.

For each model: its crush C and time t_m against the test's, the RMS crush error, the rebound
velocity error, and the ISO/TS 18571 rating of crush and acceleration, the RMS error and the
ratings over the rated interval [0, t_end] (``netsim compare --window``: by default the whole
record, so that a model that stays attached to the barrier after the test's separation, or
rebounds at the wrong speed, is rated on it).

ISO/TS 18571 (2014) rates a curve C against a reference T on [0, t_end] with four scores in
[0, 1], combined as R = 0.4 Z + 0.2 E_P + 0.2 E_M + 0.2 E_S:

* corridor Z: mean over samples of 1 inside the inner corridor (5 % of max|T|), 0 outside the
  outer one (50 %), ((d_o - |C - T|) / (d_o - d_i))^2 between;
* phase E_P: the smallest time shift (at most 20 % of the samples) that maximises the
  cross-correlation, E_P = 1 - shift / 20 %;
* magnitude E_M: on the shifted curves aligned by dynamic time warping (squared differences,
  a Sakoe-Chiba band of 10 % of the samples), the relative L1 error e_M, E_M = 1 - e_M / 0.5;
* slope E_S: the relative L1 error of the derivatives (central differences smoothed over
  9 samples), E_S = 1 - e_S / 2.

This is netsim's own implementation of those definitions; a test compares it with the
objective-rating-metrics package (a reference implementation, test-only dependency).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass
class Rating:
    """ISO/TS 18571 scores of one curve against its reference."""

    corridor: float
    phase: float
    magnitude: float
    slope: float

    @property
    def overall(self) -> float:
        return 0.4 * self.corridor + 0.2 * self.phase + 0.2 * self.magnitude + 0.2 * self.slope

    def as_dict(self) -> dict[str, float]:
        return {**asdict(self), "overall": self.overall}


N_MAX = 4000  # longer curves are resampled for the warping, whose cost is n * band


def _dtw(x: np.ndarray, y: np.ndarray, band: int) -> tuple[np.ndarray, np.ndarray]:
    """Warping path of x onto y: squared cost, unit steps, |i - j| <= band."""
    n, m = len(x), len(y)
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    flat, w = D.ravel(), m + 1
    # D[i, j] = cost + min(D[i-1, j-1], D[i-1, j], D[i, j-1]): the cells of one anti-diagonal
    # i + j = s depend only on earlier ones, so each is one vector operation (a row at a time
    # is sequential in j, and took 0.6 s for a 300 ms record at 10 kHz)
    for s in range(2, n + m + 1):
        lo = max(1, s - m, -((band - s) // 2))  # -((band - s) // 2) = ceil((s - band) / 2)
        hi = min(n, s - 1, (s + band) // 2)
        if lo > hi:
            continue
        i = np.arange(lo, hi + 1)
        cell = i * w + (s - i)
        cost = (x[i - 1] - y[s - i - 1]) ** 2
        best = np.minimum(np.minimum(flat[cell - w - 1], flat[cell - w]), flat[cell - 1])
        flat[cell] = best + cost
    i, j, path = n, m, []
    while i > 0 and j > 0:
        path.append((i - 1, j - 1))
        k = int(np.argmin([D[i - 1, j - 1], D[i - 1, j], D[i, j - 1]]))
        i, j = (i - 1, j - 1) if k == 0 else ((i - 1, j) if k == 1 else (i, j - 1))
    p = np.array(path[::-1])
    return p[:, 0], p[:, 1]


def _smoothed_slope(y: np.ndarray) -> np.ndarray:
    d = np.gradient(y)
    out = np.convolve(d, np.ones(9) / 9, mode="same")
    for k, width in enumerate((1, 3, 5, 7)):  # shorter averages near the ends
        out[k] = d[:width].mean()
        out[-1 - k] = d[-width:].mean()
    return out


def _l1_ratio(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sum(np.abs(a - b)) / max(np.sum(np.abs(b)), 1e-300))


def iso18571(t: np.ndarray, ref: np.ndarray, cmp: np.ndarray) -> Rating:
    """Rate ``cmp`` against ``ref`` sampled at ``t`` (the evaluation interval)."""
    ref, cmp = np.asarray(ref, dtype=float), np.asarray(cmp, dtype=float)
    if len(ref) > N_MAX:
        idx = np.linspace(0, len(ref) - 1, N_MAX).round().astype(int)
        ref, cmp = ref[idx], cmp[idx]
    peak = max(float(np.max(np.abs(ref))), 1e-300)
    d_i, d_o = 0.05 * peak, 0.5 * peak
    diff = np.abs(cmp - ref)
    z = np.where(diff < d_i, 1.0, np.where(diff > d_o, 0.0, ((d_o - diff) / (d_o - d_i)) ** 2))
    corridor = float(np.mean(z))
    n = len(ref)
    allowance = 0.2 * n
    best, shift = np.corrcoef(ref, cmp)[0, 1], 0
    for s in range(1, int(allowance) + 1):  # smallest shift wins a tie
        for a, b, sign in ((ref[:-s], cmp[s:], 1), (ref[s:], cmp[:-s], -1)):
            if np.std(a) > 0 and np.std(b) > 0:
                rho = float(np.corrcoef(a, b)[0, 1])
                if rho > best:
                    best, shift = rho, sign * s
    phase = 1.0 if shift == 0 else max(0.0, 1.0 - abs(shift) / allowance)
    s = abs(shift)
    if shift > 0:
        a, b = ref[:-s], cmp[s:]
    elif shift < 0:
        a, b = ref[s:], cmp[:-s]
    else:
        a, b = ref, cmp
    ib, ia = _dtw(b, a, int(np.ceil(0.1 * len(a))) - 1)
    magnitude = max(0.0, 1.0 - _l1_ratio(b[ib], a[ia]) / 0.5)
    slope = max(0.0, 1.0 - _l1_ratio(_smoothed_slope(b), _smoothed_slope(a)) / 2.0)
    return Rating(corridor, phase, magnitude, slope)


@dataclass
class Comparison:
    """One model against the test (errors are model minus test, SI).  The model's rebound
    velocity and separation are those of :meth:`netsim.results.Results.rebound`, where its
    acceleration first rises to zero after the maximum crush (a contact's opening); the test's
    are the pulse analysis's, where its force first falls to zero."""

    model: str
    crush_error: float
    t_max_crush_error: float
    rms_crush: float
    rebound_error: float
    t_separation_error: float
    rating_crush: Rating
    rating_accel: Rating
    fitted: dict[str, float]
    node: str = ""  # the model's node compared
    as_fitted: bool = False  # compared as the file netsim fit wrote, not fitted again

    @property
    def score(self) -> float:
        """Ranking score: the mean of the crush and acceleration ISO ratings."""
        return 0.5 * (self.rating_crush.overall + self.rating_accel.overall)

    def as_dict(self) -> dict:
        return {
            "model": self.model,
            "score": self.score,
            "crush_error": self.crush_error,
            "t_max_crush_error": self.t_max_crush_error,
            "rms_crush": self.rms_crush,
            "rebound_error": self.rebound_error,
            "t_separation_error": self.t_separation_error,
            "iso18571_crush": self.rating_crush.as_dict(),
            "iso18571_accel": self.rating_accel.as_dict(),
            "fitted": self.fitted,
            "node": self.node,
            "as_fitted": self.as_fitted,
        }


def compare_one(name: str, res, node: str, data, t_end: float, fitted: dict[str, float]):
    """Compare the results ``res`` of a model (sampled at the test's times) with ``data`` over
    the rated interval from contact to ``t_end`` [s]."""
    keep = (data.t >= 0) & (data.t <= t_end)
    t = data.t[keep]
    x_model = np.interp(t, res.t, res[f"{node}.x"])
    a_model = np.interp(t, res.t, res[f"{node}.a"])
    C, t_m = res.max_crush(node)
    v_r, t_r = res.rebound(node)  # the model's separation: its deceleration ends
    return Comparison(
        model=name,
        crush_error=C - data.max_crush,
        t_max_crush_error=t_m - data.t_max_crush,
        rms_crush=float(np.sqrt(np.mean((x_model - data.x[keep]) ** 2))),
        rebound_error=v_r - data.rebound_velocity,
        t_separation_error=t_r - data.t_separation,
        rating_crush=iso18571(t, data.x[keep], x_model),
        rating_accel=iso18571(t, data.a[keep], a_model),
        fitted=fitted,
        node=node,
    )
