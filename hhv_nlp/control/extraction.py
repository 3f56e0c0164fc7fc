"""Rule extraction (paper §8): the improved rules fitted to an optimal run (DP or NLP) at one design.

- Shift map: the optimum's gear points on the (vehicle speed, driver demand) plane, traction intervals in gear.
  For each pair of adjacent gears and each band of the demand, the speeds that misclassify the fewest points
  (lower gear above, higher gear below) form a range; the line is the stock schedule's upshift speed moved into
  that range (the points decide where they can, the stock schedule where every speed in a gap between them is
  as good). A band with points on one side only bounds the line from that side. The lines are then made to rise
  with the gear.
- Charging: the optimum's load fraction while charging (median of engine torque over full load), and the SOC and
  speed thresholds of :class:`~hhv_nlp.control.improved_rules.PowerSplit` that reproduce its charging decisions
  best on a grid (0.05 in SOC, 1 mph), ties going to the smallest allowed region, then to the paper's thresholds.
  An optimum that never charges gives thresholds that never allow it.
- Motor use: the least acceleration demand at or above which the optimum's decisions to motor (against driving
  on the engine alone with fluid in the accumulator) are best reproduced.
"""

from __future__ import annotations

import numpy as np

from hhv_nlp.control.improved_rules import (
    DEFAULT_HYSTERESIS_MPS,
    DEFAULT_LOAD_FRACTION,
    MPH,
    PAPER_SOC_HIGH,
    PAPER_SOC_LOW,
    PAPER_SPEED_LIMIT_MPS,
    ImprovedRules,
    PowerSplit,
    ShiftMap,
    charge_share,
    demand_fraction,
)
from hhv_nlp.models import interval
from hhv_nlp.models.powertrain import Truck

DEMAND_EDGES = (0.0, 0.1, 0.2, 0.35, 0.5, 0.7, 1.0)  # bands of the demand fraction (the last one open above)
SOC_GRID = np.round(np.arange(0.0, 1.0001, 0.05), 2)
SPEED_GRID_MPS = np.arange(0.0, 40.5, 1.0) * MPH
MIN_CHARGING_POINTS = 5  # fewer charging intervals than this: the load fraction keeps its default
PM_TORQUE_EPS_NM = 1e-6  # |PM torque| below this counts as declutched
MOTOR_SOC_MIN = 0.02  # an engine-only interval counts as a decision not to motor above this SOC


def demand_knots() -> tuple[float, ...]:
    """The shift map's knots: the bands' centres (the last band's as if it closed at 1.0)."""
    e = DEMAND_EDGES
    return tuple(0.5 * (e[i] + e[i + 1]) for i in range(len(e) - 1))


def band_of(u: np.ndarray) -> np.ndarray:
    """Band index of each demand fraction (beyond the last edge: the last band)."""
    return np.clip(np.searchsorted(DEMAND_EDGES, u, side="right") - 1, 0, len(DEMAND_EDGES) - 2)


def best_range(x: np.ndarray, high: np.ndarray) -> tuple[float, float]:
    """The range [lower, upper] of thresholds that best separate ``high`` points above from the others below
    (fewest misclassified; every split as good as the best lies in it); -inf / inf where the best puts every
    point on one side."""
    order = np.argsort(x, kind="stable")
    xs, ys = np.asarray(x, float)[order], np.asarray(high, bool)[order]
    # split i: points [0, i) are called low, [i, n) high
    err = np.concatenate([[0], np.cumsum(ys)]) + np.sum(~ys) - np.concatenate([[0], np.cumsum(~ys)])
    ties = np.flatnonzero(err == err.min())
    edges = np.concatenate([[-np.inf], xs, [np.inf]])  # split i lies between edges[i] and edges[i + 1]
    return float(edges[ties[0]]), float(edges[ties[-1] + 1])


def stock_lines(truck: Truck, knots) -> np.ndarray:
    """The stock schedule's upshift lines as vehicle speeds [m/s] (G-1, K), the demand read as its pedal."""
    dl = truck.driveline
    up = np.interp(np.asarray(knots, float), truck.shift_pedal, truck.upshift_rad_s)
    per_mps = float(dl.propshaft_speed(np.array([1.0]))[0])
    return np.vstack([up / (float(dl.ratio(np.array([g]))[0]) * per_mps) for g in range(1, dl.n_gears)])


