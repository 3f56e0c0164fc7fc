"""The engine path of one interval, for every gear at once: operating points, feasible gears, the best gear.

The engine drives the transfer case through the torque converter (1st gear) or a locked gear. For a propshaft
torque the engine path must deliver, every gear's engine speed and torque follow from the driveline, and the
cheapest gear that can deliver it is the engine path's answer. Simulation, DP and both benchmark-NLP methods
use these functions on whole arrays (gears x intervals).
"""

from __future__ import annotations

import numpy as np

from hhv_nlp.models import mathops as mo
from hhv_nlp.models.driveline import rounded_transmit, transmit
from hhv_nlp.models.powertrain import Truck


def lowest_share(truck: Truck, gear: int, w_prop, alpha_prop):
    """Lowest propshaft torque [N m] the engine path delivers in ``gear`` (symbolic or numeric): where the
    engine sits at its :meth:`~hhv_nlp.models.engine.Engine.min_torque` (closed throttle with fuel cut on
    overrun, zero brake torque without), less what its own inertia and the accessories take. Never below zero
    without fuel cut (the engine path does not absorb torque), and zero in converter gears (an open converter
    passes no drag in this model). The friction brakes take whatever braking is beyond it: one rule for the
    simulation, DP and the NLPs."""
    dl, eng = truck.driveline, truck.engine
    if gear in dl.converter_gears:
        return 0.0 * w_prop
    i_g, eta_g = dl.gear_ratios[gear - 1], dl.gear_efficiencies[gear - 1]
    w_e = w_prop * i_g  # a locked gear: the turbine speed
    c = dl.engine_inertia_kg_m2 * alpha_prop * i_g + truck.accessory_power_w / mo.fmax(w_e, 1.0)
    if eng.fuel_cut_overrun:  # through the gear as the engine sees it (the rounded direction switch)
        return rounded_transmit(eng.min_torque(w_e, truck.engine_scale) - c, i_g, eta_g)
    return mo.fmax(transmit(-c, i_g, eta_g), 0.0)


def lowest_shares(truck: Truck, v_mean: np.ndarray, accel: np.ndarray) -> np.ndarray:
    """:func:`lowest_share` of every gear (G, N) at interval mean speeds ``v_mean`` and accelerations ``accel``."""
    dl = truck.driveline
    w_prop, alpha = dl.propshaft_speed(np.asarray(v_mean, float)), dl.propshaft_speed(np.asarray(accel, float))
    return np.vstack([np.broadcast_to(lowest_share(truck, g, w_prop, alpha), w_prop.shape)
                      for g in range(1, dl.n_gears + 1)])


def neutral_wins(truck: Truck, v_mean, T_prop, rate) -> np.ndarray:
    """Where neutral while moving (``truck.neutral_while_moving``) replaces a gear burning ``rate`` [g/s]: the truck
    moves, the engine path has nothing to deliver (``T_prop`` <= 0: the PM and the brakes cover the demand) and
    idling burns less (a gear wins a tie). The one rule of the rules, the DP and the envelope NLP."""
    if not truck.neutral_while_moving:
        return np.zeros(np.shape(rate), dtype=bool)
    return (np.asarray(T_prop) <= 0) & (np.asarray(v_mean) > 1e-3) & (neutral_point(truck)[2] < rate)


def engine_points_all_gears(truck: Truck, v_mean: np.ndarray, accel: np.ndarray, T_prop: np.ndarray):
    """Engine speed, torque, full-load torque and turbine speed for every gear (G, N) at interval mean speeds
    ``v_mean`` and accelerations ``accel`` (N,), for propshaft torque ``T_prop`` (N,) asked of the engine path:
    each gear delivers at least its :func:`lowest_share` (the brakes take the rest of a braking demand)."""
    w_e, T_e, T_max, w_in, _ = engine_points_and_shares(truck, v_mean, accel, T_prop)
    return w_e, T_e, T_max, w_in


