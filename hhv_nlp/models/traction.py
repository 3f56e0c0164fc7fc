"""Steady driving with the engine alone: road load, the engine's net torque, the excess tractive force in a
locked gear and the speeds a locked gear allows (gradeability and the performance figures)."""

from __future__ import annotations

from hhv_nlp.models import vehicle as veh
from hhv_nlp.models.driveline import engine_speed_locked, wheel_force_from_turbine
from hhv_nlp.models.powertrain import Truck


def resistance_force(truck: Truck, v, grade_rad=0.0):
    """Road load without the inertial term [N] (paved test track: the default rolling coefficient)."""
    return veh.road_load_force(v, 0.0, grade_rad, mass_kg=truck.mass_kg, m_eq_kg=truck.m_eq_kg,
                               rolling_coeff=truck.rolling_resistance["default"], drag_coeff=truck.drag_coefficient,
                               frontal_area_m2=truck.frontal_area_m2, air_density_kg_m3=truck.air_density_kg_m3)


def engine_net_torque(truck: Truck, w_e, u=1.0):
    """Brake torque left for the driveline at throttle ``u`` after the accessories [N m]."""
    return u * truck.engine.max_torque(w_e, truck.engine_scale) - truck.accessory_power_w / w_e


# ----------------------------------------------------------------------------------------------- gradeability
def excess_force(truck: Truck, v, gear: int, grade_rad: float):
    """Engine-only tractive force minus road load at steady speed ``v`` in a locked ``gear`` [N]."""
    w = engine_speed_locked(truck.driveline, v, gear)
    F = wheel_force_from_turbine(truck.driveline, engine_net_torque(truck, w), gear)
    return F - resistance_force(truck, v, grade_rad)


def locked_gear_speed_range(truck: Truck, gear: int) -> tuple[float, float]:
    """Vehicle speeds [m/s] at which a locked ``gear`` keeps the engine between idle and high idle."""
    dl, e = truck.driveline, truck.engine
    k = dl.final_drive_ratio * dl.gear_ratios[gear - 1] / dl.wheel_radius_m
    return e.idle_speed_rad_s / k, e.high_idle_speed_rad_s / k
