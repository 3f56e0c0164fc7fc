"""Performance requirements (paper Table 2) as NLPs, with independent cross-checks.

Acceleration (task ``acceleration``): minimum time from standstill to a target speed (45 mph; 25 mph reported
on the way), posed in the *speed domain*: speed is the independent variable, time is a state with
dt/dv = 1/a, and every gear is a phase whose end speed (the shift point) is a decision variable. The torque
converter launches in 1st gear (an algebraic engine speed per node matches pump and engine torque), locked
gears carry the engine inertia, each upshift interrupts the engine torque for ``shift_time_s`` (the
post-transmission PM keeps driving through it). With a charged accumulator the PM assists through its
two-speed box; the box ratio changes at a fixed speed, which splits a phase at a fixed boundary. Minimum time
is the final value of the time state. Cross-check: a forward full-throttle simulation in the time domain that
shifts where the next gear pulls harder.

Gradeability (task ``gradeability``): the highest speed at which the engine alone holds a steady speed on a
grade, for each gear an NLP (max v subject to available force >= road load, engine speed limits); the best
gear wins. Cross-check: a bracketing root-find of the force balance.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from hhv_nlp.cycles import MPH
from hhv_nlp.models import accumulator as acc
from hhv_nlp.models import gas, interval
from hhv_nlp.models import pump_motor as pm
from hhv_nlp.models.driveline import (
    converter_match,
    engine_speed_locked,
    gear_equivalent_mass,
    transmit,
    wheel_force_from_turbine,
)
from hhv_nlp.models.powertrain import Truck
from hhv_nlp.models.traction import engine_net_torque, excess_force, locked_gear_speed_range, resistance_force
from hhv_nlp.ocp.ipopt import SolverFailure, solve_opti
from hhv_nlp.ocp.transcription import collocation_defects

# ---------------------------------------------------------------------------------------------- shared physics
PM_MIN_STROKE = 0.3  # a PM that drives works between 30 % and full stroke; below that it is declutched
# an acceleration NLP more than this above the forward run of its final gear stopped in a local minimum
SIMULATION_SLACK = 1e-3
RETRY = {"mu_strategy": "adaptive"}  # IPOPT's setting for the second try of an acceleration NLP


def pm_force(truck: Truck, x, v, ratio: float, dp):
    """(tractive force [N], flow out of the accumulator [m^3/s]) of the engaged PM motoring at fraction ``x``.

    Phases where the PM does not drive have no PM at all (declutched), so no engagement switch is needed here.
    """
    dl = truck.driveline
    w_pm = ratio * dl.propshaft_speed(v)
    T_prop = interval.pm_propshaft_torque(truck, x, 0.0 * x, 1.0, w_pm, dp, ratio)
    q = pm.flow_out(truck.pm, truck.pm_displacement_m3, x, 0.0 * x, w_pm, dp, 1.0)
    F = transmit(T_prop, dl.final_drive_ratio, dl.final_drive_efficiency) / dl.wheel_radius_m
    return F, q


def delta_p(truck: Truck, vg, T):
    return truck.pressure_difference(vg, T)


def box_ratio_at(truck: Truck, v: float) -> float:
    ratio, _, _ = pm.box_selection(truck.pm, truck.pm_displacement_m3, truck.driveline.propshaft_speed(v),
                                   truck.pm_gear_ratio)
    return float(ratio)


def box_switch_speed(truck: Truck) -> float:
    """Vehicle speed [m/s] at which the PM box leaves the high ratio."""
    dl = truck.driveline
    w_lim = pm.max_speed(truck.pm, truck.pm_displacement_m3)
    return w_lim / (truck.pm_gear_ratio * dl.final_drive_ratio) * dl.wheel_radius_m


def box_off_speed(truck: Truck) -> float:
    dl = truck.driveline
    return pm.max_speed(truck.pm, truck.pm_displacement_m3) / dl.final_drive_ratio * dl.wheel_radius_m


# ------------------------------------------------------------------------------- forward full-throttle run
def converter_engine_speed(truck: Truck, v: float, u: float = 1.0) -> float:
    """Engine speed [rad/s] of the open converter at full throttle (root of the pump-torque balance)."""
    dl, e = truck.driveline, truck.engine
    w_t = float(engine_speed_locked(dl, v, 1))
    lo = max(e.idle_speed_rad_s, w_t / dl.converter.max_speed_ratio)
    hi = e.high_idle_speed_rad_s

    def res(w):
        return float(converter_match(dl, v, w, engine_net_torque(truck, w, u), 1)[0])

    if res(lo) >= 0:
        return lo
    if res(hi) < 0:
        return hi
    return brentq(res, lo, hi, xtol=1e-10)


def engine_force(truck: Truck, v: float, gear: int) -> tuple[float, float, float]:
    """Full-throttle tractive force [N], engine speed and brake torque in ``gear`` at speed ``v`` (numeric)."""
    dl, e = truck.driveline, truck.engine
    if gear in dl.converter_gears:
        w = converter_engine_speed(truck, v)
        _, T_t, _ = converter_match(dl, v, w, engine_net_torque(truck, w), gear)
        return float(wheel_force_from_turbine(dl, max(float(T_t), 0.0), gear)), w, float(e.max_torque(
            w, truck.engine_scale))
    w = float(engine_speed_locked(dl, v, gear))
    if w < e.idle_speed_rad_s or w > e.high_idle_speed_rad_s:
        return 0.0, w, 0.0
    T_net = max(float(engine_net_torque(truck, w)), 0.0)
    return float(wheel_force_from_turbine(dl, T_net, gear)), w, float(e.max_torque(w, truck.engine_scale))


@dataclass
class Trace:
    time_s: list = field(default_factory=list)
    speed_mps: list = field(default_factory=list)
    gear: list = field(default_factory=list)
    engine_speed_rad_s: list = field(default_factory=list)
    engine_torque_nm: list = field(default_factory=list)
    pm_force_n: list = field(default_factory=list)
    soc: list = field(default_factory=list)


def full_throttle_simulation(truck: Truck, v_target: float, soc0: float, fidelity: str, shift_time_s: float,
                             use_pm: bool, dt: float = 0.005, t_max: float = 200.0) -> dict:
    """Forward simulation at full throttle (PM at full stroke while the accumulator holds fluid).

    Upshifts when the next gear gives at least the current tractive force (the max-acceleration rule) or the
    engine reaches high idle, but never into a gear it does not need (the current gear reaches the target speed
    below rated engine speed); each shift interrupts the engine torque for ``shift_time_s``. Heun's method.
    """
    dl = truck.driveline
    ad = truck.accumulator
    vg = float(acc.specific_volume_from_soc(ad, soc0))
    T = truck.thermal.ambient_temperature_k
    v, t, gear, shift_left = 0.0, 0.0, 1, 0.0
    v_full, v_empty = acc.soc_bounds_volume(ad)
    tr = Trace()
    shifts = []
    crossing = {}

    def accel(v, vg, T, gear, shifting):
        F_e, w, Tm = (0.0, 0.0, 0.0) if shifting else engine_force(truck, v, gear)
        F_p, q = 0.0, 0.0
        ratio = box_ratio_at(truck, v)
        if use_pm and ratio > 0 and vg < v_empty:
            F_p, q = (float(z) for z in pm_force(truck, 1.0, v, ratio, float(delta_p(truck, vg, T))))
        m = truck.m_eq_kg if shifting else gear_equivalent_mass(dl, truck.m_eq_kg, gear)
        a = (F_e + F_p - float(resistance_force(truck, v))) / m
        dvg, dT = acc.fidelity_rhs(fidelity, truck.accumulator, truck.thermal, vg, T, q)
        return a, float(dvg), float(dT), w, Tm, F_p

    while t < t_max:
        shifting = shift_left > 1e-12
        a1, dvg1, dT1, w, Tm, F_p = accel(v, vg, T, gear, shifting)
        tr.time_s.append(t), tr.speed_mps.append(v), tr.gear.append(gear), tr.engine_speed_rad_s.append(w)
        tr.engine_torque_nm.append(0.0 if shifting else Tm), tr.pm_force_n.append(F_p)
        tr.soc.append(float(acc.soc_from_specific_volume(ad, vg)))
        v2, vg2, T2 = v + dt * a1, min(vg + dt * dvg1, v_empty), T + dt * dT1
        a2, dvg2, dT2, *_ = accel(v2, vg2, T2, gear, shifting)
        v_new = v + 0.5 * dt * (a1 + a2)
        vg = min(vg + 0.5 * dt * (dvg1 + dvg2), v_empty)
        T = T + 0.5 * dt * (dT1 + dT2)
        for name, target in (("target", v_target), ("25mph", 25 * MPH)):
            if name not in crossing and v < target <= v_new:
                crossing[name] = t + dt * (target - v) / (v_new - v)
        v, t = v_new, t + dt
        if "target" in crossing:
            break
        if shifting:
            shift_left -= dt
            continue
        needed = float(engine_speed_locked(dl, v_target, gear)) > truck.engine.rated_speed_rad_s or (
            gear in dl.converter_gears)
        if gear < dl.n_gears and needed:
            F_now = engine_force(truck, v, gear)[0]
            F_next, w_next, _ = engine_force(truck, v, gear + 1)
            w_now = engine_force(truck, v, gear)[1]
            if (w_next >= truck.engine.idle_speed_rad_s and F_next >= F_now) or (
                    gear not in dl.converter_gears and w_now >= truck.engine.high_idle_speed_rad_s - 0.5):
                shifts.append(v)
                gear += 1
                shift_left = shift_time_s
    if "target" not in crossing:
        raise SolverFailure("full-throttle simulation", "target_speed_not_reached", solver="simulation")
    soc = np.array(tr.soc)
    empty = np.nonzero(soc <= 1e-6)[0]
    v_empty = float(tr.speed_mps[empty[0]]) if use_pm and soc0 > 0 and len(empty) else None
    return {"time_s": crossing["target"], "time_25mph_s": crossing.get("25mph"), "shift_speeds_mps": shifts,
            "final_gear": gear, "empty_speed_mps": v_empty, "trace": tr}


# ----------------------------------------------------------------------------------------- acceleration NLP
@dataclass
class Phase:
    gear: int
    pm_ratio: float  # box ratio of the PM in this phase; 0: no PM (declutched, accumulator empty or PM off)
    fixed_start: float | None = None  # speed [m/s] if the start is fixed (0, or a box switch)
    after_shift: bool = False  # the phase starts after a gear shift (torque interruption before it)
    guess: tuple[float, float] = (0.0, 0.0)  # start and end speed in the forward run (warm start)


def plan_phases(truck: Truck, sim: dict, v_target: float, use_pm: bool, final_gear: int | None = None
                ) -> list[Phase]:
    """Phase structure of the NLP from the forward run: gears 1 .. final gear; with the PM, the phase that
    contains the box switch is split there (a fixed speed) and the phase in which the run emptied the
    accumulator is split at a free speed, after which the PM is off (no degenerate "zero stroke at an empty
    accumulator" region for IPOPT)."""
    g_last = final_gear or sim["final_gear"]
    bounds = [0.0] + list(sim["shift_speeds_mps"][: g_last - 1]) + [v_target]
    phases: list[Phase] = []
    v_sw, v_off = box_switch_speed(truck), box_off_speed(truck)
    v_emp = sim.get("empty_speed_mps") if use_pm else None
    for g in range(1, g_last + 1):
        v0, v1 = bounds[g - 1], bounds[g]
        cuts = [(v0, 0.0 if g == 1 else None, g > 1)]
        if use_pm:
            for vb in (v_sw, v_off):
                if v0 < vb < v1:
                    cuts.append((vb, vb, False))
            if v_emp is not None and v0 < v_emp < v1:
                cuts.append((v_emp, None, False))
        cuts.sort(key=lambda c: c[0])
        for j, (vc, fixed, shift) in enumerate(cuts):
            ratio = 0.0
            if use_pm and (v_emp is None or vc < v_emp - 1e-9):
                ratio = truck.pm_gear_ratio if vc < v_sw - 1e-9 else (1.0 if vc < v_off - 1e-9 else 0.0)
            v_end = cuts[j + 1][0] if j + 1 < len(cuts) else v1
            phases.append(Phase(g, ratio, fixed, shift, (vc, v_end)))
    return phases


def acceleration_nlp(truck: Truck, v_target: float, soc0: float, fidelity: str, shift_time_s: float,
                     use_pm: bool, sim: dict, intervals: int = 30, method: str = "trapezoidal",
                     max_time_s: float | None = None, quiet: bool = True, max_iter: int = 3000,
                     pm_min_stroke: float = PM_MIN_STROKE) -> dict:
    """Minimum-time acceleration: the phase NLP for the forward run's final gear and the one below (whether
    to shift into the last gear at all is a discrete choice); the faster is returned.

    Each variant is solved with IPOPT's monotone barrier update and, where that fails for another reason than
    infeasibility or ends more than SIMULATION_SLACK above the forward run of its final gear (a trajectory the NLP
    can follow, so a local minimum), once more with the adaptive update (RETRY): over engine scales 0.9-1.1 in
    steps of 0.005 the monotone update alone stopped at its iteration limit at s = 0.975 and in a local minimum
    5.6 % above the forward run at s = 1.01 (``benchmarks/acceleration_scales.py``)."""
    best, failure = None, None
    finals = [sim["final_gear"]] + ([sim["final_gear"] - 1] if sim["final_gear"] > 1 else [])
    for g in finals:
        r = None
        for extra in (None, RETRY):
            try:
                got = _acceleration_phase_nlp(truck, v_target, soc0, fidelity, shift_time_s, use_pm, sim, g,
                                              intervals, method, max_time_s, quiet, max_iter, pm_min_stroke, extra)
            except SolverFailure as exc:
                failure = exc
                if exc.status == "Infeasible_Problem_Detected":
                    break
                continue
            if r is None or got["time_s"] < r["time_s"]:
                r = got
            if g != sim["final_gear"] or r["time_s"] <= sim["time_s"] * (1.0 + SIMULATION_SLACK):
                break
        if r is None:
            continue
        r["final_gear"] = g
        if best is None or r["time_s"] < best["time_s"]:
            best = r
    if best is None:
        raise failure
    return best


def _acceleration_phase_nlp(truck: Truck, v_target: float, soc0: float, fidelity: str, shift_time_s: float,
                            use_pm: bool, sim: dict, final_gear: int, intervals: int, method: str,
                            max_time_s: float | None, quiet: bool, max_iter: int, pm_min_stroke: float,
                            extra: dict | None = None, scale_bounds: tuple[float, float] | None = None) -> dict:
    """One phase structure (gears 1 .. ``final_gear``). While the PM drives its stroke is bounded to
    [pm_min_stroke, 1]: letting it reach 0 at an active empty-accumulator bound made IPOPT crawl (400
    iterations without convergence); PM-off phases (after the accumulator empties) have no PM at all.

    ``scale_bounds``: the engine scale is a variable between these bounds and the NLP finds the smallest that
    reaches ``v_target`` within ``max_time_s`` (the phase structure is the forward run's, ``sim``); the result's
    ``engine_scale``."""
    dl, e, ad = truck.driveline, truck.engine, truck.accumulator
    v_full, v_empty = acc.soc_bounds_volume(ad)
    phases = plan_phases(truck, sim, v_target, use_pm, final_gear)
    hybrid = use_pm
    opti = ca.Opti()
    s_var = None
    if scale_bounds is not None:
        if max_time_s is None:
            raise ValueError("the smallest engine scale needs a time limit (max_time_s)")
        s_var = opti.variable()
        opti.subject_to(opti.bounded(scale_bounds[0], s_var, scale_bounds[1]))
        opti.set_initial(s_var, truck.engine_scale)
        truck = replace(truck, engine_scale=s_var)  # the engine's torque, scaled by a variable
    tr = sim["trace"]
    t_sim, v_sim = np.array(tr.time_s), np.array(tr.speed_mps)
    soc_sim = np.array(tr.soc)
    w_sim = np.array(tr.engine_speed_rad_s)
    # phase boundary speeds: start and end of each phase
    starts, ends = [], []
    for p in phases:
        if p.fixed_start is not None:
            starts.append(p.fixed_start)
        else:
            starts.append(opti.variable())
    for i in range(len(phases)):
        ends.append(starts[i + 1] if i + 1 < len(phases) and not phases[i + 1].after_shift else None)
    # decision variables per phase
    data = []
    for i, p in enumerate(phases):
        if ends[i] is None:
            ends[i] = v_target if i == len(phases) - 1 else opti.variable()
        nx = 3 if hybrid else 1
        X = opti.variable(nx, intervals + 1)  # t [s], vg*1e3 [m^3/kg], T/100 [K]
        U = opti.variable(2 if hybrid else 1, intervals + 1)  # throttle, PM fraction
        W = opti.variable(1, intervals + 1) if p.gear in dl.converter_gears else None  # engine speed / 100
        Um = opti.variable(U.shape[0], intervals) if method == "hermite_simpson" else None
        data.append((X, U, W, Um))
    obj_t = None
    for i, (p, (X, U, W, Um)) in enumerate(zip(phases, data, strict=True)):
        va, vb = starts[i], ends[i]
        span = vb - va
        m_eq = gear_equivalent_mass(dl, truck.m_eq_kg, p.gear)
        conv = p.gear in dl.converter_gears

        def accel_terms(x, u, s, k=None, va=va, vb=vb, p=p, W=W, conv=conv, m_eq=m_eq):
            v = va + s * (vb - va)
            if conv:
                w = 100 * W[0, k] if k is not None else None
                T_pump = engine_net_torque(truck, w, u[0])
                _, T_t, _ = converter_match(dl, v, w, T_pump, p.gear)
                F_e = wheel_force_from_turbine(dl, T_t, p.gear)
            else:
                w = engine_speed_locked(dl, v, p.gear)
                F_e = wheel_force_from_turbine(dl, engine_net_torque(truck, w, u[0]), p.gear)
            F_p, q = 0.0, 0.0
            if hybrid and p.pm_ratio > 0:
                vg, T = x[1] / 1e3, 100 * x[2]
                F_p, q = pm_force(truck, u[1], v, p.pm_ratio, delta_p(truck, vg, T))
            a = (F_e + F_p - resistance_force(truck, v)) / m_eq
            return a, q

        def f(x, u, s, accel_terms=accel_terms, X=X):
            a, q = accel_terms(x, u, s, k=_node_index(s, intervals))
            rhs = [1.0 / a]
            if hybrid:
                vg, T = x[1] / 1e3, 100 * x[2]
                dvg, dT = acc.fidelity_rhs(fidelity, truck.accumulator, truck.thermal, vg, T, q)
                rhs += [1e3 * dvg / a, dT / (100 * a)]
            return ca.vertcat(*rhs)

        if conv and method == "hermite_simpson":
            raise SolverFailure("acceleration NLP", "hermite_simpson_with_converter_not_supported")
        opti.subject_to(collocation_defects(f, X, U, span, method, Um) == 0)
        opti.subject_to(span >= 0)
        opti.subject_to(opti.bounded(0, U[0, :], 1))
        if hybrid:
            opti.subject_to(opti.bounded(pm_min_stroke if p.pm_ratio > 0 else 0, U[1, :], 1 if p.pm_ratio > 0 else 0))
            opti.subject_to(opti.bounded(v_full * 1e3, X[1, :], v_empty * 1e3))
            if Um is not None:
                opti.subject_to(opti.bounded(pm_min_stroke if p.pm_ratio > 0 else 0, Um[1, :],
                                             1 if p.pm_ratio > 0 else 0))
        if Um is not None:
            opti.subject_to(opti.bounded(0, Um[0, :], 1))
        for k in range(intervals + 1):
            s = k / intervals
            a, _ = accel_terms(X[:, k], U[:, k], s, k=k)
            _bound(opti, 0.02, a, None)
            v = va + s * span
            if conv:
                w = 100 * W[0, k]
                res, _, sr = converter_match(dl, v, w, engine_net_torque(truck, w, U[0, k]), p.gear)
                opti.subject_to(res / 1e3 == 0)
                _bound(opti, e.idle_speed_rad_s, w, e.high_idle_speed_rad_s)
                _bound(opti, None, sr, dl.converter.max_speed_ratio)
            else:
                w = engine_speed_locked(dl, v, p.gear)
                _bound(opti, e.idle_speed_rad_s, w, e.high_idle_speed_rad_s)
            if hybrid:
                opti.subject_to(gas.pressure(100 * X[2, k], X[1, k] / 1e3) <= truck.max_pressure_pa)
        # initial conditions and links
        if i == 0:
            opti.subject_to(X[0, 0] == 0)
            if hybrid:
                opti.subject_to(X[1, 0] == 1e3 * float(acc.specific_volume_from_soc(ad, soc0)))
                opti.subject_to(X[2, 0] == truck.thermal.ambient_temperature_k / 100)
        else:
            Xp, Up = data[i - 1][0], data[i - 1][1]
            if p.after_shift:
                v_end = ends[i - 1]
                F_p, q = 0.0, 0.0
                if hybrid and phases[i - 1].pm_ratio > 0:
                    F_p, q = pm_force(truck, Up[1, -1], v_end, phases[i - 1].pm_ratio,
                                      delta_p(truck, Xp[1, -1] / 1e3, 100 * Xp[2, -1]))
                a_shift = (F_p - resistance_force(truck, v_end)) / truck.m_eq_kg
                opti.subject_to(va == v_end + shift_time_s * a_shift)
                opti.subject_to(X[0, 0] == Xp[0, -1] + shift_time_s)
                if hybrid:
                    dvg, dT = acc.fidelity_rhs(fidelity, truck.accumulator, truck.thermal, Xp[1, -1] / 1e3,
                                               100 * Xp[2, -1], q)
                    opti.subject_to(X[1, 0] == Xp[1, -1] + 1e3 * shift_time_s * dvg)
                    opti.subject_to(X[2, 0] == Xp[2, -1] + shift_time_s * dT / 100)
            else:
                opti.subject_to(X[:, 0] == Xp[:, -1])
        obj_t = X[0, -1]
        # warm start from the forward run
        v_lo, v_hi = p.guess
        v_nodes = np.linspace(v_lo, v_hi, intervals + 1)
        idx = [int(np.argmin(np.abs(v_sim - vv) + 1e6 * (np.array(tr.gear) != p.gear))) for vv in v_nodes]
        opti.set_initial(X[0, :], t_sim[idx])
        if hybrid:
            opti.set_initial(X[1, :], 1e3 * np.array([float(acc.specific_volume_from_soc(ad, s)) for s in
                                                      soc_sim[idx]]))
            opti.set_initial(X[2, :], truck.thermal.ambient_temperature_k / 100)
            opti.set_initial(U[1, :], 1.0 if p.pm_ratio > 0 else 0.0)
        opti.set_initial(U[0, :], 1.0)
        if W is not None:
            opti.set_initial(W, np.maximum(w_sim[idx], e.idle_speed_rad_s) / 100)
        if not isinstance(starts[i], float):
            opti.set_initial(starts[i], v_lo)
        if not isinstance(ends[i], float) and i + 1 < len(phases) and phases[i + 1].after_shift:
            opti.set_initial(ends[i], v_hi)
    time_row = None
    if max_time_s is not None:
        time_row = obj_t <= max_time_s
        opti.subject_to(time_row)
    opti.minimize(obj_t if s_var is None else s_var)
    sol, stats = solve_opti(opti, "acceleration NLP" + (" (adaptive barrier update)" if extra else ""), quiet,
                            max_iter, extra=extra)
    # extract the solution as a trace (time, speed, gear, ...)
    out_t, out_v, out_g, out_soc, out_w = [], [], [], [], []
    shift_speeds = []
    for i, (p, (X, _U, W, _)) in enumerate(zip(phases, data, strict=True)):
        va = float(sol.value(starts[i])) if not isinstance(starts[i], float) else starts[i]
        vb = float(sol.value(ends[i])) if not isinstance(ends[i], float) else ends[i]
        Xv = np.atleast_2d(sol.value(X))
        v_nodes = np.linspace(va, vb, intervals + 1)
        out_t += list(Xv[0])
        out_v += list(v_nodes)
        out_g += [p.gear] * (intervals + 1)
        out_soc += list(acc.soc_from_specific_volume(ad, Xv[1] / 1e3)) if hybrid else [soc0] * (intervals + 1)
        out_w += list(100 * np.atleast_1d(sol.value(W))) if W is not None else list(
            engine_speed_locked(dl, v_nodes, p.gear))
        if i + 1 < len(phases) and phases[i + 1].after_shift:
            shift_speeds.append(vb)
    t_arr, v_arr = np.array(out_t), np.array(out_v)
    t25 = _first_crossing(t_arr, v_arr, 25 * MPH)
    return {"time_s": float(sol.value(obj_t)), "time_25mph_s": t25, "shift_speeds_mps": shift_speeds,
            "engine_scale": float(sol.value(s_var)) if s_var is not None else float(truck.engine_scale),
            # d objective / d time limit (IPOPT's multiplier of the time row; an upper bound: -lambda)
            "d_objective_d_time_limit": None if time_row is None else -float(sol.value(opti.dual(time_row))),
            "status": stats["return_status"], "iterations": int(stats["iter_count"]),
            "trace": {"time_s": t_arr, "speed_mps": v_arr, "gear": np.array(out_g), "soc": np.array(out_soc),
                      "engine_speed_rad_s": np.array(out_w)}}


def _bound(opti: ca.Opti, lo, expr, hi) -> None:
    """lo <= expr <= hi; a constant expression (fixed speed at a phase end) is checked instead of posed."""
    if ca.MX(expr).is_constant():
        val = float(ca.evalf(ca.MX(expr)))
        if (lo is not None and val < lo - 1e-9) or (hi is not None and val > hi + 1e-9):
            raise SolverFailure("acceleration NLP", "Infeasible_Problem_Detected")
        return
    if lo is None:
        opti.subject_to(expr <= hi)
    elif hi is None:
        opti.subject_to(expr >= lo)
    else:
        opti.subject_to(opti.bounded(lo, expr, hi))


def _node_index(s, intervals: int):
    """Node index for a normalised position that lies on a node (converter engine speed is per node)."""
    k = s * intervals
    return int(round(k)) if abs(k - round(k)) < 1e-9 else None


def _first_crossing(t: np.ndarray, v: np.ndarray, target: float) -> float | None:
    for k in range(len(v) - 1):
        if v[k] < target <= v[k + 1]:
            return float(t[k] + (t[k + 1] - t[k]) * (target - v[k]) / (v[k + 1] - v[k]))
    return None


def gradeability_rootfind(truck: Truck, grade_rad: float) -> dict:
    """Highest steady speed per locked gear by bracketing the last sign change of the excess force."""
    dl = truck.driveline
    best = {"speed_mps": 0.0, "gear": None}
    per_gear = {}
    for g in range(1, dl.n_gears + 1):
        if g in dl.converter_gears:
            continue
        v_lo, v_hi = locked_gear_speed_range(truck, g)
        vs = np.linspace(v_lo, v_hi, 400)
        f = np.array([float(excess_force(truck, v, g, grade_rad)) for v in vs])
        ok = np.nonzero(f >= 0)[0]
        if len(ok) == 0:
            per_gear[g] = None
            continue
        j = ok[-1]
        v_star = vs[j] if j == len(vs) - 1 else brentq(lambda v, g=g: float(excess_force(truck, v, g, grade_rad)),
                                                        vs[j], vs[j + 1], xtol=1e-10)
        per_gear[g] = float(v_star)
        if v_star > best["speed_mps"]:
            best = {"speed_mps": float(v_star), "gear": g}
    best["per_gear_mps"] = per_gear
    return best


GRADE_AGREEMENT_MPS = 0.05  # NLP against root-find: a larger gap means one of them failed
GRADE_START_SAMPLES = 60  # speeds per gear sampled for the gradeability NLP's start


def _gear_solve(opti: ca.Opti, what: str, quiet: bool):
    """(sol, stats) of one gear's NLP, None where IPOPT finds that the gear cannot (infeasible)."""
    try:
        return solve_opti(opti, what, quiet)
    except SolverFailure as exc:
        if exc.status in ("Infeasible_Problem_Detected", "Restoration_Failed"):
            return None
        raise


def gradeability_nlp(truck: Truck, grade_rad: float, quiet: bool = True) -> dict:
    """For each locked gear: max v s.t. excess force >= 0 and engine-speed limits (IPOPT); best gear wins."""
    dl = truck.driveline
    best = {"speed_mps": 0.0, "gear": None, "iterations": 0}
    per_gear = {}
    for g in range(1, dl.n_gears + 1):
        if g in dl.converter_gears:
            continue
        v_lo, v_hi = locked_gear_speed_range(truck, g)
        # a start inside the feasible band: the band can be narrow and low in the gear's range on a steep grade,
        # where a start near the top lets IPOPT end infeasible; no sample feasible: the gear cannot hold a speed
        samples = np.linspace(v_lo, v_hi, GRADE_START_SAMPLES)
        feasible = [v for v in samples if float(excess_force(truck, v, g, grade_rad)) >= 0]
        if not feasible:
            per_gear[g] = None
            continue
        opti = ca.Opti()
        v = opti.variable()
        opti.subject_to(opti.bounded(v_lo, v, v_hi))
        opti.subject_to(excess_force(truck, v, g, grade_rad) / 1e3 >= 0)
        opti.minimize(-v)
        opti.set_initial(v, feasible[-1])
        solved = _gear_solve(opti, f"gradeability NLP, gear {g}", quiet)
        if solved is None:
            per_gear[g] = None
            continue
        sol, stats = solved
        per_gear[g] = float(sol.value(v))
        best["iterations"] += int(stats["iter_count"])
        if per_gear[g] > best["speed_mps"]:
            best.update(speed_mps=per_gear[g], gear=g)
    best["per_gear_mps"] = per_gear
    return best
