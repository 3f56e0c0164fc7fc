"""Accumulator: sizing relations, conservation of energy and entropy, wall heat transfer limit."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hhv_nlp.models import accumulator as acc
from hhv_nlp.models import gas

DESIGN = acc.AccumulatorDesign(111.9e-3, 105.1e-3, 24.7)  # Table 3 start-#1 optimum


def _integrate(th, flow, t_end, v0, T0):
    return solve_ivp(lambda t, y: acc.rhs(DESIGN, th, y[0], y[1], flow(t)), (0, t_end), [v0, T0], rtol=1e-11,
                     atol=[1e-15, 1e-9], max_step=0.05, dense_output=True)


def test_soc_and_volume_are_inverse():
    soc = np.linspace(0, 1, 11)
    assert acc.soc_from_specific_volume(DESIGN, acc.specific_volume_from_soc(DESIGN, soc)) == pytest.approx(soc)
    # gas volume at SOC = 1 is V_g,min, at SOC = 0 it is V_g,min + V_f
    assert acc.specific_volume_from_soc(DESIGN, 1.0) * DESIGN.gas_mass_kg == pytest.approx(105.1e-3)
    assert acc.specific_volume_from_soc(DESIGN, 0.0) * DESIGN.gas_mass_kg == pytest.approx(217.0e-3)


def test_precharge_from_gas_mass_and_volume():
    th = acc.AccumulatorThermal()
    # 24.7 kg in 217 L at 300 K: density 113.8 kg/m^3, about 101 bar for nitrogen (reference table near 100 bar)
    p0 = acc.precharge_pressure(DESIGN, th)
    assert 95e5 < p0 < 108e5
    assert acc.full_pressure_isothermal(DESIGN, th) > p0


def test_adiabatic_compress_expand_loop_returns_to_start():
    th = acc.AccumulatorThermal(wall_conductance_w_k=0.0)
    v0 = acc.specific_volume_from_soc(DESIGN, 0.0)
    sol = _integrate(th, lambda t: -0.01 if t < 10.0 else 0.01, 20.0, v0, 300.0)
    assert sol.y[0, -1] == pytest.approx(v0, rel=1e-9)
    assert sol.y[1, -1] == pytest.approx(300.0, abs=1e-6)
    assert sol.y[1].max() > 340.0  # it did heat up on compression: the loop is not trivial


def test_adiabatic_energy_balance_first_law():
    """Work done on the gas equals the rise of gas + foam internal energy (no wall heat)."""
    th = acc.AccumulatorThermal(wall_conductance_w_k=0.0)
    v0 = acc.specific_volume_from_soc(DESIGN, 0.0)
    sol = _integrate(th, lambda t: -0.008, 12.0, v0, 300.0)
    t = np.linspace(0, 12.0, 4001)
    v, T = sol.sol(t)
    p = gas.pressure(T, v)
    work_in = np.trapezoid(p * 0.008, t)  # p * (-dV/dt)
    dU = acc.stored_energy(DESIGN, th, v[-1], T[-1]) - acc.stored_energy(DESIGN, th, v[0], T[0])
    assert dU == pytest.approx(work_in, rel=1e-6)


def test_isentrope_matches_ode():
    th = acc.AccumulatorThermal(wall_conductance_w_k=0.0)
    v0 = acc.specific_volume_from_soc(DESIGN, 0.0)
    sol = _integrate(th, lambda t: -0.01, 10.0, v0, 300.0)
    T_is = acc.adiabatic_temperature(DESIGN, th, sol.y[0])
    assert np.abs(T_is - sol.y[1]).max() < 1e-6
    assert acc.gas_temperature("adiabatic", DESIGN, th, sol.y[0][-1]) == pytest.approx(sol.y[1][-1], abs=1e-6)


@pytest.mark.slow
def test_wall_heat_transfer_relaxes_to_ambient():
    th = acc.AccumulatorThermal(wall_conductance_w_k=200.0)
    v1 = acc.specific_volume_from_soc(DESIGN, 1.0)
    sol = _integrate(th, lambda t: 0.0, 2000.0, v1, 360.0)
    assert sol.y[1, -1] == pytest.approx(300.0, abs=0.5)
    assert sol.y[0, -1] == pytest.approx(v1)
    # first-order decay at constant volume: time constant (m c_v + m_f c_f) / hA at the start
    tau = (DESIGN.gas_mass_kg * gas.cv(330.0, v1) + th.foam_mass_kg * th.foam_cp_j_kgk) / 200.0
    assert sol.sol(tau)[1] - 300.0 == pytest.approx(60.0 / np.e, rel=0.05)


def test_isothermal_fidelity_and_bad_name():
    th = acc.AccumulatorThermal()
    assert acc.gas_temperature("isothermal", DESIGN, th, 5e-3) == pytest.approx(300.0)
    with pytest.raises(ValueError):
        acc.gas_temperature("polytropic", DESIGN, th, 5e-3)


def test_gas_reservoir_pressure_rises_as_accumulator_empties():
    r = acc.Reservoir("gas", 5e5, 0.15, 300.0)
    assert r.pressure(DESIGN, 1.0) == pytest.approx(5e5, rel=1e-6)
    assert r.pressure(DESIGN, 0.0) > r.pressure(DESIGN, 0.5) > r.pressure(DESIGN, 1.0)
    assert acc.Reservoir().pressure(DESIGN, 0.3) == 5e5


def test_isentrope_of_another_design_is_first_order_and_smooth_beyond_the_table():
    """The design model's isentrope (the reference design's table, corrected to first order in the design): for
    the gas mass moved by 2 % within 0.1 K of the exact isentrope of that design over its SOC range, and by 15 %
    (its range beyond the table's) within 5 K; continued along the table's end tangents, so T and dT/dv are
    continuous at both ends of the table (no kink for the co-design's joint NLP)."""
    import casadi as ca

    th = acc.AccumulatorThermal(wall_conductance_w_k=0.0)
    for factor, tol_k in ((1.02, 0.1), (0.85, 5.0), (1.15, 5.0)):
        d = acc.AccumulatorDesign(DESIGN.fluid_volume_m3, DESIGN.gas_volume_min_m3, DESIGN.gas_mass_kg * factor)
        v = np.linspace(*acc.soc_bounds_volume(d), 201)
        exact = acc.adiabatic_temperature(d, th, v)
        assert np.abs(acc.isentrope_temperature(d, th, v, DESIGN) - exact).max() < tol_k, factor
    d = acc.AccumulatorDesign(DESIGN.fluid_volume_m3, DESIGN.gas_volume_min_m3, DESIGN.gas_mass_kg * 0.9)
    x = ca.SX.sym("v")
    T = acc.isentrope_temperature(d, th, x, DESIGN)
    f = ca.Function("T", [x], [T, ca.jacobian(T, x)])
    table = acc.isentrope_table(DESIGN, th)
    for end in (table.lower[0], table.upper[0]):
        (t_in, s_in), (t_out, s_out) = ([float(a) for a in f(end + sign * 1e-10)] for sign in (-1.0, 1.0))
        assert abs(t_out - t_in) < 1e-5
        assert s_out == pytest.approx(s_in, rel=1e-4)
        assert abs(s_in) > 1e3  # a slope that matters (K per m^3/kg)
