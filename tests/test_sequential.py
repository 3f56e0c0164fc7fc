"""The sequential design method's parts (hhv_nlp/sequential): the maximin hypercube, the design space, the
evaluation of one design against the performance tasks, the choice of starts, and SLSQP against a grid search."""

import numpy as np
import pytest

from hhv_nlp.models.design import DESIGN_NAMES
from hhv_nlp.sequential.evaluation import DesignEvaluator, DesignSpace, PerformanceTable, Table2
from hhv_nlp.sequential.hypercube import maximin_hypercube, min_distance
from hhv_nlp.sequential.multistart import best_feasible, evaluate_points, objective_mpg, sqp_run


def test_hypercube_has_one_point_per_interval_of_every_variable_and_the_largest_minimum_distance():
    pts, info = maximin_hypercube(12, 6, 30, seed=3)
    assert pts.shape == (12, 6) and np.all((pts >= 0) & (pts <= 1))
    for j in range(6):  # a Latin hypercube: each of the 12 equal intervals of each variable holds one point
        assert sorted(np.floor(pts[:, j] * 12).astype(int).tolist()) == list(range(12))
    assert info["min_distance"] == pytest.approx(min_distance(pts))
    assert info["min_distance"] == max(info["candidate_min_distances"])
    assert len(info["candidate_min_distances"]) == 30
    again, _ = maximin_hypercube(12, 6, 30, seed=3)
    np.testing.assert_array_equal(pts, again)  # the seed repeats the choice


def test_design_space_maps_the_unit_cube_onto_its_bounds_and_back():
    space = DesignSpace()
    lo, hi = space.design(np.zeros(6)), space.design(np.ones(6))
    assert lo["engine_scale"] == 0.9 and hi["engine_scale"] == 1.1 and hi["acc_gas_mass_kg"] == 31.5
    u = np.linspace(0.1, 0.9, 6)
    np.testing.assert_allclose(space.unit(space.design(u)), u, rtol=1e-12)
    held = DesignSpace(lower=(0.94,) + space.lower[1:], upper=(0.94,) + space.upper[1:])
    assert held.free.tolist() == [False] + [True] * 5 and held.unit(held.design(u))[0] == 0.0


def test_performance_table_passes_through_its_scales_and_keeps_monotone_data_monotone():
    """PCHIP through the tabulated scales: exact at them, a straight line reproduced, monotone data kept monotone
    between them, clipped to the table's range."""
    scales = tuple(np.linspace(0.9, 1.1, 5))
    t = tuple(30.0 - 10.0 * s for s in scales)  # a straight line
    v = tuple((50.0 + 40.0 * (s - 0.9) ** 0.5, 40.0 + 100.0 * (s - 0.9) ** 2) for s in scales)
    table = PerformanceTable(scales, t, v)
    for s, ti, vi in zip(scales, t, v, strict=True):
        got = table(s)
        assert got["time_s"] == pytest.approx(ti, rel=1e-12) and got["grade_speeds_mph"] == pytest.approx(vi)
    fine = np.linspace(0.9, 1.1, 201)
    assert all(table(s)["time_s"] == pytest.approx(30.0 - 10.0 * s, rel=1e-12) for s in fine)
    speeds = np.array([table(s)["grade_speeds_mph"] for s in fine])
    assert np.all(np.diff(speeds, axis=0) >= -1e-12)
    assert table(1.5)["time_s"] == pytest.approx(t[-1])


