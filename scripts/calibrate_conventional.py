"""Calibrate the conventional FMTV to the paper's 6.27 mpg over the duty cycle (paper §5).

    python scripts/calibrate_conventional.py

Only named unknowns move, inside physically sensible ranges (docs/calibration.md):
- the accessory power is held at a typical 3 kW (fan, air compressor, alternator, steering pump);
- the rolling-resistance coefficients of the unpaved segments (secondary roads, cross country), which the paper
  does not give, are scaled by one common factor (their ratio held) found by bisection; the paved primary
  road keeps the ADVISOR heavy-tyre value 0.0094.
It then prints the sensitivities. It writes nothing: put the printed values into
hhv_nlp/data/vehicles/fmtv.yaml and docs/calibration.md.
"""

from __future__ import annotations

import copy

from hhv_nlp.cycles import load_cycle
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.problem import load_vehicle
from hhv_nlp.simulate import simulate_conventional

TARGET_MPG = 6.27
ACCESSORY_W = 3000.0
BASE_UNPAVED = {"secondary": 0.012, "cross_country": 0.02}
SENSIBLE = {"secondary": (0.008, 0.02), "cross_country": (0.015, 0.035)}


def mpg(vehicle: dict, cycle) -> float:
    d = dict(vehicle["design"], engine_scale=1.0)
    return simulate_conventional(build_truck(vehicle, d), cycle).summary["fuel_economy_mpg"]


def with_factor(base: dict, f: float) -> dict:
    v = copy.deepcopy(base)
    v["vehicle"]["accessory_power_w"] = ACCESSORY_W
    for seg, c in BASE_UNPAVED.items():
        v["vehicle"]["rolling_resistance"][seg] = round(c * f, 5)
    return v


def main() -> None:
    _, base = load_vehicle("fmtv")
    cycle = load_cycle("fmtv")
    lo, hi = 0.5, 1.5
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if mpg(with_factor(base, mid), cycle) > TARGET_MPG:
            lo = mid
        else:
            hi = mid
    f = 0.5 * (lo + hi)
    v = with_factor(base, f)
    ref = mpg(v, cycle)
    rr = v["vehicle"]["rolling_resistance"]
    print(f"accessory_power_w: {ACCESSORY_W:.0f}; unpaved factor {f:.4f}: secondary {rr['secondary']}, "
          f"cross_country {rr['cross_country']}  ->  {ref:.4f} mpg (target {TARGET_MPG})")
    for seg, (a, b) in SENSIBLE.items():
        print(f"  {seg} {rr[seg]} within the sensible range [{a}, {b}]: {a <= rr[seg] <= b}")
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
