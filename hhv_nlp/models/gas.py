"""Nitrogen as a real gas: Benedict-Webb-Rubin equation of state (paper eq. 3) and consistent caloric properties.

p = R T / v + (B0 R T - A0 - C0 / T^2) / v^2 + (b R T - a) / v^3 + a alpha / v^6
    + c (1 + gamma / v^2) exp(-gamma / v^2) / (v^3 T^2)

Constants: Cooper & Goldfrank (1967), SI per kg. The caloric properties follow from the same equation, so that
energy is conserved exactly by the accumulator equations:

* c_v(T, v) = c_v0(T) - T int_v^inf (d2p/dT2)_v dv'
            = c_v0(T) + 6 C0 / (T^3 v) - 3 c / (gamma T^3) [2 - (2 + u) e^-u],   u = gamma / v^2
* s(T, v) - s_ref = int c_v0 / T dT + R ln v - (B0 R + 2 C0 / T^3) / v - b R / (2 v^2)
                   + c / (gamma T^3) [2 - (2 + u) e^-u]
* u(T, v) - u_ref = int c_v0 dT - (A0 + 3 C0 / T^2) / v - a / (2 v^2) + a alpha / (5 v^5)
                   + 3 c / (2 gamma T^2) [2 - (2 + u) e^-u]

The ideal-gas part is the rigid-rotor, harmonic-oscillator nitrogen molecule (vibrational temperature 3353 K),
c_v0 = R [5/2 + (th/T)^2 e^(th/T) / (e^(th/T) - 1)^2]; it is independent of the reference data used in tests.
"""

from __future__ import annotations

from dataclasses import dataclass

from hhv_nlp.models import mathops as mo


@dataclass(frozen=True)
class BWRConstants:
    R: float = 296.80  # J/kg/K
    A0: float = 153.97  # Pa m^6/kg^2
    B0: float = 1.6349e-3  # m^3/kg
    C0: float = 7.6064e5  # Pa m^6 K^2/kg^2
    a: float = 6.8676e-2  # Pa m^9/kg^3
    b: float = 2.5251e-6  # m^6/kg^2
    c: float = 2526.1  # Pa m^9 K^2/kg^3
    alpha: float = 1.3262e-8  # m^9/kg^3
    gamma: float = 9.5572e-6  # m^6/kg^2
    theta_vib_k: float = 3353.0  # N2 vibrational temperature


NITROGEN = BWRConstants()


def pressure(T, v, g: BWRConstants = NITROGEN):
    """Gas pressure [Pa] at temperature ``T`` [K] and specific volume ``v`` [m^3/kg]."""
    v2 = v * v
    v3 = v2 * v
    e = mo.exp(-g.gamma / v2)
    return (g.R * T / v + (g.B0 * g.R * T - g.A0 - g.C0 / (T * T)) / v2 + (g.b * g.R * T - g.a) / v3
            + g.a * g.alpha / (v3 * v3) + g.c * (1.0 + g.gamma / v2) * e / (v3 * T * T))


def dp_dT(T, v, g: BWRConstants = NITROGEN):
    """(dp/dT) at constant specific volume [Pa/K]."""
    v2 = v * v
    v3 = v2 * v
    e = mo.exp(-g.gamma / v2)
    return (g.R / v + (g.B0 * g.R + 2.0 * g.C0 / T**3) / v2 + g.b * g.R / v3
            - 2.0 * g.c * (1.0 + g.gamma / v2) * e / (v3 * T**3))


def _bracket(v, g: BWRConstants):
    u = g.gamma / (v * v)
    return 2.0 - (2.0 + u) * mo.exp(-u)


def cv_ideal(T, g: BWRConstants = NITROGEN):
    """Ideal-gas c_v0(T) [J/kg/K]: translation + rotation + one harmonic vibrational mode."""
    x = g.theta_vib_k / T
    ex = mo.exp(x)
    return g.R * (2.5 + x * x * ex / ((ex - 1.0) ** 2))


def _ideal_entropy_T(T, g: BWRConstants):
    """int c_v0 / T dT (reference at T -> 0 of the vibrational part) [J/kg/K]."""
    x = g.theta_vib_k / T
    return g.R * (2.5 * mo.log(T) + x / (mo.exp(x) - 1.0) - mo.log(1.0 - mo.exp(-x)))


def _ideal_energy_T(T, g: BWRConstants):
    """int c_v0 dT [J/kg]."""
    x = g.theta_vib_k / T
    return g.R * (2.5 * T + g.theta_vib_k / (mo.exp(x) - 1.0))


def cv(T, v, g: BWRConstants = NITROGEN):
    """Real-gas c_v [J/kg/K], consistent with :func:`pressure`."""
    return cv_ideal(T, g) + 6.0 * g.C0 / (T**3 * v) - 3.0 * g.c / (g.gamma * T**3) * _bracket(v, g)


def entropy(T, v, g: BWRConstants = NITROGEN):
    """Specific entropy [J/kg/K] up to a constant."""
    return (_ideal_entropy_T(T, g) + g.R * mo.log(v) - (g.B0 * g.R + 2.0 * g.C0 / T**3) / v
            - g.b * g.R / (2.0 * v * v) + g.c / (g.gamma * T**3) * _bracket(v, g))


def internal_energy(T, v, g: BWRConstants = NITROGEN):
    """Specific internal energy [J/kg] up to a constant."""
    return (_ideal_energy_T(T, g) - (g.A0 + 3.0 * g.C0 / (T * T)) / v - g.a / (2.0 * v * v)
            + g.a * g.alpha / (5.0 * v**5) + 3.0 * g.c / (2.0 * g.gamma * T * T) * _bracket(v, g))


def specific_volume(T, p, g: BWRConstants = NITROGEN, iterations: int = 40):
    """Specific volume [m^3/kg] at (T [K], p [Pa]), numeric Newton iteration from the ideal-gas guess."""
    import numpy as np

    T = np.asarray(T, float)
    p = np.asarray(p, float)
    v = g.R * T / p
    for _ in range(iterations):
        f = pressure(T, v, g) - p
        h = 1e-7 * v
        dfdv = (pressure(T, v + h, g) - pressure(T, v - h, g)) / (2 * h)
        step = f / dfdv
        v = np.maximum(v - step, 0.3 * v)
        if np.all(np.abs(step) < 1e-13 * v):
            break
    return v
