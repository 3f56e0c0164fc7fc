"""High-pressure accumulator and low-pressure reservoir (paper §4.1, eqs. 1-2; DESIGN §3.4).

States: gas specific volume v [m^3/kg] and gas/foam temperature T [K].

  dv/dt = Phi / m_g                                                     (2)
  (m_g c_v + m_f c_f) dT/dt = Q_w - m_g T (dp/dT)_v dv/dt               (1)
  Q_w = hA (T_amb - T)   (wall heat transfer to ambient)

Phi = dV_gas/dt is the fluid flow out of the accumulator (into the motor). Sizing by the three Table 1
variables: fluid capacity V_f, gas volume at SOC = 1 V_g,min, gas mass m_g:

  V_gas = V_g,min + (1 - SOC) V_f,   SOC = (V_g,min + V_f - m_g v) / V_f.

Fidelity: ``isothermal`` (T = T_amb), ``adiabatic`` (isentropic real gas; T follows from v at the entropy of
the precharge state: still one state), ``thermal`` (both states, eq. 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from hhv_nlp.models import gas
from hhv_nlp.models import mathops as mo

FIDELITIES = ("isothermal", "adiabatic", "thermal")


@dataclass(frozen=True)
class AccumulatorDesign:
    """The three accumulator design variables of Table 1, in SI units.

    fluid_volume_m3 : V_f, gas_volume_min_m3 : V_g,min (at SOC = 1), gas_mass_kg : m_g.
    """

    fluid_volume_m3: float
    gas_volume_min_m3: float
    gas_mass_kg: float


@dataclass(frozen=True)
class AccumulatorThermal:
    """Heat capacity and wall heat transfer (vehicle file; documented choices, not given by the paper).

    foam_mass_kg, foam_cp_j_kgk : elastomeric foam in the gas space.
    wall_conductance_w_k : hA between gas/foam and ambient.
    ambient_temperature_k : ambient and precharge temperature.
    """

    foam_mass_kg: float = 4.0
    foam_cp_j_kgk: float = 1500.0
    wall_conductance_w_k: float = 25.0
    ambient_temperature_k: float = 300.0


@lru_cache(maxsize=32)
def without_wall_heat(th: AccumulatorThermal) -> AccumulatorThermal:
    """The same gas/foam parameters with no wall heat transfer (the ``adiabatic`` fidelity)."""
    return AccumulatorThermal(th.foam_mass_kg, th.foam_cp_j_kgk, 0.0, th.ambient_temperature_k)


def specific_volume_from_soc(d: AccumulatorDesign, soc):
    """Gas specific volume [m^3/kg] at state of charge ``soc`` [-]."""
    return (d.gas_volume_min_m3 + (1.0 - soc) * d.fluid_volume_m3) / d.gas_mass_kg


def soc_from_specific_volume(d: AccumulatorDesign, v):
    """State of charge [-] (fluid stored / fluid capacity) at gas specific volume ``v``."""
    return (d.gas_volume_min_m3 + d.fluid_volume_m3 - d.gas_mass_kg * v) / d.fluid_volume_m3


def precharge_pressure(d: AccumulatorDesign, th: AccumulatorThermal):
    """Gas pressure [Pa] of the empty accumulator (SOC = 0) at ambient temperature."""
    return gas.pressure(th.ambient_temperature_k, specific_volume_from_soc(d, 0.0))


def full_pressure_isothermal(d: AccumulatorDesign, th: AccumulatorThermal):
    """Gas pressure [Pa] of the full accumulator (SOC = 1) at ambient temperature."""
    return gas.pressure(th.ambient_temperature_k, specific_volume_from_soc(d, 1.0))


def system_entropy(d: AccumulatorDesign, th: AccumulatorThermal, v, T):
    """Entropy [J/K] of gas and foam (same temperature), up to a constant: m_g s(T, v) + m_f c_f ln T.

    Without wall heat transfer eq. (1) conserves it exactly; this defines the ``adiabatic`` fidelity.
    """
    return d.gas_mass_kg * gas.entropy(T, v) + th.foam_mass_kg * th.foam_cp_j_kgk * mo.log(T)


def adiabatic_temperature(d: AccumulatorDesign, th: AccumulatorThermal, v, iterations: int = 30):
    """Gas/foam temperature [K] at specific volume ``v`` on the isentrope through the precharge state at
    ambient temperature (numeric Newton on :func:`system_entropy`)."""
    T0 = th.ambient_temperature_k
    S0 = system_entropy(d, th, specific_volume_from_soc(d, 0.0), T0)
    T = np.full_like(np.asarray(v, float), T0)
    for _ in range(iterations):
        f = system_entropy(d, th, v, T) - S0
        dSdT = (d.gas_mass_kg * gas.cv(T, v) + th.foam_mass_kg * th.foam_cp_j_kgk) / T
        step = f / dSdT
        T = T - step
        if np.all(np.abs(step) < 1e-10 * T):
            break
    return T if T.shape else float(T)


@lru_cache(maxsize=16)
def isentrope_nodes(d: AccumulatorDesign, th: AccumulatorThermal, n: int = 600) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (v [m^3/kg], T [K]) of :func:`adiabatic_temperature` over the SOC range with 2 % margin each side.

    The DP interpolates them linearly and the NLPs through :func:`isentrope_table`; both stay within 1e-4 K of
    the Newton solution (tests/test_accumulator.py), so the two solvers see the same ``adiabatic`` model.
    """
    v_full, v_empty = soc_bounds_volume(d)
    v = np.linspace(v_full * 0.98, v_empty * 1.02, n)
    v.setflags(write=False)
    T = adiabatic_temperature(d, th, v)
    T.setflags(write=False)
    return v, T


