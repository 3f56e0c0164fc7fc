"""Backward-facing simulation over a drive cycle (task ``simulate``).

The cycle prescribes speed and grade; the road load gives the torque demand at the transfer case; the
controller chooses the gear (and, for the hybrid, the PM command); the engine operating point and fuel follow
from the models. Per-gear quantities are evaluated on whole arrays (all gears x all intervals) and only the
shift logic, which has memory, runs as a loop over time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from hhv_nlp.control.shift import map_gears_feasible, select_gears
from hhv_nlp.cycle_summary import base_summary, design_dict, shift_count, timeseries_frame
from hhv_nlp.cycles import Cycle
from hhv_nlp.energy_books import books
from hhv_nlp.models import interval
from hhv_nlp.models.engine_path import engine_points_and_shares, gear_feasibility, neutral_point, neutral_wins
from hhv_nlp.models.powertrain import Truck
from hhv_nlp.results import Results


@dataclass
class EnginePart:
    """Engine side of a run: gear, operating point and fuel per interval."""

    gears: np.ndarray
    w_e: np.ndarray
    T_e: np.ndarray
    fuel_rate: np.ndarray
    miss: np.ndarray
    deficit: np.ndarray
    moving: np.ndarray
    share: np.ndarray  # propshaft torque the engine path delivers [N m] (the brakes take the rest)


def engine_part(truck: Truck, cycle: Cycle, T_prop_engine: np.ndarray, neutral: bool = False,
                map_gears: np.ndarray | None = None) -> EnginePart:
    """Gears by the stock schedule (or ``map_gears``, a shift map's, where they can deliver) and the engine
    operating point for the propshaft torque the engine must deliver (below the engine path's lowest share the
    brakes take the rest); ``neutral``: the hybrid's rules may put the transmission in neutral
    (``truck.neutral_while_moving``)."""
    N = cycle.n_intervals
    w_e, T_e, T_max, w_in, shares = engine_points_and_shares(truck, cycle.v_mean, cycle.accel, T_prop_engine)
    feasible = gear_feasibility(truck, w_e, T_e, T_max, w_in)
    moving = cycle.v_mean > 1e-3
    pedal = np.where(T_max > 0, np.maximum(T_e, 0.0) / np.maximum(T_max, 1e-6), 2.0)
    if map_gears is None:
        gears = select_gears(truck, moving, w_in, pedal, feasible)
    else:
        gears = map_gears_feasible(map_gears, feasible)
    idx = gears - 1, np.arange(N)
    we, Te, Tm = w_e[idx], T_e[idx], T_max[idx]
    miss = (Te > Tm + 1e-9) & moving
    deficit = np.where(miss, Te - Tm, 0.0)
    Te = np.minimum(Te, Tm)
    fuel_rate = truck.engine.fuel_rate(we, Te, truck.engine_scale)
    share = shares[idx]
    gears = np.where(moving, gears, 0)
    if neutral:
        # the rules' neutral (the paper's motor-only launch), by the DP's rule against the schedule's gear; the
        # schedule's gear returns with the engine's next share
        w_n, T_n, f_n = neutral_point(truck)
        neutral = neutral_wins(truck, cycle.v_mean, T_prop_engine, fuel_rate)
        gears, share = np.where(neutral, 0, gears), np.where(neutral, 0.0, share)
        we, Te, fuel_rate = np.where(neutral, w_n, we), np.where(neutral, T_n, Te), np.where(neutral, f_n, fuel_rate)
    return EnginePart(gears, we, Te, fuel_rate, miss, deficit, moving, share)


def engine_summary(truck: Truck, cycle: Cycle, e: EnginePart, F: np.ndarray) -> dict:
    dt = cycle.dt
    fuel_kg = float(np.sum(e.fuel_rate * dt)) / 1e3
    wheel_energy = F * cycle.v_mean * dt
    e_engine = float(np.sum(e.w_e * e.T_e * dt))
    out = base_summary(truck, cycle, fuel_kg)
    out.update({
        "braking_energy_kj": float(np.sum(np.maximum(-wheel_energy, 0.0))) / 1e3,
        "traction_energy_kj": float(np.sum(np.maximum(wheel_energy, 0.0))) / 1e3,
        "engine_energy_kj": e_engine / 1e3,
        "mean_bsfc_g_kwh": float(fuel_kg * 1e3 / (e_engine / 3.6e6)) if e_engine > 0 else float("inf"),
        "trace_miss_intervals": int(np.sum(e.miss)),
        "max_torque_deficit_nm": float(np.max(e.deficit)) if len(e.deficit) else 0.0,
        "shifts": shift_count(e.gears, e.moving),
    })
    return out


def simulate_conventional(truck: Truck, cycle: Cycle, problem_name: str = "", quiet: bool = True) -> Results:
    """Conventional truck with the stock shift schedule; returns the schema of DESIGN §5."""
    t0 = time.perf_counter()
    c = interval.conditions(truck, cycle)
    F = c.wheel_force_n
    e = engine_part(truck, cycle, c.T_req)
    brake_power = interval.friction_brake_power(truck, F, cycle.v_mean, 0.0, e.share)
    ts = timeseries_frame(cycle, gears=e.gears, w_e=e.w_e, T_e=e.T_e, fuel_rate=e.fuel_rate,
                          brake_power=brake_power)
    summary = engine_summary(truck, cycle, e, F)
    summary.update(books(truck, cycle, fuel_rate_g_s=e.fuel_rate, gears=e.gears, w_e=e.w_e, T_e=e.T_e,
                         T_eng_prop=e.share, brake_power_w=brake_power))
    summary.update({
        "friction_brake_energy_kj": float(np.sum(brake_power * cycle.dt)) / 1e3,
        "regenerated_energy_kj": 0.0,
        "solver": {"name": "backward simulation", "status": "ok", "iterations": 0, "build_seconds": 0.0,
                   "solve_seconds": time.perf_counter() - t0},
    })
    return Results(task="simulate", problem_name=problem_name, summary=summary, timeseries=ts)


def simulate_hybrid(truck: Truck, cycle: Cycle, fidelity: str = "thermal", soc_initial: float = 0.0,
                    controller: str = "baseline_rules", problem_name: str = "", quiet: bool = True,
                    T_initial_k: float | None = None, rules=None) -> Results:
    """Hybrid truck with a rule-based controller over the cycle (backward-facing, accumulator forward in time).

    Pass 1 (loop over time): the rules ask for a PM torque, the displacement that gives it at the interval's mean
    pressure difference is found, the accumulator moves over the interval with that displacement held (the
    interval model's trapezoidal rule, :mod:`hhv_nlp.models.interval`), and the displacement is reduced by
    regula falsi / bisection where SOC would leave [0, 1] or the pressure would pass
    its limit. The PM torque delivered is taken at the interval's mean pressure difference (torque is linear in
    it). Pass 2 (vectorised): the engine meets what is left, with the stock shift schedule.

    ``controller``: ``baseline_rules`` (paper §6), or ``improved_rules`` with ``rules`` an
    :class:`~hhv_nlp.control.improved_rules.ImprovedRules` (paper §8): its shift map chooses the gears before
    pass 1 (they depend on the driver's demand alone), and its charging rule may turn a positive demand into a
    pumping request.
    """
    from hhv_nlp.control.improved_rules import charge_share, demand_fraction, improved_request
    from hhv_nlp.control.rules import PMLimits, baseline_rules
    from hhv_nlp.hybrid_step import (
        delta_p,
        initial_state,
        integrate,
        pm_limits,
        shaft_to_prop,
        stroke_for_request,
    )
    from hhv_nlp.models import accumulator as acc
    from hhv_nlp.models import pump_motor as pm

    if controller not in ("baseline_rules", "improved_rules"):
        raise ValueError(f"unknown controller {controller!r}")
    if (controller == "improved_rules") != (rules is not None):
        raise ValueError("the improved rules need their rules (and only they)")
    t0 = time.perf_counter()
    N = cycle.n_intervals
    ad = truck.accumulator
    c = interval.conditions(truck, cycle)
    F, T_req, ratio, pm_gear, w_pm = c.wheel_force_n, c.T_req, c.ratio, c.box, c.w_pm
    s = initial_state(truck, fidelity, float(acc.specific_volume_from_soc(ad, soc_initial)), T_initial_k)
    s0 = s
    v_full, v_empty = acc.soc_bounds_volume(ad)
    cols = {k: np.zeros(N) for k in ("pm_torque_nm", "pm_displacement_fraction", "accumulator_pressure_pa",
                                     "reservoir_pressure_pa", "gas_temperature_k", "gas_specific_volume_m3_kg",
                                     "soc", "pm_prop_torque", "hyd_energy_in", "fluid_out")}
    moving = c.moving
    map_gears = T_charge = None
    if rules is not None:
        map_gears = rules.shift_map.gears(cycle.v_mean, demand_fraction(truck, T_req, c.w_prop), moving)
        # the charging rule's engine share; no work for rules that never charge (the request never asks then)
        T_charge = (charge_share(truck, cycle, map_gears, rules.split.engine_load_fraction)
                    if rules.split.may_charge else np.zeros(N))
    report_every = max(N // 10, 1)
    for k in range(N):
        p_a, p_r, dp = delta_p(truck, s)
        soc = _soc(ad, s.v)
        cols["accumulator_pressure_pa"][k] = p_a
        cols["reservoir_pressure_pa"][k] = p_r
        cols["gas_temperature_k"][k] = s.T
        cols["gas_specific_volume_m3_kg"][k] = s.v
        cols["soc"][k] = soc
        xp = xm = 0.0
        nxt = s
        if moving[k] and ratio[k] > 0:
            lim = PMLimits(*pm_limits(truck, w_pm[k], ratio[k], dp))
            if rules is None:
                request = baseline_rules(T_req[k], soc, p_a, truck.max_pressure_pa, lim)
            else:
                request = improved_request(rules.split, T_req[k], soc, p_a, truck.max_pressure_pa, lim,
                                           cycle.v_mean[k], cycle.accel[k], T_charge[k])
            if request != 0.0:
                xp, xm = stroke_for_request(truck, fidelity, s, request, ratio[k], w_pm[k], cycle.dt[k])
                nxt = integrate(truck, fidelity, s, xp, xm, w_pm[k], cycle.dt[k])
                if not _within_limits(truck, nxt, v_full, v_empty):
                    xp, xm, nxt = _limit_displacement(truck, fidelity, s, nxt, xp, xm, w_pm[k], cycle.dt[k],
                                                      v_full, v_empty)
        T_sh = 0.0
        if xp + xm > 0:
            dp_end = delta_p(truck, nxt)[2]
            dp_mean = 0.5 * (dp + dp_end)
            T_sh = float(pm.shaft_torque(truck.pm, truck.pm_displacement_m3, xp, xm, w_pm[k], dp_mean))
            if xp > 0 and T_sh <= 0.0:
                # limited to a stroke where the losses exceed the motor torque: declutch instead of dragging
                xp = xm = 0.0
        if xp + xm > 0:
            cols["pm_torque_nm"][k] = T_sh
            cols["pm_displacement_fraction"][k] = xp - xm
            cols["pm_prop_torque"][k] = shaft_to_prop(truck, T_sh, ratio[k])
            cols["hyd_energy_in"][k] = float(interval.hydraulic_energy_in(truck, s.v, nxt.v, dp, dp_end))
            cols["fluid_out"][k] = float(interval.fluid_energy_out(truck, s.v, nxt.v, dp, dp_end))
        else:
            nxt = integrate(truck, fidelity, s, 0.0, 0.0, 0.0, cycle.dt[k]) if fidelity == "thermal" else s
        s = nxt
        if not quiet and (k + 1) % report_every == 0:
            print(f"  simulate: {k + 1}/{N} intervals, SOC {float(acc.soc_from_specific_volume(ad, s.v)):.3f}")
    T_eng = T_req - cols["pm_prop_torque"]
    e = engine_part(truck, cycle, T_eng, neutral=True, map_gears=map_gears)
    brake_power = interval.friction_brake_power(truck, F, cycle.v_mean, cols["pm_prop_torque"], e.share)
    pm_power = cols["pm_torque_nm"] * w_pm
    soc_final = _soc(ad, s.v)
    ts = timeseries_frame(cycle, gears=e.gears, w_e=e.w_e, T_e=e.T_e, fuel_rate=e.fuel_rate, brake_power=brake_power,
                          pm_speed_rad_s=np.where(cols["pm_displacement_fraction"] != 0, w_pm, 0.0),
                          pm_torque_nm=cols["pm_torque_nm"],
                          pm_displacement_fraction=cols["pm_displacement_fraction"], pm_gear=pm_gear,
                          accumulator_pressure_pa=cols["accumulator_pressure_pa"],
                          reservoir_pressure_pa=cols["reservoir_pressure_pa"],
                          gas_temperature_k=cols["gas_temperature_k"],
                          gas_specific_volume_m3_kg=cols["gas_specific_volume_m3_kg"], soc=cols["soc"])
    summary = engine_summary(truck, cycle, e, F)
    summary.update(books(truck, cycle, fuel_rate_g_s=e.fuel_rate, gears=e.gears, w_e=e.w_e, T_e=e.T_e,
                         T_eng_prop=e.share, brake_power_w=brake_power,
                         T_pm_prop=cols["pm_prop_torque"], fluid_energy_out_j=cols["fluid_out"]))
    dt = cycle.dt
    regen = float(np.sum(cols["hyd_energy_in"])) / 1e3
    E0 = float(acc.stored_exergy(ad, truck.thermal, s0.v, s0.T))
    E1 = float(acc.stored_exergy(ad, truck.thermal, s.v, s.T))
    corr = charge_neutral_correction(summary, E0 - E1, regen, float(np.sum(np.maximum(-pm_power, 0) * dt)) / 1e3)
    p_all = np.append(cols["accumulator_pressure_pa"], delta_p(truck, s)[0])
    summary.update({
        "design": design_dict(truck),
        "accumulator_fidelity": fidelity,
        "controller": controller,
        "soc_initial": soc_initial,
        "soc_final": soc_final,
        "soc_min": float(min(cols["soc"].min(), soc_final)),
        "soc_max": float(max(cols["soc"].max(), soc_final)),
        "max_accumulator_pressure_bar": float(p_all.max()) / 1e5,
        "precharge_pressure_bar": float(acc.precharge_pressure(ad, truck.thermal)) / 1e5,
        "friction_brake_energy_kj": float(np.sum(brake_power * dt)) / 1e3,
        "regenerated_energy_kj": regen,
        "pm_motoring_energy_kj": float(np.sum(np.maximum(pm_power, 0) * dt)) / 1e3,
        "pm_pumping_energy_kj": float(np.sum(np.maximum(-pm_power, 0) * dt)) / 1e3,
        "final_gas_temperature_k": s.T,
        **corr,
        "solver": {"name": f"backward simulation, {controller.replace('_', ' ')}", "status": "ok", "iterations": 0,
                   "build_seconds": 0.0, "solve_seconds": time.perf_counter() - t0},
    })
    return Results(task="simulate", problem_name=problem_name, summary=summary, timeseries=ts)


def _limit_displacement(truck: Truck, fidelity: str, s0, s1, xp: float, xm: float, w: float, dt: float,
                        v_full: float, v_empty: float):
    """Largest fraction of the displacement that keeps the accumulator within SOC [0, 1] and the pressure limit.

    Regula falsi (Illinois) on the end-of-interval gas volume against the bound it crossed, then a final
    bisection guard for the pressure limit. Returns (x_plus, x_minus, end state).
    """
    from hhv_nlp.hybrid_step import integrate

    def end(frac):
        return integrate(truck, fidelity, s0, xp * frac, xm * frac, w, dt)

    v_lim = v_empty if s1.v > s0.v else v_full
    a, fa = 1e-6, end(1e-6).v - v_lim
    b, fb = 1.0, s1.v - v_lim
    best_frac, best = 0.0, None
    if fa * fb < 0:
        side = 0
        for _ in range(30):
            c = b - fb * (b - a) / (fb - fa)
            sc = end(c)
            fc = sc.v - v_lim
            if _within_limits(truck, sc, v_full, v_empty) and c > best_frac:
                best_frac, best = c, sc
            if abs(fc) < 1e-12 * v_lim:
                break
            if fc * fb > 0:
                b, fb = c, fc
                if side == -1:
                    fa *= 0.5
                side = -1
            else:
                a, fa = c, fc
                if side == 1:
                    fb *= 0.5
                side = 1
    if best is None or best_frac < 1e-3:  # pressure-limited or no bracket: plain bisection
        lo, hi = 0.0, 1.0
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            trial = end(mid)
            if _within_limits(truck, trial, v_full, v_empty):
                lo, best_frac, best = mid, mid, trial
            else:
                hi = mid
    if best is None:
        return 0.0, 0.0, integrate(truck, fidelity, s0, 0.0, 0.0, 0.0, dt) if fidelity == "thermal" else s0
    return xp * best_frac, xm * best_frac, best


def _soc(ad, v: float) -> float:
    """SOC of a state inside [v_full, v_empty]; round-off (below 1e-12) at the bounds is clipped, nothing else."""
    from hhv_nlp.models import accumulator as acc

    soc = float(acc.soc_from_specific_volume(ad, v))
    return min(max(soc, 0.0), 1.0) if -1e-12 < soc < 1.0 + 1e-12 else soc


def _within_limits(truck: Truck, s, v_full: float, v_empty: float) -> bool:
    from hhv_nlp.models import gas

    return v_full <= s.v <= v_empty and float(gas.pressure(s.T, s.v)) <= truck.max_pressure_pa


def charge_neutral_correction(summary: dict, stored_drop_j: float, regen_kj: float, pumping_kj: float) -> dict:
    """Fuel economy corrected to a charge-neutral run.

    If the accumulator ends with less (more) stored work than it started with, the engine would have had to put
    it back (could have saved it). The drop of stored exergy ``stored_drop_j`` (gas and foam, relative to
    ambient) is charged at the run's own cost of charging: the engine's mean BSFC divided by the mean pumping
    efficiency observed in the run (hydraulic energy into the gas / mechanical energy absorbed by the PM;
    0.85 when the run never pumped). The raw figures stay in the summary beside the corrected ones.
    """
    bsfc = summary["mean_bsfc_g_kwh"]
    eta = regen_kj / pumping_kj if pumping_kj > 1.0 else 0.85
    eta = min(max(eta, 0.3), 1.0)
    extra_g = stored_drop_j / 3.6e6 * bsfc / eta
    fuel_kg = summary["fuel_kg"] + extra_g / 1e3
    mpg = summary["fuel_economy_mpg"] * summary["fuel_kg"] / fuel_kg if fuel_kg > 0 else float("inf")
    return {"stored_exergy_change_kj": -stored_drop_j / 1e3, "charge_neutral_fuel_kg": fuel_kg,
            "charge_neutral_fuel_economy_mpg": mpg, "charge_correction_pumping_efficiency": eta}
