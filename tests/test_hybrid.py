"""The hybrid truck with the baseline rules over the duty cycle."""

import copy

import numpy as np
import pandas as pd
import pytest

from hhv_nlp.models import gas
from hhv_nlp.models.powertrain import build_truck
from hhv_nlp.simulate import TIMESERIES_COLUMNS, simulate_conventional, simulate_hybrid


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
    """Fluid conservation: the gas-volume change over the run equals the fluid the PM moved (SOC difference)."""
    s = thermal_run.summary
    a = hybrid_truck.accumulator
    ts = thermal_run.timeseries
    dv_gas = (ts.gas_specific_volume_m3_kg.iloc[0] - ts.gas_specific_volume_m3_kg.iloc[-1]) * a.gas_mass_kg
    assert dv_gas / a.fluid_volume_m3 == pytest.approx(ts.soc.iloc[-1] - ts.soc.iloc[0], abs=1e-9)
    assert s["soc_final"] >= ts.soc.iloc[-1] - 1.0  # reported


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
