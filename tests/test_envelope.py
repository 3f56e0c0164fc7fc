"""The benchmark NLP on the engine-path fuel envelope (solver.method: envelope): its tables against the engine model,
its relaxed bound and integer result against the DP, and its failures."""

import re

import numpy as np
import pytest
import scipy.sparse as sps
from solution_checks import assert_integer_solution

from hhv_nlp.cycles import Cycle
from hhv_nlp.dp import DPOptions, solve_dp
from hhv_nlp.models.engine_path import best_gear, engine_points_all_gears, neutral_point, strongest_gear
from hhv_nlp.ocp.envelope import I_TG, TG_MARGIN, U_TPM, EnvelopeNLP
from hhv_nlp.ocp.fuel_envelope import engine_fuel_table, fuel_hull_rows, lower_hull
from hhv_nlp.ocp.ipopt import SUCCESS, SolverFailure, nlpsol_ipopt
from hhv_nlp.ocp.pm_options import BenchmarkOptions
from hhv_nlp.ocp.pm_problem import KNM, P_APROP, P_WPROP, braking_segments, budget_choice, segment_choice
from hhv_nlp.ocp.power_management import solve_benchmark

ENVELOPE = BenchmarkOptions(method="envelope")  # the defaults a problem file gets (the clutch search included)
NO_SEARCH = BenchmarkOptions(method="envelope", clutch_search_passes=0)


class Reported:
    """An IPOPT instance (the solver factory's) whose solves from the ``after``-th on (1-based, counted in
    ``solves``) report ``status`` instead of IPOPT's, with the returned constraints moved by ``violation``."""

    def __init__(self, solver, solves: list, after: int, status: str, violation: float = 0.0):
        self.solver, self.solves, self.after, self.status, self.violation = solver, solves, after, status, violation

    def __call__(self, **kw):
        sol = self.solver(**kw)
        self.solves.append(float(sol["f"]))
        if len(self.solves) >= self.after:
            sol = {**sol, "g": sol["g"] + self.violation}
        return sol

    def stats(self):
        stats = dict(self.solver.stats())
        if len(self.solves) >= self.after:
            stats["return_status"] = self.status
        return stats


def reporting(solves: list, after: int, status: str, violation: float = 0.0):
    """A solver factory of :class:`Reported` instances sharing the count ``solves``."""
    return lambda name, nlp, options: Reported(nlpsol_ipopt(name, nlp, options), solves, after, status, violation)


@pytest.fixture(scope="module")
def truck(hybrid_truck):
    return hybrid_truck


@pytest.fixture(scope="module")
def solved(truck, launch_cycle):
    """The envelope method and the 801-point DP on the two-launch cycle, SOC 0.3 -> 0.3 (neutral while moving on,
    the vehicle file's default)."""
    return (launch_cycle, solve_benchmark(truck, launch_cycle, "adiabatic", 0.3, 0.3, ENVELOPE),
            solve_dp(truck, launch_cycle, "adiabatic", 0.3, 0.3, DPOptions(soc_points=801)))


def test_lower_hull_keeps_the_convex_points_and_drops_the_others():
    t = np.arange(7.0)
    f = np.array([4.0, 3.5, 3.0, 0.5, 0.4, 1.0, 3.0])  # points 1 and 2 lie above the chord from 0 to 3
    v = lower_hull(t, f)
    assert v.tolist() == [0, 3, 4, 5, 6]
    # every point on or above every hull segment's line; a convex set keeps all its points
    for a, b in zip(v[:-1], v[1:], strict=True):
        s = (f[b] - f[a]) / (t[b] - t[a])
        assert np.all(f >= f[a] + s * (t - t[a]) - 1e-12)
    assert lower_hull(t, (t - 2.5) ** 2).tolist() == list(range(7))


