"""DP against the baseline rules on the packaged public cycles, at the Table 3 start-#1 design.

    python benchmarks/dp_cycles.py            # prints a markdown table (docs/dp.md)

DP: adiabatic accumulator, 201 SOC points, SOC 0.5 -> 0.5 (penalty); rules: same accumulator from SOC 0.5,
charge-neutral fuel economy. Conventional: the stock truck on the same cycle.
"""

from __future__ import annotations

import copy

from hhv_nlp.cycles import load_cycle
from hhv_nlp.dp import DPOptions, solve_dp
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.ocp.ipopt import SolverFailure
from hhv_nlp.problem import load_vehicle
from hhv_nlp.simulate import simulate_conventional, simulate_hybrid

CYCLES = ("fmtv", "udds", "hwfet", "nycc", "wvu_city", "cbd_truck")


def main() -> None:
    _, veh = load_vehicle("fmtv")
    hybrid = build_truck(copy.deepcopy(veh), veh["design"])
    conv = build_truck(copy.deepcopy(veh), dict(veh["design"], engine_scale=1.0))
    print("| cycle | km | conventional mpg | rules (charge-neutral) mpg | DP mpg | DP SOC_N | DP time [s] |")
    print("|---|---|---|---|---|---|---|")
    for name in CYCLES:
        c = load_cycle(name)
        mc = simulate_conventional(conv, c).summary["fuel_economy_mpg"]
        r = simulate_hybrid(hybrid, c, "adiabatic", 0.5).summary
        try:
            sol = solve_dp(hybrid, c, "adiabatic", 0.5, 0.5, DPOptions())
        except SolverFailure as exc:
            print(f"| {name} | {c.distance_m / 1e3:.2f} | {mc:.2f} | {r['charge_neutral_fuel_economy_mpg']:.2f} "
                  f"({r['trace_miss_intervals']} trace misses) | not followable: {str(exc).split(':')[0]} | | |")
            continue
        mdp = hybrid.fuel_economy_mpg(float(sol.fuel_g.sum()) / 1e3, c.distance_m)
        print(f"| {name} | {c.distance_m / 1e3:.2f} | {mc:.2f} | {r['charge_neutral_fuel_economy_mpg']:.2f} "
              f"({r['charge_neutral_fuel_economy_mpg'] / mc - 1:+.1%}) | {mdp:.2f} ({mdp / mc - 1:+.1%}) | "
              f"{sol.soc[-1]:.3f} | {sol.seconds:.1f} |")


if __name__ == "__main__":
    main()
