"""Improved rules (paper §8): a shift map with hysteresis and the power split with engine charging, extracted from
an optimum (:mod:`hhv_nlp.control.extraction`) and read from a rules file (``controller: improved_rules``).

- Shift map: the gear regions on the (vehicle speed, driver demand) plane, one upshift-speed line per pair of
  adjacent gears, piecewise linear in the demand; the truck upshifts past a line plus half the hysteresis and
  downshifts below it minus half. The demand is the propshaft power the driver asks for over the engine's peak
  power at its design scale, so one map serves every engine size. A gear that cannot deliver the engine's share
  (torque or speed) gives way to the nearest one that can, as the stock schedule's kick-down does.
- Power split on a positive demand: engine charging is allowed below ``soc_low``, never above ``soc_high``, and in
  between only below ``speed_limit_mps``; when allowed and the demand is below what the engine gives at
  ``engine_load_fraction`` of its full load in the map's gear, the engine runs there and the PM pumps the excess.
  Otherwise the motor is used (first, while the accumulator holds fluid, the engine supplementing: the baseline
  rules) only where the cycle asks for at least ``motor_min_accel_mps2`` of acceleration, and the engine alone
  drives elsewhere (0 m/s^2 or below: the baseline rules everywhere).
- Braking: the baseline rules (regenerate as much as the PM, SOC and pressure limit allow).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from hhv_nlp.control.rules import SOC_EPS, PMLimits, baseline_rules
from hhv_nlp.models.powertrain import Truck

MPH = 0.44704  # m/s per mph
# paper §8: charging below SOC 0.3, never above 0.5, in between below 10 mph
PAPER_SOC_LOW, PAPER_SOC_HIGH, PAPER_SPEED_LIMIT_MPS = 0.3, 0.5, 10.0 * MPH
DEFAULT_LOAD_FRACTION = 0.8  # engine torque / full load while charging when the optimum shows no charging to fit
DEFAULT_HYSTERESIS_MPS = 1.0
CHARGE_SHARE_MAX_NM = 3e4  # above any propshaft torque the engine path gives (bisection bracket)


@dataclass(frozen=True)
class ShiftMap:
    """Upshift-speed lines of a shift map.

    Attributes
    ----------
    demand_fraction : (K,) increasing knots of the driver demand, propshaft power / engine peak power [-].
    upshift_speed_mps : (G-1) rows of K speeds [m/s]: row b is the line between gear b+1 and b+2 (1-based gears).
    hysteresis_mps : the width of the band around each line in which the gear is held [m/s].
    """

    demand_fraction: tuple[float, ...]
    upshift_speed_mps: tuple[tuple[float, ...], ...]
    hysteresis_mps: float = DEFAULT_HYSTERESIS_MPS

    def lines(self, demand: np.ndarray) -> np.ndarray:
        """The G-1 lines' speeds [m/s] at each demand (G-1, N), constant beyond the end knots."""
        u = np.asarray(demand, float)
        return np.vstack([np.interp(u, self.demand_fraction, row) for row in self.upshift_speed_mps])

    def gears(self, v: np.ndarray, demand: np.ndarray, moving: np.ndarray) -> np.ndarray:
        """Gear 1..G per interval by the map with hysteresis (1 at a stop: the launch gear)."""
        t = self.lines(demand)
        h = 0.5 * self.hysteresis_mps
        n_lines = t.shape[0]
        out = np.ones(len(v), dtype=int)
        g = 1
        for k in range(len(v)):
            if not moving[k]:
                g = 1
            else:
                while g <= n_lines and v[k] > t[g - 1, k] + h:
                    g += 1
                while g > 1 and v[k] < t[g - 2, k] - h:
                    g -= 1
            out[k] = g
        return out


@dataclass(frozen=True)
class PowerSplit:
    """When the engine may charge the accumulator and how hard it then runs; when the motor drives."""

    soc_low: float = PAPER_SOC_LOW
    soc_high: float = PAPER_SOC_HIGH
    speed_limit_mps: float = PAPER_SPEED_LIMIT_MPS
    engine_load_fraction: float = DEFAULT_LOAD_FRACTION
    motor_min_accel_mps2: float = 0.0

    @property
    def may_charge(self) -> bool:
        """Whether :meth:`allowed` holds anywhere at SOC >= 0 and speed >= 0 (False: the engine never charges)."""
        return self.soc_low > 0 or (self.soc_high > 0 and self.speed_limit_mps > 0)

    def allowed(self, soc, v):
        """True (array or scalar) where the engine may charge at SOC ``soc`` and vehicle speed ``v`` [m/s]."""
        soc, v = np.asarray(soc, float), np.asarray(v, float)
        return (soc < self.soc_low) | ((soc < self.soc_high) & (v < self.speed_limit_mps))


