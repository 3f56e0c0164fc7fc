"""The engine path's one rule (hhv_nlp/models/engine_path.py): lowest share, fuel cut on overrun with the
closed-throttle torque, neutral while moving, best gear; the same fuel in the simulation and the DP."""

import copy

import casadi as ca
import numpy as np
import pytest

from hhv_nlp.cycle_summary import shift_count
from hhv_nlp.models import interval
from hhv_nlp.models.driveline import transmit
from hhv_nlp.models.engine_path import best_gear, engine_points_and_shares, lowest_share, neutral_point
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.simulate import engine_part, simulate_conventional, simulate_hybrid


def truck_with(vehicle, engine_scale=None, **keys):
    v = copy.deepcopy(vehicle)
    for dotted, value in keys.items():
        group, key = dotted.split("__")
        v[group][key] = value
    design = dict(v["design"]) if engine_scale is None else dict(v["design"], engine_scale=engine_scale)
    return build_truck(v, design)


@pytest.mark.parametrize("cut", [False, True])
def test_best_gear_is_never_worse_than_the_stock_schedule(fmtv_vehicle, fmtv_cycle, cut):
    """Per interval of the duty cycle, the best gear's fuel (the DP's and the NLPs' engine path) is at most the
    stock schedule's (the simulation's): both are evaluated by the same rule on the same candidates."""
    t = truck_with(fmtv_vehicle, 1.0, engine__fuel_cut_overrun=cut)
    c = fmtv_cycle
    ic = interval.conditions(t, c)
    stock = engine_part(t, c, ic.T_req)
    rate, _ = best_gear(t, c.v_mean, c.accel, ic.T_req)
    rate = np.where(ic.moving, rate, interval.idle_fuel_rate(t))
    assert np.all(rate <= stock.fuel_rate + 1e-12)
    assert np.sum(rate * c.dt) < np.sum(stock.fuel_rate * c.dt)


def test_fuel_cut_chord_and_closed_throttle(fmtv_vehicle):
    """With fuel cut the fuel falls linearly from the zero-load fuel at zero torque to zero at the closed-throttle
    torque (numeric and symbolic alike); without, the engine never holds less than zero torque."""
    t = truck_with(fmtv_vehicle, engine__fuel_cut_overrun=True)
    eng, s = t.engine, t.engine_scale
    w = 180.0
    T_ct = float(eng.closed_throttle_torque(w, s))
    off = truck_with(fmtv_vehicle).engine
    m0 = float(off.fuel_rate(w, 0.0, s))
    assert T_ct < 0 and float(eng.min_torque(w, s)) == T_ct
    # away from the join (|T| >> OVERRUN_EPS_NM) the chord and the map, to the join's eps^2 / (4 |T|) in torque
    assert float(eng.fuel_rate(w, T_ct, s)) == pytest.approx(0.0, abs=1e-12)
    assert float(eng.fuel_rate(w, 0.5 * T_ct, s)) == pytest.approx(0.5 * m0, rel=1e-4)
    assert float(eng.fuel_rate(w, 250.0, s)) == pytest.approx(float(off.fuel_rate(w, 250.0, s)), rel=1e-4)
    ws, Ts = ca.SX.sym("w"), ca.SX.sym("T")
    f = ca.Function("f", [ws, Ts], [eng.fuel_rate(ws, Ts, s)])
    for T in (0.3 * T_ct, 0.9 * T_ct, -1.0, 0.0, 1.0, 250.0):
        assert float(f(w, T)) == pytest.approx(float(eng.fuel_rate(w, T, s)), rel=1e-12)
    assert float(off.min_torque(w, s)) == 0.0
    assert float(off.fuel_rate(w, -50.0, s)) == pytest.approx(float(off.fuel_rate(w, 0.0, s)), rel=1e-12)


def test_fuel_cut_join_is_smooth_and_close_to_the_kinked_model(fmtv_vehicle):
    """Around zero torque the fuel-cut fuel is the kinked model (the map above zero, the chord below) to within
    |m_T - c| eps / 2, and its slope changes continuously (C1: no jump between neighbouring torques, unlike the
    kinked model's jump from the chord's slope c to the map's m_T); the rounded direction switch likewise."""
    from hhv_nlp.models.driveline import required_input, rounded_required_input, rounded_transmit

    eng = truck_with(fmtv_vehicle, engine__fuel_cut_overrun=True).engine
    off = truck_with(fmtv_vehicle).engine
    s, eps = 1.0, eng.OVERRUN_EPS_NM
    for w in (80.0, 180.0, 260.0):
        T_ct = float(eng.closed_throttle_torque(w, s))
        m0 = float(off.fuel_rate(w, 0.0, s))
        c = m0 / -T_ct
        h = 1e-3
        m_T = (float(off.fuel_rate(w, h, s)) - m0) / h
        T = np.linspace(-5 * eps, 5 * eps, 201)
        kinked = np.where(T >= 0, off.fuel_rate(w, np.maximum(T, 0.0), s), m0 + c * T)
        assert np.max(np.abs(eng.fuel_rate(w, T, s) - kinked)) <= abs(m_T - c) * eps / 2 + 1e-9
        slope = np.diff(eng.fuel_rate(w, T, s)) / np.diff(T)
        assert np.max(np.abs(np.diff(slope))) < 0.2 * abs(m_T - c) + 1e-9
        assert slope[0] == pytest.approx(c, rel=0.05) and slope[-1] == pytest.approx(m_T, rel=0.05)
    T = np.linspace(-10.0, 10.0, 201)
    exact, rounded = required_input(T, 2.0, 0.95), rounded_required_input(T, 2.0, 0.95)
    assert np.max(np.abs(rounded - exact)) <= (1 / 0.95 - 0.95) / 2.0 * 1.0 + 1e-12
    assert np.max(np.abs(np.diff(np.diff(rounded) / np.diff(T)))) < 0.2 * (1 / 0.95 - 0.95) / 2.0
    T_in = np.linspace(-600.0, -0.5, 50)  # the absorbing side, where lowest_share inverts it
    np.testing.assert_allclose(rounded_required_input(rounded_transmit(T_in, 2.0, 0.95), 2.0, 0.95), T_in,
                               rtol=1e-12, atol=1e-9)


