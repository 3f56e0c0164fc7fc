"""The evaluation of one design (paper §7): fuel economy over the cycle with a rule-based controller and the Table 2
constraints, one function used by the hypercube, the multi-start SQP and their tests.

Constraints, each as a margin that is >= 0 when met:

- ``acceleration``: limit_s - t(0 -> target speed) [s], from the acceleration NLP (:func:`acceleration_nlp`, its
  forward full-throttle run as the first guess), engine only, accumulator empty, as the paper does;
- ``grade_<g>``: v_max(g) - v_min(g) [mph] on each grade, from the gradeability NLP, engine only;
- ``trace``: -(intervals of the cycle the truck could not follow) (the backward-facing simulation follows the trace
  exactly where it can: the paper's mean speed error below 1 mph is then zero);
- ``precharge``: p_max - precharge pressure [bar]: the accumulator's pressure limit above the pressure of its
  empty state, without which no state of charge is allowed (the simulation is then not run).

The truck's mass does not depend on the design, so with the accumulator empty and the engine alone the Table 2
constraints see the engine scale s only: they are computed by the NLPs once per distinct s
(:meth:`DesignEvaluator.exact_performance`, cached), or, for a study over a range of s, on TABLE_SCALES scales
across it and interpolated (:class:`PerformanceTable`, shape-preserving cubic, its error at the midpoints measured
by the NLPs and reported, the margins backed off by it; the study's optimum is checked by the NLPs). The peak
pressure is held to p_max by the rules themselves (they reduce the stroke where the pressure would pass it), so it
is reported, not constrained.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hhv_nlp.cycles import MPH, Cycle
from hhv_nlp.models.design import DESIGN_BOUNDS, DESIGN_NAMES
from hhv_nlp.sequential.parallel import run_all


@dataclass(frozen=True)
class DesignSpace:
    """Bounds of the six design variables in the units of their names (default: the paper's Table 1); a variable
    with lower = upper is held at that value."""

    lower: tuple[float, ...] = tuple(DESIGN_BOUNDS[n][0] for n in DESIGN_NAMES)
    upper: tuple[float, ...] = tuple(DESIGN_BOUNDS[n][1] for n in DESIGN_NAMES)

    def design(self, u) -> dict:
        """The design (by name) at unit-cube coordinates ``u`` (each in [0, 1])."""
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        x = lo + np.clip(np.asarray(u, float), 0.0, 1.0) * (hi - lo)
        return {n: float(v) for n, v in zip(DESIGN_NAMES, x, strict=True)}

    def unit(self, design: dict) -> np.ndarray:
        """Unit-cube coordinates of a design (the inverse of :meth:`design`; 0 for a variable held fixed, lower =
        upper)."""
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        span = hi - lo
        return np.where(span > 0, (np.array([design[n] for n in DESIGN_NAMES]) - lo) / np.where(span > 0, span, 1.0),
                        0.0)

    @property
    def free(self) -> np.ndarray:
        """Which variables vary (lower < upper)."""
        return np.asarray(self.upper) > np.asarray(self.lower)


@dataclass(frozen=True)
class Table2:
    """The performance constraints (paper Table 2) and how they are evaluated."""

    target_speed_mph: float = 45.0
    limit_s: float = 24.0
    shift_time_s: float = 0.6  # the acceleration problem's calibrated torque interruption (docs/calibration.md)
    intervals_per_phase: int = 30
    grades_percent: tuple[float, ...] = (2.0, 3.0)
    min_speeds_mph: tuple[float, ...] = (55.0, 45.0)


TABLE_SCALES = 9  # engine scales the Table 2 quantities are computed at for a study over a range of s


@dataclass(frozen=True)
class PerformanceTable:
    """The Table 2 quantities at a few engine scales, interpolated between them (PCHIP: monotone where the data
    are, no overshoot), with the largest error found at the midpoints."""

    scales: tuple[float, ...]
    time_s: tuple[float, ...]
    grade_speeds_mph: tuple[tuple[float, ...], ...]  # per scale, per grade
    max_error: dict = field(default_factory=dict)  # largest |interpolated - NLP| at the midpoints, per quantity

    def __call__(self, engine_scale: float) -> dict:
        from scipy.interpolate import PchipInterpolator

        s = np.clip(float(engine_scale), self.scales[0], self.scales[-1])
        t = float(PchipInterpolator(self.scales, self.time_s)(s))
        v = PchipInterpolator(self.scales, np.asarray(self.grade_speeds_mph), axis=0)(s)
        return {"time_s": t, "grade_speeds_mph": [float(x) for x in np.atleast_1d(v)]}


def performance_table(evaluate: DesignEvaluator, lo: float, hi: float, executor, n: int = TABLE_SCALES,
                      quiet: bool = True) -> PerformanceTable:
    """:class:`PerformanceTable` of ``evaluate``'s truck on ``n`` scales over [lo, hi], and its error at the n - 1
    midpoints, each point an NLP task on ``executor`` (:func:`~hhv_nlp.sequential.parallel.run_all`)."""

    grid = np.linspace(lo, hi, n)
    mids = 0.5 * (grid[1:] + grid[:-1])

    def progress(k, total, _):
        if not quiet:
            print(f"  Table 2 at engine scale {k}/{total} (acceleration and gradeability NLPs)", flush=True)
    got = run_all(evaluate.exact_performance, [(float(s),) for s in np.r_[grid, mids]], executor, progress)
    table = PerformanceTable(tuple(grid), tuple(g["time_s"] for g in got[:n]),
                             tuple(tuple(g["grade_speeds_mph"]) for g in got[:n]))
    err = {"time_s": 0.0, "grade_speeds_mph": 0.0}
    for s, exact in zip(mids, got[n:], strict=True):
        est = table(s)
        err["time_s"] = max(err["time_s"], abs(est["time_s"] - exact["time_s"]))
        err["grade_speeds_mph"] = max(err["grade_speeds_mph"], float(np.max(np.abs(
            np.subtract(est["grade_speeds_mph"], exact["grade_speeds_mph"])))))
    return PerformanceTable(table.scales, table.time_s, table.grade_speeds_mph, err)


@dataclass
class DesignEvaluator:
    """Evaluates designs of one truck on one cycle (module docstring).

    Parameters
    ----------
    vehicle : the validated vehicle mapping (``hhv_nlp.problem.load_vehicle``), its pressure limit the stage's p_max.
    cycle : the duty cycle.
    fidelity, soc_initial : the accumulator model and the initial state of charge of the rules' run.
    controller : the rule-based controller (``baseline_rules``, or ``improved_rules`` with ``rules``).
    table2 : the performance constraints.
    rules : the :class:`~hhv_nlp.control.improved_rules.ImprovedRules` of ``improved_rules``.
    """

    vehicle: dict
    cycle: Cycle
    fidelity: str = "adiabatic"
    soc_initial: float = 0.5
    controller: str = "baseline_rules"
    table2: Table2 = field(default_factory=Table2)
    table: PerformanceTable | None = None  # Table 2 interpolated over s (None: the NLPs at every distinct s)
    rules: Any = None
    _performance: dict = field(default_factory=dict, repr=False)

    @property
    def p_max_bar(self) -> float:
        return float(self.vehicle["accumulator"]["max_pressure_bar"])

    def constraint_names(self) -> list[str]:
        return ["acceleration"] + [f"grade_{g:g}" for g in self.table2.grades_percent] + ["trace", "precharge"]

    def performance(self, engine_scale: float) -> dict:
        """Table 2 at engine scale ``engine_scale``: from :attr:`table` where there is one, else
        :meth:`exact_performance`."""
        return self.table(engine_scale) if self.table is not None else self.exact_performance(engine_scale)

    def exact_performance(self, engine_scale: float) -> dict:
        """Table 2 at engine scale ``engine_scale`` (engine only, accumulator empty): the 0 -> target time [s] and
        the highest steady speed on each grade [mph], by the NLPs; cached per scale."""
        from hhv_nlp.models.powertrain import build_truck
        from hhv_nlp.ocp.performance import acceleration_nlp, full_throttle_simulation, gradeability_nlp

        key = round(float(engine_scale), 12)
        if key not in self._performance:
            o = self.table2
            truck = build_truck(self.vehicle, dict(self.vehicle["design"], engine_scale=key))
            v = o.target_speed_mph * MPH
            sim = full_throttle_simulation(truck, v, 0.0, "adiabatic", o.shift_time_s, False)
            acc = acceleration_nlp(truck, v, 0.0, "adiabatic", o.shift_time_s, False, sim, o.intervals_per_phase)
            grades = [gradeability_nlp(truck, float(np.arctan(g / 100.0)))["speed_mps"] / MPH
                      for g in o.grades_percent]
            self._performance[key] = {"time_s": float(acc["time_s"]), "grade_speeds_mph": grades}
        return self._performance[key]

    def performance_margins(self, perf: dict, backoff: bool = False) -> dict:
        """The Table 2 margins (>= 0 when met) of :meth:`performance`'s figures; ``backoff``: each less the
        :attr:`table`'s measured interpolation error, so that a design the table finds on a limit meets it by the
        NLPs too (an optimum sits on the active limit, where the table's error would otherwise decide)."""
        o = self.table2
        err = self.table.max_error if backoff and self.table is not None else {}
        margins = {"acceleration": o.limit_s - perf["time_s"] - err.get("time_s", 0.0)}
        for g, v_min, v in zip(o.grades_percent, o.min_speeds_mph, perf["grade_speeds_mph"], strict=True):
            margins[f"grade_{g:g}"] = v - v_min - err.get("grade_speeds_mph", 0.0)
        return margins

    def __call__(self, design: dict) -> dict:
        """One design (by name, Table 1 units): fuel economy, the constraint margins (module docstring) and whether
        every one is met."""
        from hhv_nlp.models import accumulator as acc
        from hhv_nlp.models.design import Design, truck_fields
        from hhv_nlp.models.powertrain import build_truck
        from hhv_nlp.simulate import simulate_hybrid

        t0 = time.perf_counter()
        perf = self.performance(design["engine_scale"])
        margins = self.performance_margins(perf, backoff=True)
        d = truck_fields(Design.from_mapping(design))["accumulator"]
        th = acc.AccumulatorThermal(ambient_temperature_k=self.vehicle["accumulator"]["ambient_temperature_k"])
        precharge = float(acc.precharge_pressure(d, th)) / 1e5
        margins["precharge"] = self.p_max_bar - precharge
        out = {"design": dict(design), "time_0_target_s": perf["time_s"], "grade_speeds_mph": perf["grade_speeds_mph"],
               "precharge_bar": precharge}
        if margins["precharge"] <= 0:  # no state of charge allowed: nothing to simulate
            margins["trace"] = -float(self.cycle.n_intervals)
            out.update(fuel_economy_mpg=float("nan"), charge_neutral_mpg=float("nan"), peak_pressure_bar=float("nan"))
        else:
            truck = build_truck(self.vehicle, design)
            s = simulate_hybrid(truck, self.cycle, self.fidelity, self.soc_initial, self.controller,
                                rules=self.rules).summary
            margins["trace"] = -float(s["trace_miss_intervals"])
            out.update(fuel_economy_mpg=s["fuel_economy_mpg"], charge_neutral_mpg=s["charge_neutral_fuel_economy_mpg"],
                       peak_pressure_bar=s["max_accumulator_pressure_bar"])
        out["margins"] = margins
        out["feasible"] = bool(all(m >= 0 for m in margins.values()))
        out["seconds"] = time.perf_counter() - t0
        return out
