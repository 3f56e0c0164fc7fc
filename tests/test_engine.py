"""Engine: smooth map against the table, scaling law, limits, smoothness, symbolic == numeric."""

import casadi as ca
import numpy as np
import pytest

from hhv_nlp.models.engine import RPM, Engine, EngineMapData


@pytest.fixture(scope="module")
def engine():
    return Engine(EngineMapData.load())


def test_smooth_map_within_1_percent_of_table_at_grid_points(engine):
    d = engine.data
    k = engine.scale(1.0)
    W, T = np.meshgrid(d.speed_rad_s, d.torque_nm, indexing="ij")
    # the operating range, less the ADVISOR fill-ins (low-load straight line, last cells at full load)
    inside = engine.trusted_cells()
    smooth = engine.fuel_rate(W, T * k, 1.0)
    table = d.fuel_g_s * k
    rel = np.abs(smooth / table - 1)[inside]
    assert inside.sum() > 3000
    assert rel.max() <= 0.01
    assert np.sqrt(np.mean(rel**2)) <= 0.002


def test_low_load_willans_fill(engine):
    """Below 25 % load: fuel linear in torque, continuous with the data, BSFC falling with load (physics of a
    diesel at part load), positive friction fuel that rises with speed."""
    F = engine.cleaned_table()
    T = engine.data.torque_nm
    low = T <= engine.FILL_TORQUE_NM
    assert np.all(F[:, ~low] == engine.data.fuel_g_s[:, ~low])
    assert np.all(np.diff(F[:, low], axis=1) > 0)
    d2 = np.diff(F[:, low], 2, axis=1)
    assert np.abs(d2).max() < 1e-9  # straight line
    w = engine.data.speed_rad_s[:, None]
    bsfc = F[:, low][:, 1:] * 3600 / (w * T[low][1:] / 1e3)
    assert np.all(np.diff(bsfc, axis=1) < 0)
    friction = F[:, 0] - (F[:, 1] - F[:, 0]) / (T[1] - T[0]) * T[0]
    assert np.all(friction > 0.3) and friction[-1] > friction[0]


def test_min_bsfc_matches_data_readme(engine):
    # shared data README: 202.8 g/kWh at 1620 rpm, 1041 N m (unscaled table); BSFC is invariant to scaling
    k = engine.scale(1.0)
    w = np.linspace(100, 240, 141)
    T = np.linspace(600, 1080, 97) * k
    W, TT = np.meshgrid(w, T, indexing="ij")
    b = np.where(TT <= engine.max_torque(W, 1.0), engine.bsfc(W, TT, 1.0), np.inf)
    i = np.unravel_index(np.argmin(b), b.shape)
    assert b[i] == pytest.approx(202.8, abs=1.5)
    assert 1450 < w[i[0]] / RPM < 1800


def test_linear_scaling_law(engine):
    w, T = 160.0, 700.0
    for s in (0.9, 1.0, 1.1):
        k = engine.scale(s)
        assert engine.max_torque(w, s) == pytest.approx(s * engine.max_torque(w, 1.0), rel=1e-12)
        assert engine.fuel_rate(w, T, s) == pytest.approx(k * engine.fuel_rate(w, T * engine.scale(1.0) / k, 1.0)
                                                          / engine.scale(1.0) * k / k, rel=1e-12)
    # rated power of the baseline: the paper's 246 kW (at its peak near 2180 rpm after scaling 205.7 kW)
    w = np.linspace(180, 251.3, 300)
    assert (w * engine.max_torque(w, 1.0)).max() / 1e3 == pytest.approx(246.0, rel=0.01)


def test_governor_and_limits(engine):
    assert engine.max_torque(engine.high_idle_speed_rad_s, 1.0) == pytest.approx(0.0, abs=6.0)
    assert engine.max_torque(2550 * RPM, 1.0) < engine.max_torque(2400 * RPM, 1.0)
    assert engine.closed_throttle_torque(150.0) < 0
    # CasADi's interpolant is 0 outside its grid; our tables clamp: below idle the fuel is the idle value
    assert engine.fuel_rate(60.0, 50.0) == pytest.approx(engine.fuel_rate(engine.data.speed_rad_s[0], 50.0))
    assert engine.fuel_rate(100.0, -40.0) == pytest.approx(engine.fuel_rate(100.0, 0.0))


