"""Power-management benchmark figures (not unit tests): DP against the NLP, and solver times and memory.

    python benchmarks/pm_benchmark.py agreement   # NLP vs finest DP on cycle windows (minutes per window)
    python benchmarks/pm_benchmark.py agreement --full --cycles nycc --fidelity adiabatic   # whole cycles
    python benchmarks/pm_benchmark.py agreement --engine-map convex   # both solvers on the convex engine map
    python benchmarks/pm_benchmark.py agreement --search-passes 30    # a longer clutch search
    python benchmarks/pm_benchmark.py agreement --window-passes 30    # then the window search
    python benchmarks/pm_benchmark.py short       # DP vs NLP on the tests' 77 s cycle (seconds)
    python benchmarks/pm_benchmark.py dp          # full-cycle DP times and peak memory (one case per process)
    python benchmarks/pm_benchmark.py integers --problem problems/nlp_benchmark_collocation.yaml \
        --result results/dp_benchmark
                                                  # the NLP with another result's gears and clutch fixed
    python benchmarks/pm_benchmark.py dp-grids --full --cycles fmtv --fidelity adiabatic   # DP grid refinement
    python benchmarks/pm_benchmark.py build --problem problems/nlp_benchmark_collocation_thermal.yaml
                                                  # the collocation NLP's build seconds
    python benchmarks/pm_benchmark.py solve-time --problem problems/nlp_benchmark_thermal.yaml --repeat 5
                                                  # hhv-nlp solve timed, one process per run

Record the printed tables in docs/benchmark.md and docs/benchmarks.md with the date.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from hhv_nlp.cycles import load_cycle
from hhv_nlp.dp import DPOptions, solve_dp
from hhv_nlp.models.engine import MAP_FITS
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.ocp.collocation import BenchmarkNLP
from hhv_nlp.ocp.ipopt import SolverFailure
from hhv_nlp.ocp.pm_options import (
    METHOD_DEFAULT,
    ROUNDING_BUDGETS,
    SEARCH_MOVES,
    SOLVE_METHODS,
    BenchmarkOptions,
    read_warm_start,
)
from hhv_nlp.ocp.power_management import solve_benchmark
from hhv_nlp.problem import load_problem

# the public cycles the loaded truck can follow at the benchmark design (UDDS, HWFET, UDDS HDV, WVU interstate and
# HHDDT65 it cannot: docs/dp.md); the first 300 s of each, or with --full the whole cycle
WINDOWS = {name: (0, 300) for name in ("fmtv", "nycc", "wvu_city", "cbd_truck", "cbd_bus", "nyc_truck", "new_york_bus")}


def benchmark_cycle(name: str, full: bool):
    """Cycle ``name`` of WINDOWS: the whole cycle (``full``) or its window."""
    return load_cycle(name) if full else load_cycle(name).window(*WINDOWS[name])


def truck_of_benchmark(map_fit: str = "spline"):
    p = load_problem("problems/dp_benchmark.yaml")
    p.vehicle["engine"]["map_fit"] = map_fit
    return build_truck(p.vehicle, p.design)


def agreement(fidelities: list[str], cycles: list[str] | None = None, full: bool = False,
              options: BenchmarkOptions | None = None, map_fit: str = "spline", dp_torque_points: int | None = None,
              dp_stroke_points: int | None = None) -> None:
    """NLP against the DP per cycle (window) and fidelity; DP grids 801 SOC points (adiabatic) or 201 x 41
    (thermal), and the stroke and PM-torque grids given (the DP's defaults otherwise)."""
    options = options or BenchmarkOptions()
    fine = dict(torque_points=dp_torque_points or DPOptions.torque_points,
                stroke_points=dp_stroke_points or DPOptions.stroke_points)
    truck = truck_of_benchmark(map_fit)
    print("| cycle window | fidelity | DP grid | DP cost [g] | NLP relaxed [g] | NLP integer [g] | gap [%] | "
          "gears equal [%] | NLP build + solve [s] | DP [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in cycles or WINDOWS:  # in the order asked for
        c = benchmark_cycle(name, full)
        for fid in fidelities:
            opts = (DPOptions(soc_points=801, **fine) if fid != "thermal"
                    else DPOptions(soc_points=201, temperature_points=41, **fine))
            dp = solve_dp(truck, c, fid, 0.5, 0.5, opts)
            t = time.perf_counter()
            try:
                nlp = solve_benchmark(truck, c, fid, 0.5, 0.5, options)
            except SolverFailure as err:
                print(f"| {c.name} | {fid} | | {dp.total_cost:.2f} | NLP failed: {err} | | | | | {dp.seconds:.1f} |",
                      flush=True)
                continue
            t_nlp = time.perf_counter() - t
            moving = c.v_mean > 1e-3
            grid = (f"{opts.soc_points}" + (f" x {opts.temperature_points}" if fid == "thermal" else "")
                    + f", {opts.torque_points} torques, {opts.stroke_points} strokes")
            print(f"| {c.name} | {fid} | {grid} | {dp.total_cost:.2f} | {nlp.relaxed_cost:.2f} | "
                  f"{nlp.total_cost:.2f} | {100 * (nlp.total_cost / dp.total_cost - 1):+.2f} | "
                  f"{100 * np.mean(nlp.gear[moving] == dp.gear[moving]):.1f} | {t_nlp:.1f} | {dp.seconds:.1f} |"
                  + (f" {'; '.join(nlp.notes)}" if nlp.notes else ""), flush=True)


def short_cycle() -> None:
    """DP against the NLP on the tests' short cycle (two launches to 12 m/s, 77 s; SOC 0.3 -> 0.3), defaults."""
    from hhv_nlp.cycles import two_launches_cycle
    from hhv_nlp.problem import load_vehicle

    c = two_launches_cycle()
    vehicle = load_vehicle("fmtv")[1]
    truck = build_truck(vehicle, vehicle["design"])
    moving = c.v_mean > 1e-3
    print("| fidelity | DP grid | DP cost [g] | NLP integer [g] | gap [%] | gears equal [%] | "
          "where the clutch agrees [%] | clutch agrees [%] |")
    print("|---|---|---|---|---|---|---|---|")
    for fid, opts in (("adiabatic", DPOptions(soc_points=801)),
                      ("thermal", DPOptions(soc_points=401, temperature_points=41))):
        dp = solve_dp(truck, c, fid, 0.3, 0.3, opts)
        nlp = BenchmarkNLP(truck, c, fid, 0.3, 0.3, BenchmarkOptions()).solve()
        same = (nlp.engaged > 0.5) == (np.abs(dp.x) > 0)
        gear_eq = nlp.gear == dp.gear
        grid = f"{opts.soc_points}" + (f" x {opts.temperature_points}" if fid == "thermal" else "")
        print(f"| {fid} | {grid} | {dp.total_cost:.2f} | {nlp.total_cost:.2f} | "
              f"{100 * (nlp.total_cost / dp.total_cost - 1):+.2f} | {100 * np.mean(gear_eq[moving]):.1f} | "
              f"{100 * np.mean(gear_eq[moving & same]):.1f} | {100 * np.mean(same[moving]):.0f} |", flush=True)


def dp_case(fidelity: str, soc_points: int, temperature_points: int) -> None:
    truck = truck_of_benchmark()
    c = load_cycle("fmtv")
    sol = solve_dp(truck, c, fidelity, 0.5, 0.5, DPOptions(soc_points=soc_points,
                                                          temperature_points=temperature_points))
    peak_gib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2
    grid = f"{soc_points}" + (f" x {temperature_points}" if fidelity == "thermal" else "")
    print(f"| DP {fidelity}, {grid}, FMTV duty cycle (2140 stages) | {sol.seconds:.1f} | {peak_gib:.2f} | "
          f"{sol.fuel_g.sum():.2f} |", flush=True)


def problem_nlp(problem: str, **overrides):
    """(the loaded problem, its benchmark NLP with ``overrides`` of its solver options, seconds to build the NLP)."""
    p = load_problem(problem)
    if p.solver["method"] != "collocation":
        raise SystemExit(f"{problem}: this subcommand takes a collocation-method file (solver.method: collocation), "
                         f"not {p.solver['method']!r}")
    truck = build_truck(p.vehicle, p.design)
    soc_f = p.soc_final if p.soc_final is not None else p.soc_initial
    t = time.perf_counter()
    nlp = BenchmarkNLP(truck, p.cycle, p.accumulator_fidelity, p.soc_initial, soc_f,
                       BenchmarkOptions(**dict(p.solver, **overrides)))
    return p, nlp, time.perf_counter() - t


def fixed_integers(problem: str, result: str) -> None:
    """The problem's NLP with the gears and clutch of a results folder fixed (e.g. the DP's): is the pattern the
    NLP's search did not find cheaper in the NLP's own model? A diagnostic of the search, not of the model."""
    import json
    from pathlib import Path

    p, nlp, _ = problem_nlp(problem)
    ts = read_warm_start(result, p.cycle.n_intervals, p.accumulator_fidelity == "thermal")
    sol = nlp.solve_with_integers(ts, quiet=True)
    stored = json.loads((Path(result) / "summary.json").read_text())
    own = stored["fuel_kg"] * 1e3 + stored.get("terminal_cost_g", 0.0)  # fuel + terminal penalty, as the NLP's
    print(f"| {problem} | {result} | {own:.2f} | {sol.total_cost:.2f} | {sol.fuel_g.sum():.2f} | "
          f"{sol.iterations} | {sol.solve_seconds:.1f} | {sol.status} |", flush=True)


DP_GRIDS = {"adiabatic": [(401, 121, 41, 21), (401, 481, 41, 21), (401, 481, 161, 21), (801, 961, 161, 21)],
            "thermal": [(101, 121, 41, 21), (101, 481, 161, 21)]}


def dp_grids(fidelities: list[str], cycles: list[str] | None, full: bool) -> None:
    """The DP's cost as its SOC, PM-torque-table and stroke grids are refined (the SOC sweep of a problem file
    refines the SOC grid alone)."""
    truck = truck_of_benchmark()
    print("| cycle | fidelity | SOC points | torque points | strokes | T points | DP cost [g] | DP [s] |")
    print("|---|---|---|---|---|---|---|---|")
    for name in cycles or ["fmtv"]:
        c = benchmark_cycle(name, full)
        for fid in fidelities:
            for sp, tp, st, tt in DP_GRIDS[fid]:
                d = solve_dp(truck, c, fid, 0.5, 0.5, DPOptions(soc_points=sp, torque_points=tp, stroke_points=st,
                                                               temperature_points=tt))
                print(f"| {c.name} | {fid} | {sp} | {tp} | {st} | {tt if fid == 'thermal' else ''} | "
                      f"{d.total_cost:.2f} | {d.seconds:.1f} |", flush=True)


def window_margins(problem: str, result: str, passes: int, margins: list[str], max_iter: int | None,
                   polish: int = 0) -> None:
    """The window search from a stored result (``search_from``; no clutch search) with each of ``margins``
    (intervals a re-solve frees either side of its window, or ``full``: the whole cycle re-solved): the cost it
    reaches and its time, from the same integer solve of the result's gears and clutch. ``polish``: whole-cycle
    re-solves once a margin's windows run out (solver.window_search_polish)."""
    base = dict(search_from=result, clutch_search_passes=0)
    if max_iter is not None:
        base["clutch_search_max_iter"] = max_iter
    p, nlp, _ = problem_nlp(problem, window_search_passes=0, **base)
    t0 = time.perf_counter()
    start = nlp.solve(quiet=True)
    print(f"| start: {result}'s gears and clutch fixed | | {start.total_cost:.3f} | | {start.iterations} | "
          f"{time.perf_counter() - t0:.1f} | {start.status} |", flush=True)
    for m in margins:
        nlp.options = BenchmarkOptions(**dict(p.solver, **base, window_search_passes=passes,
                                              window_search_margin=None if m == "full" else int(m),
                                              window_search_polish=polish))
        t0 = time.perf_counter()
        sol = nlp.solve(quiet=True)
        t = time.perf_counter() - t0 - start.solve_seconds  # the run less its (repeated) start
        run = f"margin {m}" + (f", polish {polish}" if polish else "")
        print(f"| window search, {run} | {passes} | {sol.total_cost:.3f} | "
              f"{start.total_cost - sol.total_cost:.3f} | {sol.iterations - start.iterations} | {t:.1f} | "
              f"{'; '.join(sol.notes) or 'no failures'} |", flush=True)


def build_time(problem: str) -> None:
    """Seconds to build a problem file's NLP (SX graph and the IPOPT instance, which derives the Jacobian and
    Hessian), and to create one more IPOPT instance on the same graph: what a second instance, e.g. one per
    iteration limit or print mode, would cost."""
    import casadi as ca

    from hhv_nlp.ocp.ipopt import ipopt_options

    p, nlp, t_build = problem_nlp(problem)
    t = time.perf_counter()
    ca.nlpsol("another", "ipopt", nlp.nlp, ipopt_options(True))
    t_more = time.perf_counter() - t
    print(f"| {problem} | {p.cycle.n_intervals} | {nlp.nlp['x'].shape[0]} | {t_build:.1f} | {t_more:.1f} |", flush=True)


def solve_times(problem: str, repeat: int) -> None:
    """``hhv-nlp solve PROBLEM --quiet`` ``repeat`` times, each in its own process into a scratch folder: the
    build and solve seconds it reports, their sum, the process's wall time and peak memory, and its fuel."""
    import json
    import shutil
    import tempfile

    totals = []
    for n in range(1, repeat + 1):
        out = Path(tempfile.mkdtemp(prefix="hhv_solve_time_"))
        try:
            t0 = time.perf_counter()
            run = subprocess.run([sys.executable, "-m", "hhv_nlp.cli", "solve", problem, "--out", str(out / "r"),
                                  "--quiet"], capture_output=True, text=True)
            wall = time.perf_counter() - t0
            if run.returncode != 0:
                raise SystemExit(f"run {n}: hhv-nlp solve failed (exit {run.returncode}): {run.stderr.strip()}")
            s = json.loads((out / "r" / "summary.json").read_text())
        finally:
            shutil.rmtree(out, ignore_errors=True)
        peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 2**20  # the largest child so far [GiB]
        build, solve = s["solver"]["build_seconds"], s["solver"]["solve_seconds"]
        totals.append(build + solve)
        print(f"| {n} | {build:.2f} | {solve:.2f} | **{build + solve:.2f}** | {wall:.1f} | {peak:.2f} | "
              f"{1000 * s['fuel_kg']:.2f} | {s['solver']['status']} |", flush=True)
    print(f"build + solve over {repeat} runs: median {np.median(totals):.2f} s, max {max(totals):.2f} s")


def _int_or_method_default(text: str) -> int | str:
    """An integer option whose default is its method's (argparse converts a string default with ``type`` too)."""
    return text if text == METHOD_DEFAULT else int(text)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("agreement", "short", "dp", "dp-case", "dp-grids", "integers", "build",
                                           "window-margins", "solve-time"))
    ap.add_argument("--problem", default="problems/nlp_benchmark_collocation.yaml",
                    help="integers, build, solve-time: the NLP's problem file")
    ap.add_argument("--repeat", type=int, default=5, help="solve-time: runs, one process each")
    ap.add_argument("--result", default="results/dp_benchmark",
                    help="integers: the folder whose integers are fixed; window-margins: the search's start")
    ap.add_argument("--margins", nargs="+", default=["30", "full"],
                    help="window-margins: solver.window_search_margin values to compare (full: null)")
    ap.add_argument("--fidelity", nargs="*", default=["adiabatic", "thermal"])
    ap.add_argument("--search-trust", type=float, default=BenchmarkOptions.clutch_search_trust,
                    help="agreement: first trust radius of the clutch search (summed SOC change)")
    ap.add_argument("--method", choices=SOLVE_METHODS, default="collocation",
                    help="agreement: the NLP's solver.method (envelope: hhv_nlp/ocp/envelope.py)")
    ap.add_argument("--envelope-rounding", choices=ROUNDING_BUDGETS, default=BenchmarkOptions.envelope_rounding,
                    help="agreement, envelope: the rounding's SOC budget (BenchmarkOptions.envelope_rounding)")
    ap.add_argument("--case", nargs=3, default=None)
    ap.add_argument("--cycles", nargs="*", default=None, choices=list(WINDOWS),
                    help="only these cycles of the window list, in this order")
    ap.add_argument("--full", action="store_true", help="whole cycles instead of their first 300 s")
    ap.add_argument("--acceptable-tol", type=float, default=None,
                    help="IPOPT acceptable stop as in problems/nlp_benchmark_collocation.yaml (with 5000 iterations)")
    ap.add_argument("--engine-map", choices=MAP_FITS, default="spline",
                    help="the engine map fit both solvers use (vehicle key engine.map_fit, docs/models.md)")
    ap.add_argument("--search-passes", type=_int_or_method_default, default=BenchmarkOptions.clutch_search_passes,
                    help="re-solves of the NLP's clutch search (solver.clutch_search_passes)")
    ap.add_argument("--search-moves", choices=SEARCH_MOVES, default=BenchmarkOptions.clutch_search_moves,
                    help="how a clutch-search move picks its flips (solver.clutch_search_moves)")
    ap.add_argument("--dp-torque-points", type=int, default=None,
                    help="agreement: the DP's PM-torque table per stage (DPOptions.torque_points)")
    ap.add_argument("--dp-stroke-points", type=int, default=None,
                    help="agreement: the DP's stroke grid (DPOptions.stroke_points)")
    ap.add_argument("--warm-start", default="none", choices=("none", "rules"),
                    help="agreement: the NLP's first guess (solver.warm_start)")
    ap.add_argument("--search-max-iter", type=int, default=None,
                    help="iteration cap of a clutch-search re-solve (solver.clutch_search_max_iter)")
    ap.add_argument("--window-passes", type=int, default=BenchmarkOptions.window_search_passes,
                    help="re-solves of the NLP's window search after the clutch search (solver.window_search_passes; "
                         "window-margins: 10 when 0 or not given)")
    ap.add_argument("--window-length", type=int, default=BenchmarkOptions.window_search_length,
                    help="intervals per window of the window search (solver.window_search_length)")
    ap.add_argument("--window-margin", type=int, default=None,
                    help="agreement: intervals either side of a window that its re-solve frees, as its own NLP "
                         "(solver.window_search_margin; the full-cycle files: 30; default: the whole cycle)")
    ap.add_argument("--no-rounding-gear-solve", action="store_true",
                    help="gears picked at the continuation's PM torque (solver.rounding_gear_solve: false)")
    ap.add_argument("--window-polish", type=int, default=0,
                    help="whole-cycle re-solves once the local windows run out (solver.window_search_polish)")
    ap.add_argument("--clutch-smoothing", type=float, nargs="+", default=list(BenchmarkOptions.clutch_smoothing),
                    help="the NLP's clutch continuation steps (solver.clutch_smoothing; the full-cycle files: 0.3 0.1)")
    args = ap.parse_args()
    if args.what == "agreement":
        print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")
        search = dict(method=args.method, envelope_rounding=args.envelope_rounding,
                      clutch_search_passes=args.search_passes,
                      clutch_search_trust=args.search_trust, clutch_search_moves=args.search_moves,
                      clutch_search_max_iter=args.search_max_iter, warm_start=args.warm_start,
                      window_search_passes=args.window_passes, window_search_length=args.window_length,
                      window_search_margin=args.window_margin, window_search_polish=args.window_polish,
                      rounding_gear_solve=not args.no_rounding_gear_solve,
                      clutch_smoothing=tuple(args.clutch_smoothing))
        opts = BenchmarkOptions(**search) if args.acceptable_tol is None else BenchmarkOptions(
            acceptable_tol=args.acceptable_tol, max_iter=5000, **search)
        print(f"method: {args.method} (envelope rounding per {args.envelope_rounding}); engine map: "
              f"{args.engine_map}; clutch search: {args.search_passes} passes, "
              f"{args.search_moves} moves, "
              f"re-solves capped at {args.search_max_iter or opts.max_iter} iterations; window search: "
              f"{args.window_passes} passes of {args.window_length} intervals, margin "
              f"{'whole cycle' if args.window_margin is None else args.window_margin}, polish {args.window_polish}; "
              f"clutch continuation {args.clutch_smoothing}; warm start {args.warm_start}; gear solve before the "
              f"rounding: {not args.no_rounding_gear_solve}")
        agreement(args.fidelity, args.cycles, args.full, opts, args.engine_map, args.dp_torque_points,
                  args.dp_stroke_points)
    elif args.what == "short":
        short_cycle()
    elif args.what == "dp":
        print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")
        print("| case | solve [s] | peak memory of the process [GiB] | fuel [g] |")
        print("|---|---|---|---|")
        for case in (("adiabatic", 201, 21), ("thermal", 101, 21)):
            subprocess.run([sys.executable, __file__, "dp-case", "--case", *map(str, case)], check=True)
    elif args.what == "integers":
        print("| problem | integers of | their cost [g] | NLP with them fixed [g] | fuel [g] | iterations | solve [s] "
              "| IPOPT |")
        print("|---|---|---|---|---|---|---|---|")
        fixed_integers(args.problem, args.result)
    elif args.what == "dp-grids":
        dp_grids(args.fidelity, args.cycles, args.full)
    elif args.what == "window-margins":
        print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")
        print("| run | passes | cost [g] | saving [g] | iterations | solve [s] | notes |")
        print("|---|---|---|---|---|---|---|")
        window_margins(args.problem, args.result, args.window_passes or 10, args.margins, args.search_max_iter,
                       args.window_polish)
    elif args.what == "solve-time":
        print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, python "
              f"{platform.python_version()}; {args.problem}")
        print("| run | build [s] | solve [s] | build + solve [s] | process wall [s] | peak memory [GiB] | fuel [g] "
              "| IPOPT |")
        print("|---|---|---|---|---|---|---|---|")
        solve_times(args.problem, args.repeat)
    elif args.what == "build":
        print("| problem | intervals | variables | build [s] | one more IPOPT instance [s] |")
        print("|---|---|---|---|---|")
        build_time(args.problem)
    else:
        fid, ns, nt = args.case
        dp_case(fid, int(ns), int(nt))


if __name__ == "__main__":
    main()