@lru_cache(maxsize=16)
def isentrope_table(d: AccumulatorDesign, th: AccumulatorThermal):
    """Smooth T(v) on the isentrope through the precharge state, usable symbolically (CasADi)."""
    from hhv_nlp.models.tables import SmoothTable

    v, T = isentrope_nodes(d, th)
    return SmoothTable("isentrope_T_of_v", [v], T)


def isentrope_temperature(d: AccumulatorDesign, th: AccumulatorThermal, v, d_ref: AccumulatorDesign):
    """Temperature [K] at specific volume ``v`` on the isentrope through the precharge state of design ``d``
    (numbers or CasADi symbols), from the table of the numeric design ``d_ref`` (:func:`isentrope_table`)
    corrected to first order in the design.

    With R(d; v, T) = S(d; v, T) - S(d; v_0(d), T_amb) (:func:`system_entropy`) the isentrope is R = 0, so
    dT/dd = -(dR/dd) / (dS/dT) at fixed v (implicit function theorem). The correction R(d; v, T_ref) -
    R(d_ref; v, T_ref) vanishes at d = d_ref, so there the value is the table's (what the problem built at
    ``d_ref`` solves) and the derivative with respect to the design is the isentrope's own.
    """
    table = isentrope_table(d_ref, th)
    if d is d_ref:
        return table(v)
    # Another design's SOC range maps to other specific volumes, beyond the table's 2 % margins once the design
    # moves by more than a few per cent (a gas mass 15 % lower: 18 % more specific volume at empty). The table
    # is clamped there, so T would stop following v: a kink in the joint NLP of the co-design, where IPOPT's
    # dual infeasibility stalled at 1 with the accumulator near empty. Continued along its end tangents, T stays
    # C1 in v; within the table's range it is the table.
    lo, hi = table.lower[0], table.upper[0]
    slope_lo, slope_hi = table.end_slopes()
    T_ref = table(v) + slope_lo * mo.fmin(v - lo, 0.0) + slope_hi * mo.fmax(v - hi, 0.0)
    T_amb = th.ambient_temperature_k

    def residual(dd):
        return (system_entropy(dd, th, v, T_ref)
                - system_entropy(dd, th, specific_volume_from_soc(dd, 0.0), T_amb))

    dS_dT = (d_ref.gas_mass_kg * gas.cv(T_ref, v) + th.foam_mass_kg * th.foam_cp_j_kgk) / T_ref
    return T_ref - (residual(d) - residual(d_ref)) / dS_dT


def rhs(d: AccumulatorDesign, th: AccumulatorThermal, v, T, flow_out_m3_s):
    """Right-hand sides (dv/dt [m^3/kg/s], dT/dt [K/s]) of eqs. (2) and (1) for the ``thermal`` fidelity."""
    dv = flow_out_m3_s / d.gas_mass_kg
    cap = d.gas_mass_kg * gas.cv(T, v) + th.foam_mass_kg * th.foam_cp_j_kgk
    q_wall = th.wall_conductance_w_k * (th.ambient_temperature_k - T)
    dT = (q_wall - d.gas_mass_kg * T * gas.dp_dT(T, v) * dv) / cap
    return dv, dT


