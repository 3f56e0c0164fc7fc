"""The co-design loop against a grid search over one design variable, the others held at the Table 3 design, on the
two-launch cycle (adiabatic, SOC 0.3 -> 0.3): docs/codesign.md, "One variable against a grid".

    python benchmarks/codesign_grid.py pm_displacement_l --grid 16 --starts 3
    python benchmarks/codesign_grid.py acc_gas_mass_kg --grid 9

Prints each start's end (design value, cost, whether the loop converged, its polls and seconds), every grid point's
benchmark cost and the grid's best.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    from hhv_nlp.cycles import two_launches_cycle
    from hhv_nlp.models.design import DESIGN_BOUNDS, DESIGN_NAMES
    from hhv_nlp.ocp.codesign import codesign
    from hhv_nlp.ocp.codesign_study import CoDesignSetting, start_designs
    from hhv_nlp.ocp.ipopt import SolverFailure
    from hhv_nlp.problem import load_vehicle

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("variable", choices=[n for n in DESIGN_NAMES if n != "engine_scale"])
    ap.add_argument("--grid", type=int, default=16, help="grid points over the variable's Table 1 range")
    ap.add_argument("--starts", type=int, default=1, help="the Table 3 value, then a maximin hypercube's points")
    a = ap.parse_args(argv)
    vehicle = load_vehicle("fmtv")[1]
    setting = CoDesignSetting(vehicle, two_launches_cycle(), "adiabatic", 0.3, 0.3)
    d0 = dict(vehicle["design"])
    i = DESIGN_NAMES.index(a.variable)
    lo = np.array([d0[n] for n in DESIGN_NAMES])
    hi = lo.copy()
    lo[i], hi[i] = DESIGN_BOUNDS[a.variable][0], DESIGN_BOUNDS[a.variable][1]
    print(f"{a.variable}: co-design from {a.starts} start(s)")
    for d in start_designs(d0, a.starts, lo, hi, 200, 1):
        t = time.perf_counter()
        r = codesign(setting.build, d, lo, hi)
        print(f"  start {d[a.variable]:.4g} -> {r.design[a.variable]:.4g}: {r.solution.total_cost:.3f} g, "
              f"{'converged' if r.converged else 'not converged'}, {len(r.polls)} polls, "
              f"{time.perf_counter() - t:.0f} s", flush=True)
    grid = np.linspace(lo[i], hi[i], a.grid)
    costs = []
    for v in grid:
        try:
            costs.append(setting.build(dict(d0, **{a.variable: float(v)})).solve().total_cost)
        except SolverFailure as exc:
            costs.append(np.inf)
            print(f"  grid {v:.4g}: {exc.status}")
    print("grid: " + ", ".join(f"{v:.4g}: {c:.3f} g" for v, c in zip(grid, costs, strict=True)))
    k = int(np.argmin(costs))
    print(f"grid's best: {a.variable} {grid[k]:.4g}, {costs[k]:.3f} g (resolution {grid[1] - grid[0]:.4g})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
