"""The smallest engine scale that meets each Table 2 requirement, by that requirement's own NLP with the scale as its
variable (engine only, accumulator empty): the co-design's lower bound on the scale (docs/codesign.md)."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca

from hhv_nlp.models.powertrain import Truck
from hhv_nlp.models.traction import excess_force, locked_gear_speed_range
from hhv_nlp.ocp.ipopt import SolverFailure
from hhv_nlp.ocp.performance import (
    PM_MIN_STROKE,
    RETRY,
    _acceleration_phase_nlp,
    _gear_solve,
    full_throttle_simulation,
)

REPLAN_SCALE = 0.005  # a scale found farther than this from the forward run's is solved again on its own run


def smallest_scale_acceleration(truck: Truck, v_target: float, limit_s: float, shift_time_s: float,
                                bounds: tuple[float, float], intervals: int = 30, quiet: bool = True) -> dict:
    """The smallest engine scale within ``bounds`` that takes the truck from rest to ``v_target`` [m/s] within
    ``limit_s``, engine only (the acceleration NLP with the scale as its variable and the time as a constraint;
    the final gear and the one below, as :func:`acceleration_nlp`). The phase structure is the forward run's at
    the truck's own scale, then once more at the scale found where that is more than REPLAN_SCALE away (a scale far
    from the truck's may use other gears); where no scale meets the limit on the phases of the truck's own run,
    those of the largest scale are tried.
    Returns ``engine_scale``, the phase NLP's result at it and the forward runs' scales."""
    best, failure = None, None
    t = truck
    for _ in range(2):
        sim = full_throttle_simulation(t, v_target, 0.0, "adiabatic", shift_time_s, False)
        finals = [sim["final_gear"]] + ([sim["final_gear"] - 1] if sim["final_gear"] > 1 else [])
        for g in finals:
            for extra in (None, RETRY):
                try:
                    r = _acceleration_phase_nlp(t, v_target, 0.0, "adiabatic", shift_time_s, False, sim, g, intervals,
                                                "trapezoidal", limit_s, quiet, 3000, PM_MIN_STROKE, extra,
                                                scale_bounds=bounds)
                except SolverFailure as exc:
                    failure = exc
                    continue
                r["final_gear"] = g
                if best is None or r["engine_scale"] < best["engine_scale"]:
                    best = r
                break
        if best is None:  # no scale on the phases of this run: those of the largest scale (a limit far off)
            if t.engine_scale == bounds[1]:
                break
            t = replace(truck, engine_scale=bounds[1])
            continue
        if abs(best["engine_scale"] - t.engine_scale) <= REPLAN_SCALE:
            break
        t = replace(truck, engine_scale=best["engine_scale"])
    if best is None:
        raise failure
    best["d_scale_d_limit"] = best["d_objective_d_time_limit"]
    return best


def smallest_scale_gradeability(truck: Truck, grade_rad: float, v_min: float, bounds: tuple[float, float],
                                quiet: bool = True) -> dict:
    """The smallest engine scale within ``bounds`` at which the truck holds at least ``v_min`` [m/s] on
    ``grade_rad`` in some locked gear, engine only: per gear, min s over (s, v) with v >= v_min in the gear's
    speed range and the excess force >= 0 (IPOPT); the best gear wins. Returns ``engine_scale``, ``gear``,
    ``speed_mps`` and the per-gear scales (None: the gear cannot within the bounds)."""
    dl = truck.driveline
    best = {"engine_scale": None, "gear": None, "speed_mps": None}
    per_gear = {}
    for g in range(1, dl.n_gears + 1):
        if g in dl.converter_gears:
            continue
        v_lo, v_hi = locked_gear_speed_range(truck, g)
        if v_hi < v_min:
            per_gear[g] = None
            continue
        opti = ca.Opti()
        s, v = opti.variable(), opti.variable()
        ts = replace(truck, engine_scale=s)
        opti.subject_to(opti.bounded(bounds[0], s, bounds[1]))
        opti.subject_to(opti.bounded(max(v_lo, v_min), v, v_hi))
        opti.subject_to(excess_force(ts, v, g, grade_rad) / 1e3 >= 0)
        opti.minimize(s)
        opti.set_initial(s, bounds[1])
        opti.set_initial(v, max(v_lo, v_min))
        solved = _gear_solve(opti, f"smallest engine scale on the grade, gear {g}", quiet)
        if solved is None:
            per_gear[g] = None
            continue
        sol = solved[0]
        per_gear[g] = float(sol.value(s))
        if best["engine_scale"] is None or per_gear[g] < best["engine_scale"]:
            best.update(engine_scale=per_gear[g], gear=g, speed_mps=float(sol.value(v)))
    best["per_gear"] = per_gear
    return best
