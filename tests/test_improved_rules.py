"""Improved rules (paper §8): the fits recover known rules from synthetic optima, the rules' parts do what they
say, the command writes a rules file the simulator reads, and the rules fitted to the DP benchmark beat the baseline
rules at the same design and stay below the DP."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hhv_nlp.cli import main
from hhv_nlp.control.extraction import (
    best_range,
    demand_knots,
    fit_charging,
    fit_motor_acceleration,
    fit_shift_map,
)
from hhv_nlp.control.improved_rules import (
    MPH,
    ImprovedRules,
    PowerSplit,
    ShiftMap,
    charge_share,
    improved_request,
    read_rules,
    write_rules,
)
from hhv_nlp.control.rules import PMLimits, baseline_rules
from hhv_nlp.schema import ProblemError

ROOT = Path(__file__).resolve().parents[1]
LIM = PMLimits(motor_max=2000.0, pump_min=-2500.0)


def test_best_range_is_the_gap_between_the_classes():
    x = np.array([1.0, 2.0, 3.0, 7.0, 8.0])
    assert best_range(x, x > 5) == (3.0, 7.0)
    # one point on the wrong side: the best split still has one error, and it lies between 2 and 7 or 3 and 7
    lo, hi = best_range(x, np.array([False, False, True, True, True]))
    assert (lo, hi) == (2.0, 3.0)
    # all one class: no finite bound on the side without points
    assert best_range(x, np.ones(5, bool)) == (-np.inf, 1.0)


def test_shift_map_fit_recovers_known_lines_from_a_synthetic_optimum():
    """Points drawn from a known map (lines rising with demand): each fitted line lies within the data's spacing of
    the true one, wherever the prior starts."""
    rng = np.random.default_rng(3)
    knots = np.array(demand_knots())
    true = np.vstack([2.0 + 3.0 * b + 1.5 * knots for b in range(6)])  # (6, K) m/s
    u = rng.uniform(0.0, 1.0, 6000)
    v = rng.uniform(0.0, 22.0, 6000)
    t = np.vstack([np.interp(u, knots, row) for row in true])
    gears = 1 + np.sum(v[None, :] > t, axis=0)
    # the truth is piecewise linear in u; a band's one threshold is its centre's up to the slope across the band
    for prior in (np.zeros_like(true), np.full_like(true, 50.0)):
        sm, info = fit_shift_map(v, u, gears, prior, hysteresis_mps=0.0)
        fitted = np.array(sm.upshift_speed_mps)
        assert np.all(np.abs(fitted - true) < 0.5), np.abs(fitted - true).max()
        assert all(all(row) for row in info["moved_knots"])


def test_shift_map_fit_keeps_the_prior_where_the_points_leave_a_gap():
    v = np.array([1.0, 1.5, 9.0, 9.5])
    u = np.full(4, 0.05)
    gears = np.array([1, 1, 2, 2])
    prior = np.full((1, len(demand_knots())), 4.0)
    sm, _ = fit_shift_map(v, u, gears, prior)
    assert sm.upshift_speed_mps[0][0] == 4.0  # inside the gap [1.5, 9]: every speed there separates as well
    sm, _ = fit_shift_map(v, u, gears, np.full_like(prior, 20.0))
    assert sm.upshift_speed_mps[0][0] == 9.0  # moved to the gap's edge
    assert sm.upshift_speed_mps[0][1] == 20.0  # no points in that band: the prior


def test_shift_map_hysteresis_holds_the_gear_inside_the_band():
    sm = ShiftMap((0.0, 1.0), ((5.0, 5.0), (10.0, 10.0)), hysteresis_mps=1.0)
    moving = np.ones(8, bool)
    v = np.array([4.0, 5.2, 4.8, 5.2, 5.6, 4.7, 4.4, 11.0])
    g = sm.gears(v, np.zeros(8), moving)
    # up past 5.5, down below 4.5 only; 11 m/s passes the second line too
    assert g.tolist() == [1, 1, 1, 1, 2, 2, 1, 3]
    moving[3] = False
    assert sm.gears(v, np.zeros(8), moving)[3] == 1


def test_charging_fit_recovers_known_thresholds_from_a_synthetic_optimum():
    rng = np.random.default_rng(5)
    soc = rng.uniform(0.0, 1.0, 5000)
    v = rng.uniform(0.0, 30.0 * MPH, 5000)
    eligible = rng.uniform(size=5000) < 0.7
    truth = PowerSplit(soc_low=0.25, soc_high=0.6, speed_limit_mps=12 * MPH)
    charging = truth.allowed(soc, v) & eligible
    th, agreement = fit_charging(soc, v, charging, eligible)
    assert agreement == 1.0
    assert th["soc_low"] == pytest.approx(0.25, abs=0.025)
    assert th["soc_high"] == pytest.approx(0.6, abs=0.025)
    assert th["speed_limit_mps"] == pytest.approx(12 * MPH, abs=0.5 * MPH)


def test_charging_fit_of_an_optimum_that_never_charges_never_allows_it():
    rng = np.random.default_rng(6)
    soc, v = rng.uniform(0, 1, 500), rng.uniform(0, 15, 500)
    th, agreement = fit_charging(soc, v, np.zeros(500, bool), np.ones(500, bool))
    assert agreement == 1.0
    assert not PowerSplit(**th).allowed(np.linspace(0, 1, 101)[:, None], np.linspace(0, 40, 101)[None, :]).any()


def test_motor_threshold_fit_recovers_a_known_threshold():
    a = np.linspace(-0.2, 0.8, 201)
    assert fit_motor_acceleration(a, a >= 0.3) == pytest.approx(0.3, abs=1.01 * (a[1] - a[0]))  # the spacing
    # motoring at every point: a threshold that keeps every point; where 0 is as good as any, 0 (the baseline)
    assert fit_motor_acceleration(a, np.ones_like(a, bool)) <= a.min()
    gap = np.concatenate([a[a < -0.1], a[a > 0.4]])
    assert fit_motor_acceleration(gap, gap > 0.0) == 0.0


def test_request_is_the_baseline_rules_when_charging_never_and_the_motor_always_may():
    split = PowerSplit(soc_low=0.0, soc_high=0.0, motor_min_accel_mps2=-np.inf)
    for T in (-3000.0, -100.0, 0.0, 100.0, 1500.0, 4000.0):
        for soc in (0.0, 0.4, 1.0):
            assert improved_request(split, T, soc, 2e7, 3.5e7, LIM, 3.0, 0.0, 5000.0) == \
                baseline_rules(T, soc, 2e7, 3.5e7, LIM)


def test_request_charges_the_excess_and_motors_only_on_hard_acceleration():
    split = PowerSplit(soc_low=0.3, soc_high=0.5, speed_limit_mps=10 * MPH, motor_min_accel_mps2=0.25)
    # low SOC, demand 800 N m below the engine's 2000 N m at the load fraction: pump the 1200 N m excess
    assert improved_request(split, 800.0, 0.1, 2e7, 3.5e7, LIM, 20.0, 0.0, 2000.0) == pytest.approx(-1200.0)
    # pump limit
    assert improved_request(split, 100.0, 0.1, 2e7, 3.5e7, LIM, 20.0, 0.0, 4000.0) == LIM.pump_min
    # SOC between the limits above 10 mph: no charging, and too little acceleration to motor
    assert improved_request(split, 800.0, 0.4, 2e7, 3.5e7, LIM, 20.0, 0.1, 2000.0) == 0.0
    # ... below 10 mph charging is allowed
    assert improved_request(split, 800.0, 0.4, 2e7, 3.5e7, LIM, 3.0, 0.1, 2000.0) < 0.0
    # hard acceleration at high SOC: the motor first
    assert improved_request(split, 800.0, 0.8, 2e7, 3.5e7, LIM, 20.0, 0.5, 2000.0) == 800.0
    # braking is the baseline rules' whatever the split says
    assert improved_request(split, -900.0, 0.4, 2e7, 3.5e7, LIM, 20.0, -1.0, 2000.0) == -900.0


def test_charge_share_puts_the_engine_at_the_load_fraction(hybrid_truck, fmtv_cycle):
    from hhv_nlp.models.engine_path import engine_points_and_shares

    cyc = fmtv_cycle.window(0, 200)
    gears = np.full(cyc.n_intervals, 3)
    T = charge_share(hybrid_truck, cyc, gears, 0.7)
    ok = T > 0
    assert ok.sum() > 20
    w_e, T_e, T_max, _, _ = engine_points_and_shares(hybrid_truck, cyc.v_mean[ok], cyc.accel[ok], T[ok])
    np.testing.assert_allclose(T_e[2], 0.7 * T_max[2], atol=1.0)
    assert not np.any(T[cyc.v_mean <= 1e-3])


def test_rules_file_round_trip_and_errors(tmp_path):
    rules = ImprovedRules(ShiftMap((0.1, 0.5), ((3.0, 4.0), (6.0, 8.0)), 0.8),
                          PowerSplit(0.2, 0.4, 3.0, 0.75, 0.1), {"result": "x"}, {"gear_points": 3})
    f = tmp_path / "r.yaml"
    write_rules(rules, f, "a header")
    assert read_rules(f, 3, "p.yaml: key 'rules'") == rules
    with pytest.raises(ProblemError, match=r"expected 3 lines \(the truck has 4 gears\)"):
        read_rules(f, 4, "p.yaml: key 'rules'")
    f.write_text(f.read_text().replace("- 6.0", "- 2.0"))
    with pytest.raises(ProblemError, match="at or above the previous gear's"):
        read_rules(f, 3, "p.yaml: key 'rules'")
    with pytest.raises(ProblemError, match="p.yaml: key 'rules': rules file .* does not exist"):
        read_rules(tmp_path / "none.yaml", 3, "p.yaml: key 'rules'")


def test_simulation_with_charging_allowed_charges_during_traction(hybrid_truck, fmtv_cycle):
    from hhv_nlp.control.extraction import stock_lines
    from hhv_nlp.simulate import simulate_hybrid

    cyc = fmtv_cycle.window(0, 300)
    sm = ShiftMap(demand_knots(), tuple(map(tuple, stock_lines(hybrid_truck, demand_knots()))), 1.0)
    never = ImprovedRules(sm, PowerSplit(0.0, 0.0, 0.0, 0.8, 0.0))
    always = replace(never, split=PowerSplit(1.0, 1.0, 0.0, 0.8, 0.0))
    r0 = simulate_hybrid(hybrid_truck, cyc, "adiabatic", 0.0, "improved_rules", rules=never)
    r1 = simulate_hybrid(hybrid_truck, cyc, "adiabatic", 0.0, "improved_rules", rules=always)
    ts0, ts1 = r0.timeseries, r1.timeseries
    traction_pumping = (ts1["pm_torque_nm"] < 0) & (ts1["engine_torque_nm"] > 100)
    assert traction_pumping.sum() > 10 and ((ts0["pm_torque_nm"] < 0) & (ts0["engine_torque_nm"] > 100)).sum() == 0
    # the engine works harder, and the books still close: fuel and energy balance in both runs
    assert r1.summary["engine_energy_kj"] > r0.summary["engine_energy_kj"]
    for r in (r0, r1):
        assert r.summary["trace_miss_intervals"] == 0
        assert abs(r.summary["energy_books_kj"]["closure_percent"]) < 0.1


@pytest.fixture(scope="module")
def small_dp_result(tmp_path_factory):
    """A DP run on the first 150 s written by ``hhv-nlp solve`` (a coarse grid: a few seconds)."""
    d = tmp_path_factory.mktemp("dp")
    prob = d / "dp.yaml"
    prob.write_text("name: dp_small\ntask: dp\npowertrain: hybrid\ncycle: fmtv\ncycle_window_s: [0, 150]\n"
                    "model:\n  accumulator: adiabatic\nsoc:\n  initial: 0.5\n  final: 0.5\n"
                    "solver:\n  soc_points: 51\n  stroke_points: 11\n")
    assert main(["solve", str(prob), "--out", str(d / "res"), "--quiet"]) == 0
    return prob, d / "res"


def test_extract_rules_command_writes_rules_the_simulator_reads(small_dp_result, tmp_path, capsys):
    prob, res = small_dp_result
    out = tmp_path / "rules.yaml"
    assert main(["extract-rules", str(res), "--out", str(out), "--problem", str(prob), "--no-calibrate",
                 "--quiet"]) == 0
    assert out.is_file() and (tmp_path / "rules_shift_map.png").is_file() and (tmp_path / "rules_modes.png").is_file()
    assert "rules written to" in capsys.readouterr().out
    sim = tmp_path / "sim.yaml"
    sim.write_text(f"name: sim\ntask: simulate\npowertrain: hybrid\ncycle: fmtv\ncycle_window_s: [0, 150]\n"
                   f"controller: improved_rules\nrules: {out.name}\nmodel:\n  accumulator: adiabatic\n")
    assert main(["solve", str(sim), "--out", str(tmp_path / "sim_res"), "--quiet"]) == 0
    s = json.loads((tmp_path / "sim_res" / "summary.json").read_text())
    assert s["controller"] == "improved_rules" and s["rules_sha256"] and s["fuel_kg"] > 0


def test_extract_rules_bad_input_exits_2_and_writes_nothing(small_dp_result, tmp_path, capsys):
    prob, res = small_dp_result
    out = tmp_path / "rules.yaml"
    cases = [
        ([str(tmp_path / "nowhere"), "--out", str(out), "--problem", str(prob)], "not a folder"),
        ([str(res), "--out", str(tmp_path / "rules.txt"), "--problem", str(prob)], "ending in .yaml"),
        ([str(res), "--out", str(tmp_path / "no" / "r.yaml"), "--problem", str(prob)], "does not exist"),
    ]
    changed = tmp_path / "changed.yaml"
    changed.write_text(prob.read_text().replace("[0, 150]", "[0, 140]"))
    cases.append(([str(res), "--out", str(out), "--problem", str(changed)], "has changed since the run"))
    for args, msg in cases:
        assert main(["extract-rules", *args, "--quiet"]) == 2
        err = capsys.readouterr().err
        assert msg in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == [changed]


def test_problem_with_improved_rules_needs_a_valid_rules_file(tmp_path, capsys):
    p = tmp_path / "p.yaml"
    p.write_text("name: p\ntask: simulate\npowertrain: hybrid\ncontroller: improved_rules\n")
    assert main(["validate", str(p)]) == 2
    assert "key 'rules': controller: improved_rules needs its rules file" in capsys.readouterr().err
    (tmp_path / "r.yaml").write_text("kind: improved_rules\nshift_map:\n  demand_fraction: [0.1]\n"
                                     "  upshift_speed_mps: [[1.0], [2.0]]\n")
    p.write_text(p.read_text() + "rules: r.yaml\n")
    assert main(["validate", str(p)]) == 2
    assert "expected 6 lines (the truck has 7 gears), got 2" in capsys.readouterr().err
    p.write_text(p.read_text().replace("improved_rules\n", "baseline_rules\n", 1))
    assert main(["validate", str(p)]) == 2
    assert "a rules file goes with controller: improved_rules" in capsys.readouterr().err


def test_rules_fitted_to_the_dp_beat_the_baseline_and_stay_below_the_dp(hybrid_truck, fmtv_cycle):
    """The stored rules (fitted to results/dp_benchmark, calibrated there) against the baseline rules at the DP's
    design, accumulator model and initial SOC, charge-neutral; the DP's own figure as the ceiling."""
    from hhv_nlp.simulate import simulate_hybrid

    dp = json.loads((ROOT / "results" / "dp_benchmark" / "summary.json").read_text())
    rules = read_rules(ROOT / "results" / "extracted_rules" / "dp_benchmark_rules.yaml", 7, "test")
    assert rules.source["problem_sha256"] == dp["problem_sha256"]
    assert dp["design"] == pytest.approx(rules.source["design"])
    kw = dict(fidelity=dp["accumulator_fidelity"], soc_initial=dp["soc_initial"])
    base = simulate_hybrid(hybrid_truck, fmtv_cycle, controller="baseline_rules", **kw).summary
    imp = simulate_hybrid(hybrid_truck, fmtv_cycle, controller="improved_rules", rules=rules, **kw).summary
    assert imp["charge_neutral_fuel_economy_mpg"] > base["charge_neutral_fuel_economy_mpg"]
    assert imp["charge_neutral_fuel_economy_mpg"] < dp["fuel_economy_mpg"]
