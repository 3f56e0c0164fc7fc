"""Time one joint NLP of the co-design (docs/codesign.md, "Time"; docs/benchmarks.md, "The co-design"): the
benchmark NLP at a problem file's design, then the joint NLP at its integers from its solution, the design within
the trust region TRUST_START of the loop's first search (or ``--trust``), the engine scale held at the design's.

    python benchmarks/joint_nlp.py problems/codesign.yaml
    python benchmarks/joint_nlp.py problems/codesign_part.yaml --trust 1

Prints the benchmark's cost and time, then the joint NLP's cost at the held integers, IPOPT's status, iterations,
time and time per iteration, and its design. The first run on a truck compiles the joint interval models (cached
on disk: the design is their input, so every design reuses them); run twice to time the solve alone.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    from hhv_nlp.models.design import DESIGN_NAMES
    from hhv_nlp.ocp.codesign import TRUST_START, joint_nlp
    from hhv_nlp.ocp.codesign_study import CoDesignSetting
    from hhv_nlp.problem import load_problem

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problem", help="a codesign problem file (its start, cycle, accumulator model, SOC, design "
                                    "space)")
    ap.add_argument("--trust", type=float, default=TRUST_START, help="the design's trust region (unit cube)")
    a = ap.parse_args(argv)
    p = load_problem(a.problem)
    if p.task != "codesign":
        ap.error(f"{a.problem}: expected a problem file of task codesign, got {p.task!r}")
    space = p.solver["design_space"]
    soc_f = p.soc_final if p.soc_final is not None else p.soc_initial
    setting = CoDesignSetting(p.vehicle, p.cycle, p.accumulator_fidelity, p.soc_initial, soc_f)
    design = dict(p.solver["start"])
    lower = np.array([space[n][0] for n in DESIGN_NAMES])
    upper = np.array([space[n][1] for n in DESIGN_NAMES])
    i_s = DESIGN_NAMES.index("engine_scale")
    lower[i_s] = upper[i_s] = design["engine_scale"]
    t0 = time.perf_counter()
    env = setting.build(design)
    sol = env.solve(quiet=True)
    print(f"benchmark NLP: {sol.total_cost:.3f} g, {time.perf_counter() - t0:.1f} s (build and solve)")
    j = joint_nlp(env, sol, lower, upper, True, trust=a.trust)
    print(f"joint NLP: {j.cost_g:.3f} g at the benchmark's integers, {j.status}, {j.iterations} iterations, "
          f"{j.seconds:.1f} s ({j.seconds / max(j.iterations, 1):.3f} s per iteration, posing included)")
    print("its design: " + ", ".join(f"{n} {j.design[n]:.4g}" for n in DESIGN_NAMES))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
