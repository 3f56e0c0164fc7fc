"""Road load, driveline efficiency and the torque converter against hand calculations and limit cases."""

import numpy as np
import pytest

from hhv_nlp.models import driveline as dl
from hhv_nlp.models import vehicle as veh


def test_road_load_hand_calculation():
    m, m_eq = 15321.6, 15321.6 + 120.0 / 0.572**2
    v, a, grade = 20.0, 0.3, np.arctan(0.02)
    F = veh.road_load_force(v, a, grade, mass_kg=m, m_eq_kg=m_eq, rolling_coeff=0.01, drag_coeff=0.75,
                            frontal_area_m2=7.43, air_density_kg_m3=1.2)
    # by hand: inertia 4707.5 N (m_eq = 15688.4 kg), rolling 1502.1 N, grade 3004.0 N, aero 1337.4 N
    hand = 15688.36 * 0.3 + 15321.6 * 9.80665 * (0.01 * np.cos(grade) + np.sin(grade)) + 0.5 * 1.2 * 0.75 * 7.43 * 400
    assert F == pytest.approx(hand, rel=1e-4)
    assert F == pytest.approx(10551.0, rel=1e-3)
    # at standstill on the flat no force is needed
    assert veh.road_load_force(0.0, 0.0, 0.0, mass_kg=m, m_eq_kg=m_eq, rolling_coeff=0.01, drag_coeff=0.75,
                               frontal_area_m2=7.43) == 0.0


def test_transmit_is_direction_aware_and_inverse():
    T = np.array([-500.0, -1.0, 0.0, 1.0, 800.0])
    out = dl.transmit(T, 7.8, 0.8944)
    assert out[-1] == pytest.approx(800 * 7.8 * 0.8944)
    assert out[0] == pytest.approx(-500 * 7.8 / 0.8944)
    assert dl.required_input(out, 7.8, 0.8944) == pytest.approx(T)
    # power is lost in both directions
    assert abs(out[-1] / 7.8) < 800 and abs(out[0] / 7.8) > 500


def test_converter_round_trip_and_efficiency(conventional_truck):
    tc = conventional_truck.driveline.converter
    w_t = np.array([0.0, 10.0, 50.0, 100.0, 150.0])
    T_t = np.array([2000.0, 2000.0, 1000.0, 500.0, 200.0])
    w_e = tc.engine_speed(w_t, T_t)
    sr = w_t / w_e
    assert tc.torque_ratio_at(sr) * tc.pump_torque(w_e, sr) == pytest.approx(T_t, rel=1e-4)
    # stall: w_e = K(0) sqrt(T / TR(0))
    assert w_e[0] == pytest.approx(5.1 * np.sqrt(2000.0 / 2.0), rel=1e-6)
    # efficiency SR * TR <= 1 along the curve
    s = np.linspace(0, tc.max_speed_ratio, 50)
    assert np.all(s * tc.torque_ratio_at(s) <= 1.0 + 1e-9)


def test_engine_point_conserves_energy(conventional_truck):
    """Engine power >= transmission output power / gear efficiency + accessories (converter only loses)."""
    d = conventional_truck.driveline
    v = np.array([0.5, 1.0, 2.0, 5.0, 10.0, 20.0])
    for gear in range(1, 8):
        w_e, T_e, _ = d.engine_operating_point(v, 0.0, 900.0, gear, 73.3, 4000.0)
        P_out = 900.0 * d.propshaft_speed(v)
        P_e = w_e * T_e - 4000.0
        assert np.all(P_e >= P_out / d.efficiency(gear) - 1e-6)
        if gear >= 2:  # locked: equality
            assert P_e == pytest.approx(P_out / d.efficiency(gear), rel=1e-9)
    # standstill: idle, accessories only
    w_e, T_e, _ = d.engine_operating_point(0.0, 0.0, 0.0, 1, 73.3, 4000.0)
    assert w_e == pytest.approx(73.3) and T_e == pytest.approx(4000.0 / 73.3)


def test_converter_gear_at_zero_load_idles_with_bounded_curvature(conventional_truck):
    """Engine speed in the converter gear as the output torque goes to zero: the idle floor (the unfloored
    converter speed at the sqrt floor is far below idle), and a second derivative in torque that stays bounded
    (a sqrt of the torque itself has one that grows without bound, which the NLPs' Hessians inherit)."""
    import casadi as ca

    from hhv_nlp.models.torque_converter import T_SQRT_FLOOR_NM

    d = conventional_truck.driveline
    tc = d.converter
    assert tc.capacity_factor_at(tc.max_speed_ratio) * np.sqrt(T_SQRT_FLOOR_NM) < 0.2 * 73.3
    w_prop, T = 5.0, ca.SX.sym("T")
    w_e, _ = d.engine_point_in_gear(w_prop, 0.0, T, 1, 73.3, 3000.0)
    f = ca.Function("f", [T], [w_e, ca.hessian(w_e, T)[0]])
    speeds, curvatures = zip(*[(float(a), float(b)) for a, b in (f(t) for t in (0.0, 1e-6, 1e-3, 0.5, 2.0))],
                             strict=True)
    np.testing.assert_allclose(speeds, 73.3, atol=0.05)  # idle, within the floor's rounding
    assert max(abs(c) for c in curvatures) < 1e-2  # rad/s per (N m)^2