def fit_shift_map(v: np.ndarray, u: np.ndarray, gears: np.ndarray, prior: np.ndarray,
                  hysteresis_mps: float = DEFAULT_HYSTERESIS_MPS) -> tuple[ShiftMap, dict]:
    """The shift map whose lines best separate the gear points (``gears`` 1..G at speeds ``v`` [m/s] and demand
    fractions ``u``): each line at each knot is the ``prior`` line's speed (G-1, K) moved into the range of best
    separating speeds of its band. Returns the map and, per line, which knots the points moved."""
    knots = np.array(demand_knots())
    n_lines, K = prior.shape
    bands = band_of(u)
    lines = np.array(prior, float)
    moved = np.zeros((n_lines, K), dtype=bool)
    for j in range(K):
        m = bands == j
        if not m.any():
            continue
        for b in range(n_lines):
            lo, hi = best_range(v[m], gears[m] > b + 1)
            lines[b, j] = np.clip(prior[b, j], lo, hi)
            moved[b, j] = lines[b, j] != prior[b, j]
    lines = np.maximum.accumulate(np.maximum(lines, 0.0), axis=0)  # a higher gear's line never below a lower one's
    lines = np.round(lines, 4)  # 0.1 mm/s: what the rules file holds, so the file drives as fitted
    sm = ShiftMap(tuple(round(float(k), 4) for k in knots), tuple(tuple(float(x) for x in row) for row in lines),
                  float(hysteresis_mps))
    return sm, {"moved_knots": [[bool(x) for x in row] for row in moved]}


def fit_charging(soc: np.ndarray, v: np.ndarray, charging: np.ndarray, eligible: np.ndarray) -> tuple[dict, float]:
    """SOC and speed thresholds of the charging rule that reproduce ``charging`` best among ``eligible``
    intervals (where the rule would charge if allowed): grid search; among equals the smallest allowed region of
    the (SOC, speed) plane (no charging the optimum does not show), then the nearest to the paper's thresholds.
    Returns (soc_low, soc_high, speed_limit_mps) as a dict and the share of eligible intervals reproduced."""
    s, vv, c = (np.asarray(a)[eligible] for a in (soc, v, charging))
    c = c.astype(bool)
    below_speed = vv[None, :] < SPEED_GRID_MPS[:, None]  # (V, n)
    v_top = SPEED_GRID_MPS[-1]
    best_key, best = None, None
    for lo in SOC_GRID:
        for hi in SOC_GRID[SOC_GRID >= lo]:
            pred = (s < lo)[None, :] | ((s < hi)[None, :] & below_speed)  # (V, n)
            score = np.sum(pred == c[None, :], axis=1)
            area = lo * v_top + (hi - lo) * SPEED_GRID_MPS
            dist = (abs(lo - PAPER_SOC_LOW) + abs(hi - PAPER_SOC_HIGH)
                    + np.abs(SPEED_GRID_MPS - PAPER_SPEED_LIMIT_MPS) / (20 * MPH))
            for iv in range(len(SPEED_GRID_MPS)):
                key = (-int(score[iv]), round(float(area[iv]), 9), float(dist[iv]))
                if best_key is None or key < best_key:
                    best_key, best = key, (float(lo), float(hi), float(SPEED_GRID_MPS[iv]))
    lo, hi, vc = best
    return {"soc_low": lo, "soc_high": hi, "speed_limit_mps": vc}, (-best_key[0] / len(s) if len(s) else 1.0)


def fit_motor_acceleration(accel: np.ndarray, motoring: np.ndarray) -> float:
    """The least acceleration demand [m/s^2] at or above which the optimum's motoring decisions are best
    reproduced (``motoring`` against engine-only intervals with fluid in the accumulator); 0 (the baseline
    rules) when 0 is as good."""
    lo, hi = best_range(accel, motoring)
    return float(np.clip(0.0, lo, hi)) if np.isfinite(lo) or np.isfinite(hi) else 0.0


