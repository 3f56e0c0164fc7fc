"""Task ``benchmark``: the DP's power-management problem as an IPOPT NLP, by the collocation or the envelope
method (:mod:`hhv_nlp.ocp.power_management`)."""

from __future__ import annotations

from pathlib import Path

from hhv_nlp.cycles import Cycle
from hhv_nlp.ocp.pm_options import (
    ENVELOPE_DEFAULTS,
    ENVELOPE_OPTIONS,
    RELAXED_RETRIES,
    SEARCH_MOVES,
    SOLVE_METHODS,
    BenchmarkOptions,
    read_warm_start,
)
from hhv_nlp.schema import Field, ProblemError, validate

NAME = "benchmark"
D = BenchmarkOptions()  # the defaults, written once
# the solver options of a problem file: BenchmarkOptions' fields with their defaults, each with its allowed range
SPEC = {
    "method": Field("str", "envelope", choices=SOLVE_METHODS),  # envelope: hhv_nlp/ocp/envelope.py
    "transcription": Field("str", D.transcription, choices=("trapezoidal", "hermite_simpson")),
    "terminal": Field("str", D.terminal, choices=("penalty", "window")),
    "alpha_kg": Field("number", D.alpha_kg, lo=0.0),
    "window": Field("number", D.window, lo=0.0, hi=1.0),
    "max_iter": Field("int", D.max_iter, lo=1),
    "tol": Field("number", D.tol, lo=1e-12, hi=1.0),
    "rounding_passes": Field("int", D.rounding_passes, lo=1, hi=50),
    # false: gears at the continuation's PM torque (one solve less)
    "rounding_gear_solve": Field("bool", D.rounding_gear_solve),
    # the continuation goes from a smooth clutch to a sharp one
    "clutch_smoothing": Field("numbers", list(D.clutch_smoothing), lo=1e-6, hi=10.0, decreasing=True),
    "continuation_max_iter": Field("int", D.continuation_max_iter, lo=1),
    "clutch_search_passes": Field("int", D.clutch_search_passes, lo=0, hi=200),
    "clutch_search_max_iter": Field("int", D.clutch_search_max_iter, lo=1),  # null: max_iter
    "clutch_search_moves": Field("str", D.clutch_search_moves, choices=SEARCH_MOVES),
    "clutch_search_trust": Field("number", D.clutch_search_trust, lo=1e-6, hi=1.0),
    "clutch_search_fraction": Field("number", D.clutch_search_fraction, lo=1e-6, hi=1.0),
    "window_search_passes": Field("int", D.window_search_passes, lo=0, hi=500),
    "window_search_length": Field("int", D.window_search_length, lo=2),
    "window_search_margin": Field("int", D.window_search_margin, lo=0),  # null: a re-solve frees the whole cycle
    # whole-cycle re-solves when the local windows run out
    "window_search_polish": Field("int", D.window_search_polish, lo=0, hi=100),
    "acceptable_tol": Field("number", D.acceptable_tol, lo=1e-12, hi=1e3),
    "acceptable_obj_change_tol": Field("number", D.acceptable_obj_change_tol, lo=0.0, hi=1.0),
    "relaxed_only": Field("bool", D.relaxed_only),
    "warm_start": Field("str", D.warm_start),  # none | rules | a results folder (checked in load_problem)
    "relaxed_retry": Field("str", D.relaxed_retry, choices=RELAXED_RETRIES),
    "search_from": Field("str", D.search_from),  # none | a results folder whose gears and clutch start the search
}


def options(p: dict, design: dict, src: str, base: Path, cycle: Cycle) -> dict:
    o = validate(dict(p["solver"]), SPEC, src, "solver.")
    o["clutch_smoothing"] = tuple(o["clutch_smoothing"])
    if o["method"] == "envelope":
        # the envelope method takes the few settings a user must decide; the rest are internal, with defaults that
        # work on every followable cycle (a file that changes only its cycle gets a result it can trust)
        for key in p["solver"]:
            if key not in ENVELOPE_OPTIONS:
                raise ProblemError(f"{src}: key 'solver.{key}': not used by solver.method envelope, whose other "
                                   f"settings are internal (expected only {', '.join(ENVELOPE_OPTIONS)}; "
                                   "docs/envelope.md)")
        o.update({k: v for k, v in ENVELOPE_DEFAULTS.items() if k not in p["solver"]})
    if p["powertrain"] != "hybrid":
        raise ProblemError(f"{src}: key 'powertrain': task benchmark optimises the hybrid's power split (hybrid)")
    fidelity = p["model"]["accumulator"]
    if o["warm_start"] not in ("none", "rules"):
        o["warm_start"] = _results_folder(o["warm_start"], "warm_start", "none, rules or ", base, cycle, fidelity, src)
    if o["search_from"] != "none":
        o["search_from"] = _results_folder(o["search_from"], "search_from", "none or ", base, cycle, fidelity, src)
    return o


def _results_folder(spec: str, key: str, other: str, base: Path, cycle: Cycle, fidelity: str, src: str) -> str:
    """``solver.<key>`` naming a results folder (relative to the problem file): checked now, so that a bad
    folder stops the run before anything is solved or written; ``other``: the key's other values, for the
    message."""
    folder = Path(spec)
    folder = folder if folder.is_absolute() else base / folder
    try:
        read_warm_start(folder, cycle.n_intervals, fidelity == "thermal")
    except ValueError as exc:
        raise ProblemError(f"{src}: key 'solver.{key}': expected {other}a results folder of a hybrid run on this "
                           f"cycle; {exc}") from None
    return str(folder)


def run(problem, quiet: bool = True):
    from hhv_nlp.models.powertrain import build_truck
    from hhv_nlp.ocp.pm_options import BenchmarkOptions
    from hhv_nlp.ocp.power_management import benchmark_results, solve_benchmark
    from hhv_nlp.plots import hybrid_figures

    truck = build_truck(problem.vehicle, problem.design)
    o = problem.solver
    soc_f = problem.soc_final if problem.soc_final is not None else problem.soc_initial
    opts = BenchmarkOptions(**o)
    sol = solve_benchmark(truck, problem.cycle, problem.accumulator_fidelity, problem.soc_initial, soc_f, opts,
                          quiet)
    res = benchmark_results(truck, problem.cycle, sol, problem.accumulator_fidelity, problem.name, opts, soc_f)
    return res, (lambda r, folder: hybrid_figures(r, folder, truck.engine, truck.engine_scale))
