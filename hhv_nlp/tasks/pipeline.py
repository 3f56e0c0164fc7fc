"""Task ``pipeline``: the paper's Fig. 1 end to end. The conventional baseline, stage 1 of the design study
(baseline rules), the DP and the benchmark NLP at the stage-1 design, the improved rules fitted to that DP,
and stage 2 (improved rules, the lower pressure limit), with a reproduction report beside the paper's numbers
(:mod:`hhv_nlp.reproduction`).

Each stage is the task of its own name on a problem derived from the pipeline's (same vehicle, cycle and
accumulator model); its results go to a sub-folder of the pipeline's folder, written with the rest in one
piece.
"""

from __future__ import annotations

import copy
import time
from dataclasses import replace

from hhv_nlp.schema import Field, ProblemError, validate

NAME = "pipeline"
PARALLEL = True  # the design studies' evaluations (solve --workers / --scheduler)
SPEC = {
    # the design studies' solver options (task sequential_design), both stages; stage2 overrides for stage 2
    "design_study": Field("mapping", {}),
    "stage2": Field("mapping", {}),
    "stage2_max_pressure_bar": Field("number", 350.0, lo=10.0, hi=1000.0),
    # the DP benchmark at the stage-1 design (task dp's options) and its accumulator model
    "dp": Field("mapping", {"soc_points": 201, "stroke_points": 41}),
    "benchmark_accumulator": Field("str", "adiabatic", choices=("isothermal", "adiabatic", "thermal")),
    "benchmark_soc": Field("number", 0.5, lo=0.0, hi=1.0),  # the DP's and the NLP's SOC, start = end
    "benchmark_nlp": Field("bool", True),  # the envelope NLP at the stage-1 design beside the DP
    "calibrate_rules": Field("bool", True),  # hhv-nlp extract-rules' calibration (docs/improved_rules.md)
    "workers": Field("int", None, lo=1, hi=256),
}


def _stage_solver(p: dict, task: str, solver: dict, src: str, key: str, base, cycle, design) -> dict:
    """A stage's solver options validated by its task, errors naming the pipeline's key."""
    from hhv_nlp.tasks import TASKS

    q = copy.deepcopy(p)
    q["task"], q["solver"] = task, dict(solver)
    try:
        return TASKS[task].options(q, design, src, base, cycle)
    except ProblemError as exc:
        raise ProblemError(str(exc).replace("key 'solver.", f"key 'solver.{key}.")) from None


def options(p: dict, design: dict, src: str, base, cycle) -> dict:
    o = validate(dict(p["solver"]), SPEC, src, "solver.")
    if p["powertrain"] != "hybrid":
        raise ProblemError(f"{src}: key 'powertrain': the pipeline designs the hybrid (powertrain: hybrid)")
    if p["controller"] not in (None, "baseline_rules"):
        raise ProblemError(f"{src}: key 'controller': the pipeline's stage 1 drives with baseline_rules and its "
                           f"stage 2 with the rules it extracts; got {p['controller']!r}")
    study = dict(o["design_study"], workers=o["workers"])
    o["stage1_solver"] = _stage_solver(p, "sequential_design", study, src, "design_study", base, cycle, design)
    o["stage2_solver"] = _stage_solver(p, "sequential_design", dict(study, **o["stage2"]), src, "stage2", base,
                                       cycle, design)
    q = dict(p, model=dict(p["model"], accumulator=o["benchmark_accumulator"]))
    o["dp_solver"] = _stage_solver(q, "dp", o["dp"], src, "dp", base, cycle, design)
    o["nlp_solver"] = _stage_solver(q, "benchmark", {}, src, "benchmark", base, cycle, design)
    return o


