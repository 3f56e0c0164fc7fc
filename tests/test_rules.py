"""Baseline rules (paper §6): each branch."""

import pytest

from hhv_nlp.control.rules import PMLimits, baseline_rules

LIM = PMLimits(motor_max=1500.0, pump_min=-1800.0)
P_MAX = 420e5


def test_braking_regenerates_up_to_pump_limit():
    assert baseline_rules(-1000.0, 0.5, 250e5, P_MAX, LIM) == -1000.0
    assert baseline_rules(-3000.0, 0.5, 250e5, P_MAX, LIM) == -1800.0  # friction brakes take the rest


def test_braking_with_full_accumulator_or_at_pressure_limit_uses_friction_only():
    assert baseline_rules(-1000.0, 1.0, 250e5, P_MAX, LIM) == 0.0
    assert baseline_rules(-1000.0, 0.7, 421e5, P_MAX, LIM) == 0.0


def test_traction_motor_first_engine_supplements():
    assert baseline_rules(800.0, 0.4, 250e5, P_MAX, LIM) == 800.0
    assert baseline_rules(4000.0, 0.4, 250e5, P_MAX, LIM) == 1500.0  # the engine supplies 2500


def test_traction_with_empty_accumulator_engine_only_and_never_charges():
    assert baseline_rules(800.0, 0.0, 100e5, P_MAX, LIM) == 0.0
    # the engine never charges: no positive demand ever yields a pumping request
    for soc in (0.0, 0.2, 0.9):
        assert baseline_rules(500.0, soc, 200e5, P_MAX, LIM) >= 0.0
    assert baseline_rules(0.0, 0.5, 200e5, P_MAX, LIM) == 0.0


@pytest.mark.parametrize("demand", [-5000.0, -100.0, 50.0, 9000.0])
def test_request_never_exceeds_demand_in_magnitude(demand):
    r = baseline_rules(demand, 0.5, 200e5, P_MAX, LIM)
    assert abs(r) <= abs(demand) and r * demand >= 0
