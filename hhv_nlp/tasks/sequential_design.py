"""Task ``sequential_design``: stage 1 (or 2) of the paper's sequential method (§7): a maximin Latin hypercube
over the design space, every point evaluated with the rule-based controller and the Table 2 constraints, then SLSQP
from its best feasible points (:mod:`hhv_nlp.sequential`)."""

from __future__ import annotations

import os
import time

from hhv_nlp.models.design import DESIGN_BOUNDS, DESIGN_NAMES
from hhv_nlp.schema import Field, ProblemError, validate

NAME = "sequential_design"
PARALLEL = True  # its tasks run on an executor: solve --workers / --scheduler (sequential/parallel.py)
SPEC = {
    "design_space": Field("mapping", None),  # name: [lower, upper] in the name's units (default: Table 1)
    "hypercube_points": Field("int", 50, lo=2, hi=10000),
    "hypercube_candidates": Field("int", 200, lo=1, hi=100000),  # random hypercubes the maximin one is chosen from
    "seed": Field("int", 1, lo=0),
    "starts": Field("int", 5, lo=0, hi=100),  # SQP runs from the best feasible hypercube points (0: none)
    "sqp_max_iter": Field("int", 30, lo=1, hi=1000),
    "workers": Field("int", None, lo=1, hi=256),  # processes (default: the machine's CPUs; solve --workers)
    "target_speed_mph": Field("number", 45.0, lo=1.0, hi=80.0),
    "limit_s": Field("number", 24.0, lo=0.1),
    "shift_time_s": Field("number", 0.6, lo=0.0, hi=3.0),  # the acceleration problem's (docs/calibration.md)
    "grades_percent": Field("numbers", [2.0, 3.0], lo=0.0, hi=40.0, min_length=1),
    "min_speeds_mph": Field("numbers", [55.0, 45.0], lo=0.0, hi=100.0, min_length=1),
}


def design_space_option(space: dict | None, src: str) -> dict[str, list[float]]:
    """``solver.design_space`` validated: [lower, upper] per design variable (Table 1 units), Table 1's where not
    given; lower = upper holds a variable."""
    space = dict(space or {})
    bounds = {}
    for n in DESIGN_NAMES:
        lo, hi, unit = DESIGN_BOUNDS[n]
        given = space.pop(n, [lo, hi])
        if (not isinstance(given, list) or len(given) != 2 or not all(isinstance(x, int | float) for x in given)
                or not given[0] <= given[1]):
            raise ProblemError(f"{src}: key 'solver.design_space.{n}': expected [lower, upper] with lower <= upper "
                               f"({unit}; equal: held fixed), got {given!r}")
        bounds[n] = [float(given[0]), float(given[1])]
    if space:
        raise ProblemError(f"{src}: unknown key 'solver.design_space.{next(iter(space))}'; allowed keys: "
                           f"{', '.join(DESIGN_NAMES)}")
    return bounds


def options(p: dict, design: dict, src: str, base, cycle) -> dict:
    o = validate(dict(p["solver"]), SPEC, src, "solver.")
    if p["powertrain"] != "hybrid":
        raise ProblemError(f"{src}: key 'powertrain': a design study sizes the hybrid (powertrain: hybrid)")
    if len(o["grades_percent"]) != len(o["min_speeds_mph"]):
        raise ProblemError(f"{src}: key 'solver.min_speeds_mph': expected one limit per grade "
                           f"({len(o['grades_percent'])}), got {len(o['min_speeds_mph'])}")
    o["design_space"] = design_space_option(o["design_space"], src)
    o["workers"] = o["workers"] or os.cpu_count() or 1
    return o


