"""BWR nitrogen against the Span et al. reference states, and thermodynamic consistency."""

import numpy as np
import pandas as pd
import pytest

from hhv_nlp.data import data_path
from hhv_nlp.models import gas


@pytest.fixture(scope="module")
def ref():
    d = pd.read_csv(data_path("nitrogen", "reference_states.csv"), comment="#")
    d["v"] = 1.0 / d.density_kg_m3
    return d


def test_pressure_within_0p6_percent_270_400K(ref):
    m = ref[(ref.temperature_k >= 270) & (ref.temperature_k <= 400) & (ref.pressure_pa >= 10e5)
            & (ref.pressure_pa <= 420e5)]
    assert len(m) > 50
    err = np.abs(gas.pressure(m.temperature_k.values, m.v.values) / m.pressure_pa.values - 1)
    assert err.max() <= 0.006


def test_pressure_within_0p2_percent_at_300K(ref):
    m = ref[(ref.temperature_k == 300) & (ref.pressure_pa >= 100e5) & (ref.pressure_pa <= 420e5)]
    assert len(m) >= 5
    err = np.abs(gas.pressure(m.temperature_k.values, m.v.values) / m.pressure_pa.values - 1)
    assert err.max() <= 0.002


def test_dpdT_within_3_percent(ref):
    m = ref[(ref.temperature_k >= 270) & (ref.temperature_k <= 400) & (ref.pressure_pa >= 10e5)
            & (ref.pressure_pa <= 420e5)]
    err = np.abs(gas.dp_dT(m.temperature_k.values, m.v.values) / m.dpdt_v_pa_k.values - 1)
    assert err.max() <= 0.03


def test_cv_close_to_reference(ref):
    # c_v follows from BWR (no fit); the reference is an independent equation of state
    m = ref[(ref.temperature_k >= 270) & (ref.temperature_k <= 400) & (ref.pressure_pa <= 420e5)]
    err = np.abs(gas.cv(m.temperature_k.values, m.v.values) / m.cv_j_kgk.values - 1)
    assert err.max() <= 0.05


def test_ideal_gas_limit():
    T, v = 300.0, 100.0  # very dilute
    assert gas.pressure(T, v) == pytest.approx(gas.NITROGEN.R * T / v, rel=1e-5)
    assert gas.cv(T, v) == pytest.approx(gas.cv_ideal(T), rel=1e-5)
    assert gas.cv_ideal(300.0) == pytest.approx(2.5 * gas.NITROGEN.R, rel=2e-3)


@pytest.mark.parametrize("T,v", [(280.0, 8e-3), (330.0, 4.5e-3), (390.0, 3.5e-3)])
def test_caloric_properties_consistent_with_pressure(T, v):
    """Maxwell and energy relations by finite differences: (ds/dv)_T = (dp/dT)_v, (du/dv)_T = T(dp/dT)_v - p,
    (du/dT)_v = c_v, T (ds/dT)_v = c_v."""
    hT, hv = 1e-3, 1e-8
    dsdv = (gas.entropy(T, v + hv) - gas.entropy(T, v - hv)) / (2 * hv)
    dudv = (gas.internal_energy(T, v + hv) - gas.internal_energy(T, v - hv)) / (2 * hv)
    dudT = (gas.internal_energy(T + hT, v) - gas.internal_energy(T - hT, v)) / (2 * hT)
    dsdT = (gas.entropy(T + hT, v) - gas.entropy(T - hT, v)) / (2 * hT)
    dpdT_fd = (gas.pressure(T + hT, v) - gas.pressure(T - hT, v)) / (2 * hT)
    assert dsdv == pytest.approx(gas.dp_dT(T, v), rel=1e-6)
    assert dudv == pytest.approx(T * gas.dp_dT(T, v) - gas.pressure(T, v), rel=1e-5)
    assert dudT == pytest.approx(gas.cv(T, v), rel=1e-6)
    assert T * dsdT == pytest.approx(gas.cv(T, v), rel=1e-6)
    assert dpdT_fd == pytest.approx(gas.dp_dT(T, v), rel=1e-7)


def test_specific_volume_inverts_pressure():
    v = gas.specific_volume(np.array([300.0, 350.0]), np.array([200e5, 400e5]))
    assert gas.pressure(np.array([300.0, 350.0]), v) == pytest.approx([200e5, 400e5], rel=1e-10)


def test_symbolic_and_numeric_agree():
    import casadi as ca

    T, v = ca.SX.sym("T"), ca.SX.sym("v")
    f = ca.Function("f", [T, v], [gas.pressure(T, v), gas.cv(T, v)])
    p, c = f(320.0, 5e-3)
    assert float(p) == pytest.approx(gas.pressure(320.0, 5e-3), rel=1e-14)
    assert float(c) == pytest.approx(gas.cv(320.0, 5e-3), rel=1e-14)
