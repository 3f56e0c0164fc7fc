"""Performance benchmarks (not unit tests): wall-clock medians on this machine.

    python benchmarks/bench.py            # prints a table; record it in docs/benchmarks.md

Each case is run once to warm up (CasADi interpolant construction, imports) and then ``--repeat`` times.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

from hhv_nlp.cycles import load_cycle
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.problem import load_vehicle
from hhv_nlp.simulate import simulate_conventional, simulate_hybrid


def timed(fn, repeat: int) -> tuple[float, float]:
    fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), max(ts)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    _, veh = load_vehicle("fmtv")
    design = dict(veh["design"], engine_scale=1.0)
    cycle = load_cycle("fmtv")
    truck = build_truck(veh, design)
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")
    print("| case | median [s] | max [s] |")
    print("|---|---|---|")
    med, mx = timed(lambda: simulate_conventional(truck, cycle), args.repeat)
    print(f"| conventional simulation, FMTV duty cycle (2140 intervals) | {med:.3f} | {mx:.3f} |")
    med, mx = timed(lambda: simulate_conventional(build_truck(veh, design), cycle), args.repeat)
    print(f"| same, including building the truck (engine spline fit) | {med:.3f} | {mx:.3f} |")
    hybrid = build_truck(veh, veh["design"])
    for fid in ("thermal", "adiabatic", "isothermal"):
        med, mx = timed(lambda fid=fid: simulate_hybrid(hybrid, cycle, fid, 0.0), args.repeat)
        print(f"| hybrid, baseline rules, {fid} accumulator, FMTV duty cycle | {med:.3f} | {mx:.3f} |")


if __name__ == "__main__":
    main()
