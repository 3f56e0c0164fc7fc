"""Rebuild every folder kept in ``results/`` from the problem files in ``problems/``.

    python scripts/regenerate_results.py                      # everything: about 3 h on 2 cores (the design
                                                              # studies 27 + 19 min, the pipeline about 45, the
                                                              # co-design on 300 s about 33, on the duty cycle 28)
    python scripts/regenerate_results.py --only dp_benchmark compare_dp_rules_conventional
    python scripts/regenerate_results.py --list               # the items and their commands

Each item is one command, run in its own process from the repository's root: ``hhv-nlp solve
problems/NAME.yaml --quiet`` for a solved result, ``hhv-nlp compare ... --out results/NAME`` for a comparison
(docs/results.md lists the same commands), and ``hhv-nlp extract-rules`` for the improved rules fitted to the DP
benchmark. Solves run first, an item after the results it reads. One
line per item reports its wall time; a failed item does not stop the others, but a comparison whose input
failed in the same run is skipped. The exit code is 1 if any item failed or was skipped.

Problem files whose solve takes longer than ten minutes (the collocation method on the whole duty cycle:
``nlp_benchmark_collocation.yaml``, ``nlp_benchmark_collocation_thermal.yaml``, ``nlp_benchmark_fast.yaml``,
``nlp_benchmark_convex.yaml``) have no stored result and are not run here; their measured figures are in
docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 600.0  # every item should take less than this (docs/results.md)


@dataclass(frozen=True)
class Item:
    name: str  # the results folder, results/<name>/
    args: tuple[str, ...]  # the hhv-nlp arguments
    needs: tuple[str, ...] = field(default=())  # results folders it reads

    def command(self) -> str:
        return "hhv-nlp " + " ".join(self.args)


def _solve(name: str) -> Item:
    return Item(name, ("solve", f"problems/{name}.yaml", "--quiet"))


def _compare(name: str, *inputs: str) -> Item:
    return Item(name, ("compare", *(f"results/{i}" for i in inputs), "--out", f"results/{name}"), inputs)


# Fast ones first, so a broken installation shows within seconds; the comparisons last.
ITEMS: tuple[Item, ...] = (
    _solve("conventional"),
    _solve("baseline_rules"),
    _solve("gradeability"),
    _solve("acceleration"),
    _solve("dp_benchmark_part"),
    _solve("dp_benchmark"),
    _solve("dp_benchmark_convex"),
    _solve("dp_benchmark_thermal"),
    _solve("nlp_benchmark"),
    _solve("nlp_benchmark_thermal"),
    _solve("nlp_benchmark_part"),
    Item("extracted_rules", ("extract-rules", "results/dp_benchmark", "--out",
                             "results/extracted_rules/dp_benchmark_rules.yaml", "--quiet"), ("dp_benchmark",)),
    Item("improved_rules", ("solve", "problems/improved_rules.yaml", "--quiet"), ("extracted_rules",)),
    _solve("sequential_stage1"),
    Item("sequential_stage2", ("solve", "problems/sequential_stage2.yaml", "--quiet"), ("extracted_rules",)),
    _solve("pipeline"),
    _solve("codesign_part"),
    Item("codesign", ("solve", "problems/codesign.yaml", "--quiet"), ("extracted_rules",)),
    _compare("compare_dp_rules_conventional", "conventional", "baseline_rules", "dp_benchmark"),
    _compare("compare_dp_nlp_part", "dp_benchmark_part", "nlp_benchmark_part"),
    _compare("compare_dp_nlp", "dp_benchmark", "nlp_benchmark"),
    _compare("compare_dp_nlp_thermal", "dp_benchmark_thermal", "nlp_benchmark_thermal"),
)


def _cli() -> list[str]:
    exe = shutil.which("hhv-nlp")
    return [exe] if exe else [sys.executable, "-m", "hhv_nlp.cli"]


def _run(item: Item, log_dir: Path) -> tuple[int, float]:
    log = log_dir / f"{item.name}.log"
    start = time.perf_counter()
    with log.open("w") as out:
        rc = subprocess.run([*_cli(), *item.args], cwd=ROOT, stdout=out, stderr=subprocess.STDOUT).returncode
    return rc, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run only these items (results folder names)")
    parser.add_argument("--list", action="store_true", help="print the items and their commands, run nothing")
    parser.add_argument("--log-dir", type=Path, default=None,
                        help="where each item's output goes (default: a temporary folder, printed)")
    args = parser.parse_args(argv)

    names = [i.name for i in ITEMS]
    if args.only:
        unknown = [n for n in args.only if n not in names]
        if unknown:
            parser.error(f"unknown item(s) {unknown}; known: {', '.join(names)}")
    items = [i for i in ITEMS if not args.only or i.name in args.only]
    if args.list:
        for item in items:
            print(f"{item.name:32s} {item.command()}")
        return 0

    if args.log_dir is None:
        import tempfile

        log_dir = Path(tempfile.mkdtemp(prefix="regenerate_results_"))
    else:
        log_dir = args.log_dir
        log_dir.mkdir(parents=True, exist_ok=True)
    print(f"{len(items)} item(s); each item's output in {log_dir}/NAME.log", flush=True)

    failed: set[str] = set()
    rows: list[tuple[str, str, float]] = []
    total_start = time.perf_counter()
    for k, item in enumerate(items, 1):
        missing = [n for n in item.needs if n in failed]
        if missing:
            print(f"[{k:2d}/{len(items)}] {item.name:32s} skipped: {', '.join(missing)} failed", flush=True)
            failed.add(item.name)
            rows.append((item.name, "skipped", 0.0))
            continue
        print(f"[{k:2d}/{len(items)}] {item.name:32s} {item.command()} ...", flush=True)
        rc, seconds = _run(item, log_dir)
        status = "ok" if rc == 0 else f"FAILED (exit {rc}, see {log_dir / (item.name + '.log')})"
        if rc != 0:
            failed.add(item.name)
        slow = "  (over the 10 min target)" if seconds > TARGET_S else ""
        print(f"[{k:2d}/{len(items)}] {item.name:32s} {status} in {seconds:.1f} s{slow}", flush=True)
        rows.append((item.name, "ok" if rc == 0 else "failed", seconds))
    total = time.perf_counter() - total_start

    print("\n| item | status | wall [s] |\n|---|---|---|")
    for name, status, seconds in rows:
        print(f"| {name} | {status} | {seconds:.1f} |")
    print(f"| total | {'ok' if not failed else f'{len(failed)} failed'} | {total:.1f} |")

    stray = sorted(p.name for p in (ROOT / "results").iterdir()
                   if p.is_dir() and not p.name.startswith(".") and p.name not in names)
    if stray and not args.only:
        print(f"note: results/ also holds folders this script does not make: {', '.join(stray)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
