"""Acceleration and gradeability NLPs against independent cross-checks; IPOPT status handling."""

import copy

import numpy as np
import pytest

from hhv_nlp.cli import main
from hhv_nlp.cycles import MPH
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.ocp import performance as P

V45 = 45 * MPH


@pytest.fixture(scope="module")
def trucks(fmtv_vehicle):
    v = copy.deepcopy(fmtv_vehicle)
    return {s: build_truck(v, dict(v["design"], engine_scale=s)) for s in (1.0, 0.94)}


@pytest.fixture(scope="module")
def engine_only(trucks):
    out = {}
    for s, tr in trucks.items():
        sim = P.full_throttle_simulation(tr, V45, 0.0, "adiabatic", 0.4, False)
        out[s] = (sim, P.acceleration_nlp(tr, V45, 0.0, "adiabatic", 0.4, False, sim, intervals=20))
    return out


@pytest.mark.slow
def test_acceleration_nlp_not_slower_than_full_throttle_and_within_3_percent(engine_only):
    for sim, nlp in engine_only.values():
        assert nlp["status"] == "Solve_Succeeded"
        assert nlp["time_s"] <= sim["time_s"] * (1 + 2e-4)  # discretisation slack (measured +0.011 % at s 0.94)
        assert nlp["time_s"] >= sim["time_s"] * 0.97
        assert 0 < nlp["time_25mph_s"] < nlp["time_s"]


@pytest.mark.slow
@pytest.mark.parametrize("scale", [0.975, 1.01])
def test_acceleration_nlp_holds_where_the_monotone_barrier_alone_failed(fmtv_vehicle, scale):
    """At s = 0.975 IPOPT's monotone barrier update stopped at its iteration limit, at s = 1.01 in a local minimum
    5.6 % above the forward run (the design study's scan, benchmarks/acceleration_scales.py); with the adaptive
    retry both end within SIMULATION_SLACK of the forward run."""
    tr = build_truck(copy.deepcopy(fmtv_vehicle), dict(fmtv_vehicle["design"], engine_scale=scale))
    sim = P.full_throttle_simulation(tr, V45, 0.0, "adiabatic", 0.6, False)
    nlp = P.acceleration_nlp(tr, V45, 0.0, "adiabatic", 0.6, False, sim)
    assert nlp["time_s"] <= sim["time_s"] * (1 + P.SIMULATION_SLACK)
    assert nlp["time_s"] >= sim["time_s"] * 0.97


@pytest.mark.slow
def test_smaller_engine_is_slower(engine_only):
    assert engine_only[0.94][1]["time_s"] > engine_only[1.0][1]["time_s"]
    assert engine_only[0.94][0]["time_s"] > engine_only[1.0][0]["time_s"]


@pytest.mark.slow
def test_full_accumulator_is_faster(trucks, engine_only):
    tr = trucks[0.94]
    sim1 = P.full_throttle_simulation(tr, V45, 1.0, "adiabatic", 0.4, True)
    assert sim1["time_s"] < engine_only[0.94][0]["time_s"] - 3.0
    nlp1 = P.acceleration_nlp(tr, V45, 1.0, "adiabatic", 0.4, True, sim1, intervals=20)
    assert nlp1["time_s"] <= sim1["time_s"] * (1 + 1e-4)
    assert nlp1["time_s"] < engine_only[0.94][1]["time_s"]


@pytest.mark.slow
def test_transcription_refinement_converges(trucks):
    tr = trucks[1.0]
    sim = P.full_throttle_simulation(tr, V45, 0.0, "adiabatic", 0.4, False)
    t = [P.acceleration_nlp(tr, V45, 0.0, "adiabatic", 0.4, False, sim, intervals=n)["time_s"] for n in (8, 16, 32)]
    assert abs(t[2] - t[1]) < abs(t[1] - t[0])


@pytest.mark.parametrize("grade", [2.0, 3.0])
def test_gradeability_nlp_matches_rootfind(trucks, grade):
    import numpy as np

    for tr in trucks.values():
        nlp = P.gradeability_nlp(tr, float(np.arctan(grade / 100)))
        ref = P.gradeability_rootfind(tr, float(np.arctan(grade / 100)))
        assert nlp["gear"] == ref["gear"]
        assert abs(nlp["speed_mps"] - ref["speed_mps"]) / MPH < 0.1
        # at that speed the force balance holds with no excess (the engine is at its limit)
        assert abs(float(P.excess_force(tr, nlp["speed_mps"], nlp["gear"], float(np.arctan(grade / 100))))) < 5.0


def test_steeper_grade_is_slower(trucks):
    import numpy as np

    tr = trucks[1.0]
    v2 = P.gradeability_rootfind(tr, float(np.arctan(0.02)))["speed_mps"]
    v3 = P.gradeability_rootfind(tr, float(np.arctan(0.03)))["speed_mps"]
    v6 = P.gradeability_rootfind(tr, float(np.arctan(0.06)))["speed_mps"]
    assert v2 > v3 > v6


@pytest.mark.slow
def test_infeasible_acceleration_reported_with_ipopt_status(tmp_path, capsys):
    prob = tmp_path / "a.yaml"
    prob.write_text("name: a\ntask: acceleration\npowertrain: conventional\nsolver:\n  max_time_s: 5\n"
                    "  intervals_per_phase: 6\n  cases:\n    - {label: c, engine_scale: 1.0, soc_initial: 0.0}\n")
    out = tmp_path / "out"
    rc = main(["solve", str(prob), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 1
    assert "IPOPT status" in err and ("Infeasible" in err or "Restoration_Failed" in err)
    assert "Traceback" not in err
    assert not out.exists()


def test_table_2_with_the_appendix_engine(fmtv_vehicle):
    """Paper Table 2 on the engine of the appendix (246 kW at 2400 rpm, speed and torque scaled): at s = 1 both
    grades and 0-45 mph in 24 s are met; at s = 0.94 both grades are met and 0-45 mph takes 24 +- 0.5 s with the
    task's default shift interruption (the paper's active constraint, docs/calibration.md)."""
    from hhv_nlp.tasks.acceleration import SPEC

    shift = SPEC["shift_time_s"].default
    for s in (1.0, 0.94):
        t = build_truck(copy.deepcopy(fmtv_vehicle), dict(fmtv_vehicle["design"], engine_scale=s))
        assert P.gradeability_rootfind(t, float(np.arctan(0.02)))["speed_mps"] > 55 * MPH
        assert P.gradeability_rootfind(t, float(np.arctan(0.03)))["speed_mps"] > 45 * MPH
        time_s = P.full_throttle_simulation(t, 45 * MPH, 0.0, "adiabatic", shift, use_pm=False)["time_s"]
        if s == 1.0:
            assert time_s < 24.0
        else:
            assert time_s == pytest.approx(24.0, abs=0.5)
