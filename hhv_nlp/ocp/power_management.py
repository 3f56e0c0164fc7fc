"""The power-management benchmark NLP behind one interface: solve by the problem's method, and its results.

The two methods solve the same problem (the DP's, as an NLP): ``collocation`` (:class:`BenchmarkNLP`, relaxed
gears and clutch, continuation, rounding and searches) and ``envelope`` (:class:`EnvelopeNLP`, the relaxation on
each interval's engine-path fuel envelope, rounding, one integer solve and the clutch search). Both share
:class:`~hhv_nlp.ocp.pm_problem.PowerManagementProblem` (data, hydraulics, pricing), one IPOPT wrapper
(:func:`hhv_nlp.ocp.ipopt.run_ipopt`), one clutch search (:mod:`hhv_nlp.ocp.clutch_search`) and return a
:class:`~hhv_nlp.ocp.pm_solution.BenchmarkSolution`.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from hhv_nlp.cycles import Cycle
from hhv_nlp.models.powertrain import Truck
from hhv_nlp.ocp.collocation import BenchmarkNLP
from hhv_nlp.ocp.envelope import EnvelopeNLP
from hhv_nlp.ocp.pm_options import BenchmarkOptions, benchmark_options
from hhv_nlp.ocp.pm_solution import BenchmarkSolution
from hhv_nlp.pm_results import power_management_results


def solve_benchmark(truck: Truck, cycle: Cycle, fidelity: str = "adiabatic", soc_initial: float = 0.5,
                    soc_final: float | None = None, options: BenchmarkOptions | None = None,
                    quiet: bool = True, gas_temperature_initial_k: float | None = None) -> BenchmarkSolution:
    """Build and solve the benchmark NLP by ``options.method``: collocation (:mod:`hhv_nlp.ocp.collocation`) or
    envelope (:mod:`hhv_nlp.ocp.envelope`); ``options`` None: the defaults."""
    options = benchmark_options() if options is None else options
    if options.method == "envelope":
        return EnvelopeNLP(truck, cycle, fidelity, soc_initial, soc_final, options,
                           gas_temperature_initial_k).solve(quiet=quiet)
    nlp = BenchmarkNLP(truck, cycle, fidelity, soc_initial, soc_final, options, gas_temperature_initial_k)
    return nlp.solve(quiet=quiet)


def benchmark_results(truck: Truck, cycle: Cycle, sol: BenchmarkSolution, fidelity: str, problem_name: str,
                      options: BenchmarkOptions, soc_final_target: float):
    """Results in the common schema, with the relaxed bound, the integer result and the solver's figures."""
    fuel = float(sol.fuel_g.sum())
    summary = {
        "controller": ("direct-collocation NLP" if options.method == "collocation"
                       else "direct-collocation NLP (fuel envelope)"),
        "terminal_cost_g": sol.total_cost - fuel,
        # null when the relaxed problem was not solved (option search_from)
        "relaxed_cost_g": None if np.isnan(sol.relaxed_cost) else sol.relaxed_cost,
        "relaxed_fuel_g": None if np.isnan(sol.relaxed_fuel_g) else sol.relaxed_fuel_g,
        "integer_cost_g": sol.total_cost,
        "integrality_gap_percent": (None if np.isnan(sol.relaxed_cost)
                                    else 100.0 * (sol.total_cost - sol.relaxed_cost) / sol.relaxed_cost),
        "rounding_passes": sol.rounding_passes,
        "pm_engaged_intervals": int(np.sum(sol.engaged)),
        "heuristic_notes": list(sol.notes),
        "options": asdict(options),
        "solver": {"name": "IPOPT", "status": sol.status, "iterations": sol.iterations,
                   "build_seconds": sol.build_seconds, "solve_seconds": sol.solve_seconds},
    }
    return power_management_results(truck, cycle, "benchmark", problem_name, fidelity, sol.soc, sol.v, sol.T_gas,
                                    sol.T_pm, sol.x, sol.engaged > 0.5, sol.gear, sol.fuel_g, soc_final_target,
                                    summary)
