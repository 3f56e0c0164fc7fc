"""Task ``codesign``: the six Table 1 design variables and the power management in one IPOPT NLP
(:mod:`hhv_nlp.ocp.codesign`), the Table 2 requirements as the engine scale's lower bound from their own NLPs
(:func:`~hhv_nlp.ocp.performance.smallest_scale_acceleration`,
:func:`~hhv_nlp.ocp.performance.smallest_scale_gradeability`), and the checks of the optimum: the performance NLPs
re-solved at it and the DP on the same model."""

from __future__ import annotations

import os
import time

import numpy as np

from hhv_nlp.models.design import DESIGN_NAMES
from hhv_nlp.schema import Field, ProblemError, validate

NAME = "codesign"
PARALLEL = True  # its starts, checks and trade-off points run on an executor: solve --workers / --scheduler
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
    "starts": Field("int", 1, lo=1, hi=1000),  # the start, then points of a maximin hypercube
    "hypercube_candidates": Field("int", 200, lo=1, hi=100000),
    "seed": Field("int", 1, lo=0),
    "workers": Field("int", None, lo=1, hi=256),  # processes (default: the machine's CPUs; solve --workers)
    "check_perturbation": Field("bool", True),  # the benchmark re-solved with each variable moved
    "perturbation_percent": Field("number", 2.0, lo=0.01, hi=50.0),
    "perturbation_tolerance_percent": Field("number", 0.1, lo=0.0, hi=100.0),
    "tradeoff_limits_s": Field("numbers", [], lo=0.1),  # trade-off curve: the 0-to-target limits [s]
    "tradeoff_p_max_bar": Field("numbers", [], lo=1.0),  # and the pressure limits [bar]
    "tradeoff_max_passes": Field("int", 4, lo=1, hi=100),  # joint NLPs per trade-off point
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
    o["workers"] = o["workers"] or os.cpu_count() or 1
    return o