def test_fuel_table_is_the_engine_models_best_gear_and_never_rises_with_pm_torque(truck, launch_cycle):
    nlp = EnvelopeNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, ENVELOPE)
    T, fuel = engine_fuel_table(nlp, 41)
    moving = nlp.moving
    # at T_pm = 0 the engine carries the whole demand: the conventional truck's best gear, independently evaluated
    k0 = np.argmin(np.abs(T), axis=1)
    rate, _ = best_gear(truck, launch_cycle.v_mean, launch_cycle.accel, np.maximum(nlp.T_req, 0.0))
    ok = moving & np.isfinite(rate)
    assert ok.sum() > 40
    # a running minimum can only be lower than the point itself (the brake lets more PM torque cost no more)
    got = fuel[np.arange(len(k0)), k0][ok]
    assert np.all(got <= rate[ok] * launch_cycle.dt[ok] + 1e-12)
    assert np.mean(np.isclose(got, rate[ok] * launch_cycle.dt[ok], rtol=1e-12)) > 0.9
    finite = np.where(np.isfinite(fuel), fuel, 1e30)  # inf where no gear delivers (low PM torque): first
    assert np.all(np.diff(finite[moving], axis=1) <= 1e-12)
    # the hull rows lie on or below every tabulated point of their interval and touch it at their ends
    rows_k, a, b, t_min = fuel_hull_rows(nlp, 41)
    for k in np.unique(rows_k)[::7]:
        okk = np.isfinite(fuel[k])
        tk, fk = T[k][okk] / KNM, fuel[k][okk]
        for ai, bi in zip(a[rows_k == k], b[rows_k == k], strict=True):
            line = ai + bi * tk
            assert np.all(line <= fk + 1e-9)
            assert np.sum(np.isclose(line, fk, rtol=0, atol=1e-9)) >= (2 if bi != 0 else 1)
        assert t_min[k] == pytest.approx(tk.min())


@pytest.mark.slow
def test_relaxed_bound_is_below_the_integer_result_and_the_dp(truck, solved):
    c, nlp, dp = solved
    assert_integer_solution(c, nlp, 0.3, truck.driveline.propshaft_torque_demand(truck.wheel_force(c)))
    assert nlp.relaxed_cost <= dp.total_cost + 1e-9
    assert nlp.status in SUCCESS


@pytest.mark.slow
def test_envelope_and_dp_agree_on_a_short_cycle(solved):
    """Same model and step rule as the 801-point DP; the tolerance is the issue's adiabatic 0.5 %. Measured
    (2026-12-16): docs/benchmark.md, "The envelope method"."""
    c, nlp, dp = solved
    gap = nlp.total_cost / dp.total_cost - 1.0
    assert abs(gap) <= 0.005  # below the DP is possible: the DP interpolates its grids


@pytest.mark.slow
def test_integer_fuel_is_the_engine_model_at_the_solutions_gear_and_torque(truck, solved):
    """Per interval, the integer NLP's fuel is the engine map at the gear it reports and the engine's share of the
    demand (T_req - T_pm, braked below zero; in a locked gear at least the torque that keeps the engine's own torque
    TG_MARGIN above zero), evaluated outside the NLP; in neutral, the idle fuel."""
    c, nlp, _ = solved
    model = EnvelopeNLP(truck, c, "adiabatic", 0.3, 0.3, ENVELOPE)
    moving = model.moving
    n = np.nonzero(moving & (nlp.gear == 0))[0]
    np.testing.assert_allclose(nlp.fuel_g[n], float(neutral_point(truck)[2]) * c.dt[n], rtol=1e-9)
    k = np.nonzero(moving & (nlp.gear > 0))[0]
    g = nlp.gear[k] - 1
    t_min = model.Tg_min[g, k]
    share = np.maximum(model.T_req[k] - nlp.T_pm[k], np.where(t_min > 0, (t_min + TG_MARGIN) * KNM, 0.0))
    w_e, T_e, _, _ = engine_points_all_gears(truck, c.v_mean[k], c.accel[k], share)
    rows = np.arange(len(k))
    rate = truck.engine.fuel_rate(w_e[g, rows], T_e[g, rows], truck.engine_scale)
    np.testing.assert_allclose(nlp.fuel_g[k], rate * c.dt[k], rtol=1e-5, atol=1e-6)
    assert len(k) + len(n) == moving.sum()


