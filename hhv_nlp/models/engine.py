"""Diesel engine: smooth fuel-rate map, full-load and closed-throttle torque, governor, linear scaling.

Data: ADVISOR ``FC_CI205cat3126_emis.m`` (Caterpillar 3126E, 205 kW rating), see ``data/PROVENANCE.md``.
The paper's engine is the 246 kW @ 2400 rpm rating of the same block (appendix). :func:`map_scales` maps the
table onto it: speed by ``speed_scale`` a (the map's peak power, 205.7 kW at 2180 rpm, onto the rated speed)
and torque by ``torque_scale`` b (peak power onto the rated power), fuel by a b (the same BSFC at corresponding
points). The design variable ``s`` (Table 1) scales torque and fuel on top of it:

    T_max,s(w) = k T_max(w / a),    mdot_s(w, T) = a k mdot(w / a, T / k),    k = b s.

The table is turned into a C2 surface in three steps (documented in docs/models.md):
1. ADVISOR fill-ins are replaced: below ~25 % load by the line from the zero-load fuel of a Chen–Flynn friction
   model (:mod:`hhv_nlp.models.engine_friction`) to the lowest measured load (see :meth:`Engine.cleaned_table`),
   and at and above the full-load curve (where fuel even falls with torque) by a linear extrapolation in torque
   of the last valid points, so the spline does not ring at the boundary; fuel is made non-decreasing in torque;
2. the grid is extended to low idle and to the governor's high idle by linear extrapolation in speed;
3. a least-squares smoothing bicubic spline (scipy) is resampled on the grid and carried by CasADi's
   ``interpolant(..., 'bspline')``, which evaluates on SX/MX (NLPs) and on numpy arrays (simulation, DP).

``map_fit = "convex"`` replaces step 3 by a fit that is convex in torque at every speed (see
:meth:`Engine.convex_rows`): the data map is concave in torque at about 40 % of its second differences (test noise
and ADVISOR's interpolation), which gives an optimiser local minima; the convex fit has none in torque, at a cost
of 0.6 % median (4.9 % worst) deviation from the measured cells. It is a different engine model: DP, NLP and rules
must all use it for a comparison (a vehicle-file key, so they do).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd
from scipy.interpolate import RectBivariateSpline

from hhv_nlp.data import data_path
from hhv_nlp.models import engine_friction
from hhv_nlp.models import mathops as mo
from hhv_nlp.models.engine_friction import FrictionModel
from hhv_nlp.models.tables import SmoothTable

RPM = np.pi / 30.0  # rad/s per rev/min
MAP_FITS = ("spline", "convex")  # fits of the fuel map: smoothing spline of the data | convex in torque per speed
MAP_SCALINGS = ("speed_and_torque", "torque")  # how the map reaches the rating (module docstring)
ZERO_LOAD_FUELS = ("friction", "willans")  # low-load fill: Chen–Flynn friction | per-row Willans extrapolation


@dataclass(frozen=True)
class EngineMapData:
    """The raw engine table as read from the packaged CSV files (ADVISOR rating, unscaled)."""

    speed_rad_s: np.ndarray  # (n_w,)
    torque_nm: np.ndarray  # (n_T,)
    fuel_g_s: np.ndarray  # (n_w, n_T)
    max_torque_nm: np.ndarray  # (n_w,)
    closed_throttle_torque_nm: np.ndarray  # (n_w,)

    @classmethod
    def load(cls, fuel_map_csv: str | None = None, torque_csv: str | None = None) -> EngineMapData:
        fm = pd.read_csv(fuel_map_csv or data_path("engine", "cat3126e_205kw_fuel_map.csv"), comment="#",
                         index_col=0)
        tl = pd.read_csv(torque_csv or data_path("engine", "cat3126e_205kw_torque_limits.csv"), comment="#")
        w = fm.index.to_numpy(float)
        if not np.allclose(tl["speed_rad_s"].to_numpy(float), w):
            raise ValueError("engine torque-limit speeds do not match the fuel-map speeds")
        return cls(w, fm.columns.to_numpy(float), fm.to_numpy(float), tl["max_torque_nm"].to_numpy(float),
                   tl["closed_throttle_torque_nm"].to_numpy(float))


def nondecreasing(y: np.ndarray) -> np.ndarray:
    """The least-squares nearest non-decreasing sequence to ``y`` (pool-adjacent-violators): where a few measured
    cells of a row fall with torque (43 of the 3386 trusted steps of the ADVISOR map, by up to 3.5 %), their
    level is pooled instead of letting an optimiser find torque that lowers fuel."""
    level, weight = [], []
    for v in np.asarray(y, float):
        level.append(v)
        weight.append(1)
        while len(level) > 1 and level[-2] > level[-1]:
            w = weight[-2] + weight[-1]
            level[-2:] = [(level[-2] * weight[-2] + level[-1] * weight[-1]) / w]
            weight[-2:] = [w]
    return np.repeat(level, weight)


def map_scales(data: EngineMapData, rated_power_w: float, rated_speed_rad_s: float,
               map_scaling: str = "speed_and_torque") -> tuple[float, float]:
    """(speed scale a, torque scale b) that put the map's peak power on ``rated_power_w`` at ``rated_speed_rad_s``
    (``speed_and_torque``), or (1, b) with the peak power reached by torque alone (``torque``: the peak stays
    at the map's own speed)."""
    if map_scaling not in MAP_SCALINGS:
        raise ValueError(f"engine map_scaling {map_scaling!r}: expected one of {', '.join(MAP_SCALINGS)}")
    power = data.speed_rad_s * data.max_torque_nm
    i = int(np.argmax(power))
    a = rated_speed_rad_s / data.speed_rad_s[i] if map_scaling == "speed_and_torque" else 1.0
    return a, rated_power_w / power[i] / a


@dataclass(frozen=True)
class Engine:
    """Engine model for one parameter set. Scaling by the design variable is an argument of each method.

    Parameters
    ----------
    data : the raw ADVISOR table.
    speed_scale : engine speed per map speed, a [-] (:func:`map_scales`).
    torque_scale : engine torque per map torque at s = 1, b [-]; the fuel scales by a b.
    idle_speed_rad_s : low idle; the engine never runs slower while it is connected.
    rated_speed_rad_s : the rating's speed (where the scaled map's peak power lies).
    high_idle_speed_rad_s : governor's zero-torque speed. The governor line starts at the end of the measured
        full-load curve (the map's last speed, scaled), :attr:`governor_start_speed_rad_s`.
    smoothing : scipy smoothing factor per grid point, in (g/s)^2, for the least-squares spline.
    fuel_cut_overrun : if True, the driveline may drag the engine down to its closed-throttle torque, with no fuel
        there (:meth:`min_torque`, :meth:`fuel_rate`); else the engine never absorbs torque.
    zero_load_fuel : low-load fill of the map, ``friction`` (Chen–Flynn) or ``willans`` (per-row extrapolation).
    displacement_m3, stroke_m, lhv_j_kg : the block's geometry and the fuel's heating value (friction model).
    """

    data: EngineMapData
    speed_scale: float = 1.0
    torque_scale: float = 1.196
    idle_speed_rad_s: float = 700 * RPM
    rated_speed_rad_s: float = 2400 * RPM
    high_idle_speed_rad_s: float = 2700 * RPM
    smoothing: float = 1e-6
    fuel_cut_overrun: bool = False
    map_fit: str = "spline"  # spline (smoothing spline of the data) | convex (convex in torque at each speed)
    zero_load_fuel: str = "friction"
    displacement_m3: float = 7.2e-3
    stroke_m: float = 0.127
    lhv_j_kg: float = 42.78e6

    CONVEX_KNOTS_NM = tuple(float(t) for t in range(100, 1100, 100))  # hinge knots of the convex fit (unscaled)
    # [N m] width of the fuel-cut model's join between the map and the overrun chord at zero torque
    OVERRUN_EPS_NM = 2.0
    CONVEX_OUTSIDE_WEIGHT = 0.1  # weight of the fill-in cells (Willans line, beyond full load) in the convex fit

    def __post_init__(self):
        if self.map_fit not in MAP_FITS:
            raise ValueError(f"engine map_fit {self.map_fit!r}: expected one of {', '.join(MAP_FITS)}")
        if self.zero_load_fuel not in ZERO_LOAD_FUELS:
            raise ValueError(f"engine zero_load_fuel {self.zero_load_fuel!r}: expected one of "
                             f"{', '.join(ZERO_LOAD_FUELS)}")
        if not self.high_idle_speed_rad_s > self.governor_start_speed_rad_s:
            raise ValueError(f"engine high idle {self.high_idle_speed_rad_s / RPM:.0f} rpm: expected above the end "
                             f"of the measured full-load curve, {self.governor_start_speed_rad_s / RPM:.0f} rpm")

    @property
    def governor_start_speed_rad_s(self) -> float:
        """Speed [rad/s] where the governor line starts: the last speed of the measured full-load curve."""
        return float(self.speed_scale * self.data.speed_rad_s[-1])

    # ------------------------------------------------------------------ table preparation
    BOUNDARY_MARGIN_NM = 25.0  # cells closer than this to the full-load curve are ADVISOR boundary fill-ins
    FILL_TORQUE_NM = 201.0  # below this torque the ADVISOR table is extrapolation (BSFC falls towards 10 % load)
    WILLANS_FIT_NM = (201.0, 401.0)  # the lowest measured cells: Willans slopes, friction fit

    @cached_property
    def friction(self) -> FrictionModel:
        """The Chen–Flynn friction model fitted to the lowest measured cells of each row (``WILLANS_FIT_NM``), in
        the engine's own speed and torque (after :func:`map_scales`)."""
        d = self.data
        a, b = self.speed_scale, self.torque_scale
        cells = np.broadcast_to((d.torque_nm >= self.WILLANS_FIT_NM[0]) & (d.torque_nm <= self.WILLANS_FIT_NM[1]),
                                d.fuel_g_s.shape)
        return engine_friction.fit(a * d.speed_rad_s, b * d.torque_nm, a * b * d.fuel_g_s, cells,
                                   self.displacement_m3, self.stroke_m, self.lhv_j_kg)

    def cleaned_table(self) -> np.ndarray:
        """The raw table with its low-load region redrawn (unscaled, same grid as the file), non-decreasing in
        torque along each row.

        The ADVISOR map comes from the ESC 13-mode test, whose load points are 25/50/75/100 % and idle; below
        about 20 % load the file holds extrapolated values whose BSFC *falls* towards 10 % load (215 g/kWh at
        120 N m and 1300 rpm), which an optimiser would exploit. Below ``FILL_TORQUE_NM`` each row becomes a
        straight line ending at its measured value at ``FILL_TORQUE_NM``:

        - ``friction``: from the zero-load fuel of the Chen–Flynn model (:attr:`friction`);
        - ``willans``: with the fuel slope dm/dT fitted on ``WILLANS_FIT_NM`` and smoothed over speed by a
          quadratic (its zero-torque intercept falls and then rises with speed: not friction-like).
        """
        d = self.data
        F = d.fuel_g_s.copy()
        T, w = d.torque_nm, d.speed_rad_s
        j = int(np.nonzero(T == self.FILL_TORQUE_NM)[0][0])
        if self.zero_load_fuel == "friction":
            a, b = self.speed_scale, self.torque_scale
            m0 = self.friction.zero_load_fuel(a * w) / (a * b)
            F[:, :j] = m0[:, None] + (F[:, j:j + 1] - m0[:, None]) * (T[:j] / T[j])[None, :]
        else:
            fit = (T >= self.WILLANS_FIT_NM[0]) & (T <= self.WILLANS_FIT_NM[1])
            A = np.column_stack([np.ones(fit.sum()), T[fit]])
            slope = np.linalg.lstsq(A, F[:, fit].T, rcond=None)[0][1]
            slope = np.polyval(np.polyfit(w, slope, 2), w)
            F[:, :j] = F[:, j:j + 1] - np.outer(slope, T[j] - T[:j])
        if np.any(F[:, 0] <= 0):
            raise ValueError("engine map: the low-load fill gives a non-positive zero-load fuel")
        return np.vstack([nondecreasing(row) for row in F])

    def trusted_cells(self) -> np.ndarray:
        """Boolean mask (n_w, n_T) of raw-table cells kept as data (not fill-ins): from ``FILL_TORQUE_NM`` up
        to ``BOUNDARY_MARGIN_NM`` below the full-load curve."""
        d = self.data
        T = d.torque_nm[None, :]
        return (T >= self.FILL_TORQUE_NM) & (T <= d.max_torque_nm[:, None] - self.BOUNDARY_MARGIN_NM)

    def _speed_grid(self) -> tuple[np.ndarray, np.ndarray]:
        """(extension below the map's first speed, above its last) in map speed [rad/s], 5 rad/s apart, covering
        low idle and high idle with a margin."""
        w = self.data.speed_rad_s
        lo = w[0] - 5.0 * np.arange(1, 100)
        lo = lo[lo > self.idle_speed_rad_s / self.speed_scale - 12.0][::-1]
        return lo, np.arange(w[-1] + 5.0, self.high_idle_speed_rad_s / self.speed_scale + 25.0, 5.0)

    @cached_property
    def _extended_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cleaned and extended (speed, torque, fuel) grid of the *unscaled* table, before smoothing."""
        d = self.data
        clean = self.cleaned_table()
        # a zero-torque column on the Willans line of each row
        T = np.concatenate([[0.0], d.torque_nm])
        F0 = clean[:, :1] - (clean[:, 1:2] - clean[:, :1]) / (d.torque_nm[1] - d.torque_nm[0]) * d.torque_nm[0]
        F = np.concatenate([F0, clean], axis=1)
        for i, tmax in enumerate(d.max_torque_nm):
            valid = np.nonzero(T <= tmax - self.BOUNDARY_MARGIN_NM)[0]
            j1, j0 = valid[-1], valid[-2]
            slope = (F[i, j1] - F[i, j0]) / (T[j1] - T[j0])
            above = T > T[j1]
            F[i, above] = F[i, j1] + slope * (T[above] - T[j1])
        # extend in speed to cover low idle and the governor range: secants over 5 rows at each end
        w = d.speed_rad_s
        w_lo, w_hi = self._speed_grid()
        F_lo = F[0] + np.outer(w_lo - w[0], (F[5] - F[0]) / (w[5] - w[0]))
        F_hi = F[-1] + np.outer(w_hi - w[-1], (F[-1] - F[-6]) / (w[-1] - w[-6]))
        if np.any(F_lo[:, 0] <= 0):
            raise ValueError("engine map: extending the map to low idle gives a non-positive zero-load fuel")
        return np.concatenate([w_lo, w, w_hi]), T, np.vstack([F_lo, F, F_hi])

    def convex_rows(self) -> np.ndarray:
        """The extended table with each speed row replaced by a least-squares fit convex in torque [g/s].

        Basis per row: 1, T, T^2 and the hinges (T - t_m)_+^3 at ``CONVEX_KNOTS_NM``; the coefficients of T^2 and
        of the hinges are constrained to be >= 0 (scipy ``lsq_linear``), so each row is a sum of convex C2
        functions. Cells below full load (less ``BOUNDARY_MARGIN_NM``) weigh 1, the fill-ins around them
        ``CONVEX_OUTSIDE_WEIGHT`` (they keep the fit bounded in the governor rows, where few cells are data).
        """
        from scipy.optimize import lsq_linear

        w, T, F = self._extended_table
        tm = np.asarray(self._tmax_table(w)).ravel()
        knots = np.asarray(self.CONVEX_KNOTS_NM)
        # torque in kN m keeps the columns of the basis O(1)
        A = np.column_stack([np.ones_like(T), T / 1e3, (T / 1e3) ** 2, np.maximum(T[:, None] - knots, 0.0) ** 3 / 1e9])
        lower = np.r_[-np.inf, -np.inf, np.zeros(A.shape[1] - 2)]
        out = np.empty_like(F)
        for i in range(len(w)):
            wt = np.where(T <= tm[i] - self.BOUNDARY_MARGIN_NM, 1.0, self.CONVEX_OUTSIDE_WEIGHT)
            coef = lsq_linear(A * wt[:, None], F[i] * wt, bounds=(lower, np.inf)).x
            out[i] = A @ coef
        return out

    @cached_property
    def _fuel_table(self) -> SmoothTable:
        w, T, F = self._extended_table
        if self.map_fit == "convex":
            # already smooth: the cubic B-spline interpolates it (a smoothing spline cannot reach its target here)
            return SmoothTable("fuel_rate_unscaled_convex", [w, T], self.convex_rows())
        spl = RectBivariateSpline(w, T, F, kx=3, ky=3, s=self.smoothing * F.size)
        return SmoothTable("fuel_rate_unscaled", [w, T], spl(w, T))

    @cached_property
    def _tmax_table(self) -> SmoothTable:
        """Full-load torque of the unscaled table against map speed, extended linearly past both ends of the map
        (the governor is applied by :meth:`max_torque`)."""
        d = self.data
        w, tm = d.speed_rad_s, d.max_torque_nm
        w_lo, w_hi = self._speed_grid()
        lo = tm[0] + (tm[3] - tm[0]) / (w[3] - w[0]) * (w_lo - w[0])
        hi = tm[-1] + (tm[-1] - tm[-4]) / (w[-1] - w[-4]) * (w_hi - w[-1])
        return SmoothTable("tmax_unscaled", [np.concatenate([w_lo, w, w_hi])], np.concatenate([lo, tm, hi]))

    @cached_property
    def _tct_table(self) -> SmoothTable:
        """Closed-throttle torque of the unscaled table against map speed, extended linearly past both ends."""
        d = self.data
        w, tc = d.speed_rad_s, d.closed_throttle_torque_nm
        w_lo, w_hi = self._speed_grid()
        lo = tc[0] + (tc[3] - tc[0]) / (w[3] - w[0]) * (w_lo - w[0])
        hi = tc[-1] + (tc[-1] - tc[-4]) / (w[-1] - w[-4]) * (w_hi - w[-1])
        return SmoothTable("closed_throttle_unscaled", [np.concatenate([w_lo, w, w_hi])], np.concatenate([lo, tc, hi]))

    # ------------------------------------------------------------------ model equations
    def scale(self, s=1.0):
        """Total torque scale k = torque_scale * s relative to the ADVISOR table [-]."""
        return self.torque_scale * s

    def max_torque(self, w, s=1.0, eps_nm: float = 5.0):
        """Full-load brake torque [N m] at speed ``w`` [rad/s] for design scale ``s``.

        Above the end of the measured full-load curve the governor cuts torque linearly to zero at high idle.
        The kink between the curve and the governor line is rounded with ``eps_nm`` so the constraint is
        C-infinity.
        """
        k = self.scale(s)
        curve = self._tmax_table(w / self.speed_scale)
        t_end = float(self.data.max_torque_nm[-1])
        w_gov, w_hi = self.governor_start_speed_rad_s, self.high_idle_speed_rad_s
        gov = t_end * (w_hi - w) / (w_hi - w_gov)
        return k * mo.smooth_min(curve, gov, eps_nm)

    def closed_throttle_torque(self, w, s=1.0):
        """Motoring (closed-throttle) torque [N m], negative, scaled with the engine."""
        return self.scale(s) * self._tct_table(w / self.speed_scale)

    def min_torque(self, w, s=1.0):
        """Lowest brake torque [N m] the engine holds at speed ``w``: its closed-throttle torque with
        ``fuel_cut_overrun`` (fuel cut, the driveline drags the engine), else zero (the governor fuels it to zero
        brake torque; the engine path never absorbs torque)."""
        return self.closed_throttle_torque(w, s) if self.fuel_cut_overrun else 0.0 * w

    def fuel_rate(self, w, T, s=1.0):
        """Fuel mass flow [g/s] at speed ``w`` [rad/s] and brake torque ``T`` [N m] (C2 in both for T >= 0).

        Below zero torque (the engine dragged by the driveline): with ``fuel_cut_overrun`` the chord from zero fuel
        at the closed-throttle torque to the zero-load fuel (the fuel that holds a torque between the two), else
        the zero-load fuel. Numeric and symbolic alike: with fuel cut the map and the chord are joined over
        :data:`OVERRUN_EPS_NM` around zero torque (:meth:`overrun_fuel_rate`), one C-infinity expression that the
        simulation, the DP and the NLPs all evaluate.
        """
        if self.fuel_cut_overrun:
            return self.overrun_fuel_rate(w, T, s)
        k = self.scale(s)
        # symbolic without fuel cut: the NLPs keep T >= 0 by their bounds, so the clamp (a kink) is left out
        Tu = T / k if mo.is_symbolic(T) else mo.fmax(T, 0.0) / k
        return self.speed_scale * k * self._fuel_table(w / self.speed_scale, Tu)

    def overrun_fuel_rate(self, w, T, s=1.0):
        """Fuel [g/s] of the fuel-cut engine: the chord to zero fuel at the closed-throttle torque T_ct from the
        map's point at the smooth positive part P of ``T``,

            f = m(w, P) (T - T_ct) / (P - T_ct),   P = smooth_max(T, 0, OVERRUN_EPS_NM).

        Where T >> eps, P = T (the map); where T << -eps, P = 0 (the chord from the zero-load fuel to zero at
        closed throttle); at T_ct exactly zero; in between a C-infinity join instead of the kink, whose fuel
        differs from the kinked model's by at most |m_T - c| eps / 2 (c the chord's slope, at T = 0). Numeric
        values are floored at zero (below closed throttle, which no operating point reaches)."""
        k, a = self.scale(s), self.speed_scale
        P = mo.smooth_max(T, 0.0, self.OVERRUN_EPS_NM)
        T_ct = self.closed_throttle_torque(w, s)
        f = a * k * self._fuel_table(w / a, P / k) * (T - T_ct) / (P - T_ct)
        return f if mo.is_symbolic(f) else np.maximum(f, 0.0)

    def table_fuel_rate(self, w, T, s=1.0):
        """The raw table (bilinear, unscaled grid), scaled like :meth:`fuel_rate`, for error checks against the
        smooth map [g/s]."""
        from scipy.interpolate import RegularGridInterpolator

        k, a = self.scale(s), self.speed_scale
        d = self.data
        f = RegularGridInterpolator((d.speed_rad_s, d.torque_nm), d.fuel_g_s)
        return a * k * f(np.column_stack([np.ravel(w) / a, np.ravel(T) / k])).reshape(np.shape(w))

    def bsfc(self, w, T, s=1.0):
        """Brake-specific fuel consumption [g/kWh]; inf where the power is not positive."""
        P_kw = np.asarray(w) * np.asarray(T) / 1e3
        m = self.fuel_rate(w, T, s)
        return np.where(P_kw > 1e-3, m * 3600.0 / np.where(P_kw > 1e-3, P_kw, 1.0), np.inf)
