"""The co-design: the smallest engine scale of each Table 2 requirement against a bisection on (and a re-solve
of) its own NLP, and the co-design loop on a short cycle against the benchmark at its start and the DP at its
optimum."""

import re
from dataclasses import replace

import numpy as np
import pytest

from hhv_nlp.cycles import MPH, two_launches_cycle
from hhv_nlp.models.design import DESIGN_NAMES
from hhv_nlp.ocp.engine_sizing import smallest_scale_acceleration, smallest_scale_gradeability
from hhv_nlp.ocp.performance import acceleration_nlp, full_throttle_simulation, gradeability_nlp


def _time(truck, s):
    t = replace(truck, engine_scale=s)
    sim = full_throttle_simulation(t, 45 * MPH, 0.0, "adiabatic", 0.6, False)
    return acceleration_nlp(t, 45 * MPH, 0.0, "adiabatic", 0.6, False, sim)["time_s"]


@pytest.mark.slow  # three acceleration NLPs
def test_smallest_scale_for_the_acceleration_is_the_root_of_the_acceleration_nlp(hybrid_truck):
    """The scale the NLP finds is a bisection's last bracket: the acceleration NLP misses 24 s just below it and
    meets it just above (5e-4 either side). Its multiplier, d s_min / d limit, against the same two re-solves:
    the inverse of their slope d t / d s."""
    r = smallest_scale_acceleration(hybrid_truck, 45 * MPH, 24.0, 0.6, (0.9, 1.1))
    s, h = r["engine_scale"], 5e-4
    below, above = _time(hybrid_truck, s - h), _time(hybrid_truck, s + h)
    assert below > 24.0 > above
    assert r["time_s"] == pytest.approx(24.0, abs=1e-4)
    assert r["d_scale_d_limit"] == pytest.approx(2 * h / (above - below), rel=0.1)


@pytest.mark.parametrize("grade, v_min", [(2.0, 55.0), (3.0, 45.0)])
def test_smallest_scale_on_a_grade_holds_the_speed_just_so(hybrid_truck, grade, v_min):
    rad = float(np.arctan(grade / 100.0))
    r = smallest_scale_gradeability(hybrid_truck, rad, v_min * MPH, (0.5, 1.1))
    s = r["engine_scale"]
    at = gradeability_nlp(replace(hybrid_truck, engine_scale=s), rad)["speed_mps"] / MPH
    below = gradeability_nlp(replace(hybrid_truck, engine_scale=0.99 * s), rad)["speed_mps"] / MPH
    assert at == pytest.approx(v_min, abs=0.01)
    assert below < v_min - 0.1


def test_poll_moves_each_free_variable_within_its_bounds():
    from hhv_nlp.ocp.codesign import perturbed_designs

    d = {"engine_scale": 0.941, "pm_displacement_l": 0.3, "pm_gear_ratio": 1.52, "acc_fluid_volume_l": 112.5,
         "acc_gas_volume_min_l": 80.0, "acc_gas_mass_kg": 20.0}
    lo = np.array([0.941, 0.125, 1.5, 10.0, 62.0, 10.5])
    hi = np.array([1.1, 0.5, 3.0, 112.5, 112.5, 31.5])
    lo[DESIGN_NAMES.index("acc_gas_mass_kg")] = hi[DESIGN_NAMES.index("acc_gas_mass_kg")] = 20.0  # held
    moves = {(n, round(p, 6)): m for n, p, m in perturbed_designs(d, lo, hi, 2.0)}
    # s and V_f on a bound move inwards only; g's downward move is cut short by its bound (1.52 -> 1.5);
    # the held gas mass does not move
    assert set(moves) == {("engine_scale", 2.0), ("pm_displacement_l", -2.0), ("pm_displacement_l", 2.0),
                          ("pm_gear_ratio", round(100 * (1.5 - 1.52) / 1.52, 6)), ("pm_gear_ratio", 2.0),
                          ("acc_fluid_volume_l", -2.0), ("acc_gas_volume_min_l", -2.0),
                          ("acc_gas_volume_min_l", 2.0)}
    for (n, _), m in moves.items():
        assert all(m[k] == d[k] for k in DESIGN_NAMES if k != n)  # one variable at a time


