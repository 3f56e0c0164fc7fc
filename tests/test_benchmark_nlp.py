"""The direct-collocation benchmark NLP: against the DP, relaxed bound, transcription order, infeasible demands."""


import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from solution_checks import assert_integer_solution

from hhv_nlp.cli import main
from hhv_nlp.cycles import Cycle
from hhv_nlp.dp import DPOptions, dp_results, solve_dp
from hhv_nlp.models import accumulator as acc
from hhv_nlp.ocp.clutch_search import MIN_SAVING_G, saves, trust_move
from hhv_nlp.ocp.collocation import BenchmarkNLP
from hhv_nlp.ocp.collocation_transcription import I_XM, I_XP
from hhv_nlp.ocp.ipopt import FEASIBLE_AT_LIMIT, SUCCESS, SolverFailure, constraint_violation, nlpsol_ipopt
from hhv_nlp.ocp.pm_options import BenchmarkOptions, read_warm_start
from hhv_nlp.ocp.pm_problem import KNM
from hhv_nlp.ocp.power_management import benchmark_results, solve_benchmark
from hhv_nlp.ocp.transcription import interval_defect
from hhv_nlp.ocp.window_search import window_reallocation


@pytest.fixture(scope="module")
def truck(no_neutral_truck):
    return no_neutral_truck  # the model these tests' measured figures were taken on (no neutral while moving)


@pytest.fixture(scope="module")
def solved(truck, launch_cycle):
    c = launch_cycle
    nlp = solve_benchmark(truck, c, "adiabatic", 0.3, 0.3, BenchmarkOptions())
    dp = solve_dp(truck, c, "adiabatic", 0.3, 0.3, DPOptions(soc_points=801))
    return c, nlp, dp


@pytest.mark.slow
def test_relaxed_bound_is_below_the_integer_result(solved):
    c, nlp, _ = solved
    assert_integer_solution(c, nlp, 0.3)


@pytest.mark.slow
def test_nlp_and_dp_agree_on_a_short_cycle(solved):
    """Same model and step rule. Measured: NLP 0.79 % above the 801-point DP, the clutch in the same state in 58 of
    the 70 moving intervals and, where it is, the same gear in 52 of them. The gap is the clutch pattern and the
    PM torque: in the second launch both assist in some of the seconds before 11 m/s, not the same ones, and with
    another torque; two of the six gear differences are braking seconds where the engine's share differs by a few
    N m around zero and the gears' zero-load fuel by 0.01-0.02 g/s."""
    c, nlp, dp = solved
    gap = nlp.total_cost / dp.total_cost - 1.0
    assert -0.002 <= gap <= 0.01
    moving = c.v_mean > 1e-3
    same_clutch = moving & ((nlp.x != 0) == (dp.x != 0))
    assert same_clutch.sum() >= 0.7 * moving.sum()
    assert np.mean(nlp.gear[same_clutch] == dp.gear[same_clutch]) >= 0.85
    # both regenerate through the whole first stop (the accumulator has room; later the terminal SOC matters)
    first_stop = (c.accel < -0.5) & moving & (c.time_s[:-1] < 38)
    assert first_stop.sum() == 12
    assert np.all(nlp.x[first_stop] < 0) and np.all(dp.x[first_stop] < 0)


@pytest.mark.slow
@pytest.mark.parametrize("fuel_cut", [False, True])
def test_collocation_poses_neutral_while_moving(fmtv_vehicle, launch_cycle, fuel_cut):
    """With neutral while moving (the vehicle file's default) the collocation method launches on the PM alone in
    neutral, the engine idling, as the DP does; against the 801-point DP on the same model it keeps the tolerance
    of the test above (measured +0.76 %, without neutral +0.79 %), with fuel cut on overrun as well (+0.55 %)."""
    import copy

    from hhv_nlp.models.engine_path import neutral_point
    from hhv_nlp.models.powertrain import build_truck

    v = copy.deepcopy(fmtv_vehicle)
    v["engine"]["fuel_cut_overrun"] = fuel_cut
    c, truck = launch_cycle, build_truck(v, v["design"])
    assert truck.neutral_while_moving
    nlp = solve_benchmark(truck, c, "adiabatic", 0.3, 0.3, BenchmarkOptions())
    dp = solve_dp(truck, c, "adiabatic", 0.3, 0.3, DPOptions(soc_points=801))
    T_req = truck.driveline.propshaft_torque_demand(truck.wheel_force(c))
    assert_integer_solution(c, nlp, 0.3, T_req)
    moving = c.v_mean > 1e-3
    n = np.nonzero(moving & (nlp.gear == 0))[0]
    assert len(n) >= 0.5 * (moving & (dp.gear == 0)).sum() > 0
    np.testing.assert_allclose(nlp.fuel_g[n], float(neutral_point(truck)[2]) * c.dt[n], rtol=1e-9)
    assert -0.002 <= nlp.total_cost / dp.total_cost - 1.0 <= 0.01


