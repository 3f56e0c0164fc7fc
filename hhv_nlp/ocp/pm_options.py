"""The choices a power-management benchmark problem may name, and its warm-start folder check.

Kept apart from the solvers so that reading and validating a problem file (``hhv_nlp.problem``, ``hhv-nlp
validate``) loads no solver.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

SOLVE_METHODS = ("collocation", "envelope")  # option method (envelope: hhv_nlp/ocp/envelope.py)
SEARCH_MOVES = ("trust", "gain")  # how a clutch-search move picks its flips
RELAXED_RETRIES = ("rules", "none")  # option relaxed_retry: solve a failed relaxed solve again from the rules, or not
ROUNDING_BUDGETS = ("braking", "cycle")  # option envelope_rounding (hhv_nlp/ocp/envelope.py, step 2)
# options of the collocation method that the envelope method has no use for: a problem file that sets one away from
# its default is told so instead of having it ignored (it solves from a flat start, has no continuation, window
# search or search_from)
ENVELOPE_UNUSED = ("warm_start", "search_from", "relaxed_only", "window_search_passes", "window_search_polish")
ENVELOPE_ONLY = ("envelope_torque_points", "envelope_rounding")  # options the collocation method has no use for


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
