"""One interval of the hybrid hydraulics, numeric (simulation): PM displacement for a torque request and the
accumulator integrated over the interval with that displacement held.

The PM sits at the transfer case behind its two-speed box (ratio g, 1 or declutched). Its torque reaches the
propshaft through the box efficiency, direction aware. The accumulator equations are those of
``models/accumulator.py``; the fidelity chooses which states move (``isothermal``: T fixed; ``adiabatic``:
eq. (1) without wall heat, which keeps T on the isentrope; ``thermal``: eq. (1) with wall heat).
"""

from __future__ import annotations

from dataclasses import dataclass

from hhv_nlp.models import accumulator as acc
from hhv_nlp.models import pump_motor as pm
from hhv_nlp.models.driveline import required_input, transmit
from hhv_nlp.models.powertrain import Truck


@dataclass
class HydraulicState:
    v: float  # gas specific volume [m^3/kg]
    T: float  # gas/foam temperature [K]


def delta_p(truck: Truck, s: HydraulicState) -> tuple[float, float, float]:
    """(accumulator pressure, reservoir pressure, pressure difference floored at 1 bar) [Pa]."""
    p_a, p_r = (float(z) for z in truck.accumulator_pressures(s.v, s.T))
    return p_a, p_r, max(p_a - p_r, 1e5)


def shaft_to_prop(truck: Truck, T_shaft: float, ratio: float) -> float:
    """PM shaft torque to propshaft torque through the box (direction aware)."""
    return float(transmit(T_shaft, ratio, truck.pm.box_efficiency))


def prop_to_shaft(truck: Truck, T_prop: float, ratio: float) -> float:
    """Propshaft torque request to PM shaft torque through the box (direction aware)."""
    return float(required_input(T_prop, ratio, truck.pm.box_efficiency))


def displacement_for_torque(truck: Truck, T_shaft: float, w: float, dp: float) -> tuple[float, float]:
    """(x_plus, x_minus) in [0, 1] that give shaft torque ``T_shaft`` at (w, dp); saturates at full stroke."""
    x = float(pm.stroke_for_torque(truck.pm, truck.pm_displacement_m3, T_shaft, w, dp))
    return (max(x, 0.0), max(-x, 0.0))


def _rates(truck: Truck, fidelity: str, s: HydraulicState, xp: float, xm: float, w: float) -> tuple[float, float]:
    _, _, dp = delta_p(truck, s)
    engaged = 1.0 if (xp + xm) > 0 else 0.0
    q = float(pm.flow_out(truck.pm, truck.pm_displacement_m3, xp, xm, w, dp, engaged))
    dv, dT = acc.fidelity_rhs(fidelity, truck.accumulator, truck.thermal, s.v, s.T, q)
    return float(dv), float(dT)


def integrate(truck: Truck, fidelity: str, s: HydraulicState, xp: float, xm: float, w: float, dt: float,
              substeps: int = 2) -> HydraulicState:
    """Classical RK4 over ``dt`` [s] with the displacement held (``substeps`` steps)."""
    h = dt / substeps
    v, T = s.v, s.T
    for _ in range(substeps):
        k1 = _rates(truck, fidelity, HydraulicState(v, T), xp, xm, w)
        k2 = _rates(truck, fidelity, HydraulicState(v + 0.5 * h * k1[0], T + 0.5 * h * k1[1]), xp, xm, w)
        k3 = _rates(truck, fidelity, HydraulicState(v + 0.5 * h * k2[0], T + 0.5 * h * k2[1]), xp, xm, w)
        k4 = _rates(truck, fidelity, HydraulicState(v + h * k3[0], T + h * k3[1]), xp, xm, w)
        v += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        T += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return HydraulicState(v, T)


def pm_limits(truck: Truck, w_pm: float, ratio: float, dp: float) -> tuple[float, float]:
    """(max motoring, max pumping) torque at the propshaft [N m] at full stroke."""
    D = truck.pm_displacement_m3
    t_m = float(pm.shaft_torque(truck.pm, D, 1.0, 0.0, w_pm, dp))
    t_p = float(pm.shaft_torque(truck.pm, D, 0.0, 1.0, w_pm, dp))
    return max(shaft_to_prop(truck, t_m, ratio), 0.0), min(shaft_to_prop(truck, t_p, ratio), 0.0)