@pytest.mark.slow
def test_nlp_model_reproduces_the_dp_trajectory(truck, solved):
    """The DP's controls, put into the NLP's interval model, satisfy its defects and give the DP's fuel."""
    c, _, dp = solved
    nlp = BenchmarkNLP(truck, c, "adiabatic", 0.3, 0.3)
    X = nlp.integer_point(np.array([dp.soc]), dp.x, dp.T_pm, dp.gear, (dp.x != 0).astype(float))
    assert np.array_equal(nlp.solution_gears(X), dp.gear) and np.array_equal(nlp.clutch_state(X), dp.x != 0)
    eq, ineq = nlp.residuals(X)
    assert np.max(np.abs(eq[0])) < 1e-7  # the DP's trapezoidal step is the NLP's defect
    assert np.max(np.abs(eq[1:])) < 1e-9  # torque balance and gear weights
    assert np.max(ineq) < 1e-6  # box losses, clutch, pressure and engine limits
    fuel = np.asarray(nlp.fuel_fun(X)).ravel()
    # the DP interpolates its per-stage fuel tables in PM torque: the only difference
    assert fuel.sum() == pytest.approx(dp.fuel_g.sum(), rel=2e-3)


@pytest.mark.slow
def test_thermal_fidelity_solves_and_heats_the_gas(truck, launch_cycle):
    c = launch_cycle
    sol = solve_benchmark(truck, c, "thermal", 0.3, 0.3, BenchmarkOptions(relaxed_only=True))
    assert sol.relaxed_cost <= sol.total_cost + 1e-9
    T_amb = truck.thermal.ambient_temperature_k
    charging = np.nonzero(np.diff(sol.soc) > 0.02)[0]
    assert len(charging) > 5
    assert np.max(sol.T_gas) > T_amb + 5.0  # compression heats the gas
    assert sol.T_gas[0] == pytest.approx(T_amb)


@pytest.mark.slow
def test_thermal_nlp_and_thermal_dp_agree_on_a_short_cycle(truck, launch_cycle, thermal_dp_on_launches):
    """The issue's thermal tolerance is 1 %; measured 0.4 % against the 401 x 41 DP (docs/benchmark.md)."""
    nlp = solve_benchmark(truck, launch_cycle, "thermal", 0.3, 0.3, BenchmarkOptions())
    dp = thermal_dp_on_launches
    assert abs(nlp.total_cost / dp.total_cost - 1.0) <= 0.01
    # both heat and cool the gas alike: the same extremes and a small RMS difference (an engagement one second
    # earlier or later moves the gas by up to 11 K at that instant)
    assert abs(nlp.T_gas.max() - dp.T_gas.max()) < 5.0 and abs(nlp.T_gas.min() - dp.T_gas.min()) < 5.0
    assert np.sqrt(np.mean((nlp.T_gas - dp.T_gas) ** 2)) < 5.0


@pytest.mark.slow
def test_warm_start_from_the_rules_is_only_a_starting_point(truck, launch_cycle):
    c = launch_cycle
    nlp = BenchmarkNLP(truck, c, "adiabatic", 0.3, 0.3, BenchmarkOptions(warm_start="rules"))
    guess = nlp.rules_guess()
    S, Z = nlp.split(guess)
    assert S[0, 0] == pytest.approx(0.3) and np.any(Z[I_XP] > 0)  # the rules' SOC and strokes
    sol = nlp.solve()
    assert sol.relaxed_cost <= sol.total_cost + 1e-9
    assert np.isfinite(sol.total_cost) and sol.soc[-1] == pytest.approx(0.3, abs=2e-3)


@pytest.mark.slow
def test_warm_start_from_a_dp_result_folder(truck, solved, tmp_path):
    """``warm_start`` naming a results folder: the DP's time series is the first guess (its SOC, strokes and
    gears), and the NLP optimises from there to a result as good as its own (it is only a start)."""
    c, _, dp = solved
    res = dp_results(truck, c, dp, "adiabatic", "dp", DPOptions(soc_points=801), 0.3)
    res.timeseries.to_csv(tmp_path / "timeseries.csv", index=False)
    nlp = BenchmarkNLP(truck, c, "adiabatic", 0.3, 0.3, BenchmarkOptions(warm_start=str(tmp_path)))
    S, Z = nlp.split(nlp.warm_start_guess())
    assert np.allclose(S[0, :-1], dp.soc[:-1], atol=1e-6)
    assert np.allclose(Z[I_XP] - Z[I_XM], np.where(nlp.ratio > 0, dp.x, 0.0), atol=1e-6)
    assert np.array_equal(nlp.solution_gears(nlp.warm_start_guess()), dp.gear)
    sol = nlp.solve()
    assert sol.relaxed_cost <= sol.total_cost + 1e-9
    assert abs(sol.total_cost / dp.total_cost - 1.0) <= 0.01
    # the DP's integer decisions fixed: the NLP's model finds that pattern's strokes at the DP's cost or below
    # (the DP's own strokes are feasible for it, to its fuel-table interpolation, 0.2 % at most)
    fixed = nlp.solve_with_integers(res.timeseries)
    assert np.array_equal(fixed.gear, dp.gear) and np.array_equal(fixed.engaged > 0.5, (dp.x != 0) & (nlp.ratio > 0))
    # measured +0.29 % on the packaged engine map: from the DP's feasible point IPOPT ends in a nearby local minimum
    # (the map's pooled band, docs/collocation.md); -0.28 % on the map without the pooling
    assert fixed.total_cost <= dp.total_cost * (1 + 4e-3)
    # what a folder must hold: the cycle's intervals, the columns the guess reads, a time series at all
    with pytest.raises(ValueError, match=f"{c.n_intervals} intervals, the problem's cycle has {c.n_intervals + 1}"):
        read_warm_start(tmp_path, c.n_intervals + 1, False)
    with pytest.raises(ValueError, match="no column 'gas_temperature_k'"):
        read_warm_start(_without(tmp_path, "gas_temperature_k"), c.n_intervals, True)
    with pytest.raises(ValueError, match="no results time series"):
        read_warm_start(tmp_path / "none", c.n_intervals, False)