@pytest.mark.slow
def test_envelope_poses_neutral_while_moving(truck, solved):
    """Neutral while moving (the vehicle file's default): the launches start in neutral on the PM alone, where the
    engine idles for the accessories and the PM and the brakes cover the demand, as in the DP's solution."""
    c, nlp, dp = solved
    assert truck.neutral_while_moving
    T_req = truck.driveline.propshaft_torque_demand(truck.wheel_force(c))
    assert_integer_solution(c, nlp, 0.3, T_req)
    moving = c.v_mean > 1e-3
    n_nlp, n_dp = (moving & (nlp.gear == 0)).sum(), (moving & (dp.gear == 0)).sum()
    assert n_dp > 0 and n_nlp >= n_dp // 2


@pytest.mark.slow
def test_clutch_search_brings_the_envelope_within_the_tolerance_with_neutral_and_fuel_cut(fmtv_vehicle, truck,
                                                                                        launch_cycle, solved):
    """Without its clutch search the envelope method ends above the 801-point DP by more than the issue's 0.5 %
    with neutral while moving on this cycle (measured +1.16 %), with the search (the default) within it; with fuel
    cut on overrun as well (docs/envelope.md)."""
    import copy

    from hhv_nlp.models.powertrain import build_truck

    c, searched, dp = solved
    bare = solve_benchmark(truck, c, "adiabatic", 0.3, 0.3, NO_SEARCH)
    assert bare.total_cost / dp.total_cost - 1.0 > 0.005
    assert abs(searched.total_cost / dp.total_cost - 1.0) <= 0.005
    v = copy.deepcopy(fmtv_vehicle)
    v["engine"]["fuel_cut_overrun"] = True
    cut = build_truck(v, v["design"])
    nlp = solve_benchmark(cut, c, "adiabatic", 0.3, 0.3, ENVELOPE)
    dp_cut = solve_dp(cut, c, "adiabatic", 0.3, 0.3, DPOptions(soc_points=801))
    assert abs(nlp.total_cost / dp_cut.total_cost - 1.0) <= 0.005
    assert nlp.total_cost < searched.total_cost  # the dragged engine brakes for no fuel


@pytest.mark.slow
def test_thermal_envelope_and_thermal_dp_agree_on_a_short_cycle(no_neutral_truck, launch_cycle,
                                                                thermal_dp_on_launches):
    """The issue's thermal tolerance is 1 %. The gas temperature is the thermal model's along the NLP's own
    trajectory: every step re-taken by the DP's transition (numpy, fixed-point trapezoidal rule) from the NLP's
    node state and stroke lands on the NLP's next node, and x+ and x- are never both positive. (The two
    trajectories themselves need not be close: on this cycle the NLP charges in other seconds than the DP, at the
    same cost within 1 %, and its gas peaks up to 12 K apart from the DP's.)"""
    from hhv_nlp.dp import DPOptions, stage_tables, transition_thermal

    c, truck = launch_cycle, no_neutral_truck  # the DP fixture's model
    nlp = solve_benchmark(truck, c, "thermal", 0.3, 0.3, ENVELOPE)
    dp = thermal_dp_on_launches
    assert abs(nlp.total_cost / dp.total_cost - 1.0) <= 0.01
    _, ratio, w_pm, _, _, _ = stage_tables(truck, c, DPOptions())
    # one stroke per interval, as the DP's unit: never both parts of x = x+ - x- positive
    N = c.n_intervals
    Z = nlp.decision[2 * (N + 1):].reshape(N, -1).T
    assert np.all(np.minimum(Z[0], Z[1]) <= 1e-7)
    # the DP's transition engages the unit wherever x != 0: compare the intervals where that is the NLP's clutch
    same_clutch = (nlp.x != 0) == (nlp.engaged > 0.5)
    assert same_clutch.sum() >= 0.9 * c.n_intervals
    for k in np.nonzero(same_clutch)[0]:
        v1, T1, _ = transition_thermal(truck, nlp.v[k:k + 1], nlp.T_gas[k:k + 1], nlp.x[k:k + 1], ratio[k],
                                       w_pm[k], c.dt[k], 40)
        assert v1[0] == pytest.approx(nlp.v[k + 1], rel=1e-6) and T1[0] == pytest.approx(nlp.T_gas[k + 1], abs=1e-3)


