"""The engine path of one interval, for every gear at once: operating points, feasible gears, the best gear.

The engine drives the transfer case through the torque converter (1st gear) or a locked gear. For a propshaft
torque the engine path must deliver, every gear's engine speed and torque follow from the driveline, and the
cheapest gear that can deliver it is the engine path's answer. Simulation, DP and both benchmark-NLP methods
use these functions on whole arrays (gears x intervals).
"""

from __future__ import annotations

import numpy as np

from hhv_nlp.models.powertrain import Truck


def engine_points_all_gears(truck: Truck, v_mean: np.ndarray, accel: np.ndarray, T_prop: np.ndarray):
    """Engine speed, torque, full-load torque and turbine speed for every gear (G, N) at interval mean speeds
    ``v_mean`` and accelerations ``accel`` (N,), for propshaft torque ``T_prop`` (N,) delivered by the engine path
    (negative demands are met by brakes: the engine delivers 0)."""
    dl = truck.driveline
    G = dl.n_gears
    gears = np.arange(1, G + 1)[:, None]
    v = np.broadcast_to(v_mean, (G, len(v_mean)))
    a = np.broadcast_to(accel, (G, len(v_mean)))
    w_e, T_e, _ = dl.engine_operating_point(v, a, np.maximum(T_prop, 0.0)[None, :], gears,
                                            truck.engine.idle_speed_rad_s, truck.accessory_power_w)
    w_in = dl.propshaft_speed(v) * dl.ratio(gears)
    T_max = truck.engine.max_torque(w_e, truck.engine_scale)
    return w_e, T_e, T_max, w_in


def gear_feasibility(truck: Truck, w_e, T_e, T_max, w_in):
    """Per gear and interval: within speed limits (locked gears not below idle, none above high idle) and torque."""
    dl = truck.driveline
    gears = np.arange(1, dl.n_gears + 1)[:, None]
    locked = ~np.isin(gears, dl.converter_gears)
    speed_ok = (w_e <= truck.engine.high_idle_speed_rad_s) & (~locked | (w_in >= truck.engine.idle_speed_rad_s))
    return speed_ok & (T_e <= T_max)


def best_gear(truck: Truck, v_mean: np.ndarray, accel: np.ndarray, T_prop: np.ndarray):
    """(fuel rate [g/s], gear 1..n) of the most economical gear that can deliver ``T_prop`` per interval (inf and
    the first gear where none can); the fuel map is evaluated only where the gear can deliver."""
    rate, gear, _, _ = best_gear_point(truck, v_mean, accel, T_prop)
    return rate, gear


def best_gear_point(truck: Truck, v_mean: np.ndarray, accel: np.ndarray, T_prop: np.ndarray):
    """:func:`best_gear` and that gear's engine speed [rad/s] and torque [N m]: (rate, gear, w_e, T_e)."""
    w_e, T_e, T_max, w_in = engine_points_all_gears(truck, v_mean, accel, T_prop)
    ok = gear_feasibility(truck, w_e, T_e, T_max, w_in)
    f = np.full(w_e.shape, np.inf)
    f[ok] = truck.engine.fuel_rate(w_e[ok], T_e[ok], truck.engine_scale)
    best = np.argmin(f, axis=0)
    cols = np.arange(f.shape[1])
    return f[best, cols], best + 1, w_e[best, cols], T_e[best, cols]


def strongest_gear(truck: Truck, v_mean: np.ndarray, accel: np.ndarray, T_prop: np.ndarray) -> np.ndarray:
    """Gear 1..n (N,) within its speed limits with the largest full-load margin T_max - T_e for propshaft torque
    ``T_prop``: where no gear can deliver, the one that comes closest (the first gear where none is within its
    speed limits)."""
    w_e, T_e, T_max, w_in = engine_points_all_gears(truck, v_mean, accel, T_prop)
    speed_ok = gear_feasibility(truck, w_e, np.full_like(T_e, -np.inf), T_max, w_in)
    return np.argmax(np.where(speed_ok, T_max - T_e, -np.inf), axis=0) + 1