def test_margins_back_off_by_the_tables_measured_error(fmtv_vehicle):
    """With a table, the margins the study optimises are the limits' less its measured interpolation error (so a
    design on the interpolated limit meets the NLPs' one); without back-off (the re-check), the plain margins."""
    from hhv_nlp.cycles import load_cycle

    ev = DesignEvaluator(fmtv_vehicle, load_cycle("fmtv").window(0.0, 50.0), "adiabatic", 0.5, "baseline_rules",
                         Table2())
    perf = {"time_s": 23.9, "grade_speeds_mph": [58.0, 50.0]}
    plain = ev.performance_margins(perf)
    assert plain == pytest.approx({"acceleration": 0.1, "grade_2": 3.0, "grade_3": 5.0})
    assert ev.performance_margins(perf, backoff=True) == plain  # no table: nothing to back off
    ev.table = PerformanceTable((0.9, 1.1), (25.0, 20.0), ((58.0, 54.0), (59.0, 58.0)),
                                {"time_s": 0.02, "grade_speeds_mph": 0.5})
    assert ev.performance_margins(perf, backoff=True) == pytest.approx(
        {"acceleration": 0.08, "grade_2": 2.5, "grade_3": 4.5})


def _fails(status: str):
    from hhv_nlp.ocp.ipopt import SolverFailure

    raise SolverFailure("acceleration NLP", status, 12)


def test_a_solver_failure_in_a_worker_reaches_the_parent_with_its_status():
    """The process pool pickles a worker's exception: a SolverFailure arrives whole (status, iterations, message),
    so the study stops with IPOPT's status instead of a broken pool."""
    from concurrent.futures import ProcessPoolExecutor

    from hhv_nlp.ocp.ipopt import SolverFailure
    from hhv_nlp.sequential.parallel import run_all

    with ProcessPoolExecutor(max_workers=1) as pool, pytest.raises(SolverFailure) as err:
        run_all(_fails, [("Maximum_Iterations_Exceeded",)], pool, lambda *a: None)
    assert err.value.status == "Maximum_Iterations_Exceeded" and err.value.iterations == 12
    assert "after 12 iterations" in str(err.value)


def test_best_feasible_takes_the_highest_feasible_objectives():
    e = [{"feasible": f, "charge_neutral_mpg": m} for f, m in
         [(True, 7.0), (False, 9.0), (True, 7.4), (True, float("nan")), (True, 7.2)]]
    assert best_feasible(e, 2) == [2, 4]
    assert objective_mpg(e[3]) == 0.0


@pytest.fixture(scope="module")
def evaluator(fmtv_vehicle):
    from hhv_nlp.cycles import load_cycle

    c = load_cycle("fmtv").window(0.0, 200.0)
    return DesignEvaluator(fmtv_vehicle, c, "adiabatic", 0.5, "baseline_rules", Table2())


@pytest.mark.slow
def test_evaluation_is_the_performance_tasks_and_the_rules_simulation(evaluator, fmtv_vehicle):
    """The constraint margins are the acceleration and gradeability NLPs' figures at the design's engine scale
    (docs/performance.md: 24.03 s and 58.27 / 55.14 mph at s = 0.94) against Table 2, the fuel economy the rules'
    simulation's; a design whose precharge is above p_max is infeasible without a simulation."""
    from hhv_nlp.models.powertrain import build_truck
    from hhv_nlp.simulate import simulate_hybrid

    d = dict(fmtv_vehicle["design"])
    e = evaluator(d)
    assert e["time_0_target_s"] == pytest.approx(24.03, abs=0.01)
    assert e["grade_speeds_mph"] == pytest.approx([58.27, 55.14], abs=0.01)
    assert e["margins"]["acceleration"] == pytest.approx(24.0 - e["time_0_target_s"])
    assert e["margins"]["grade_2"] == pytest.approx(e["grade_speeds_mph"][0] - 55.0)
    assert not e["feasible"]  # 24.03 s > 24 s: s = 0.94 is just short of the limit on this model
    sim = simulate_hybrid(build_truck(fmtv_vehicle, d), evaluator.cycle, "adiabatic", 0.5).summary
    assert e["charge_neutral_mpg"] == pytest.approx(sim["charge_neutral_fuel_economy_mpg"], rel=1e-12)
    dense = dict(d, engine_scale=1.0, acc_gas_volume_min_l=62.0, acc_fluid_volume_l=10.0, acc_gas_mass_kg=31.5)
    e = evaluator(dense)
    assert e["precharge_bar"] > evaluator.p_max_bar and e["margins"]["precharge"] < 0
    assert not e["feasible"] and np.isnan(e["charge_neutral_mpg"])
    assert e["margins"]["acceleration"] > 0  # s = 1 meets the 24 s