def test_envelope_reports_an_unreachable_final_soc_with_ipopt_status(truck):
    c = Cycle("tiny", np.arange(7.0), np.array([0, 1, 2, 3, 2.5, 1, 0.0]), np.zeros(7), np.full(7, "secondary"))
    with pytest.raises(SolverFailure, match="IPOPT status (Infeasible_Problem_Detected|Restoration_Failed)"):
        solve_benchmark(truck, c, "isothermal", 0.0, 1.0,
                        BenchmarkOptions(method="envelope", terminal="window", window=0.01))


@pytest.mark.slow
def test_cli_envelope_writes_relaxed_and_integer_results(solve_cli, tmp_path):
    (tmp_path / "c.csv").write_text("time_s,speed_mps\n" + "".join(f"{t},{v}\n" for t, v in enumerate(
        [0, 0.8, 1.6, 2.4, 3.2, 4.0, 4.0, 3.0, 2.0, 1.0, 0.0])))
    s, _ = solve_cli("name: b\ntask: benchmark\npowertrain: hybrid\ncycle: c.csv\nmodel:\n  accumulator: thermal\n"
                     "soc:\n  initial: 0.4\n  final: 0.4\nsolver:\n  method: envelope\n"
                     "  transcription: hermite_simpson\n")
    assert s["controller"] == "direct-collocation NLP (fuel envelope)"
    assert s["solver"]["status"] in SUCCESS and s["options"]["method"] == "envelope"
    assert s["options"]["transcription"] == "hermite_simpson"
    assert s["relaxed_cost_g"] <= s["integer_cost_g"] + 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("violation, taken", [(0.0, True), (1e-3, False)])
def test_a_search_move_at_its_iteration_limit_counts_only_when_feasible(truck, launch_cycle, violation, taken):
    """Every search re-solve is reported as stopped at its iteration limit with the given constraint violation:
    a feasible one is a valid integer solution and is taken when cheaper (noted); an infeasible one never."""
    calls = []  # the relaxed and the first integer solve as they are, every later one at its limit
    options = BenchmarkOptions(method="envelope", clutch_search_passes=16, envelope_smoothing=())
    nlp = EnvelopeNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, options,
                      solver_factory=reporting(calls, 3, "Maximum_Iterations_Exceeded", violation))
    sol = nlp.solve()
    first = calls[1]
    assert len(calls) > 3
    if taken:
        assert sol.total_cost < first and sol.total_cost == pytest.approx(min(calls[1:]))
        assert any("its last iterate" in n for n in sol.notes)
    else:
        assert sol.total_cost == first
        failed = [re.match(r"clutch search: (\d+) re-solve\(s\) failed \(IPOPT Maximum_Iterations_Exceeded\)", n)
                  for n in sol.notes]
        assert [int(m.group(1)) for m in failed if m] == [len(calls) - 2]  # every move rejected, and noted


def test_a_cycle_the_truck_cannot_follow_is_reported(truck):
    c = Cycle("steep", np.arange(5.0), np.array([0.0, 3.0, 8.0, 14.0, 20.0]), np.zeros(5), np.full(5, "default"))
    with pytest.raises(SolverFailure, match="cycle_not_followable") as exc:
        solve_benchmark(truck, c, "isothermal", 0.5, 0.5, ENVELOPE)
    assert "t = " in str(exc.value)