@pytest.mark.slow
def test_search_from_an_earlier_result_goes_on_with_its_integers(truck, solved, tmp_path):
    """``search_from`` naming a results folder: the integer problem with that result's gears and clutch, then the
    clutch search from there. From the rounding's result (no search) the search lowers the cost or keeps it, the
    gears and clutch before any move are the folder's, and the relaxed bound is not reported (null)."""
    c, _, _ = solved
    rounded = BenchmarkNLP(truck, c, "adiabatic", 0.3, 0.3, BenchmarkOptions(clutch_search_passes=0)).solve()
    res = benchmark_results(truck, c, rounded, "adiabatic", "rounded", BenchmarkOptions(), 0.3)
    res.timeseries.to_csv(tmp_path / "timeseries.csv", index=False)
    same = BenchmarkNLP(truck, c, "adiabatic", 0.3, 0.3,
                        BenchmarkOptions(search_from=str(tmp_path), clutch_search_passes=0)).solve()
    assert np.array_equal(same.gear, rounded.gear) and np.array_equal(same.engaged, rounded.engaged)
    # grams: a re-solve of the same pattern from the folder's CSV (6 significant digits), a non-convex problem whose
    # start lands it in a neighbouring local optimum up to about 0.04 % away (docs/collocation.md)
    assert same.total_cost == pytest.approx(rounded.total_cost, rel=5e-4)
    went_on = BenchmarkNLP(truck, c, "adiabatic", 0.3, 0.3,
                           BenchmarkOptions(search_from=str(tmp_path), clutch_search_passes=6)).solve()
    assert went_on.total_cost <= same.total_cost + 1e-6
    summary = benchmark_results(truck, c, went_on, "adiabatic", "went_on", BenchmarkOptions(), 0.3).summary
    assert summary["relaxed_cost_g"] is None and summary["integrality_gap_percent"] is None


def _without(folder, column):
    """A copy of a results folder's time series without ``column`` (in a subfolder)."""
    import pandas as pd

    sub = folder / f"without_{column}"
    sub.mkdir()
    pd.read_csv(folder / "timeseries.csv").drop(columns=[column]).to_csv(sub / "timeseries.csv", index=False)
    return sub


def test_unreachable_final_soc_is_reported_with_ipopt_status(truck):
    c = Cycle("tiny", np.arange(7.0), np.array([0, 1, 2, 3, 2.5, 1, 0.0]), np.zeros(7), np.full(7, "secondary"))
    with pytest.raises(SolverFailure, match="IPOPT status (Infeasible_Problem_Detected|Restoration_Failed)"):
        solve_benchmark(truck, c, "isothermal", 0.0, 1.0, BenchmarkOptions(terminal="window", window=0.01))


@pytest.mark.parametrize("method, order", [("trapezoidal", 2), ("hermite_simpson", 4)])
def test_collocation_error_shrinks_with_the_order_of_the_rule(truck, method, order):
    """Thermal accumulator charged at a constant flow: the state after 20 s by the implicit rule against a tight
    reference; halving the step divides the error by about 2^order."""
    ad, th = truck.accumulator, truck.thermal
    q = -2.0e-3  # m^3/s into the accumulator

    def rhs(x):
        dv, dT = acc.rhs(ad, th, x[0], x[1], q)
        return ca.vertcat(dv, dT), 0.0

    x0 = np.array([float(acc.specific_volume_from_soc(ad, 0.2)), th.ambient_temperature_k])
    ref = solve_ivp(lambda t, x: np.array(acc.rhs(ad, th, x[0], x[1], q), dtype=float), (0, 20.0), x0,
                    rtol=1e-12, atol=1e-14).y[:, -1]
    errors = []
    for steps in (4, 8, 16):
        h = 20.0 / steps
        xa, xb = ca.SX.sym("xa", 2), ca.SX.sym("xb", 2)
        defect, _ = interval_defect(rhs, xa, xb, h, method)
        step = ca.rootfinder("step", "newton", ca.Function("r", [xb, xa], [defect]))
        x = ca.DM(x0)
        for _ in range(steps):
            x = step(x, x)
        errors.append(abs(float(x[1]) - ref[1]))  # temperature, K
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(ratios > 0.75 * 2**order), (errors, ratios)


