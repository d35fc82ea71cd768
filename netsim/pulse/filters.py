"""Channel frequency class filters (SAE J211-1 / ISO 6487) and a zero-phase Butterworth.

The CFC filter is the standards' 2-pole Butterworth low-pass, run forward then backward
(phaseless, 4-pole response), with the bilinear-transform coefficients the standards print::

    wd = 2 pi CFC F          F = 2.0775 (SAE J211-1)  or  F = 1.25 * 5/3 (ISO 6487)
    wa = tan(wd T / 2),      D = 1 + sqrt(2) wa + wa^2
    a0 = wa^2 / D, a1 = 2 a0, a2 = a0
    b1 = -2 (wa^2 - 1) / D,  b2 = (-1 + sqrt(2) wa - wa^2) / D
    y[i] = a0 x[i] + a1 x[i-1] + a2 x[i-2] + b1 y[i-1] + b2 y[i-2]

The default is SAE J211-1, the factor NHTSA's data use.  Both ends are extended by an odd
reflection of the signal before filtering (``pad`` seconds, at least 10 ms, the standards' way
of keeping the start-up transient out of the data) and trimmed after.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from netsim.errors import NetsimError

FACTORS = {"J211": 2.0775, "ISO6487": 1.25 * 5.0 / 3.0}
CLASSES = (60, 180, 600, 1000)
# The -3 dB frequency F_N and the pass-band limit F_H of each class (J211-1 Table 1).
F_N = {60: 100.0, 180: 300.0, 600: 1000.0, 1000: 1650.0}
# A sampling rate this many times the corner puts the poles within ~1e-5 of z = 1, where the
# coefficients lose their digits (at 1e7 lfilter_zi fails on a singular matrix): resample first.
MAX_RATE_RATIO = 1e5
MAX_ORDER = 12  # a higher-order Butterworth is never what a crash pulse needs (and is slow)


def _check_rate(dt: float, corner: float, what: str) -> None:
    if not (np.isfinite(dt) and dt > 0):
        raise NetsimError(f"the sampling interval must be a positive time, got {dt:g} s")
    if 1.0 / (dt * corner) > MAX_RATE_RATIO:
        raise NetsimError(
            f"sampling at {1 / dt:.3g} Hz is more than {MAX_RATE_RATIO:g} times the {what} "
            f"corner of {corner:g} Hz: the filter would lose its accuracy; check the time unit "
            "(--time-unit) or resample the pulse first"
        )


def cfc_coefficients(
    cfc: float, dt: float, standard: str = "J211"
) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of one pass, in scipy's convention a[0] y[i] = sum b x - sum a[1:] y."""
    if standard not in FACTORS:
        raise NetsimError(f"standard '{standard}': choose {' or '.join(FACTORS)}")
    if cfc not in CLASSES:
        raise NetsimError(
            f"CFC {cfc:g} is not a channel class of SAE J211 / ISO 6487 (60, 180, 600, 1000); "
            "for another corner frequency use a Butterworth filter"
        )
    _check_rate(dt, cfc * FACTORS[standard], f"CFC {cfc:g} design")
    half = math.pi * cfc * FACTORS[standard] * dt
    if half >= math.pi / 2:
        raise NetsimError(f"sampling at {1 / dt:g} Hz is too slow for CFC {cfc:g}")
    wa = math.tan(half)
    d = 1 + math.sqrt(2) * wa + wa**2
    a0 = wa**2 / d
    b1 = -2 * (wa**2 - 1) / d
    b2 = (-1 + math.sqrt(2) * wa - wa**2) / d
    return np.array([a0, 2 * a0, a0]), np.array([1.0, -b1, -b2])


def _pad(x: np.ndarray, n: int) -> np.ndarray:
    n = min(n, len(x) - 1)
    if n <= 0:
        return x
    return np.concatenate([2 * x[0] - x[n:0:-1], x, 2 * x[-1] - x[-2 : -n - 2 : -1]])