def test_hull_rows_of_intervals_where_the_pm_is_declutched_are_constants(truck, fmtv_cycle):
    """Above the two-speed box's last speed the PM is not connected: one feasible torque (zero), one constant row,
    the engine-only fuel; every moving interval has at least one row."""
    c = fmtv_cycle.window(1300, 1500)  # the highway part: the box declutches the PM from about 1403 s
    nlp = EnvelopeNLP(truck, c, "adiabatic", 0.5, 0.5, ENVELOPE)
    rows_k, a, b, t_min = fuel_hull_rows(nlp, 21)
    assert len(rows_k) == len(a) == len(b)
    off = np.nonzero(nlp.moving & (nlp.ratio == 0))[0]
    assert len(off) > 0
    rate, _ = best_gear(truck, c.v_mean[off], c.accel[off], np.maximum(nlp.T_req[off], 0.0))
    for k, r in zip(off, rate, strict=True):
        assert np.count_nonzero(rows_k == k) == 1 and b[rows_k == k][0] == 0.0 and t_min[k] == 0.0
        assert a[rows_k == k][0] == pytest.approx(r * c.dt[k])
    assert set(np.nonzero(nlp.moving)[0]) == set(rows_k)


def test_braking_segments_begin_where_braking_begins():
    T_req = np.array([0.0, 5.0, -3.0, -2.0, 4.0, 0.0, -1.0, -1.0, 0.0])
    assert braking_segments(T_req).tolist() == [0, 2, 6, 9]
    assert braking_segments(np.array([-1.0, -1.0, 2.0])).tolist() == [0, 3]  # braking from the start: one
    assert braking_segments(np.ones(4)).tolist() == [0, 4]


def test_segment_choice_holds_every_segments_budget_where_one_multiplier_does_not():
    """Two segments of two rows, each row storing (D = -1) or spending (D = +1) one unit. Storing is cheap in the
    first segment and spending cheap in the second, so one multiplier for all rows meets the summed budget by
    storing twice in the first and spending twice in the second; per segment, each stores once and spends once."""
    H = np.array([[0.0, 1.0], [0.0, 1.2], [1.0, 0.0], [1.2, 0.0]])
    D = np.array([[-1.0, 1.0]] * 4)
    j_all, miss_all = budget_choice(H, D, 0.0)
    assert miss_all == 0.0 and D[np.arange(4), j_all][:2].sum() == -2.0
    j, worst = segment_choice(H, D, np.array([0, 2, 4]))
    assert worst == 0.0
    assert D[np.arange(4), j][:2].sum() == 0.0 and D[np.arange(4), j][2:].sum() == 0.0
    # one segment is the whole-cycle choice
    j_one, worst_one = segment_choice(H, D, np.array([0, 4]))
    assert j_one.tolist() == j_all.tolist() and worst_one == abs(miss_all)


def failing_instance(n: int):
    """A solver factory whose ``n``-th instance (one per solve, 1-based) reports Infeasible_Problem_Detected."""
    built = []

    def factory(name, nlp, opts):
        built.append(name)
        solver = nlpsol_ipopt(name, nlp, opts)
        return Reported(solver, [], 1, "Infeasible_Problem_Detected") if len(built) == n else solver

    return factory


@pytest.mark.slow
def test_continuation_steps_are_capped_and_the_rounding_uses_the_last(truck, launch_cycle):
    """Step 2: one solve per eps of envelope_smoothing after the relaxed one, each stopped at
    envelope_smoothing_max_iter; the integer solve rounds the last step's solution."""
    trace = []
    options = BenchmarkOptions(method="envelope", clutch_search_passes=0, envelope_smoothing_max_iter=25)
    sol = EnvelopeNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, options, on_solve=trace.append).solve()
    assert [r.what for r in trace[1:3]] == ["clutch continuation at eps = 0.3", "clutch continuation at eps = 0.1"]
    assert all(r.iterations <= 25 and r.iteration_limit == 25 for r in trace[1:3])
    assert len(trace) == 4 and "rounding of the continuation at eps = 0.1 per braking" in trace[3].what
    assert trace[3].used and not sol.notes


