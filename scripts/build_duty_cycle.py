"""Build the FMTV duty cycle (paper §5; DESIGN §3.5) from the packaged federal schedules.

    python scripts/build_duty_cycle.py        # rewrites hhv_nlp/data/cycles/fmtv_duty_cycle.csv

2140 s, 26.6 km:
- 50 % of the time on secondary roads: stop-and-go from the UDDS, peaks capped at 40 mph;
- 20 % on primary roads: the HWFET's highway speeds, capped at 55 mph (the truck's sustained top speed);
- 30 % cross country at a constant 35 mph over a synthetic terrain with a 26.5 m peak and 40 m between peak
  and valley (no public Aberdeen profile exists).
Accelerations are limited to what a loaded 15 t truck does: 0.8 m/s^2 at low speed and a 130 kW wheel-power
budget above; decelerations to 1.2 m/s^2. The secondary segment's speed is scaled by one factor so the total
distance is 26.6 km. Everything is deterministic.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
CYCLES = ROOT / "hhv_nlp" / "data" / "cycles"
MPH = 0.44704

DURATION = 2140
SHARES = {"secondary": 0.5, "primary": 0.2, "cross_country": 0.3}
TARGET_KM = 26.6
ACCEL_MAX = 0.8  # m/s^2, loaded tactical truck at low speed
# Above low speed a loaded truck's acceleration is power limited: a <= (P_WHEEL - F_road(v) v) / (m v), with a
# reference 15.3 t truck on pavement (the FMTV's mass, drag area and a paved-road rolling coefficient).
P_WHEEL = 130e3  # W at the wheels, about 55 % of the rated engine power after driveline losses
MASS, CDA, F_ROLL, RHO = 15321.6, 0.75 * 7.43, 0.0094, 1.2
PRIMARY_CAP = 55 * MPH  # the FMTV's sustained top speed; 59 mph would need the governor's high idle
DECEL_MAX = 1.2  # m/s^2
SECONDARY_CAP = 40 * MPH
CC_SPEED = 35 * MPH
PEAK_M, SPAN_M = 26.5, 40.0


def read(name: str) -> np.ndarray:
    df = pd.read_csv(CYCLES / f"{name}.csv", comment="#")
    return df["speed_mps"].to_numpy(float)


def rate_limit(v: np.ndarray) -> np.ndarray:
    """Remove accelerations a truck cannot follow: forward pass caps acceleration (constant at low speed,
    constant power above), backward pass caps deceleration."""
    v = v.copy()
    for k in range(1, len(v)):
        u = max(v[k - 1], 1e-6)
        f_road = MASS * 9.80665 * F_ROLL + 0.5 * RHO * CDA * u * u
        a_max = min(ACCEL_MAX, (P_WHEEL - f_road * u) / (MASS * u))
        v[k] = min(v[k], v[k - 1] + a_max)
    for k in range(len(v) - 2, -1, -1):
        v[k] = min(v[k], v[k + 1] + DECEL_MAX)
    return v


def stop_at_ends(v: np.ndarray) -> np.ndarray:
    v = v.copy()
    v[0] = 0.0
    v[-1] = 0.0
    return rate_limit(v)


def secondary(n: int, scale: float) -> np.ndarray:
    v = np.minimum(read("udds")[: n + 1], SECONDARY_CAP) * scale
    return stop_at_ends(v)


def primary(n: int) -> np.ndarray:
    v = np.minimum(read("hwfet"), PRIMARY_CAP)
    # the HWFET's own start (0 - 60 mph) and a stop spliced at the end of the slice
    return stop_at_ends(v[: n + 1])


def cross_country(n: int) -> np.ndarray:
    v = np.full(n + 1, CC_SPEED)
    return stop_at_ends(v)


def terrain(s: np.ndarray, length: float) -> np.ndarray:
    """Smooth elevation [m] over distance ``s`` [m]: a hill and a valley with gentle undulation, zero at both ends,
    rescaled so its peak is PEAK_M and its lowest point PEAK_M - SPAN_M."""
    x = s / length
    h = (np.sin(np.pi * x) ** 2 * np.sin(2 * np.pi * x) * 1.0 + 0.15 * np.sin(6 * np.pi * x) * np.sin(np.pi * x))
    pos, neg = h.max(), -h.min()
    valley = SPAN_M - PEAK_M
    return np.where(h >= 0, h / pos * PEAK_M, h / neg * valley)


def build(scale: float) -> pd.DataFrame:
    n = {k: int(round(DURATION * f)) for k, f in SHARES.items()}
    parts = [("secondary", secondary(n["secondary"], scale)), ("primary", primary(n["primary"])),
             ("cross_country", cross_country(n["cross_country"]))]
    speeds, segs = [], []
    for i, (name, v) in enumerate(parts):
        body = v if i == 0 else v[1:]  # the segments share their (standstill) junction node
        speeds.append(body)
        segs += [name] * len(body)
    v = np.concatenate(speeds)
    seg = np.array(segs, dtype=object)
    # the junction node belongs to the segment that starts there
    t = np.arange(len(v), dtype=float)
    grade = np.zeros_like(v)
    elev = np.zeros_like(v)
    cc = np.nonzero(seg == "cross_country")[0]
    i0 = cc[0] - 1
    idx = np.arange(i0, len(v))
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[idx][1:] + v[idx][:-1]))])
    elev[idx] = terrain(s, s[-1])
    dh = np.gradient(elev[idx], s, edge_order=2)
    grade[idx] = np.arctan(dh)
    return pd.DataFrame({"time_s": t, "speed_mps": np.round(v, 5), "grade_rad": np.round(grade, 7),
                         "elevation_m": np.round(elev, 4), "segment": seg})


def distance_km(df: pd.DataFrame) -> float:
    v = df["speed_mps"].to_numpy()
    return float(np.sum(0.5 * (v[1:] + v[:-1]))) / 1e3


def main() -> None:
    lo, hi = 0.5, 1.5
    for _ in range(60):  # bisection on the secondary-speed scale for the target distance
        mid = 0.5 * (lo + hi)
        if distance_km(build(mid)) < TARGET_KM:
            lo = mid
        else:
            hi = mid
    df = build(0.5 * (lo + hi))
    out = CYCLES / "fmtv_duty_cycle.csv"
    with open(out, "w") as f:
        f.write(f"# FMTV duty cycle built by scripts/build_duty_cycle.py: {df.time_s.iloc[-1]:.0f} s, "
                f"{distance_km(df):.3f} km; secondary speed scale {0.5 * (lo + hi):.4f}\n")
        df.to_csv(f, index=False)
    print(f"wrote {out}: {df.time_s.iloc[-1]:.0f} s, {distance_km(df):.3f} km, scale {0.5 * (lo + hi):.4f}")


if __name__ == "__main__":
    main()