@pytest.mark.slow
def test_cli_benchmark_writes_relaxed_and_integer_results(tmp_path, solve_cli):
    (tmp_path / "c.csv").write_text("time_s,speed_mps\n" + "".join(f"{t},{v}\n" for t, v in enumerate(
        [0, 0.8, 1.6, 2.4, 3.2, 4.0, 4.0, 3.0, 2.0, 1.0, 0.0])))
    s, _ = solve_cli("name: b\ntask: benchmark\npowertrain: hybrid\ncycle: c.csv\nmodel:\n  accumulator: adiabatic\n"
                     "soc:\n  initial: 0.4\n  final: 0.4\nsolver:\n  transcription: hermite_simpson\n")
    assert s["task"] == "benchmark" and s["solver"]["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert s["relaxed_cost_g"] <= s["integer_cost_g"] + 1e-9
    assert s["fuel_kg"] > 0 and s["options"]["transcription"] == "hermite_simpson"


def test_cli_benchmark_bad_option_exit_2(tmp_path, capsys):
    prob = tmp_path / "b.yaml"
    prob.write_text("name: b\ntask: benchmark\npowertrain: hybrid\nsolver:\n  transcription: radau\n")
    assert main(["solve", str(prob), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "solver.transcription" in err and "hermite_simpson" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_a_solve_at_its_iteration_limit_hands_on_only_a_feasible_iterate(truck, launch_cycle):
    """Continuation steps only prepare the rounding: at the iteration limit their last iterate is used if it meets
    the constraints to FEASIBLE_AT_LIMIT (and noted), never otherwise; without the flag a solve always raises.
    IPOPT's iterates are not monotone in feasibility, so a stand-in solver (the solver factory) ends at the limit
    at a chosen point: the relaxed solution (feasible) or the default guess (not)."""
    real = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3)
    lbx, ubx = real.bounds()
    relaxed, _, _ = real.solve_once(real.initial_guess(), lbx, ubx, "relaxed")
    feasible, infeasible = np.asarray(relaxed["x"]).ravel(), real.initial_guess()
    ends_at = {}

    class AtLimit:  # an IPOPT instance that stops at its limit at the point ends_at["x"]
        def __call__(self, **kw):
            x = ends_at["x"]
            return {"x": ca.DM(x), "g": ca.DM(real.constraint_values(x)), "f": ca.DM(0.0), "lam_g": ca.DM(0.0)}

        def stats(self):
            return {"return_status": "Maximum_Iterations_Exceeded", "iter_count": 7}

    def violation(x):
        return constraint_violation({"x": x, "g": real.constraint_values(x)}, lbx, ubx, real.lbg, real.ubg)

    assert violation(feasible) <= FEASIBLE_AT_LIMIT and violation(infeasible) > 1e-3
    trace = []
    nlp = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, solver_factory=lambda *_: AtLimit(),
                       on_solve=trace.append)
    for x, accepted in ((feasible, True), (infeasible, False)):
        ends_at["x"] = x
        with pytest.raises(SolverFailure, match="Maximum_Iterations_Exceeded after 7 iterations"):
            nlp.solve_once(x, lbx, ubx, "step")
        if accepted:
            sol, stats, _ = nlp.solve_once(x, lbx, ubx, "step", feasible_at_limit=True)
            assert np.array_equal(np.asarray(sol["x"]).ravel(), feasible)
            assert nlp.notes[-1].startswith("step: IPOPT Maximum_Iterations_Exceeded; its last iterate")
        else:
            with pytest.raises(SolverFailure, match="Maximum_Iterations_Exceeded"):
                nlp.solve_once(x, lbx, ubx, "step", feasible_at_limit=True)
    assert [(r.feasible_at_limit, r.used) for r in trace] == [(False, False), (True, True), (False, False),
                                                              (True, False)]


@pytest.mark.slow
def test_acceptable_stop_ends_with_ipopts_acceptable_status_near_the_optimum(truck, launch_cycle):
    opts = BenchmarkOptions(relaxed_only=True, acceptable_tol=1e-2, acceptable_obj_change_tol=1e-6)
    loose = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, opts).solve()
    tight = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, BenchmarkOptions(relaxed_only=True)).solve()
    assert loose.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert loose.iterations <= tight.iterations
    assert loose.relaxed_cost == pytest.approx(tight.relaxed_cost, abs=0.05)  # grams


@pytest.mark.slow
def test_defect_multipliers_are_the_costate(truck, launch_cycle):
    """The clutch search prices SOC with the defect multipliers lambda_k as -dV/ds (V: cost-to-go). From the KKT
    conditions, independently of the pricing code: after the last interval (truck stopped, unit declutched, so
    s_N = s_N-1) lambda = -dPhi/ds_N of the terminal penalty Phi = alpha (s_N - s_f)^2; over a stopped interval
    the costate does not change between two stopped intervals; and while moving, stored energy saves fuel
    (lambda > 0). Measured: lambda_N-1 = 102.254 g per unit SOC."""
    opts = BenchmarkOptions()
    nlp = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.7, opts)  # more than braking regenerates
    lbx, ubx = nlp.bounds()
    sol, _, _ = nlp.solve_once(nlp.initial_guess(), lbx, ubx, "relaxed")
    N = launch_cycle.n_intervals
    lam = np.asarray(sol["lam_g"]).ravel()[: nlp.n_eq * N].reshape(N, nlp.n_eq)[:, 0]
    S, _ = nlp.split(np.asarray(sol["x"]).ravel())
    dphi = 2 * KNM * opts.alpha_kg * (S[0, N] - 0.7)
    assert dphi < -1.0  # the penalty is active
    assert lam[-1] == pytest.approx(-dphi, rel=1e-5)
    still = launch_cycle.v_mean <= 1e-3
    pairs = np.nonzero(still[1:] & still[:-1])[0] + 1  # intervals k-1 and k stopped: lambda_k-1 = lambda_k
    assert len(pairs) >= 4
    assert np.allclose(lam[pairs - 1], lam[pairs], rtol=1e-5)
    assert np.all(lam[launch_cycle.v_mean > 1e-3] > 0)