@pytest.mark.slow
def test_failed_integer_solve_of_the_continuation_falls_back_to_the_relaxed_rounding(truck, launch_cycle):
    """The integer solve of the continuation's rounding (the fourth solve) is reported failed: the rounding of the
    relaxed solution is solved instead, noted, and the result is that of envelope_smoothing: () (no
    continuation)."""
    trace = []
    options = BenchmarkOptions(method="envelope", clutch_search_passes=0)
    sol = EnvelopeNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, options, solver_factory=failing_instance(4),
                      on_solve=trace.append).solve()
    assert len(trace) == 5 and not trace[3].used and trace[4].used
    assert any("continuation at eps = 0.1 per braking" in n and "rounding of the relaxed solution was solved" in n
               for n in sol.notes)
    plain = solve_benchmark(truck, launch_cycle, "adiabatic", 0.3, 0.3,
                            BenchmarkOptions(method="envelope", clutch_search_passes=0, envelope_smoothing=()))
    assert sol.total_cost == pytest.approx(plain.total_cost, rel=1e-9)


@pytest.mark.slow
def test_braking_rounding_falls_back_to_the_cycle_rounding_when_its_integer_solve_fails(truck, launch_cycle):
    """Without the continuation, the first integer solve (the braking rounding's) is reported failed: the cycle
    rounding is solved instead, noted, and the result is that of envelope_rounding: cycle."""
    options = BenchmarkOptions(method="envelope", clutch_search_passes=0, envelope_smoothing=())
    trace = []
    nlp = EnvelopeNLP(truck, launch_cycle, "adiabatic", 0.3, 0.3, options, solver_factory=failing_instance(2),
                      on_solve=trace.append)
    sol = nlp.solve()
    assert len(trace) == 3 and trace[1].status == "Infeasible_Problem_Detected" and not trace[1].used
    assert any("per braking" in n and "the cycle rounding was solved instead" in n for n in sol.notes)
    cycle = solve_benchmark(truck, launch_cycle, "adiabatic", 0.3, 0.3,
                            BenchmarkOptions(method="envelope", clutch_search_passes=0, envelope_smoothing=(),
                                             envelope_rounding="cycle"))
    assert sol.total_cost == pytest.approx(cycle.total_cost, rel=1e-9)


def test_strongest_gear_is_the_largest_full_load_margin_within_the_speed_limits(truck):
    """By enumeration over the gears: where the PM's help falls short of a launch the engine cannot make alone,
    the rounding puts the interval in the gear that comes closest to delivering the rest."""
    v, a = np.array([1.0, 3.0, 6.0, 12.0]), np.array([1.2, 0.8, 0.5, 0.2])
    T = np.array([2500.0, 4000.0, 3000.0, 9000.0])
    w_e, T_e, T_max, w_in = engine_points_all_gears(truck, v, a, T)
    got = strongest_gear(truck, v, a, T)
    dl, eng = truck.driveline, truck.engine
    for k in range(len(v)):
        margins = {}
        for g in range(1, dl.n_gears + 1):
            locked = g not in dl.converter_gears
            if w_e[g - 1, k] <= eng.high_idle_speed_rad_s and (not locked or w_in[g - 1, k] >= eng.idle_speed_rad_s):
                margins[g] = T_max[g - 1, k] - T_e[g - 1, k]
        assert got[k] == max(margins, key=margins.get)
    # above every gear's speed range (the engine over high idle even in 7th): the first gear, as best_gear answers
    assert strongest_gear(truck, np.array([60.0]), np.array([0.0]), np.array([1000.0]))[0] == 1


