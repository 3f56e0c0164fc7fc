"""Power-management rules for the hybrid (paper §6 baseline rules).

Baseline rules (Wu et al. 2002, as used in the paper):
- braking: the PM pumps as much as its displacement, SOC and the pressure limit allow; the friction brakes
  take the rest;
- traction: the PM motors to meet the whole demand while the accumulator holds fluid (SOC > 0); the engine
  supplements what the PM cannot give; with the accumulator empty the engine is the only source;
- the engine never charges the accumulator; it idles at stops; a PM that is not used is declutched.

The rule returns the PM propshaft torque it *asks for*; the simulation finds the displacement that gives it and
limits it so the accumulator stays within SOC [0, 1] and the pressure limit.
"""

from __future__ import annotations

from dataclasses import dataclass

SOC_EPS = 1e-6  # below this SOC the accumulator counts as empty, above 1 - SOC_EPS as full (< 0.1 mL of fluid)


@dataclass(frozen=True)
class PMLimits:
    """What the PM can do in this interval, at the propshaft [N m]: motoring (>= 0) and pumping (<= 0)."""

    motor_max: float
    pump_min: float


def baseline_rules(T_demand: float, soc: float, p_acc: float, p_max: float, lim: PMLimits) -> float:
    """PM propshaft torque request [N m] for propshaft demand ``T_demand`` [N m] (negative: braking).

    Branches: (1) braking and room in the accumulator -> regenerate up to the pump limit; (2) braking with a
    full accumulator or at the pressure limit -> nothing (friction brakes); (3) traction with fluid in the
    accumulator -> motor up to its limit; (4) traction with an empty accumulator -> nothing (engine only).
    """
    if T_demand < 0.0:
        if soc < 1.0 - SOC_EPS and p_acc < p_max:
            return max(T_demand, lim.pump_min)
        return 0.0
    if T_demand > 0.0 and soc > SOC_EPS:
        return min(T_demand, lim.motor_max)
    return 0.0
