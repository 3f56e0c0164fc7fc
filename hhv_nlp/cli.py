"""Command line: ``hhv-nlp solve | validate | cycle | compare | extract-rules``. Thin: parse, validate, call, write.

Exit codes: 0 success, 1 solver failure (reported with the solver's status), 2 bad input (one line on stderr,
nothing written, earlier results untouched), 130 / 143 interrupted by SIGINT (Ctrl-C) / SIGTERM (nothing
written, earlier results untouched).

The module imports only the standard library at the top, so that the signal handlers are in place before the
numerical packages load (a Ctrl-C during start-up then ends in one line too).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from hhv_nlp import __version__, interrupts

EXIT_OK, EXIT_SOLVER, EXIT_INPUT = 0, 1, 2


def _meta(problem) -> dict:
    import casadi
    import numpy

    rules = {} if problem.rules_path is None else {"rules_file": _relative(problem.rules_path),
                                                   "rules_sha256": problem.rules_hash}
    return {
        "problem_file": _relative(problem.source),
        "problem_sha256": problem.file_hash,
        **rules,
        "vehicle": problem.vehicle_spec,
        "powertrain": problem.powertrain,
        "versions": {"hhv_nlp": __version__, "casadi": casadi.__version__, "numpy": numpy.__version__,
                     "python": sys.version.split()[0]},
    }


def _relative(path: Path) -> str:
    """``path`` relative to the working folder when it lies inside it (summaries carry no machine's paths)."""
    try:
        return str(Path(os.path.abspath(path)).relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def run_problem(problem, quiet: bool = False):
    """Solve a validated problem by its task (:mod:`hhv_nlp.tasks`). Returns (Results, figure writer)."""
    from hhv_nlp.tasks import TASKS

    return TASKS[problem.task].run(problem, quiet)


def _paragraph(summary: dict) -> str:
    s = summary
    if "paragraph" in s:
        return s["paragraph"]
    extra = ""
    if "soc_final" in s and "charge_neutral_fuel_economy_mpg" not in s:
        extra = (f" SOC {s['soc_initial']:.2f} -> {s['soc_final']:.3f} (target {s['soc_final_target']:.2f}), peak "
                 f"pressure {s['max_accumulator_pressure_bar']:.0f} bar, regenerated "
                 f"{s['regenerated_energy_kj'] / 1e3:.1f} MJ.")
    elif "soc_final" in s:
        extra = (f" SOC {s['soc_initial']:.2f} -> {s['soc_final']:.2f} (range {s['soc_min']:.2f}-{s['soc_max']:.2f}), "
                 f"peak pressure {s['max_accumulator_pressure_bar']:.0f} bar, regenerated "
                 f"{s['regenerated_energy_kj'] / 1e3:.1f} MJ; charge-neutral fuel economy "
                 f"{s['charge_neutral_fuel_economy_mpg']:.2f} mpg.")
    if s.get("mean_bsfc_g_kwh") is None:  # no engine work (JSON has no Infinity)
        s = dict(s, mean_bsfc_g_kwh=float("nan"))
    return (f"{s['problem']}: {s['task']} over cycle '{s['cycle']}' ({s['duration_s']:.0f} s, "
            f"{s['distance_km']:.2f} km): fuel {s['fuel_kg']:.3f} kg ({s['fuel_l']:.2f} L), fuel economy "
            f"{s['fuel_economy_mpg']:.2f} mpg ({s['fuel_l_per_100km']:.1f} L/100 km), engine mean BSFC "
            f"{s['mean_bsfc_g_kwh']:.0f} g/kWh, braking energy {s['braking_energy_kj'] / 1e3:.1f} MJ, "
            f"{s['shifts']} shifts, {s.get('trace_miss_intervals', 0)} intervals where the trace could not be "
            "followed; "
            f"solved in {s['solver']['solve_seconds']:.2f} s"
            + (f" (+ {s['solver']['build_seconds']:.2f} s build)" if s['solver'].get('build_seconds') else "")
            + "." + extra)


def cmd_solve(args) -> int:
    from hhv_nlp.output_folder import check_output_path, output_lock
    from hhv_nlp.problem import load_problem
    from hhv_nlp.results import write_results
    from hhv_nlp.schema import ProblemError, short

    workers = _workers_flag(args.workers)
    scheduler = None if args.scheduler is None else args.scheduler.strip()
    if scheduler == "":
        raise ProblemError(f"--scheduler: expected the address of a Dask scheduler, such as tcp://HOST:8786, got "
                           f"{short(args.scheduler)}")
    if workers is not None and scheduler is not None:
        raise ProblemError("--workers and --scheduler: give one (with --scheduler the cluster's workers run the "
                           "evaluations)")
    problem = load_problem(args.file)
    _parallel_flags(problem, workers, scheduler)
    if args.out is not None:
        out, what = check_output_path(args.out, "--out", _read_by(problem)), "--out"
    else:
        what = f"{args.file}: key 'output'" if problem.raw.get("output") else f"{args.file}: output folder"
        out = check_output_path(problem.output, what, _read_by(problem))
    with output_lock(out, what):
        res, figs = run_problem(problem, quiet=args.quiet)
        interrupts.check()
        check_output_path(out, what, _read_by(problem))  # again: the folder may have changed during the solve
        write_results(res, out, _meta(problem), figs)
    summary = json.loads((out / "summary.json").read_text())
    print(_paragraph(summary))
    _warn_failed_limits(summary)
    print(f"results written to {out}/")
    return EXIT_OK


def _workers_flag(text: str | None) -> int | None:
    """``--workers`` as a number of processes (1 to 256, the range of ``solver.workers``), None when not given."""
    from hhv_nlp.schema import ProblemError, short

    if text is None:
        return None
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= 256:
        raise ProblemError(f"--workers: expected a whole number of processes from 1 to 256, got {short(text)}")
    return n


def _parallel_flags(problem, workers: int | None, scheduler: str | None) -> None:
    """``--workers`` and ``--scheduler`` into the validated problem's solver options; refused for a task without
    parallel evaluations (:mod:`hhv_nlp.tasks`)."""
    from hhv_nlp.schema import ProblemError
    from hhv_nlp.tasks import TASKS

    given = [f for f, v in (("--workers", workers), ("--scheduler", scheduler)) if v is not None]
    if given and not TASKS[problem.task].parallel:
        parallel = ", ".join(t.name for t in TASKS.values() if t.parallel)
        raise ProblemError(f"{given[0]}: task {problem.task} has no parallel evaluations ({given[0]} applies to "
                           f"task {parallel})")
    if workers is not None:
        problem.solver["workers"] = workers
    if scheduler is not None:
        problem.solver["scheduler"] = scheduler


def _read_by(problem) -> tuple[Path, ...]:
    """Files a run reads, which its output folder must not hold (the folder is replaced whole)."""
    files = [problem.source]
    if problem.vehicle_spec != "fmtv":
        files.append(Path(problem.vehicle_name))
    if problem.cycle_path is not None:
        files.append(problem.cycle_path)
    if problem.rules_path is not None:
        files.append(problem.rules_path)
    return tuple(files)


def _warn_failed_limits(summary: dict) -> None:
    for note in summary.get("heuristic_notes", []):
        print(f"note: {note} (the result is the best integer solution found; see docs/benchmark.md)")
    for r in summary.get("cases", []) + summary.get("grades", []):
        if not r.get("meets_limit", True):
            print("note: a performance requirement is not met (see above)")
            return


def cmd_validate(args) -> int:
    from hhv_nlp.problem import load_problem
    from hhv_nlp.schema import ProblemError

    bad = 0
    for f in args.files:
        try:
            p = load_problem(f)
            print(f"{f}: ok (task {p.task}, {p.powertrain}, cycle {p.cycle_spec}, output {p.output})")
        except ProblemError as exc:
            print(f"error: {_line(exc)}", file=sys.stderr)
            bad += 1
    return EXIT_INPUT if bad else EXIT_OK


def cmd_cycle(args) -> int:
    from hhv_nlp.cycles import CycleError, load_cycle
    from hhv_nlp.schema import ProblemError, short

    if args.plot is not None:
        plot = Path(args.plot)
        if not args.plot.strip() or plot.is_dir():
            raise ProblemError(f"--plot: expected a PNG file name, got {short(args.plot)}")
        if not plot.parent.is_dir():
            raise ProblemError(f"--plot: folder {short(str(plot.parent))} does not exist")
        if not os.access(plot.parent, os.W_OK):
            raise ProblemError(f"--plot: no permission to write in {short(str(plot.parent))}")
    try:
        c = load_cycle(args.cycle, Path.cwd())
    except CycleError as exc:
        raise ProblemError(str(exc)) from None
    st = c.statistics()
    shares = ", ".join(f"{k} {100 * v:.1f} %" for k, v in st["segment_shares"].items())
    print(f"cycle {c.name}: {st['duration_s']:.0f} s, {st['distance_km']:.3f} km, mean speed "
          f"{st['mean_speed_mps']:.2f} m/s, max {st['max_speed_mph']:.1f} mph, {st['stops']} stops, "
          f"moving {100 * st['moving_share']:.1f} %, max accel {st['max_accel_mps2']:.2f} m/s^2, max decel "
          f"{st['max_decel_mps2']:.2f} m/s^2, max grade {st['max_grade_percent']:.2f} %; segments: {shares}")
    if args.plot:
        from hhv_nlp.plots import figure_cycle

        figure_cycle(c, Path(args.plot))
        print(f"figure written to {args.plot}")
    return EXIT_OK


def cmd_compare(args) -> int:
    from hhv_nlp.compare import comparison_figures, comparison_table, load_for_compare
    from hhv_nlp.output_folder import check_output_path, output_lock
    from hhv_nlp.results import staged_folder

    out = None
    if args.out is not None:
        out = check_output_path(args.out, "--out", tuple(Path(f) / "summary.json" for f in args.folders))
    runs = load_for_compare(args.folders)
    table = comparison_table(runs)
    with __import__("pandas").option_context("display.width", 200, "display.max_columns", 30):
        cols = ["run", "controller", "fuel_kg", "fuel_economy_mpg", "charge_neutral_mpg", "soc_final",
                "regenerated_energy_kj", "pm_energy_kj", "engine_mean_bsfc_g_kwh", "gear_agreement_percent",
                "rms_soc_difference", "solve_seconds"]
        print(table[cols].to_string(index=False, float_format=lambda x: f"{x:.4g}"))
        book_cols = [c for c in table.columns if c.startswith(("fuel_", "energy_")) and c.endswith(("_g", "_kj"))
                     and c not in ("fuel_kg",)]
        if book_cols:
            books = table.set_index("run")[book_cols].T
            print("\nbooks (fuel in g, energy in kJ; docs/results.md):")
            print(books.to_string(float_format=lambda x: f"{x:.1f}"))
    if out is not None:
        with output_lock(out, "--out"), staged_folder(out, "compare") as tmp:
            table.to_csv(tmp / "comparison.csv", index=False, float_format="%.6g")
            comparison_figures(runs, tmp)
        print(f"comparison written to {out}/")
    return EXIT_OK


def cmd_extract_rules(args) -> int:
    from hhv_nlp.control.improved_rules import PowerSplit
    from hhv_nlp.rules_from_result import extract_to_file

    out = Path(args.out)
    r = extract_to_file(Path(args.result), out, Path(args.problem) if args.problem else None,
                        calibrate=not args.no_calibrate, quiet=args.quiet)
    sm, sp, fit = r["shift_map"], r["power_split"], r["fit"]
    charges = PowerSplit(**sp).may_charge
    charging = (f"engine charging below SOC {sp['soc_low']:g}, below {sp['soc_high']:g} under "
                f"{sp['speed_limit_mps'] / 0.44704:.0f} mph" if charges else "no engine charging")
    print(f"rules fitted to {args.result}: {len(sm['upshift_speed_mps'])} upshift lines over "
          f"{len(sm['demand_fraction'])} demand knots (gears of the optimum reproduced in "
          f"{100 * fit['gear_agreement_with_hysteresis']:.1f} % of its traction intervals in gear); {charging} "
          f"({fit['mode_intervals']['charging']} charging intervals in the optimum); motor from "
          f"{sp['motor_min_accel_mps2']:.2f} m/s^2 (fitted {fit['motor_min_accel_fitted_mps2']:.2f})")
    print(f"rules written to {out} (figures beside it)")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hhv-nlp", description="Design and power-management optimisation of "
                                "hydraulic hybrid trucks (CasADi/IPOPT).")
    p.add_argument("--version", action="version", version=f"hhv_nlp {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("solve", help="solve a problem file and write a results folder")
    s.add_argument("file")
    s.add_argument("--out", help="results folder (default: the problem's output, else results/<name>/)")
    s.add_argument("--quiet", action="store_true", help="no progress output")
    s.add_argument("--workers", metavar="N", help="processes for the evaluations of a design study (overrides "
                   "solver.workers; 1: this process)")
    s.add_argument("--scheduler", metavar="ADDRESS", help="run a design study's evaluations on the Dask cluster "
                   "of this scheduler, e.g. tcp://HOST:8786 (extra 'cluster')")
    s.set_defaults(func=cmd_solve)
    v = sub.add_parser("validate", help="check problem files without solving")
    v.add_argument("files", nargs="+")
    v.set_defaults(func=cmd_validate)
    c = sub.add_parser("cycle", help="statistics (and a plot) of a built-in cycle or a CSV file")
    c.add_argument("cycle")
    c.add_argument("--plot", help="write a PNG figure to this path")
    c.set_defaults(func=cmd_cycle)
    k = sub.add_parser("compare", help="compare two or more results folders (table and overlay figures)")
    k.add_argument("folders", nargs="+")
    k.add_argument("--out", help="folder for comparison.csv and the overlay figures")
    k.set_defaults(func=cmd_compare)
    e = sub.add_parser("extract-rules", help="fit improved rules (shift map, power split) to a DP or benchmark result")
    e.add_argument("result", help="results folder of a hybrid DP or benchmark run")
    e.add_argument("--out", required=True, help="rules file to write (.yaml); figures go beside it")
    e.add_argument("--problem", help="the run's problem file (default: the one its summary names)")
    e.add_argument("--no-calibrate", action="store_true",
                   help="keep the fitted motor threshold (default: the best of a grid by simulating the rules)")
    e.add_argument("--quiet", action="store_true", help="no progress output")
    e.set_defaults(func=cmd_extract_rules)
    return p


def _interrupt_code(exc: BaseException) -> int | None:
    """The exit code when ``exc`` ends a run stopped by a signal, else None.

    A signal that lands while a C extension (CasADi, NumPy) runs may come back as that library's own error
    (a ``SystemError`` carrying our exception), so any exception after a recorded signal counts as the stop."""
    if isinstance(exc, interrupts.Interrupted):
        return exc.exit_code
    if isinstance(exc, KeyboardInterrupt):
        return 130
    signum = interrupts.received()
    return None if signum is None else 128 + signum


def main(argv: list[str] | None = None) -> int:
    try:
        with interrupts.handled():
            return _run(argv)
    except BaseException as exc:
        code = _interrupt_code(exc)
        if code is None:
            raise
        name = "SIGTERM" if code == 143 else "SIGINT"
        print(f"interrupted by {name}: stopped, nothing written (an earlier result is left as it was)",
              file=sys.stderr)
        return code


def _line(exc: BaseException) -> str:
    """A message as one line (a library's message may carry line breaks)."""
    return " ".join(str(exc).split())


def _run(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    from hhv_nlp.ocp.ipopt import SolverFailure
    from hhv_nlp.schema import ProblemError

    try:
        return args.func(args)
    except ProblemError as exc:
        interrupts.check()  # an error a signal provoked is the signal's stop, not bad input
        print(f"error: {_line(exc)}", file=sys.stderr)
        return EXIT_INPUT
    except SolverFailure as exc:
        interrupts.check()
        print(f"solver failure: {_line(exc)}", file=sys.stderr)
        return EXIT_SOLVER


if __name__ == "__main__":
    sys.exit(main())