@pytest.mark.slow
def test_clutch_search_never_raises_the_cost_and_prices_its_own_solution(truck, launch_cycle):
    """With its own strokes the integer solution's defects vanish, so the price of the current decision is the
    interval's fuel; the search keeps only re-solved improvements."""
    off = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, BenchmarkOptions(clutch_search_passes=0))
    without = off.solve()
    x = without.decision  # the best integer solution and its multipliers, as the search would price them
    H, strokes, _, soc_defect = off.clutch_prices(x, without.multipliers)
    engaged = off.clutch_state(x) > 0.5
    # H = fuel + lambda' defect, and the solution's own defect is the solve's residual (below 1e-7, asserted next)
    # times a costate under 100 g per unit SOC
    # (the price takes the best gear for the solution's PM torque: never more than the solution's own fuel, and equal
    # to it wherever the solution's gear is that best gear; measured: all but one engaged interval, where the integer
    # solve's gear burns 0.11 g more than the best one at its share)
    H_own, fuel_own = H[engaged, -1], without.fuel_g[engaged]
    assert np.all(H_own <= fuel_own + 1e-5)
    assert np.mean(np.isclose(H_own, fuel_own, rtol=1e-6, atol=1e-5)) >= 0.9
    # the SOC defect that sizes a flip's trust: zero for the solution's own decision (priced at its net stroke, so
    # where the solution pumps and motors at once, x+ x- > 0, it is not exactly its own decision: the interior
    # point leaves the smaller part at up to ~1e-4 in most engaged intervals, and well above that only in the last
    # stop, where SOC has no value), and for the declutched unit (no flow) the node states' own SOC change
    _, Z = off.split(x)
    single = engaged & (np.minimum(Z[I_XP], Z[I_XM]) < 1e-4)
    assert single.sum() > 10
    assert np.allclose(soc_defect[single, -1], 0.0, atol=1e-7)
    assert np.allclose(soc_defect[:, 0], np.diff(without.soc), atol=1e-12)
    assert np.all(strokes[:, 0] == 0) and np.all(np.isinf(H[off.ratio == 0, 1:]))
    for moves in ("trust", "gain"):
        with_search = solve_benchmark(truck, launch_cycle, "adiabatic", 0.3, 0.3,
                                      BenchmarkOptions(clutch_search_moves=moves))
        assert with_search.total_cost <= without.total_cost + 1e-6
        if moves == "trust":  # on this cycle they save 0.45 g (187.03 -> 186.58 g)
            assert with_search.total_cost < without.total_cost - 0.3


def test_trust_move_fills_the_radius_passing_over_large_flips():
    """By hand: in order of preference, a flip that does not fit what is left of the radius is passed over, the
    ones after it still taken; nothing fits: the first flip alone."""
    assert trust_move(np.array([0.02, 0.06, 0.01, 0.03, 0.005]), 0.05).tolist() == [0, 2, 4]
    assert trust_move(np.array([0.02, 0.03, 0.01]), 0.05).tolist() == [0, 1]
    assert trust_move(np.array([0.2, 0.1]), 0.05).tolist() == [0]
    taken = trust_move(np.full(40, 0.004), 0.05)
    assert len(taken) == 12 and np.sum(np.full(40, 0.004)[taken]) <= 0.05


def test_a_re_solved_move_is_kept_only_if_it_saves_at_least_the_minimum():
    """The one acceptance rule of both methods' searches: a re-solve must be cheaper by MIN_SAVING_G (1e-6 g), so
    that IPOPT's round-off between two re-solves of nearly the same pattern is not taken as a saving."""
    assert MIN_SAVING_G == 1e-6
    assert saves(100.0, 100.0 - 2e-6)
    assert not saves(100.0, 100.0 - 5e-7) and not saves(100.0, 100.0) and not saves(100.0, 100.5)


def test_window_reallocation_moves_the_windows_soc_use_between_its_intervals():
    """By hand, two intervals stroking thin (columns: declutched, a large stroke, the own thin one; SOC use 0,
    0.02, 0.01 each). At the prices alone both would take the large stroke (SOC use 0.04); with the window's use
    held at 0.02 the first strokes hard and the second declutches, 5 + 3 against 4.2 + 4.3 g: a saving of 0.5 g.
    An interval that must stay engaged never declutches; where the current decisions are best they stay."""
    H = np.array([[5.0, 3.0, 4.2], [5.0, 3.4, 4.3]])
    D = np.array([[0.0, 0.02, 0.01], [0.0, 0.02, 0.01]])
    now = np.array([2, 2])
    choice, saving, miss = window_reallocation(H, D, now, np.array([False, False]))
    assert choice.tolist() == [1, 0] and saving == pytest.approx(0.5) and miss == pytest.approx(0.0, abs=1e-12)
    choice, _, _ = window_reallocation(H, D, now, np.array([False, True]))
    assert choice[1] != 0
    best_now = np.array([[5.0, 6.0, 4.0], [5.0, 6.0, 4.0]])
    choice, saving, miss = window_reallocation(best_now, D, now, np.array([False, False]))
    assert choice.tolist() == [2, 2] and saving == 0.0 and miss == 0.0