def test_lowest_share_puts_the_engine_at_its_minimum_torque(fmtv_vehicle):
    """At the lowest share of a locked gear the engine torque (accessories and inertia included) is the closed-throttle
    torque with fuel cut, zero without (or the share is zero where the accessories need more than the inertia
    gives); in the converter gear the share is zero."""
    c_v, a = np.array([8.0, 12.0, 15.0]), np.array([-1.0, -0.2, 0.0])
    for cut in (True, False):
        t = truck_with(fmtv_vehicle, engine__fuel_cut_overrun=cut)
        dl, eng = t.driveline, t.engine
        w_prop, alpha = dl.propshaft_speed(c_v), dl.propshaft_speed(a)
        for g in (4, 5, 6):
            floor = lowest_share(t, g, w_prop, alpha)
            w_e, T_e = dl.engine_point_in_gear(w_prop, alpha, floor, g, eng.idle_speed_rad_s, t.accessory_power_w,
                                               absorbs=cut)
            if cut:  # through the rounded direction switch and its exact inverse
                np.testing.assert_allclose(T_e, eng.closed_throttle_torque(w_e, t.engine_scale), rtol=1e-9)
                assert np.all(floor < 0)
            else:
                assert np.all(floor >= 0)
                assert np.all((np.abs(T_e) < 1e-9) | (floor == 0))
        assert np.all(lowest_share(t, 1, w_prop, alpha) == 0)


def test_simulation_and_dp_evaluate_the_same_fuel_on_the_same_trajectory(fmtv_vehicle, fmtv_cycle):
    """The rules' run (fuel cut and neutral on): its fuel per interval is what the DP's engine path gives for the
    same PM torque in the same gear (or neutral), and the DP's best over the gears is never more."""
    t = truck_with(fmtv_vehicle, engine__fuel_cut_overrun=True, transmission__neutral_while_moving=True)
    c = fmtv_cycle
    r = simulate_hybrid(t, c, "adiabatic", 0.0)
    ts = r.timeseries
    ic = interval.conditions(t, c)
    T_pm = np.where(ic.ratio > 0, transmit(ts.pm_torque_nm.to_numpy(), np.maximum(ic.ratio, 1e-9),
                                          t.pm.box_efficiency), 0.0)
    share = ic.T_req - T_pm
    w_e, T_e, _, _, _ = engine_points_and_shares(t, c.v_mean, c.accel, share)
    gear = ts.gear.to_numpy()
    cols = np.arange(c.n_intervals)
    f_gear = t.engine.fuel_rate(w_e[np.maximum(gear, 1) - 1, cols], T_e[np.maximum(gear, 1) - 1, cols],
                                t.engine_scale)
    f_dp_rule = np.where(gear > 0, f_gear, float(neutral_point(t)[2]))
    np.testing.assert_allclose(ts.fuel_rate_g_s.to_numpy(), f_dp_rule, rtol=1e-12)
    assert ((gear == 0) & ic.moving).sum() > 50  # the rules use neutral
    best, _ = best_gear(t, c.v_mean, c.accel, share)
    best = np.where(ic.moving, best, float(neutral_point(t)[2]))
    assert np.all(best <= f_dp_rule + 1e-12)


def test_engine_drag_takes_braking_from_the_brakes(fmtv_vehicle, fmtv_cycle):
    """With fuel cut the dragged engine absorbs part of the braking: the brakes dissipate less, the books close,
    and no fuel is burnt where the engine sits at closed throttle."""
    off = simulate_conventional(truck_with(fmtv_vehicle, 1.0), fmtv_cycle).summary
    t = truck_with(fmtv_vehicle, 1.0, engine__fuel_cut_overrun=True)
    on = simulate_conventional(t, fmtv_cycle)
    s = on.summary
    assert s["friction_brake_energy_kj"] < 0.8 * off["friction_brake_energy_kj"]
    assert s["fuel_kg"] < off["fuel_kg"]
    assert abs(s["energy_books_kj"]["closure_percent"]) < 0.1
    ts = on.timeseries
    T_ct = t.engine.closed_throttle_torque(ts.engine_speed_rad_s.to_numpy(), t.engine_scale)
    at_ct = np.abs(ts.engine_torque_nm.to_numpy() - T_ct) < 1e-6
    assert at_ct.sum() > 50
    assert np.all(ts.fuel_rate_g_s.to_numpy()[at_ct] < 1e-9)


def test_shift_count_counts_engagements():
    moving = np.array([1, 1, 1, 1, 0, 1, 1, 1], bool)
    gears = np.array([1, 2, 0, 2, 0, 2, 3, 0])
    # 1->2, 0->2 (engagement); 2->0 not counted; the stop is skipped (2 .. 2); 2->3
    assert shift_count(gears, moving) == 3
