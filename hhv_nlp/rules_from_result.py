"""``hhv-nlp extract-rules RESULT_DIR --out FILE``: the improved rules fitted to a stored optimal run.

The result folder's summary names the problem file it was solved from and that file's hash; the truck (at the
result's design) and the cycle are rebuilt from it, so the rules are fitted to the same model the optimum was
computed on. The rules file and two figures (``<stem>_shift_map.png``, ``<stem>_modes.png``) are written beside
each other through temporary files, so a failure leaves earlier files as they were.
"""

from __future__ import annotations

import json
from pathlib import Path

from hhv_nlp.schema import ProblemError, short

REQUIRED_COLUMNS = ("gear", "pm_torque_nm", "soc", "engine_speed_rad_s", "engine_torque_nm")


def load_optimum(result_dir: Path, problem_file: Path | None):
    """(summary, time series, problem) of a hybrid result folder; :class:`ProblemError` naming what is wrong."""
    import pandas as pd

    from hhv_nlp.problem import load_problem

    where = f"extract-rules: {short(str(result_dir))}"
    if not result_dir.is_dir():
        raise ProblemError(f"{where}: not a folder (expected a results folder with summary.json and timeseries.csv)")
    for name in ("summary.json", "timeseries.csv"):
        if not (result_dir / name).is_file():
            raise ProblemError(f"{where}: no {name} (expected the folder of a DP or benchmark run)")
    try:
        summary = json.loads((result_dir / "summary.json").read_text())
        ts = pd.read_csv(result_dir / "timeseries.csv")
    except (OSError, ValueError) as exc:
        raise ProblemError(f"{where}: cannot be read ({' '.join(str(exc).split())})") from None
    if not isinstance(summary, dict) or summary.get("powertrain") != "hybrid" or "design" not in summary:
        raise ProblemError(f"{where}: summary.json: expected a hybrid run with a design (key 'powertrain': hybrid)")
    missing = [c for c in REQUIRED_COLUMNS if c not in ts.columns]
    if missing:
        raise ProblemError(f"{where}: timeseries.csv: missing column {missing[0]!r}")
    if problem_file is None:
        if "problem_file" not in summary:
            raise ProblemError(f"{where}: summary.json names no problem file; give it with --problem FILE")
        problem_file = Path(summary["problem_file"])
        if not problem_file.is_file():
            raise ProblemError(f"{where}: its problem file {short(str(problem_file))} is not found from this folder; "
                               "run from where it was solved or give it with --problem FILE")
    problem = load_problem(problem_file)
    if summary.get("problem_sha256") and problem.file_hash != summary["problem_sha256"]:
        raise ProblemError(f"{where}: problem file {short(str(problem_file))} has changed since the run (sha256 "
                           "differs); solve it again first")
    if len(ts) < problem.cycle.n_intervals:
        raise ProblemError(f"{where}: timeseries.csv has {len(ts)} rows, the cycle {problem.cycle.n_intervals} "
                           "intervals")
    return summary, ts, problem


def check_rules_path(out: Path) -> None:
    if out.is_dir() or not out.name.endswith((".yaml", ".yml")):
        raise ProblemError(f"--out: expected a rules file name ending in .yaml, got {short(str(out))}")
    if not out.parent.is_dir():
        raise ProblemError(f"--out: folder {short(str(out.parent))} does not exist")


def extract_to_file(result_dir: Path, out: Path, problem_file: Path | None = None, calibrate: bool = True,
                    quiet: bool = False) -> dict:
    """Fit, (calibrate,) and write the rules file and its figures; returns the rules as written (a dict)."""

    from hhv_nlp.control.extraction import fitted_rules
    from hhv_nlp.control.improved_rules import rules_to_dict, write_rules
    from hhv_nlp.models.powertrain import build_truck
    from hhv_nlp.plots_rules import figure_modes, figure_shift_map

    check_rules_path(out)
    summary, ts, problem = load_optimum(result_dir, problem_file)
    truck = build_truck(problem.vehicle, summary["design"])
    source = {"result": str(result_dir), "problem_file": str(summary.get("problem_file", problem_file)),
              "problem_sha256": problem.file_hash, "controller": summary.get("controller", ""),
              "fuel_kg": summary.get("fuel_kg"), "design": summary["design"]}
    rules, points = fitted_rules(truck, problem.cycle, ts, source,
                                 summary.get("accumulator_fidelity", problem.accumulator_fidelity),
                                 float(summary.get("soc_initial", problem.soc_initial)), calibrate, quiet)
    stem = out.with_suffix("")
    figs = {Path(f"{stem}_shift_map.png"): lambda p: figure_shift_map(rules, points, p),
            Path(f"{stem}_modes.png"): lambda p: figure_modes(points, truck.engine, truck.engine_scale, p)}
    staged = []
    try:
        for final, draw in figs.items():
            tmp = final.with_name(f".{final.name}.tmp.png")
            draw(tmp)
            staged.append((tmp, final))
        header = (f"Improved rules (paper §8) fitted to {result_dir} by\n"
                  f"  hhv-nlp extract-rules {result_dir} --out {out}" + ("" if calibrate else " --no-calibrate")
                  + "\nDo not edit by hand: regenerate with the command above.")
        write_rules(rules, out, header)
        for tmp, final in staged:
            tmp.replace(final)
    finally:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
    return rules_to_dict(rules)
