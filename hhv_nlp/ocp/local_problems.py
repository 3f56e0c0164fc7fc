"""Sub-cycle NLPs of the collocation method: a run of intervals re-solved as its own problem, the rest held.

A window search re-solve with ``window_search_margin`` frees only the window and the margin either side and holds
the rest of the cycle at the best solution: those intervals are solved as their own NLP on the sub-cycle, between
the best solution's states at its ends (:func:`local_problem`, :func:`solve_locally`). It is the whole problem
restricted exactly, so a cheaper local result is a cheaper whole-cycle result, and its iterations cost what the
window's size does, not the cycle's.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from hhv_nlp.ocp.ipopt import SolverFailure

if TYPE_CHECKING:  # annotations only: the method imports this module
    from hhv_nlp.ocp.collocation import BenchmarkNLP

LOCAL_PROBLEMS = 8  # window re-solves with a margin: this many sub-cycle NLPs are kept for reuse


def local_problem(nlp: BenchmarkNLP, a0: int, a1: int, S: np.ndarray) -> BenchmarkNLP:
    """The NLP of intervals a0 .. a1 - 1 of ``nlp``'s cycle alone (a sub-cycle), from the node state ``S[:, a0]``
    to ``S[:, a1]`` (both fixed; at the end of the cycle the terminal condition instead), with ``nlp``'s options,
    solver factory and trace and no search of its own. The last LOCAL_PROBLEMS are kept in ``nlp.local_problems``
    (building one derives its Jacobian and Hessian), most recently used last."""
    N = nlp.cycle.n_intervals
    cache = nlp.local_problems
    local = cache.pop((a0, a1), None)
    if local is None:
        limit = min(nlp.options.clutch_search_max_iter or nlp.options.max_iter, nlp.options.max_iter)
        opts = replace(nlp.options, max_iter=limit, clutch_search_max_iter=None, clutch_search_passes=0,
                       window_search_passes=0, window_search_margin=None, warm_start="none", search_from="none")
        local = type(nlp)(nlp.truck, nlp.cycle.intervals(a0, a1), nlp.fidelity, float(S[0, a0]), nlp.soc_final,
                          opts, final_state=None if a1 == N else S[:, a1], solver_factory=nlp.solver_factory,
                          on_solve=nlp.on_solve)
    cache[(a0, a1)] = local
    while len(cache) > LOCAL_PROBLEMS:
        del cache[next(iter(cache))]
    local.soc_initial = float(S[0, a0])
    if nlp.nx == 2:
        local.theta_initial = float(S[1, a0])
    if a1 < N:
        local.final_state = S[:, a1].copy()
    return local


def solve_locally(nlp: BenchmarkNLP, best, x0: np.ndarray, gears: np.ndarray, engaged: np.ndarray,
                  free: np.ndarray, what: str, quiet: bool):
    """The integer problem of ``nlp`` re-solved on the intervals ``free`` (bool, (N,), one run) only, as their own
    NLP (:func:`local_problem`) between ``best``'s states at the run's ends; every other variable stays at
    ``best``'s value. The rest of the cycle is unchanged and meets its constraints, so the merged point is a
    solution of the whole problem whose cost is the whole cycle's.

    Returns (sol, stats, seconds) with ``sol`` the whole problem's: x, f and lam_g (the run's multipliers from
    the local solve, the rest ``best``'s, which still price the held part). Raises SolverFailure."""
    idx = np.nonzero(free)[0]
    a0, a1 = int(idx[0]), int(idx[-1]) + 1
    S_best, _ = nlp.split(best[0])
    t_build = time.perf_counter()
    local = local_problem(nlp, a0, a1, S_best)
    t_build = time.perf_counter() - t_build  # counted in the solve time: it is part of this re-solve
    S0, Z0 = nlp.split(x0)
    lbx, ubx = local.bounds(gears[a0:a1], engaged[a0:a1])
    local.notes, local.failed_seconds = [], 0.0
    try:
        sol, stats, t = local.solve_once(np.clip(local.join(S0[:, a0:a1 + 1], Z0[:, a0:a1]), lbx, ubx), lbx, ubx,
                                         f"{what}, intervals {a0}-{a1 - 1} as their own NLP", quiet,
                                         feasible_at_limit=True)
    except SolverFailure:
        nlp.failed_seconds += local.failed_seconds + t_build
        raise
    finally:
        nlp.notes.extend(local.notes)  # printed by the local problem already
    S_loc, Z_loc = local.split(np.asarray(sol["x"]).ravel())
    S, Z = nlp.split(best[0].copy())
    S[:, a0:a1 + 1], Z[:, a0:a1] = S_loc, Z_loc
    x = nlp.join(S, Z)
    N, n_eq, n_ineq, n = nlp.cycle.n_intervals, nlp.n_eq, nlp.n_ineq, a1 - a0
    lam = np.asarray(best[1]["lam_g"]).ravel().copy()
    lam_loc = np.asarray(sol["lam_g"]).ravel()
    lam[a0 * n_eq:a1 * n_eq] = lam_loc[:n * n_eq]
    lam[N * n_eq + a0 * n_ineq:N * n_eq + a1 * n_ineq] = lam_loc[n * n_eq:]
    f = float(nlp.cost_fun(x))
    if not quiet:  # the local solve printed its own cost, that of its intervals
        print(f"  benchmark NLP: {what}: whole cycle {f:.3f} g")
    return {"x": ca.DM(x), "f": f, "lam_g": ca.DM(lam)}, stats, t + t_build