def engine_points_and_shares(truck: Truck, v_mean: np.ndarray, accel: np.ndarray, T_prop: np.ndarray):
    """:func:`engine_points_all_gears` and the propshaft torque each gear's engine path delivers (G, N) [N m]."""
    dl = truck.driveline
    G = dl.n_gears
    gears = np.arange(1, G + 1)[:, None]
    v = np.broadcast_to(v_mean, (G, len(v_mean)))
    a = np.broadcast_to(accel, (G, len(v_mean)))
    share = np.maximum(np.asarray(T_prop, float)[None, :], lowest_shares(truck, v_mean, accel))
    w_e, T_e, _ = dl.engine_operating_point(v, a, share, gears, truck.engine.idle_speed_rad_s,
                                            truck.accessory_power_w, truck.engine.fuel_cut_overrun)
    w_in = dl.propshaft_speed(v) * dl.ratio(gears)
    T_max = truck.engine.max_torque(w_e, truck.engine_scale)
    moving = v > 1e-3
    return w_e, T_e, T_max, w_in, np.where(moving, share, 0.0)


def gear_feasibility(truck: Truck, w_e, T_e, T_max, w_in):
    """Per gear and interval: within speed limits (locked gears not below idle, none above high idle) and torque."""
    dl = truck.driveline
    gears = np.arange(1, dl.n_gears + 1)[:, None]
    locked = ~np.isin(gears, dl.converter_gears)
    speed_ok = (w_e <= truck.engine.high_idle_speed_rad_s) & (~locked | (w_in >= truck.engine.idle_speed_rad_s))
    return speed_ok & (T_e <= T_max)


def best_gear(truck: Truck, v_mean: np.ndarray, accel: np.ndarray, T_prop: np.ndarray):
    """(fuel rate [g/s], gear 1..n) of the most economical gear that can deliver ``T_prop`` per interval (inf and
    the first gear where none can); the fuel map is evaluated only where the gear can deliver. With
    ``truck.neutral_while_moving``, gear 0 (neutral, :func:`neutral_point`) where the engine path has nothing to
    deliver and idling is cheaper."""
    rate, gear, _, _ = best_gear_point(truck, v_mean, accel, T_prop)
    return rate, gear


def best_gear_point(truck: Truck, v_mean: np.ndarray, accel: np.ndarray, T_prop: np.ndarray):
    """:func:`best_gear` and that gear's engine speed [rad/s] and torque [N m]: (rate, gear, w_e, T_e)."""
    rate, gear, w_e, T_e, _ = best_gear_share(truck, v_mean, accel, T_prop)
    return rate, gear, w_e, T_e


def best_gear_share(truck: Truck, v_mean: np.ndarray, accel: np.ndarray, T_prop: np.ndarray):
    """:func:`best_gear_point` and the propshaft torque that gear's engine path delivers [N m]."""
    w_e, T_e, T_max, w_in, share = engine_points_and_shares(truck, v_mean, accel, T_prop)
    ok = gear_feasibility(truck, w_e, T_e, T_max, w_in)
    f = np.full(w_e.shape, np.inf)
    f[ok] = truck.engine.fuel_rate(w_e[ok], T_e[ok], truck.engine_scale)
    best = np.argmin(f, axis=0)
    cols = np.arange(f.shape[1])
    rate, gear, w_b, T_b, share_b = f[best, cols], best + 1, w_e[best, cols], T_e[best, cols], share[best, cols]
    neutral = neutral_wins(truck, v_mean, T_prop, rate)
    if neutral.any():
        w_n, T_n, f_n = neutral_point(truck)
        rate, gear = np.where(neutral, f_n, rate), np.where(neutral, 0, gear)
        w_b, T_b, share_b = np.where(neutral, w_n, w_b), np.where(neutral, T_n, T_b), np.where(neutral, 0.0, share_b)
    return rate, gear, w_b, T_b, share_b


def neutral_point(truck: Truck):
    """(engine speed [rad/s], brake torque [N m], fuel [g/s]) of the engine idling for the accessories (at a stop,
    or in neutral while moving); numbers or a symbolic engine scale."""
    eng = truck.engine
    w = eng.idle_speed_rad_s
    T = truck.accessory_power_w / w
    return w, T, eng.fuel_rate(w, T, truck.engine_scale)


def strongest_gear(truck: Truck, v_mean: np.ndarray, accel: np.ndarray, T_prop: np.ndarray) -> np.ndarray:
    """Gear 1..n (N,) within its speed limits with the largest full-load margin T_max - T_e for propshaft torque
    ``T_prop``: where no gear can deliver, the one that comes closest (the first gear where none is within its
    speed limits)."""
    w_e, T_e, T_max, w_in = engine_points_all_gears(truck, v_mean, accel, T_prop)
    speed_ok = gear_feasibility(truck, w_e, np.full_like(T_e, -np.inf), T_max, w_in)
    return np.argmax(np.where(speed_ok, T_max - T_e, -np.inf), axis=0) + 1