def fidelity_rhs(fidelity: str, d: AccumulatorDesign, th: AccumulatorThermal, v, T, flow_out_m3_s):
    """(dv/dt, dT/dt) for the fidelity, symbolic or numeric: ``isothermal`` moves v only, ``adiabatic`` is eq. (1)
    without wall heat (T stays on the isentrope), ``thermal`` is eqs. (1)-(2) as :func:`rhs`."""
    if fidelity == "isothermal":
        return flow_out_m3_s / d.gas_mass_kg, 0.0 * flow_out_m3_s
    return rhs(d, without_wall_heat(th) if fidelity == "adiabatic" else th, v, T, flow_out_m3_s)


def stored_energy(d: AccumulatorDesign, th: AccumulatorThermal, v, T):
    """Gas internal energy [J] relative to the precharge state at ambient temperature (incl. foam)."""
    v0 = specific_volume_from_soc(d, 0.0)
    T0 = th.ambient_temperature_k
    return (d.gas_mass_kg * (gas.internal_energy(T, v) - gas.internal_energy(T0, v0))
            + th.foam_mass_kg * th.foam_cp_j_kgk * (T - T0))


def stored_exergy(d: AccumulatorDesign, th: AccumulatorThermal, v, T):
    """Work [J] the gas and foam could give up in a reversible return to the precharge state at ambient
    temperature: X = (U - U0) - T_amb (S - S0), gas and foam together.

    It is the measure of stored energy for every fidelity: the Helmholtz energy change when isothermal (a
    compressed real gas at constant temperature has *lower* internal energy, yet stores work) and the
    internal-energy change when adiabatic (entropy constant). Wall heat lost in the ``thermal`` model lowers it.
    """
    v0 = specific_volume_from_soc(d, 0.0)
    T0 = th.ambient_temperature_k
    dU = stored_energy(d, th, v, T)
    dS = system_entropy(d, th, v, T) - system_entropy(d, th, v0, T0)
    return dU - T0 * dS


@dataclass(frozen=True)
class Reservoir:
    """Low-pressure reservoir. ``constant``: fixed pressure. ``gas``: isothermal BWR nitrogen whose gas volume
    shrinks by the fluid the accumulator gives up (fluid is conserved between the two vessels).
    """

    kind: str = "constant"
    pressure_pa: float = 5e5  # constant kind, and precharge pressure of the gas kind (accumulator full)
    gas_volume_m3: float = 0.15  # gas kind: gas volume when the accumulator is full (SOC = 1)
    temperature_k: float = 300.0

    def pressure(self, d: AccumulatorDesign, soc):
        """Reservoir pressure [Pa] at accumulator state of charge ``soc``."""
        if self.kind == "constant":
            return self.pressure_pa + 0.0 * soc
        v_ref = float(gas.specific_volume(self.temperature_k, self.pressure_pa))
        m = self.gas_volume_m3 / v_ref
        v = (self.gas_volume_m3 - (1.0 - soc) * d.fluid_volume_m3) / m
        return gas.pressure(self.temperature_k, mo.fmax(v, 0.2 * v_ref))


def gas_temperature(fidelity: str, d: AccumulatorDesign, th: AccumulatorThermal, v, T_state=None):
    """Gas temperature [K] for the chosen fidelity (``T_state`` is the state of the ``thermal`` model)."""
    if fidelity == "isothermal":
        return th.ambient_temperature_k + 0.0 * v
    if fidelity == "adiabatic":
        return adiabatic_temperature(d, th, v)
    if fidelity == "thermal":
        if T_state is None:
            raise ValueError("the thermal fidelity needs the temperature state")
        return T_state
    raise ValueError(f"unknown accumulator fidelity {fidelity!r}; expected one of {FIDELITIES}")


def soc_bounds_volume(d: AccumulatorDesign) -> tuple[float, float]:
    """Specific-volume range [m^3/kg] (SOC = 1, SOC = 0)."""
    return float(specific_volume_from_soc(d, 1.0)), float(specific_volume_from_soc(d, 0.0))