def test_the_loops_evaluator_solves_each_design_once():
    from hhv_nlp.ocp.codesign import remembered

    solved = []

    def evaluate(designs, starts):
        solved.extend(designs)
        return [(sum(d.values()), "Solve_Succeeded", None) for d in designs]

    a = {n: 1.0 for n in DESIGN_NAMES}
    b = dict(a, acc_gas_mass_kg=2.0)
    once = remembered(evaluate)
    ok = "Solve_Succeeded"
    assert once([a, b, a]) == [(6.0, ok, None), (7.0, ok, None), (6.0, ok, None)]
    assert once([b, dict(b, pm_gear_ratio=3.0)])[1][0] == 9.0
    assert solved == [a, b, dict(b, pm_gear_ratio=3.0)]  # each design once, in order


def test_a_poll_solves_its_moves_from_the_best_integers_and_its_own_design_from_scratch():
    """The moves start from the best solution's integers; the poll's own design is solved from scratch beside them
    where asked, and its saving alone makes the poll improve."""
    from hhv_nlp.ocp.codesign import poll

    calls = []

    def evaluate(designs, starts):
        calls.extend(zip(designs, starts, strict=True))
        return [(100.0 if st is None else 101.8 + 0.01 * k, "Solve_Succeeded", f"solution {k}")
                for k, st in enumerate(starts)]

    d = {n: 1.0 for n in DESIGN_NAMES}
    lo, hi = np.zeros(len(DESIGN_NAMES)), np.full(len(DESIGN_NAMES), 2.0)
    known = (np.zeros(3, int), np.zeros(3), np.ones(7))
    p, moves, centre = poll(evaluate, d, 102.0, lo, hi, 2.0, 0.5, lambda m: None, known, centre=True)
    assert [st is known for _, st in calls] == [True] * 12 + [False]
    assert calls[-1] == (d, None)
    assert p.improved and p.from_known_integers and p.centre_cost_g == 100.0 and centre == "solution 12"
    assert moves == [f"solution {k}" for k in range(12)]
    calls.clear()
    p, _, centre = poll(evaluate, d, 102.0, lo, hi, 2.0, 0.5, lambda m: None, known)
    assert len(calls) == 12 and not p.improved and centre is None and p.centre_cost_g is None  # moves save 0.2 g


def test_the_benchmark_from_known_integers_is_the_integer_problem_at_the_new_design(launch_setting, fmtv_vehicle):
    """The benchmark's integer solve from known integers (EnvelopeNLP.solve_from, no clutch search) at the gas
    mass moved 2 % from the Table 3 design, from the Table 3 solution, against the joint NLP at those integers
    with the design held at the moved one (the same problem posed with the design as an input of the interval
    models) within 2 % of the design's effect (the joint NLP's isentrope of another design is first order in the
    design: the integer solve's optimum violates its rows by 2e-4); at its own design from its own solution it
    returns that solution's cost, and its clutch search never costs more."""
    from hhv_nlp.ocp.codesign import env_design_vector, joint_nlp, known_integers

    d0 = dict(fmtv_vehicle["design"])
    env0 = launch_setting.build(d0)
    sol0 = env0.solve()
    own = env0.solve_from(*known_integers(sol0), passes=0)
    assert own.total_cost == pytest.approx(sol0.total_cost, rel=1e-7)
    assert np.isnan(own.relaxed_cost)  # the relaxed solve is skipped
    d1 = dict(d0, acc_gas_mass_kg=1.02 * d0["acc_gas_mass_kg"])
    env1 = launch_setting.build(d1)
    held = env1.solve_from(*known_integers(sol0), passes=0)
    v1 = env_design_vector(env1)
    joint = joint_nlp(env0, sol0, v1, v1)
    assert joint.design == pytest.approx(d1)
    effect = abs(held.total_cost - sol0.total_cost)
    assert effect > 0.1  # the design matters
    assert abs(held.total_cost - joint.cost_g) <= 0.02 * effect
    assert env1.solve_from(*known_integers(sol0), passes=4).total_cost <= held.total_cost + 1e-6


