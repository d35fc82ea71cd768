"""The paper's identification procedures: model parameters from a crash's key figures.

Inputs are SI: crush C [m], its time t_m [s], impact speed V [m/s], mass m [kg].  Each function
returns a dict of the identified parameters.  Where the figures cannot come from the model, an
IdentificationError says so instead of returning a number.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq, least_squares

from netsim import closed_forms as cf
from netsim.errors import NetsimError


class IdentificationError(NetsimError):
    """The test's figures lie outside what the chosen model can produce."""


def spring_mass(C: float, V: float, m: float) -> dict[str, float]:
    """k = V^2 m / C^2 (Eq. 7); the model's t_m = pi/2 sqrt(m/k) follows and is returned."""
    k = cf.spring_mass_stiffness(C, V, m)
    return {"k": k, "t_m": cf.spring_mass_max_crush(k, m, V)[1]}


def kelvin_from_frequency(f: float, zeta: float, m: float) -> dict[str, float]:
    """k = 4 pi^2 f^2 m, c = 4 pi f zeta m (section 3)."""
    return {"k": cf.kelvin_stiffness(f, m), "c": cf.kelvin_damping(f, zeta, m)}


def zeta_from_restitution(e: float) -> float:
    """Damping factor of the Kelvin model whose restitution coefficient is ``e`` (0 < e <= 1).

    The Kelvin model separates half a damped period after contact, when its velocity is
    -V exp(-zeta pi / sqrt(1 - zeta^2)); inverting, zeta = -ln e / sqrt(pi^2 + ln^2 e).
    """
    if not 0 < e <= 1:
        raise IdentificationError(f"restitution must be in (0, 1], got {e:g}")
    L = np.log(e)
    return float(-L / np.sqrt(np.pi**2 + L**2))


def _kelvin_ratio(zeta: float) -> float:
    # C / (V t_m) of a Kelvin model with damping factor zeta (independent of k, m, V)
    C, t_m = cf.kelvin_max_crush(1.0, 2 * zeta, 1.0, 1.0)
    return C / t_m


def kelvin_from_crush(C: float, t_m: float, V: float, m: float) -> dict[str, float]:
    """The Kelvin model with maximum crush C at time t_m.

    C/(V t_m) falls from 2/pi (no damping) toward 0 as zeta grows, so a test with
    C/(V t_m) >= 2/pi has no Kelvin model (the paper's pole test: 0.52/(9.86 * 0.076) = 0.69).
    """
    ratio = C / (V * t_m)
    if ratio >= 2 / np.pi:
        raise IdentificationError(
            f"C/(V0 t_m) = {ratio:.3f} but no Kelvin model exceeds 2/pi = {2 / np.pi:.3f}: the "
            "crush is too large for its time; use a Maxwell or hybrid model"
        )
    zeta = brentq(lambda z: _kelvin_ratio(z) - ratio, 0.0, 50.0, xtol=1e-15, rtol=1e-15)
    wn = cf.kelvin_max_crush(1.0, 2 * zeta, 1.0, 1.0)[1] / t_m
    k = wn**2 * m
    return {"k": k, "c": 2 * zeta * np.sqrt(k * m), "zeta": zeta, "f": wn / (2 * np.pi)}


def maxwell_transition(C: float, V: float, m: float) -> dict[str, float]:
    """Transition-damped Maxwell model whose asymptotic crush is C (section 7.1, Eqs. 16-18)."""
    omega = cf.maxwell_transition_omega(C, V)
    k, c = cf.maxwell_transition_from_omega(omega, m)
    return {"k": k, "c": c, "omega": omega}


def maxwell_fit(t: np.ndarray, x: np.ndarray, V: float, m: float) -> dict[str, float]:
    """Complete Maxwell model by fitting Eq. (19) to a measured crush x(t), V0 held fixed.

    Least squares on the roots (a, b) (section 7.2), then c = m (a^2 + b^2)/(-2a), k = -2ac.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    C, i = float(np.max(x)), int(np.argmax(x))
    guess = maxwell_transition(C, V, m)
    w = guess["omega"]

    def model(p):
        a, b = -np.exp(p[0]), np.exp(p[1])
        d2 = 2 * a * V / (a**2 + b**2)
        d1 = (V - a * d2) / b
        return -d2 + np.exp(a * t) * (d1 * np.sin(b * t) + d2 * np.cos(b * t))  # Eq. (19)

    start = [np.log(0.4 * w), np.log(np.pi / (2 * max(t[i], 1e-3)))]
    sol = least_squares(lambda p: model(p) - x, start, x_scale=1.0)
    a, b = -np.exp(sol.x[0]), np.exp(sol.x[1])
    k, c = cf.maxwell_from_roots(a, b, m)
    return {"k": k, "c": c, "a": a, "b": b, "rms": float(np.sqrt(np.mean(sol.fun**2)))}
