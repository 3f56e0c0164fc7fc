"""Stock shift schedule: engine-speed lines against pedal position, with hysteresis (DESIGN §3.6).

Upshift from gear g when the transmission-input speed in g exceeds the upshift line at the current pedal
and gear g+1 would stay clear of its downshift line; downshift when it falls below the downshift line or
when gear g cannot deliver the demanded torque (kick-down). Speeds beyond high idle force an upshift.
"""

from __future__ import annotations

import numpy as np

from hhv_nlp.models.powertrain import Truck

HYSTERESIS_RAD_S = 10.0  # margin above the downshift line required after an upshift


def select_gears(truck: Truck, moving: np.ndarray, w_in: np.ndarray, pedal: np.ndarray,
                 feasible: np.ndarray) -> np.ndarray:
    """Gear number per interval.

    Parameters
    ----------
    moving : (N,) bool, the truck moves in the interval.
    w_in : (G, N) transmission input (turbine) speed per gear [rad/s].
    pedal : (G, N) engine torque demand / full-load torque per gear [-] (>1 where the gear cannot deliver).
    feasible : (G, N) bool, gear can deliver the demand within speed and torque limits.
    """
    G, N = w_in.shape
    up_line = np.interp(np.clip(pedal, 0, 1), truck.shift_pedal, truck.upshift_rad_s)
    down_line = np.interp(np.clip(pedal, 0, 1), truck.shift_pedal, truck.downshift_rad_s)
    w_hi = truck.engine.high_idle_speed_rad_s
    gears = np.ones(N, dtype=int)
    g = 0  # index (gear - 1)
    for k in range(N):
        if not moving[k]:
            g = 0
            gears[k] = 1
            continue
        for _ in range(G):  # settle: at most G shifts in one interval
            if g < G - 1 and (w_in[g, k] > w_hi or (
                    w_in[g, k] > up_line[g, k] and feasible[g + 1, k]
                    and w_in[g + 1, k] > down_line[g + 1, k] + HYSTERESIS_RAD_S)):
                g += 1
                continue
            if g > 0 and (w_in[g, k] < down_line[g, k] or not feasible[g, k]) and w_in[g - 1, k] < w_hi and (
                    feasible[g - 1, k] or not feasible[g, k]):
                g -= 1
                continue
            break
        if not feasible[g, k] and feasible[:, k].any():
            # kick-down or overspeed not resolved by single steps: nearest feasible gear
            g = nearest_feasible(g, feasible[:, k])
        gears[k] = g + 1
    return gears


def nearest_feasible(g: int, feasible: np.ndarray) -> int:
    """The feasible gear index nearest to index ``g`` (the lower of two as near); ``g`` when none is feasible."""
    cand = np.nonzero(feasible)[0]
    return int(cand[np.argmin(np.abs(cand - g))]) if len(cand) else g


def map_gears_feasible(gears: np.ndarray, feasible: np.ndarray) -> np.ndarray:
    """Gears 1..G chosen by a shift map, each replaced by the nearest gear that can deliver where it cannot."""
    out = np.asarray(gears, int).copy()
    for k in np.flatnonzero(~feasible[out - 1, np.arange(len(out))]):
        out[k] = nearest_feasible(out[k] - 1, feasible[:, k]) + 1
    return out