@pytest.mark.slow
def test_window_search_lowers_the_short_cycle_to_the_dp(truck, solved):
    """The window search after the clutch search keeps only re-solved improvements, and on the tests' cycle it
    takes the NLP within the issue's 0.5 % of the DP (measured +0.46 %, 185.98 g against 185.12 g; on the map
    without the pooled band it reached 0.1 %, docs/collocation.md)."""
    c, nlp, dp = solved
    assert nlp.total_cost > 1.001 * dp.total_cost  # the clutch search alone leaves more than 0.1 % here
    nlp_w = solve_benchmark(truck, c, "adiabatic", 0.3, 0.3,
                            BenchmarkOptions(window_search_passes=20, window_search_length=20))
    assert nlp_w.total_cost <= nlp.total_cost + 1e-6
    assert nlp_w.total_cost < 1.005 * dp.total_cost  # measured +0.46 % (the adiabatic tolerance: 0.5 %)
    assert set(np.unique(nlp_w.engaged)) <= {0.0, 1.0} and np.all(nlp_w.x[nlp_w.engaged == 0] == 0)


@pytest.mark.slow
def test_a_failed_window_re_solve_is_tried_again_without_the_strokes(truck, launch_cycle):
    """A window re-solve that fails (made to: re-solves capped at one iteration, clutch_search_max_iter, with no
    clutch search before) is re-solved from the guess without the window's strokes, with the same gears and
    clutch, and noted; the cost never rises above the integer solution the window search started from."""
    opts = BenchmarkOptions(clutch_search_passes=0, clutch_search_max_iter=1, window_search_passes=3,
                            window_search_length=20)
    trace = []
    nlp = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, opts, on_solve=trace.append)
    sol = nlp.solve()
    window = [m for m in nlp.moves if m.what.startswith("window search")]
    assert len(window) >= 2 and window[0].failed == "Maximum_Iterations_Exceeded"
    assert window[1].what == window[0].what + ", again from the guess without its strokes"
    assert np.array_equal(window[0].gears, window[1].gears) and np.array_equal(window[0].engaged, window[1].engaged)
    assert not np.array_equal(window[0].x0, window[1].x0)  # the strokes were set in the first guess only
    assert any("tried again without them" in n and "Maximum_Iterations_Exceeded" in n for n in sol.notes)
    rounded = min(r.cost for r in trace if r.what.startswith("integer pass") and r.used)
    assert sol.total_cost <= rounded + 1e-9
    assert set(np.unique(sol.engaged)) <= {0.0, 1.0}


@pytest.mark.slow
def test_a_local_window_re_solve_holds_the_rest_and_stays_feasible(truck, launch_cycle, solved):
    """With window_search_margin every window re-solve frees only its window and that many intervals either side,
    solved as their own NLP on the sub-cycle between the best solution's states: the rest is exactly the best
    solution, the merged point meets all of the whole problem's constraints, its cost is the whole cycle's (fuel
    plus the terminal penalty, by hand), and the sub-cycle's model gives each interval the whole model's fuel.
    The search never ends above the clutch search's result."""
    N = launch_cycle.n_intervals
    opts = BenchmarkOptions(window_search_passes=20, window_search_length=20, window_search_margin=5)
    nlp = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, opts)
    sol = nlp.solve()
    local = [(m.start, m.free, m.x, m.cost) for m in nlp.moves if m.free is not None and m.x is not None]
    assert local, "the window search re-solved nothing"
    for x_best, free, x, f in local:
        k = np.nonzero(free)[0]
        a0, a1 = int(k[0]), int(k[-1]) + 1
        assert np.all(np.diff(k) == 1) and 0 < len(k) <= 20 + 2 * 5  # one run: the window and its margins
        S, Z = nlp.split(x)
        S_best, Z_best = nlp.split(x_best)
        inside = np.zeros(N + 1, dtype=bool)
        inside[a0 + 1:a1 + (a1 == N)] = True  # the final state is free where the run ends the cycle
        assert np.array_equal(S[:, ~inside], S_best[:, ~inside])  # the states at and beyond its ends held
        assert np.array_equal(Z[:, ~free], Z_best[:, ~free])  # the other intervals' controls held
        eq, ineq = nlp.residuals(x)
        assert np.max(np.abs(eq)) < 1e-6 and np.max(ineq) < 1e-6  # every constraint of the whole problem
        fuel = np.asarray(nlp.fuel_fun(x)).ravel()
        assert f == pytest.approx(fuel.sum() + 1e3 * 50.0 * (S[0, N] - 0.3) ** 2, rel=1e-12)
        sub = nlp.local_problem(a0, a1, S_best)
        fuel_sub = np.asarray(sub.fuel_fun(sub.join(S[:, a0:a1 + 1], Z[:, a0:a1]))).ravel()
        assert fuel_sub == pytest.approx(fuel[a0:a1], rel=1e-12, abs=1e-12)
    assert sol.total_cost <= solved[1].total_cost + 1e-6  # the same run without the window search
    assert set(np.unique(sol.engaged)) <= {0.0, 1.0} and np.all(sol.x[sol.engaged == 0] == 0)
    assert sol.soc[-1] == pytest.approx(0.3, abs=2e-3) and len(sol.soc) == N + 1