@dataclass(frozen=True)
class ImprovedRules:
    """A shift map and a power split, with where they came from (``source``) and how well they reproduce the
    optimum they were fitted to (``fit``)."""

    shift_map: ShiftMap
    split: PowerSplit = PowerSplit()
    source: dict = field(default_factory=dict)
    fit: dict = field(default_factory=dict)


def peak_power_w(truck: Truck) -> float:
    """The engine's peak full-load power at its design scale [W] (on a 1 rpm grid up to high idle)."""
    eng = truck.engine
    w = np.linspace(eng.idle_speed_rad_s, eng.high_idle_speed_rad_s, 2001)
    return float(np.max(w * eng.max_torque(w, truck.engine_scale)))


def demand_fraction(truck: Truck, T_req: np.ndarray, w_prop: np.ndarray) -> np.ndarray:
    """The driver's demand on the shift map: positive propshaft power over the engine's peak power [-]."""
    return np.maximum(np.asarray(T_req, float) * np.asarray(w_prop, float), 0.0) / peak_power_w(truck)


def charge_share(truck: Truck, cycle, gears: np.ndarray, load_fraction: float,
                 iterations: int = 50) -> np.ndarray:
    """Propshaft torque [N m] per interval at which the engine path in ``gears`` (1..G) runs the engine at
    ``load_fraction`` of its full-load torque (bisection; the engine torque rises with the propshaft torque);
    0 where the gear cannot get there within its speed limits, or the truck stands."""
    from hhv_nlp.models.engine_path import engine_points_and_shares, gear_feasibility

    N = cycle.n_intervals
    cols = np.arange(N)
    idx = np.clip(np.asarray(gears, int), 1, truck.driveline.n_gears) - 1

    def excess(T):
        w_e, T_e, T_max, w_in, _ = engine_points_and_shares(truck, cycle.v_mean, cycle.accel, T)
        ok = gear_feasibility(truck, w_e, np.minimum(T_e, T_max), T_max, w_in)[idx, cols]
        return (T_e - load_fraction * T_max)[idx, cols], ok

    lo, hi = np.zeros(N), np.full(N, CHARGE_SHARE_MAX_NM)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        above = excess(mid)[0] > 0
        hi, lo = np.where(above, mid, hi), np.where(above, lo, mid)
    T = 0.5 * (lo + hi)
    f, ok = excess(T)
    reached = ok & (np.abs(f) < 1.0) & (cycle.v_mean > 1e-3)
    return np.where(reached, T, 0.0)


def improved_request(split: PowerSplit, T_demand: float, soc: float, p_acc: float, p_max: float, lim: PMLimits,
                     v: float, accel: float, T_charge: float) -> float:
    """PM propshaft torque request [N m] of the improved rules' power split at SOC ``soc``, vehicle speed ``v``
    [m/s] and the cycle's acceleration ``accel`` [m/s^2].

    ``T_charge``: the propshaft torque the engine path gives at the split's load fraction in the map's gear.
    Charging (a pumping request of the excess, within the pump's limit) applies on a positive demand below
    ``T_charge`` where the split allows it and the accumulator has room; the motor drives on a positive demand
    only at ``split.motor_min_accel_mps2`` or more; braking is the baseline rules'.
    """
    if T_demand > 0.0:
        if bool(split.allowed(soc, v)) and T_demand < T_charge and soc < 1.0 - SOC_EPS and p_acc < p_max:
            return max(T_demand - T_charge, lim.pump_min)
        if accel < split.motor_min_accel_mps2:
            return 0.0
    return baseline_rules(T_demand, soc, p_acc, p_max, lim)


# ---------------------------------------------------------------------------------------------- rules files
RULES_KIND = "improved_rules"


def rules_to_dict(rules: ImprovedRules) -> dict:
    sm = rules.shift_map
    return {
        "kind": RULES_KIND,
        "shift_map": {"demand_fraction": [float(x) for x in sm.demand_fraction],
                      "upshift_speed_mps": [[float(x) for x in row] for row in sm.upshift_speed_mps],
                      "hysteresis_mps": float(sm.hysteresis_mps)},
        "power_split": {k: float(v) for k, v in asdict(rules.split).items()},
        "source": rules.source,
        "fit": rules.fit,
    }


