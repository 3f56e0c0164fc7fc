"""The benchmark NLP on the engine-path fuel envelope (task ``benchmark``, ``solver.method: envelope``).

The same optimal-control problem as the collocation method, :mod:`hhv_nlp.ocp.collocation` (same data and
hydraulics of an interval, :class:`~hhv_nlp.ocp.pm_problem.PowerManagementProblem`; same states, transcription,
terminal condition), solved another way, in about a minute and a half on the duty cycle instead of the collocation
method's hours; the default method (its settings internal, the same on every cycle):

1. relaxed: per interval the engine side depends on the PM's propshaft torque T_pm alone (the cycle fixes speed
   and demand), so its cheapest fuel over the gears and the friction brake, F_k(T_pm), is tabulated once on
   ``envelope_torque_points`` torques over the PM's range (the DP's state-independent engine part) and replaced
   by its lower convex hull: fuel_k >= a_kj + b_kj T_pm, a few linear rows per interval
   (:mod:`hhv_nlp.ocp.fuel_envelope`). With the clutch relaxed
   as in the collocation method (x+ + x- <= e, losses weighted by e) this is the time-sharing relaxation of the
   gear and clutch choice, convex on the engine side, with 5 controls per interval instead of 5 + 2 x 7. IPOPT
   solves it from a flat start in about 60 iterations; its cost is the relaxed bound (``relaxed_cost_g``; on the
   torque grid: between grid points the hull is an upper estimate of the true envelope).
2. continuation (``envelope_smoothing``): the relaxation pays a fraction e of the engaged unit's losses, so it
   may run the unit at full stroke for part of an interval and ignores what the pressure level costs an integer
   clutch. The relaxed problem is solved again with the losses weighted by |x| / (|x| + eps), eps = 0.3 then 0.1,
   each from the last and capped at ``envelope_smoothing_max_iter`` iterations (its last iterate used: it only
   prepares the prices), with IPOPT's adaptive barrier update.
3. rounding: the last step's defect multipliers price every interval's alternatives (declutched, and engaged on
   a stroke grid, each with its best gear; :meth:`PowerManagementProblem.priced_alternatives`). Every interval
   takes the alternative minimising its price plus mu times its SOC defect, mu found by bisection so that the
   choice's summed SOC defect is the priced solution's (:func:`~hhv_nlp.ocp.pm_problem.budget_choice`), on
   every braking-to-braking segment with its own mu (:func:`~hhv_nlp.ocp.pm_problem.braking_segments`): each
   braking event stores, and the driving after it spends, what the priced solution gives them. An interval the
   engine alone cannot drive stays engaged at full stroke in its strongest gear where no engaged alternative is
   priced feasible. Should the integer solve fail, the relaxed solution is rounded instead (per braking event,
   then with one mu for the cycle; noted).
4. integer solve: gears and clutch fixed, the exact engine model of each interval's gear (fuel, full-load and
   speed limits), the PM torque, brake and engine-path torque free; 5 controls per interval. In a locked gear
   the engine-path torque stays TG_MARGIN above the torque at which the engine's torque is zero (the fuel map's
   clamp), so that IPOPT's relaxed bounds never put an iterate on the flat side of that kink. It starts from the
   rounded point with a small barrier parameter (INTEGER_START) and stops after INTEGER_MAX_ITER iterations.
5. clutch search (``clutch_search_passes``, internal, 16 passes): the search of :mod:`hhv_nlp.ocp.clutch_search` (the
   collocation method's step 5) on this integer problem: flips of the clutch priced by the integer solution's
   multipliers, taken in order of saving per unit SOC change inside a trust radius on their summed SOC change, each move
   checked by an integer re-solve (its guess: the flipped intervals at their priced strokes and PM torques); one
   that saves is kept and re-priced. Every integer solve stopped at its iteration limit counts if its last iterate
   is feasible (:func:`hhv_nlp.ocp.ipopt.run_ipopt`; noted).

Both NLPs are posed through :mod:`hhv_nlp.ocp.separable`: the interval models are differentiated once and the
whole problem's derivatives assembled, so posing an NLP takes under a second (the integer problem is posed
again for every gear pattern). On a cycle of MIN_INTERVALS intervals or more the interval models are compiled
(:mod:`hhv_nlp.ocp.compiled`, cached on disk). :meth:`EnvelopeNLP.design_model` is the integer problem with the
design as an input, and :meth:`EnvelopeNLP.joint_problem` the same posed for IPOPT (the co-design's joint NLP).
"""

from __future__ import annotations

import time
from dataclasses import replace

import casadi as ca
import numpy as np
import scipy.sparse as sps

from hhv_nlp.models import interval
from hhv_nlp.models import pump_motor as pm
from hhv_nlp.models.design import DESIGN_NAMES, Design, truck_with_design
from hhv_nlp.models.engine_path import strongest_gear
from hhv_nlp.models.powertrain import Truck
from hhv_nlp.ocp.clutch_search import ClutchMove, ClutchSearch, Priced, Resolved
from hhv_nlp.ocp.compiled import MIN_INTERVALS, compiled_derivatives
from hhv_nlp.ocp.fuel_envelope import fuel_hull_rows
from hhv_nlp.ocp.ipopt import SUCCESS, IpoptResult, SolverFailure
from hhv_nlp.ocp.pm_problem import (
    KNM,
    P_APROP,
    P_BOX_HIGH,
    P_BOX_LOW,
    P_FIDLE,
    P_TREQ,
    P_WPROP,
    STROKE_CANDIDATES,
    PowerManagementProblem,
    braking_segments,
    segment_choice,
)
from hhv_nlp.ocp.pm_solution import BenchmarkSolution, benchmark_solution
from hhv_nlp.ocp.separable import build_separable, interval_derivatives

