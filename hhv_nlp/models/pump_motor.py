"""Variable-displacement axial piston pump/motor (paper §4.2, eqs. 4-9) and its two-speed box.

Eqs. (6)-(9) are written as efficiencies and are singular at x -> 0. Multiplying them out gives the same
model in additive, finite form (derivation in docs/models.md). With x = x+ - x- (x+, x- >= 0, |x| = x+ + x-):

  shaft torque (positive = motoring, delivered to the driveline)
    T = (D/2pi) [ x dp - e (C_v mu n + C_f dp) - C_h |x|^3 sigma^2 dp ]
  flow out of the high-pressure side (positive = motoring, drawn from the accumulator)
    Q = (D/2pi) [ x w + |x| w dp / beta ] + e [ (D/2pi) C_s dp / (mu c) + C_st (D/2pi)^(2/3) sqrt(2 dp / rho) / c ]

with S = mu n / dp, sigma = n (D/2pi)^(1/3) / sqrt(2 dp / rho) and n = c w. The speed in the dimensionless
groups is taken in rev/min (c = 60 / 2pi): with the appendix coefficients in SI the laminar leakage alone
would be 13 % at 200 bar and 200 rad/s, not the "relatively high" efficiency the paper describes; with rev/min
the map peaks at about 94 % (docs/models.md, Fig. pm_efficiency). ``e`` = 1 when the unit is engaged; a
declutched, isolated unit (e = 0, x = 0) has no loss.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hhv_nlp.models import mathops as mo

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class PumpMotorParams:
    """Loss coefficients and fluid properties (vehicle file).

    Attributes
    ----------
    C_s, C_st, C_v, C_f, C_h : laminar leakage, turbulent leakage, viscous, friction, hydrodynamic [-].
    bulk_modulus_pa : fluid bulk modulus beta.
    viscosity_pa_s : dynamic viscosity mu.
    density_kg_m3 : fluid density rho.
    group_speed_factor : n = factor * w in the dimensionless groups (60/2pi: rev/min).
    speed_limit_rpm_ref, speed_limit_displacement_ref_l : maximum shaft speed at a reference displacement;
        the limit scales as D^(-1/3) (geometric similarity at equal piston speed).
    box_efficiency : two-speed box efficiency (each ratio) [-].
    """

    C_s: float = 3.647e-8
    C_st: float = 4.2e-4
    C_v: float = 1227.0
    C_f: float = 0.0384
    C_h: float = 0.05
    bulk_modulus_pa: float = 1.66e9
    viscosity_pa_s: float = 0.028
    density_kg_m3: float = 870.0
    group_speed_factor: float = 60.0 / TWO_PI
    speed_limit_rpm_ref: float = 3000.0
    speed_limit_displacement_ref_l: float = 0.38
    box_efficiency: float = 0.98


def max_speed(p: PumpMotorParams, displacement_m3):
    """Shaft speed limit [rad/s] of a unit of maximum displacement ``displacement_m3`` [m^3/rev]."""
    ref = p.speed_limit_displacement_ref_l * 1e-3
    return p.speed_limit_rpm_ref * np.pi / 30.0 * (ref / displacement_m3) ** (1.0 / 3.0)


def _groups(p: PumpMotorParams, D, w, dp):
    d = D / TWO_PI
    n = p.group_speed_factor * w
    jet = mo.sqrt(2.0 * mo.fmax(dp, 1.0) / p.density_kg_m3)  # orifice velocity sqrt(2 dp / rho) [m/s]
    sigma = n * d ** (1.0 / 3.0) / jet
    return d, n, jet, sigma


def shaft_torque(p: PumpMotorParams, D, x_plus, x_minus, w, dp, engaged=1.0):
    """PM shaft torque [N m] (positive motoring) for displacement parts ``x_plus``, ``x_minus`` in [0, 1].

    ``D`` [m^3/rev], ``w`` shaft speed [rad/s] >= 0, ``dp`` pressure difference across the unit [Pa] > 0.
    """
    d, n, _, sigma = _groups(p, D, w, dp)
    ax = x_plus + x_minus
    return d * ((x_plus - x_minus) * dp - engaged * (p.C_v * p.viscosity_pa_s * n + p.C_f * dp)
                - p.C_h * ax**3 * sigma**2 * dp)


def stroke_for_torque(p: PumpMotorParams, D, T_shaft, w, dp, iterations: int = 30):
    """Signed stroke x in [-1, 1] whose shaft torque (engaged unit) is ``T_shaft`` [N m] at (w, dp), numeric.

    The torque is a monotone cubic in x on each side of zero; Newton with the analytic derivative from the
    loss-free guess, clipped to full stroke (where the request is beyond the unit, it saturates). Broadcasts.
    """
    d = D / TWO_PI
    n = p.group_speed_factor * np.asarray(w, float)
    sigma2 = (n * d ** (1.0 / 3.0)) ** 2 / (2.0 * np.maximum(dp, 1.0) / p.density_kg_m3)
    loss = p.C_v * p.viscosity_pa_s * n + p.C_f * dp
    T_shaft = np.asarray(T_shaft, float)
    x = np.clip(T_shaft / (d * dp), -1.0, 1.0)
    for _ in range(iterations):
        ax = np.abs(x)
        g = d * (x * dp - loss - p.C_h * ax**3 * sigma2 * dp) - T_shaft
        dg = d * (dp - 3.0 * p.C_h * ax**2 * sigma2 * dp * np.sign(x))
        x_new = np.clip(x - g / dg, -1.0, 1.0)
        done = np.all(np.abs(x_new - x) < 1e-13)
        x = x_new
        if done:
            break
    return np.where(T_shaft == 0, 0.0, x)


def flow_out(p: PumpMotorParams, D, x_plus, x_minus, w, dp, engaged=1.0):
    """Flow drawn from the high-pressure side [m^3/s] (positive motoring, negative pumping)."""
    d, _, jet, _ = _groups(p, D, w, dp)
    ax = x_plus + x_minus
    c = p.group_speed_factor
    leak = d * p.C_s * dp / (p.viscosity_pa_s * c) + p.C_st * d ** (2.0 / 3.0) * jet / c
    return d * ((x_plus - x_minus) * w + ax * w * dp / p.bulk_modulus_pa) + engaged * leak


def efficiency(p: PumpMotorParams, D, x, w, dp):
    """Overall efficiency [-] at signed displacement fraction ``x`` (numeric only; mechanical vs hydraulic power).

    Motoring: T w / (Q dp); pumping: -Q dp / (-T w). Where the unit absorbs power on both sides the efficiency
    is reported as 0.
    """
    x = np.asarray(x, float)
    xp, xm = np.maximum(x, 0.0), np.maximum(-x, 0.0)
    T = shaft_torque(p, D, xp, xm, w, dp)
    Q = flow_out(p, D, xp, xm, w, dp)
    mech, hyd = T * w, Q * dp
    with np.errstate(divide="ignore", invalid="ignore"):
        eta = np.where(x > 0, mech / hyd, hyd / mech)
    return np.where((eta > 0) & np.isfinite(eta), eta, 0.0)


def box_selection(p: PumpMotorParams, D, w_prop, high_ratio):
    """Two-speed box (numeric): ratio engaged and PM speed for propshaft speed ``w_prop`` [rad/s].

    The high ratio (``high_ratio`` > 1) while the PM stays under its speed limit, then ratio 1, then
    declutched (ratio 0, PM at rest). Returns (ratio, pm_gear, w_pm) with pm_gear 2 = high, 1 = low, 0 = off.
    """
    w_prop = np.asarray(w_prop, float)
    w_lim = max_speed(p, D)
    high = high_ratio * w_prop <= w_lim
    low = ~high & (w_prop <= w_lim)
    ratio = np.where(high, high_ratio, np.where(low, 1.0, 0.0))
    gear = np.where(high, 2, np.where(low, 1, 0))
    return ratio, gear, ratio * w_prop
