"""Drive cycles: loading (packaged name or CSV path), derived quantities, statistics.

A cycle is a table of nodes t_0 < t_1 < ... < t_N with speed [m/s] and optional grade [rad] and segment
name. Solvers work on the N intervals between nodes; every interval k uses the mean speed
(v_k + v_{k+1}) / 2, the acceleration (v_{k+1} - v_k) / dt_k and the mean grade, so that distance and kinetic
energy are integrated exactly for a piecewise-linear speed trace.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from hhv_nlp.data import data_path

MPH = 0.44704  # m/s per mile/hour
BUILTIN_CYCLES = {
    "fmtv": "fmtv_duty_cycle.csv",
    "udds": "udds.csv",
    "hwfet": "hwfet.csv",
    "nycc": "nycc.csv",
    "udds_hdv": "udds_hdv.csv",
    "cbd_truck": "cbd_truck.csv",
    "cbd_bus": "cbd_bus.csv",
    "nyc_truck": "nyc_truck.csv",
    "new_york_bus": "new_york_bus.csv",
    "wvu_city": "wvu_city.csv",
    "wvu_interstate": "wvu_interstate.csv",
    "hhddt65": "hhddt65.csv",
}


MAX_SPEED_MPS = 60.0  # 134 mph: above any truck's trace, so a larger value is a unit or file error
MAX_DURATION_S = 1e6  # 11.6 days
MIN_STEP_S = 1e-3
MIN_DISTANCE_M = 1.0
MAX_FILE_BYTES = 50_000_000


class CycleError(ValueError):
    """A cycle file that cannot be used; the message names the file and the problem."""


def check_trace(t: np.ndarray, v: np.ndarray, where: str) -> None:
    """A speed trace every solver can use: raises :class:`CycleError` naming ``where`` and the first bad row."""
    if len(t) < 2:
        raise CycleError(f"{where}: needs at least two rows")
    if not np.all(np.isfinite(t)) or not np.all(np.isfinite(v)):
        raise CycleError(f"{where}: time_s and speed_mps must be finite numbers")
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise CycleError(f"{where}: time_s must be strictly increasing (row {int(np.argmax(dt <= 0)) + 2})")
    short_step = dt < MIN_STEP_S * (1.0 - 1e-6)  # a 1 kHz trace written as %.3f passes despite round-off
    if np.any(short_step):
        row = int(np.argmax(short_step)) + 2
        raise CycleError(f"{where}: time steps must be at least {MIN_STEP_S:g} s (row {row})")
    if t[-1] - t[0] > MAX_DURATION_S:
        raise CycleError(f"{where}: lasts {t[-1] - t[0]:.3g} s; at most {MAX_DURATION_S:g} s")
    if np.any(v < 0):
        raise CycleError(f"{where}: speed_mps must be >= 0 (row {int(np.argmax(v < 0)) + 1})")
    if np.any(v > MAX_SPEED_MPS):
        row = int(np.argmax(v > MAX_SPEED_MPS)) + 1
        raise CycleError(f"{where}: speed_mps must be at most {MAX_SPEED_MPS:g} m/s (row {row} has "
                         f"{float(v[row - 1]):.3g} m/s)")
    if float(np.sum(0.5 * (v[1:] + v[:-1]) * dt)) < MIN_DISTANCE_M:
        raise CycleError(f"{where}: the truck never moves (the trace covers less than {MIN_DISTANCE_M:g} m), so "
                         "there is no fuel economy to compute")


@dataclass(frozen=True)
class Cycle:
    """A drive cycle on its nodes.

    Attributes
    ----------
    name : label.
    time_s, speed_mps, grade_rad : node values, shape (N+1,).
    segment : segment name per node (the interval k takes the segment of node k).
    """

    name: str
    time_s: np.ndarray
    speed_mps: np.ndarray
    grade_rad: np.ndarray
    segment: np.ndarray = field(repr=False)

    @property
    def n_intervals(self) -> int:
        return len(self.time_s) - 1

    @property
    def dt(self) -> np.ndarray:
        return np.diff(self.time_s)

    @property
    def v_mean(self) -> np.ndarray:
        return 0.5 * (self.speed_mps[1:] + self.speed_mps[:-1])

    @property
    def accel(self) -> np.ndarray:
        return np.diff(self.speed_mps) / self.dt

    @property
    def grade_mean(self) -> np.ndarray:
        return 0.5 * (self.grade_rad[1:] + self.grade_rad[:-1])

    @property
    def segment_interval(self) -> np.ndarray:
        return self.segment[:-1]

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def distance_m(self) -> float:
        return float(np.sum(self.v_mean * self.dt))

    def segment_shares(self) -> dict[str, float]:
        """Fraction of the duration spent in each segment."""
        out: dict[str, float] = {}
        for name in dict.fromkeys(self.segment_interval):
            out[str(name)] = float(self.dt[self.segment_interval == name].sum() / self.duration_s)
        return out

    def statistics(self) -> dict[str, float | dict]:
        v = self.v_mean
        moving = v > 0.1
        a = self.accel
        stops = int(np.sum((self.speed_mps[1:] < 0.05) & (self.speed_mps[:-1] >= 0.05)))
        return {
            "name": self.name,
            "duration_s": self.duration_s,
            "distance_km": self.distance_m / 1e3,
            "mean_speed_mps": self.distance_m / self.duration_s,
            "max_speed_mph": float(self.speed_mps.max() / MPH),
            "moving_share": float(self.dt[moving].sum() / self.duration_s),
            "max_accel_mps2": float(a.max()),
            "max_decel_mps2": float(-a.min()),
            "stops": stops,
            "max_grade_percent": float(100 * np.tan(np.abs(self.grade_rad)).max()),
            "segment_shares": self.segment_shares(),
        }

    def window(self, t0: float, t1: float) -> Cycle:
        """The nodes with t0 <= t <= t1 [s], time restarting at 0; CycleError if fewer than two remain."""
        keep = (self.time_s >= t0 - 1e-9) & (self.time_s <= t1 + 1e-9)
        if keep.sum() < 2:
            raise CycleError(f"expected a window with at least two cycle nodes inside [0, {self.time_s[-1]:g}] s, "
                             f"got [{t0:g}, {t1:g}]")
        t = self.time_s[keep]
        check_trace(t, self.speed_mps[keep], f"window [{t0:g}, {t1:g}] s of cycle {self.name}")
        return Cycle(f"{self.name}[{t[0]:g}-{t[-1]:g} s]", t - t[0], self.speed_mps[keep], self.grade_rad[keep],
                     self.segment[keep])

    def intervals(self, a0: int, a1: int) -> Cycle:
        """The intervals a0 .. a1 - 1 (nodes a0 .. a1), time restarting at 0; ValueError unless
        0 <= a0 < a1 <= n_intervals."""
        if not 0 <= a0 < a1 <= self.n_intervals:
            raise ValueError(f"expected intervals 0 <= a0 < a1 <= {self.n_intervals}, got {a0}, {a1}")
        nodes = slice(a0, a1 + 1)
        return Cycle(f"{self.name}[intervals {a0}-{a1 - 1}]", self.time_s[nodes] - self.time_s[a0],
                     self.speed_mps[nodes], self.grade_rad[nodes], self.segment[nodes])


def load_cycle(spec: str, base_dir: Path | None = None) -> Cycle:
    """Load a built-in cycle by name (see ``BUILTIN_CYCLES``) or a CSV file.

    CSV columns: ``time_s``, ``speed_mps`` (required); ``grade_rad`` or ``grade_percent`` or ``elevation_m``
    (optional, default flat); ``segment`` (optional). Lines starting with '#' are comments.
    Relative paths are resolved against ``base_dir`` (the problem file's folder).
    """
    if spec in BUILTIN_CYCLES:
        path = data_path("cycles", BUILTIN_CYCLES[spec])
        name = spec
    else:
        path = Path(spec)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        name = path.stem
        if not path.is_file():
            raise CycleError(f"cycle file {path} not found (and {spec!r} is not a built-in cycle: "
                             f"{', '.join(sorted(BUILTIN_CYCLES))})")
    if path.stat().st_size > MAX_FILE_BYTES:
        raise CycleError(f"cycle file {path}: {path.stat().st_size} bytes; a cycle file is at most {MAX_FILE_BYTES} "
                         "bytes")
    try:
        df = pd.read_csv(path, comment="#")
    except Exception as exc:  # pandas raises several types for malformed files
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CycleError(f"cycle file {path}: cannot be read as CSV ({first[:80]})") from None
    for col in ("time_s", "speed_mps"):
        if col not in df.columns:
            found = ", ".join(map(str, df.columns))
            raise CycleError(f"cycle file {path}: missing column {col!r} (columns found: {found[:80]})")
    try:
        t = df["time_s"].to_numpy(float)
        v = df["speed_mps"].to_numpy(float)
    except ValueError:
        raise CycleError(f"cycle file {path}: time_s and speed_mps must be numbers") from None
    check_trace(t, v, f"cycle file {path}")
    if "grade_rad" in df.columns:
        grade = df["grade_rad"].to_numpy(float)
    elif "grade_percent" in df.columns:
        grade = np.arctan(df["grade_percent"].to_numpy(float) / 100.0)
    elif "elevation_m" in df.columns:
        ds = 0.5 * (v[1:] + v[:-1]) * np.diff(t)
        dh = np.diff(df["elevation_m"].to_numpy(float))
        g_int = np.arctan2(dh, np.maximum(ds, 1e-9))
        grade = np.concatenate([g_int, g_int[-1:]])
    else:
        grade = np.zeros_like(t)
    if not np.all(np.isfinite(grade)) or np.any(np.abs(grade) > 0.5):
        raise CycleError(f"cycle file {path}: grade must be finite and below 0.5 rad")
    seg = df["segment"].astype(str).to_numpy() if "segment" in df.columns else np.full(len(t), "default")
    return Cycle(name, t - t[0], v, grade, seg)


def two_launches_cycle() -> Cycle:
    """A synthetic 77 s cycle for tests and quick benchmarks: 0 -> 12 m/s at 0.8 m/s^2, 8 s cruise, braking at
    1 m/s^2 to a stop, twice (one-second intervals, level road)."""
    v = np.concatenate([[0, 0], np.linspace(0, 12, 16)[1:], np.full(8, 12.0), np.linspace(12, 0, 13)[1:], [0, 0]])
    v = np.concatenate([v, v])
    return Cycle("two_launches", np.arange(len(v), dtype=float), v, np.zeros(len(v)), np.full(len(v), "primary"))
