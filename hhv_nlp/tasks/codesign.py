"""Task ``codesign``: the six Table 1 design variables and the power management in one IPOPT NLP
(:mod:`hhv_nlp.ocp.codesign`), the Table 2 requirements as the engine scale's lower bound from their own NLPs
(:func:`~hhv_nlp.ocp.performance.smallest_scale_acceleration`,
:func:`~hhv_nlp.ocp.performance.smallest_scale_gradeability`), and the checks of the optimum: the performance NLPs
re-solved at it and the DP on the same model."""

from __future__ import annotations

import time

import numpy as np

from hhv_nlp.models.design import DESIGN_NAMES
from hhv_nlp.schema import Field, ProblemError, validate

NAME = "codesign"
SPEC = {
    "design_space": Field("mapping", None),  # name: [lower, upper] in the name's units (default: Table 1)
    "start": Field("mapping", None),  # the first design (default: the problem's design)
    "max_passes": Field("int", 12, lo=1, hi=100),  # joint NLPs of the co-design loop
    "tol_g": Field("number", 0.05, lo=0.0),  # a joint NLP saving less at its integers ends the loop
    "target_speed_mph": Field("number", 45.0, lo=1.0, hi=80.0),
    "limit_s": Field("number", 24.0, lo=0.1),
    "shift_time_s": Field("number", 0.6, lo=0.0, hi=3.0),
    "grades_percent": Field("numbers", [2.0, 3.0], lo=0.0, hi=40.0, min_length=1),
    "min_speeds_mph": Field("numbers", [55.0, 45.0], lo=0.0, hi=100.0, min_length=1),
    "check_dp": Field("bool", True),  # the DP at the optimum, same model and terminal condition
    "dp_soc_points": Field("int", 201, lo=3, hi=5001),
    "dp_stroke_points": Field("int", 41, lo=3, hi=1001),
    "dp_tolerance_percent": Field("number", 0.5, lo=0.0, hi=100.0),
}
FIDELITIES = ("isothermal", "adiabatic")  # the DP check's one-state models (the thermal DP is a research tool)


def options(p: dict, design: dict, src: str, base, cycle) -> dict:
    from hhv_nlp.tasks.sequential_design import design_space_option

    o = validate(dict(p["solver"]), SPEC, src, "solver.")
    if p["powertrain"] != "hybrid":
        raise ProblemError(f"{src}: key 'powertrain': the co-design sizes the hybrid (powertrain: hybrid)")
    if p["model"]["accumulator"] not in FIDELITIES:
        raise ProblemError(f"{src}: key 'model.accumulator': the co-design takes {' or '.join(FIDELITIES)} "
                           f"(its DP check solves the same model), got {p['model']['accumulator']!r}")
    if len(o["grades_percent"]) != len(o["min_speeds_mph"]):
        raise ProblemError(f"{src}: key 'solver.min_speeds_mph': expected one limit per grade "
                           f"({len(o['grades_percent'])}), got {len(o['min_speeds_mph'])}")
    o["design_space"] = design_space_option(o["design_space"], src)
    start = dict(design)
    for k, v in (o["start"] or {}).items():
        if k not in DESIGN_NAMES:
            raise ProblemError(f"{src}: unknown key 'solver.start.{k}'; allowed keys: {', '.join(DESIGN_NAMES)}")
        lo, hi = o["design_space"][k]
        if not isinstance(v, int | float) or not lo <= v <= hi:
            raise ProblemError(f"{src}: key 'solver.start.{k}': expected a number in the design space [{lo:g}, "
                               f"{hi:g}], got {v!r}")
        start[k] = float(v)
    o["start"] = {n: float(start[n]) for n in DESIGN_NAMES}
    return o


MPH_MPS = 0.44704


def engine_scale_bound(truck, o: dict, bounds: tuple[float, float], quiet: bool) -> list[dict]:
    """Each Table 2 requirement's smallest engine scale within ``bounds`` (its own NLP), as constraint entries;
    the acceleration's with d s_min / d limit from the NLP's multiplier."""
    from hhv_nlp.ocp.engine_sizing import smallest_scale_acceleration, smallest_scale_gradeability

    acc = smallest_scale_acceleration(truck, o["target_speed_mph"] * MPH_MPS, o["limit_s"], o["shift_time_s"],
                                      bounds, quiet=quiet)
    out = [{"name": f"time 0-{o['target_speed_mph']:g} mph", "unit": "s", "limit": o["limit_s"],
            "smallest_engine_scale": acc["engine_scale"], "final_gear": acc["final_gear"],
            "d_scale_d_limit": acc.get("d_scale_d_limit")}]
    for g, v in zip(o["grades_percent"], o["min_speeds_mph"], strict=True):
        r = smallest_scale_gradeability(truck, float(np.arctan(g / 100.0)), v * MPH_MPS, bounds, quiet)
        if r["engine_scale"] is None:
            from hhv_nlp.ocp.ipopt import SolverFailure

            raise SolverFailure(f"co-design: no engine scale in [{bounds[0]:g}, {bounds[1]:g}] holds {v:g} mph on "
                                f"{g:g} %", "no_feasible_design", solver="co-design")
        out.append({"name": f"speed on {g:g} %", "unit": "mph", "limit": v, "smallest_engine_scale":
                    r["engine_scale"], "gear": r["gear"]})
    return out