def test_symbolic_equals_numeric_and_is_smooth(engine):
    w, T = ca.SX.sym("w"), ca.SX.sym("T")
    m = engine.fuel_rate(w, T, 0.94)
    f = ca.Function("f", [w, T], [m, ca.hessian(m, ca.vertcat(w, T))[0]])
    val, hess = f(170.0, 600.0)
    assert float(val) == pytest.approx(engine.fuel_rate(170.0, 600.0, 0.94), rel=1e-12)
    assert np.all(np.isfinite(np.array(hess)))
    # C2 across a grid line: the second derivative in torque is continuous there
    t_grid = 0.94 * engine.scale(1.0) * 401.0
    h = [float(f(170.0, t_grid + e)[1][1, 1]) for e in (-1e-4, 1e-4)]
    assert h[0] == pytest.approx(h[1], rel=1e-3, abs=1e-9)


def test_fuel_rises_with_torque(engine):
    """Across the map, 100 N m more torque always costs fuel. (The ADVISOR table has a diagonal band where fuel
    steps down by ~0.3 g/s between neighbouring cells; the smooth map follows the data, see docs/models.md.)"""
    k = engine.scale(1.0)
    w = np.linspace(engine.idle_speed_rad_s, engine.high_idle_speed_rad_s, 60)
    T = np.linspace(0.0, 1300.0, 131)
    W, TT = np.meshgrid(w, T, indexing="ij")
    ok = TT + 100.0 <= engine.max_torque(W, 1.0)
    dm = engine.fuel_rate(W, TT + 100.0) - engine.fuel_rate(W, TT)
    assert ok.sum() > 3000
    assert np.all(dm[ok] > 0)
    # above the band (high speed) it rises strictly with every step
    m = engine.fuel_rate(220.0, np.linspace(10, 700 * k / k, 70))
    assert np.all(np.diff(m) > 0)


@pytest.fixture(scope="module")
def convex_engine():
    return Engine(EngineMapData.load(), map_fit="convex")


def test_convex_fit_is_convex_in_torque_below_full_load(engine, convex_engine):
    """d2 mdot / dT2 of the model itself (CasADi Hessian of the interpolant, not of the fitted rows) over the
    operating range. The convex fit's rows are convex; the cubic B-spline through them ripples where a row is
    nearly straight, measured at most 2.4 % of the largest curvature below zero. The data map's most negative
    curvature is larger than its largest positive one (measured 124 %)."""
    w, T = ca.SX.sym("w"), ca.SX.sym("T")
    worst = {}
    for name, eng in (("spline", engine), ("convex", convex_engine)):
        h = ca.Function("h", [w, T], [ca.hessian(eng.fuel_rate(w, T, 1.0), T)[0]])
        ws = np.linspace(eng.idle_speed_rad_s, 0.95 * eng.high_idle_speed_rad_s, 25)
        d2 = np.array([float(h(wi, Ti)) for wi in ws for Ti in np.linspace(1.0, float(eng.max_torque(wi, 1.0)), 30)])
        worst[name] = -d2.min() / d2.max()
    assert worst["convex"] <= 0.05
    assert worst["spline"] >= 0.5


def test_convex_fit_stays_close_to_the_measured_cells(convex_engine):
    """Measured 2026-12-15: median 0.6 %, worst 4.9 % (near full load at 1440 rpm) on the trusted cells."""
    d = convex_engine.data
    k = convex_engine.scale(1.0)
    W, T = np.meshgrid(d.speed_rad_s, d.torque_nm, indexing="ij")
    inside = convex_engine.trusted_cells()
    rel = np.abs(convex_engine.fuel_rate(W, T * k, 1.0) / (d.fuel_g_s * k) - 1)[inside]
    assert np.median(rel) <= 0.01
    assert rel.max() <= 0.06
    # positive and rising with torque wherever the engine can run
    ws = np.linspace(convex_engine.idle_speed_rad_s, convex_engine.high_idle_speed_rad_s - 20.0, 40)
    Ws, Ts = np.meshgrid(ws, np.linspace(0.0, 1300.0, 131), indexing="ij")
    ok = Ts + 50.0 <= convex_engine.max_torque(Ws, 1.0)
    assert np.all(convex_engine.fuel_rate(Ws, Ts)[ok] > 0)
    assert np.all((convex_engine.fuel_rate(Ws, Ts + 50.0) - convex_engine.fuel_rate(Ws, Ts))[ok] > 0)


def test_unknown_map_fit_is_refused():
    with pytest.raises(ValueError, match="map_fit"):
        Engine(EngineMapData.load(), map_fit="polynomial")
