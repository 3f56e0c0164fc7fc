"""The sequential method against the simultaneous co-design on the same truck and cycle (docs/codesign.md,
"Sequential against simultaneous"): each method's design, its own figure and wall time, and both designs under
the same two controllers.

    python benchmarks/sequential_vs_simultaneous.py                     # results/pipeline against results/codesign
    python benchmarks/sequential_vs_simultaneous.py --codesign /tmp/cd  # another co-design result

- **Optimal control**: the benchmark NLP (envelope method) in the co-design problem's setting (its accumulator
  model, SOC at the ends and pressure limit). At the co-design's optimum this is the co-design's own figure; at the
  sequential design it is solved here (about 1.5 min on the duty cycle).
- **Improved rules**: the pipeline's fitted rules in stage 2's setting (its accumulator model, initial SOC and
  pressure limit), charge-neutral fuel economy. At the sequential design this is stage 2's own figure (re-simulated
  here as a check); at the co-design's optimum it is simulated here.

Both results must be of the same cycle. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pipeline", default=str(ROOT / "results" / "pipeline"), help="a task pipeline result folder")
    ap.add_argument("--codesign", default=str(ROOT / "results" / "codesign"), help="a task codesign result folder")
    a = ap.parse_args(argv)
    from hhv_nlp.control.improved_rules import read_rules
    from hhv_nlp.models.design import DESIGN_NAMES
    from hhv_nlp.models.powertrain import build_truck
    from hhv_nlp.ocp.codesign_study import CoDesignSetting
    from hhv_nlp.problem import load_problem
    from hhv_nlp.simulate import simulate_hybrid

    pipe = json.loads((Path(a.pipeline) / "summary.json").read_text())
    cd = json.loads((Path(a.codesign) / "summary.json").read_text())
    pipe_problem, cd_problem = (load_problem(ROOT / r["problem_file"]) for r in (pipe, cd))
    if pipe_problem.cycle.name != cd_problem.cycle.name:
        print(f"error: the results are of different cycles ({pipe_problem.cycle.name!r} and "
              f"{cd_problem.cycle.name!r})", file=sys.stderr)
        return 2
    seq_design = {n: float(pipe["design"][n]) for n in DESIGN_NAMES}
    cd_design = {n: float(cd["design"][n]) for n in DESIGN_NAMES}
    # stage 2's setting: the pipeline's vehicle with stage 2's pressure limit, its model and SOC, its rules
    vehicle2 = copy.deepcopy(pipe_problem.vehicle)
    vehicle2["accumulator"]["max_pressure_bar"] = float(pipe_problem.solver["stage2_max_pressure_bar"])
    rules = read_rules(Path(a.pipeline) / "rules" / "rules.yaml", len(vehicle2["transmission"]["gear_ratios"]),
                       "rules")
    fid2, soc2 = pipe_problem.accumulator_fidelity, pipe_problem.soc_initial

    def rules_mpg(d: dict) -> float:
        s = simulate_hybrid(build_truck(copy.deepcopy(vehicle2), d), cd_problem.cycle, fid2, soc2, "improved_rules",
                            rules=rules).summary
        return float(s["charge_neutral_fuel_economy_mpg"])

    soc_f = cd_problem.soc_final if cd_problem.soc_final is not None else cd_problem.soc_initial
    setting = CoDesignSetting(cd_problem.vehicle, cd_problem.cycle, cd_problem.accumulator_fidelity,
                              cd_problem.soc_initial, soc_f)
    print("benchmark NLP at the sequential design ...", file=sys.stderr, flush=True)
    sol = setting.build(seq_design).solve(quiet=True)
    truck = setting.truck(seq_design)
    seq_optimal = truck.fuel_economy_mpg(float(sol.fuel_g.sum()) / 1e3, cd_problem.cycle.distance_m)
    rows = [("sequential (task pipeline: stage 1, DP, rules, stage 2)", seq_design, pipe["fuel_economy_mpg"],
             pipe["solver"]["solve_seconds"], seq_optimal, rules_mpg(seq_design)),
            ("simultaneous (task codesign)", cd_design, cd["fuel_economy_mpg"], cd["solver"]["solve_seconds"],
             cd["fuel_economy_mpg"], rules_mpg(cd_design))]
    print("| method | design (s, D [L/rev], g, V_f [L], V_g,min [L], m_g [kg]) | its own figure [mpg] | wall [s] "
          "| optimal control [mpg] | improved rules [mpg] |")
    print("|---|---|---|---|---|---|")
    for name, d, own, wall, opt, rul in rows:
        dd = ", ".join(f"{d[n]:.4g}" for n in DESIGN_NAMES)
        print(f"| {name} | {dd} | {own:.3f} | {wall:.0f} | {opt:.3f} | {rul:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
