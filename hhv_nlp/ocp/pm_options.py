"""The choices a power-management benchmark problem may name, and its warm-start folder check.

Kept apart from the solvers so that reading and validating a problem file (``hhv_nlp.problem``, ``hhv-nlp
validate``) loads no solver.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

SOLVE_METHODS = ("collocation", "envelope")  # option method (envelope: hhv_nlp/ocp/envelope.py)
SEARCH_MOVES = ("trust", "gain")  # how a clutch-search move picks its flips
RELAXED_RETRIES = ("rules", "none")  # option relaxed_retry: solve a failed relaxed solve again from the rules, or not
ROUNDING_BUDGETS = ("braking", "cycle")  # option envelope_rounding (hhv_nlp/ocp/envelope.py, step 3)
# the settings a problem file gives the envelope method (the default method): what a user must decide. Its other
# settings are internal, with defaults that work on every followable cycle of the package (docs/benchmark.md)
ENVELOPE_OPTIONS = ("method", "transcription", "terminal", "alpha_kg", "window", "max_iter", "tol", "acceptable_tol")
# the options whose default depends on the method: the envelope method stops its solves at IPOPT's acceptable
# level; a field left at METHOD_DEFAULT takes its method's value
METHOD_DEFAULT = "method default"
METHOD_DEFAULTS = {"acceptable_tol": {"collocation": None, "envelope": 1e-2},
                   "clutch_search_passes": {"collocation": 16, "envelope": 16}}
ENVELOPE_DEFAULTS = {key: by_method["envelope"] for key, by_method in METHOD_DEFAULTS.items()}


WARM_START_COLUMNS = ("soc", "pm_displacement_fraction", "pm_torque_nm", "gear")


def read_warm_start(folder: str | Path, n_intervals: int, thermal: bool) -> pd.DataFrame:
    """The time series of a results folder to start the NLP from (option ``warm_start``).

    Raises ValueError naming the file and what is wrong when it is missing, lacks a column, or has another number
    of intervals than the cycle (``n_intervals`` rows)."""
    path = Path(folder) / "timeseries.csv"
    if not path.is_file():
        raise ValueError(f"no results time series {path} (a folder written by hhv-nlp solve is expected)")
    ts = pd.read_csv(path)
    need = WARM_START_COLUMNS + (("gas_temperature_k",) if thermal else ())
    missing = [c for c in need if c not in ts.columns]
    if missing:
        raise ValueError(f"{path}: no column {missing[0]!r} (a hybrid result is expected)")
    if len(ts) != n_intervals:
        raise ValueError(f"{path}: {len(ts)} intervals, the problem's cycle has {n_intervals} (the same cycle is "
                         "expected)")
    return ts


def benchmark_options(method: str = "envelope", **given) -> BenchmarkOptions:
    """The options of ``method`` (default: the envelope method, as in a problem file) with ``given`` set."""
    return BenchmarkOptions(method=method, **given)


@dataclass(frozen=True)
class BenchmarkOptions:
    # collocation (hhv_nlp/ocp/collocation.py) | envelope (hhv_nlp/ocp/envelope.py: the relaxation on the
    # engine-path fuel envelope, rounding at its prices, integer solves with 5 controls per interval, and the
    # clutch search)
    method: str = "collocation"
    envelope_torque_points: int = 161  # envelope: PM torques of the engine-path fuel table per interval
    # envelope: the rounding holds the relaxation's stored-energy use per braking-to-braking segment (braking) or
    # over the whole cycle (cycle)
    envelope_rounding: str = "braking"
    # envelope: the clutch continuation between the relaxation and the rounding (losses weighted by
    # |x| / (|x| + eps) for each eps in turn; empty: round the relaxed solution), each step capped at
    # envelope_smoothing_max_iter iterations
    envelope_smoothing: tuple[float, ...] = (0.3, 0.1)
    envelope_smoothing_max_iter: int = 60
    transcription: str = "trapezoidal"  # trapezoidal | hermite_simpson
    terminal: str = "penalty"  # penalty | window
    alpha_kg: float = 50.0
    window: float = 0.01
    tol: float = 1e-6
    rounding_passes: int = 4
    # step 3: with the clutch rounded, solve once more with the gears relaxed and pick the best gears at that
    # solve's PM torque (false: at the continuation's own PM torque, one whole-cycle solve less)
    rounding_gear_solve: bool = True
    max_iter: int = 3000
    clutch_smoothing: tuple[float, ...] = (0.3, 0.1, 0.03, 0.01)
    relaxed_only: bool = False
    # none | rules (a baseline-rules simulation as the first guess) | a results folder of a hybrid run on the same
    # cycle (e.g. a DP result): its timeseries.csv as the first guess
    warm_start: str = "none"
    # none | a results folder of a hybrid run on the same cycle (e.g. an earlier NLP result): steps 1-4 skipped,
    # the integer problem solved with that result's gears and clutch and the clutch search started from there
    # (to go on with a search; the relaxed bound is then not computed)
    search_from: str = "none"
    # rules | none: a relaxed solve that fails from a start other than the rules' is solved again from the baseline
    # rules' simulation (the failure noted)
    relaxed_retry: str = "rules"
    continuation_max_iter: int = 1500  # a continuation step that needs more is abandoned (rounding goes on)
    # a clutch-search re-solve stops here (None: max_iter); its last iterate counts if it meets every constraint
    # to FEASIBLE_AT_LIMIT (a feasible integer solution, possibly not yet optimal for its pattern), else the move
    # fails
    clutch_search_max_iter: int | None = None
    # IPOPT's "acceptable" stop, off unless acceptable_tol is given: every solve also ends (status
    # Solved_To_Acceptable_Level) after 15 iterations in a row with overall error <= acceptable_tol, constraint
    # violation <= 1e-6 and relative objective change <= acceptable_obj_change_tol
    acceptable_tol: float | None | str = METHOD_DEFAULT  # None (collocation) | 1e-2 (envelope)
    acceptable_obj_change_tol: float = 1e-7
    # re-solves of the costate-priced clutch search (step 5 of either method); 0: off
    clutch_search_passes: int | str = METHOD_DEFAULT
    clutch_search_moves: str = "trust"  # trust | gain (how a search move picks its flips, module docstring)
    clutch_search_trust: float = 0.05  # trust: summed |SOC change| of the flips in the first move (halved on failure)
    clutch_search_fraction: float = 0.25  # gain: share of the priced flips in the first move (halved on failure)
    # re-solves of the window search (step 6, after the clutch search); 0: off
    window_search_passes: int = 0
    window_search_length: int = 30  # intervals per window of the window search
    # a window re-solve may change this many intervals either side of the window, everything else held (None: the
    # whole cycle is re-solved)
    window_search_margin: int | None = None
    # with a margin: when no untried window is priced as paying, the whole cycle is re-solved with the current
    # integers (its node states between the windows free again) up to this many times; one that pays opens every
    # window again (0: off)
    window_search_polish: int = 0

    def __post_init__(self) -> None:
        for key, by_method in METHOD_DEFAULTS.items():
            if getattr(self, key) == METHOD_DEFAULT:
                object.__setattr__(self, key, by_method.get(self.method, by_method["collocation"]))