MPH_MPS = 0.44704
PRESSURE_ACTIVE_BAR = 0.05  # the optimum's peak pressure this close to p_max: the limit binds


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
    from hhv_nlp.models.powertrain import build_truck
    from hhv_nlp.ocp.codesign_study import CoDesignSetting, run_start, start_designs
    from hhv_nlp.ocp.ipopt import SolverFailure
    from hhv_nlp.ocp.pm_options import benchmark_options
    from hhv_nlp.ocp.power_management import benchmark_results
    from hhv_nlp.plots import hybrid_figures
    from hhv_nlp.sequential.parallel import open_executor, run_all
    from hhv_nlp.tasks.codesign_checks import implementable, perturbation_check, tradeoff

    o = problem.solver
    t0 = time.perf_counter()
    soc_f = problem.soc_final if problem.soc_final is not None else problem.soc_initial
    lower = np.array([o["design_space"][n][0] for n in DESIGN_NAMES])
    upper = np.array([o["design_space"][n][1] for n in DESIGN_NAMES])
    i_s = DESIGN_NAMES.index("engine_scale")
    truck0 = build_truck(problem.vehicle, o["start"])
    say = (lambda m: None) if quiet else (lambda m: print(f"  co-design: {m}", flush=True))
    say("the smallest engine scale of each Table 2 requirement (their NLPs)")
    perf = engine_scale_bound(truck0, o, (0.5, max(1.5, upper[i_s])), quiet)
    s_min = max(c["smallest_engine_scale"] for c in perf)
    if s_min > upper[i_s]:
        raise SolverFailure(f"co-design {problem.name}: the Table 2 requirements need an engine scale of at least "
                            f"{s_min:.4f}, above the design space's {upper[i_s]:g}", "no_feasible_design",
                            solver="co-design")
    lower_eff = lower.copy()
    lower_eff[i_s] = max(lower[i_s], s_min)
    first = dict(o["start"])
    first["engine_scale"] = float(np.clip(first["engine_scale"], lower_eff[i_s], upper[i_s]))
    t_perf = time.perf_counter() - t0
    setting = CoDesignSetting(problem.vehicle, problem.cycle, problem.accumulator_fidelity, problem.soc_initial,
                              soc_f)
    starts = start_designs(first, o["starts"], lower_eff, upper, o["hypercube_candidates"], o["seed"])
    workers = min(o["workers"], max(len(starts), 2 * len(DESIGN_NAMES)))  # the starts, or one start's poll
    # the scheduler is the command line's (--scheduler), or a Dask client or cluster object a caller sets
    with open_executor(workers, o.get("scheduler")) as (executor, where):
        t1 = time.perf_counter()
        if len(starts) > 1:
            say(f"{len(starts)} starts (the first, then a maximin hypercube) on {where}")
        if len(starts) == 1:  # one start in this process, showing its progress; its polls on the executor
            runs = [run_start(setting, starts[0], lower_eff, upper, o["max_passes"], o["tol_g"], quiet,
                              o["perturbation_percent"], executor, o["perturbation_tolerance_percent"])]
        else:  # each start on a worker, its polls there in turn
            runs = run_all(run_start, [(setting, d, lower_eff, upper, o["max_passes"], o["tol_g"], True,
                                        o["perturbation_percent"], None, o["perturbation_tolerance_percent"])
                                       for d in starts], executor,
                           lambda k, n, run: say(f"start {k}/{n} done: " + _run_line(run)))
        t_starts = time.perf_counter() - t1
        ok = [run for run in runs if run["result"] is not None]
        if not ok:
            raise SolverFailure(f"co-design {problem.name}: the benchmark NLP failed at every start (IPOPT: "
                                + ", ".join(sorted({run["status"] for run in runs})) + ")", runs[0]["status"],
                                solver="co-design")
        r = min((run["result"] for run in ok), key=lambda x: x.solution.total_cost)
        truck = setting.truck(r.design)
        opts = benchmark_options("envelope")
        res = benchmark_results(truck, problem.cycle, r.solution, problem.accumulator_fidelity, problem.name, opts,
                                soc_f)
        s = res.summary
        summary = _codesign_summary(problem, o, r, s, perf, s_min, lower, lower_eff, upper, truck, t_perf)
        summary["starts"] = [_start_entry(run) for run in runs]
        summary["starts_seconds"] = t_starts
        summary["workers"] = where
        summary["implementable"] = implementable(problem, truck)
        if o["check_perturbation"]:
            summary["checks"]["perturbation"] = perturbation_check(setting, r, lower_eff, upper, o, executor, say)
        summary["tradeoff"] = tradeoff(setting, r, perf, lower, upper, s_min, o, truck, executor, say)
    summary["paragraph"] += _more_lines(summary)
    s.update(summary)
    s["solver"] = {"name": "co-design (envelope benchmark NLP and joint NLP)", "status": "ok",
                   "iterations": int(sum(p.joint.iterations for p in r.passes if p.joint)), "build_seconds": 0.0,
                   "solve_seconds": time.perf_counter() - t0}

    def figs(result, folder):
        from hhv_nlp.plots_design import figure_design_bounds, figure_tradeoff

        names = hybrid_figures(result, folder, truck.engine, truck.engine_scale)
        figure_design_bounds(s["design"], lower, upper, s_min, folder / "design.png")
        names.append("design.png")
        if any(s["tradeoff"].values()):
            figure_tradeoff(s["tradeoff"], s["fuel_economy_mpg"], o["limit_s"], problem.vehicle["accumulator"][
                "max_pressure_bar"], folder / "tradeoff.png")
            names.append("tradeoff.png")
        return names

    res.task = NAME
    return res, figs


def _run_line(run: dict) -> str:
    r = run["result"]
    if r is None:
        return f"benchmark at the start failed ({run['status']})"
    return (f"{r.passes[0].benchmark_cost_g:.2f} g -> {r.solution.total_cost:.2f} g in {len(r.passes)} benchmark "
            f"solves, {run['seconds']:.0f} s")


def _start_entry(run: dict) -> dict:
    """One start of summary.json's ``starts``: the start, its optimum, fuel, iterations and status."""
    r = run["result"]
    if r is None:
        return {"start": run["start"], "optimum": None, "fuel_g": None, "cost_g": None, "iterations": 0,
                "status": run["status"], "seconds": run["seconds"]}
    return {"start": run["start"], "optimum": dict(r.design), "fuel_g": float(np.sum(r.solution.fuel_g)),
            "cost_g": float(r.solution.total_cost), "start_cost_g": r.passes[0].benchmark_cost_g,
            "iterations": int(sum(p.joint.iterations for p in r.passes if p.joint)),
            "benchmark_solves": len(r.passes), "status": "ok", "seconds": run["seconds"]}