@pytest.mark.slow
def test_window_search_polish_re_solves_the_whole_cycle_with_the_best_integers(truck, launch_cycle):
    """With window_search_polish, once the local windows run out the whole cycle is re-solved with the best
    solution's own gears and clutch (no window of it held), at most as often as asked; the result never ends above
    the same search without the polish."""
    base = dict(window_search_passes=20, window_search_length=20, window_search_margin=5)
    plain = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, BenchmarkOptions(**base)).solve()
    nlp = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, BenchmarkOptions(**base, window_search_polish=2))
    sol = nlp.solve()
    polish = [m for m in nlp.moves if "whole cycle re-solved" in m.what]
    assert polish, "the search never ran out of windows, so the polish was not reached"
    assert len(polish) <= 2
    for m in polish:  # the whole cycle, the best solution's integers
        assert m.free is None
        assert np.array_equal(m.gears, nlp.solution_gears(m.start))
        assert np.array_equal(m.engaged, nlp.clutch_state(m.start))
    assert sol.total_cost <= plain.total_cost + 1e-6
    assert set(np.unique(sol.engaged)) <= {0.0, 1.0} and np.all(sol.x[sol.engaged == 0] == 0)


@pytest.mark.slow
def test_a_relaxed_solve_failing_from_its_start_is_solved_again_from_the_rules(truck, launch_cycle):
    """A start IPOPT cannot evaluate (not a number, given to solve) fails with Invalid_Number_Detected; with the
    default relaxed_retry the relaxed solve is done again from the rules' simulation, noted, and the result is the
    rules-start run's; with relaxed_retry none the failure is reported."""
    def nlp_and_bad_start(retry):
        nlp = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3,
                           BenchmarkOptions(clutch_search_passes=0, relaxed_retry=retry))
        return nlp, np.full_like(nlp.initial_guess(), np.nan)

    retried, bad = nlp_and_bad_start("rules")
    sol = retried.solve(x0=bad)
    assert any("relaxed solve from the given start: IPOPT Invalid_Number_Detected" in n for n in sol.notes)
    rules = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3,
                         BenchmarkOptions(clutch_search_passes=0, warm_start="rules")).solve()
    assert sol.relaxed_cost == pytest.approx(rules.relaxed_cost, rel=1e-9)
    assert sol.total_cost == pytest.approx(rules.total_cost, rel=1e-9)
    assert retried.failed_seconds > 0.0  # the failed attempt is counted in the solve time
    unretried, bad = nlp_and_bad_start("none")
    with pytest.raises(SolverFailure, match="Invalid_Number_Detected"):
        unretried.solve(x0=bad)
    with pytest.raises(ValueError, match="unknown relaxed_retry 'rule'"):  # a typo must not turn the retry off
        BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, BenchmarkOptions(relaxed_retry="rule"))


@pytest.mark.slow
def test_failed_solves_are_noted_and_timed(truck, launch_cycle):
    """A continuation step cut off at 2 iterations fails: the run goes on, notes it, and counts its time."""
    nlp = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3,
                       BenchmarkOptions(continuation_max_iter=2, clutch_search_passes=0))
    sol = nlp.solve()
    assert any("clutch continuation stopped" in n and "Maximum_Iterations_Exceeded" in n for n in sol.notes)
    assert nlp.failed_seconds > 0.0
    assert sol.solve_seconds >= nlp.failed_seconds


@pytest.mark.slow
def test_each_iteration_limit_has_its_own_ipopt_instance_built_once(truck, launch_cycle):
    """The limit is IPOPT's own max_iter (an iteration callback's stop came one iterate early around IPOPT's
    restoration phase): a solve cut at 3 iterations reports IPOPT's iteration-limit status after exactly 3,
    its instance is kept for the next solve with that limit, and the problem's own limit solves it."""
    built = []

    def factory(name, problem, options):
        built.append(options["ipopt.max_iter"])
        return nlpsol_ipopt(name, problem, options)

    nlp = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, solver_factory=factory)
    lbx, ubx = nlp.bounds()
    assert built == [nlp.options.max_iter]  # built with the problem
    for _ in range(2):  # the second cut solve reuses the instance built for the first
        with pytest.raises(SolverFailure, match="Maximum_Iterations_Exceeded after 3 iterations"):
            nlp.solve_once(nlp.initial_guess(), lbx, ubx, "cut", max_iter=3)
    assert built == [nlp.options.max_iter, 3]
    sol, stats, _ = nlp.solve_once(nlp.initial_guess(), lbx, ubx, "whole")
    assert stats["return_status"] in SUCCESS and stats["iter_count"] > 3
    assert built == [nlp.options.max_iter, 3]


