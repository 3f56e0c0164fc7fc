"""Task ``dp``: the optimal power split and gears by dynamic programming (:mod:`hhv_nlp.dp`)."""

from __future__ import annotations

import time

from hhv_nlp.schema import Field, ProblemError, validate

NAME = "dp"
SPEC = {
    "soc_points": Field("int", 201, lo=3, hi=5001),
    "stroke_points": Field("int", 41, lo=3, hi=1001),
    "torque_points": Field("int", 121, lo=5, hi=5001),
    "terminal": Field("str", "penalty", choices=("penalty", "window")),
    "alpha_kg": Field("number", 50.0, lo=0.0),
    "window": Field("number", 0.01, lo=0.0, hi=1.0),
    "sweep_soc_points": Field("numbers", None, lo=3, hi=5001),
    "temperature_points": Field("int", 21, lo=3, hi=401),
}


def options(p: dict, design: dict, src: str, base, cycle) -> dict:
    o = validate(dict(p["solver"]), SPEC, src, "solver.")
    if p["powertrain"] != "hybrid":
        raise ProblemError(f"{src}: key 'powertrain': task dp optimises the hybrid's power split (hybrid)")
    return o


def run(problem, quiet: bool = True):
    from dataclasses import replace

    from hhv_nlp.dp import DPOptions, dp_results, solve_dp, stage_tables
    from hhv_nlp.models.powertrain import build_truck
    from hhv_nlp.plots import hybrid_figures

    truck = build_truck(problem.vehicle, problem.design)
    o = problem.solver
    soc_f = problem.soc_final if problem.soc_final is not None else problem.soc_initial
    opts = DPOptions(o["soc_points"], o["stroke_points"], o["torque_points"], o["terminal"], o["alpha_kg"],
                     o["window"], temperature_points=o["temperature_points"])
    sweep = None
    # the per-stage engine tables do not depend on the state grid: computed once for the sweep and the run
    t_tables = time.perf_counter()
    stages = stage_tables(truck, problem.cycle, opts)
    t_tables = time.perf_counter() - t_tables
    if o["sweep_soc_points"]:
        sweep = []
        for n in o["sweep_soc_points"]:
            s_ = solve_dp(truck, problem.cycle, problem.accumulator_fidelity, problem.soc_initial, soc_f,
                          replace(opts, soc_points=int(n)), quiet=True, stages=stages)
            row = {"soc_points": int(n), "fuel_g": float(s_.fuel_g.sum()), "total_cost_g": s_.total_cost,
                   "soc_final": float(s_.soc[-1]), "seconds": s_.seconds}
            sweep.append(row)
            if not quiet:
                print(f"  dp sweep: {n} SOC points: fuel {row['fuel_g']:.2f} g, SOC_N {row['soc_final']:.4f}, "
                      f"{row['seconds']:.1f} s")
    sol = solve_dp(truck, problem.cycle, problem.accumulator_fidelity, problem.soc_initial, soc_f, opts, quiet,
                   stages=stages)
    res = dp_results(truck, problem.cycle, sol, problem.accumulator_fidelity, problem.name, opts, soc_f, sweep,
                     build_seconds=t_tables)
    return res, (lambda r, folder: hybrid_figures(r, folder, truck.engine, truck.engine_scale))
