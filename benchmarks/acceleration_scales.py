"""The acceleration NLP (engine only, accumulator empty, 0-45 mph) over a range of engine scales, against the
forward full-throttle run (docs/performance.md, "Reliability over the engine scale").

    python benchmarks/acceleration_scales.py                 # s = 0.9 .. 1.1 in steps of 0.005: about 6 minutes
    python benchmarks/acceleration_scales.py --from 0.97 --to 1.02

One line per scale: the forward run's time, the NLP's (``hhv_nlp.ocp.performance.acceleration_nlp``, its retry
included), their difference and the IPOPT iterations; the exit code is 1 when an NLP fails or ends more than
SIMULATION_SLACK above the forward run.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from hhv_nlp.cycles import MPH
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.ocp.ipopt import SolverFailure
from hhv_nlp.ocp.performance import SIMULATION_SLACK, acceleration_nlp, full_throttle_simulation
from hhv_nlp.problem import load_vehicle


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--from", dest="lo", type=float, default=0.9)
    ap.add_argument("--to", dest="hi", type=float, default=1.1)
    ap.add_argument("--step", type=float, default=0.005)
    args = ap.parse_args()
    _, vehicle = load_vehicle("fmtv")
    print("| s | forward run [s] | NLP [s] | NLP against run | iterations | wall [s] |")
    print("|---|---|---|---|---|---|")
    bad = 0
    for s in np.round(np.arange(args.lo, args.hi + 1e-9, args.step), 6):
        truck = build_truck(vehicle, dict(vehicle["design"], engine_scale=float(s)))
        sim = full_throttle_simulation(truck, 45 * MPH, 0.0, "adiabatic", 0.6, False)
        t0 = time.perf_counter()
        try:
            r = acceleration_nlp(truck, 45 * MPH, 0.0, "adiabatic", 0.6, False, sim)
        except SolverFailure as exc:
            print(f"| {s:g} | {sim['time_s']:.4f} | failed: {exc.status} | | | {time.perf_counter() - t0:.1f} |",
                  flush=True)
            bad += 1
            continue
        gap = r["time_s"] / sim["time_s"] - 1.0
        bad += gap > SIMULATION_SLACK
        print(f"| {s:g} | {sim['time_s']:.4f} | {r['time_s']:.4f} | {100 * gap:+.3f} % | {r['iterations']} | "
              f"{time.perf_counter() - t0:.1f} |", flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