NZ = 5
# controls of an interval, both problems: stroke parts, PM propshaft torque [kN m], then
U_XP, U_XM, U_TPM = 0, 1, 2
R_E, R_F = 3, 4  # relaxed: clutch in [0, 1], fuel of the interval [g] (epigraph of the hull)
I_B, I_TG = 3, 4  # integer: friction brake, engine-path propshaft torque [kN m]
SPEED_SCALE = 100.0  # rad/s per unit of the joint problem's PM speed rows
TORQUE_LIMIT = 20.0  # bound on the torques [kN m], as in the collocation method
TG_MARGIN = 1e-6  # [kN m] above the locked gears' lowest engine-path torque (integer_problem)
# an integer solve stops here (it converges in 70-210 iterations; one in a few dozen cycles wanders for thousands);
# its last iterate counts when it meets every constraint (a feasible integer solution, noted)
INTEGER_MAX_ITER = 1000
# an integer solve starts from the rounded point: a small first barrier parameter and bound push keep IPOPT near it
# instead of pushing it deep into the interior first (on the duty cycle 161 iterations instead of 208, on NYCC 71
# instead of 99)
INTEGER_START = {"ipopt.mu_init": 1e-3, "ipopt.bound_push": 1e-5, "ipopt.bound_frac": 1e-5}


def _free_rows(lbg: np.ndarray, ubg: np.ndarray, nc: int, intervals: np.ndarray, rows: list[int]) -> None:
    """Unbound ``rows`` of each of ``intervals`` (nc rows per interval), in place: rows whose value is a constant
    there once IPOPT removes the fixed variables. Bounded, such a row is a zero row of the constraint Jacobian
    (an equality 0 = 0 makes the KKT matrix singular; two copies of T_pm <= 0 make it degenerate), which IPOPT
    regularises at every iteration: on the duty cycle the integer solve took 205 iterations instead of 138."""
    for r in rows:
        lbg[intervals * nc + r], ubg[intervals * nc + r] = -np.inf, np.inf