def run(problem, quiet: bool = True):
    import copy

    from hhv_nlp.models.powertrain import build_truck
    from hhv_nlp.ocp.codesign import codesign
    from hhv_nlp.ocp.envelope import EnvelopeNLP
    from hhv_nlp.ocp.ipopt import SolverFailure
    from hhv_nlp.ocp.pm_options import benchmark_options
    from hhv_nlp.ocp.power_management import benchmark_results
    from hhv_nlp.plots import hybrid_figures

    o = problem.solver
    t0 = time.perf_counter()
    soc_f = problem.soc_final if problem.soc_final is not None else problem.soc_initial
    fidelity = problem.accumulator_fidelity
    lower = np.array([o["design_space"][n][0] for n in DESIGN_NAMES])
    upper = np.array([o["design_space"][n][1] for n in DESIGN_NAMES])
    i_s = DESIGN_NAMES.index("engine_scale")
    truck0 = build_truck(problem.vehicle, o["start"])
    if not quiet:
        print("  co-design: the smallest engine scale of each Table 2 requirement (their NLPs)", flush=True)
    perf = engine_scale_bound(truck0, o, (0.5, max(1.5, upper[i_s])), quiet)
    s_min = max(c["smallest_engine_scale"] for c in perf)
    if s_min > upper[i_s]:
        raise SolverFailure(f"co-design {problem.name}: the Table 2 requirements need an engine scale of at least "
                            f"{s_min:.4f}, above the design space's {upper[i_s]:g}", "no_feasible_design",
                            solver="co-design")
    lower_eff = lower.copy()
    lower_eff[i_s] = max(lower[i_s], s_min)
    start = dict(o["start"])
    start["engine_scale"] = float(np.clip(start["engine_scale"], lower_eff[i_s], upper[i_s]))
    t_perf = time.perf_counter() - t0
    opts = benchmark_options("envelope")

    def build(d: dict):
        return EnvelopeNLP(build_truck(copy.deepcopy(problem.vehicle), d), problem.cycle, fidelity,
                           problem.soc_initial, soc_f, opts)

    r = codesign(build, start, lower_eff, upper, o["max_passes"], o["tol_g"], quiet)
    truck = r.nlp.truck
    res = benchmark_results(truck, problem.cycle, r.solution, fidelity, problem.name, opts, soc_f)
    s = res.summary
    summary = _codesign_summary(problem, o, r, s, perf, s_min, lower, lower_eff, upper, truck, t_perf, quiet)
    s.update(summary)
    s["solver"] = {"name": "co-design (envelope benchmark NLP and joint NLP)", "status": "ok",
                   "iterations": int(sum(p.joint.iterations for p in r.passes if p.joint)), "build_seconds": 0.0,
                   "solve_seconds": time.perf_counter() - t0}

    def figs(result, folder):
        from hhv_nlp.plots_design import figure_design_bounds

        names = hybrid_figures(result, folder, truck.engine, truck.engine_scale)
        figure_design_bounds(s["design"], lower, upper, s_min, folder / "design.png")
        return names + ["design.png"]

    res.task = NAME
    return res, figs


