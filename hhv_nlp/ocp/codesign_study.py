"""The co-design's independent runs, each a job for a ``concurrent.futures`` executor
(:func:`hhv_nlp.sequential.parallel.open_executor`): the co-design loop from one start, the benchmark NLP at one
design (the ±2 % check of an optimum) and one point of a trade-off curve (the loop re-solved from the optimum with
one limit changed). Every job takes and returns plain data (designs as dicts, a
:class:`~hhv_nlp.ocp.pm_solution.BenchmarkSolution`), so that it can run in another process or on a Dask worker;
the CasADi functions are built where the job runs."""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, replace

import numpy as np

from hhv_nlp.models.design import DESIGN_NAMES
from hhv_nlp.ocp.ipopt import SolverFailure


@dataclass(frozen=True)
class CoDesignSetting:
    """What every benchmark NLP of one co-design shares: the validated vehicle mapping (its
    ``accumulator.max_pressure_bar`` is the pressure limit), the cycle, the accumulator model and the SOC at the
    ends [-]."""

    vehicle: dict
    cycle: object
    fidelity: str
    soc_initial: float
    soc_final: float

    def build(self, design: dict):
        """The benchmark NLP (:class:`~hhv_nlp.ocp.envelope.EnvelopeNLP`, default options) at ``design``."""
        from hhv_nlp.models.powertrain import build_truck
        from hhv_nlp.ocp.envelope import EnvelopeNLP
        from hhv_nlp.ocp.pm_options import benchmark_options

        return EnvelopeNLP(build_truck(copy.deepcopy(self.vehicle), design), self.cycle, self.fidelity,
                           self.soc_initial, self.soc_final, benchmark_options("envelope"))

    def truck(self, design: dict):
        from hhv_nlp.models.powertrain import build_truck

        return build_truck(copy.deepcopy(self.vehicle), design)

    def with_pressure_limit(self, p_max_bar: float) -> CoDesignSetting:
        v = copy.deepcopy(self.vehicle)
        v["accumulator"]["max_pressure_bar"] = float(p_max_bar)
        return replace(self, vehicle=v)


def run_start(setting: CoDesignSetting, start: dict, lower, upper, max_passes: int, tol_g: float,
              quiet: bool = True, poll_percent: float = 2.0, executor=None, poll_tolerance_percent: float = 0.1
              ) -> dict:
    """The co-design loop (:func:`hhv_nlp.ocp.codesign.codesign`) from ``start``, its polls at ±``poll_percent``
    (on ``executor`` where given, else in this process), taking a move that saves more than
    ``poll_tolerance_percent``.

    Returns ``{"start", "status", "result", "seconds"}``: the result without its NLP (``result.nlp`` None: the
    CasADi functions stay where they were built); status ``ok``, or IPOPT's status when the benchmark at the start
    failed (result None)."""
    from hhv_nlp.ocp.codesign import codesign

    t0 = time.perf_counter()
    try:
        r = codesign(setting.build, dict(start), np.asarray(lower, float), np.asarray(upper, float), max_passes,
                     tol_g, quiet, evaluate=None if executor is None else executor_evaluate(setting, executor),
                     poll_steps=(poll_percent,),
                     poll_tolerance_percent=poll_tolerance_percent)
    except SolverFailure as exc:
        return {"start": dict(start), "status": exc.status, "result": None, "seconds": time.perf_counter() - t0}
    r.nlp = None
    return {"start": dict(start), "status": "ok", "result": r, "seconds": time.perf_counter() - t0}


def benchmark_solve(setting: CoDesignSetting, design: dict, start: tuple | None = None) -> tuple:
    """:func:`~hhv_nlp.ocp.codesign.benchmark_at` of the setting's benchmark NLP at ``design``, from the known
    integers ``start`` where given (a job for an executor: the setting travels, the NLP is built where the job
    runs)."""
    from hhv_nlp.ocp.codesign import benchmark_at

    return benchmark_at(setting.build, design, start)