@pytest.mark.slow
def test_sqp_finds_the_grid_searchs_best_displacement(evaluator, fmtv_vehicle):
    """One free variable (the PM displacement, the others held at the vehicle file's design with s = 1, which
    meets Table 2): SLSQP from the lower bound ends at least as high as the best of an 11-point grid, less the
    grid's own resolution of the optimum."""
    d = dict(fmtv_vehicle["design"], engine_scale=1.0)
    lower = tuple(d[n] for n in DESIGN_NAMES)
    i = DESIGN_NAMES.index("pm_displacement_l")
    space = DesignSpace(lower=lower[:i] + (0.15,) + lower[i + 1:], upper=lower[:i] + (0.5,) + lower[i + 1:])
    grid = [space.design(np.where(space.free, u, 0.0)) for u in np.linspace(0.0, 1.0, 11)]
    points = evaluate_points(evaluator, grid, None)
    assert all(p["feasible"] for p in points)
    best = max(points, key=objective_mpg)
    run = sqp_run(evaluator, space, grid[0], max_iter=30)
    assert run["feasible"]
    assert run["fuel_economy_mpg"] >= objective_mpg(best) - 0.002
    assert run["fuel_economy_mpg"] > run["start_mpg"]


@pytest.mark.slow
def test_cli_design_study_writes_the_hypercube_the_runs_and_their_figures(solve_cli):
    """``task: sequential_design`` end to end on a 200 s window with the engine scale held at 1 (one performance
    evaluation): every hypercube point in hypercube.csv, the SQP run from the best feasible one at least as good,
    the figures written."""
    import pandas as pd

    summary, out = solve_cli("""
name: tiny_study
task: sequential_design
powertrain: hybrid
controller: baseline_rules
cycle: fmtv
cycle_window_s: [0, 200]
model: {accumulator: adiabatic}
soc: {initial: 0.5}
solver:
  design_space: {engine_scale: [1.0, 1.0]}
  hypercube_points: 6
  hypercube_candidates: 10
  starts: 1
  sqp_max_iter: 3
  workers: 1
""")
    cube = pd.read_csv(out / "hypercube.csv")
    assert len(cube) == 6 and (cube["engine_scale"] == 1.0).all()
    assert summary["hypercube"]["feasible"] == int(cube["feasible"].sum()) > 0
    run = summary["runs"][0]
    assert run["feasible"] and run["fuel_economy_mpg"] >= cube.loc[cube["feasible"], "charge_neutral_mpg"].max()
    assert summary["design"] == run["optimum"]
    assert (out / "feasibility.png").is_file() and (out / "convergence.png").is_file()
    # the engine scale held: no interpolation, and the re-check by the NLPs is the evaluation's own
    assert summary["table2_interpolation"] is None
    assert summary["table2_recheck"]["margins"]["acceleration"] == pytest.approx(run["margins"]["acceleration"])


def test_design_space_errors_name_the_key(tmp_path, capsys):
    from hhv_nlp.cli import main

    prob = tmp_path / "p.yaml"
    prob.write_text("name: s\ntask: sequential_design\npowertrain: hybrid\ncontroller: baseline_rules\n"
                    "solver:\n  design_space: {pm_gear_ratio: [3.0, 2.0]}\n")
    assert main(["validate", str(prob)]) == 2
    assert "solver.design_space.pm_gear_ratio" in capsys.readouterr().err
    prob.write_text("name: s\ntask: sequential_design\npowertrain: hybrid\ncontroller: baseline_rules\n"
                    "solver:\n  design_space: {gear_ratio: [2.0, 3.0]}\n")
    assert main(["validate", str(prob)]) == 2
    assert "solver.design_space.gear_ratio" in capsys.readouterr().err