def extract_rules(truck: Truck, cycle, ts, source: dict | None = None,
                  hysteresis_mps: float = DEFAULT_HYSTERESIS_MPS) -> tuple[ImprovedRules, dict]:
    """The improved rules fitted to an optimal run's time series ``ts`` (the result schema's columns) over
    ``cycle`` for ``truck`` (at the run's design). Returns the rules and the points behind them (for figures)."""
    N = cycle.n_intervals
    c = interval.conditions(truck, cycle)
    v = np.asarray(cycle.v_mean, float)
    gears = ts["gear"].to_numpy()[:N].astype(int)
    T_pm = ts["pm_torque_nm"].to_numpy()[:N]
    soc = ts["soc"].to_numpy()[:N]
    w_e, T_e = ts["engine_speed_rad_s"].to_numpy()[:N], ts["engine_torque_nm"].to_numpy()[:N]
    u = demand_fraction(truck, c.T_req, c.w_prop)
    traction = c.moving & (c.T_req > 0)
    in_gear = traction & (gears > 0)
    sm, sm_info = fit_shift_map(v[in_gear], u[in_gear], gears[in_gear], stock_lines(truck, demand_knots()),
                                hysteresis_mps)
    charging = traction & (T_pm < -PM_TORQUE_EPS_NM) & (gears > 0)
    T_max = truck.engine.max_torque(w_e, truck.engine_scale)
    load = np.where(T_max > 0, T_e / np.maximum(T_max, 1e-9), 0.0)
    lam = float(np.median(load[charging])) if charging.sum() >= MIN_CHARGING_POINTS else DEFAULT_LOAD_FRACTION
    lam = float(np.clip(lam, 0.05, 1.0))
    map_gears = sm.gears(v, u, c.moving)
    T_charge = charge_share(truck, cycle, map_gears, lam)
    eligible = traction & (c.T_req < T_charge) & (soc < 1.0 - 1e-6)
    thresholds, agreement = fit_charging(soc, v, charging, eligible)
    motoring = traction & (T_pm > PM_TORQUE_EPS_NM)
    could_motor = motoring | (traction & (np.abs(T_pm) <= PM_TORQUE_EPS_NM) & (gears > 0) & (soc > MOTOR_SOC_MIN))
    a_min = fit_motor_acceleration(cycle.accel[could_motor], motoring[could_motor]) if could_motor.any() else 0.0
    a_pred = cycle.accel[could_motor] >= a_min
    region = 1 + np.sum(v[None, :] > sm.lines(u), axis=0)
    modes = np.select([~traction, gears == 0, charging, T_pm > PM_TORQUE_EPS_NM], ["other", "motor only", "charging",
                                                                                   "assist"], "engine only")
    fit = {
        "traction_intervals": int(traction.sum()),
        "gear_points": int(in_gear.sum()),
        "gear_agreement_of_regions": float(np.mean(region[in_gear] == gears[in_gear])) if in_gear.any() else 1.0,
        "gear_agreement_with_hysteresis": float(np.mean(map_gears[in_gear] == gears[in_gear])) if in_gear.any()
        else 1.0,
        "moved_knots": sm_info["moved_knots"],
        "mode_intervals": {m: int(np.sum(modes == m)) for m in ("motor only", "engine only", "assist", "charging")},
        "charging_eligible_intervals": int(eligible.sum()),
        "charging_agreement": float(agreement),
        "charging_load_fraction_fitted": bool(charging.sum() >= MIN_CHARGING_POINTS),
        "motor_decision_intervals": int(could_motor.sum()),
        "motor_agreement": float(np.mean(a_pred == motoring[could_motor])) if could_motor.any() else 1.0,
    }
    rules = ImprovedRules(sm, PowerSplit(**thresholds, engine_load_fraction=lam, motor_min_accel_mps2=a_min),
                          dict(source or {}), fit)
    points = {"v": v, "u": u, "gears": gears, "in_gear": in_gear, "modes": modes, "w_e": w_e, "T_e": T_e}
    return rules, points


CALIBRATION_ACCEL_MPS2 = tuple(np.round(np.arange(0.0, 0.61, 0.05), 2))


def calibrate_motor_acceleration(truck: Truck, cycle, rules: ImprovedRules, fidelity: str, soc_initial: float,
                                 grid=CALIBRATION_ACCEL_MPS2, quiet: bool = True) -> tuple[ImprovedRules, list]:
    """The rules with the motor's acceleration threshold that gives the best charge-neutral fuel economy when the
    rules drive ``cycle`` (the fitted threshold and ``grid`` tried; the fitted one wins a tie). Returns the rules
    and the (threshold, charge-neutral mpg) pairs simulated."""
    from dataclasses import replace

    from hhv_nlp.simulate import simulate_hybrid

    fitted = rules.split.motor_min_accel_mps2
    trials = [fitted] + [a for a in grid if abs(a - fitted) > 1e-9]
    out = []
    for i, a in enumerate(trials):
        r = replace(rules, split=replace(rules.split, motor_min_accel_mps2=float(a)))
        mpg = simulate_hybrid(truck, cycle, fidelity, soc_initial, "improved_rules", rules=r).summary[
            "charge_neutral_fuel_economy_mpg"]
        out.append((float(a), float(mpg)))
        if not quiet:
            print(f"  calibration {i + 1}/{len(trials)}: motor from {a:.2f} m/s^2: {mpg:.4f} mpg (charge-neutral)")
    best = max(out, key=lambda t: (round(t[1], 9), t[0] == fitted))
    return replace(rules, split=replace(rules.split, motor_min_accel_mps2=best[0])), out


def fitted_rules(truck: Truck, cycle, ts, source: dict, fidelity: str, soc_initial: float, calibrate: bool = True,
                 quiet: bool = True) -> tuple[ImprovedRules, dict]:
    """:func:`extract_rules`, then (``calibrate``) :func:`calibrate_motor_acceleration` on the optimum's
    accumulator model ``fidelity`` and initial SOC; the fitted motor threshold and the calibration table are kept
    in the rules' ``fit``. Returns the rules and the points behind them (hhv-nlp extract-rules, the pipeline)."""
    from dataclasses import replace

    rules, points = extract_rules(truck, cycle, ts, source)
    fit = dict(rules.fit, motor_min_accel_fitted_mps2=rules.split.motor_min_accel_mps2)
    if calibrate:
        rules, table = calibrate_motor_acceleration(truck, cycle, rules, fidelity, soc_initial, quiet=quiet)
        fit["calibration"] = {"accumulator_fidelity": fidelity, "soc_initial": soc_initial,
                              "motor_min_accel_mps2_vs_charge_neutral_mpg": [list(t) for t in table]}
    return replace(rules, fit=fit), points
