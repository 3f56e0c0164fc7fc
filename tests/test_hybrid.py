"""The hybrid truck with the baseline rules over the duty cycle."""

import copy

import numpy as np
import pandas as pd
import pytest

from hhv_nlp.cycle_summary import TIMESERIES_COLUMNS
from hhv_nlp.models import accumulator as acc
from hhv_nlp.models import gas
from hhv_nlp.models import pump_motor as pm
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.simulate import simulate_conventional, simulate_hybrid


@pytest.fixture(scope="module")
def hybrid_truck(fmtv_vehicle):
    return build_truck(copy.deepcopy(fmtv_vehicle), fmtv_vehicle["design"])


@pytest.fixture(scope="module")
def thermal_run(hybrid_truck, fmtv_cycle):
    return simulate_hybrid(hybrid_truck, fmtv_cycle, "thermal", 0.0)


def test_hybrid_beats_conventional_within_limits(thermal_run, conventional_truck, fmtv_cycle):
    s = thermal_run.summary
    conv = simulate_conventional(conventional_truck, fmtv_cycle).summary
    assert s["fuel_economy_mpg"] > conv["fuel_economy_mpg"] * 1.05
    assert s["charge_neutral_fuel_economy_mpg"] > conv["fuel_economy_mpg"] * 1.05
    assert 0.0 <= s["soc_min"] and s["soc_max"] <= 1.0
    assert s["max_accumulator_pressure_bar"] <= 420.0
    assert 0.0 < s["regenerated_energy_kj"] <= s["braking_energy_kj"]
    assert s["trace_miss_intervals"] == 0


def test_timeseries_pressure_is_bwr_of_reported_state(thermal_run):
    ts = thermal_run.timeseries
    assert list(ts.columns) == TIMESERIES_COLUMNS
    p = gas.pressure(ts.gas_temperature_k.to_numpy(), ts.gas_specific_volume_m3_kg.to_numpy())
    assert np.allclose(p, ts.accumulator_pressure_pa.to_numpy(), rtol=1e-12)
    assert ts.soc.between(0.0, 1.0).all()


def test_engine_never_charges_and_pm_regenerates_only_when_braking(thermal_run, hybrid_truck, fmtv_cycle):
    ts = thermal_run.timeseries
    F = hybrid_truck.wheel_force(fmtv_cycle)
    pumping = ts.pm_torque_nm.to_numpy() < 0
    assert np.all(F[pumping] < 0)  # pumping only while the truck brakes
    motoring = ts.pm_torque_nm.to_numpy() > 0
    assert np.all(F[motoring] > 0)