def reusable_table(summary: dict, solver: dict, other: dict):
    """The Table 2 interpolation of a finished study (its ``summary``, its options ``solver``) as a
    :class:`~hhv_nlp.sequential.evaluation.PerformanceTable` for a study with options ``other`` on the same truck
    (the quantities are engine-only: the accumulator's design and pressure limit do not enter), or None where the
    engine scales' range or the Table 2 settings differ."""
    from hhv_nlp.sequential.evaluation import PerformanceTable

    t = summary.get("table2_interpolation")
    keys = ("target_speed_mph", "limit_s", "shift_time_s", "grades_percent", "min_speeds_mph")
    if t is None or any(solver[k] != other[k] for k in keys) or (
            solver["design_space"]["engine_scale"] != other["design_space"]["engine_scale"]):
        return None
    return PerformanceTable(tuple(t["engine_scales"]), tuple(t["time_0_target_s"]),
                            tuple(tuple(v) for v in t["grade_speeds_mph"]), dict(t["max_error_at_midpoints"]))


def run(problem, quiet: bool = True, table=None):
    """The study (module docstring); ``table``: a Table 2 interpolation of the same truck to use instead of
    computing one (:func:`reusable_table`)."""
    import pandas as pd

    from hhv_nlp.results import Results
    from hhv_nlp.sequential.evaluation import DesignEvaluator, DesignSpace, Table2, performance_table
    from hhv_nlp.sequential.hypercube import maximin_hypercube
    from hhv_nlp.sequential.multistart import best_feasible, evaluate_points, multistart, objective_mpg
    from hhv_nlp.sequential.parallel import open_executor

    o = problem.solver
    space = DesignSpace(tuple(o["design_space"][n][0] for n in DESIGN_NAMES),
                        tuple(o["design_space"][n][1] for n in DESIGN_NAMES))
    table2 = Table2(o["target_speed_mph"], o["limit_s"], o["shift_time_s"], 30, tuple(o["grades_percent"]),
                    tuple(o["min_speeds_mph"]))
    evaluate = DesignEvaluator(problem.vehicle, problem.cycle, problem.accumulator_fidelity, problem.soc_initial,
                               problem.controller, table2, rules=problem.rules)
    t0 = time.perf_counter()
    unit, info = maximin_hypercube(o["hypercube_points"], len(DESIGN_NAMES), o["hypercube_candidates"], o["seed"])
    designs = [space.design(u) for u in unit]
    s_lo, s_hi = o["design_space"]["engine_scale"]
    # the scheduler is the command line's (--scheduler), or a Dask client or cluster object a caller sets
    with open_executor(o["workers"], o.get("scheduler")) as (executor, where):
        if not quiet:
            print(f"  hypercube: {len(designs)} points, maximin of {o['hypercube_candidates']} candidates (minimum "
                  f"distance {info['min_distance']:.4f} in the unit cube); on {where}")
        if table is not None:
            evaluate.table = table
        elif s_hi > s_lo:  # the Table 2 quantities tabulated over the scales (sequential/evaluation.py)
            evaluate.table = performance_table(evaluate, s_lo, s_hi, executor, quiet=quiet)
        else:  # s held: its Table 2 solved once here; the cache travels with the evaluator to every worker
            evaluate.exact_performance(s_lo)
        points = evaluate_points(evaluate, designs, executor, quiet)
        t_cube = time.perf_counter() - t0
        starts = best_feasible(points, o["starts"])
        runs = multistart(evaluate, space, [points[i]["design"] for i in starts], executor, o["sqp_max_iter"], quiet)
    feasible = [e for e in points if e["feasible"]]
    if not feasible:
        from hhv_nlp.ocp.ipopt import SolverFailure

        raise SolverFailure(f"design study {problem.name}: no feasible point among the {len(points)} of the "
                            "hypercube (see its constraints)", "no_feasible_design", solver="design study")
    ok_runs = [r for r in runs if r["feasible"]]
    best = max(ok_runs, key=lambda r: r["fuel_economy_mpg"]) if ok_runs else None
    cube_best = max(feasible, key=objective_mpg)
    chosen = best["evaluation"] if best else cube_best
    # the chosen design's Table 2 by the NLPs themselves (the evaluations may have interpolated them)
    exact = evaluate.exact_performance(chosen["design"]["engine_scale"])
    recheck = {"time_0_target_s": exact["time_s"], "grade_speeds_mph": exact["grade_speeds_mph"],
               "margins": evaluate.performance_margins(exact)}
    recheck["feasible"] = bool(all(m >= 0 for m in recheck["margins"].values()))
    summary = {
        "design": best["optimum"] if best else cube_best["design"],
        "fuel_economy_mpg": best["fuel_economy_mpg"] if best else objective_mpg(cube_best),
        "objective": "charge-neutral fuel economy of the rules' run [mpg]",
        "controller": problem.controller, "p_max_bar": evaluate.p_max_bar, "table2_recheck": recheck,
        "table2_interpolation": None if evaluate.table is None else {
            "engine_scales": list(evaluate.table.scales), "time_0_target_s": list(evaluate.table.time_s),
            "grade_speeds_mph": [list(v) for v in evaluate.table.grade_speeds_mph],
            "max_error_at_midpoints": evaluate.table.max_error},
        "hypercube": {"points": len(points), "feasible": len(feasible), "candidates": o["hypercube_candidates"],
                      "seed": o["seed"], "min_distance": info["min_distance"],
                      "best_feasible_mpg": objective_mpg(cube_best), "seconds": t_cube},
        "runs": [{k: r[k] for k in ("start", "start_mpg", "optimum", "fuel_economy_mpg", "feasible", "iterations",
                                    "evaluations", "success", "message", "seconds")}
                 | {"margins": r["evaluation"]["margins"]} for r in runs],
        "solver": {"name": "maximin Latin hypercube + multi-start SLSQP", "status": "ok",
                   "iterations": sum(r["iterations"] for r in runs), "build_seconds": 0.0,
                   "solve_seconds": time.perf_counter() - t0},
    }
    lines = [f"hypercube: {len(feasible)} of {len(points)} points feasible, best {objective_mpg(cube_best):.3f} mpg"]
    if evaluate.table is not None:
        e = evaluate.table.max_error
        lines.append(f"Table 2 interpolated over {len(evaluate.table.scales)} engine scales (largest error at the "
                     f"midpoints {e['time_s']:.3f} s, {e['grade_speeds_mph']:.3f} mph)")
    lines.append(f"chosen design re-checked by the NLPs: 0-{o['target_speed_mph']:g} mph {exact['time_s']:.2f} s, "
                 + ", ".join(f"{g:g} %: {v:.2f} mph" for g, v in zip(o["grades_percent"], exact["grade_speeds_mph"],
                                                                      strict=True))
                 + (" (every limit met)" if recheck["feasible"] else " (a limit NOT met)"))
    lines += [f"run {i + 1}: {r['start_mpg']:.3f} -> {r['fuel_economy_mpg']:.3f} mpg "
              f"({'feasible' if r['feasible'] else 'INFEASIBLE'}, {r['iterations']} iterations)"
              for i, r in enumerate(runs)]
    summary["paragraph"] = f"{problem.name}: sequential design ({problem.controller})\n  " + "\n  ".join(lines)
    cube = pd.DataFrame([{**e["design"], "charge_neutral_mpg": e["charge_neutral_mpg"],
                          "fuel_economy_mpg": e["fuel_economy_mpg"], "time_0_target_s": e["time_0_target_s"],
                          **{f"grade_{g:g}_mph": v for g, v in zip(o["grades_percent"], e["grade_speeds_mph"],
                                                                  strict=True)},
                          "peak_pressure_bar": e["peak_pressure_bar"], "precharge_bar": e["precharge_bar"],
                          "feasible": e["feasible"]} for e in points])
    res = Results(NAME, problem.name, summary, None, {"hypercube": cube})

    def figs(r, folder):
        from hhv_nlp.plots_design import figure_convergence, figure_feasibility

        figure_feasibility(cube, table2, folder / "feasibility.png")
        names = ["feasibility.png"]
        if runs:
            figure_convergence(runs, folder / "convergence.png")
            names.append("convergence.png")
        return names

    return res, figs