@pytest.mark.slow
def test_clutch_search_re_solves_are_capped_and_may_hand_on_a_feasible_iterate(truck, launch_cycle):
    """Every search re-solve runs under clutch_search_max_iter and with feasible_at_limit (its last iterate at the
    cap counts only when feasible: test_a_continuation_step_at_its_iteration_limit_hands_on_only_a_feasible_iterate);
    the rounding's solves do not. The cost still never rises above the rounding's."""
    opts = BenchmarkOptions(clutch_search_passes=4, clutch_search_max_iter=25)
    trace = []
    nlp = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, opts, on_solve=trace.append)
    sol = nlp.solve()
    search = [r for r in trace if r.what.startswith("clutch search")]
    assert search and all((r.iteration_limit, r.feasible_at_limit) == (25, True) for r in search)
    passes = [r for r in trace if r.what.startswith("integer pass")]
    assert passes and all((r.iteration_limit, r.feasible_at_limit) == (nlp.options.max_iter, False) for r in passes)
    rounded = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3,
                           BenchmarkOptions(clutch_search_passes=0)).solve()
    assert sol.total_cost <= rounded.total_cost + 1e-6


@pytest.fixture(scope="module")
def bus_window():
    """40 s of the New York bus cycle with launches beyond the engine alone (up to 1.7 m/s^2 at 7-12 m/s): the
    PM must help in 6 intervals."""
    from hhv_nlp.cycles import load_cycle

    return load_cycle("new_york_bus").window(60, 100)


def test_integer_gears_stay_within_the_gears_the_speed_allows(truck, bus_window):
    """Where no gear can deliver the engine's share (here: the engine alone where the PM is needed), the model's
    best gear has no answer (best_gear returns gear 1, not allowed at these speeds); the rounding then keeps the
    solution's own gear. Fixing a gear the speed does not allow is refused: the interval's model does not evaluate
    the engine in it, so it would run without fuel or limits (as it did before 2026-12-15, third stop)."""
    from hhv_nlp.models.engine_path import best_gear

    nlp = BenchmarkNLP(truck, bus_window, "adiabatic", 0.5, 0.5)
    N = bus_window.n_intervals
    need = np.nonzero(nlp.needs_pm)[0]
    assert len(need) >= 3
    rate, raw = best_gear(truck, bus_window.v_mean, bus_window.accel, nlp.T_req)
    assert np.all(np.isinf(rate[need])) and not np.any(nlp.allowed[raw[need] - 1, need])
    gears = nlp.best_gears(np.zeros(N), np.zeros(N), nlp.solution_gears(nlp.initial_guess()))
    moving = np.nonzero(nlp.moving)[0]
    assert np.all(nlp.allowed[gears[moving] - 1, moving])
    bad = gears.copy()
    bad[need[0]] = raw[need[0]]
    with pytest.raises(ValueError, match=f"gear {raw[need[0]]} fixed at interval {need[0]}"):
        nlp.bounds(bad, (nlp.ratio > 0).astype(float))


@pytest.mark.slow
def test_nlp_and_a_fine_dp_agree_where_the_pm_is_needed(truck, bus_window):
    """On the bus window the NLP and a DP with fine torque and stroke grids agree within 0.5 % (measured: NLP
    141.99 g, DP 801 SOC x 961 torque x 161 strokes 142.20 g; with the default 121 x 41 the DP is 2.1 % higher, its
    torque table loses the region next to the engine's full load). Before the gear fix above the NLP reported
    99.6 g, with moving intervals burning no fuel."""
    dp = solve_dp(truck, bus_window, "adiabatic", 0.5, 0.5,
                  DPOptions(soc_points=801, torque_points=961, stroke_points=161))
    coarse = solve_dp(truck, bus_window, "adiabatic", 0.5, 0.5, DPOptions(soc_points=801))
    nlp = BenchmarkNLP(truck, bus_window, "adiabatic", 0.5, 0.5, BenchmarkOptions(clutch_search_passes=4)).solve()
    moving = bus_window.v_mean > 1e-3
    assert np.all(nlp.fuel_g[moving] > 0.3 * bus_window.dt[moving])  # the engine is fuelled while moving
    assert nlp.total_cost == pytest.approx(dp.total_cost, rel=5e-3)
    assert coarse.total_cost > dp.total_cost + 1.0  # the grid refinement the DP needs here (grams)


@pytest.mark.slow
def test_rounding_without_the_gear_solve_picks_gears_at_the_continuations_pm_torque(truck, launch_cycle):
    """rounding_gear_solve: false skips the clutch-fixed solve with relaxed gears (one whole-cycle solve of step 3):
    no solve of that kind runs, the result is still an integer solution that meets every constraint, and it does
    not go below the relaxed bound."""
    trace = []
    nlp = BenchmarkNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3,
                       BenchmarkOptions(rounding_gear_solve=False, clutch_search_passes=0), on_solve=trace.append)
    sol = nlp.solve()
    runs = [r.what for r in trace]
    assert not any("gears relaxed" in w for w in runs) and any("integer pass 1" in w for w in runs)
    assert sol.relaxed_cost <= sol.total_cost + 1e-9
    assert set(np.unique(sol.engaged)) <= {0.0, 1.0} and np.all(sol.x[sol.engaged == 0] == 0)
    moving = launch_cycle.v_mean > 1e-3
    assert np.all(sol.gear[moving] >= 1) and np.all(sol.gear[~moving] == 0)
    assert sol.soc[-1] == pytest.approx(0.3, abs=2e-3)
