"""The default benchmark NLP against the DP on every whole followable cycle of the package, each file changed only
in its cycle (docs/benchmark.md, "Every cycle").

    python benchmarks/every_cycle.py                       # both fidelities, every cycle: about 30 min on 2 cores
    python benchmarks/every_cycle.py --fidelity adiabatic --cycles nycc fmtv
    python benchmarks/every_cycle.py --work /tmp/every --reuse-dp   # NLPs again, the DP results kept
    python benchmarks/every_cycle.py --fidelity adiabatic --override engine.fuel_cut_overrun=true   # another model

For each cycle and fidelity, ``problems/nlp_benchmark.yaml`` (``nlp_benchmark_thermal.yaml``) and
``problems/dp_benchmark.yaml`` (``dp_benchmark_thermal.yaml``) are copied with ``cycle:`` replaced and nothing
else (``--override``: a vehicle key changed in both copies alike), and each copy is solved by ``hhv-nlp solve
--quiet`` in its own process. The table gives both costs (fuel +
terminal penalty), the NLP's gap to the DP, and the NLP's build + solve seconds (from its summary) and the wall
time of its whole process. Run it alone on the machine: the times are what it measures.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
# the packaged cycles the loaded truck can follow (docs/dp.md): the others have intervals no gear plus the PM meet
CYCLES = ("fmtv", "nycc", "wvu_city", "cbd_truck", "cbd_bus", "nyc_truck", "new_york_bus")
FILES = {"adiabatic": ("nlp_benchmark", "dp_benchmark"), "thermal": ("nlp_benchmark_thermal", "dp_benchmark_thermal")}
TOLERANCE = {"adiabatic": 0.5, "thermal": 1.0}  # the tolerance against the DP [%] (issue #20, item 3)


def copy_with_cycle(src: Path, cycle: str, dest: Path, overrides: dict | None = None) -> Path:
    """``src`` with its cycle replaced (and its name, so the copies do not share a results folder) and the vehicle
    keys ``overrides`` (dotted, as a problem file's ``vehicle_overrides``) set."""
    spec = yaml.safe_load(src.read_text())
    spec["cycle"], spec["name"] = cycle, dest.stem
    if overrides:
        spec["vehicle_overrides"] = {**spec.get("vehicle_overrides", {}), **overrides}
    dest.write_text(yaml.safe_dump(spec, sort_keys=False))
    return dest


def solve(problem: Path, out: Path) -> tuple[dict | None, float, str]:
    """(summary or None, wall seconds, last line of the output) of ``hhv-nlp solve problem --out out --quiet``."""
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "hhv_nlp.cli", "solve", str(problem), "--out", str(out), "--quiet"],
                         capture_output=True, text=True)
    wall = time.perf_counter() - t0
    lines = (run.stdout + run.stderr).strip().splitlines()
    if run.returncode != 0:
        return None, wall, lines[-1] if lines else f"exit {run.returncode}"
    return json.loads((out / "summary.json").read_text()), wall, lines[-1] if lines else ""


def cost(summary: dict) -> float:
    """Fuel + terminal penalty [g]: what both solvers minimise."""
    return summary["fuel_kg"] * 1e3 + summary["terminal_cost_g"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fidelity", nargs="*", default=list(FILES), choices=list(FILES))
    ap.add_argument("--cycles", nargs="*", default=list(CYCLES), choices=list(CYCLES))
    ap.add_argument("--work", default="/tmp/hhv_nlp_every_cycle", help="folder for the copies and their results")
    ap.add_argument("--reuse-dp", action="store_true",
                    help="keep DP results already in --work that were solved from the same copy")
    ap.add_argument("--override", nargs="*", default=[], metavar="KEY=VALUE",
                    help="vehicle keys to change in both copies (dotted, e.g. engine.fuel_cut_overrun=true)")
    args = ap.parse_args()
    overrides = {k: yaml.safe_load(v) for k, v in (o.split("=", 1) for o in args.override)}
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    print("| cycle | fidelity | DP [g] | NLP [g] | NLP against DP | within | NLP build + solve [s] | NLP process [s] | "
          "notes |")
    print("|---|---|---|---|---|---|---|---|---|")
    failed = False
    for fid in args.fidelity:
        nlp_file, dp_file = FILES[fid]
        for c in args.cycles:
            dp_p = copy_with_cycle(ROOT / "problems" / f"{dp_file}.yaml", c, work / f"dp_{fid}_{c}.yaml", overrides)
            nlp_p = copy_with_cycle(ROOT / "problems" / f"{nlp_file}.yaml", c, work / f"nlp_{fid}_{c}.yaml", overrides)
            dp_out = work / f"dp_{fid}_{c}"
            digest = hashlib.sha256(dp_p.read_text().encode()).hexdigest()
            kept = dp_out / "summary.json"
            dp = json.loads(kept.read_text()) if args.reuse_dp and kept.is_file() else None
            if dp is not None and dp.get("problem_sha256") == digest:
                dp_msg = ""
            else:
                dp, _, dp_msg = solve(dp_p, dp_out)
            nlp, wall, msg = solve(nlp_p, work / f"nlp_{fid}_{c}")
            steps = 0 if dp is None else dp.get("grid", {}).get("boundary_steps", 0)
            dp_cell = (f"DP failed: {dp_msg}" if dp is None else
                       f"{cost(dp):.2f}" + (f" ({steps} boundary steps)" if steps else ""))
            if nlp is None:
                print(f"| {c} | {fid} | {dp_cell} | NLP failed: {msg} | | | | {wall:.1f} | |", flush=True)
                failed = True
                continue
            s = nlp["solver"]
            notes = "; ".join(nlp.get("heuristic_notes", [])) or ""
            times = f"{s['build_seconds'] + s['solve_seconds']:.1f} | {wall:.1f}"
            if dp is None:
                print(f"| {c} | {fid} | {dp_cell} | {cost(nlp):.2f} | | | {times} | {notes} |", flush=True)
                failed = True
                continue
            gap = 100.0 * (cost(nlp) / cost(dp) - 1.0)
            ok = gap <= TOLERANCE[fid]
            failed |= not ok
            print(f"| {c} | {fid} | {dp_cell} | {cost(nlp):.2f} | {gap:+.2f} % | {'yes' if ok else 'no'} | {times} | "
                  f"{notes} |", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
