"""Calibrate the conventional FMTV to the paper's 6.27 mpg over the duty cycle (paper §5).

    python scripts/calibrate_conventional.py

Only named unknowns move, inside physically sensible ranges: the accessory power (2 - 15 kW) is found by
bisection with the rolling-resistance coefficients held at their documented values; the script then prints
the sensitivity of the fuel economy to each rolling coefficient and to the accessory power. It writes nothing:
put the printed value into hhv_nlp/data/vehicles/fmtv.yaml and docs/calibration.md.
"""

from __future__ import annotations

import copy

from hhv_nlp.cycles import load_cycle
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.problem import load_vehicle
from hhv_nlp.simulate import simulate_conventional

TARGET_MPG = 6.27


def mpg(vehicle: dict, cycle) -> float:
    d = dict(vehicle["design"])
    d["engine_scale"] = 1.0
    return simulate_conventional(build_truck(vehicle, d), cycle).summary["fuel_economy_mpg"]


def main() -> None:
    _, base = load_vehicle("fmtv")
    cycle = load_cycle("fmtv")
    lo, hi = 2e3, 15e3
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        v = copy.deepcopy(base)
        v["vehicle"]["accessory_power_w"] = mid
        if mpg(v, cycle) > TARGET_MPG:
            lo = mid
        else:
            hi = mid
    p_acc = round(0.5 * (lo + hi), -1)
    v = copy.deepcopy(base)
    v["vehicle"]["accessory_power_w"] = p_acc
    ref = mpg(v, cycle)
    print(f"accessory_power_w: {p_acc:.0f}  ->  {ref:.4f} mpg (target {TARGET_MPG})")
    print("sensitivities (one change at a time from the calibrated truck):")
    for seg in ("secondary", "primary", "cross_country"):
        w = copy.deepcopy(v)
        w["vehicle"]["rolling_resistance"][seg] *= 1.1
        print(f"  rolling_resistance.{seg} +10 %: {mpg(w, cycle) / ref - 1:+.2%} fuel economy")
    w = copy.deepcopy(v)
    w["vehicle"]["accessory_power_w"] += 1000.0
    print(f"  accessory power +1 kW: {mpg(w, cycle) / ref - 1:+.2%} fuel economy")


if __name__ == "__main__":
    main()
