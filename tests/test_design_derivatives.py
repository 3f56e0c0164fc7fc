"""The design as a CasADi variable: both benchmark NLP methods' objective and constraints, at fixed control
trajectories, differentiated with respect to each of the six Table 1 variables through the plant model, against
central finite differences of the same NLP built again at the moved design (a check independent of CasADi's
differentiation); and the envelope method's fuel hull as a function of the engine scale."""

from __future__ import annotations

import copy

import casadi as ca
import numpy as np
import pytest

from hhv_nlp.cycles import two_launches_cycle
from hhv_nlp.models.design import DESIGN_NAMES, Design, design_of, truck_with_design
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.ocp.collocation import BenchmarkNLP
from hhv_nlp.ocp.envelope import EnvelopeNLP
from hhv_nlp.ocp.fuel_envelope import fuel_hull
from hhv_nlp.ocp.pm_options import BenchmarkOptions, benchmark_options

REL_STEP = 1e-6  # central differences: truncation ~1e-12, round-off ~1e-10 relative at this step


def _values(nlp: BenchmarkNLP, x: np.ndarray) -> np.ndarray:
    """Objective and constraints of the integer model at ``x``, as the NLP itself evaluates them."""
    eq, ineq = nlp.residuals(x)
    return np.r_[float(nlp.cost_fun(x)), eq.T.ravel(), ineq.T.ravel()]


@pytest.fixture(scope="module")
def posed(no_neutral_vehicle):
    fmtv_vehicle = no_neutral_vehicle  # the collocation method's model (no neutral while moving)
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


@pytest.mark.slow  # two NLP builds per design variable
@pytest.mark.parametrize("name", ["acc_fluid_volume_l", "acc_gas_volume_min_l", "acc_gas_mass_kg"])
def test_adiabatic_design_gradient_matches_central_differences(no_neutral_vehicle, name):
    """The adiabatic isentrope is tabulated per design; the design model follows it to first order, which is exact
    in value and derivative at the problem's design (the NLP rebuilt at the moved design re-tabulates it)."""
    fmtv_vehicle = no_neutral_vehicle  # the collocation method's model (no neutral while moving)
    cycle, design = two_launches_cycle(), dict(fmtv_vehicle["design"])

    def build(dd):
        return BenchmarkNLP(build_truck(copy.deepcopy(fmtv_vehicle), dd), cycle, "adiabatic", 0.3, 0.3,
                            BenchmarkOptions())

    nlp = build(design)
    x = nlp.rules_guess()
    exact, fd = _derivative_pair(nlp.design_model(), x, design, name, lambda dd: _values(build(dd), x))
    assert np.linalg.norm(exact - fd) <= 1e-4 * np.linalg.norm(fd)


def _derivative_pair(model: ca.Function, x: np.ndarray, design: dict, name: str, values_at) -> tuple:
    """(CasADi's derivative of model(x, design) with respect to ``name``, central differences of
    ``values_at(moved design)``), checked to move far above round-off."""
    d = ca.SX.sym("d", len(DESIGN_NAMES))
    f, g = model(ca.DM(x), d)
    jac = ca.Function("design_jacobian", [d], [ca.jacobian(ca.vertcat(f, g), d)])
    i = DESIGN_NAMES.index(name)
    d0 = Design.from_mapping(design).as_vector()
    exact = np.asarray(jac(d0))[:, i]
    h = REL_STEP * d0[i]
    plus, minus = (values_at(dict(design, **{name: design[name] + sign * h})) for sign in (1.0, -1.0))
    fd = (plus - minus) / (2 * h)
    assert np.linalg.norm(fd) * h > 1e3 * np.finfo(float).eps * np.linalg.norm(plus)
    return exact, fd


# ---------------------------------------------------------------------------- the envelope method (the default)

@pytest.fixture(scope="module")
def envelope_posed(fmtv_vehicle):
    """The envelope method's solution on the two-launch cycle (adiabatic, the default fidelity): its gears,
    clutch and decision vector, and its integer problem's values there."""
    cycle, design = two_launches_cycle(), dict(fmtv_vehicle["design"])
    nlp = EnvelopeNLP(build_truck(copy.deepcopy(fmtv_vehicle), design), cycle, "adiabatic", 0.3, 0.3,
                      benchmark_options("envelope"))
    sol = nlp.solve()
    return fmtv_vehicle, cycle, design, nlp, sol


def _integer_values(nlp: EnvelopeNLP, sol, x: np.ndarray) -> np.ndarray:
    problem = nlp.integer_problem(sol.gear, sol.engaged, sol.x)[0]
    fg = ca.Function("fg", [problem.nlp["x"], problem.nlp["p"]], [problem.nlp["f"], problem.nlp["g"]])
    f, g = fg(x, nlp.soc_final)
    return np.r_[float(f), np.asarray(g).ravel()]