class EnvelopeNLP(PowerManagementProblem):
    """The benchmark problem solved on the fuel envelope (module docstring); its data and the hydraulics of an
    interval are the shared ones (:class:`~hhv_nlp.ocp.pm_problem.PowerManagementProblem`, whose constructor
    parameters it takes)."""

    label = "benchmark NLP (envelope)"

    def _build(self) -> None:
        N, nx = self.cycle.n_intervals, self.nx
        self.nz = NZ
        self._hull = fuel_hull_rows(self, self.options.envelope_torque_points)
        models = [interval_derivatives(self._relaxed_interval(), nx, NZ, 4)]
        if self.options.envelope_smoothing:
            models.append(interval_derivatives(self._smoothed_interval(), nx, NZ, 5))
        models += [interval_derivatives(self._integer_interval(g), nx, NZ, 9) for g in range(self.G + 1)]
        t0 = time.perf_counter()
        self.compile_report = None  # a short cycle: the virtual machine
        if N >= MIN_INTERVALS:
            models, self.compile_report = compiled_derivatives(models)
        self.compile_seconds = time.perf_counter() - t0
        self._relaxed_model = models[0]
        self._smoothed_model = models[1] if self.options.envelope_smoothing else None
        self._integer_models = dict(enumerate(models[-(self.G + 1):]))
        self._joint_models = None  # the joint problem's interval models, derived when first posed
        self._terminal = (nx * N, KNM * self.options.alpha_kg) if self.options.terminal == "penalty" else None

    # ------------------------------------------------------------------ interval models
    def _hydraulics(self, s0, s1, xp, xm, e, T_pm, w_pm, dt, ratio, truck: Truck | None = None):
        """Defect and the PM's inequalities of one interval, symbolic: T_pm below the box's output of the PM's
        shaft torque (the two rows are the direction-aware :func:`~hhv_nlp.models.driveline.transmit` as the
        minimum of its two lines, so the NLP stays smooth) and the pressure limit. ``truck``: this problem's, or
        the same with a symbolic design (:meth:`design_model`)."""
        truck = self.truck if truck is None else truck
        defect, T_sh = self._interval_dynamics(s0, s1, xp, xm, e, w_pm, dt, truck)
        eta = truck.pm.box_efficiency
        _, _, _, p_gas1 = self._node(s1, truck)
        return defect, [T_pm - ratio * eta * T_sh / KNM, T_pm - ratio * T_sh / eta / KNM,
                        (p_gas1 - truck.max_pressure_pa) / 1e7]

    def _relaxed_interval(self) -> ca.Function:
        nx = self.nx
        s0, s1, z, q = ca.SX.sym("s0", nx), ca.SX.sym("s1", nx), ca.SX.sym("z", NZ), ca.SX.sym("q", 4)
        xp, xm, T_pm, e = z[U_XP], z[U_XM], z[U_TPM], z[R_E]
        defect, ineq = self._hydraulics(s0, s1, xp, xm, e, T_pm, q[0], q[1], q[2])
        return ca.Function("relaxed", [s0, s1, z, q], [z[R_F], ca.vertcat(defect, *ineq, xp + xm - e)])

    def _smoothed_interval(self) -> ca.Function:
        """The relaxed interval model with the continuation's losses (step 2): weighted by |x| / (|x| + eps), eps
        the data q[4], instead of by the clutch variable, whose row becomes |x| <= 1 (the R_E column unused)."""
        nx = self.nx
        s0, s1, z, q = ca.SX.sym("s0", nx), ca.SX.sym("s1", nx), ca.SX.sym("z", NZ), ca.SX.sym("q", 5)
        xp, xm, T_pm = z[U_XP], z[U_XM], z[U_TPM]
        e = (xp + xm) / (xp + xm + q[4])
        defect, ineq = self._hydraulics(s0, s1, xp, xm, e, T_pm, q[0], q[1], q[2])
        return ca.Function("smoothed", [s0, s1, z, q], [z[R_F], ca.vertcat(defect, *ineq, xp + xm - 1.0)])

    def _integer_interval(self, gear: int, design: bool = False) -> ca.Function:
        """Interval model in ``gear`` (0: stopped or neutral, idle fuel); the clutch is data (q[8]). ``design``: the six
        design variables are a further input (:data:`~hhv_nlp.models.design.DESIGN_NAMES` order) and the box
        ratio, PM speed and idle fuel follow them, the box stage (q[9], q[10]: high, low) held."""
        d = ca.SX.sym("design", len(DESIGN_NAMES)) if design else None
        truck = self.truck if d is None else truck_with_design(self.truck, Design.from_vector(d))
        dl, eng, nx = truck.driveline, truck.engine, self.nx
        s0, s1, z = ca.SX.sym("s0", nx), ca.SX.sym("s1", nx), ca.SX.sym("z", NZ)
        q = ca.SX.sym("q", 11 if design else 9)
        xp, xm, T_pm, b, T_g = (z[i] for i in range(NZ))
        w_pm, dt, ratio, moving, w_prop, a_prop, T_req, f_idle, e = (q[i] for i in range(9))
        if design:
            ratio, w_pm = interval.box_with_stage(truck, q[9], q[10], w_prop)
            ratio, f_idle = moving * ratio, interval.idle_fuel_rate(truck)
        defect, ineq = self._hydraulics(s0, s1, xp, xm, e, T_pm, w_pm, dt, ratio, truck)
        if gear == 0:  # stopped, or in neutral while moving: the engine idles, its path delivers nothing
            fuel, balance, limits = dt * f_idle, T_g + T_pm - b - T_req, [ca.SX(0.0), ca.SX(0.0)]
        else:
            w_e, T_e = dl.engine_point_in_gear(w_prop, a_prop, T_g * KNM, gear, eng.idle_speed_rad_s,
                                               truck.accessory_power_w, absorbs=eng.fuel_cut_overrun)
            fuel = dt * eng.fuel_rate(w_e, T_e, truck.engine_scale)
            balance = T_g + T_pm - b - T_req
            limits = [(T_e - eng.max_torque(w_e, truck.engine_scale)) / KNM,
                      (w_e - eng.high_idle_speed_rad_s) / 100.0 if gear in dl.converter_gears else ca.SX(0.0)]
        inputs = [s0, s1, z, q] + ([d] if design else [])
        return ca.Function(f"gear{gear}", inputs, [fuel, ca.vertcat(defect, balance, *ineq, *limits)])

    def design_model(self, gears: np.ndarray, engaged: np.ndarray) -> ca.Function:
        """f(x, design), g(x, design): the integer problem's objective and constraints (:meth:`integer_problem`,
        same order) for ``gears`` and ``engaged`` fixed, with the six design variables as an input in the order
        of :data:`~hhv_nlp.models.design.DESIGN_NAMES` (Table 1 units), through the same plant model: CasADi
        differentiates them with respect to the design. At this problem's own design they are the integer
        problem's. The box stage of each interval and the adiabatic isentrope are this design's (the isentrope
        to first order in the design: :func:`~hhv_nlp.models.accumulator.isentrope_temperature`)."""
        N, nx = self.cycle.n_intervals, self.nx
        engaged = engaged * (self.ratio > 0)
        Q = np.vstack([self._integer_data(engaged), self.P[P_BOX_HIGH], self.P[P_BOX_LOW]])
        nS = nx * (N + 1)
        X, d = ca.MX.sym("x", nS + NZ * N), ca.MX.sym("design", len(DESIGN_NAMES))
        S, Z = ca.reshape(X[:nS], nx, N + 1), ca.reshape(X[nS:], NZ, N)
        fuel, cons, order = 0, [], []
        for g in range(self.G + 1):
            ks = np.nonzero(gears == g)[0]
            if len(ks) == 0:
                continue
            ks_list = ks.tolist()
            F = self._integer_interval(g, design=True).map(len(ks))
            f_k, c_k = F(S[:, ks_list], S[:, (ks + 1).tolist()], Z[:, ks_list], ca.DM(Q[:, ks]),
                         ca.repmat(d, 1, len(ks)))
            fuel = fuel + ca.sum2(f_k)
            cons.append(c_k)
            order.extend(ks_list)
        C = ca.horzcat(*cons)[:, np.argsort(order).tolist()]
        if self._terminal is not None:
            j, weight = self._terminal
            fuel = fuel + weight * (X[j] - self.soc_final) ** 2
        return ca.Function("design_model", [X, d], [fuel, ca.vec(C)], ["x", "design"], ["f", "g"])

    def _joint_interval(self, gear: int) -> ca.Function:
        """The design-input interval model in ``gear`` (:meth:`_integer_interval` with ``design``) in the joint
        NLP's coordinates: the design d = lo + span * u of the unit-cube variables u (lo, span: data q[11:17],
        q[17:23]), so every design column is O(1) for IPOPT; and a further row, the PM's speed below its limit at
        the displacement, (w_pm - w_max(D)) / SPEED_SCALE <= 0 (the limit falls as D grows)."""
        nx, nd = self.nx, len(DESIGN_NAMES)
        s0, s1, z = ca.SX.sym("s0", nx), ca.SX.sym("s1", nx), ca.SX.sym("z", NZ)
        q, u = ca.SX.sym("q", 11 + 2 * nd), ca.SX.sym("u", nd)
        d = q[11:11 + nd] + q[11 + nd:] * u
        f, c = self._integer_interval(gear, design=True)(s0, s1, z, q[:11], d)
        truck = truck_with_design(self.truck, Design.from_vector(d))
        _, w_pm = interval.box_with_stage(truck, q[9], q[10], q[4])
        w_max = pm.max_speed(truck.pm, d[DESIGN_NAMES.index("pm_displacement_l")] * 1e-3)
        return ca.Function(f"joint{gear}", [s0, s1, z, q, u], [f, ca.vertcat(c, (w_pm - w_max) / SPEED_SCALE)])

    def joint_problem(self, gears: np.ndarray, engaged: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                      direction: np.ndarray | None = None):
        """The joint NLP of the co-design (:mod:`hhv_nlp.ocp.codesign`): the integer problem
        (:meth:`integer_problem`, same arguments, same rows) with the design free between ``lower`` and
        ``upper`` (Table 1 units, order of :data:`~hhv_nlp.models.design.DESIGN_NAMES`) as the unit-cube
        variables u, shared by every interval and last in x (d = lower + (upper - lower) u), and a PM speed row
        per interval (engaged ones bounded). Posed like the integer problem (:mod:`hhv_nlp.ocp.separable`,
        compiled on a long cycle; the design being an input, the compiled models serve every design).

        Returns (problem, bounds (lbS, ubS, lbZ, ubZ), lbg, ubg, rows): ``rows["speed"]`` the indices in g of
        the bounded speed rows, ``rows["pressure"]`` those of the pressure limit's rows, (p - p_max) / 1e7 Pa."""
        N, nx, nd = self.cycle.n_intervals, self.nx, len(DESIGN_NAMES)
        lower, upper = np.asarray(lower, float), np.asarray(upper, float)
        if self._joint_models is None:
            models = [interval_derivatives(self._joint_interval(g), nx, NZ, 11 + 2 * nd, nd)
                      for g in range(self.G + 1)]
            if N >= MIN_INTERVALS:
                models, _ = compiled_derivatives(models)
            self._joint_models = dict(enumerate(models))
        (lbS, ubS, lbZ, ubZ), lbg0, ubg0 = self.integer_bounds(gears, engaged, direction)
        engaged = engaged * (self.ratio > 0)
        Q = np.vstack([self._integer_data(engaged), self.P[P_BOX_HIGH], self.P[P_BOX_LOW],
                       np.repeat(lower[:, None], N, 1), np.repeat((upper - lower)[:, None], N, 1)])
        problem = build_separable(nx, NZ, [(self._joint_models[g], np.nonzero(gears == g)[0])
                                           for g in range(self.G + 1)], Q, None, self._terminal, n_shared=nd)
        nc = problem.n_constraints
        lbg, ubg = np.full(nc * N, -np.inf), np.zeros(nc * N)
        grid = np.arange(N)[:, None] * nc
        lbg[(grid + np.arange(nc - 1)).ravel()] = lbg0
        ubg[(grid + np.arange(nc - 1)).ravel()] = ubg0
        ubg[np.nonzero(engaged <= 0)[0] * nc + nc - 1] = np.inf
        rows = {"speed": np.nonzero(engaged > 0)[0] * nc + nc - 1, "pressure": np.arange(N) * nc + nx + 3}
        return problem, (lbS, ubS, lbZ, ubZ), lbg, ubg, rows

    def _integer_data(self, engaged: np.ndarray) -> np.ndarray:
        """(9, N) data of the integer interval models: PM speed, dt, box ratio, moving, propshaft speed and
        acceleration, demand [kN m], idle fuel rate, clutch."""
        return np.vstack([self.w_pm, self.cycle.dt, self.ratio, self.moving, self.P[P_WPROP], self.P[P_APROP],
                          self.P[P_TREQ], self.P[P_FIDLE], engaged])

    # ------------------------------------------------------------------ bounds and solves
    def _solve(self, problem, lbS, ubS, lbZ, ubZ, S0, Z0, lbg, ubg, what: str, quiet: bool, max_iter: int,
               feasible_at_limit: bool, extra: dict | None = None) -> IpoptResult:
        """One IPOPT solve of a posed ``problem`` from (S0, Z0) clipped to the bounds
        (:func:`~hhv_nlp.ocp.ipopt.run_ipopt`'s rule for an iterate at the limit); ``extra``: further IPOPT
        options."""
        solver = self.solver_factory("envelope", problem.nlp, {**self.ipopt_settings(quiet, max_iter),
                                                               **(extra or {}), **problem.derivatives})
        lbx, ubx = self.join(lbS, lbZ), self.join(ubS, ubZ)
        return self._ipopt(solver, what, quiet, max_iter, feasible_at_limit, x0=np.clip(self.join(S0, Z0), lbx, ubx),
                           lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=self.soc_final)

    def relaxed_problem(self, eps: float | None = None):
        """(problem, bounds (lbS, ubS, lbZ, ubZ), lbg, ubg, first guess (S0, Z0)) of step 1; with ``eps`` the
        continuation's problem of step 2 (losses weighted by |x| / (|x| + eps), the clutch column fixed at 0)."""
        N, nx = self.cycle.n_intervals, self.nx
        rows_k, a, b, t_min = self._hull
        nS = nx * (N + 1)
        m = len(rows_k)
        A = sps.coo_matrix((np.concatenate([b, -np.ones(m)]),
                            (np.tile(np.arange(m), 2), np.concatenate([nS + NZ * rows_k + U_TPM,
                                                                       nS + NZ * rows_k + R_F]))),
                           shape=(m, nS + NZ * N))
        Q = np.vstack([self.w_pm, self.cycle.dt, self.ratio, self.moving])
        model = self._relaxed_model
        if eps is not None:
            Q, model = np.vstack([Q, np.full(N, eps)]), self._smoothed_model
        problem = build_separable(nx, NZ, [(model, np.arange(N))], Q, A, self._terminal)
        nc = problem.n_constraints
        lbg = np.concatenate([np.tile(np.r_[np.zeros(nx), np.full(nc - nx, -np.inf)], N), np.full(m, -np.inf)])
        ubg = np.concatenate([np.zeros(nc * N), -a])
        lbS, ubS = self.state_bounds()
        on = self.ratio > 0
        # where the PM cannot turn its rows (torque and clutch) hold constants: free them (_free_rows)
        _free_rows(lbg, ubg, nc, np.nonzero(~on)[0], [nx, nx + 1, nx + 3])
        lbZ, ubZ = np.zeros((NZ, N)), np.zeros((NZ, N))
        ubZ[U_XP] = ubZ[U_XM] = np.where(on, np.inf, 0.0)  # x+ + x- <= e <= 1 bounds them
        ubZ[R_E] = on if eps is None else 0.0
        lbZ[U_TPM] = np.where(on, np.maximum(t_min, -TORQUE_LIMIT), 0.0)
        ubZ[U_TPM] = np.where(on, TORQUE_LIMIT, 0.0)
        idle = self.P[P_FIDLE] * self.cycle.dt
        lbZ[R_F] = np.where(self.moving, -np.inf, idle)
        ubZ[R_F] = np.where(self.moving, np.inf, idle)
        S0 = np.ones((nx, N + 1))
        S0[0] = self.soc_initial
        if nx == 2:
            S0[1] = self.theta_initial
        Z0 = np.zeros((NZ, N))
        Z0[R_F] = idle
        return problem, (lbS, ubS, lbZ, ubZ), lbg, ubg, (S0, Z0)

    def integer_problem(self, gears: np.ndarray, engaged: np.ndarray, direction: np.ndarray | None = None):
        """(problem, bounds (lbS, ubS, lbZ, ubZ), lbg, ubg) with ``gears`` (0 stopped) and ``engaged`` fixed;
        ``direction`` (N,): the sign of each engaged interval's stroke (+1 motoring, -1 pumping, 0 or None:
        either); the bounds are :meth:`integer_bounds`'."""
        Q = self._integer_data(engaged * (self.ratio > 0))
        problem = build_separable(self.nx, NZ, [(self._integer_models[g], np.nonzero(gears == g)[0])
                                                for g in range(self.G + 1)], Q, None, self._terminal)
        return (problem, *self.integer_bounds(gears, engaged, direction))

    def integer_bounds(self, gears: np.ndarray, engaged: np.ndarray, direction: np.ndarray | None = None):
        """The bounds of :meth:`integer_problem` (same arguments), without posing it: (bounds (lbS, ubS, lbZ,
        ubZ), lbg, ubg)."""
        N, nx = self.cycle.n_intervals, self.nx
        engaged = engaged * (self.ratio > 0)
        nc = self._integer_models[0].n_constraints  # every gear's model has the same rows
        lbg = np.tile(np.r_[np.zeros(nx + 1), np.full(nc - nx - 1, -np.inf)], N)
        ubg = np.zeros(nc * N)
        lbS, ubS = self.state_bounds()
        # rows that hold constants for an interval (_free_rows): a stopped one's balance (every torque fixed at 0),
        # the engine limits of a stopped or neutral one; a declutched unit's two torque rows (its torque is fixed at
        # 0 below); a locked gear's converter-speed row
        _free_rows(lbg, ubg, nc, np.nonzero(~self.moving)[0], [nx])
        _free_rows(lbg, ubg, nc, np.nonzero(gears == 0)[0], [nx + 4, nx + 5])
        _free_rows(lbg, ubg, nc, np.nonzero(engaged == 0)[0], [nx + 1, nx + 2])
        converter = np.isin(gears, list(self.truck.driveline.converter_gears))
        _free_rows(lbg, ubg, nc, np.nonzero((gears > 0) & ~converter)[0], [nx + 5])
        lbZ, ubZ = np.zeros((NZ, N)), np.zeros((NZ, N))
        # x = x+ - x- is one swashplate angle: its losses are those of |x|. Both parts positive would evaluate them
        # at x+ + x- > |x|, losses the DP's unit (one signed stroke) cannot have, and IPOPT does use them (at the
        # SOC bound while pumping on the two-launch cycle). The stroke's direction is the rounding's, so only one
        # part is free
        d = np.zeros(N) if direction is None else np.sign(direction)
        ubZ[U_XP] = np.where((engaged > 0) & (d >= 0), 1.0, 0.0)
        ubZ[U_XM] = np.where((engaged > 0) & (d <= 0), 1.0, 0.0)
        # a declutched unit transmits nothing (its rows allowed T_pm <= 0: a second friction brake)
        lbZ[U_TPM], ubZ[U_TPM] = np.where(engaged > 0, -TORQUE_LIMIT, 0.0), np.where(engaged > 0, TORQUE_LIMIT, 0.0)
        ubZ[I_B] = np.where(self.moving, 100.0, 0.0)
        g = np.maximum(gears - 1, 0)
        # Tg_min puts the engine torque at zero, where the map's clamp has a kink; IPOPT relaxes bounds by about
        # 1e-8, so an iterate on the bound may sit on the flat side of the kink, where the derivatives no longer
        # describe the interior and the dual infeasibility stalls. TG_MARGIN keeps it on the smooth side.
        t_min = self.Tg_min[g, np.arange(N)]
        lbZ[I_TG] = np.where(gears > 0, np.where(t_min != 0.0, t_min + TG_MARGIN, 0.0), 0.0)
        ubZ[I_TG] = np.where(gears > 0, TORQUE_LIMIT, 0.0)
        return (lbS, ubS, lbZ, ubZ), lbg, ubg

    def _integer_guess(self, S: np.ndarray, strokes: np.ndarray, T_pm_nm: np.ndarray):
        """Controls of the integer problem for the given strokes and PM torques: the engine's path carries the rest
        of the demand, the brake what the PM gives beyond it."""
        Z = np.zeros((NZ, self.cycle.n_intervals))
        Z[U_XP], Z[U_XM] = np.maximum(strokes, 0.0), np.maximum(-strokes, 0.0)
        Z[U_TPM] = T_pm_nm / KNM
        share = self.T_req / KNM - Z[U_TPM]
        Z[I_TG] = np.where(self.moving, np.maximum(share, 0.0), 0.0)
        Z[I_B] = np.where(self.moving, Z[I_TG] - share, 0.0)
        return S, Z

    def _integer(self, gears, engaged, S0, Z0, what: str, quiet: bool, max_iter: int) -> dict:
        """Integer solve with ``gears`` and ``engaged`` fixed; returns a dict of the solution (or of the failure:
        ``ok`` False). An iterate at the iteration limit that meets every constraint to FEASIBLE_AT_LIMIT is a
        feasible integer solution, not yet optimal for its pattern: it counts (``ok``, noted)."""
        # the guess's strokes are the rounding's (or the search's) choice: their signs fix each stroke's direction
        problem, (lbS, ubS, lbZ, ubZ), lbg, ubg = self.integer_problem(gears, engaged, Z0[U_XP] - Z0[U_XM])
        result = self._solve(problem, lbS, ubS, lbZ, ubZ, S0, Z0, lbg, ubg, what, quiet, max_iter, True,
                             INTEGER_START)
        x = result.x
        S, Z = self.split(x)
        return {"ok": result.used, "status": result.status, "what": what, "cost": result.cost, "S": S, "Z": Z,
                "gears": gears.copy(), "engaged": (engaged * (self.ratio > 0)).astype(float),
                "lam": self._defect_multipliers(result, problem), "lam_g": np.asarray(result.sol["lam_g"]).ravel(),
                "fuel": np.asarray(problem.terms(x)).ravel(), "iterations": int(result.stats.get("iter_count", 0)),
                "x": x}

    # ------------------------------------------------------------------ the method
    def solve(self, quiet: bool = True, x0=None) -> BenchmarkSolution:
        """Steps 1-5 of the module docstring. Raises SolverFailure with IPOPT's status when the relaxed solve fails
        or every rounding's integer solve does; a fallback or a failed search move is recorded in ``notes``."""
        self.notes, self.failed_seconds = [], 0.0
        r = self.compile_report
        if r is None:
            pass
        elif r.interpreted:
            self.note(f"{r.interpreted} interval models evaluated by CasADi's virtual machine ({r.reason}): "
                      "the same results, about 2x the solve time", quiet)
        elif not quiet:
            print(f"  {self.label}: interval models compiled: {r.compiled} now, {r.cached} from the cache "
                  f"({self.compile_seconds:.1f} s)")
        t_build = time.perf_counter()
        problem, (lbS, ubS, lbZ, ubZ), lbg, ubg, (S0, Z0) = self.relaxed_problem()
        t_start = time.perf_counter()
        self.build_seconds += t_start - t_build
        # the solve time is the wall time from here: the IPOPT solves and the pricing, rounding and posing of
        # every integer problem between them
        relaxed = self._solve(problem, lbS, ubS, lbZ, ubZ, S0, Z0, lbg, ubg, "relaxed (fuel envelope, clutch relaxed)",
                              quiet, self.options.max_iter, False)
        if not relaxed.used:
            raise relaxed.failure("benchmark NLP (envelope, relaxed)")
        x, relaxed_cost = relaxed.x, relaxed.cost
        iterations = int(relaxed.stats.get("iter_count", 0))
        S, Z = self.split(x)
        relaxed_fuel = float(np.sum(Z[R_F]))
        # the points whose prices the rounding may use, best first: the last continuation step, then the relaxed
        # solution (a rounding whose integer solve fails falls back to the next)
        starts = [("relaxed solution", S, self._defect_multipliers(relaxed, problem), Z[U_XP] - Z[U_XM])]
        for eps in self.options.envelope_smoothing:
            step, n_it = self._continuation_step(eps, x, quiet)
            iterations += n_it
            if step is None:
                break
            x = step[1].x
            S_s, Z_s = self.split(x)
            starts[:-1] = [(f"continuation at eps = {eps:g}", S_s, self._defect_multipliers(step[1], step[0]),
                            Z_s[U_XP] - Z_s[U_XM])]
        for n, (start, S_r, lam_r, own) in enumerate(starts):
            H, strokes, gears_c, D = self.priced_alternatives(S_r, lam_r, own)
            H, strokes, gears_c, D = H[:, :-1], strokes[:, :-1], gears_c[:, :-1], D[:, :-1]  # the own stroke
            H = np.where(np.arange(H.shape[1])[None, :] == 0, np.where(self.needs_pm[:, None] > 0, np.inf, H), H)
            last = n == len(starts) - 1
            # each start is rounded with the option's budget; the relaxed solution, last, falls back from the
            # braking rounding to the cycle rounding
            budgets = (["braking", "cycle"] if last and self.options.envelope_rounding == "braking"
                       else [self.options.envelope_rounding])
            for budget in budgets:
                best = self._rounded(S_r, H, strokes, gears_c, D, budget, start, quiet)
                iterations += best["iterations"]
                if best["ok"]:
                    break
                then = ("the cycle rounding was solved instead" if budget != budgets[-1] else
                        "the rounding of the relaxed solution was solved instead" if not last else None)
                if then:
                    self.note(f"{best['what']}: IPOPT {best['status']}; {then}", quiet)
            if best["ok"]:
                break
        if not best["ok"]:
            raise SolverFailure("benchmark NLP (envelope, integer)", best["status"], best["iterations"])
        if self.options.clutch_search_passes > 0:
            best, n_it, _ = self._clutch_search(best, quiet)
            iterations += n_it
        return self._solution(best, relaxed_cost, relaxed_fuel, iterations, time.perf_counter() - t_start)

    def solve_from(self, gears: np.ndarray, engaged: np.ndarray, x: np.ndarray, quiet: bool = True,
                   passes: int | None = None) -> BenchmarkSolution:
        """Steps 4 and 5 from a known integer solution: the integer problem solved with ``gears`` and ``engaged``
        held, from ``x`` (an integer problem's decision vector, of this problem or of the same cycle at another
        design: the joint NLP's optimum, a neighbouring design's solution), then the clutch search from it
        (``passes``, default the options' ``clutch_search_passes``). Steps 1-3 (relaxed solve, continuation,
        rounding) are skipped, so the relaxed cost is NaN. The co-design evaluates its designs so
        (:mod:`hhv_nlp.ocp.codesign`). Raises SolverFailure with IPOPT's status when the integer solve fails."""
        self.notes, self.failed_seconds = [], 0.0
        t_start = time.perf_counter()
        S0, Z0 = self.split(np.asarray(x, float))
        best = self._integer(np.asarray(gears, int), np.asarray(engaged, float), S0, Z0,
                             "integer (gears and clutch held from a known solution)", quiet,
                             min(self.options.max_iter, INTEGER_MAX_ITER))
        if not best["ok"]:
            raise SolverFailure("benchmark NLP (envelope, integer from a known solution)", best["status"],
                                best["iterations"])
        iterations = best["iterations"]
        passes = self.options.clutch_search_passes if passes is None else passes
        if passes > 0:
            best, n_it, _ = self._clutch_search(best, quiet, passes)
            iterations += n_it
        return self._solution(best, np.nan, np.nan, iterations, time.perf_counter() - t_start)

    def _solution(self, best: dict, relaxed_cost: float, relaxed_fuel: float, iterations: int,
                  t_solve: float) -> BenchmarkSolution:
        S, Z = best["S"], best["Z"]
        return benchmark_solution(self, S, T_pm=Z[U_TPM] * KNM, x=Z[U_XP] - Z[U_XM], engaged=best["engaged"],
                                  gear=np.where(self.moving, best["gears"], 0), fuel_g=best["fuel"],
                                  total_cost=best["cost"], relaxed_cost=relaxed_cost, relaxed_fuel_g=relaxed_fuel,
                                  rounding_passes=1, iterations=iterations, solve_seconds=t_solve,
                                  status=best["status"], decision=best["x"], multipliers=best["lam_g"])

    def _defect_multipliers(self, result: IpoptResult, problem) -> np.ndarray:
        """(nx, N) multipliers of the defect rows of a solve of ``problem``."""
        N, nc = self.cycle.n_intervals, problem.n_constraints
        return np.asarray(result.sol["lam_g"]).ravel()[: nc * N].reshape(N, nc).T[: self.nx]

    def _continuation_step(self, eps: float, x: np.ndarray, quiet: bool):
        """Step 2 at ``eps`` from ``x`` (the relaxed problem's layout). Returns ((problem, result), iterations),
        or (None, iterations) when IPOPT fails (noted; the rounding then uses the last step solved). The step only
        prepares the rounding's prices: it stops after ``envelope_smoothing_max_iter`` iterations and its last
        iterate is used."""
        problem, (lbS, ubS, lbZ, ubZ), lbg, ubg, _ = self.relaxed_problem(eps)
        S0, Z0 = self.split(x)
        Z0 = Z0.copy()
        Z0[R_E] = 0.0
        # the concave loss weight gives the barrier problem negative curvature at thin strokes: the adaptive
        # barrier update converges in 40-110 iterations where the monotone one takes 300-800 (NYCC, the duty cycle)
        result = self._solve(problem, lbS, ubS, lbZ, ubZ, S0, Z0, lbg, ubg, f"clutch continuation at eps = {eps:g}",
                             quiet, min(self.options.envelope_smoothing_max_iter, self.options.max_iter), False,
                             {"ipopt.mu_strategy": "adaptive"})
        n_it = int(result.stats.get("iter_count", 0))
        if result.status in SUCCESS or result.status == "Maximum_Iterations_Exceeded":
            return (problem, result), n_it
        self.note(f"clutch continuation at eps = {eps:g}: IPOPT {result.status}; rounding from the "
                  + ("last step solved" if eps != self.options.envelope_smoothing[0] else "relaxed solution"), quiet)
        return None, n_it

    def _rounded(self, S, H, strokes, gears_c, D, budget: str, start: str, quiet: bool) -> dict:
        """Step 3 at the prices of ``start`` with the stored-energy budget held per ``budget`` (braking | cycle),
        then the integer solve."""
        N = self.cycle.n_intervals
        # the priced solution's SOC defects are zero: the choice should spend what it spends
        edges = braking_segments(self.T_req) if budget == "braking" else np.array([0, N])
        j, miss = segment_choice(H, D, edges)
        # an interval the engine alone cannot drive stays engaged even where the prices find no engaged
        # alternative feasible at the held states (its row all inf, where the choice falls on column 0): full
        # motoring stroke (the last grid column) in the gear with the most torque to spare, which the integer
        # solve then adjusts (storing more before it where the pressure falls short)
        stuck = (self.needs_pm > 0) & (j == 0)
        j = np.where(stuck, STROKE_CANDIDATES, j)
        rows = np.arange(N)
        gears, engaged = gears_c[rows, j], (j > 0).astype(float)
        T_pm = self._candidate_torques(S, strokes[rows, j], engaged)
        if stuck.any():
            c = self.cycle
            gears[stuck] = strongest_gear(self.truck, c.v_mean[stuck], c.accel[stuck],
                                          self.T_req[stuck] - T_pm[stuck])
        what = f"integer (gears and clutch fixed; rounding of the {start} per {budget})"
        if not quiet:
            print(f"  benchmark NLP (envelope): rounding at the prices of the {start}, SOC budget per {budget} "
                  f"({len(edges) - 1} segments): {int(engaged.sum())} intervals engaged, largest miss {miss:.4f}")
        return self._integer(gears, engaged, *self._integer_guess(S, strokes[rows, j], T_pm), what, quiet,
                             min(self.options.max_iter, INTEGER_MAX_ITER))

    def _candidate_torques(self, S: np.ndarray, strokes: np.ndarray, engaged: np.ndarray) -> np.ndarray:
        """PM propshaft torque [N m] of the chosen strokes at the held node states (the pricing's own value)."""
        N = self.cycle.n_intervals
        _, T_pm = self._candidate_function().map(N)(S[:, :-1], S[:, 1:], strokes[None, :], engaged[None, :],
                                                    self.w_pm[None, :], self.ratio[None, :], self.cycle.dt[None, :])
        return np.where(self.ratio > 0, np.asarray(T_pm).ravel(), 0.0)

    def _clutch_search(self, best: dict, quiet: bool, passes: int | None = None):
        """Step 4: the shared clutch search (:mod:`hhv_nlp.ocp.clutch_search`) with this method's pricing and
        integer re-solve, ``passes`` (default the options'). Returns (best, iterations, seconds)."""
        max_iter = self.options.clutch_search_max_iter or self.options.max_iter
        options = self.options if passes is None else replace(self.options, clutch_search_passes=passes)

        def price(b: dict) -> Priced:
            H, strokes, gears, D = self.priced_alternatives(b["S"], b["lam"], b["Z"][U_XP] - b["Z"][U_XM])
            return Priced(H, strokes, gears, D, b["engaged"], b["gears"])

        def resolve(b: dict, move: ClutchMove, priced: Priced) -> Resolved:
            # the guess: the flipped intervals at their priced strokes and PM torques, the others as they are
            top, j, S = move.flipped, move.columns, b["S"]
            chosen = np.where(move.engaged > 0, b["Z"][U_XP] - b["Z"][U_XM], 0.0)
            chosen[top] = priced.strokes[top, j[top]]
            T_pm = b["Z"][U_TPM] * KNM
            T_pm[top] = self._candidate_torques(S, chosen, move.engaged)[top]
            cand = self._integer(move.gears, move.engaged, *self._integer_guess(S, chosen, T_pm), move.what, quiet,
                                 max_iter)
            # the method's solve time is its wall time, so a re-solve's seconds are not summed
            return Resolved(cand if cand["ok"] else None, cand["iterations"], 0.0,
                            None if cand["ok"] else cand["status"])

        search = ClutchSearch(options, self.needs_pm, price, resolve, lambda b: b["cost"],
                              lambda text: self.note(text, quiet), self.report(quiet))
        return search.run(best)
