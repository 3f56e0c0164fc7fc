"""Why the benchmark NLP needs hundreds of IPOPT iterations: a diagnostic, not a unit test.

    python benchmarks/nlp_convergence.py            # problems/nlp_benchmark_part.yaml (first 300 s)

It solves the NLP with every integer decision fixed (each interval's best gear at zero PM torque, PM clutch engaged
where the box can be), so only the continuous optimal control is left, twice:

1. with the model's engine map;
2. with each speed row of the map replaced by its least-squares straight line in torque (a Willans line, convex),
   a diagnostic engine that is not the model (up to 8.6 % off the map).

and prints the share of the map's torque rows that are concave (negative second differences of the data and
negative second derivative of the smooth map) beside IPOPT's iterations and time. Record the table in
docs/benchmark.md with the date.
"""

from __future__ import annotations

import argparse
import platform
import time

import casadi as ca
import numpy as np

from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.models.tables import SmoothTable
from hhv_nlp.ocp.collocation import BenchmarkNLP
from hhv_nlp.ocp.ipopt import ipopt_options
from hhv_nlp.ocp.pm_options import BenchmarkOptions
from hhv_nlp.problem import load_problem


def concave_share(truck) -> tuple[float, float]:
    """(share of negative second differences of the map data in torque, share of the smooth map's sample points
    with d2 mdot / dT2 < 0), both below full load."""
    eng = truck.engine
    w, T, F = eng._extended_table
    tm = np.asarray(eng._tmax_table(w)).ravel()
    d2 = np.diff(F, 2, axis=1)
    below = T[1:-1][None, :] <= tm[:, None]
    data_share = float(np.mean(d2[np.broadcast_to(below, d2.shape)] < 0))
    ws, Ts = ca.SX.sym("w"), ca.SX.sym("T")
    h = ca.Function("h", [ws, Ts], [ca.hessian(eng.fuel_rate(ws, Ts, truck.engine_scale), Ts)[0]])
    samples = [float(h(wi, Ti)) for wi in np.linspace(eng.idle_speed_rad_s, 0.95 * eng.high_idle_speed_rad_s, 30)
               for Ti in np.linspace(1.0, float(eng.max_torque(wi, truck.engine_scale)), 40)]
    return data_share, float(np.mean(np.asarray(samples) < 0))


def willans_engine(truck) -> float:
    """Replace the truck's engine map by a straight line in torque per speed row; returns the largest deviation
    from the model's map below full load, relative to the row's largest fuel rate."""
    eng = truck.engine
    w, T, _ = eng._extended_table
    smooth = np.asarray(eng._fuel_table.fun(np.array(np.meshgrid(w, T, indexing="ij")).reshape(2, -1))).reshape(
        len(w), len(T))
    tm = np.asarray(eng._tmax_table(w)).ravel()
    lines = np.empty_like(smooth)
    worst = 0.0
    for i in range(len(w)):
        m = T <= tm[i]
        c = np.polyfit(T[m], smooth[i, m], 1)
        lines[i] = np.polyval(c, T)
        worst = max(worst, float(np.max(np.abs(lines[i, m] - smooth[i, m])) / np.max(smooth[i, m])))
    eng.__dict__["_fuel_table"] = SmoothTable("fuel_rate_willans_diagnostic", [w, T], lines)
    return worst


def fixed_integer_solve(truck, problem) -> tuple[int, float, float, str]:
    nlp = BenchmarkNLP(truck, problem.cycle, problem.accumulator_fidelity, problem.soc_initial,
                       problem.soc_final if problem.soc_final is not None else problem.soc_initial,
                       BenchmarkOptions())
    N = problem.cycle.n_intervals
    gears = nlp.best_gears(np.zeros(N), np.zeros(N), nlp.solution_gears(nlp.initial_guess()))
    engaged = (nlp.ratio > 0).astype(float)
    lbx, ubx = nlp.bounds(gears, engaged)
    solver = ca.nlpsol("fixed", "ipopt", nlp.nlp, ipopt_options(True, 3000, nlp.options.tol))
    t = time.perf_counter()
    sol = solver(x0=nlp.integer_guess(nlp.initial_guess(), gears, engaged), lbx=lbx, ubx=ubx, lbg=nlp.lbg,
                 ubg=nlp.ubg, p=[1.0, 0.0])
    st = solver.stats()
    return int(st["iter_count"]), time.perf_counter() - t, float(sol["f"]), st["return_status"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("problem", nargs="?", default="problems/nlp_benchmark_part.yaml")
    args = ap.parse_args()
    problem = load_problem(args.problem)
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}; "
          f"{args.problem}, {problem.cycle.n_intervals} intervals, gears and clutch fixed")
    truck = build_truck(problem.vehicle, problem.design)
    data_share, map_share = concave_share(truck)
    print(f"concave in torque: {100 * data_share:.0f} % of the map data's second differences, "
          f"{100 * map_share:.0f} % of the smooth map's sample points")
    print("| engine map | IPOPT iterations | solve [s] | cost [g] | status |")
    print("|---|---|---|---|---|")
    it, sec, cost, status = fixed_integer_solve(truck, problem)
    print(f"| the model's map | {it} | {sec:.1f} | {cost:.2f} | {status} |", flush=True)
    truck = build_truck(problem.vehicle, problem.design)
    worst = willans_engine(truck)
    it, sec, cost, status = fixed_integer_solve(truck, problem)
    print(f"| straight line in torque per speed (diagnostic, up to {100 * worst:.1f} % off the map) | {it} | "
          f"{sec:.1f} | {cost:.2f} | {status} |")


if __name__ == "__main__":
    main()
