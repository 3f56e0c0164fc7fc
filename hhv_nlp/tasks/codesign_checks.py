"""What the co-design task adds around its optimum (docs/codesign.md): the design's fuel economy under the
rule-based controllers, the benchmark NLP re-solved with each design variable moved (the ±2 % check) and the
trade-off curves, the last two as jobs on the task's executor (:mod:`hhv_nlp.ocp.codesign_study`)."""

from __future__ import annotations


def implementable(problem, truck) -> dict:
    """The design under the baseline rules and, with ``controller: improved_rules`` and its ``rules`` file, the
    improved rules: fuel economy [mpg], charge-neutral [mpg] and trace misses of each run."""
    from hhv_nlp.simulate import simulate_hybrid

    out = {}
    controllers = ["baseline_rules"] + (["improved_rules"] if problem.controller == "improved_rules" else [])
    for c in controllers:
        s = simulate_hybrid(truck, problem.cycle, problem.accumulator_fidelity, problem.soc_initial, c,
                            rules=problem.rules if c == "improved_rules" else None).summary
        out[c] = {"fuel_economy_mpg": float(s["fuel_economy_mpg"]),
                  "charge_neutral_mpg": float(s["charge_neutral_fuel_economy_mpg"]),
                  "trace_miss_intervals": int(s["trace_miss_intervals"])}
    return out


def perturbation_check(setting, r, lower, upper, o: dict, executor, say) -> dict:
    """The benchmark NLP at the optimum ``r.design`` with each free variable moved by ±``perturbation_percent``
    (within the bounds; :func:`~hhv_nlp.ocp.codesign.perturbed_designs`), each solved from scratch (the method's
    every step, its rounding included: the loop's own polls start from the optimum's integers): the loop's own
    last poll where it converged at that step from scratch, else a poll solved here. It holds when no move finds
    a cost lower than the optimum's by more than ``perturbation_tolerance_percent``."""
    from hhv_nlp.ocp.codesign import poll, serial_evaluate
    from hhv_nlp.ocp.codesign_study import executor_evaluate

    base = float(r.solution.total_cost)
    pct = o["perturbation_percent"]
    last = r.polls[-1] if r.polls else None
    from_loop = bool(r.converged and last.step_percent == pct and not last.from_known_integers)
    if not from_loop:
        evaluate = serial_evaluate(setting.build) if executor is None else executor_evaluate(setting, executor)
        tol_g = 1e-2 * o["perturbation_tolerance_percent"] * base
        last, _, _ = poll(evaluate, r.design, base, lower, upper, pct, tol_g, say)
    entries = [{"variable": n, "move_percent": m, "value": v, "cost_g": c, "status": st,
                "difference_percent": None if c is None else 100.0 * (c - base) / base}
               for n, m, v, c, st in last.moves]
    solved = [e["difference_percent"] for e in entries if e["difference_percent"] is not None]
    tol = o["perturbation_tolerance_percent"]
    return {"percent": pct, "tolerance_percent": tol, "optimum_cost_g": base, "moves": entries,
            "the_loops_last_poll": from_loop, "failed": sum(1 for e in entries if e["cost_g"] is None),
            "least_difference_percent": min(solved) if solved else None,
            "holds": bool(solved) and min(solved) >= -tol}


def tradeoff(setting, r, perf: list[dict], lower, upper, scale_min: float, o: dict, truck, executor, say) -> dict:
    """The trade-off curves: the co-design loop re-solved from the optimum at each 0-to-target limit of
    ``tradeoff_limits_s`` and each pressure limit of ``tradeoff_p_max_bar``
    (:func:`~hhv_nlp.ocp.codesign_study.tradeoff_point`), each point with its fuel economy [mpg]. ``lower``: the
    design space's bounds; ``scale_min``: the engine scale's bound at the problem's own Table 2 limits."""
    from hhv_nlp.ocp.codesign_study import tradeoff_point
    from hhv_nlp.sequential.parallel import run_all

    grade_min = max([c["smallest_engine_scale"] for c in perf[1:]], default=0.0)
    table2 = {"target_speed_mph": o["target_speed_mph"], "shift_time_s": o["shift_time_s"]}
    jobs = [(kind, v) for kind, key in (("limit_s", "tradeoff_limits_s"), ("p_max_bar", "tradeoff_p_max_bar"))
            for v in o[key]]
    out: dict = {"limit_s": [], "p_max_bar": []}
    if not jobs:
        return out
    say(f"trade-off: {len(jobs)} re-solves from the optimum")
    got = run_all(tradeoff_point, [(setting, kind, v, r.design, lower, upper, grade_min, scale_min, table2,
                                    o["tradeoff_max_passes"], o["tol_g"], o["perturbation_percent"],
                                    o["perturbation_tolerance_percent"])
                                   for kind, v in jobs], executor,
                  lambda k, n, p: say(f"trade-off {k}/{n}: {p['kind']} {p['value']:g}: "
                                      + (f"{p['cost_g']:.2f} g" if p["cost_g"] is not None else p["status"])))
    distance = setting.cycle.distance_m
    for p in got:
        if p["cost_g"] is not None:
            p["fuel_economy_mpg"] = float(truck.fuel_economy_mpg(p["fuel_g"] / 1e3, distance))
        out[p["kind"]].append(p)
    for pts in out.values():
        pts.sort(key=lambda p: p["value"])
    return out