def test_envelope_design_model_at_the_problems_design_is_its_integer_problem(envelope_posed):
    _, _, design, nlp, sol = envelope_posed
    assert sol.engaged.sum() > 10 and len(set(sol.gear[sol.gear > 0])) >= 3  # the PM and several gears in use
    f, g = nlp.design_model(sol.gear, sol.engaged)(sol.decision, Design.from_mapping(design).as_vector())
    ref = _integer_values(nlp, sol, sol.decision)
    assert float(f) == pytest.approx(sol.total_cost, rel=1e-12)
    np.testing.assert_allclose(np.r_[float(f), np.asarray(g).ravel()], ref, rtol=1e-12, atol=1e-12)


def test_joint_problem_is_the_design_model_with_pm_speed_rows(envelope_posed):
    """The co-design's joint problem (assembled per interval, the design as shared unit-cube columns) at the
    problem's design: the design model's objective and rows (so the integer problem's), and after each
    interval's rows the PM's speed below its limit, (w_pm - w_max) / 100 rad/s, bounded where the PM is engaged."""
    from hhv_nlp.models import pump_motor as pm

    _, _, design, nlp, sol = envelope_posed
    d = Design.from_mapping(design).as_vector()
    lower, upper = 0.5 * d, 1.5 * d
    problem, _, lbg, ubg, rows = nlp.joint_problem(sol.gear, sol.engaged, lower, upper, sol.x)
    x = np.r_[np.asarray(sol.decision).ravel(), np.full(len(d), 0.5)]  # u = 0.5: the problem's design
    f = float(problem.derivatives["grad_f"](x, nlp.soc_final)[0])
    g = np.asarray(problem.derivatives["jac_g"](x, nlp.soc_final)[0]).ravel()
    f_ref, g_ref = nlp.design_model(sol.gear, sol.engaged)(sol.decision, d)
    nc = problem.n_constraints
    G = g.reshape(-1, nc)
    assert f == pytest.approx(float(f_ref), rel=1e-12)
    np.testing.assert_allclose(G[:, :-1].ravel(), np.asarray(g_ref).ravel(), rtol=1e-12, atol=1e-12)
    w_max = pm.max_speed(nlp.truck.pm, nlp.truck.pm_displacement_m3)
    engaged = (sol.engaged > 0.5) & (nlp.ratio > 0)
    np.testing.assert_allclose(G[engaged, -1], (nlp.w_pm[engaged] - w_max) / 100.0, rtol=1e-12, atol=1e-12)
    assert np.all(G[engaged, -1] <= 1e-9)  # the benchmark's solution keeps the PM below its limit
    assert np.all(ubg[rows["speed"]] == 0.0) and np.isinf(ubg.reshape(-1, nc)[~engaged, -1]).all()


@pytest.mark.slow  # two NLP builds per design variable
@pytest.mark.parametrize("name", DESIGN_NAMES)
def test_envelope_design_gradient_matches_central_differences(envelope_posed, name):
    vehicle, cycle, design, nlp, sol = envelope_posed

    def values_at(dd):
        moved = EnvelopeNLP(build_truck(copy.deepcopy(vehicle), dd), cycle, "adiabatic", 0.3, 0.3,
                            benchmark_options("envelope"))
        return _integer_values(moved, sol, sol.decision)

    exact, fd = _derivative_pair(nlp.design_model(sol.gear, sol.engaged), sol.decision, design, name, values_at)
    assert np.linalg.norm(exact - fd) <= 1e-4 * np.linalg.norm(fd)
    assert abs(exact[0] - fd[0]) <= 1e-4 * abs(fd[0]) + 1e-9  # the fuel itself, on its own


def test_fuel_envelope_follows_the_engine_scale(envelope_posed):
    """The relaxation's fuel hull as a function of the engine scale: at the built scale the stored rows; its
    derivative with respect to s against central differences of the hull rebuilt at s +- h (same rows)."""
    vehicle, cycle, design, nlp, _ = envelope_posed
    n = benchmark_options("envelope").envelope_torque_points
    hull = fuel_hull(nlp, n)
    s = ca.SX.sym("s")
    a, b = hull.rows_at(nlp.truck.engine, s)
    rows = ca.Function("rows", [s], [ca.vec(ca.horzcat(a, b).T)])
    drows = ca.Function("drows", [s], [ca.jacobian(rows(s), s)])
    s0 = design["engine_scale"]
    # stored rows from the numeric spline, these from CasADi's: the same spline, round-off divided by torque steps
    np.testing.assert_allclose(np.asarray(rows(s0)).ravel(), np.c_[hull.a, hull.b].ravel(), rtol=1e-9, atol=1e-9)
    h = REL_STEP * s0
    moved = []
    for sign in (1.0, -1.0):
        other = EnvelopeNLP(build_truck(copy.deepcopy(vehicle), dict(design, engine_scale=s0 + sign * h)), cycle,
                            "adiabatic", 0.3, 0.3, benchmark_options("envelope"))
        hm = fuel_hull(other, n)
        np.testing.assert_array_equal(hm.rows_k, hull.rows_k)
        moved.append(np.c_[hm.a, hm.b].ravel())
    fd = (moved[0] - moved[1]) / (2 * h)
    exact = np.asarray(drows(s0)).ravel()
    assert np.linalg.norm(fd) > 1.0  # the fuel moves with the engine scale
    assert np.linalg.norm(exact - fd) <= 1e-4 * np.linalg.norm(fd)