def _codesign_summary(problem, o, r, s, perf, s_min, lower, lower_eff, upper, truck, t_perf, quiet) -> dict:
    """The co-design's figures: design, passes, constraints with their worth in mpg per unit, checks."""
    from hhv_nlp.cycles import MPH
    from hhv_nlp.ocp.performance import acceleration_nlp, full_throttle_simulation, gradeability_nlp

    fuel_g = float(np.sum(r.solution.fuel_g))
    mpg = float(s["fuel_economy_mpg"])
    per_g = -mpg / fuel_g  # d mpg / d fuel [mpg per g]
    last = next((p.joint for p in reversed(r.passes) if p.joint is not None), None)
    lam = last.bound_multipliers if last is not None else {n: 0.0 for n in DESIGN_NAMES}
    constraints = []
    design = {n: float(r.design[n]) for n in DESIGN_NAMES}
    for i, n in enumerate(DESIGN_NAMES):
        for side, bound in (("lower", lower_eff[i]), ("upper", upper[i])):
            if lower[i] == upper[i]:
                continue
            active = abs(design[n] - bound) <= 1e-6 * max(1.0, abs(bound))
            # lam: d cost / d (active bound) [g per unit]; the worth of the bound in mpg per unit
            constraints.append({"name": f"{n} {side} bound", "value": design[n], "limit": float(bound),
                                "active": bool(active), "mpg_per_unit": float(per_g * lam[n]) if active else 0.0})
    s_entry = next(c for c in constraints if c["name"] == "engine_scale lower bound")
    acc = perf[0]
    worth_s = s_entry["mpg_per_unit"]
    for c in perf:
        binding = c["smallest_engine_scale"] == s_min and s_entry["active"]
        c_out = {"name": c["name"], "limit": c["limit"], "unit": c["unit"], "smallest_engine_scale":
                 c["smallest_engine_scale"], "active": bool(binding)}
        if c is acc and acc.get("d_scale_d_limit") is not None:
            c_out["mpg_per_unit"] = float(worth_s * acc["d_scale_d_limit"]) if binding else 0.0
        constraints.append(c_out)
    # checks of the optimum: Table 2 by the performance NLPs at it, the DP on the same model
    sim = full_throttle_simulation(truck, o["target_speed_mph"] * MPH, 0.0, "adiabatic", o["shift_time_s"], False)
    acc_t = acceleration_nlp(truck, o["target_speed_mph"] * MPH, 0.0, "adiabatic", o["shift_time_s"], False, sim)
    grades = [gradeability_nlp(truck, float(np.arctan(g / 100.0)))["speed_mps"] / MPH for g in o["grades_percent"]]
    perf_check = {"time_0_target_s": float(acc_t["time_s"]), "grade_speeds_mph": grades,
                  "meets_table2": bool(acc_t["time_s"] <= o["limit_s"] + 1e-3 and all(
                      v >= m - 1e-3 for v, m in zip(grades, o["min_speeds_mph"], strict=True)))}
    checks = {"table2_at_optimum": perf_check}
    if o["check_dp"]:
        from hhv_nlp.dp import DPOptions, solve_dp

        soc_f = problem.soc_final if problem.soc_final is not None else problem.soc_initial
        dp = solve_dp(truck, problem.cycle, problem.accumulator_fidelity, problem.soc_initial, soc_f,
                      DPOptions(soc_points=o["dp_soc_points"], stroke_points=o["dp_stroke_points"]), quiet=True)
        diff = 100.0 * (r.solution.total_cost - dp.total_cost) / dp.total_cost
        checks["dp_at_optimum"] = {"dp_cost_g": float(dp.total_cost), "dp_fuel_g": float(dp.fuel_g.sum()),
                                   "nlp_cost_g": float(r.solution.total_cost), "difference_percent": float(diff),
                                   "tolerance_percent": o["dp_tolerance_percent"],
                                   "within_tolerance": bool(abs(diff) <= o["dp_tolerance_percent"])}
    start_pass = r.passes[0]
    lines = [f"start: benchmark {start_pass.benchmark_cost_g:.2f} g at " + _fmt(start_pass.design),
             f"optimum: {r.solution.total_cost:.2f} g, {mpg:.3f} mpg at " + _fmt(design),
             f"engine scale at least {s_min:.4f} (" + ", ".join(f"{c['name']} {c['smallest_engine_scale']:.4f}"
                                                              for c in perf) + ")",
             f"{len(r.passes)} benchmark solves, {sum(1 for p in r.passes if p.joint)} joint NLPs, "
             f"{r.seconds:.0f} s (+ {t_perf:.0f} s for the engine-scale bound)",
             f"Table 2 at the optimum: {perf_check['time_0_target_s']:.3f} s, "
             + ", ".join(f"{v:.2f} mph" for v in grades) + (" (met)" if perf_check["meets_table2"] else " (NOT met)")]
    if "dp_at_optimum" in checks:
        c = checks["dp_at_optimum"]
        lines.append(f"DP at the optimum: {c['dp_cost_g']:.2f} g, NLP {c['difference_percent']:+.3f} % "
                     + ("(within " if c["within_tolerance"] else "(NOT within ") + f"{c['tolerance_percent']:g} %)")
    return {
        "design": design,
        "design_start": dict(start_pass.design),
        "start_benchmark_cost_g": start_pass.benchmark_cost_g,
        "engine_scale_lower_bound": s_min,
        "passes": [{"design": p.design, "benchmark_cost_g": p.benchmark_cost_g,
                    "joint_cost_g": p.joint.cost_g if p.joint else None,
                    "joint_status": p.joint.status if p.joint else None,
                    "joint_iterations": p.joint.iterations if p.joint else None,
                    "joint_failures": p.joint_failures} for p in r.passes],
        "constraints": constraints,
        "checks": checks,
        "paragraph": f"{problem.name}: co-design over cycle '{problem.cycle.name}'\n  " + "\n  ".join(lines),
    }


def _fmt(d: dict) -> str:
    return ", ".join(f"{n} {d[n]:.4g}" for n in DESIGN_NAMES)