def test_integer_problem_keeps_the_engine_torque_above_the_maps_clamp(truck, fmtv_cycle):
    """In a locked gear the engine-path torque's lower bound is where the engine torque is zero (the fuel map is
    clamped below it, a kink), plus TG_MARGIN: at the bound the engine torque is positive, on the map's smooth
    side, and the fuel there differs from that at zero torque by far less than a milligram."""
    c = fmtv_cycle.window(0, 400)
    nlp = EnvelopeNLP(truck, c, "adiabatic", 0.5, 0.5, ENVELOPE)
    N = c.n_intervals
    _, gears = best_gear(truck, c.v_mean, c.accel, np.maximum(nlp.T_req, 0.0))
    gears = np.where(nlp.moving, gears, 0)
    _, (_, _, lbZ, _), _, _ = nlp.integer_problem(gears, np.zeros(N))
    dl, eng = truck.driveline, truck.engine
    k = np.nonzero((gears > 0) & (nlp.Tg_min[np.maximum(gears - 1, 0), np.arange(N)] > 0))[0]
    assert len(k) >= 10  # measured 12 on this window
    for i in k:
        T_lo = lbZ[I_TG, i] * KNM
        assert T_lo == pytest.approx(nlp.Tg_min[gears[i] - 1, i] * KNM + TG_MARGIN * KNM, abs=1e-9)
        w_e, T_e = dl.engine_point_in_gear(nlp.P[P_WPROP, i], nlp.P[P_APROP, i], T_lo, int(gears[i]),
                                           eng.idle_speed_rad_s, truck.accessory_power_w)
        _, T_e0 = dl.engine_point_in_gear(nlp.P[P_WPROP, i], nlp.P[P_APROP, i], T_lo - TG_MARGIN * KNM,
                                          int(gears[i]), eng.idle_speed_rad_s, truck.accessory_power_w)
        assert float(T_e) > 0.0 and abs(float(T_e0)) < 1e-6
        extra = (eng.fuel_rate(w_e, T_e, truck.engine_scale) - eng.fuel_rate(w_e, 0.0, truck.engine_scale)) * c.dt[i]
        assert 0.0 <= float(extra) < 1e-3


def test_every_bounded_row_of_the_posed_problems_depends_on_a_free_variable(truck, fmtv_cycle):
    """A bounded constraint row that holds a constant once the fixed variables are removed is a zero row of the
    Jacobian (an equality 0 = 0: a singular KKT matrix; a copy of another row: a degenerate one), which IPOPT
    regularises at every iteration. Neither the relaxed nor the integer problem may pose one: at a random point,
    every row with a finite bound has a nonzero derivative with respect to a variable whose bounds differ."""
    c = fmtv_cycle.window(0, 400)
    nlp = EnvelopeNLP(truck, c, "adiabatic", 0.5, 0.5, ENVELOPE)
    N = c.n_intervals
    _, gears = best_gear(truck, c.v_mean, c.accel, np.maximum(nlp.T_req, 0.0))
    gears = np.where(nlp.moving, gears, 0)
    engaged = (np.arange(N) % 3 == 0).astype(float)
    relaxed = nlp.relaxed_problem()
    integer = nlp.integer_problem(gears, engaged)
    rng = np.random.default_rng(1)
    for problem, (lbS, ubS, lbZ, ubZ), lbg, ubg in (relaxed[:4], integer):
        lbx, ubx = nlp.join(lbS, lbZ), nlp.join(ubS, ubZ)
        x = np.clip(rng.uniform(0.05, 0.95, len(lbx)), lbx, ubx)
        _, jac = problem.derivatives["jac_g"](x, nlp.soc_final)
        J = sps.csr_matrix(jac.sparse()) if hasattr(jac, "sparse") else sps.csr_matrix(np.asarray(jac))
        free = ubx > lbx
        J = J[:, np.nonzero(free)[0]]
        bounded = np.isfinite(lbg) | np.isfinite(ubg)
        touching = np.asarray(abs(J).sum(axis=1)).ravel() > 0
        assert not np.any(bounded & ~touching), np.nonzero(bounded & ~touching)[0][:10]
    # the integer problem's declutched PM transmits nothing
    _, (_, _, lbZ, ubZ), _, _ = integer
    off = (engaged * (nlp.ratio > 0)) == 0
    assert np.all(lbZ[U_TPM, off] == 0.0) and np.all(ubZ[U_TPM, off] == 0.0)
