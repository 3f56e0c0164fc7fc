"""How exact the benchmark NLPs' derivatives with respect to the design are (docs/architecture.md, docs/models.md §7).

    python benchmarks/design_derivatives.py        # about a minute on 2 cores

On the two-launch cycle (SOC 0.3 -> 0.3), for the collocation method (thermal and adiabatic, at its rules guess)
and the envelope method (adiabatic, at its solution, gears and clutch fixed): the objective and constraints at
fixed controls are differentiated by CasADi with respect to each of the six design variables through the plant
model, and compared with central differences (relative step 1e-6) of the same NLP built again at the moved
design. Prints ||exact - fd|| / ||fd|| per variable.
"""

from __future__ import annotations

import copy

import casadi as ca
import numpy as np

from hhv_nlp.cycles import two_launches_cycle
from hhv_nlp.models.design import DESIGN_NAMES, Design
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.ocp.collocation import BenchmarkNLP
from hhv_nlp.ocp.envelope import EnvelopeNLP
from hhv_nlp.ocp.pm_options import BenchmarkOptions, benchmark_options
from hhv_nlp.problem import load_vehicle

REL_STEP = 1e-6


def relative_errors(model: ca.Function, x: np.ndarray, design: dict, values_at) -> dict:
    d = ca.SX.sym("d", len(DESIGN_NAMES))
    f, g = model(ca.DM(x), d)
    jac = ca.Function("design_jacobian", [d], [ca.jacobian(ca.vertcat(f, g), d)])
    d0 = Design.from_mapping(design).as_vector()
    J = np.asarray(jac(d0))
    out = {}
    for i, name in enumerate(DESIGN_NAMES):
        h = REL_STEP * d0[i]
        plus, minus = (values_at(dict(design, **{name: design[name] + s * h})) for s in (1.0, -1.0))
        fd = (plus - minus) / (2 * h)
        out[name] = float(np.linalg.norm(J[:, i] - fd) / np.linalg.norm(fd))
    return out


def main() -> None:
    vehicle = load_vehicle("fmtv")[1]
    design, cycle = dict(vehicle["design"]), two_launches_cycle()

    def truck(dd):
        return build_truck(copy.deepcopy(vehicle), dd)

    for fidelity in ("thermal", "adiabatic"):
        def collocation(dd, fidelity=fidelity):
            return BenchmarkNLP(truck(dd), cycle, fidelity, 0.3, 0.3, BenchmarkOptions())

        nlp = collocation(design)
        x = nlp.rules_guess()

        def values(dd, x=x, collocation=collocation):
            n = collocation(dd)
            eq, ineq = n.residuals(x)
            return np.r_[float(n.cost_fun(x)), eq.T.ravel(), ineq.T.ravel()]

        print(f"collocation, {fidelity}:", relative_errors(nlp.design_model(), x, design, values))

    def envelope(dd):
        return EnvelopeNLP(truck(dd), cycle, "adiabatic", 0.3, 0.3, benchmark_options("envelope"))

    nlp = envelope(design)
    sol = nlp.solve()

    def integer_values(dd):
        problem = envelope(dd).integer_problem(sol.gear, sol.engaged, sol.x)[0]
        fg = ca.Function("fg", [problem.nlp["x"], problem.nlp["p"]], [problem.nlp["f"], problem.nlp["g"]])
        f, g = fg(sol.decision, nlp.soc_final)
        return np.r_[float(f), np.asarray(g).ravel()]

    print("envelope, adiabatic:", relative_errors(nlp.design_model(sol.gear, sol.engaged), sol.decision, design,
                                                  integer_values))


if __name__ == "__main__":
    main()
