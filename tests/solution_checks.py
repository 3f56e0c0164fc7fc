"""Checks shared by the tests of the benchmark NLP's methods."""

import numpy as np
import pytest


def assert_integer_solution(cycle, sol, soc_final: float) -> None:
    """A benchmark solution ``sol`` on ``cycle`` is integer and feasible: its relaxed bound at or below it, a gear
    wherever the truck moves and none where it stands, the clutch 0 or 1 with no stroke when open, and the final
    SOC at the target (the terminal penalty's tolerance)."""
    assert sol.relaxed_cost <= sol.total_cost + 1e-9
    moving = cycle.v_mean > 1e-3
    assert np.all(sol.gear[moving] >= 1) and np.all(sol.gear[~moving] == 0)
    assert set(np.unique(sol.engaged)) <= {0.0, 1.0}
    assert np.all(sol.x[sol.engaged == 0] == 0)  # an open clutch has no stroke
    assert sol.soc[-1] == pytest.approx(soc_final, abs=2e-3)