def test_starts_are_the_start_then_a_latin_hypercube_over_the_free_variables():
    from hhv_nlp.ocp.codesign_study import start_designs

    d0 = {n: 1.0 for n in DESIGN_NAMES}
    lo, hi = np.zeros(6), np.full(6, 2.0)
    lo[0] = hi[0] = 1.0  # held
    starts = start_designs(d0, 5, lo, hi, 50, 3)
    assert starts[0] == d0 and len(starts) == 5
    x = np.array([[s[n] for n in DESIGN_NAMES] for s in starts[1:]])
    assert np.all(x[:, 0] == 1.0)
    for j in range(1, 6):  # one point in each quarter of every free variable's range
        assert sorted(np.floor(x[:, j] / 0.5).astype(int)) == [0, 1, 2, 3]


@pytest.fixture(scope="module")
def launch_setting(fmtv_vehicle):
    """The two-launch cycle, adiabatic, SOC 0.3 -> 0.3 (the cycle says nothing of performance, so the engine scale
    is held where the tests free the others)."""
    from hhv_nlp.ocp.codesign_study import CoDesignSetting

    return CoDesignSetting(fmtv_vehicle, two_launches_cycle(), "adiabatic", 0.3, 0.3)


@pytest.mark.slow  # nine joint NLPs on the two-launch cycle
def test_bound_multipliers_are_the_slopes_of_the_re_solved_optimum(launch_setting, fmtv_vehicle):
    """Each active design bound's multiplier of the joint NLP against the central difference of its optimal cost
    with that bound moved by 0.25 % of the variable's range either way (the joint NLP re-solved from its optimum,
    so that it stays on the same local optimum), within 10 %. (At 1 % the fluid volume's difference is 13 % off:
    its ±1 % re-solves have another set of active bounds.)"""
    from hhv_nlp.models.design import DESIGN_BOUNDS
    from hhv_nlp.ocp.codesign import joint_nlp

    d0 = dict(fmtv_vehicle["design"])
    env = launch_setting.build(d0)
    sol = env.solve()
    lo = np.array([DESIGN_BOUNDS[n][0] for n in DESIGN_NAMES])
    hi = np.array([DESIGN_BOUNDS[n][1] for n in DESIGN_NAMES])
    i_s = DESIGN_NAMES.index("engine_scale")
    lo[i_s] = hi[i_s] = d0["engine_scale"]
    j = joint_nlp(env, sol, lo, hi, trust=1.0)
    active = []
    for k, n in enumerate(DESIGN_NAMES):
        for side, b in (("lower", lo), ("upper", hi)):
            if lo[k] < hi[k] and abs(j.design[n] - b[k]) <= 1e-6 * max(1.0, b[k]):
                active.append((k, n, side))
    assert len(active) >= 3  # the two-launch optimum sits on several bounds
    for k, n, side in active:
        h = 0.0025 * (hi[k] - lo[k])
        cost = []
        for sign in (-1.0, 1.0):
            lo2, hi2 = lo.copy(), hi.copy()
            (lo2 if side == "lower" else hi2)[k] += sign * h
            cost.append(joint_nlp(env, sol, lo2, hi2, trust=1.0, start=j).cost_g)
        slope = (cost[1] - cost[0]) / (2 * h)
        assert abs(slope) > 1e-3, n  # a bound that matters
        assert j.bound_multipliers[n] == pytest.approx(slope, rel=0.1), n


