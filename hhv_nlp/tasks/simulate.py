"""Task ``simulate``: the backward-facing simulation over the cycle, conventional (stock shift schedule) or hybrid
(a rule-based controller)."""

from __future__ import annotations

from hhv_nlp.schema import Field, validate

NAME = "simulate"
SPEC = {
    # a run that misses the trace is a failure (exit 1) unless this is true: then its figures are reported
    "allow_trace_miss": Field("bool", False),
}


def options(p: dict, design: dict, src: str, base, cycle) -> dict:
    return validate(dict(p["solver"]), SPEC, src, "solver.")


def run(problem, quiet: bool = True):
    from hhv_nlp.models.powertrain import build_truck
    from hhv_nlp.plots import conventional_figures, hybrid_figures
    from hhv_nlp.simulate import simulate_conventional, simulate_hybrid

    truck = build_truck(problem.vehicle, problem.design)
    if problem.powertrain == "conventional":
        res = simulate_conventional(truck, problem.cycle, problem.name, quiet=quiet)
        _check_trace(res.summary, problem)
        return res, (lambda r, folder: conventional_figures(r, folder, truck.engine, truck.engine_scale))
    res = simulate_hybrid(truck, problem.cycle, problem.accumulator_fidelity, problem.soc_initial,
                          problem.controller, problem.name, quiet=quiet, rules=problem.rules)
    _check_trace(res.summary, problem)
    return res, (lambda r, folder: hybrid_figures(r, folder, truck.engine, truck.engine_scale))


def _check_trace(summary: dict, problem) -> None:
    """A simulation that could not follow its cycle reports no fuel economy, unless the file asks for it."""
    from hhv_nlp.ocp.ipopt import SolverFailure

    missed = summary.get("trace_miss_intervals", 0)
    if missed and not problem.solver.get("allow_trace_miss", False):
        raise SolverFailure(f"simulation of {problem.name} over cycle '{problem.cycle.name}': the trace is missed in "
                            f"{missed} of {problem.cycle.n_intervals} intervals (engine torque short by up to "
                            f"{summary.get('max_torque_deficit_nm', 0.0):.0f} N m)", "trace_not_followed",
                            solver="simulation")