def test_accumulator_volume_balance(hybrid_truck, fmtv_cycle, thermal_run):
    """Fluid conservation and the reported states. Every interval is integrated again, independently of the
    simulator (RK4 with 32 steps per interval, all intervals at once), from the state its row reports at its start
    with the PM control the row reports (stroke, speed; clutch open where the stroke is zero): the end state is the
    next row's (gas volume, temperature, SOC) and, after the last interval, the summary's final SOC and gas
    temperature; and the fluid the PM drew from the accumulator over the run (its flow integrated) is the SOC change
    from soc_initial to soc_final times the fluid capacity. The simulator's own RK4 (two steps per interval) is
    within 2e-10 of this in gas volume and 1.3e-6 K in temperature per interval, 3e-9 of SOC over the run (measured).
    Reported states one interval off, one stroke 1 % other than the one integrated, or a final state taken at the
    last interval's start (1.8e-3 of SOC away here: the run ends pumping) fail it."""
    tr, a, th = hybrid_truck, hybrid_truck.accumulator, hybrid_truck.thermal
    s, ts = thermal_run.summary, thermal_run.timeseries
    x = ts.pm_displacement_fraction.to_numpy()
    xp, xm, engaged = np.maximum(x, 0.0), np.maximum(-x, 0.0), (x != 0).astype(float)
    w = ts.pm_speed_rad_s.to_numpy()
    v, T = ts.gas_specific_volume_m3_kg.to_numpy(), ts.gas_temperature_k.to_numpy()

    def rates(y):
        p_a, p_r = tr.accumulator_pressures(y[0], y[1])
        q = pm.flow_out(tr.pm, tr.pm_displacement_m3, xp, xm, w, np.maximum(p_a - p_r, 1e5), engaged)
        dv, dT = acc.fidelity_rhs("thermal", a, th, y[0], y[1], q)
        return np.array([dv, dT, q])  # q: fluid drawn from the accumulator [m^3/s]

    steps = 32
    h = fmtv_cycle.dt / steps
    y = np.array([v, T, np.zeros_like(v)])
    for _ in range(steps):
        k1 = rates(y)
        k2 = rates(y + 0.5 * h * k1)
        k3 = rates(y + 0.5 * h * k2)
        k4 = rates(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    v1, T1, drawn = y
    assert ts.soc.iloc[0] == s["soc_initial"]
    assert v[0] == pytest.approx(acc.specific_volume_from_soc(a, s["soc_initial"]), rel=1e-15)
    np.testing.assert_allclose(v1[:-1], v[1:], rtol=1e-8, atol=0)
    np.testing.assert_allclose(T1[:-1], T[1:], rtol=0, atol=1e-4)
    np.testing.assert_allclose(acc.soc_from_specific_volume(a, v1[:-1]), ts.soc.to_numpy()[1:], rtol=0, atol=1e-8)
    assert s["soc_final"] == pytest.approx(float(acc.soc_from_specific_volume(a, v1[-1])), abs=1e-8)
    assert s["final_gas_temperature_k"] == pytest.approx(T1[-1], abs=1e-4)
    assert drawn.sum() / a.fluid_volume_m3 == pytest.approx(s["soc_initial"] - s["soc_final"], abs=1e-7)
    assert np.abs(drawn).sum() > 10 * a.fluid_volume_m3  # the PM moved fluid: the balance is not trivial


def test_fidelities_agree_on_fuel(hybrid_truck, fmtv_cycle, thermal_run):
    iso = simulate_hybrid(hybrid_truck, fmtv_cycle, "isothermal", 0.0).summary
    adi = simulate_hybrid(hybrid_truck, fmtv_cycle, "adiabatic", 0.0).summary
    f = thermal_run.summary["charge_neutral_fuel_kg"]
    assert iso["charge_neutral_fuel_kg"] == pytest.approx(f, rel=0.01)
    assert adi["charge_neutral_fuel_kg"] == pytest.approx(f, rel=0.01)
    assert adi["final_gas_temperature_k"] > 300.0 and iso["final_gas_temperature_k"] == 300.0


def test_charge_neutral_correction_sign(hybrid_truck, fmtv_cycle):
    """Starting full and ending lower must cost fuel in the correction; ending higher must credit it."""
    full = simulate_hybrid(hybrid_truck, fmtv_cycle, "isothermal", 1.0).summary
    assert full["stored_exergy_change_kj"] < 0
    assert full["charge_neutral_fuel_kg"] > full["fuel_kg"]
    empty = simulate_hybrid(hybrid_truck, fmtv_cycle, "isothermal", 0.0).summary
    assert empty["stored_exergy_change_kj"] > 0
    assert empty["charge_neutral_fuel_kg"] < empty["fuel_kg"]


def test_cli_baseline_rules(solve_cli, capsys):
    s, out = solve_cli("name: h\ntask: simulate\npowertrain: hybrid\ncontroller: baseline_rules\n")
    assert s["controller"] == "baseline_rules" and "charge_neutral_fuel_economy_mpg" in s
    assert (out / "power_split.png").exists()
    ts = pd.read_csv(out / "timeseries.csv")
    assert {"soc", "accumulator_pressure_pa", "pm_torque_nm"} <= set(ts.columns)
    assert "charge-neutral" in capsys.readouterr().out
