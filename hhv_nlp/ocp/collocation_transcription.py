"""The collocation method's decision vector, its whole-cycle NLP and bounds (the transcription of the problem).

Decision variables of interval k (torques in kN m, so every variable is O(1)), after the node states:

    x+, x- in [0, 1]      stroke parts (x = x+ - x-)
    e in [0, 1]           PM clutch; x+ + x- <= e. Engaged (e = 1) the unit pays its friction and leakage
                          (terms in e in eqs. 4-9), declutched (e = 0, x = 0) it has no loss: the DP's model
    T_pm                  PM torque at the propshaft; T_pm <= r eta T_sh and T_pm <= r T_sh / eta. The box's
                          direction-aware loss is min(r eta T, r T / eta), a concave function, so its hypograph is
                          convex and the NLP stays smooth; slack would only act as a brake, never optimal
    b >= 0                friction brake (propshaft torque absorbed)
    w_g in [0, 1], T_g >= 0   weight and engine-path propshaft torque of gear g (partial outer convexification);
                          sum_g w_g + w_n = 1 and sum_g w_g T_g + T_pm - b = T_req; the engine limits of gear g
                          hold on its own torque T_g, so they are plain constraints, not vanishing ones
    w_n in [0, 1]         weight of neutral while moving (``transmission.neutral_while_moving``; else fixed at 0):
                          the engine idles for the accessories and its path delivers nothing

Fuel of the interval: dt (sum_g w_g mdot_g(T_g) + w_n mdot_idle). Gears infeasible whatever the engine delivers
(engine below idle in a locked gear, above high idle, or over full load with its own inertia and accessories alone)
are fixed at w_g = 0.
The clutch continuation's smoothing (losses weighted by |x| / (|x| + eps) instead of e) is a parameter of the same
NLP. Dynamics through :func:`hhv_nlp.ocp.transcription.interval_defect` (control held over the interval):
trapezoidal, which is the DP's step rule (flows at both nodes, PM torque at the mean pressure difference), or
Hermite-Simpson. Cost: fuel + alpha (SOC_N - SOC_f)^2, or a hard final window, as in the DP.

:class:`CollocationTranscription` holds the layout, the NLP (one SX graph, one IPOPT instance per iteration
limit), ``design_model()`` (its objective and constraints with the design as input), the bounds, the first
guesses, and one solve of it (:meth:`CollocationTranscription.solve_once`); the method's steps are
:mod:`hhv_nlp.ocp.collocation`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from hhv_nlp.models import interval
from hhv_nlp.models.design import DESIGN_NAMES, Design, truck_with_design
from hhv_nlp.models.driveline import transmit
from hhv_nlp.ocp.pm_options import read_warm_start
from hhv_nlp.ocp.pm_problem import (
    KNM,
    NP,
    P_APROP,
    P_BOX_HIGH,
    P_BOX_LOW,
    P_DT,
    P_FIDLE,
    P_MOVING,
    P_RATIO,
    P_TREQ,
    P_WPM,
    P_WPROP,
    PowerManagementProblem,
)

I_XP, I_XM, I_E, I_TPM, I_B = range(5)  # controls of an interval, then the gears' weights and torques, then neutral's


class CollocationTranscription(PowerManagementProblem):
    """The collocation method's whole-cycle NLP for one truck, cycle and fidelity (module docstring)."""

    # ------------------------------------------------------------------ the NLP
    def _interval_function(self, gears: tuple[int, ...], design: bool = False) -> ca.Function:
        """The interval model with the engine evaluated in ``gears`` only (the gears the speed allows in the
        intervals it is used for; the others' weights are fixed at zero and their rows are zero).

        ``design``: the six design variables are a further input (:data:`~hhv_nlp.models.design.DESIGN_NAMES`
        order) instead of this problem's numbers; the box ratio, the PM speed and the idle fuel then follow them,
        with the box stage of each interval that of the problem's own design."""
        G, nx = self.G, self.nx
        d = ca.SX.sym("design", len(DESIGN_NAMES)) if design else None
        truck = self.truck if d is None else truck_with_design(self.truck, Design.from_vector(d))
        dl, eng = truck.driveline, truck.engine
        s0, s1 = ca.SX.sym("s0", nx), ca.SX.sym("s1", nx)
        z, p = ca.SX.sym("z", self.nz), ca.SX.sym("p", NP + G)
        xp, xm, e_var, Tpm, b = z[I_XP], z[I_XM], z[I_E], z[I_TPM], z[I_B]
        # clutch continuation: with smooth = 1 the losses are weighted by |x| / (|x| + eps) instead of the clutch
        # variable, a fixed cost rounded over eps that becomes the on/off clutch as eps -> 0
        eps, smooth = ca.SX.sym("eps"), ca.SX.sym("smooth")
        ax = xp + xm
        e = smooth * ax / (ax + eps) + (1 - smooth) * e_var
        w, Tg, w_n = z[self.W], z[self.TG], z[self.I_N]
        dt, w_pm, ratio, moving, fuel_idle = p[P_DT], p[P_WPM], p[P_RATIO], p[P_MOVING], p[P_FIDLE]
        if d is not None:
            box, w_pm = interval.box_with_stage(truck, p[P_BOX_HIGH], p[P_BOX_LOW], p[P_WPROP])
            ratio, fuel_idle = moving * box, interval.idle_fuel_rate(truck)
        defect, T_sh = self._interval_dynamics(s0, s1, xp, xm, e, w_pm, dt, truck)
        eta = truck.pm.box_efficiency
        fuel_rate, limits = 0.0, []
        for g in range(1, G + 1):
            if g not in gears:
                limits.extend([ca.SX(0.0)] * (2 if g in dl.converter_gears else 1))
                continue
            w_e, T_e = dl.engine_point_in_gear(p[P_WPROP], p[P_APROP], Tg[g - 1] * KNM, g,
                                               eng.idle_speed_rad_s, truck.accessory_power_w,
                                               absorbs=eng.fuel_cut_overrun)
            fuel_rate = fuel_rate + w[g - 1] * eng.fuel_rate(w_e, T_e, truck.engine_scale)
            limits.append((T_e - eng.max_torque(w_e, truck.engine_scale)) / KNM)
            if g in dl.converter_gears:
                limits.append((w_e - eng.high_idle_speed_rad_s) / 100.0)
        fuel = moving * dt * (fuel_rate + w_n * fuel_idle) + (1 - moving) * dt * fuel_idle
        eq = ca.vertcat(defect, moving * (ca.dot(w, Tg) + Tpm - b - p[P_TREQ]), ca.sum1(w) + w_n - moving)
        _, _, _, p_gas1 = self._node(s1, truck)
        ineq = ca.vertcat(Tpm - ratio * eta * T_sh / KNM, Tpm - ratio * T_sh / eta / KNM, xp + xm - e_var,
                          (p_gas1 - truck.max_pressure_pa) / 1e7, *limits)
        self.n_eq, self.n_ineq = eq.shape[0], ineq.shape[0]
        inputs, names = [s0, s1, z, p, eps, smooth], ["s0", "s1", "z", "p", "eps", "smooth"]
        if d is not None:
            inputs, names = inputs + [d], names + ["design"]
        return ca.Function("interval", inputs, [fuel, eq, ineq], names, ["fuel", "eq", "ineq"])

    def _assemble(self, design=None):
        """(X, eps, smooth, fuel per interval, J, g) of the whole problem; ``design``: an SX vector of the six
        design variables to pose it with (:meth:`design_model`), else this problem's numbers."""
        N, nx, nz = self.cycle.n_intervals, self.nx, self.nz
        # One SX graph with the interval data folded in as constants: stopped intervals and the declutched box
        # drop out of the derivatives, and IPOPT's callbacks run as flat SX code (about 10x faster than a mapped
        # MX call for this problem). Intervals are grouped by the gears their speed allows, and each group's
        # model evaluates the engine in those gears only (about 3 of 7 on the duty cycle).
        S = ca.SX.sym("S", nx, N + 1)
        Z = ca.SX.sym("Z", nz, N)
        eps, smooth = ca.SX.sym("eps"), ca.SX.sym("smooth")
        patterns: dict[tuple[int, ...], list[int]] = {}
        for k in range(N):
            patterns.setdefault(tuple(int(g) for g in np.nonzero(self.allowed[:, k])[0] + 1), []).append(k)
        parts, order = [], []
        for gears, idx in patterns.items():
            F = self._interval_function(gears, design is not None)
            args = [S[:, idx], S[:, [k + 1 for k in idx]], Z[:, idx], ca.DM(self.P[:, idx]), eps, smooth]
            parts.append(F.map(len(idx))(*args, *([] if design is None else [design])))
            order.extend(idx)
        back = np.argsort(order).tolist()  # columns back into interval order
        fuel, eq, ineq = (ca.horzcat(*[part[i] for part in parts])[:, back] for i in range(3))
        J = ca.sum2(fuel)
        if self.options.terminal == "penalty" and self.final_state is None:
            J = J + KNM * self.options.alpha_kg * (S[0, N] - self.soc_final) ** 2
        g = ca.vertcat(ca.vec(eq), ca.vec(ineq))
        return ca.vertcat(ca.vec(S), ca.vec(Z)), eps, smooth, fuel, J, g

    def _build(self) -> None:
        N, G = self.cycle.n_intervals, self.G
        self.nz = 6 + 2 * G
        self.W, self.TG, self.I_N = slice(5, 5 + G), slice(5 + G, 5 + 2 * G), 5 + 2 * G  # gears' weights, torques
        # where neutral while moving is a choice (the truck's option, while moving)
        self.neutral_ok = self.moving & bool(self.truck.neutral_while_moving)
        self._X, eps, smooth, fuel, J, g = self._assemble()
        integer_mode = ca.substitute(fuel, ca.vertcat(eps, smooth), ca.DM([1.0, 0.0]))
        self.fuel_fun = ca.Function("fuel", [self._X], [integer_mode])
        self.cost_fun = ca.Function("cost", [self._X], [ca.substitute(J, ca.vertcat(eps, smooth), ca.DM([1.0, 0.0]))])
        self.nlp = {"x": self._X, "p": ca.vertcat(eps, smooth), "f": J, "g": g}
        # one IPOPT instance per iteration limit, quiet or printing (output()): creating one derives the Jacobian
        # and Hessian again, about 30 s on the duty cycle. The limit is IPOPT's own max_iter, not an iteration
        # callback: IPOPT calls that callback more often than it counts iterations (around its restoration
        # phase), so a callback's stop came one iterate early and changed every later step of the full-cycle runs
        self._ipopts: dict[int, ca.Function] = {}
        self._solver(self.options.max_iter)
        self.lbg = np.concatenate([np.zeros(self.n_eq * N), np.full(self.n_ineq * N, -np.inf)])
        self.ubg = np.zeros((self.n_eq + self.n_ineq) * N)

    def design_model(self) -> ca.Function:
        """f(x, design), g(x, design): this problem's objective and constraints (the integer model, clutch as
        decided by its variable, as :meth:`residuals`) with the six design variables as an input in the order of
        :data:`~hhv_nlp.models.design.DESIGN_NAMES` (Table 1 units), through the same plant model: CasADi
        differentiates them with respect to the design. At this problem's own design they equal ``cost_fun`` and
        the constraints of :meth:`residuals`. The adiabatic fidelity's isentrope, tabulated at this problem's
        design, follows the design to first order (:func:`~hhv_nlp.models.accumulator.isentrope_temperature`):
        exact value and derivative at this design; the box stage of each interval is this design's."""
        d = ca.SX.sym("design", len(DESIGN_NAMES))
        X, eps, smooth, _, J, g = self._assemble(d)
        mode = ca.vertcat(eps, smooth)
        J, g = (ca.substitute(e, mode, ca.DM([1.0, 0.0])) for e in (J, g))
        return ca.Function("design_model", [X, d], [J, g], ["x", "design"], ["f", "g"])

    def constraint_values(self, x: np.ndarray) -> np.ndarray:
        """The constraint vector g at ``x`` (``lbg`` <= g <= ``ubg``), clutch as decided by its variable (the
        integer model)."""
        if not hasattr(self, "_g_fun"):
            self._g_fun = ca.Function("g", [self._X, self.nlp["p"]], [self.nlp["g"]])
        return np.asarray(self._g_fun(x, [1.0, 0.0])).ravel()

    def residuals(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(equality residuals (n_eq, N), inequality values (n_ineq, N), <= 0 when met) at ``x``, clutch as
        decided by its variable (the integer model); row 0 of the equalities is the SOC defect."""
        N = self.cycle.n_intervals
        g = self.constraint_values(x)
        return (g[: self.n_eq * N].reshape(N, self.n_eq).T, g[self.n_eq * N:].reshape(N, self.n_ineq).T)

    # ------------------------------------------------------------------ one solve
    def _solver(self, max_iter: int):
        """The IPOPT instance stopping after ``max_iter`` iterations (built on first use, then kept)."""
        if max_iter not in self._ipopts:
            self._ipopts[max_iter] = self.solver_factory("benchmark", self.nlp, self.ipopt_settings(False, max_iter))
        return self._ipopts[max_iter]

    def solve_once(self, x0: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, what: str, quiet: bool = True,
                   eps: float | None = None, max_iter: int | None = None, feasible_at_limit: bool = False):
        """One IPOPT solve of this NLP from ``x0`` within the bounds ``lbx``, ``ubx`` (:meth:`bounds`).

        Parameters
        ----------
        eps
            Switches the clutch smoothing on (losses weighted by |x| / (|x| + eps)); None: the clutch variable.
        max_iter
            Iteration limit, at most the option's (None: the option's).
        feasible_at_limit
            An iterate at the limit that meets every constraint to FEASIBLE_AT_LIMIT is returned and noted (the
            continuation steps, which only prepare the rounding, and the searches' re-solves, where such an
            iterate is a feasible integer solution).

        Returns
        -------
        (sol, stats, seconds): CasADi's solution dict, IPOPT's stats and the solve's wall time. Raises
        SolverFailure when the solve does not count; its time is added to ``failed_seconds``.
        """
        limit = min(max_iter or self.options.max_iter, self.options.max_iter)
        result = self._ipopt(self._solver(limit), what, quiet, limit, feasible_at_limit, x0=x0, lbx=lbx,
                             ubx=ubx, lbg=self.lbg, ubg=self.ubg, p=[1.0, 0.0] if eps is None else [eps, 1.0])
        if not result.used:
            self.failed_seconds += result.seconds  # counted in the solve time all the same
            raise result.failure(f"{self.label} ({what})")
        return result.sol, result.stats, result.seconds

    # ------------------------------------------------------------------ bounds and guesses
    def bounds(self, gears: np.ndarray | None = None, engaged: np.ndarray | None = None):
        """(lbx, ubx); with ``gears`` and ``engaged`` given, the integer decisions are fixed."""
        N = self.cycle.n_intervals
        lbS, ubS = self.state_bounds()
        lbZ, ubZ = np.zeros((self.nz, N)), np.zeros((self.nz, N))
        pm_on = self.ratio > 0
        # Upper bounds implied by other constraints are left out (x+ + x- <= e <= 1 and sum w = 1, w >= 0): an
        # active bound that duplicates an active constraint violates LICQ and stalls IPOPT's dual convergence.
        ubZ[I_XP] = ubZ[I_XM] = np.where(pm_on, np.inf, 0.0)
        ubZ[I_E] = pm_on
        lbZ[I_TPM], ubZ[I_TPM] = np.where(pm_on, -20.0, 0.0), np.where(pm_on, 20.0, 0.0)
        ubZ[I_B] = np.where(self.moving, 100.0, 0.0)
        ubZ[self.W] = np.where(self.allowed, np.inf, 0.0)
        ubZ[self.I_N] = np.where(self.neutral_ok, np.inf, 0.0)
        single = (self.allowed.sum(axis=0) == 1) & ~self.neutral_ok
        lbZ[self.W] = self.allowed * single  # the only gear the speed allows (and no neutral): fixed at 1
        ubZ[self.TG] = self.allowed * 20.0
        lbZ[self.TG] = self.Tg_min
        if gears is not None:
            onehot = self.onehot(gears)
            neutral = self.moving & (gears == 0)
            # each interval's model evaluates the engine only in the gears its speed allows: a fixed gear outside
            # them would run without fuel or limits
            outside = self.moving & ~np.any(onehot & self.allowed, axis=0) & ~(neutral & self.neutral_ok)
            if np.any(outside):
                k = int(np.nonzero(outside)[0][0])
                raise ValueError(f"gear {int(gears[k])} fixed at interval {k} (t = {self.cycle.time_s[k]:g} s), "
                                 f"where the speed allows gears {(np.nonzero(self.allowed[:, k])[0] + 1).tolist()}"
                                 + (" or neutral" if self.neutral_ok[k] else ""))
            lbZ[self.W] = ubZ[self.W] = onehot
            lbZ[self.I_N] = ubZ[self.I_N] = neutral
            ubZ[self.TG] = onehot * 20.0
            lbZ[self.TG] = self.Tg_min * onehot
        if engaged is not None:
            lbZ[I_E] = ubZ[I_E] = engaged * pm_on
            ubZ[I_XP] = ubZ[I_XM] = np.where(engaged * pm_on > 0, np.inf, 0.0)
        return self.join(lbS, lbZ), self.join(ubS, ubZ)

    def initial_guess(self) -> np.ndarray:
        """PM idle, SOC constant, gears weighted equally among those allowed, the engine carrying the demand."""
        N, nx = self.cycle.n_intervals, self.nx
        S = np.ones((nx, N + 1))
        S[0] = self.soc_initial
        if nx == 2:
            S[1] = self.theta_initial
        Z = np.zeros((self.nz, N))
        n_allowed = np.maximum(self.allowed.sum(axis=0), 1)
        Z[self.W] = self.allowed / n_allowed
        Z[self.TG] = np.maximum(self.allowed * np.maximum(self.T_req, 0.0) / KNM, self.Tg_min)
        Z[I_B] = np.where(self.moving, np.maximum(-self.T_req, 0.0) / KNM, 0.0)
        return self.join(S, Z)

    def warm_start_guess(self) -> np.ndarray:
        """The first guess that option ``warm_start`` names: ``none``, ``rules`` or a results folder."""
        ws = self.options.warm_start
        if ws == "none":
            return self.initial_guess()
        if ws == "rules":
            return self.rules_guess()
        return self.timeseries_guess(read_warm_start(ws, self.cycle.n_intervals, self.nx == 2))

    def rules_guess(self) -> np.ndarray:
        """Initial guess from a simulation with the baseline rules (option ``warm_start: rules``): their SOC (and
        gas temperature), strokes, clutch and gears. Only a starting point: the NLP optimises from it."""
        from hhv_nlp.simulate import simulate_hybrid

        T_amb = self.truck.thermal.ambient_temperature_k
        return self.timeseries_guess(simulate_hybrid(self.truck, self.cycle, self.fidelity, self.soc_initial,
                                                     T_initial_k=self.theta_initial * T_amb).timeseries)

    def timeseries_guess(self, ts) -> np.ndarray:
        """Initial guess from a hybrid result's time series on this cycle (the results schema, one row per
        interval): its SOC (and gas temperature), strokes, clutch (engaged where the stroke is not zero) and
        gears."""
        truck = self.truck
        T_amb = truck.thermal.ambient_temperature_k
        S, Z = self.split(self.initial_guess())
        S[0, :-1] = ts["soc"].to_numpy()
        S[0, -1] = S[0, -2]
        if self.nx == 2:
            S[1, :-1] = ts["gas_temperature_k"].to_numpy() / T_amb
            S[1, -1] = S[1, -2]
        x = np.where(self.ratio > 0, ts["pm_displacement_fraction"].to_numpy(), 0.0)
        Z[I_XP], Z[I_XM] = np.maximum(x, 0.0), np.maximum(-x, 0.0)
        Z[I_E] = (x != 0).astype(float)
        T_pm = np.where(self.ratio > 0, transmit(ts["pm_torque_nm"].to_numpy(), self.ratio,
                                                 truck.pm.box_efficiency), 0.0)
        Z[I_TPM] = T_pm / KNM
        share = np.maximum(self.T_req - T_pm, 0.0)
        Z[I_B] = np.where(self.moving, np.maximum(-(self.T_req - T_pm), 0.0), 0.0) / KNM
        gears = ts["gear"].to_numpy().astype(int)
        onehot = (self.onehot(gears) & self.allowed).astype(float)
        neutral = self.neutral_ok & (gears == 0)
        # a gear the speed does not allow: the allowed ones weighted equally
        none = (onehot.sum(axis=0) == 0) & ~neutral
        onehot[:, none] = (self.allowed / np.maximum(self.allowed.sum(axis=0), 1))[:, none]
        Z[self.W] = onehot
        Z[self.I_N] = neutral
        Z[self.TG] = np.maximum(self.allowed * share / KNM, self.Tg_min)
        return self.join(S, Z)

    def onehot(self, gears: np.ndarray) -> np.ndarray:
        """(G, N) bool: interval k in gear g (none where stopped or in neutral, gear 0)."""
        return (np.arange(1, self.G + 1)[:, None] == np.asarray(gears)[None, :]) & self.moving[None, :]

    def solution_gears(self, x: np.ndarray) -> np.ndarray:
        """Gear (0 stopped or neutral) of a solution ``x``: the heaviest weight among the allowed gears and
        neutral (where it is a choice; a gear wins a tie)."""
        _, Z = self.split(x)
        w = np.where(self.allowed, Z[self.W], -1.0)
        gear = np.argmax(w, axis=0) + 1
        gear = np.where(self.neutral_ok & (Z[self.I_N] > w.max(axis=0)), 0, gear)
        return np.where(self.moving, gear, 0)

    def clutch_state(self, x: np.ndarray) -> np.ndarray:
        """Clutch state (0/1) of an integer solution ``x``."""
        _, Z = self.split(x)
        return (Z[I_E] > 0.5).astype(float)

    def integer_point(self, S: np.ndarray, strokes: np.ndarray, T_pm_nm: np.ndarray, gears: np.ndarray,
                      engaged: np.ndarray) -> np.ndarray:
        """The decision vector of integer decisions: node states ``S`` (nx, N + 1), signed ``strokes`` and PM
        propshaft torques ``T_pm_nm`` [N m] per interval, the gear (0 stopped) and the clutch (0/1). The gear
        carries the engine's share T_req - T_pm (at least its lowest torque), the brake what the PM gives beyond
        the demand."""
        Z = np.zeros((self.nz, self.cycle.n_intervals))
        Z[I_XP], Z[I_XM], Z[I_E] = np.maximum(strokes, 0.0), np.maximum(-strokes, 0.0), engaged
        Z[I_TPM] = T_pm_nm / KNM
        T_eng = np.where(self.moving, self.T_req - T_pm_nm, 0.0)
        onehot = self.onehot(gears)
        Z[self.W] = onehot
        Z[self.I_N] = self.moving & (gears == 0)
        Z[self.TG] = np.maximum(onehot * np.maximum(T_eng, 0.0) / KNM, self.Tg_min * onehot)
        Z[I_B] = np.where(self.moving, Z[self.TG].sum(axis=0) - T_eng / KNM, 0.0)
        return self.join(S, Z)

    def integer_guess(self, x: np.ndarray, gears: np.ndarray, engaged: np.ndarray) -> np.ndarray:
        """The previous solution projected on the fixed gears and clutch (the gear carries the engine's share)."""
        S, Z = self.split(x)
        Z = Z.copy()
        share = np.sum(Z[self.W] * Z[self.TG], axis=0)
        onehot = self.onehot(gears)
        Z[self.W] = onehot
        Z[self.I_N] = self.moving & (gears == 0)
        # in neutral the engine path delivers nothing: the brake takes what the PM gives beyond the demand
        Z[I_B] = np.where(self.moving & (gears == 0), np.maximum(Z[I_TPM] - self.T_req / KNM, 0.0), Z[I_B])
        Z[self.TG] = np.maximum(onehot * share, self.Tg_min * onehot)
        Z[I_E] = engaged * (self.ratio > 0)
        Z[I_XP] *= Z[I_E]
        Z[I_XM] *= Z[I_E]
        return self.join(S, Z)

    def clutch_prices(self, x: np.ndarray, lam_g: np.ndarray):
        """Costate prices of every interval's alternatives at solution ``x`` with constraint multipliers ``lam_g``
        (module docstring, step 5).

        Returns (H (N, n_c) [g], strokes (N, n_c), gears (N, n_c), soc_defect (N, n_c)): column 0 is the declutched
        unit, columns 1 .. n_c - 2 engaged strokes on a uniform grid over [-1, 1], the last column the interval's own
        stroke engaged; H is inf where an alternative is impossible (no gear delivers the engine's share, or the box
        is not connected). ``soc_defect`` is the SOC defect with the nodes held: the difference between two columns
        is the change of the interval's SOC increment that choosing one instead of the other induces.
        """
        N, nx = self.cycle.n_intervals, self.nx
        S, Z = self.split(x)
        lam = np.asarray(lam_g).ravel()[: self.n_eq * N].reshape(N, self.n_eq).T[:nx]
        return self.priced_alternatives(S, lam, Z[I_XP] - Z[I_XM])
