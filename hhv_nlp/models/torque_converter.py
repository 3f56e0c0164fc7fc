"""Torque converter (launch device), paper §3.2: torque ratio and capacity factor versus speed ratio.

Pump (engine) torque  T_p = (w_e / K(SR))^2,  turbine torque  T_t = TR(SR) T_p,  SR = w_t / w_e.

A backward-facing model knows the turbine speed and torque and needs the engine's. Eliminating w_e gives
h(SR) = (SR K(SR))^2 / TR(SR) = w_t^2 / T_t, monotone increasing in SR from h(0) = 0. We tabulate h and
invert it once (a monotone table), so SR(w_t, T_t) is an explicit smooth function and
w_e = K(SR) sqrt(T_t / TR(SR)) stays finite at stall (w_t = 0). No implicit solve is needed, neither in the
simulation nor in an NLP.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from hhv_nlp.models import mathops as mo
from hhv_nlp.models.tables import SmoothTable

# [N m] turbine torque below which the converter's speed relations are evaluated at this torque. Their sqrt has an
# infinite slope and curvature at zero torque, which reaches the engine speed through its rounded idle floor
# (smooth_max): with a floor of 1e-6 N m the NLP's Hessian had curvatures of -7e6 g per (kN m)^2 in the
# engine-path torque of a converter gear at zero load, and IPOPT regularised the whole KKT system by up to 1e3.
# At 1 N m the converter's unfloored engine speed is at most 12.5 rad/s (K <= 12.5 rad/s per sqrt(N m)), far
# below idle (73 rad/s), so the engine speed, floored at idle, moves by under 0.003 rad/s where the floor acts.
T_SQRT_FLOOR_NM = 1.0


@dataclass(frozen=True)
class TorqueConverter:
    """Converter curves (data from the vehicle file).

    Parameters
    ----------
    speed_ratio : SR grid [-], from 0 (stall) to the coupling point and beyond.
    torque_ratio : TR(SR) [-].
    capacity_factor : K(SR) [rad/s / sqrt(N m)].
    """

    speed_ratio: tuple[float, ...]
    torque_ratio: tuple[float, ...]
    capacity_factor: tuple[float, ...]

    def __post_init__(self):
        sr = np.asarray(self.speed_ratio)
        if sr[0] != 0.0 or np.any(np.diff(sr) <= 0):
            raise ValueError("torque converter speed_ratio must start at 0 and increase")
        h = self._h(sr)
        if np.any(np.diff(h) <= 0):
            raise ValueError("torque converter curves give a non-monotone (SR K)^2/TR; cannot be inverted")

    def _h(self, sr):
        return (sr * np.interp(sr, self.speed_ratio, self.capacity_factor)) ** 2 / np.interp(
            sr, self.speed_ratio, self.torque_ratio)

    @cached_property
    def _tables(self) -> tuple[SmoothTable, SmoothTable, SmoothTable]:
        sr = np.linspace(0.0, self.speed_ratio[-1], 121)
        tr = np.interp(sr, self.speed_ratio, self.torque_ratio)
        k = np.interp(sr, self.speed_ratio, self.capacity_factor)
        # invert h on sqrt(h) = SR K / sqrt(TR), which is close to linear in SR: a well-conditioned table
        q = np.sqrt(self._h(sr))
        return (SmoothTable("tc_torque_ratio", [sr], tr), SmoothTable("tc_capacity", [sr], k),
                SmoothTable("tc_sr_of_q", [q], sr))

    @property
    def max_speed_ratio(self) -> float:
        return float(self.speed_ratio[-1])

    def torque_ratio_at(self, sr):
        return self._tables[0](sr)

    def capacity_factor_at(self, sr):
        return self._tables[1](sr)

    def speed_ratio_from_turbine(self, w_t, T_t):
        """SR [-] at which the converter transmits turbine torque ``T_t`` [N m] > 0 at speed ``w_t`` [rad/s]."""
        q = w_t / mo.sqrt(mo.fmax(T_t, T_SQRT_FLOOR_NM))
        return self._tables[2](q)

    def engine_speed(self, w_t, T_t):
        """Engine (pump) speed [rad/s] needed to deliver ``T_t`` > 0 at turbine speed ``w_t``."""
        sr = self.speed_ratio_from_turbine(w_t, T_t)
        # floored like SR (T_SQRT_FLOOR_NM: sqrt has an infinite slope at 0)
        return self.capacity_factor_at(sr) * mo.sqrt(mo.fmax(T_t, T_SQRT_FLOOR_NM) / self.torque_ratio_at(sr))

    def pump_torque(self, w_e, sr):
        """Pump torque [N m] absorbed at engine speed ``w_e`` and speed ratio ``sr`` (forward direction)."""
        return (w_e / self.capacity_factor_at(sr)) ** 2
