"""Backward-facing simulation over a drive cycle (task ``simulate``).

The cycle prescribes speed and grade; the road load gives the torque demand at the transfer case; the
controller chooses the gear (and, for the hybrid, the PM command); the engine operating point and fuel follow
from the models. Per-gear quantities are evaluated on whole arrays (all gears x all intervals) and only the
shift logic, which has memory, runs as a loop over time.
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from hhv_nlp.control.shift import select_gears
from hhv_nlp.cycles import Cycle
from hhv_nlp.models.powertrain import Truck
from hhv_nlp.results import Results


def engine_points_all_gears(truck: Truck, cycle: Cycle, T_prop: np.ndarray):
    """Engine speed, torque, full-load torque and turbine speed for every gear (G, N) at propshaft torque
    ``T_prop`` (N,) delivered by the engine path (negative demands are met by brakes: engine delivers 0)."""
    dl = truck.driveline
    G = dl.n_gears
    gears = np.arange(1, G + 1)[:, None]
    v = np.broadcast_to(cycle.v_mean, (G, cycle.n_intervals))
    a = np.broadcast_to(cycle.accel, (G, cycle.n_intervals))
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


def simulate_conventional(truck: Truck, cycle: Cycle, problem_name: str = "", quiet: bool = True) -> Results:
    """Conventional truck with the stock shift schedule; returns the schema of DESIGN §5."""
    t0 = time.perf_counter()
    N = cycle.n_intervals
    F = truck.wheel_force(cycle)
    T_prop = truck.driveline.propshaft_torque_demand(F)
    w_e, T_e, T_max, w_in = engine_points_all_gears(truck, cycle, T_prop)
    feasible = gear_feasibility(truck, w_e, T_e, T_max, w_in)
    moving = cycle.v_mean > 1e-3
    pedal = np.where(T_max > 0, np.maximum(T_e, 0.0) / np.maximum(T_max, 1e-6), 2.0)
    gears = select_gears(truck, moving, w_in, pedal, feasible)
    idx = gears - 1, np.arange(N)
    we, Te, Tm = w_e[idx], T_e[idx], T_max[idx]
    miss = Te > Tm + 1e-9
    Te = np.minimum(Te, Tm)
    fuel_rate = truck.engine.fuel_rate(we, Te, truck.engine_scale)
    if truck.engine.fuel_cut_overrun:
        fuel_rate = np.where((T_prop < 0) & (we > truck.engine.idle_speed_rad_s + 1.0), 0.0, fuel_rate)
    brake_power = np.maximum(-F * cycle.v_mean, 0.0)
    dt = cycle.dt
    fuel_kg = float(np.sum(fuel_rate * dt)) / 1e3
    ts = timeseries_frame(cycle, gears=np.where(moving, gears, 0), w_e=we, T_e=Te, fuel_rate=fuel_rate,
                          brake_power=brake_power)
    elapsed = time.perf_counter() - t0
    wheel_energy = F * cycle.v_mean * dt
    summary = base_summary(truck, cycle, fuel_kg)
    summary.update({
        "braking_energy_kj": float(np.sum(brake_power * dt)) / 1e3,
        "regenerated_energy_kj": 0.0,
        "traction_energy_kj": float(np.sum(np.maximum(wheel_energy, 0))) / 1e3,
        "engine_energy_kj": float(np.sum(we * Te * dt)) / 1e3,
        "mean_bsfc_g_kwh": float(fuel_kg * 1e3 / (np.sum(we * Te * dt) / 3.6e6)),
        "trace_miss_intervals": int(np.sum(miss & moving)),
        "max_torque_deficit_nm": float(np.max(np.where(miss, T_e[idx] - Tm, 0.0))),
        "shifts": int(np.sum(np.diff(gears[moving]) != 0)),
        "solver": {"name": "backward simulation", "status": "ok", "iterations": 0, "build_seconds": 0.0,
                   "solve_seconds": elapsed},
    })
    return Results(task="simulate", problem_name=problem_name, summary=summary, timeseries=ts)


def base_summary(truck: Truck, cycle: Cycle, fuel_kg: float) -> dict:
    return {
        "design": {"engine_scale": truck.engine_scale},
        "cycle": cycle.name,
        "duration_s": cycle.duration_s,
        "fuel_kg": fuel_kg,
        "fuel_l": truck.fuel_litres(fuel_kg),
        "distance_km": cycle.distance_m / 1e3,
        "fuel_economy_mpg": truck.fuel_economy_mpg(fuel_kg, cycle.distance_m),
        "fuel_l_per_100km": truck.fuel_litres(fuel_kg) / (cycle.distance_m / 1e5),
    }


TIMESERIES_COLUMNS = [
    "time_s", "speed_mps", "grade_rad", "segment", "gear", "engine_speed_rad_s", "engine_torque_nm",
    "fuel_rate_g_s", "pm_speed_rad_s", "pm_torque_nm", "pm_displacement_fraction", "pm_gear",
    "friction_brake_power_w", "accumulator_pressure_pa", "reservoir_pressure_pa", "gas_temperature_k",
    "gas_specific_volume_m3_kg", "soc",
]


def timeseries_frame(cycle: Cycle, *, gears, w_e, T_e, fuel_rate, brake_power, **hybrid) -> pd.DataFrame:
    """One row per interval k: time at its start, mean speed and grade, interval controls; states at the start.

    Columns of DESIGN §5; hybrid columns are included only when given (keys as in ``TIMESERIES_COLUMNS``).
    """
    cols = {
        "time_s": cycle.time_s[:-1], "speed_mps": cycle.v_mean, "grade_rad": cycle.grade_mean,
        "segment": cycle.segment_interval, "gear": gears, "engine_speed_rad_s": w_e, "engine_torque_nm": T_e,
        "fuel_rate_g_s": fuel_rate, "friction_brake_power_w": brake_power,
    }
    cols.update(hybrid)
    return pd.DataFrame({c: cols[c] for c in TIMESERIES_COLUMNS if c in cols})
