"""Driveline: 7-speed automatic transmission, torque converter at launch, final drive, PM two-speed box.

Topology (paper Fig. 8, post-transmission PM): engine -> converter -> transmission -> transfer case (the
PM joins here through its two-speed box) -> propshafts/differentials (final drive) -> wheels. The 6x6
split through the transfer cases is ideal in speed, so the whole driveline is one equivalent path.

Torque losses are power-direction aware (paper §3.2: "non-power-conserving transformers"):
output = input * ratio * eta when power flows forward, input * ratio / eta when it flows back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hhv_nlp.models import mathops as mo
from hhv_nlp.models.torque_converter import TorqueConverter

CONVERTER_FLOOR_EPS = 2.0  # [rad/s] rounding of the converter's engine-speed floors (idle, last speed ratio)
DIRECTION_EPS_NM = 2.0  # [N m] rounding of a locked gear's direction switch when the engine absorbs torque


def transmit(T_in, ratio, eta):
    """Output torque [N m] of a gear stage for input torque ``T_in``, direction aware (continuous, kinked at 0)."""
    return mo.if_else(T_in >= 0, T_in * ratio * eta, T_in * ratio / eta)


def required_input(T_out, ratio, eta):
    """Input torque [N m] a gear stage needs to deliver ``T_out`` (the inverse of :func:`transmit`)."""
    return mo.if_else(T_out >= 0, T_out / (ratio * eta), T_out * eta / ratio)


def rounded_required_input(T_out, ratio, eta, eps_nm: float = DIRECTION_EPS_NM):
    """:func:`required_input` with its kink at zero output torque rounded over ``eps_nm`` [N m] (symbolic or
    numeric): the forward line for the smooth positive part P of ``T_out``, the backward line for the rest,

        T_in = P / (ratio eta) + (T_out - P) eta / ratio,   P = smooth_max(T_out, 0, eps).

    It differs from :func:`required_input` by (1 / eta - eta) P_err / ratio, P_err = P - max(T_out, 0) <= eps / 2
    (0.05 N m at zero for eta = 0.95), and is what a locked gear's engine sees when the engine may absorb torque
    (fuel cut on overrun): the simulation, the DP and the NLPs evaluate the same expression."""
    P = mo.smooth_max(T_out, 0.0, eps_nm)
    return P / (ratio * eta) + (T_out - P) * eta / ratio


def rounded_transmit(T_in, ratio, eta, eps_nm: float = DIRECTION_EPS_NM):
    """The exact inverse of :func:`rounded_required_input`: the output torque [N m] whose rounded input is
    ``T_in``. With P the smooth positive part of the output, P^2 - T_out P = eps^2 / 4, the input is
    a P - b eps^2 / (4 P) (a = 1 / (ratio eta), b = eta / ratio), so P = (T_in + sqrt(T_in^2 + a b eps^2)) / (2 a)
    and T_out = P - eps^2 / (4 P). P is computed as b eps^2 / (2 (sqrt(T_in^2 + a b eps^2) - T_in)), the same
    value without cancellation where it is used, on the absorbing side (T_in < 0)."""
    a, b = 1.0 / (ratio * eta), eta / ratio
    P = b * eps_nm * eps_nm / (2.0 * (mo.sqrt(T_in * T_in + a * b * eps_nm * eps_nm) - T_in))
    return P - eps_nm * eps_nm / (4.0 * P)


def turbine_torque(T_out, ratio, eta, converter, absorbs: bool):
    """Transmission-input (turbine) torque [N m] for output torque ``T_out`` in a gear of ``ratio`` and ``eta``: in
    a ``converter`` gear max(T_out, 0) / (ratio eta) (an open converter passes no drag); in a locked one
    :func:`rounded_required_input` where the engine ``absorbs`` torque (fuel cut), else T_out / (ratio eta) (T_out
    is then >= 0, and the expression stays smooth). ``converter``: a bool (one gear, symbolic or numeric) or a
    bool array (numeric, per element)."""
    forward = T_out / (ratio * eta)
    locked = rounded_required_input(T_out, ratio, eta) if absorbs else forward
    if isinstance(converter, bool):
        return mo.fmax(T_out, 0.0) / (ratio * eta) if converter else locked
    return np.where(converter, np.maximum(T_out, 0.0) / (ratio * eta), locked)


@dataclass(frozen=True)
class Driveline:
    """Gear data of the truck (vehicle file, paper appendix) and the launch/lock-up logic.

    Parameters
    ----------
    gear_ratios, gear_efficiencies : transmission, gear 1..7 [-].
    final_drive_ratio, final_drive_efficiency : propshafts/differentials [-].
    wheel_radius_m : dynamic rolling radius.
    converter : torque converter curves; the converter is open in gear 1 and locked in gears >= 2.
    engine_inertia_kg_m2 : engine, flywheel and converter pump; accelerated with the locked driveline.
    """

    gear_ratios: tuple[float, ...]
    gear_efficiencies: tuple[float, ...]
    final_drive_ratio: float
    final_drive_efficiency: float
    wheel_radius_m: float
    converter: TorqueConverter
    engine_inertia_kg_m2: float = 1.5
    converter_gears: tuple[int, ...] = (1,)

    @property
    def n_gears(self) -> int:
        return len(self.gear_ratios)

    def ratio(self, gear):
        """Transmission ratio for gear number(s) 1..n (numpy arrays allowed)."""
        return np.asarray(self.gear_ratios)[np.asarray(gear) - 1]

    def efficiency(self, gear):
        return np.asarray(self.gear_efficiencies)[np.asarray(gear) - 1]

    def propshaft_speed(self, v):
        """Transmission output / transfer-case speed [rad/s] at vehicle speed ``v`` [m/s]."""
        return v / self.wheel_radius_m * self.final_drive_ratio

    def propshaft_torque_demand(self, F_wheel):
        """Torque at the transfer case [N m] that meets tractive force ``F_wheel`` [N] through the final drive."""
        return required_input(F_wheel * self.wheel_radius_m, self.final_drive_ratio, self.final_drive_efficiency)

    def engine_operating_point(self, v, a, T_out, gear, idle_speed_rad_s, accessory_power_w, absorbs: bool = False):
        """Engine speed [rad/s] and brake torque [N m] that deliver ``T_out`` at the transmission output (>= 0
        unless ``absorbs``, the fuel-cut engine: :meth:`engine_point_in_gear`).

        Numeric (numpy) use: ``v``, ``a``, ``T_out`` and ``gear`` broadcast together. In converter gears the
        engine speed follows the converter (never below idle; converter creep surplus at idle is neglected,
        as if the transmission went to neutral-at-stop); in locked gears it equals the turbine speed and the
        engine also accelerates its own inertia. At standstill the engine idles in neutral. Accessories draw
        ``accessory_power_w`` from the engine at every point.

        Returns
        -------
        w_e, T_e, locked : engine speed, brake torque, and whether the converter is locked (bool array).
        """
        v, a, T_out, gear = np.broadcast_arrays(np.asarray(v, float), np.asarray(a, float),
                                                np.asarray(T_out, float), np.asarray(gear))
        w_e = np.empty(v.shape)
        T_e = np.empty(v.shape)
        # one gear at a time: the converter tables (the expensive part) are evaluated only where it is open
        for g in np.unique(gear):
            m = gear == g
            w_e[m], T_e[m] = self.engine_point_in_gear(self.propshaft_speed(v[m]), self.propshaft_speed(a[m]),
                                                       T_out[m], int(g), idle_speed_rad_s, 0.0, absorbs)
        moving = v > 1e-3
        locked = ~np.isin(gear, self.converter_gears)
        w_e = np.where(moving, w_e, idle_speed_rad_s)
        T_e = np.where(moving, T_e, 0.0)
        T_e = T_e + accessory_power_w / np.maximum(w_e, 1.0)
        return w_e, T_e, locked & moving


    def engine_point_in_gear(self, w_prop, alpha_prop, T_out, gear: int, idle_speed_rad_s, accessory_power_w,
                             absorbs: bool = False):
        """Engine speed [rad/s] and brake torque [N m] in one gear while moving, symbolic or numeric.

        ``w_prop``, ``alpha_prop``: propshaft speed [rad/s] and angular acceleration [rad/s^2]; ``T_out`` the
        torque at the transmission output [N m]. In a converter gear the engine speed follows the converter's
        explicit inverse, floored at idle and at the table's last speed ratio (efficiency SR * TR stays <= 1);
        converter creep surplus at idle is neglected, and so is the drag an open converter passes (``T_out`` below
        zero counts as zero). In a locked gear the engine speed is the turbine speed, the engine also accelerates
        its own inertia. ``absorbs`` (the fuel-cut engine, :func:`hhv_nlp.models.engine_path.lowest_share`): a
        negative ``T_out`` reaches the engine through the gear with the power flowing back, the direction switch
        rounded (:func:`rounded_required_input`); else ``T_out`` is >= 0 (the engine path never absorbs torque)
        and the forward relation is written without the switch. Accessories add ``accessory_power_w`` / w_e.
        """
        i_g = self.gear_ratios[gear - 1]
        w_t = w_prop * i_g
        T_t = turbine_torque(T_out, i_g, self.gear_efficiencies[gear - 1], gear in self.converter_gears, absorbs)
        if gear in self.converter_gears:
            tc = self.converter
            # floors rounded over CONVERTER_FLOOR_EPS (C-infinity for the NLPs; at most eps/2 above the kinked max)
            w_e = mo.smooth_max(mo.smooth_max(tc.engine_speed(w_t, T_t), idle_speed_rad_s, CONVERTER_FLOOR_EPS),
                                w_t / tc.max_speed_ratio, CONVERTER_FLOOR_EPS)
            sr = mo.fmin(mo.fmax(w_t / w_e, 0.0), tc.max_speed_ratio)
            T_e = T_t / tc.torque_ratio_at(sr)
        else:
            w_e = w_t
            T_e = T_t + self.engine_inertia_kg_m2 * alpha_prop * i_g
        return w_e, T_e + accessory_power_w / mo.fmax(w_e, 1.0)

# ----------------------------------------------------------------------------------------------------------
# Forward (engine-to-wheel) relations, symbolic or numeric: used by the performance NLPs and the forward
# full-throttle simulation. They are the same physics as engine_operating_point, written in the forward
# direction (the engine drives, so every stage multiplies by its efficiency).

def gear_equivalent_mass(dl: Driveline, m_eq_kg: float, gear: int) -> float:
    """Equivalent mass [kg] in a locked gear: the engine inertia reflected to the road through the gears
    (its torque J_e alpha_e passes the same efficiencies as the engine torque)."""
    if gear in dl.converter_gears:
        return m_eq_kg
    i = dl.gear_ratios[gear - 1] * dl.final_drive_ratio
    eta = dl.gear_efficiencies[gear - 1] * dl.final_drive_efficiency
    return m_eq_kg + dl.engine_inertia_kg_m2 * i * i * eta / dl.wheel_radius_m**2


def engine_speed_locked(dl: Driveline, v, gear: int):
    """Engine speed [rad/s] in a locked gear at vehicle speed ``v`` [m/s]."""
    return v / dl.wheel_radius_m * dl.final_drive_ratio * dl.gear_ratios[gear - 1]


def wheel_force_from_turbine(dl: Driveline, T_turbine, gear: int):
    """Tractive force [N] from transmission-input torque ``T_turbine`` >= 0 (forward power flow)."""
    g = gear - 1
    return (T_turbine * dl.gear_ratios[g] * dl.gear_efficiencies[g] * dl.final_drive_ratio
            * dl.final_drive_efficiency / dl.wheel_radius_m)


def converter_match(dl: Driveline, v, w_e, pump_torque, gear: int = 1):
    """Open converter in ``gear``: residual of the pump-torque balance (zero at the operating point) and the
    turbine torque [N m]. ``pump_torque`` is what the engine delivers to the pump at speed ``w_e``.

    residual = (w_e / K(SR))^2 - pump_torque,  SR = w_t / w_e,  T_t = TR(SR) pump_torque.
    """
    w_t = engine_speed_locked(dl, v, gear)
    sr = w_t / w_e
    tc = dl.converter
    return (w_e / tc.capacity_factor_at(sr)) ** 2 - pump_torque, tc.torque_ratio_at(sr) * pump_torque, sr
