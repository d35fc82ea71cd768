"""Closed forms of the reference paper, each written once and cited by equation number.

Reference: "Development of lumped-parameter mathematical models for a vehicle localized
impact", J. Mech. Sci. Technol., 2011 (``shared/reference/lumped-vehicle-impact-2011.txt``).

Every model is a mass ``m`` [kg] that meets the obstacle at ``t = 0`` with velocity ``v``
[m/s] (positive toward the obstacle), all elements undeflected.  Responses return the crush
(displacement of the mass past first contact) ``x`` [m], its velocity [m/s] and acceleration
[m/s^2], positive toward the obstacle, so a deceleration is negative.  Stiffness ``k`` [N/m],
damping ``c`` [N s/m], frequencies ``f`` [Hz], ``omega`` [rad/s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ArrayLike = float | np.ndarray


@dataclass(frozen=True)
class Response:
    """Crush x [m], velocity v [m/s], acceleration a [m/s^2] at the requested times."""

    x: np.ndarray
    v: np.ndarray
    a: np.ndarray


# ---------------------------------------------------------------------------------------------
# Spring-mass model (paper section 5.2, Eqs. 1-7)
# ---------------------------------------------------------------------------------------------
def spring_mass_omega(k: float, m: float) -> float:
    """Circular natural frequency omega_e = sqrt(k/m) [rad/s] (Eq. 6)."""
    return float(np.sqrt(k / m))


def spring_mass_response(t: ArrayLike, k: float, m: float, v: float) -> Response:
    """Eqs. (1)-(3): a = -V w sin(w t), v = V cos(w t), x = V/w sin(w t)."""
    t = np.asarray(t, dtype=float)
    w = spring_mass_omega(k, m)
    return Response(v / w * np.sin(w * t), v * np.cos(w * t), -v * w * np.sin(w * t))


def spring_mass_max_crush(k: float, m: float, v: float) -> tuple[float, float]:
    """(C, t_m): C = V/w (Eq. 4) at t_m = pi/(2 w) (Eq. 5)."""
    w = spring_mass_omega(k, m)
    return v / w, np.pi / (2 * w)


def spring_mass_stiffness(C: float, v: float, m: float) -> float:
    """k = V^2 m / C^2 [N/m] (Eq. 7), the spring that stops ``m`` from ``v`` in crush ``C``."""
    return v**2 / C**2 * m


# ---------------------------------------------------------------------------------------------
# Kelvin model (spring and damper in parallel; paper sections 3 and 5.1)
# ---------------------------------------------------------------------------------------------
def kelvin_stiffness(f: float, m: float) -> float:
    """k = 4 pi^2 f^2 m [N/m] (section 3), from the structural natural frequency f [Hz]."""
    return 4 * np.pi**2 * f**2 * m


def kelvin_damping(f: float, zeta: float, m: float) -> float:
    """c = 4 pi f zeta m [N s/m] (section 3), zeta the damping factor [-]."""
    return 4 * np.pi * f * zeta * m


def kelvin_zeta(k: float, c: float, m: float) -> float:
    """Damping factor zeta = c / (2 sqrt(k m)) [-] (the inverse of the two formulas above)."""
    return c / (2 * np.sqrt(k * m))


def kelvin_response(t: ArrayLike, k: float, c: float, m: float, v: float) -> Response:
    """Free response of m x'' + c x' + k x = 0, x(0) = 0, x'(0) = v, for any damping factor."""
    t = np.asarray(t, dtype=float)
    wn = np.sqrt(k / m)
    zeta = kelvin_zeta(k, c, m)
    if np.isclose(zeta, 1.0, rtol=1e-12, atol=0):
        e = np.exp(-wn * t)
        x = v * t * e
        xd = v * (1 - wn * t) * e
    elif zeta < 1:
        wd = wn * np.sqrt(1 - zeta**2)
        s = zeta * wn
        e = np.exp(-s * t)
        x = v / wd * e * np.sin(wd * t)
        xd = v * e * (np.cos(wd * t) - s / wd * np.sin(wd * t))
    else:
        r = wn * np.sqrt(zeta**2 - 1)
        s1, s2 = -zeta * wn + r, -zeta * wn - r
        x = v / (s1 - s2) * (np.exp(s1 * t) - np.exp(s2 * t))
        xd = v / (s1 - s2) * (s1 * np.exp(s1 * t) - s2 * np.exp(s2 * t))
    return Response(x, xd, -(c * xd + k * x) / m)


def kelvin_max_crush(k: float, c: float, m: float, v: float) -> tuple[float, float]:
    """(C, t_m) of the Kelvin model: the first zero of its velocity.

    Under-damped: t_m = atan(w_d / (zeta w_n)) / w_d; critically damped: t_m = 1/w_n;
    over-damped: t_m = ln(s2/s1) / (s1 - s2) with s1,2 = -zeta w_n +/- w_n sqrt(zeta^2 - 1).
    """
    wn = np.sqrt(k / m)
    zeta = kelvin_zeta(k, c, m)
    if np.isclose(zeta, 1.0, rtol=1e-12, atol=0):
        t_m = 1 / wn
    elif zeta < 1:
        wd = wn * np.sqrt(1 - zeta**2)
        t_m = np.arctan2(wd, zeta * wn) / wd
    else:
        r = wn * np.sqrt(zeta**2 - 1)
        s1, s2 = -zeta * wn + r, -zeta * wn - r
        t_m = np.log(s2 / s1) / (s1 - s2)
    return float(kelvin_response(t_m, k, c, m, v).x), float(t_m)


# ---------------------------------------------------------------------------------------------
# Maxwell model (spring and damper in series; paper sections 6-7, Eqs. 8-19)
# ---------------------------------------------------------------------------------------------
def maxwell_discriminant(k: float, c: float, m: float) -> float:
    """Delta = (k/c)^2 - 4 k/m of the quadratic factor of Eq. (14) [1/s^2]."""
    return (k / c) ** 2 - 4 * k / m


def maxwell_roots(k: float, c: float, m: float) -> tuple[float, float]:
    """(a, b) of Eq. (14): a = -k/(2c); b = sqrt(|k/m - (k/(2c))^2|) [1/s]."""
    a = -k / (2 * c)
    return a, float(np.sqrt(abs(k / m - a**2)))


def transition_damping(k: float, m: float) -> float:
    """c* = sqrt(k m) / 2 [N s/m] (Eq. 16): Delta = 0; below c* the mass never rebounds."""
    return np.sqrt(k * m) / 2


def maxwell_final_crush(v: float, m: float, c: float) -> float:
    """Asymptotic crush V0 m / c [m] (Eq. 17), reached when Delta >= 0."""
    return v * m / c


def maxwell_constants(k: float, c: float, m: float, v: float) -> tuple[float, float, float]:
    """(d0, d1, d2) of Eq. (15) for Delta < 0: d2 = 2 a v/(a^2+b^2), d1 = (v - a d2)/b, d0 = -d2."""
    a, b = maxwell_roots(k, c, m)
    d2 = 2 * a * v / (a**2 + b**2)
    return -d2, (v - a * d2) / b, d2


def maxwell_response(t: ArrayLike, k: float, c: float, m: float, v: float) -> Response:
    """Crush of the Maxwell model, x(0) = 0, x'(0) = v, x''(0) = 0.

    Delta < 0: Eq. (15) with the constants of :func:`maxwell_constants` (Eq. 19 is the same
    formula with them substituted).  Delta = 0: Eq. (18), x = v/w [2 - (w t + 2) e^(-w t)].
    Delta > 0: real roots s1,2 = a +/- b, x = A/s1 (e^(s1 t) - 1) + B/s2 (e^(s2 t) - 1) with
    A = -s2 v/(s1 - s2), B = s1 v/(s1 - s2).
    """
    t = np.asarray(t, dtype=float)
    a, b = maxwell_roots(k, c, m)
    delta = maxwell_discriminant(k, c, m)
    if np.isclose(delta, 0.0, atol=1e-12 * (k / c) ** 2):
        w = -a
        e = np.exp(-w * t)
        x = v / w * (2 - (w * t + 2) * e)
        xd = v * (1 + w * t) * e
        xdd = -v * w**2 * t * e
    elif delta < 0:
        d0, d1, d2 = maxwell_constants(k, c, m, v)
        e = np.exp(a * t)
        sn, cs = np.sin(b * t), np.cos(b * t)
        x = d0 + e * (d1 * sn + d2 * cs)
        p, q = a * d1 - b * d2, a * d2 + b * d1
        xd = e * (p * sn + q * cs)
        xdd = e * ((a * p - b * q) * sn + (a * q + b * p) * cs)
    else:
        s1, s2 = a + b, a - b
        A, B = -s2 * v / (s1 - s2), s1 * v / (s1 - s2)
        x = A / s1 * (np.exp(s1 * t) - 1) + B / s2 * (np.exp(s2 * t) - 1)
        xd = A * np.exp(s1 * t) + B * np.exp(s2 * t)
        xdd = A * s1 * np.exp(s1 * t) + B * s2 * np.exp(s2 * t)
    return Response(x, xd, xdd)


def maxwell_max_crush(k: float, c: float, m: float, v: float) -> tuple[float, float]:
    """(C, t_m): the first zero of the Maxwell model's velocity.

    For Delta < 0 the velocity is e^(a t) (P sin bt + Q cos bt) with P = a d1 - b d2 and Q = v,
    so t_m = atan2(Q, -P)/b.  For Delta >= 0 there is no maximum at a finite time: returns the
    final crush of Eq. (17) and ``inf``.
    """
    if maxwell_discriminant(k, c, m) >= 0:
        return maxwell_final_crush(v, m, c), float("inf")
    a, b = maxwell_roots(k, c, m)
    _, d1, d2 = maxwell_constants(k, c, m, v)
    t_m = np.arctan2(v, -(a * d1 - b * d2)) / b
    return float(maxwell_response(t_m, k, c, m, v).x), float(t_m)


def maxwell_from_roots(a: float, b: float, m: float) -> tuple[float, float]:
    """(k, c) from the fitted roots of Eq. (19) (section 7.2): c = m (a^2+b^2)/(-2a), k = -2 a c."""
    c = m * (a**2 + b**2) / (-2 * a)
    return -2 * a * c, c


def maxwell_transition_omega(C: float, v: float) -> float:
    """omega [rad/s] of the transition-damped Maxwell model whose asymptotic crush is C.

    Eq. (18) tends to 2 v / omega, so omega = 2 v / C (section 7.1).
    """
    return 2 * v / C


def maxwell_transition_from_omega(omega: float, m: float) -> tuple[float, float]:
    """(k, c*) = (omega^2 m, sqrt(k m)/2) (section 7.1 with Eq. 16)."""
    k = omega**2 * m
    return k, transition_damping(k, m)
