"""The fuel and energy books of a run over a cycle: where the fuel went, and where the energy went.

Every solver's result (simulation, DP, the benchmark NLPs) carries both books in its summary, computed here from
the run's own trajectory by one piece of code (docs/results.md):

``fuel_books_g`` partitions the fuel by what the engine was doing in each interval:
    ``idle_at_standstill`` (stopped, idling for the accessories), ``engine_in_neutral`` (moving, transmission in
    neutral, the engine idling), ``coupled_zero_load`` (moving in gear, the engine path delivering no propshaft
    torque: braking, coasting, or the PM covering the demand), ``traction`` (the engine path driving);
    ``total`` is their sum, the run's fuel.

``energy_books_kj`` balances the energy from its sources to its sinks over the run:
    sources ``engine_work`` (brake work at the crank) and ``hydraulic_released`` (fluid energy taken from the
    accumulator); sinks ``accessories``, ``converter``, ``transmission``, ``engine_inertia`` (the engine's own
    rotating inertia in locked gears), ``pm_and_box`` (the pump/motor's and the two-speed box's losses),
    ``differentials`` (final drive), ``friction_brakes``, ``regenerated`` (fluid energy put into the accumulator),
    ``rolling``, ``aero``, ``potential`` and ``kinetic`` (change over the run); ``total`` is the sources' sum and
    ``closure_percent`` how far the sinks' sum is from it (the books close when the run's trajectory obeys the
    driveline model: within 0.1 %).

Fluid energy is the fluid volume moved times the interval's mean pressure difference (the trapezoidal rule's:
:func:`hhv_nlp.models.interval.fluid_energy_out`).
"""

from __future__ import annotations

import numpy as np

from hhv_nlp.cycles import Cycle
from hhv_nlp.models.driveline import transmit, turbine_torque
from hhv_nlp.models.powertrain import Truck

FUEL_BOOK_KEYS = ("idle_at_standstill", "engine_in_neutral", "coupled_zero_load", "traction")
ENERGY_SOURCES = ("engine_work", "hydraulic_released")
ENERGY_SINKS = ("accessories", "converter", "transmission", "engine_inertia", "pm_and_box", "differentials",
                "friction_brakes", "regenerated", "rolling", "aero", "potential", "kinetic")


def fuel_books(cycle: Cycle, fuel_rate_g_s: np.ndarray, gears: np.ndarray, T_eng_prop: np.ndarray) -> dict:
    """Fuel [g] by what the engine was doing (module docstring); ``gears`` 0 where stopped or in neutral,
    ``T_eng_prop`` the engine path's propshaft torque per interval [N m]."""
    fuel = np.asarray(fuel_rate_g_s, float) * cycle.dt
    moving = cycle.v_mean > 1e-3
    in_gear = moving & (np.asarray(gears) > 0)
    driving = in_gear & (np.asarray(T_eng_prop) > 0)
    parts = {"idle_at_standstill": ~moving, "engine_in_neutral": moving & ~in_gear,
             "coupled_zero_load": in_gear & ~driving, "traction": driving}
    out = {k: float(fuel[m].sum()) for k, m in parts.items()}
    out["total"] = float(fuel.sum())
    return out


def energy_books(truck: Truck, cycle: Cycle, *, gears: np.ndarray, w_e: np.ndarray, T_e: np.ndarray,
                 T_eng_prop: np.ndarray, brake_power_w: np.ndarray, T_pm_prop: np.ndarray | None = None,
                 fluid_energy_out_j: np.ndarray | None = None) -> dict:
    """Energy [kJ] from sources to sinks (module docstring) of a run's trajectory, per interval (N,) arrays:
    ``gears`` (0: stopped or neutral), engine speed ``w_e`` [rad/s] and brake torque ``T_e`` [N m] (accessories
    included), the engine path's propshaft torque ``T_eng_prop`` and the PM's ``T_pm_prop`` [N m], the friction
    brakes' power [W], and the fluid energy each interval took from the accumulator [J] (negative: put in)."""
    N = cycle.n_intervals
    dt, v = cycle.dt, cycle.v_mean
    dl = truck.driveline
    gears = np.asarray(gears, int)
    T_pm = np.zeros(N) if T_pm_prop is None else np.asarray(T_pm_prop, float)
    fluid = np.zeros(N) if fluid_energy_out_j is None else np.asarray(fluid_energy_out_j, float)
    w_prop = dl.propshaft_speed(v)
    P_acc = truck.accessory_power_w * np.ones(N)
    engine = np.asarray(w_e, float) * np.asarray(T_e, float)
    in_gear = gears > 0
    g = np.maximum(gears, 1) - 1
    i_g, eta_g = np.asarray(dl.gear_ratios)[g], np.asarray(dl.gear_efficiencies)[g]
    T_out = np.where(in_gear, np.asarray(T_eng_prop, float), 0.0)
    T_t = np.where(in_gear, turbine_torque(T_out, i_g, eta_g, np.isin(gears, dl.converter_gears),
                                           truck.engine.fuel_cut_overrun), 0.0)
    P_turbine = T_t * w_prop * i_g
    converter = np.isin(gears, dl.converter_gears) & in_gear
    P_pump = engine - P_acc  # what the engine gives the driveline (the converter pump, or the locked gear)
    conv_loss = np.where(converter, P_pump - P_turbine, 0.0)
    inertia = np.where(in_gear & ~converter, P_pump - P_turbine, 0.0)
    trans_loss = P_turbine - T_out * w_prop
    T_total = T_out + T_pm
    P_wheel = np.asarray(transmit(T_total, dl.final_drive_ratio, dl.final_drive_efficiency), float) * (
        v / dl.wheel_radius_m)
    diff_loss = T_total * w_prop - P_wheel
    P_pm_mech = T_pm * w_prop
    roads = truck.road_load_components(cycle)
    sums = {
        "engine_work": engine, "hydraulic_released": np.maximum(fluid / dt, 0.0),
        "accessories": P_acc, "converter": conv_loss, "transmission": trans_loss, "engine_inertia": inertia,
        "pm_and_box": fluid / dt - P_pm_mech, "differentials": diff_loss,
        "friction_brakes": np.asarray(brake_power_w, float), "regenerated": np.maximum(-fluid / dt, 0.0),
        "rolling": roads["rolling"] * v, "aero": roads["aero"] * v, "potential": roads["grade"] * v,
        "kinetic": roads["inertia"] * v,
    }
    out = {k: float(np.sum(p * dt)) / 1e3 for k, p in sums.items()}
    out["total"] = out["engine_work"] + out["hydraulic_released"]
    sinks = sum(out[k] for k in ENERGY_SINKS)
    out["closure_percent"] = 100.0 * (sinks - out["total"]) / out["total"] if out["total"] else 0.0
    return out



def books(truck: Truck, cycle: Cycle, *, fuel_rate_g_s: np.ndarray, gears: np.ndarray, w_e: np.ndarray,
          T_e: np.ndarray, T_eng_prop: np.ndarray, brake_power_w: np.ndarray, T_pm_prop: np.ndarray | None = None,
          fluid_energy_out_j: np.ndarray | None = None) -> dict:
    """Both books as the summary keys ``fuel_books_g`` and ``energy_books_kj``."""
    return {"fuel_books_g": fuel_books(cycle, fuel_rate_g_s, gears, T_eng_prop),
            "energy_books_kj": energy_books(truck, cycle, gears=gears, w_e=w_e, T_e=T_e, T_eng_prop=T_eng_prop,
                                            brake_power_w=brake_power_w, T_pm_prop=T_pm_prop,
                                            fluid_energy_out_j=fluid_energy_out_j)}
