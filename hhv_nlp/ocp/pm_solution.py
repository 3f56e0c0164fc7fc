"""The solution of the power-management NLP as both methods return it (:class:`BenchmarkSolution`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hhv_nlp.models import accumulator as acc
from hhv_nlp.ocp.pm_problem import PowerManagementProblem


@dataclass
class BenchmarkSolution:
    soc: np.ndarray  # (N+1,) SOC at the nodes
    v: np.ndarray  # (N+1,) gas specific volume
    T_gas: np.ndarray  # (N+1,) gas temperature
    T_pm: np.ndarray  # (N,) PM propshaft torque [N m]
    x: np.ndarray  # (N,) signed stroke
    engaged: np.ndarray  # (N,) clutch (0/1)
    gear: np.ndarray  # (N,) gear (0 stopped)
    fuel_g: np.ndarray  # (N,) fuel per interval
    total_cost: float  # fuel + terminal cost of the integer solution [g]
    relaxed_cost: float  # the same for the relaxed problem [g]
    relaxed_fuel_g: float
    rounding_passes: int
    iterations: int
    build_seconds: float
    solve_seconds: float  # every IPOPT solve of the heuristic, the failed ones included
    status: str
    notes: tuple[str, ...] = ()
    # the returned integer solution in the method's own layout (its problem's split() reads it) and the constraint
    # multipliers of that solve: for pricing it again (clutch_prices, priced_alternatives) or a diagnostic
    decision: np.ndarray | None = None
    multipliers: np.ndarray | None = None


def benchmark_solution(problem: PowerManagementProblem, S: np.ndarray, *, T_pm: np.ndarray, x: np.ndarray,
                       engaged: np.ndarray, gear: np.ndarray, fuel_g: np.ndarray, total_cost: float,
                       relaxed_cost: float, relaxed_fuel_g: float, rounding_passes: int, iterations: int,
                       solve_seconds: float, status: str, decision: np.ndarray, multipliers: np.ndarray
                       ) -> BenchmarkSolution:
    """A :class:`BenchmarkSolution` of ``problem`` with node states ``S`` (nx, N+1): the gas's specific volume and
    temperature at the nodes follow from them by the problem's fidelity; the other figures are the method's."""
    soc = S[0]
    v = acc.specific_volume_from_soc(problem.truck.accumulator, soc)
    T_gas = np.asarray(problem.gas_temperature(v, S[1] if problem.nx == 2 else None), float)
    return BenchmarkSolution(soc=soc, v=v, T_gas=T_gas, T_pm=T_pm, x=x, engaged=engaged, gear=gear, fuel_g=fuel_g,
                             total_cost=total_cost, relaxed_cost=relaxed_cost, relaxed_fuel_g=relaxed_fuel_g,
                             rounding_passes=rounding_passes, iterations=iterations,
                             build_seconds=problem.build_seconds, solve_seconds=solve_seconds, status=status,
                             notes=tuple(problem.notes), decision=decision, multipliers=multipliers)