def executor_evaluate(setting: CoDesignSetting, executor):
    """The poll's evaluator (:func:`hhv_nlp.ocp.codesign.codesign`) on ``executor``: one job per design."""
    from hhv_nlp.sequential.parallel import run_all

    def evaluate(designs: list[dict], starts: list) -> list[tuple]:
        return run_all(benchmark_solve, [(setting, d, st) for d, st in zip(designs, starts, strict=True)],
                       executor, lambda *_: None)
    return evaluate


def start_designs(first: dict, n: int, lower, upper, candidates: int, seed: int) -> list[dict]:
    """``first`` and ``n - 1`` points of the maximin Latin hypercube (the sequential method's,
    :func:`~hhv_nlp.sequential.hypercube.maximin_hypercube`) spread over [lower, upper] (Table 1 units, order of
    DESIGN_NAMES; a held variable keeps its value)."""
    from hhv_nlp.sequential.hypercube import maximin_hypercube

    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    out = [dict(first)]
    if n > 2:
        unit, _ = maximin_hypercube(n - 1, len(DESIGN_NAMES), candidates, seed)
    elif n == 2:  # one point: the centre of its one interval per variable, as a hypercube of one point would be
        unit = np.full((1, len(DESIGN_NAMES)), 0.5)
    else:
        unit = np.zeros((0, len(DESIGN_NAMES)))
    for u in unit:
        out.append({k: float(v) for k, v in zip(DESIGN_NAMES, lower + (upper - lower) * u, strict=True)})
    return out


def tradeoff_point(setting: CoDesignSetting, kind: str, value: float, optimum: dict, lower, upper,
                   grade_scale_min: float, scale_min: float, table2: dict, max_passes: int, tol_g: float,
                   poll_percent: float = 2.0, poll_tolerance_percent: float = 0.1) -> dict:
    """One point of a trade-off curve: the co-design loop from ``optimum`` with one limit changed.

    ``lower`` is the design space's, without the Table 2 bound; ``kind`` ``limit_s``: the 0-to-target time
    limit [s] is ``value``, and the engine scale's lower bound is the acceleration's smallest scale at that limit
    (its NLP) or ``grade_scale_min`` (the grades'), whichever is larger. ``kind`` ``p_max_bar``: the
    accumulator's pressure limit is ``value`` [bar], and the engine scale's bound is the problem's,
    ``scale_min``. ``table2``: target_speed_mph and shift_time_s. Returns the point's limit, bound, design,
    cost [g] and status."""
    from hhv_nlp.cycles import MPH
    from hhv_nlp.ocp.engine_sizing import smallest_scale_acceleration

    lower, upper = np.array(lower, float), np.array(upper, float)
    i_s = DESIGN_NAMES.index("engine_scale")
    out = {"kind": kind, "value": float(value)}
    if kind == "limit_s":
        try:
            acc = smallest_scale_acceleration(setting.truck(optimum), table2["target_speed_mph"] * MPH, float(value),
                                              table2["shift_time_s"], (0.5, max(1.5, upper[i_s])))
        except SolverFailure as exc:
            return dict(out, status=f"acceleration NLP: {exc.status}", cost_g=None, design=None)
        s_min = max(acc["engine_scale"], grade_scale_min)
        out["engine_scale_lower_bound"] = float(s_min)
        if s_min > upper[i_s]:
            return dict(out, status="no_feasible_design", cost_g=None, design=None)
        lower[i_s] = max(lower[i_s], s_min)
    elif kind == "p_max_bar":
        setting = setting.with_pressure_limit(value)
        lower[i_s] = max(lower[i_s], scale_min)
    else:
        raise ValueError(f"unknown trade-off {kind!r}")
    start = {n: float(np.clip(optimum[n], lower[i], upper[i])) for i, n in enumerate(DESIGN_NAMES)}
    run = run_start(setting, start, lower, upper, max_passes, tol_g, poll_percent=poll_percent,
                    poll_tolerance_percent=poll_tolerance_percent)
    r = run["result"]
    if r is None:
        return dict(out, status=run["status"], cost_g=None, design=None)
    return dict(out, status="ok", cost_g=float(r.solution.total_cost), fuel_g=float(np.sum(r.solution.fuel_g)),
                design=dict(r.design), passes=len(r.passes), seconds=run["seconds"])
