"""Pump/motor losses: finite at x = 0, efficiency <= 1, the paper's efficiency form, trends, speed limit."""

import numpy as np
import pytest

from hhv_nlp.models import pump_motor as pm

P = pm.PumpMotorParams()
D = 0.38e-3


def test_losses_finite_at_zero_displacement():
    for w in (0.0, 50.0, 300.0):
        T = pm.shaft_torque(P, D, 0.0, 0.0, w, 250e5)
        Q = pm.flow_out(P, D, 0.0, 0.0, w, 250e5)
        assert np.isfinite(T) and np.isfinite(Q)
        assert T <= 0.0 and Q >= 0.0  # an idling, engaged unit only loses: drag torque and leakage out
    # declutched and isolated: no loss at all
    assert pm.shaft_torque(P, D, 0.0, 0.0, 200.0, 250e5, engaged=0.0) == 0.0
    assert pm.flow_out(P, D, 0.0, 0.0, 200.0, 250e5, engaged=0.0) == 0.0


def test_additive_form_equals_paper_efficiency_form():
    """eqs. (6)-(9) evaluated directly (x != 0) against the finite additive form."""
    w, dp = 180.0, 220e5
    d = D / (2 * np.pi)
    c = P.group_speed_factor
    n = c * w
    S = P.viscosity_pa_s * n / dp
    sigma = n * d ** (1 / 3) / np.sqrt(2 * dp / P.density_kg_m3)
    for x in (0.15, 0.6, 1.0):
        Ti, Qi = x * d * dp, x * d * w
        # motor
        eta_t = 1 - P.C_v * S / x - P.C_f / x - P.C_h * x**2 * sigma**2
        eta_v = 1 / (1 + P.C_s / (x * S) + dp / P.bulk_modulus_pa + P.C_st / (x * sigma))
        assert pm.shaft_torque(P, D, x, 0.0, w, dp) == pytest.approx(Ti * eta_t, rel=1e-12)
        assert pm.flow_out(P, D, x, 0.0, w, dp) == pytest.approx(Qi / eta_v, rel=1e-12)
        # pump (x < 0 drawn as x_minus): T_a = T_i / eta_t,pump and Q_a = Q_i eta_v,pump
        eta_tp = 1 / (1 + P.C_v * S / x + P.C_f / x + P.C_h * x**2 * sigma**2)
        eta_vp = 1 - P.C_s / (x * S) - dp / P.bulk_modulus_pa - P.C_st / (x * sigma)
        assert -pm.shaft_torque(P, D, 0.0, x, w, dp) == pytest.approx(Ti / eta_tp, rel=1e-12)
        assert -pm.flow_out(P, D, 0.0, x, w, dp) == pytest.approx(Qi * eta_vp, rel=1e-12)


def test_efficiency_bounded_and_peak_plausible():
    x = np.linspace(-1, 1, 41)
    w = np.linspace(10, pm.max_speed(P, D), 30)
    dp = np.linspace(50e5, 400e5, 30)
    X, W, DP = np.meshgrid(x, w, dp, indexing="ij")
    eta = pm.efficiency(P, D, X, W, DP)
    assert np.all(eta <= 1.0) and np.all(eta >= 0.0)
    assert 0.90 <= eta.max() <= 0.95


def test_efficiency_trends():
    # motoring efficiency rises with displacement (fixed losses are spread over more work)
    e = [float(pm.efficiency(P, D, x, 200.0, 200e5)) for x in (0.1, 0.3, 0.6, 1.0)]
    assert e == sorted(e)
    # at low speed, laminar leakage makes higher pressure worse
    e_p = [float(pm.efficiency(P, D, 1.0, 30.0, p)) for p in (100e5, 200e5, 350e5)]
    assert e_p == sorted(e_p, reverse=True)
    # at full stroke, efficiency first rises with speed (leakage share falls), then hydrodynamic losses
    e_w = [float(pm.efficiency(P, D, 1.0, w, 200e5)) for w in (20.0, 150.0)]
    assert e_w[0] < e_w[1]


def test_lossless_limit_is_ideal_machine():
    ideal = pm.PumpMotorParams(C_s=0.0, C_st=0.0, C_v=0.0, C_f=0.0, C_h=0.0, bulk_modulus_pa=1e30)
    assert float(pm.efficiency(ideal, D, 0.4, 120.0, 200e5)) == pytest.approx(1.0, abs=1e-12)
    assert float(pm.efficiency(ideal, D, -0.4, 120.0, 200e5)) == pytest.approx(1.0, abs=1e-12)


def test_speed_limit_law_and_box():
    assert pm.max_speed(P, 0.38e-3) == pytest.approx(3000 * np.pi / 30)
    assert pm.max_speed(P, 8 * 0.38e-3) == pytest.approx(1500 * np.pi / 30)  # D^(-1/3)
    w_lim = pm.max_speed(P, D)
    ratio, gear, w_pm = pm.box_selection(P, D, np.array([10.0, w_lim / 2.0, w_lim * 0.9, w_lim * 1.1]), 2.12)
    assert list(gear) == [2, 1, 1, 0]
    assert np.all(w_pm <= w_lim + 1e-9)