@pytest.mark.slow  # three joint NLPs on the two-launch cycle
def test_pressure_limit_multiplier_is_the_slope_of_the_re_solved_optimum(launch_setting, fmtv_vehicle):
    """The accumulator held at the Table 3 design and the limit lowered to 150 bar, where it binds: the worth of
    the pressure limit (the pressure rows' multipliers of the joint NLP) against the forward differences of the
    joint NLP re-solved from its optimum with the limit raised by 0.25 and 0.5 bar, within 10 %. (Lowered, the
    limit cuts off the held integers' trajectories, so only the raised side is a re-solve of the same optimum.)"""
    from hhv_nlp.models.design import DESIGN_BOUNDS
    from hhv_nlp.ocp.codesign import joint_nlp

    d0 = dict(fmtv_vehicle["design"])
    lo = np.array([DESIGN_BOUNDS[n][0] for n in DESIGN_NAMES])
    hi = np.array([DESIGN_BOUNDS[n][1] for n in DESIGN_NAMES])
    for n in ("engine_scale", "acc_fluid_volume_l", "acc_gas_volume_min_l", "acc_gas_mass_kg"):
        lo[DESIGN_NAMES.index(n)] = hi[DESIGN_NAMES.index(n)] = d0[n]
    setting = launch_setting.with_pressure_limit(150.0)
    env = setting.build(d0)
    sol = env.solve()
    j = joint_nlp(env, sol, lo, hi)
    assert j.pressure_g_per_bar < -0.1  # it binds
    for h in (0.25, 0.5):
        raised = joint_nlp(launch_setting.with_pressure_limit(150.0 + h).build(d0), sol, lo, hi, start=j)
        assert j.pressure_g_per_bar == pytest.approx((raised.cost_g - j.cost_g) / h, rel=0.1)


@pytest.mark.slow  # one co-design loop and a 6-point grid of benchmark NLPs on the two-launch cycle
def test_codesign_finds_the_grid_search_optimum_of_one_variable(launch_setting, fmtv_vehicle):
    """The gas mass free, the others held at the Table 3 design: the loop from the Table 3 design ends at the best
    point of a grid of benchmark solves over the Table 1 range (within the grid's resolution), converged (its
    last poll at ±2 % saves nothing), and the DP at its design agrees to the short cycle's 1 % (benchmark.md).
    benchmarks/codesign_grid.py runs the same for the other variables (docs/codesign.md)."""
    from hhv_nlp.dp import DPOptions, solve_dp
    from hhv_nlp.models.design import DESIGN_BOUNDS
    from hhv_nlp.ocp.codesign import codesign

    name = "acc_gas_mass_kg"
    d0 = dict(fmtv_vehicle["design"])
    i = DESIGN_NAMES.index(name)
    lo = np.array([d0[n] for n in DESIGN_NAMES])
    hi = lo.copy()
    lo[i], hi[i] = DESIGN_BOUNDS[name][0], DESIGN_BOUNDS[name][1]
    r = codesign(launch_setting.build, d0, lo, hi)
    grid = np.linspace(lo[i], hi[i], 6)
    costs = [launch_setting.build(dict(d0, **{name: float(v)})).solve().total_cost for v in grid]
    k = int(np.argmin(costs))
    assert r.converged
    assert r.passes[0].benchmark_cost_g - r.solution.total_cost > 1.0  # it moved
    assert abs(r.design[name] - grid[k]) <= grid[1] - grid[0]
    assert r.solution.total_cost <= costs[k] * (1 + 1e-3)
    dp = solve_dp(launch_setting.truck(r.design), launch_setting.cycle, "adiabatic", 0.3, 0.3,
                  DPOptions(soc_points=401, stroke_points=41))
    assert r.solution.total_cost == pytest.approx(dp.total_cost, rel=0.01)


@pytest.mark.parametrize("key, value, expected", [
    ("starts", "0", "key 'solver.starts'"),
    ("tradeoff_p_max_bar", "[0.5]", "key 'solver.tradeoff_p_max_bar[0]': expected a number >= 1"),
    ("perturbation_percent", "0", "key 'solver.perturbation_percent'"),
    ("start", "{pm_displacement_l: 0.9}", "key 'solver.start.pm_displacement_l': expected a number in the design "
                                          "space [0.125, 0.5]"),
])
def test_bad_codesign_options_are_refused_with_the_key(tmp_path, key, value, expected):
    from hhv_nlp.problem import load_problem
    from hhv_nlp.schema import ProblemError

    p = tmp_path / "p.yaml"
    p.write_text(f"name: p\ntask: codesign\npowertrain: hybrid\ncycle: fmtv\nmodel: {{accumulator: adiabatic}}\n"
                 f"solver:\n  {key}: {value}\n")
    with pytest.raises(ProblemError, match=re.escape(expected)):
        load_problem(p)