def _two_pass(b: np.ndarray, a: np.ndarray, x: np.ndarray, n_pad: int) -> np.ndarray:
    xp = _pad(x, n_pad)
    # Each pass starts in the steady state of its first sample (unit DC gain).
    zi = signal.lfilter_zi(b, a)
    fwd, _ = signal.lfilter(b, a, xp, zi=zi * xp[0])
    bwd, _ = signal.lfilter(b, a, fwd[::-1], zi=zi * fwd[-1])
    y = bwd[::-1]
    n = min(n_pad, len(x) - 1)
    return y[n : len(y) - n] if n > 0 else y


def cfc_filter(
    x: np.ndarray, dt: float, cfc: float, standard: str = "J211", pad: float = 0.01
) -> np.ndarray:
    """Filter samples ``x`` (step ``dt`` [s]) to channel class ``cfc``; same length and unit."""
    b, a = cfc_coefficients(cfc, dt, standard)
    return _two_pass(b, a, np.asarray(x, dtype=float), int(round(max(pad, 0.01) / dt)))


def butterworth(
    x: np.ndarray, dt: float, order: int, cutoff: float, pad: float = 0.01
) -> np.ndarray:
    """Zero-phase Butterworth low-pass of ``order`` (1 to 12) and ``cutoff`` [Hz] (below the
    Nyquist frequency), run forward-backward."""
    if not 1 <= order <= MAX_ORDER or not (np.isfinite(cutoff) and cutoff > 0):
        raise NetsimError(
            f"Butterworth needs an order of 1 to {MAX_ORDER} and a positive cut-off in Hz, "
            f"got {order}, {cutoff:g}"
        )
    _check_rate(dt, cutoff, "Butterworth")
    if cutoff >= 0.5 / dt:
        raise NetsimError(f"cut-off {cutoff:g} Hz is above the Nyquist frequency {0.5 / dt:g} Hz")
    sos = signal.butter(order, cutoff, fs=1.0 / dt, output="sos")
    xp = _pad(np.asarray(x, dtype=float), int(round(max(pad, 0.01) / dt)))
    y = signal.sosfiltfilt(sos, xp, padtype=None)
    n = (len(xp) - len(x)) // 2
    return y[n : len(y) - n] if n else y


def cfc_response_db(cfc: float, dt: float, f: np.ndarray, standard: str = "J211") -> np.ndarray:
    """Gain [dB] of the two-pass CFC filter at frequencies ``f`` [Hz]."""
    b, a = cfc_coefficients(cfc, dt, standard)
    _, h = signal.freqz(b, a, worN=np.asarray(f, dtype=float), fs=1.0 / dt)
    return 20 * np.log10(np.abs(h) ** 2)


def cfc_corridor_db(cfc: int, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) limits [dB] of the J211-1 / ISO 6487 response corridor at ``f`` [Hz].

    Pass band 0.1 Hz .. F_H (= CFC): +0.5 / -1 dB; F_H .. F_N: +0.5 dB and a lower limit
    falling to -4 dB at F_N; above F_N the upper limit falls at 9 dB/octave and the lower at
    24 dB/octave (log-frequency straight lines between the corner points).  Once the lower
    limit passes -40 dB it no longer binds (any further attenuation is acceptable); the upper
    limit stays at -40 dB from there (a digital filter's zero at the Nyquist frequency is fine).
    """
    f = np.asarray(f, dtype=float)
    fh, fn = float(cfc), F_N[cfc]
    upper = np.where(f <= fn, 0.5, 0.5 - 9 * np.log2(np.maximum(f, fn) / fn))
    lower = np.where(
        f <= fh,
        -1.0,
        np.where(
            f <= fn,
            -1 - 3 * np.log2(np.maximum(f, fh) / fh) / np.log2(fn / fh),
            -4 - 24 * np.log2(np.maximum(f, fn) / fn),
        ),
    )
    lower = np.where(lower < -40.0, -np.inf, lower)
    return lower, np.maximum(upper, -40.0)
