"""The conventional baseline over the duty cycle (paper: 6.27 mpg) and its results schema."""


import numpy as np
import pandas as pd
import pytest

from hhv_nlp.cycle_summary import TIMESERIES_COLUMNS
from hhv_nlp.simulate import simulate_conventional

CONVENTIONAL_COLUMNS = [c for c in TIMESERIES_COLUMNS if not c.startswith(("pm_", "accumulator", "reservoir", "gas_"))
                        and c != "soc"]


def test_conventional_fuel_economy_matches_paper(conventional_truck, fmtv_cycle):
    r = simulate_conventional(conventional_truck, fmtv_cycle)
    assert r.summary["fuel_economy_mpg"] == pytest.approx(6.27, rel=0.02)
    assert r.summary["trace_miss_intervals"] == 0
    assert 200 < r.summary["mean_bsfc_g_kwh"] < 280


def test_energy_balance_of_the_simulation(conventional_truck, fmtv_cycle):
    """Engine work covers traction through the driveline efficiencies plus accessories (converter loses)."""
    tr, c = conventional_truck, fmtv_cycle
    r = simulate_conventional(tr, c)
    ts = r.timeseries
    dl = tr.driveline
    F = tr.wheel_force(c)
    T_prop = dl.propshaft_torque_demand(F)
    gear = np.maximum(ts.gear.to_numpy(), 1)
    P_needed = np.maximum(T_prop, 0) * dl.propshaft_speed(c.v_mean) / dl.efficiency(gear) + tr.accessory_power_w
    P_engine = ts.engine_speed_rad_s.to_numpy() * ts.engine_torque_nm.to_numpy()
    # locked gears also accelerate the engine inertia, whose energy returns on deceleration: compare totals
    E_needed, E_engine = np.sum(P_needed * c.dt), np.sum(P_engine * c.dt)
    assert E_engine >= E_needed * 0.995
    assert E_engine <= E_needed * 1.05


def test_cli_solve_writes_schema(tmp_path, solve_cli, capsys):
    s, out = solve_cli("name: conv\ntask: simulate\npowertrain: conventional\n")
    for key in ("task", "problem", "design", "fuel_kg", "fuel_l", "distance_km", "fuel_economy_mpg",
                "braking_energy_kj", "regenerated_energy_kj", "solver", "versions", "problem_sha256"):
        assert key in s, key
    assert s["fuel_economy_mpg"] == pytest.approx(6.27, rel=0.02)
    ts = pd.read_csv(out / "timeseries.csv")
    assert list(ts.columns) == CONVENTIONAL_COLUMNS
    assert len(ts) == 2140
    assert (out / "speed_gear.png").stat().st_size > 10_000 and (out / "engine_bsfc.png").exists()
    text = capsys.readouterr().out
    assert "fuel economy 6.27 mpg" in text
    assert not list(tmp_path.glob(".res.tmp-*"))
