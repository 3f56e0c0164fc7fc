"""The rules' and the DP's gains over the conventional truck as each model-fidelity item is added in turn.

    python benchmarks/model_fidelity.py        # about 3 minutes; prints a markdown table (docs/hybrid.md)

Each row is the model of the row before with one change, from the model before these items to the packaged one:

0. before: the map scaled in torque only (246 kW at 2180 rpm, governor 2400 -> 2700 rpm), the zero-load fuel a
   per-row Willans extrapolation, the PM stroke solved at the interval's starting pressure;
1. the map scaled in speed and torque onto 246 kW at 2400 rpm, governor from the end of the curve to 2800 rpm;
2. zero-load fuel from the Chen-Flynn friction model;
3. the PM stroke solved at the mean pressure difference its torque is taken at;
4. neutral while moving (the hybrid's rules and DP may idle the engine in neutral): the packaged model.
The last row adds to the packaged model the option that is off by default (docs/models.md): fuel cut on overrun
with the closed-throttle drag.

Every row keeps the packaged truck's calibrated rolling resistance and accessory load, so the conventional column
shows what each item does to the baseline too. Conventional: stock schedule, engine scale 1. Rules: baseline
rules, thermal accumulator from SOC 0, charge-neutral fuel economy. DP: adiabatic accumulator, 201 SOC x 41
strokes, SOC 0.5 -> 0.5. Gains are fuel-economy ratios to the same row's conventional truck.
"""

from __future__ import annotations

import copy

from hhv_nlp.cycles import load_cycle
from hhv_nlp.dp import DPOptions, solve_dp
from hhv_nlp.models import interval
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.problem import load_vehicle
from hhv_nlp.simulate import simulate_conventional, simulate_hybrid

BEFORE = {"engine": {"map_scaling": "torque", "high_idle_speed_rpm": 2700.0, "zero_load_fuel": "willans",
                     "fuel_cut_overrun": False}, "transmission": {"neutral_while_moving": False}}
STEPS = [  # (label, changes to the vehicle file, cumulative; PM stroke at the mean pressure)
    ("0 before", BEFORE, False),
    ("1 + map in speed and torque, governor", {"engine": {"map_scaling": "speed_and_torque",
                                                          "high_idle_speed_rpm": 2800.0}}, False),
    ("2 + friction zero-load fuel", {"engine": {"zero_load_fuel": "friction"}}, False),
    ("3 + PM stroke at the mean pressure", {}, True),
    ("4 + neutral while moving (packaged model)", {"transmission": {"neutral_while_moving": True}}, True),
    ("(option) packaged + fuel cut with closed-throttle drag", {"engine": {"fuel_cut_overrun": True}}, True),
]


def row(vehicle: dict, cycle) -> dict:
    conv = build_truck(copy.deepcopy(vehicle), dict(vehicle["design"], engine_scale=1.0))
    hyb = build_truck(copy.deepcopy(vehicle), vehicle["design"])
    mc = simulate_conventional(conv, cycle).summary["fuel_economy_mpg"]
    rules = simulate_hybrid(hyb, cycle, "thermal", 0.0).summary["charge_neutral_fuel_economy_mpg"]
    sol = solve_dp(hyb, cycle, "adiabatic", 0.5, 0.5, DPOptions(soc_points=201, stroke_points=41))
    mdp = hyb.fuel_economy_mpg(float(sol.fuel_g.sum()) / 1e3, cycle.distance_m)
    return {"conv": mc, "rules": rules, "dp": mdp}


def main() -> None:
    _, vehicle = load_vehicle("fmtv")
    vehicle = copy.deepcopy(vehicle)
    cycle = load_cycle("fmtv")
    print("| model | conventional mpg | rules mpg (gain) | DP mpg (gain) | DP over rules |")
    print("|---|---|---|---|---|")
    passes = interval.STROKE_PASSES
    for label, changes, stroke_at_mean in STEPS:
        for group, keys in changes.items():
            vehicle[group].update(keys)
        # the starting-pressure stroke of the model before item 5: no fixed-point pass (a diagnostic switch)
        interval.STROKE_PASSES = passes if stroke_at_mean else 0
        try:
            r = row(vehicle, cycle)
        finally:
            interval.STROKE_PASSES = passes
        print(f"| {label} | {r['conv']:.3f} | {r['rules']:.3f} ({r['rules'] / r['conv'] - 1:+.1%}) | "
              f"{r['dp']:.3f} ({r['dp'] / r['conv'] - 1:+.1%}) | {r['dp'] / r['rules'] - 1:+.1%} |", flush=True)


if __name__ == "__main__":
    main()