def write_rules(rules: ImprovedRules, path: Path, header: str = "") -> None:
    """Write a rules file (YAML) to ``path``: through a temporary file, so a failure leaves an earlier file whole."""
    import yaml

    text = "".join(f"# {line}\n" for line in header.splitlines()) + yaml.safe_dump(rules_to_dict(rules),
                                                                                     sort_keys=False)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def read_rules(path: Path, n_gears: int, what: str) -> ImprovedRules:
    """A rules file, validated: every error names ``what`` (the file and key that pointed here), the rules file and
    the key (:class:`~hhv_nlp.schema.ProblemError`)."""
    from hhv_nlp.schema import Field, ProblemError, short, validate
    from hhv_nlp.yaml_input import read_yaml

    if not path.is_file():
        raise ProblemError(f"{what}: rules file {short(str(path))} does not exist (write one with "
                           "hhv-nlp extract-rules RESULT_DIR --out FILE)")
    src = f"{what}: rules file {short(str(path))}"
    try:
        raw = read_yaml(path)[0]
    except ProblemError as exc:
        raise ProblemError(f"{what}: {exc}") from None
    if not isinstance(raw, dict) or not isinstance(raw.get("shift_map"), dict):
        raise ProblemError(f"{src}: expected a mapping with keys kind, shift_map (a mapping), power_split")
    raw = dict(raw, shift_map=dict(raw["shift_map"]))
    if "upshift_speed_mps" not in raw["shift_map"]:
        raise ProblemError(f"{src}: missing required key 'shift_map.upshift_speed_mps'")
    rows = raw["shift_map"].pop("upshift_speed_mps")
    spec = {
        "kind": Field("str", choices=(RULES_KIND,)),
        "shift_map": {"demand_fraction": Field("numbers", lo=0.0, hi=10.0, min_length=1, increasing=True),
                      "hysteresis_mps": Field("number", DEFAULT_HYSTERESIS_MPS, lo=0.0, hi=10.0)},
        "power_split": {"soc_low": Field("number", PAPER_SOC_LOW, lo=0.0, hi=1.0),
                        "soc_high": Field("number", PAPER_SOC_HIGH, lo=0.0, hi=1.0),
                        "speed_limit_mps": Field("number", PAPER_SPEED_LIMIT_MPS, lo=0.0, hi=100.0),
                        "engine_load_fraction": Field("number", DEFAULT_LOAD_FRACTION, lo=0.05, hi=1.0),
                        "motor_min_accel_mps2": Field("number", 0.0, lo=-10.0, hi=10.0)},
        "source": Field("mapping", {}),
        "fit": Field("mapping", {}),
    }
    r = validate(raw, spec, src, "")
    sm = r["shift_map"]
    if not isinstance(rows, list):
        raise ProblemError(f"{src}: key 'shift_map.upshift_speed_mps': expected a list of lines, got {short(rows)}")
    K = len(sm["demand_fraction"])
    if len(rows) != n_gears - 1:
        raise ProblemError(f"{src}: key 'shift_map.upshift_speed_mps': expected {n_gears - 1} lines (the truck has "
                           f"{n_gears} gears), got {len(rows)}")
    for b, row in enumerate(rows):
        if (not isinstance(row, list) or len(row) != K
                or not all(isinstance(x, int | float) and not isinstance(x, bool) and 0.0 <= x <= 100.0 for x in row)):
            raise ProblemError(f"{src}: key 'shift_map.upshift_speed_mps[{b}]': expected {K} speeds in [0, 100] m/s "
                               f"(one per demand knot), got {short(repr(row))}")
    if any(rows[b + 1][j] < rows[b][j] for b in range(len(rows) - 1) for j in range(K)):
        raise ProblemError(f"{src}: key 'shift_map.upshift_speed_mps': each gear's line must lie at or above the "
                           "previous gear's at every demand knot")
    ch = r["power_split"]
    if ch["soc_high"] < ch["soc_low"]:
        raise ProblemError(f"{src}: key 'power_split.soc_high': expected at least soc_low ({ch['soc_low']:g}), got "
                           f"{ch['soc_high']:g}")
    return ImprovedRules(ShiftMap(tuple(sm["demand_fraction"]), tuple(tuple(float(x) for x in row) for row in rows),
                                  sm["hysteresis_mps"]), PowerSplit(**ch), r["source"], r["fit"])
