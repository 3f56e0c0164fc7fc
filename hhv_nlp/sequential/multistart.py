"""The hypercube's evaluation and the multi-start SQP from its best feasible points (paper §7, Table 3).

The SQP is scipy's SLSQP on the six variables in unit-cube coordinates (each in [0, 1] over the design space),
maximising the rules' charge-neutral fuel economy subject to the constraint margins of
:mod:`hhv_nlp.sequential.evaluation`, with forward-difference gradients of step FD_STEP in those coordinates: the
rules' fuel is piecewise smooth in the design (a threshold crossed moves it by a step), so a step of 1 % of each
range averages over such steps where the default 1.5e-8 would see only them; a compass search from the SQP's end
(:func:`compass_polish`) steps back over a step the line search passed. Evaluations run through
:func:`hhv_nlp.sequential.parallel.run_all`, one task per hypercube point or SQP start.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import Executor

import numpy as np

from hhv_nlp.sequential.evaluation import DesignEvaluator, DesignSpace
from hhv_nlp.sequential.parallel import run_all

FD_STEP = 0.01  # forward-difference step of the SQP's gradients, in unit-cube coordinates
POLISH_STEP, POLISH_MIN_STEP = 0.05, 0.005  # the compass search after the SQP: first and last step (unit cube)
# scale of each constraint margin in the SQP (its units: s, mph per grade, intervals, bar), so each is O(1)
MARGIN_SCALE = {"acceleration": 1.0, "trace": 1.0, "precharge": 100.0}


def objective_mpg(e: dict) -> float:
    """What the design study maximises: the rules' charge-neutral fuel economy [mpg] (0 where not simulated)."""
    v = e["charge_neutral_mpg"]
    return 0.0 if not np.isfinite(v) else float(v)


class _Memo:
    """One evaluation per distinct point: SLSQP asks for the objective and the constraints separately."""

    def __init__(self, evaluate: DesignEvaluator, space: DesignSpace):
        self.evaluate, self.space, self.cache, self.history = evaluate, space, {}, []

    def __call__(self, u: np.ndarray) -> dict:
        key = tuple(np.round(np.clip(u, 0.0, 1.0), 12))
        if key not in self.cache:
            self.cache[key] = self.evaluate(self.space.design(np.array(key)))
        return self.cache[key]


def sqp_run(evaluate: DesignEvaluator, space: DesignSpace, start: dict, max_iter: int = 30) -> dict:
    """SLSQP from the design ``start`` (module docstring). Returns the run: start, optimum (its evaluation),
    fuel economy, iterations, evaluations, scipy's success and message, and the objective at each iteration."""
    from scipy.optimize import minimize

    memo = _Memo(evaluate, space)
    names = evaluate.constraint_names()
    free = space.free
    u0 = space.unit(start)

    def full(v):  # the free variables' coordinates into the whole point (held variables stay at their value)
        u = u0.copy()
        u[free] = v
        return u

    def margins(v):
        m = memo(full(v))["margins"]
        return np.array([m[n] / MARGIN_SCALE.get(n, 1.0) for n in names])

    iterates = []
    t0 = time.perf_counter()
    res = minimize(lambda v: -objective_mpg(memo(full(v))), u0[free], method="SLSQP",
                   bounds=[(0.0, 1.0)] * int(free.sum()), constraints=[{"type": "ineq", "fun": margins}],
                   callback=lambda v: iterates.append(objective_mpg(memo(full(v)))),
                   options={"maxiter": max_iter, "ftol": 1e-5, "eps": FD_STEP})
    v, moves = compass_polish(lambda v: memo(full(v)), np.clip(res.x, 0.0, 1.0))
    best = memo(full(v))
    return {"start": dict(start), "start_mpg": objective_mpg(memo(u0)), "optimum": best["design"],
            "evaluation": best, "fuel_economy_mpg": objective_mpg(best), "feasible": best["feasible"],
            "iterations": int(res.nit), "evaluations": len(memo.cache), "polish_moves": moves,
            "sqp_mpg": objective_mpg(memo(full(res.x))), "success": bool(res.success), "message": str(res.message),
            "history_mpg": [objective_mpg(memo(u0))] + iterates + [objective_mpg(best)],
            "seconds": time.perf_counter() - t0}


def compass_polish(evaluate: Callable[[np.ndarray], dict], v: np.ndarray, step: float = POLISH_STEP,
                   min_step: float = POLISH_MIN_STEP) -> tuple[np.ndarray, int]:
    """A compass search from the SQP's end ``v`` (unit coordinates of the free variables): each variable moved by
    +-step in turn, a move kept when the design stays feasible and its objective rises; the step halved when no
    move pays, down to ``min_step``. The rules' fuel has steps in the design (a rule's threshold crossed), where
    SLSQP's line search may stop just past a peak; the search steps back over them. Returns (point, moves kept)."""
    best = evaluate(v)
    kept = 0
    while step >= min_step:
        moved = False
        for i in range(len(v)):
            for sign in (1.0, -1.0):
                w = v.copy()
                w[i] = np.clip(w[i] + sign * step, 0.0, 1.0)
                if w[i] == v[i]:
                    continue
                e = evaluate(w)
                if e["feasible"] and (objective_mpg(e) > objective_mpg(best) + 1e-9 or not best["feasible"]):
                    v, best, moved, kept = w, e, True, kept + 1
                    break
        if not moved:
            step /= 2.0
    return v, kept


def evaluate_points(evaluate: DesignEvaluator, designs: list[dict], executor: Executor | None,
                    quiet: bool = True) -> list[dict]:
    """Every design evaluated (one task each), a progress line per finished one unless ``quiet``."""
    def progress(n, total, e):
        if not quiet:
            print(f"  design {n}/{total}: {objective_mpg(e):.3f} mpg, "
                  f"{'feasible' if e['feasible'] else 'infeasible'} ({e['seconds']:.1f} s)", flush=True)
    return run_all(evaluate, [(d,) for d in designs], executor, progress)


def best_feasible(evaluations: list[dict], n: int) -> list[int]:
    """Positions of the ``n`` feasible evaluations with the highest objective, best first."""
    ok = [i for i, e in enumerate(evaluations) if e["feasible"]]
    return sorted(ok, key=lambda i: -objective_mpg(evaluations[i]))[:n]


def multistart(evaluate: DesignEvaluator, space: DesignSpace, starts: list[dict], executor: Executor | None,
               max_iter: int = 30, quiet: bool = True) -> list[dict]:
    """:func:`sqp_run` from each start (one task each), a progress line per finished run unless ``quiet``."""
    def progress(n, total, r):
        if not quiet:
            print(f"  SQP run {n}/{total}: {r['start_mpg']:.3f} -> {r['fuel_economy_mpg']:.3f} mpg, "
                  f"{r['iterations']} iterations, {r['evaluations']} evaluations ({r['seconds']:.0f} s)", flush=True)
    return run_all(sqp_run, [(evaluate, space, s, max_iter) for s in starts], executor, progress)
