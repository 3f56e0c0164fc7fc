"""Optimal power management as a direct-collocation NLP for IPOPT (task ``benchmark``; paper §8, DESIGN §4.2).

The same optimal-control problem as the DP (``hhv_nlp/dp.py``), on the same model and time grid: the cycle
prescribes speed and grade, so per interval k the propshaft demand T_req,k is known, and the decisions are the PM
stroke, the clutch of the PM, the gear and the friction brake. States at the nodes: SOC (all fidelities) and the
gas temperature (``thermal``).

Decision variables of interval k (torques in kN m, so every variable is O(1)):

    x+, x- in [0, 1]      stroke parts (x = x+ - x-)
    e in [0, 1]           PM clutch; x+ + x- <= e. Engaged (e = 1) the unit pays its friction and leakage
                          (terms in e in eqs. 4-9), declutched (e = 0, x = 0) it has no loss: the DP's model
    T_pm                  PM torque at the propshaft; T_pm <= r eta T_sh and T_pm <= r T_sh / eta. The box's
                          direction-aware loss is min(r eta T, r T / eta), a concave function, so its hypograph is
                          convex and the NLP stays smooth; slack would only act as a brake, never optimal
    b >= 0                friction brake (propshaft torque absorbed)
    w_g in [0, 1], T_g >= 0   weight and engine-path propshaft torque of gear g (partial outer convexification);
                          sum_g w_g = 1 and sum_g w_g T_g + T_pm - b = T_req; the engine limits of gear g hold on
                          its own torque T_g, so they are plain constraints, not vanishing ones

Fuel of the interval: dt sum_g w_g mdot_g(T_g). Gears infeasible whatever the engine delivers (engine below idle in
a locked gear, above high idle, or over full load with its own inertia and accessories alone) are fixed at w_g = 0.

Integer decisions, in six steps:

1. relaxed: gears and clutch continuous. It is the per-interval convex hull of the integer problem (time sharing
   inside an interval), so its cost is a lower bound, reported as ``relaxed_cost_g`` (up to local optimality).
   If it fails from a start other than the rules' in a way a start can cause (RETRY_STATUSES), it is solved
   again from the baseline rules' simulation (``relaxed_retry: rules``, the default; noted);
2. clutch continuation: the losses weighted by |x| / (|x| + eps) instead of the clutch variable, eps = 0.3, 0.1,
   0.03, 0.01 (``clutch_smoothing``). The relaxation prices a clutch engaged a fraction of the interval at that
   fraction of its losses and spreads thin strokes over many intervals; the continuation turns the fixed cost of
   engagement on gradually, so the strokes concentrate where the PM pays for its losses. A step that ends at its
   iteration limit hands its last iterate on if that meets every constraint to FEASIBLE_AT_LIMIT (noted);
3. clutch rounded (engaged where |x| > the last eps, and wherever the engine alone cannot follow the cycle), gears
   still relaxed; then each interval's best gear at the solved PM torque, from the model (the DP's own rule).
   With ``rounding_gear_solve: false`` that solve is skipped and the gears are picked at the continuation's PM
   torque (none where the clutch was rounded open);
4. integer solves with gears and clutch fixed, repeated while the best gear at the new PM torque, or a clutch that
   can open (zero stroke), changes anything (``rounding_passes``);
5. clutch search (``clutch_search_passes``): the best integer solution's own multipliers price every interval's
   alternatives. With the nodes' states held, the part of the Lagrangian that depends on interval k's controls is
   H_k(u) = fuel_k(u) + lambda_k' defect_k(s_k, s_k+1, u) (lambda_k: multipliers of its defect constraints, the
   costate; -lambda_k is the cost-to-go's slope in g per unit state), evaluated for "declutched" and for engaged
   strokes on a grid of 81 plus its own stroke, each with the best gear at the resulting PM torque. Intervals
   whose best alternative flips the clutch save the difference in H, to first order in the SOC change the flip
   induces (the change of the interval's SOC defect, |dSOC_k|); the cost-to-go is curved, so a price is only
   trusted for small changes. A move (``clutch_search_moves: trust``, the default) therefore goes through the
   flips in order of saving per unit |dSOC_k| and takes each one that still fits in a trust radius on their
   summed |dSOC_k| (``clutch_search_trust``; a flip too large for what is left is passed over; if none fits, the
   first alone: :func:`trust_move`); with ``gain`` it takes the top ``clutch_search_fraction`` of the flips by
   saving alone (the first version of the search, which tends to try the large, badly priced flips first). Each
   flipped interval's gear is set to the alternative's and the integer problem re-solved. A better solution is
   kept and re-priced, and when it saved at least half its price the radius doubles (up to TRUST_GROWTH times
   the first); a worse one halves the radius (or the fraction), and a single flip that fails is not tried again
   (and leaves the radius as it was).
   Every move is checked by a re-solve, so the returned cost never rises. A re-solve stops after
   ``clutch_search_max_iter`` iterations (default ``max_iter``); its last iterate then counts only if it meets
   every constraint to FEASIBLE_AT_LIMIT (it is a feasible integer solution, noted), else the move fails. The
   best integer solution is returned.
6. window search (``window_search_passes``, off by default): the flips of step 5 move stored energy between an
   interval and the rest of the cycle one interval at a time, so they cannot rank the coordinated change of a
   launch (stroke hard in a few intervals, declutch the others: the NLP otherwise keeps thin strokes, a local
   optimum of the concave engine map). For windows of ``window_search_length`` intervals (overlapping by two
   thirds), every interval of the window re-picks among the same priced alternatives with one extra multiplier
   for the window, found by bisection so that the window's summed SOC defect stays what it is
   (:func:`window_reallocation`): the window's own SOC use is moved between its intervals and the states at its
   ends stay near where they were, where the prices hold. The window with the largest priced saving is re-solved
   (its gears, clutch and, in the guess, strokes set to the choice; if that re-solve fails, once more from the
   guess without the strokes); a cheaper result is kept and re-priced, a window that does not pay is not tried
   again. As in step 5 every move is checked by a re-solve. With ``window_search_margin`` m the re-solve frees
   only the window and m intervals either side and holds the rest of the cycle at the best solution: those
   intervals are solved as their own NLP on the sub-cycle, between the best solution's states at its ends
   (:meth:`BenchmarkNLP._solve_locally`). It is the whole problem restricted exactly, so a cheaper local result
   is a cheaper whole-cycle result, and its iterations cost what the window's size does, not the cycle's.
   A local re-solve cannot move the states at its run's ends; with ``window_search_polish`` n, once no untried
   window is priced as paying, the whole cycle is re-solved with the best solution's integers (up to n times,
   each a pass), and one that pays re-prices and opens every window again.

``method: envelope`` solves the same problem another way, in seconds to minutes (:mod:`hhv_nlp.ocp.envelope`: the
relaxation on each interval's engine-path fuel envelope, rounding at its prices per braking event, integer solves
with 5 controls per interval, and the clutch search of step 5); it shares this module's data and interval model.

With ``search_from`` (a results folder, e.g. an earlier NLP result on the same cycle) steps 1-4 are skipped: the
integer problem is solved with that result's gears and clutch fixed, from its trajectory, and step 5 goes on
from there (then step 6; the relaxed figures are then nan, null in the results).

Dynamics through :func:`hhv_nlp.ocp.transcription.interval_defect` (control held over the interval):
trapezoidal, which is the DP's step rule (flows at both nodes, PM torque at the mean pressure difference), or
Hermite-Simpson. Cost: fuel + alpha (SOC_N - SOC_f)^2, or a hard final window, as in the DP.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from hhv_nlp import interrupts
from hhv_nlp.cycles import Cycle
from hhv_nlp.models import accumulator as acc
from hhv_nlp.models import gas
from hhv_nlp.models import pump_motor as pm
from hhv_nlp.models.design import DESIGN_NAMES, Design, truck_with_design
from hhv_nlp.models.driveline import transmit
from hhv_nlp.models.engine_path import best_gear, engine_points_all_gears, gear_feasibility
from hhv_nlp.models.powertrain import Truck
from hhv_nlp.ocp.ipopt import SUCCESS, SolverFailure, ipopt_options, output
from hhv_nlp.ocp.pm_options import (
    RELAXED_RETRIES,
    SEARCH_MOVES,
    SOLVE_METHODS,
    BenchmarkOptions,
    read_warm_start,
)
from hhv_nlp.ocp.transcription import METHODS, interval_defect

KNM = 1e3  # torque scale of the decision variables [N m]
FEASIBLE_AT_LIMIT = 1e-6  # constraint violation up to which a continuation step's last iterate is used
I_XP, I_XM, I_E, I_TPM, I_B = range(5)
WINDOW_BUDGET_MISS = 0.01  # a window move whose choice misses the window's SOC use by more [-] is not tried
# statuses of a relaxed solve that a different start can cure (not Infeasible_Problem_Detected: the problem's own)
RETRY_STATUSES = ("Restoration_Failed", "Maximum_Iterations_Exceeded", "Error_In_Step_Computation",
                  "Invalid_Number_Detected", "Search_Direction_Becomes_Too_Small")
TRUST_GROWTH = 4.0  # the clutch search's trust radius grows up to this multiple of clutch_search_trust
LOCAL_PROBLEMS = 8  # window re-solves with a margin: this many sub-cycle NLPs are kept for reuse
P_DT, P_TREQ, P_WPROP, P_APROP, P_RATIO, P_WPM, P_MOVING, P_FIDLE, P_BOX_HIGH, P_BOX_LOW = range(10)
NP = 10  # interval data rows before the gears' allowed flags


@dataclass
class BenchmarkSolution:
    soc: np.ndarray  # (N+1,) SOC at the nodes
    v: np.ndarray  # (N+1,) gas specific volume
    T_gas: np.ndarray  # (N+1,) gas temperature
    T_pm: np.ndarray  # (N,) PM propshaft torque [N m]
    x: np.ndarray  # (N,) signed stroke
    engaged: np.ndarray  # (N,) clutch (0/1)
    gear: np.ndarray  # (N,) gear (0 stopped)
    fuel_g: np.ndarray  # (N,) fuel per interval
    total_cost: float  # fuel + terminal cost of the integer solution [g]
    relaxed_cost: float  # the same for the relaxed problem [g]
    relaxed_fuel_g: float
    rounding_passes: int
    iterations: int
    build_seconds: float
    solve_seconds: float  # every IPOPT solve of the heuristic, the failed ones included
    status: str
    notes: tuple[str, ...] = ()


def trust_move(dsoc: np.ndarray, radius: float) -> np.ndarray:
    """Positions of the flips one trust move takes, from flips already in order of preference.

    Parameters
    ----------
    dsoc : (n,) array
        |SOC change| each flip induces [-], in order of preference (saving per unit SOC change, best first).
    radius : float
        Trust radius: the largest summed |SOC change| of a move [-].

    Returns
    -------
    Positions (into ``dsoc``) of the flips taken: each flip in turn that still fits in what is left of the radius
    (a flip that does not fit is passed over, not an end: a large flip early in the order must not hold back
    the small ones after it), or the first flip alone when none fits.
    """
    taken, left = [], radius
    for i, d in enumerate(dsoc):
        if d <= left:
            taken.append(i)
            left -= d
    return np.asarray(taken if taken else [0], dtype=int)


def budget_choice(H: np.ndarray, D: np.ndarray, budget: float) -> tuple[np.ndarray, float]:
    """Per row the column minimising H + mu D, one multiplier mu for all rows found by bisection so that the
    summed D of the choice meets ``budget``: the Lagrangian relaxation of "sum of D fixed".

    The summed D of the choice does not increase with mu, so the bisection brackets the budget; the choice is
    discrete, so it is met only up to the miss returned. Returns (columns (n,), miss = summed D - budget). inf in
    H marks an impossible column (inf + mu D stays inf).
    """
    rows = np.arange(H.shape[0])

    def pick(mu: float):
        with np.errstate(invalid="ignore"):  # inf + mu D stays inf; nan cannot arise with finite D
            j = np.argmin(H + mu * D, axis=1)
        return j, float(D[rows, j].sum()) - budget

    lo, hi = -1.0, 1.0
    j_lo, m_lo = pick(lo)
    j_hi, m_hi = pick(hi)
    while m_lo < 0.0 and lo > -1e7:  # widen until the bracket holds the budget (summed D falls with mu)
        lo *= 10.0
        j_lo, m_lo = pick(lo)
    while m_hi > 0.0 and hi < 1e7:
        hi *= 10.0
        j_hi, m_hi = pick(hi)
    candidates = [(j_lo, m_lo), (j_hi, m_hi)]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        j, m = pick(mid)
        candidates.append((j, m))
        if m > 0.0:
            lo = mid
        else:
            hi = mid
    return min(candidates, key=lambda c: abs(c[1]))


def window_reallocation(H: np.ndarray, D: np.ndarray, now: np.ndarray, keep_engaged: np.ndarray):
    """One window's decisions re-chosen at the costate prices with the window's summed SOC defect held.

    Each interval k of the window picks the column minimising H_k + mu D_k, with one extra multiplier mu for the
    whole window found by bisection so that the summed SOC defect of the choice stays that of the current
    decisions: the stored energy the window uses is moved between its intervals, not taken from the rest of the
    cycle, so the prices (first order in the state change) are asked about a change that leaves the window's end
    states where they were. The summed defect of the choice does not increase with mu (the usual argument of a
    Lagrangian relaxation), so the bisection brackets the budget; the choice is discrete, so the budget is met only
    up to the ``miss`` returned.

    Parameters
    ----------
    H : (n, n_c) array
        Priced alternatives of the window's intervals [g] (:meth:`BenchmarkNLP.clutch_prices`; column 0 the
        declutched unit, inf where impossible).
    D : (n, n_c) array
        SOC defect of each alternative with the nodes held [-].
    now : (n,) int array
        Column of each interval's current decision.
    keep_engaged : (n,) bool array
        Intervals that may not declutch (the engine alone cannot follow the cycle there).

    Returns
    -------
    (choice (n,) columns, saving [g] = sum H(now) - sum H(choice), miss [-] = summed defect of the choice minus
    that of ``now``). With no better choice the current decisions are returned (saving 0, miss 0).
    """
    n = len(now)
    rows = np.arange(n)
    H = np.where(np.arange(H.shape[1])[None, :] == 0, np.where(keep_engaged[:, None], np.inf, H), H)
    h_now = float(H[rows, now].sum())
    j, m = budget_choice(H, D, float(D[rows, now].sum()))
    saving = h_now - float(H[rows, j].sum())
    if not np.isfinite(saving) or saving <= 0.0:
        return now.copy(), 0.0, 0.0
    return j, saving, m


class BenchmarkNLP:
    """The transcribed problem for one truck, cycle and fidelity; solve with :meth:`solve`."""

    def __init__(self, truck: Truck, cycle: Cycle, fidelity: str = "adiabatic", soc_initial: float = 0.5,
                 soc_final: float | None = None, options: BenchmarkOptions = BenchmarkOptions(),
                 gas_temperature_initial_k: float | None = None, final_state: np.ndarray | None = None):
        if options.method not in SOLVE_METHODS:
            raise ValueError(f"unknown method {options.method!r}; expected one of {SOLVE_METHODS}")
        if options.clutch_search_moves not in SEARCH_MOVES:
            raise ValueError(f"unknown clutch_search_moves {options.clutch_search_moves!r}; expected one of "
                             f"{SEARCH_MOVES}")
        if options.relaxed_retry not in RELAXED_RETRIES:
            raise ValueError(f"unknown relaxed_retry {options.relaxed_retry!r}; expected one of {RELAXED_RETRIES}")
        if options.transcription not in METHODS:
            raise ValueError(f"unknown transcription {options.transcription!r}; expected one of {METHODS}")
        if fidelity not in acc.FIDELITIES:
            raise ValueError(f"unknown accumulator fidelity {fidelity!r}; expected one of {acc.FIDELITIES}")
        t0 = time.perf_counter()
        self.truck, self.cycle, self.fidelity, self.options = truck, cycle, fidelity, options
        self.soc_initial = soc_initial
        self.soc_final = soc_initial if soc_final is None else soc_final
        T_amb = truck.thermal.ambient_temperature_k
        self.theta_initial = 1.0 if gas_temperature_initial_k is None else gas_temperature_initial_k / T_amb
        # the node state at the end fixed instead of the terminal condition: a window's NLP between the states of
        # the rest of the cycle (_local_problem); (SOC, T / T_amb) for thermal
        self.final_state = None if final_state is None else np.asarray(final_state, float).copy()
        self._locals: dict[tuple[int, int], BenchmarkNLP] = {}  # sub-cycle NLPs, most recently used last
        self.G = truck.driveline.n_gears
        self.notes: list[str] = []  # steps of the heuristic that did not succeed (reported in the results)
        self.failed_seconds = 0.0  # time of the solves that failed (the heuristic goes on without them)
        self.nz = 5 + 2 * self.G
        self.nx = 2 if fidelity == "thermal" else 1
        self._parameters()
        self._build()
        self.build_seconds = time.perf_counter() - t0

    # ------------------------------------------------------------------ data per interval
    def _parameters(self) -> None:
        truck, cycle = self.truck, self.cycle
        dl, eng = truck.driveline, truck.engine
        N = cycle.n_intervals
        T_req = dl.propshaft_torque_demand(truck.wheel_force(cycle))
        w_prop = dl.propshaft_speed(cycle.v_mean)
        ratio, box, w_pm = pm.box_selection(truck.pm, truck.pm_displacement_m3, w_prop, truck.pm_gear_ratio)
        moving = cycle.v_mean > 1e-3
        # gears excluded whatever the engine delivers: infeasible at zero engine-path torque (speed limits; in the
        # governor range the engine's own inertia and accessories alone can exceed the full-load torque)
        w_e, T_e, T_max, w_in = engine_points_all_gears(truck, cycle.v_mean, cycle.accel, np.zeros(N))
        gears = np.arange(1, self.G + 1)[:, None]
        locked = ~np.isin(gears, dl.converter_gears)
        allowed = gear_feasibility(truck, w_e, T_e, T_max, w_in) & moving[None, :]
        # In a locked gear the engine torque is affine in the gear's torque, T_e = T_g / (i eta) + c, and c < 0
        # while the engine's own inertia decelerates. Below T_e = 0 the fuel is that at zero torque (the map is
        # clamped there, a kink); a lower bound T_g >= -c i eta with the brake taking the surplus gives the same
        # fuel and keeps the NLP smooth.
        i_eta = (np.asarray(dl.gear_ratios) * np.asarray(dl.gear_efficiencies))[:, None]
        self.Tg_min = np.where(locked & allowed, np.maximum(-T_e, 0.0) * i_eta, 0.0) / KNM
        idle_fuel = eng.fuel_rate(eng.idle_speed_rad_s, truck.accessory_power_w / eng.idle_speed_rad_s,
                                  truck.engine_scale)
        P = np.zeros((NP + self.G, N))
        P[P_DT] = cycle.dt
        P[P_TREQ] = np.where(moving, T_req, 0.0) / KNM
        P[P_WPROP] = w_prop
        P[P_APROP] = dl.propshaft_speed(cycle.accel)
        P[P_RATIO] = np.where(moving, ratio, 0.0)
        P[P_WPM] = w_pm
        P[P_MOVING] = moving
        P[P_FIDLE] = idle_fuel
        # the box stage engaged (data of the design the problem is built at; read by the design model only)
        P[P_BOX_HIGH], P[P_BOX_LOW] = box == 2, box == 1
        P[NP:] = allowed
        self.P, self.T_req, self.ratio, self.w_pm = P, T_req, P[P_RATIO], w_pm
        self.moving, self.allowed = moving, allowed
        # intervals where the engine alone cannot follow the cycle in any gear: the PM must be engaged
        w_e, T_e, T_max, w_in = engine_points_all_gears(truck, cycle.v_mean, cycle.accel, T_req)
        self.needs_pm = (moving & ~gear_feasibility(truck, w_e, T_e, T_max, w_in).any(axis=0)).astype(float)
        if not np.all(allowed.any(axis=0) | ~moving):
            k = int(np.nonzero(~allowed.any(axis=0) & moving)[0][0])
            raise SolverFailure(f"benchmark NLP (interval at t = {cycle.time_s[k]:g} s, no gear within the "
                                "engine's speed range)", "cycle_not_followable")

    # ------------------------------------------------------------------ model of one interval
    def _gas_temperature(self, v, theta, truck: Truck | None = None):
        """Gas temperature [K] at specific volume ``v`` for the fidelity (``theta``: the thermal state T / T_amb);
        symbolic or numeric."""
        truck = self.truck if truck is None else truck
        if self.fidelity == "isothermal":
            return truck.thermal.ambient_temperature_k + 0.0 * v
        if self.fidelity == "adiabatic":
            return acc.isentrope_table(truck.accumulator, truck.thermal)(v)
        return theta * truck.thermal.ambient_temperature_k

    def _node(self, s, truck: Truck | None = None):
        """(gas specific volume, temperature, pressure difference, gas pressure) at node state ``s``; ``truck``:
        this problem's, or the same with a symbolic design (:meth:`design_model`)."""
        truck = self.truck if truck is None else truck
        v = acc.specific_volume_from_soc(truck.accumulator, s[0])
        T = self._gas_temperature(v, s[1] if self.nx == 2 else None, truck)
        return v, T, truck.pressure_difference(v, T), gas.pressure(T, v)

    def _rhs(self, s, xp, xm, e, w_pm, truck: Truck | None = None):
        """(d state/dt, pressure difference) with the stroke held."""
        truck = self.truck if truck is None else truck
        ad = truck.accumulator
        v, T, dp, _ = self._node(s, truck)
        q = pm.flow_out(truck.pm, truck.pm_displacement_m3, xp, xm, w_pm, dp, e)
        dsoc = -q / ad.fluid_volume_m3
        if self.fidelity != "thermal":
            return dsoc, dp
        _, dT = acc.rhs(ad, truck.thermal, v, T, q)
        return ca.vertcat(dsoc, dT / truck.thermal.ambient_temperature_k), dp

    def _interval_dynamics(self, s0, s1, xp, xm, e, w_pm, dt, truck: Truck | None = None):
        """(defect of the transcription, PM shaft torque at the interval's mean pressure difference) for the stroke
        parts and clutch held between node states ``s0`` and ``s1``; symbolic."""
        truck = self.truck if truck is None else truck
        defect, dp_mean = interval_defect(lambda s: self._rhs(s, xp, xm, e, w_pm, truck), s0, s1, dt,
                                          self.options.transcription)
        return defect, pm.shaft_torque(truck.pm, truck.pm_displacement_m3, xp, xm, w_pm, dp_mean, e)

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
        w, Tg = z[5:5 + G], z[5 + G:]
        dt, w_pm, ratio, moving, fuel_idle = p[P_DT], p[P_WPM], p[P_RATIO], p[P_MOVING], p[P_FIDLE]
        if d is not None:
            box = p[P_BOX_HIGH] * truck.pm_gear_ratio + p[P_BOX_LOW]
            w_pm, ratio = box * p[P_WPROP], moving * box
            fuel_idle = eng.fuel_rate(eng.idle_speed_rad_s, truck.accessory_power_w / eng.idle_speed_rad_s,
                                      truck.engine_scale)
        defect, T_sh = self._interval_dynamics(s0, s1, xp, xm, e, w_pm, dt, truck)
        eta = truck.pm.box_efficiency
        fuel_rate, limits = 0.0, []
        for g in range(1, G + 1):
            if g not in gears:
                limits.extend([ca.SX(0.0)] * (2 if g in dl.converter_gears else 1))
                continue
            w_e, T_e = dl.engine_point_in_gear(p[P_WPROP], p[P_APROP], Tg[g - 1] * KNM, g,
                                               eng.idle_speed_rad_s, truck.accessory_power_w)
            fuel_rate = fuel_rate + w[g - 1] * eng.fuel_rate(w_e, T_e, truck.engine_scale)
            limits.append((T_e - eng.max_torque(w_e, truck.engine_scale)) / KNM)
            if g in dl.converter_gears:
                limits.append((w_e - eng.high_idle_speed_rad_s) / 100.0)
        fuel = moving * dt * fuel_rate + (1 - moving) * dt * fuel_idle
        eq = ca.vertcat(defect, moving * (ca.dot(w, Tg) + Tpm - b - p[P_TREQ]), ca.sum1(w) - moving)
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
        N = self.cycle.n_intervals
        self._X, eps, smooth, fuel, J, g = self._assemble()
        integer_mode = ca.substitute(fuel, ca.vertcat(eps, smooth), ca.DM([1.0, 0.0]))
        self.fuel_fun = ca.Function("fuel", [self._X], [integer_mode])
        self.cost_fun = ca.Function("cost", [self._X], [ca.substitute(J, ca.vertcat(eps, smooth), ca.DM([1.0, 0.0]))])
        self._nlp = {"x": self._X, "p": ca.vertcat(eps, smooth), "f": J, "g": g}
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
        the constraints of :meth:`residuals`. The adiabatic fidelity's isentrope is tabulated for one design, so
        the design model needs the isothermal or thermal fidelity."""
        if self.fidelity == "adiabatic":
            raise ValueError("the design model needs the isothermal or thermal accumulator (the adiabatic "
                             "fidelity's isentrope is tabulated for the problem's own design)")
        d = ca.SX.sym("design", len(DESIGN_NAMES))
        X, eps, smooth, _, J, g = self._assemble(d)
        mode = ca.vertcat(eps, smooth)
        J, g = (ca.substitute(e, mode, ca.DM([1.0, 0.0])) for e in (J, g))
        return ca.Function("design_model", [X, d], [J, g], ["x", "design"], ["f", "g"])

    def residuals(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(equality residuals (n_eq, N), inequality values (n_ineq, N), <= 0 when met) at ``x``, clutch as
        decided by its variable (the integer model); row 0 of the equalities is the SOC defect."""
        if not hasattr(self, "_g_fun"):
            self._g_fun = ca.Function("g", [self._X, self._nlp["p"]], [self._nlp["g"]])
        N = self.cycle.n_intervals
        g = np.asarray(self._g_fun(x, [1.0, 0.0])).ravel()
        return (g[: self.n_eq * N].reshape(N, self.n_eq).T, g[self.n_eq * N:].reshape(N, self.n_ineq).T)

    # ------------------------------------------------------------------ bounds, guesses, unpacking
    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(node states (nx, N + 1), interval controls (nz, N)) of a decision vector of this problem."""
        N, nx = self.cycle.n_intervals, self.nx
        S = x[: nx * (N + 1)].reshape((N + 1, nx)).T
        Z = x[nx * (N + 1):].reshape((N, self.nz)).T
        return S, Z

    def join(self, S: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """The decision vector of node states ``S`` and interval controls ``Z`` (the inverse of :meth:`split`)."""
        return np.concatenate([S.T.ravel(), Z.T.ravel()])

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lbS, ubS), each (nx, N+1): SOC in [0, 1] (and T / T_amb in [0.6, 1.6]), the initial state fixed, and
        the final one by ``final_state`` or the terminal window."""
        N, nx = self.cycle.n_intervals, self.nx
        lbS, ubS = np.zeros((nx, N + 1)), np.ones((nx, N + 1))
        lbS[0, 0] = ubS[0, 0] = self.soc_initial
        if nx == 2:
            lbS[1], ubS[1] = 0.6, 1.6  # gas temperature / ambient
            lbS[1, 0] = ubS[1, 0] = self.theta_initial  # ambient unless given
        if self.final_state is not None:
            lbS[:, N] = ubS[:, N] = self.final_state
        elif self.options.terminal == "window":
            lbS[0, N] = max(self.soc_final - self.options.window, 0.0)
            ubS[0, N] = min(self.soc_final + self.options.window, 1.0)
        return lbS, ubS

    def bounds(self, gears: np.ndarray | None = None, engaged: np.ndarray | None = None):
        """(lbx, ubx); with ``gears`` and ``engaged`` given, the integer decisions are fixed."""
        N, G = self.cycle.n_intervals, self.G
        lbS, ubS = self.state_bounds()
        lbZ, ubZ = np.zeros((self.nz, N)), np.zeros((self.nz, N))
        pm_on = self.ratio > 0
        # Upper bounds implied by other constraints are left out (x+ + x- <= e <= 1 and sum w = 1, w >= 0): an
        # active bound that duplicates an active constraint violates LICQ and stalls IPOPT's dual convergence.
        ubZ[I_XP] = ubZ[I_XM] = np.where(pm_on, np.inf, 0.0)
        ubZ[I_E] = pm_on
        lbZ[I_TPM], ubZ[I_TPM] = np.where(pm_on, -20.0, 0.0), np.where(pm_on, 20.0, 0.0)
        ubZ[I_B] = np.where(self.moving, 100.0, 0.0)
        ubZ[5:5 + G] = np.where(self.allowed, np.inf, 0.0)
        single = self.allowed.sum(axis=0) == 1
        lbZ[5:5 + G] = self.allowed * single  # the only gear the speed allows: fixed at 1
        ubZ[5 + G:] = self.allowed * 20.0
        lbZ[5 + G:] = self.Tg_min
        if gears is not None:
            onehot = (np.arange(1, G + 1)[:, None] == gears[None, :]) & self.moving[None, :]
            # each interval's model evaluates the engine only in the gears its speed allows: a fixed gear outside
            # them would run without fuel or limits
            outside = self.moving & ~np.any(onehot & self.allowed, axis=0)
            if np.any(outside):
                k = int(np.nonzero(outside)[0][0])
                raise ValueError(f"gear {int(gears[k])} fixed at interval {k} (t = {self.cycle.time_s[k]:g} s), "
                                 f"where the speed allows gears {(np.nonzero(self.allowed[:, k])[0] + 1).tolist()}")
            lbZ[5:5 + G] = ubZ[5:5 + G] = onehot
            ubZ[5 + G:] = onehot * 20.0
            lbZ[5 + G:] = self.Tg_min * onehot
        if engaged is not None:
            lbZ[I_E] = ubZ[I_E] = engaged * pm_on
            ubZ[I_XP] = ubZ[I_XM] = np.where(engaged * pm_on > 0, np.inf, 0.0)
        return self.join(lbS, lbZ), self.join(ubS, ubZ)

    def initial_guess(self) -> np.ndarray:
        """PM idle, SOC constant, gears weighted equally among those allowed, the engine carrying the demand."""
        N, nx, G = self.cycle.n_intervals, self.nx, self.G
        S = np.ones((nx, N + 1))
        S[0] = self.soc_initial
        if nx == 2:
            S[1] = self.theta_initial
        Z = np.zeros((self.nz, N))
        n_allowed = np.maximum(self.allowed.sum(axis=0), 1)
        Z[5:5 + G] = self.allowed / n_allowed
        Z[5 + G:] = np.maximum(self.allowed * np.maximum(self.T_req, 0.0) / KNM, self.Tg_min)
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
        truck, G = self.truck, self.G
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
        onehot = ((np.arange(1, G + 1)[:, None] == gears[None, :]) & self.allowed).astype(float)
        onehot[:, onehot.sum(axis=0) == 0] = (self.allowed / np.maximum(self.allowed.sum(axis=0), 1))[
            :, onehot.sum(axis=0) == 0]
        Z[5:5 + G] = onehot
        Z[5 + G:] = np.maximum(self.allowed * share / KNM, self.Tg_min)
        return self.join(S, Z)

    # ------------------------------------------------------------------ solving
    def ipopt_settings(self, quiet: bool, max_iter: int) -> dict:
        """IPOPT's options for a solve of at most ``max_iter`` iterations: the tolerance and, when
        ``acceptable_tol`` is set, the acceptable stop (options docstring)."""
        o = self.options
        extra = {} if o.acceptable_tol is None else {
            "acceptable_tol": o.acceptable_tol, "acceptable_obj_change_tol": o.acceptable_obj_change_tol,
            "acceptable_constr_viol_tol": 1e-6, "acceptable_iter": 15}
        return ipopt_options(quiet, max_iter, o.tol, extra)

    def _solver(self, max_iter: int):
        """The IPOPT instance stopping after ``max_iter`` iterations (built on first use, then kept)."""
        if max_iter not in self._ipopts:
            self._ipopts[max_iter] = ca.nlpsol("benchmark", "ipopt", self._nlp, self.ipopt_settings(False, max_iter))
        return self._ipopts[max_iter]

    def _run(self, x0, lbx, ubx, what: str, quiet: bool, eps: float | None = None, max_iter: int | None = None,
             feasible_at_limit: bool = False):
        """One IPOPT solve from ``x0``; ``eps`` switches the clutch smoothing on. With ``feasible_at_limit`` an
        iterate that meets every constraint to FEASIBLE_AT_LIMIT when the iteration limit ``max_iter`` (at most
        the option's) is reached is returned, recorded in ``notes``: for the continuation steps, which only prepare
        the rounding, and the search's re-solves, where such an iterate is a feasible integer solution."""
        limit = min(max_iter or self.options.max_iter, self.options.max_iter)
        solver = self._solver(limit)
        if not quiet:
            print(f"  benchmark NLP: {what}")
        args = dict(x0=x0, lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg, p=[1.0, 0.0] if eps is None else [eps, 1.0])
        t0 = time.perf_counter()
        with output(quiet):
            sol = solver(**args)
        interrupts.check()  # CasADi reports a Ctrl-C inside IPOPT as a failed solve
        stats = dict(solver.stats())
        status = stats.get("return_status", "unknown")
        if status not in SUCCESS:
            viol = self._violation(sol, lbx, ubx)
            if not (feasible_at_limit and status == "Maximum_Iterations_Exceeded" and viol <= FEASIBLE_AT_LIMIT):
                self.failed_seconds += time.perf_counter() - t0  # counted in the solve time all the same
                raise SolverFailure(f"benchmark NLP ({what})", status, stats.get("iter_count"))
            self._note(f"{what}: IPOPT {status}; its last iterate (constraint violation {viol:.1e}) was used", quiet)
        if not quiet:
            print(f"  benchmark NLP: {what}: cost {float(sol['f']):.3f} g, {stats.get('iter_count')} iterations, "
                  f"{time.perf_counter() - t0:.1f} s")
        return sol, stats, time.perf_counter() - t0

    def _note(self, text: str, quiet: bool, printed_suffix: str = "") -> None:
        """Record a heuristic step that did not succeed (``notes``, reported in the results) and print it."""
        self.notes.append(text)
        if not quiet:
            print(f"  benchmark NLP: {text}{printed_suffix}")

    def _violation(self, sol, lbx, ubx, lbg=None, ubg=None) -> float:
        """Largest violation of a constraint or bound at a solver's returned point (constraint bounds ``lbg``,
        ``ubg``: this NLP's unless given)."""
        lbg = self.lbg if lbg is None else lbg
        ubg = self.ubg if ubg is None else ubg
        g, x = np.asarray(sol["g"]).ravel(), np.asarray(sol["x"]).ravel()
        return float(max(np.max(np.maximum(lbg - g, 0.0), initial=0.0),
                         np.max(np.maximum(g - ubg, 0.0), initial=0.0),
                         np.max(np.maximum(lbx - x, 0.0), initial=0.0), np.max(np.maximum(x - ubx, 0.0), initial=0.0)))

    def best_gears(self, T_pm: np.ndarray, brake: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        """Best gear per interval for the engine's share T_req - T_pm + b, from the model (the DP's rule); where no
        gear can deliver that share (a PM torque short of what the engine needs beside it), the gear ``fallback``
        (e.g. the solution's own, :meth:`solution_gears`), which must be allowed."""
        rate, gear = best_gear(self.truck, self.cycle.v_mean, self.cycle.accel, self.T_req - T_pm + brake)
        # best_gear answers gear 1 where no gear can deliver; gear 1 may not be allowed at that speed, and a gear
        # the interval's model does not evaluate would run without fuel or limits in the integer solve
        return np.where(self.moving, np.where(np.isfinite(rate), gear, fallback), 0)

    def solve(self, quiet: bool = True, x0: np.ndarray | None = None) -> BenchmarkSolution:
        """Relaxed solve, clutch continuation, rounding and integer re-solves (module docstring).

        Raises SolverFailure with IPOPT's status when the relaxed solve or the first integer solve fails (no
        number is returned then); a failed continuation step or later pass is recorded in ``notes`` instead."""
        self.notes = []
        self.failed_seconds = 0.0
        if self.options.search_from != "none":
            return self._search_from(read_warm_start(self.options.search_from, self.cycle.n_intervals, self.nx == 2),
                                     quiet)
        lbx, ubx = self.bounds()
        sol, stats, t_solve = self._relaxed(x0, lbx, ubx, quiet)
        iterations = int(stats.get("iter_count", 0))
        x = np.asarray(sol["x"]).ravel()
        relaxed_cost = float(sol["f"])
        relaxed_fuel = float(np.sum(np.asarray(self.fuel_fun(x))))
        passes = 0
        status = stats.get("return_status", "unknown")
        if not self.options.relaxed_only:
            lbs, _ = self.bounds()
            S, Z = self.split(lbs)
            Z[I_E] = self.ratio > 0  # e is not used while smoothing; fixed so x+ + x- <= 1
            lbs = self.join(S, Z)
            threshold = 1e-3  # the relaxed solution's own strokes if no continuation step succeeds
            for eps in self.options.clutch_smoothing:
                try:
                    sol, stats, t = self._run(x, lbs, ubx, f"clutch smoothed over eps = {eps:g}", quiet, eps,
                                              min(self.options.max_iter, self.options.continuation_max_iter),
                                              feasible_at_limit=True)
                except SolverFailure as err:
                    # a continuation step only improves the rounding: keep the last solved step and go on
                    self._note(f"clutch continuation stopped at eps = {eps:g}: IPOPT {err.status}", quiet,
                               "; rounding from the last solved step")
                    break
                t_solve += t
                iterations += int(stats.get("iter_count", 0))
                x = np.asarray(sol["x"]).ravel()
                threshold = eps
            best, passes, n_iter, t = self._round(x, threshold, quiet)
            best, n_iter2, t2 = self._search(best, quiet)
            t_solve += t + t2
            iterations += n_iter + n_iter2
            x, sol, stats = best
            status = stats.get("return_status", "unknown")
        return self._solution(x, sol, relaxed_cost, relaxed_fuel, passes, iterations, t_solve + self.failed_seconds,
                              status)

    def _relaxed(self, x0: np.ndarray | None, lbx, ubx, quiet: bool):
        """Step 1 from ``x0`` (None: the ``warm_start`` guess). If it fails in a way a start can cause and the start
        was not the rules' (option ``relaxed_retry: rules``), it is solved again from the baseline rules'
        simulation and the failure noted: on three whole public cycles the default start ends in restoration
        failure or at the iteration limit where the rules start converges (docs/benchmark.md)."""
        start = "given" if x0 is not None else {"none": "default"}.get(self.options.warm_start,
                                                                         self.options.warm_start)
        try:
            return self._run(self.warm_start_guess() if x0 is None else x0, lbx, ubx, "relaxed gears and clutch",
                             quiet)
        except SolverFailure as err:
            if self.options.relaxed_retry != "rules" or start == "rules" or err.status not in RETRY_STATUSES:
                raise
            self._note(f"relaxed solve from the {start} start: IPOPT {err.status} after {err.iterations} "
                       "iterations; solved again from the baseline rules' simulation", quiet)
        return self._run(self.rules_guess(), lbx, ubx, "relaxed gears and clutch, from the rules start", quiet)

    def integers_of(self, ts) -> tuple[np.ndarray, np.ndarray]:
        """(gears, clutch) of a hybrid result's time series on this cycle: its gear where moving, the clutch engaged
        where the PM turns (and wherever the engine alone cannot follow the cycle)."""
        gears = np.where(self.moving, ts["gear"].to_numpy().astype(int), 0)
        engaged = np.maximum(ts["pm_speed_rad_s"].to_numpy() > 0, self.needs_pm > 0) * (self.ratio > 0)
        return gears, engaged.astype(float)

    def solve_with_integers(self, ts, quiet: bool = True) -> BenchmarkSolution:
        """The integer problem with the gears and clutch of a result's time series ``ts`` fixed, from that result's
        trajectory: a diagnostic (is another solver's integer pattern, e.g. the DP's, cheaper in this model?), not
        part of :meth:`solve`. The relaxed figures of the returned solution are nan."""
        self.notes, self.failed_seconds = [], 0.0
        (x, sol, stats), iterations, t = self._fixed_integers_of(ts, "gears and clutch of the given result fixed",
                                                                 quiet)
        return self._solution(x, sol, np.nan, np.nan, 0, iterations, t, stats.get("return_status", "unknown"))

    def _fixed_integers_of(self, ts, what: str, quiet: bool):
        """((x, sol, stats), iterations, seconds) of the integer problem with the gears and clutch of time series
        ``ts`` fixed, solved from its trajectory; raises SolverFailure when the solve fails."""
        gears, engaged = self.integers_of(ts)
        lbx, ubx = self.bounds(gears, engaged)
        sol, stats, t = self._run(self._integer_guess(self.timeseries_guess(ts), gears, engaged), lbx, ubx, what,
                                  quiet)
        return (np.asarray(sol["x"]).ravel(), sol, stats), int(stats.get("iter_count", 0)), t

    def _search_from(self, ts, quiet: bool) -> BenchmarkSolution:
        """Option ``search_from``: the integer problem with the gears and clutch of time series ``ts`` fixed, then
        the clutch search from there. Raises SolverFailure when that integer solve fails."""
        best, iterations, t_solve = self._fixed_integers_of(ts, "gears and clutch of the search_from result fixed",
                                                            quiet)
        best, n_iter, t = self._search(best, quiet)
        x, sol, stats = best
        iterations += n_iter
        t_solve += t
        return self._solution(x, sol, np.nan, np.nan, 0, iterations, t_solve + self.failed_seconds,
                              stats.get("return_status", "unknown"))

    def _round(self, x: np.ndarray, threshold: float, quiet: bool):
        """Integer solution from a (continuation) solution ``x``: the clutch engaged where |x| > ``threshold`` (and
        where the engine alone cannot follow the cycle), a solve with gears relaxed, each interval's best gear at
        its PM torque, then integer solves while the best gear or an openable clutch changes (module docstring).

        Returns ((x, sol, stats) of the best integer solve, passes, iterations, seconds); raises SolverFailure
        when the first integer solve fails."""
        iterations, t_solve = 0, 0.0
        _, Z = self.split(x)
        engaged = np.maximum((Z[I_XP] + Z[I_XM]) > threshold, self.needs_pm)
        engaged = engaged.astype(float) * (self.ratio > 0)
        # the clutch first, gears still relaxed (the gear that is best depends on the PM torque)
        if self.options.rounding_gear_solve:
            lbx, ubx = self.bounds(None, engaged)
            try:
                sol, stats, t = self._run(x, lbx, ubx, "clutch fixed, gears relaxed", quiet)
                t_solve += t
                iterations += int(stats.get("iter_count", 0))
                x = np.asarray(sol["x"]).ravel()
            except SolverFailure as err:  # the gears are then chosen at the continuation's PM torque
                self._note(f"clutch-fixed relaxed solve: IPOPT {err.status}; gears from the last step", quiet)
        _, Z = self.split(x)
        # without the solve: the continuation's PM torque, none where the clutch was rounded open
        T_pm = Z[I_TPM] if self.options.rounding_gear_solve else np.where(engaged > 0, Z[I_TPM], 0.0)
        gears = self.best_gears(T_pm * KNM, Z[I_B] * KNM, self.solution_gears(x))
        best = None
        tried: set = set()
        passes = 0
        for passes in range(1, self.options.rounding_passes + 1):
            tried.add((gears.tobytes(), engaged.tobytes()))
            lbx, ubx = self.bounds(gears, engaged)
            try:
                sol, stats, t = self._run(self._integer_guess(x, gears, engaged), lbx, ubx,
                                          f"integer pass {passes}: gears and clutch fixed", quiet)
            except SolverFailure as err:
                if best is None:
                    raise
                # a later pass is an improvement attempt; the best solved pass stands
                self._note(f"integer pass {passes}: IPOPT {err.status}; the best earlier pass is kept", quiet)
                sol = None
            if sol is not None:
                t_solve += t
                iterations += int(stats.get("iter_count", 0))
                if best is None or float(sol["f"]) < float(best[1]["f"]) - 1e-9:
                    best = (np.asarray(sol["x"]).ravel(), sol, stats)
            # next candidate from the best integer solution: the model's best gear at its PM torque and the
            # clutch opened where the stroke is zero; stop when that was tried already
            x = best[0]
            _, Z = self.split(x)
            gears = self.best_gears(Z[I_TPM] * KNM, Z[I_B] * KNM, self.solution_gears(x))
            engaged = (self.clutch_state(x) * (((Z[I_XP] + Z[I_XM]) > 1e-4) | (self.needs_pm > 0))).astype(float)
            if (gears.tobytes(), engaged.tobytes()) in tried:
                break
        return best, passes, iterations, t_solve

    STROKE_CANDIDATES = 81  # engaged strokes priced per interval by the clutch search (plus the interval's own)

    def _candidate_function(self) -> ca.Function:
        """(defect, PM propshaft torque) of one interval for a held stroke x and clutch e between node states s0,
        s1: the NLP's own interval model (the box loss taken at its direction-aware value)."""
        if not hasattr(self, "_candidate"):
            nx = self.nx
            s0, s1 = ca.SX.sym("s0", nx), ca.SX.sym("s1", nx)
            x, e, w_pm, ratio, dt = (ca.SX.sym(n) for n in ("x", "e", "w_pm", "ratio", "dt"))
            defect, T_sh = self._interval_dynamics(s0, s1, ca.fmax(x, 0.0), ca.fmax(-x, 0.0), e, w_pm, dt)
            T_pm = transmit(T_sh, ratio, self.truck.pm.box_efficiency)
            self._candidate = ca.Function("candidate", [s0, s1, x, e, w_pm, ratio, dt], [defect, T_pm])
        return self._candidate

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

    def priced_alternatives(self, S: np.ndarray, lam: np.ndarray, own: np.ndarray):
        """:meth:`clutch_prices` at node states ``S`` (nx, N+1), defect multipliers ``lam`` (nx, N) and signed
        strokes ``own`` (N,): the same returns."""
        N = self.cycle.n_intervals
        strokes = np.concatenate([np.zeros((N, 1)), np.tile(np.linspace(-1.0, 1.0, self.STROKE_CANDIDATES), (N, 1)),
                                  own[:, None]], axis=1)
        n_c = strokes.shape[1]
        clutch = np.ones_like(strokes)
        clutch[:, 0] = 0.0

        def rep(a):
            return np.repeat(a, n_c)[None, :]

        defect, T_pm = self._candidate_function().map(N * n_c)(
            np.repeat(S[:, :-1], n_c, axis=1), np.repeat(S[:, 1:], n_c, axis=1), strokes.ravel()[None, :],
            clutch.ravel()[None, :], rep(self.w_pm), rep(self.ratio), rep(self.cycle.dt))
        active = np.repeat(self.ratio > 0, n_c)
        T_pm = np.where(active, np.asarray(T_pm).ravel(), 0.0)
        c = self.cycle
        rate, gear = best_gear(self.truck, np.repeat(c.v_mean, n_c), np.repeat(c.accel, n_c),
                               np.repeat(self.T_req, n_c) - T_pm)
        moving = np.repeat(self.moving, n_c)
        dt = np.repeat(c.dt, n_c)
        fuel = np.where(moving, rate, np.repeat(self.P[P_FIDLE], n_c)) * dt
        H = fuel + np.sum(np.repeat(lam, n_c, axis=1) * np.asarray(defect), axis=0)
        H = np.where(active | (np.arange(N * n_c) % n_c == 0), H, np.inf)
        gear = np.where(moving, gear, 0)
        soc_defect = np.asarray(defect)[0].reshape(N, n_c)
        return H.reshape(N, n_c), strokes, gear.reshape(N, n_c), soc_defect

    def _search(self, best, quiet: bool):
        """Steps 5 and 6 of the module docstring (each if its passes are > 0) from the best integer solution
        ``best`` = (x, sol, stats). Returns (best, iterations, seconds)."""
        iterations, t_solve = 0, 0.0
        for passes, step in ((self.options.clutch_search_passes, self._clutch_search),
                             (self.options.window_search_passes, self._window_search)):
            if passes > 0:
                best, n_iter, t = step(best, quiet)
                iterations += n_iter
                t_solve += t
        return best, iterations, t_solve

    def _local_problem(self, a0: int, a1: int, S: np.ndarray) -> BenchmarkNLP:
        """The NLP of intervals a0 .. a1 - 1 alone (a sub-cycle), from the node state ``S[:, a0]`` to ``S[:, a1]``
        (both fixed; at the end of the cycle the terminal condition instead), with this problem's options and no
        search of its own. The last LOCAL_PROBLEMS are kept: building one derives its Jacobian and Hessian."""
        N = self.cycle.n_intervals
        local = self._locals.pop((a0, a1), None)
        if local is None:
            limit = min(self.options.clutch_search_max_iter or self.options.max_iter, self.options.max_iter)
            opts = replace(self.options, max_iter=limit, clutch_search_max_iter=None, clutch_search_passes=0,
                           window_search_passes=0, window_search_margin=None, warm_start="none", search_from="none")
            local = BenchmarkNLP(self.truck, self.cycle.intervals(a0, a1), self.fidelity, float(S[0, a0]),
                                 self.soc_final, opts, final_state=None if a1 == N else S[:, a1])
        self._locals[(a0, a1)] = local
        while len(self._locals) > LOCAL_PROBLEMS:
            del self._locals[next(iter(self._locals))]
        local.soc_initial = float(S[0, a0])
        if self.nx == 2:
            local.theta_initial = float(S[1, a0])
        if a1 < N:
            local.final_state = S[:, a1].copy()
        return local

    def _solve_locally(self, best, x0: np.ndarray, gears: np.ndarray, engaged: np.ndarray, free: np.ndarray,
                       what: str, quiet: bool):
        """The integer problem re-solved on the intervals ``free`` (bool, (N,), one run) only, as their own NLP
        (:meth:`_local_problem`) between ``best``'s states at the run's ends; every other variable stays at
        ``best``'s value. The rest of the cycle is unchanged and meets its constraints, so the merged point is a
        solution of the whole problem whose cost is the whole cycle's.

        Returns (sol, stats, seconds) with ``sol`` the whole problem's: x, f and lam_g (the run's multipliers from
        the local solve, the rest ``best``'s, which still price the held part). Raises SolverFailure."""
        idx = np.nonzero(free)[0]
        a0, a1 = int(idx[0]), int(idx[-1]) + 1
        S_best, _ = self.split(best[0])
        t_build = time.perf_counter()
        local = self._local_problem(a0, a1, S_best)
        t_build = time.perf_counter() - t_build  # counted in the solve time: it is part of this re-solve
        S0, Z0 = self.split(x0)
        lbx, ubx = local.bounds(gears[a0:a1], engaged[a0:a1])
        local.notes, local.failed_seconds = [], 0.0
        try:
            sol, stats, t = local._run(np.clip(local.join(S0[:, a0:a1 + 1], Z0[:, a0:a1]), lbx, ubx), lbx, ubx,
                                       f"{what}, intervals {a0}-{a1 - 1} as their own NLP", quiet,
                                       feasible_at_limit=True)
        except SolverFailure:
            self.failed_seconds += local.failed_seconds + t_build
            raise
        finally:
            self.notes.extend(local.notes)  # printed by the local problem already
        S_loc, Z_loc = local.split(np.asarray(sol["x"]).ravel())
        S, Z = self.split(best[0].copy())
        S[:, a0:a1 + 1], Z[:, a0:a1] = S_loc, Z_loc
        x = self.join(S, Z)
        N, n_eq, n_ineq, n = self.cycle.n_intervals, self.n_eq, self.n_ineq, a1 - a0
        lam = np.asarray(best[1]["lam_g"]).ravel().copy()
        lam_loc = np.asarray(sol["lam_g"]).ravel()
        lam[a0 * n_eq:a1 * n_eq] = lam_loc[:n * n_eq]
        lam[N * n_eq + a0 * n_ineq:N * n_eq + a1 * n_ineq] = lam_loc[n * n_eq:]
        f = float(self.cost_fun(x))
        if not quiet:  # the local solve printed its own cost, that of its intervals
            print(f"  benchmark NLP: {what}: whole cycle {f:.3f} g")
        return {"x": ca.DM(x), "f": f, "lam_g": ca.DM(lam)}, stats, t + t_build

    def _resolve_move(self, best, gears: np.ndarray, engaged: np.ndarray, what: str, quiet: bool,
                      strokes: tuple[np.ndarray, np.ndarray] | None = None, free: np.ndarray | None = None):
        """Re-solve of a search move: the integer problem with ``gears`` and ``engaged`` fixed, from ``best``'s
        solution projected on them (and, given ``strokes`` = (intervals, strokes), those strokes set in the
        guess), stopped after ``clutch_search_max_iter`` iterations, a feasible last iterate counting. Given
        ``free`` (bool, (N,)), only those intervals are re-solved (:meth:`_solve_locally`).

        Returns (the new best (x, sol, stats) if the re-solve is cheaper than ``best``, else None; its iterations;
        its seconds; IPOPT's status if it failed, else None)."""
        x0 = self._integer_guess(best[0], gears, engaged)
        if strokes is not None:
            S, Z = self.split(x0)
            k, x_new = strokes
            Z[I_XP, k], Z[I_XM, k] = np.maximum(x_new, 0.0), np.maximum(-x_new, 0.0)
            x0 = self.join(S, Z)
        try:
            if free is not None:
                sol, stats, t = self._solve_locally(best, x0, gears, engaged, free, what, quiet)
            else:
                lbx, ubx = self.bounds(gears, engaged)
                sol, stats, t = self._run(x0, lbx, ubx, what, quiet, max_iter=self.options.clutch_search_max_iter,
                                          feasible_at_limit=True)
        except SolverFailure as err:
            return None, 0, 0.0, err.status
        better = (np.asarray(sol["x"]).ravel(), sol, stats) if float(sol["f"]) < float(best[1]["f"]) - 1e-6 else None
        return better, int(stats.get("iter_count", 0)), t, None

    def _search_summary(self, name: str, failures: list[str], accepted: int, best, quiet: bool) -> None:
        """Note a search's failed re-solves and print what it accepted."""
        if failures:
            self._note(f"{name}: {len(failures)} re-solve(s) failed (IPOPT {', '.join(sorted(set(failures)))}); "
                       "those moves were rejected", quiet)
        if not quiet:
            print(f"  benchmark NLP: {name}: {accepted} move(s) accepted, cost {float(best[1]['f']):.3f} g")

    def _window_search(self, best, quiet: bool):
        """Step 6 of the module docstring from the best integer solution ``best`` = (x, sol, stats).
        Returns (best, iterations, seconds)."""
        N, W = self.cycle.n_intervals, self.options.window_search_length
        starts = range(0, max(N - W, 0) + 1, max(1, W // 3))  # windows overlapping by two thirds
        barred: set[int] = set()  # windows whose move did not pay
        failures: list[str] = []
        retried: list[str] = []  # statuses of re-solves from the strokes' guess that were tried again
        iterations, t_solve, accepted = 0, 0.0, 0
        polished, polish_gain = 0, 0.0  # whole-cycle re-solves of the current integers, and what they saved [g]
        moves = None  # the priced window moves of ``best``, computed again only when a move is accepted
        keep = self.needs_pm > 0
        for n in range(1, self.options.window_search_passes + 1):
            x, sol, _ = best
            if moves is None:
                H, strokes, gears_c, D = self.clutch_prices(x, sol["lam_g"])
                engaged, gear = self.clutch_state(x), self.solution_gears(x)
                now = np.where(engaged > 0.5, H.shape[1] - 1, 0)
                moves = []
                for a in starts:
                    k = np.arange(a, min(a + W, N))
                    choice, saving, miss = window_reallocation(H[k], D[k], now[k], keep[k])
                    flips = (choice > 0) != (engaged[k] > 0.5)
                    if saving > 1e-9 and flips.any() and abs(miss) <= WINDOW_BUDGET_MISS:
                        moves.append((saving, a, k, choice, int(flips.sum())))
                moves.sort(key=lambda m: -m[0])
            moves = [m for m in moves if m[1] not in barred]
            if not moves:
                if polished >= self.options.window_search_polish or self.options.window_search_margin is None:
                    break
                polished += 1
                better, n_iter, t, failed = self._resolve_move(
                    best, gear, engaged, f"window search {n}: the whole cycle re-solved with its integers "
                    f"(polish {polished})", quiet)
                iterations, t_solve = iterations + n_iter, t_solve + t
                if failed:
                    failures.append(failed)
                if better is None:
                    break
                # local re-solves hold the states at their runs' ends; freed, the whole cycle's strokes follow
                # the windows' changes, and the new costate prices the windows anew
                best, polish_gain, moves = better, polish_gain + float(sol["f"]) - float(better[1]["f"]), None
                barred.clear()
                continue
            saving, a, k, choice, n_flips = moves[0]
            new_engaged, new_gear = engaged.copy(), gear.copy()
            new_engaged[k] = (choice > 0) * (self.ratio[k] > 0)
            new_gear[k] = np.where(self.moving[k], gears_c[k, choice], 0)
            what = (f"window search {n}: intervals {a}-{k[-1]}, {n_flips} clutch flips (saving {saving:.2f} g at "
                    "the window's own SOC use)")
            free, m = None, self.options.window_search_margin
            if m is not None:
                free = np.zeros(N, dtype=bool)
                free[max(0, a - m):min(N, a + W + m)] = True
            better, n_iter, t, failed = self._resolve_move(best, new_gear, new_engaged, what, quiet,
                                                           (k, strokes[k, choice]), free)
            iterations, t_solve = iterations + n_iter, t_solve + t
            if failed:
                # the priced strokes set in the guess can start IPOPT where it does not recover (restoration,
                # local infeasibility); the same integers from the plain projection of ``best`` often solve
                retried.append(failed)
                better, n_iter, t, failed = self._resolve_move(best, new_gear, new_engaged,
                                                               f"{what}, again from the guess without its strokes",
                                                               quiet, None, free)
                iterations, t_solve = iterations + n_iter, t_solve + t
            if failed:
                failures.append(failed)
            if better is not None:
                best, accepted, moves = better, accepted + 1, None
                continue
            barred.add(a)
        if retried:
            self._note(f"window search: {len(retried)} re-solve(s) from the guess with the window's strokes failed "
                       f"(IPOPT {', '.join(sorted(set(retried)))}) and were tried again without them", quiet)
        if polished and not quiet:
            print(f"  benchmark NLP: window search: {polished} whole-cycle re-solve(s) saved {polish_gain:.3f} g")
        self._search_summary("window search", failures, accepted, best, quiet)
        return best, iterations, t_solve

    def _clutch_search(self, best, quiet: bool):
        """Step 5 of the module docstring from the best integer solution ``best`` = (x, sol, stats).
        Returns (best, iterations, seconds)."""
        N = self.cycle.n_intervals
        by_trust = self.options.clutch_search_moves == "trust"
        trust, fraction = self.options.clutch_search_trust, self.options.clutch_search_fraction
        barred: set[int] = set()  # single flips that did not pay
        failures: list[str] = []
        iterations, t_solve, accepted = 0, 0.0, 0
        flip = None  # the priced flips of ``best``, computed again only when a move is accepted
        for n in range(1, self.options.clutch_search_passes + 1):
            x, sol, _ = best
            if flip is None:
                H, _, gears_c, D = self.clutch_prices(x, sol["lam_g"])
                engaged = self.clutch_state(x)
                gear = self.solution_gears(x)
                now = np.where(engaged > 0.5, H.shape[1] - 1, 0)  # column of the current decision
                h_now = H[np.arange(N), now]
                j = np.argmin(H, axis=1)
                with np.errstate(invalid="ignore"):  # inf - inf where nothing is possible: no gain (nan)
                    gain = h_now - H[np.arange(N), j]
                dsoc = np.abs(D[np.arange(N), j] - D[np.arange(N), now])
                flip = ((j > 0) != (engaged > 0.5)) & (gain > 1e-9) & ~(self.needs_pm > 0)
            idx = np.array([k for k in np.nonzero(flip)[0] if k not in barred], dtype=int)
            if len(idx) == 0:
                break
            if by_trust:  # saving per unit SOC change first, filling the trust radius
                idx = idx[np.argsort(-gain[idx] / np.maximum(dsoc[idx], 1e-9))]
                top = idx[trust_move(dsoc[idx], trust)]
            else:  # the largest savings first
                top = idx[np.argsort(-gain[idx])[: max(1, int(round(fraction * len(idx))))]]
            new_engaged, new_gear = engaged.copy(), gear.copy()
            new_engaged[top] = 1.0 - engaged[top]
            new_gear[top] = gears_c[top, j[top]]
            what = (f"clutch search {n}: {len(top)} of {len(idx)} priced flips (saving {gain[top].sum():.2f} g, "
                    f"SOC change {dsoc[top].sum():.3f})")
            better, n_iter, t, failed = self._resolve_move(best, new_gear, new_engaged, what, quiet)
            iterations, t_solve = iterations + n_iter, t_solve + t
            if failed:
                failures.append(failed)
            if better is not None:
                if float(sol["f"]) - float(better[1]["f"]) >= 0.5 * gain[top].sum():
                    # the prices held: a larger radius next (a trust region's rule), up to TRUST_GROWTH times the
                    # first one
                    trust = min(2.0 * trust, TRUST_GROWTH * self.options.clutch_search_trust)
                best, accepted, flip = better, accepted + 1, None
                continue
            if len(top) == 1:
                barred.add(int(top[0]))
            if len(top) > 1 or not by_trust:  # a single flip that fails says nothing of the others' prices
                trust, fraction = trust / 2.0, fraction / 2.0
        self._search_summary("clutch search", failures, accepted, best, quiet)
        return best, iterations, t_solve

    def solution_gears(self, x: np.ndarray) -> np.ndarray:
        """Gear (0 stopped) of a solution ``x``: the heaviest weight among the allowed gears."""
        _, Z = self.split(x)
        w = Z[5:5 + self.G]
        return np.where(self.moving, np.argmax(np.where(self.allowed, w, -1.0), axis=0) + 1, 0)

    def clutch_state(self, x: np.ndarray) -> np.ndarray:
        """Clutch state (0/1) of an integer solution ``x``."""
        _, Z = self.split(x)
        return (Z[I_E] > 0.5).astype(float)

    def _integer_guess(self, x: np.ndarray, gears: np.ndarray, engaged: np.ndarray) -> np.ndarray:
        """The previous solution projected on the fixed gears and clutch (the gear carries the engine's share)."""
        G = self.G
        S, Z = self.split(x)
        Z = Z.copy()
        share = np.sum(Z[5:5 + G] * Z[5 + G:], axis=0)
        onehot = (np.arange(1, G + 1)[:, None] == gears[None, :]) & self.moving[None, :]
        Z[5:5 + G] = onehot
        Z[5 + G:] = np.maximum(onehot * share, self.Tg_min * onehot)
        Z[I_E] = engaged * (self.ratio > 0)
        Z[I_XP] *= Z[I_E]
        Z[I_XM] *= Z[I_E]
        return self.join(S, Z)

    def _solution(self, x, sol, relaxed_cost, relaxed_fuel, passes, iterations, t_solve, status):
        ad = self.truck.accumulator
        S, Z = self.split(x)
        soc = S[0]
        v = acc.specific_volume_from_soc(ad, soc)
        T_gas = np.asarray(self._gas_temperature(v, S[1] if self.nx == 2 else None), float)
        gear = self.solution_gears(x)
        fuel = np.asarray(self.fuel_fun(x)).ravel()
        return BenchmarkSolution(soc=soc, v=v, T_gas=T_gas, T_pm=Z[I_TPM] * KNM, x=Z[I_XP] - Z[I_XM],
                                 engaged=np.round(Z[I_E]), gear=gear, fuel_g=fuel, total_cost=float(sol["f"]),
                                 relaxed_cost=relaxed_cost, relaxed_fuel_g=relaxed_fuel, rounding_passes=passes,
                                 iterations=iterations, build_seconds=self.build_seconds, solve_seconds=t_solve,
                                 status=status, notes=tuple(self.notes))


