"""The co-design: the smallest engine scale of each Table 2 requirement against a bisection on (and a re-solve
of) its own NLP, and the co-design loop on a short cycle against the benchmark at its start and the DP at its
optimum."""

import copy
from dataclasses import replace

import numpy as np
import pytest

from hhv_nlp.cycles import MPH, two_launches_cycle
from hhv_nlp.models.design import DESIGN_NAMES
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.ocp.engine_sizing import smallest_scale_acceleration, smallest_scale_gradeability
from hhv_nlp.ocp.performance import acceleration_nlp, full_throttle_simulation, gradeability_nlp


def _time(truck, s):
    t = replace(truck, engine_scale=s)
    sim = full_throttle_simulation(t, 45 * MPH, 0.0, "adiabatic", 0.6, False)
    return acceleration_nlp(t, 45 * MPH, 0.0, "adiabatic", 0.6, False, sim)["time_s"]


@pytest.mark.slow  # three acceleration NLPs
def test_smallest_scale_for_the_acceleration_is_the_root_of_the_acceleration_nlp(hybrid_truck):
    """The scale the NLP finds is a bisection's last bracket: the acceleration NLP misses 24 s just below it and
    meets it just above (5e-4 either side). Its multiplier, d s_min / d limit, against the same two re-solves:
    the inverse of their slope d t / d s."""
    r = smallest_scale_acceleration(hybrid_truck, 45 * MPH, 24.0, 0.6, (0.9, 1.1))
    s, h = r["engine_scale"], 5e-4
    below, above = _time(hybrid_truck, s - h), _time(hybrid_truck, s + h)
    assert below > 24.0 > above
    assert r["time_s"] == pytest.approx(24.0, abs=1e-4)
    assert r["d_scale_d_limit"] == pytest.approx(2 * h / (above - below), rel=0.1)


@pytest.mark.parametrize("grade, v_min", [(2.0, 55.0), (3.0, 45.0)])
def test_smallest_scale_on_a_grade_holds_the_speed_just_so(hybrid_truck, grade, v_min):
    rad = float(np.arctan(grade / 100.0))
    r = smallest_scale_gradeability(hybrid_truck, rad, v_min * MPH, (0.5, 1.1))
    s = r["engine_scale"]
    at = gradeability_nlp(replace(hybrid_truck, engine_scale=s), rad)["speed_mps"] / MPH
    below = gradeability_nlp(replace(hybrid_truck, engine_scale=0.99 * s), rad)["speed_mps"] / MPH
    assert at == pytest.approx(v_min, abs=0.01)
    assert below < v_min - 0.1


@pytest.fixture(scope="module")
def launch_codesign(fmtv_vehicle):
    """The co-design on the two-launch cycle, adiabatic, SOC 0.3 -> 0.3, the engine scale held (the cycle says
    nothing of performance) and the other five variables free within Table 1."""
    from hhv_nlp.models.design import DESIGN_BOUNDS
    from hhv_nlp.ocp.codesign import codesign
    from hhv_nlp.ocp.envelope import EnvelopeNLP
    from hhv_nlp.ocp.pm_options import benchmark_options

    cyc = two_launches_cycle()
    d0 = dict(fmtv_vehicle["design"])

    def build(d):
        return EnvelopeNLP(build_truck(copy.deepcopy(fmtv_vehicle), d), cyc, "adiabatic", 0.3, 0.3,
                           benchmark_options("envelope"))

    lo = np.array([DESIGN_BOUNDS[n][0] for n in DESIGN_NAMES])
    hi = np.array([DESIGN_BOUNDS[n][1] for n in DESIGN_NAMES])
    i_s = DESIGN_NAMES.index("engine_scale")
    lo[i_s] = hi[i_s] = d0["engine_scale"]
    return codesign(build, d0, lo, hi, max_passes=2), lo, hi, cyc, build


@pytest.mark.slow
def test_codesign_saves_fuel_within_its_bounds_and_the_dp_agrees(launch_codesign, fmtv_vehicle):
    from hhv_nlp.dp import DPOptions, solve_dp

    r, lo, hi, cyc, _ = launch_codesign
    start = r.passes[0].benchmark_cost_g
    assert r.solution.total_cost < start - 1.0  # the two-launch cycle's start is far from its optimum
    assert all(p.joint is not None for p in r.passes[:-1])  # every accepted design came from a joint NLP
    x = np.array([r.design[n] for n in DESIGN_NAMES])
    assert np.all(x >= lo - 1e-7) and np.all(x <= hi + 1e-7)
    t = r.nlp.truck  # the answer is a benchmark solution at the design, on that design's truck
    assert t.pm_displacement_m3 * 1e3 == pytest.approx(r.design["pm_displacement_l"], rel=1e-12)
    dp = solve_dp(t, cyc, "adiabatic", 0.3, 0.3, DPOptions(soc_points=801, stroke_points=41))
    assert r.solution.total_cost == pytest.approx(dp.total_cost, rel=0.01)  # the short cycle's bound (benchmark.md)