def run(problem, quiet: bool = True):
    from hhv_nlp.control.extraction import fitted_rules
    from hhv_nlp.models.powertrain import build_truck
    from hhv_nlp.ocp.ipopt import SolverFailure
    from hhv_nlp.reproduction import stage_figures, write_report
    from hhv_nlp.results import Results
    from hhv_nlp.simulate import simulate_conventional, simulate_hybrid
    from hhv_nlp.tasks import benchmark, dp, sequential_design

    o = problem.solver
    stages: dict[str, tuple] = {}  # name: (Results, figure writer, seconds)
    times: dict[str, float] = {}

    def stage(name: str, fn):
        if not quiet:
            print(f"pipeline: {name}", flush=True)
        t0 = time.perf_counter()
        out = fn()
        times[name] = time.perf_counter() - t0
        if not quiet:
            print(f"pipeline: {name} done in {times[name]:.0f} s", flush=True)
        return out

    def sub(task: str, solver: dict, **kw):
        solver = dict(solver)
        if task == "sequential_design":  # --workers / --scheduler of the command line, when given
            solver.update(workers=o["workers"] or solver["workers"], scheduler=o.get("scheduler"))
        return replace(problem, task=task, solver=solver, **kw)

    conv_truck = build_truck(problem.vehicle, dict(problem.design, engine_scale=1.0))
    res = stage("conventional", lambda: simulate_conventional(conv_truck, problem.cycle, "conventional"))
    stages["conventional"] = (res, None)

    p1 = sub("sequential_design", o["stage1_solver"], name="stage1", controller="baseline_rules", rules=None)
    res1, figs1 = stage("stage1", lambda: sequential_design.run(p1, quiet))
    stages["stage1"] = (res1, figs1)
    design1 = dict(res1.summary["design"])
    truck1 = build_truck(problem.vehicle, design1)

    bench = dict(design=design1, accumulator_fidelity=o["benchmark_accumulator"], soc_initial=o["benchmark_soc"],
                 soc_final=o["benchmark_soc"])
    res_dp, figs_dp = stage("dp", lambda: dp.run(sub("dp", o["dp_solver"], name="dp", **bench), quiet))
    stages["dp"] = (res_dp, figs_dp)
    failures: dict[str, dict] = {}
    if o["benchmark_nlp"]:
        # the NLP is the DP's cross-check here (the rules are fitted to the DP): a failure is reported in the
        # summary and the report, with IPOPT's status, and the pipeline goes on
        try:
            res_nlp, figs_nlp = stage("nlp", lambda: benchmark.run(sub("benchmark", o["nlp_solver"], name="nlp",
                                                                       **bench), quiet))
            stages["nlp"] = (res_nlp, figs_nlp)
        except SolverFailure as exc:
            failures["nlp"] = {"status": exc.status, "message": " ".join(str(exc).split())}
            if not quiet:
                print(f"pipeline: nlp failed ({exc.status}); the pipeline goes on without it", flush=True)

    rules, points = stage("rules", lambda: fitted_rules(truck1, problem.cycle, res_dp.timeseries,
                                                        {"result": "dp", "design": design1},
                                                        o["benchmark_accumulator"], o["benchmark_soc"],
                                                        o["calibrate_rules"], quiet))

    def at_design(design: dict, controller: str, vehicle: dict | None = None) -> Results:
        truck = build_truck(vehicle or problem.vehicle, design)
        return simulate_hybrid(truck, problem.cycle, problem.accumulator_fidelity, problem.soc_initial, controller,
                               problem_name=f"stage-1 design, {controller}",
                               rules=rules if controller == "improved_rules" else None)

    vehicle2 = copy.deepcopy(problem.vehicle)
    vehicle2["accumulator"]["max_pressure_bar"] = o["stage2_max_pressure_bar"]
    stages["stage1_improved_rules"] = (stage("stage1_improved_rules",
                                             lambda: at_design(design1, "improved_rules", vehicle2)), None)
    p2 = sub("sequential_design", o["stage2_solver"], name="stage2", controller="improved_rules", rules=rules,
             vehicle=vehicle2)
    table = sequential_design.reusable_table(res1.summary, o["stage1_solver"], o["stage2_solver"])
    res2, figs2 = stage("stage2", lambda: sequential_design.run(p2, quiet, table=table))
    stages["stage2"] = (res2, figs2)

    summary = {name: _key_figures(r.summary) for name, (r, _) in stages.items()}
    summary = {
        "stages": summary,
        "failed_stages": failures,
        "stage_seconds": times,
        "rules": {"power_split": dict(rules.split.__dict__), "fit": rules.fit},
        "design": res2.summary["design"],
        "fuel_economy_mpg": res2.summary["fuel_economy_mpg"],
        "solver": {"name": "pipeline (paper Fig. 1)", "status": "ok", "iterations": 0, "build_seconds": 0.0,
                   "solve_seconds": sum(times.values())},
    }
    summary["paragraph"] = "\n  ".join(
        [f"{problem.name}: the paper's sequential method end to end"]
        + [f"{n}: {s.get('fuel_economy_mpg', float('nan')):.3f} mpg"
           + (f" (charge-neutral {s['charge_neutral_mpg']:.3f})" if s.get("charge_neutral_mpg") else "")
           + f", {times.get(n, 0.0):.0f} s" for n, s in summary["stages"].items()])
    res = Results(NAME, problem.name, summary)

    def figs(r, folder):
        names = stage_figures(stages, rules, points, truck1, folder)
        write_report(r.full_summary(), stages, rules, folder / "reproduction.md", names)
        return names + ["reproduction.md"]

    return res, figs


def _key_figures(s: dict) -> dict:
    keys = ("fuel_kg", "fuel_economy_mpg", "charge_neutral_fuel_economy_mpg", "design", "soc_initial", "soc_final",
            "regenerated_energy_kj", "mean_bsfc_g_kwh", "shifts", "max_accumulator_pressure_bar", "controller")
    out = {k: s[k] for k in keys if k in s}
    if "charge_neutral_fuel_economy_mpg" in out:
        out["charge_neutral_mpg"] = out.pop("charge_neutral_fuel_economy_mpg")
    return out