def _more_lines(summary: dict) -> str:
    """The paragraph's lines of the starts, the implementable controllers, the ±2 % check and the trade-off."""
    lines = []
    st = summary["starts"]
    if len(st) > 1:
        ok = [e for e in st if e["status"] == "ok"]
        lines.append(f"{len(st)} starts ({len(ok)} ok), best {min(e['cost_g'] for e in ok):.2f} g, worst "
                     f"{max(e['cost_g'] for e in ok):.2f} g, {summary['starts_seconds']:.0f} s on "
                     f"{summary['workers']}")
    for name, v in summary["implementable"].items():
        lines.append(f"the design under {name}: {v['charge_neutral_mpg']:.3f} mpg (charge-neutral)")
    c = summary["checks"].get("perturbation")
    if c:
        lines.append(f"±{c['percent']:g} % of each variable: least {c['least_difference_percent']:+.3f} % "
                     + ("(none lower beyond " if c["holds"] else "(LOWER beyond ") + f"{c['tolerance_percent']:g} %)")
    for kind, pts in summary["tradeoff"].items():
        if pts:
            lines.append(f"trade-off {kind}: " + ", ".join(
                f"{p['value']:g}: " + (f"{p['fuel_economy_mpg']:.3f} mpg" if p.get("cost_g") is not None
                                       else p["status"]) for p in pts))
    return "".join("\n  " + m for m in lines)


def _codesign_summary(problem, o, r, s, perf, s_min, lower, lower_eff, upper, truck, t_perf) -> dict:
    """The co-design's figures: design, passes, constraints with their worth in mpg per unit, checks."""
    from hhv_nlp.cycles import MPH
    from hhv_nlp.ocp.performance import acceleration_nlp, full_throttle_simulation, gradeability_nlp

    fuel_g = float(np.sum(r.solution.fuel_g))
    mpg = float(s["fuel_economy_mpg"])
    per_g = -mpg / fuel_g  # d mpg / d fuel [mpg per g]
    # the worth of the bounds: the joint NLP at the optimum (its integers held, the design within TRUST_MIN of it)
    sens = r.sensitivity
    lam = sens.bound_multipliers if sens is not None else {n: 0.0 for n in DESIGN_NAMES}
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
    # the pressure limit binds where the optimum's peak reaches it (to PRESSURE_ACTIVE_BAR); its worth is then the
    # pressure rows' multipliers of the same joint NLP (d cost / d p_max [g per bar])
    p_max = float(problem.vehicle["accumulator"]["max_pressure_bar"])
    peak = float(s["max_accumulator_pressure_bar"])
    g_per_bar = sens.pressure_g_per_bar if sens is not None else 0.0
    binds = peak >= p_max - PRESSURE_ACTIVE_BAR
    constraints.append({"name": "pressure limit", "unit": "bar", "value": peak, "limit": p_max, "active": binds,
                        "mpg_per_unit": float(per_g * g_per_bar) if binds else 0.0})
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
             f"{len(r.passes)} benchmark solves on the way, {sum(1 for p in r.passes if p.joint)} joint NLPs, "
             f"{len(r.polls)} polls ({_poll_solves(r)} benchmark solves), "
             + ("converged" if r.converged else "NOT converged (a limit of passes or polls)")
             + f", {r.seconds:.0f} s (+ {t_perf:.0f} s for the engine-scale bound)",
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
                    "joint_failures": p.joint_failures, "seconds": p.seconds} for p in r.passes],
        "polls": [{"step_percent": q.step_percent, "cost_g": q.cost_g, "improved": q.improved,
                   "best_move": _best_move(q), "from_known_integers": q.from_known_integers,
                   "from_scratch_at_its_design_g": q.centre_cost_g, "seconds": q.seconds} for q in r.polls],
        "converged": r.converged,
        "sensitivity": None if sens is None else {"status": sens.status, "iterations": sens.iterations,
                                                  "cost_g": sens.cost_g, "design": sens.design},
        "benchmark_solves": len(r.passes) + _poll_solves(r),
        "constraints": constraints,
        "checks": checks,
        "paragraph": f"{problem.name}: co-design over cycle '{problem.cycle.name}'\n  " + "\n  ".join(lines),
    }


def _poll_solves(r) -> int:
    """The benchmark solves of the polls: their moves, and their solves from scratch at their own design."""
    return sum(len(q.moves) + (q.centre_cost_g is not None) for q in r.polls)


def _best_move(q) -> dict | None:
    solved = [m for m in q.moves if m[3] is not None]
    if not solved:
        return None
    n, pct, v, c, _ = min(solved, key=lambda m: m[3])
    return {"variable": n, "move_percent": pct, "value": v, "cost_g": c}


def _fmt(d: dict) -> str:
    return ", ".join(f"{n} {d[n]:.4g}" for n in DESIGN_NAMES)
