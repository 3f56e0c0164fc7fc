"""The design as a CasADi variable: the benchmark NLP's objective and constraints, at fixed control trajectories,
differentiated with respect to each of the six Table 1 variables through the plant model, against central finite
differences of the same NLP built again at the moved design (a check independent of CasADi's differentiation)."""

from __future__ import annotations

import copy

import casadi as ca
import numpy as np
import pytest

from hhv_nlp.cycles import two_launches_cycle
from hhv_nlp.models.design import DESIGN_NAMES, Design, design_of, truck_with_design
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.ocp.collocation import BenchmarkNLP
from hhv_nlp.ocp.pm_options import BenchmarkOptions

REL_STEP = 1e-6  # central differences: truncation ~1e-12, round-off ~1e-10 relative at this step


def _values(nlp: BenchmarkNLP, x: np.ndarray) -> np.ndarray:
    """Objective and constraints of the integer model at ``x``, as the NLP itself evaluates them."""
    eq, ineq = nlp.residuals(x)
    return np.r_[float(nlp.cost_fun(x)), eq.T.ravel(), ineq.T.ravel()]


@pytest.fixture(scope="module")
def posed(fmtv_vehicle):
    cycle = two_launches_cycle()
    design = dict(fmtv_vehicle["design"])
    truck = build_truck(copy.deepcopy(fmtv_vehicle), design)
    nlp = BenchmarkNLP(truck, cycle, "thermal", 0.3, 0.3, BenchmarkOptions())
    x = nlp.rules_guess()  # controls that use the PM, the accumulator and the engine in several gears
    return fmtv_vehicle, cycle, design, nlp, x


def test_design_model_at_the_problems_design_is_the_problem(posed):
    _, _, design, nlp, x = posed
    F = nlp.design_model()
    d0 = Design.from_mapping(design).as_vector()
    f, g = (np.asarray(v).ravel() for v in F(x, d0))
    ref = _values(nlp, x)
    assert np.allclose(np.r_[f, g], ref, rtol=1e-12, atol=1e-12)


@pytest.mark.slow  # two NLP builds per design variable
@pytest.mark.parametrize("name", DESIGN_NAMES)
def test_design_gradient_matches_central_differences(posed, name):
    vehicle, cycle, design, nlp, x = posed
    d = ca.SX.sym("d", len(DESIGN_NAMES))
    f, g = nlp.design_model()(ca.DM(x), d)
    jac = ca.Function("design_jacobian", [d], [ca.jacobian(ca.vertcat(f, g), d)])
    i = DESIGN_NAMES.index(name)
    d0 = Design.from_mapping(design).as_vector()
    exact = np.asarray(jac(d0))[:, i]
    h = REL_STEP * d0[i]
    moved = []
    for sign in (1.0, -1.0):
        dd = dict(design, **{name: design[name] + sign * h})
        moved.append(_values(BenchmarkNLP(build_truck(copy.deepcopy(vehicle), dd), cycle, "thermal", 0.3, 0.3,
                                          BenchmarkOptions()), x))
    fd = (moved[0] - moved[1]) / (2 * h)
    # the moved design changes the values far above round-off, so the comparison below is not 0 against 0
    assert np.linalg.norm(fd) * h > 1e3 * np.finfo(float).eps * np.linalg.norm(_values(nlp, x))
    assert np.linalg.norm(exact - fd) <= 1e-4 * np.linalg.norm(fd)
    assert abs(exact[0] - fd[0]) <= 1e-4 * abs(fd[0]) + 1e-9  # the fuel itself, on its own


def test_design_round_trip(posed):
    _, _, design, nlp, _ = posed
    back = design_of(truck_with_design(nlp.truck, Design.from_mapping(design))).as_dict()
    assert back == pytest.approx(design, rel=1e-12)
    lo, hi = Design.bounds()
    assert np.all(lo < hi) and np.all((lo <= Design.from_mapping(design).as_vector())
                                      & (Design.from_mapping(design).as_vector() <= hi))


def test_adiabatic_design_model_is_refused(fmtv_vehicle):
    truck = build_truck(copy.deepcopy(fmtv_vehicle), dict(fmtv_vehicle["design"]))
    nlp = BenchmarkNLP(truck, two_launches_cycle(), "adiabatic", 0.3, 0.3, BenchmarkOptions())
    with pytest.raises(ValueError, match="isothermal or thermal"):
        nlp.design_model()
