"""What both methods of the power-management NLP share: the problem's data, one interval's hydraulics, pricing.

The benchmark's optimal-control problem (the DP's, ``hhv_nlp/dp.py``, on the same model and time grid): the
cycle prescribes speed and grade, so per interval k the propshaft demand T_req,k is known, and the decisions are
the PM stroke, the PM's clutch, the gear and the friction brake. States at the nodes: SOC (all fidelities) and
the gas temperature over ambient (``thermal``). The two methods (:mod:`hhv_nlp.ocp.collocation`,
:mod:`hhv_nlp.ocp.envelope`) lay out their decision vectors differently, each as node states then interval
controls; :class:`PowerManagementProblem` holds what does not depend on that layout:

- the data of every interval (:meth:`PowerManagementProblem._parameters`: demand, PM speed and box ratio, the
  gears the speed allows, the lowest engine-path torque of a locked gear, where the PM must help);
- the hydraulics of one interval, the defect of the transcription between two node states
  (:func:`hhv_nlp.ocp.transcription.interval_defect`) and the PM's torque, symbolic;
- the costate pricing of every interval's alternatives (:meth:`PowerManagementProblem.priced_alternatives`,
  used by both methods' rounding and searches) and :func:`budget_choice`;
- the split of a decision vector into node states and controls, the state bounds, the best gears, the notes
  of a solve, and the one way both methods call IPOPT (:func:`hhv_nlp.ocp.ipopt.run_ipopt`), with the seams
  ``solver_factory`` (how an IPOPT instance is built) and ``on_solve`` (a trace of every solve).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import casadi as ca
import numpy as np

from hhv_nlp.cycles import Cycle
from hhv_nlp.models import accumulator as acc
from hhv_nlp.models import gas, interval
from hhv_nlp.models import pump_motor as pm
from hhv_nlp.models.driveline import transmit
from hhv_nlp.models.engine_path import best_gear, engine_points_all_gears, gear_feasibility, lowest_shares
from hhv_nlp.models.powertrain import Truck
from hhv_nlp.ocp.ipopt import (
    IpoptResult,
    SolveRecord,
    SolverFactory,
    SolverFailure,
    ipopt_options,
    nlpsol_ipopt,
    run_ipopt,
)
from hhv_nlp.ocp.pm_options import RELAXED_RETRIES, SEARCH_MOVES, SOLVE_METHODS, BenchmarkOptions
from hhv_nlp.ocp.transcription import METHODS, interval_defect

KNM = 1e3  # torque scale of the decision variables [N m]
# rows of the interval data P (NP rows, then the gears' allowed flags)
P_DT, P_TREQ, P_WPROP, P_APROP, P_RATIO, P_WPM, P_MOVING, P_FIDLE, P_BOX_HIGH, P_BOX_LOW = range(10)
NP = 10
STROKE_CANDIDATES = 81  # engaged strokes priced per interval (plus the interval's own)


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


def braking_segments(T_req: np.ndarray) -> np.ndarray:
    """Edges (n_segments + 1,) of the braking-to-braking segments of a cycle whose intervals demand the propshaft
    torques ``T_req`` [N m]: a segment begins at the first interval and at every interval where braking
    (T_req < 0) begins after driving or standing, so each holds one braking event and what follows it."""
    braking = np.asarray(T_req) < 0.0
    starts = np.nonzero(braking[1:] & ~braking[:-1])[0] + 1
    return np.r_[0, starts, len(braking)]


def segment_choice(H: np.ndarray, D: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, float]:
    """:func:`budget_choice` with budget zero on every segment edges[i] .. edges[i+1] - 1 of the rows, each with
    its own multiplier. Returns (columns, largest |miss| of a segment)."""
    j = np.zeros(H.shape[0], dtype=int)
    worst = 0.0
    for a0, a1 in zip(edges[:-1], edges[1:], strict=True):
        j[a0:a1], miss = budget_choice(H[a0:a1], D[a0:a1], 0.0)
        worst = max(worst, abs(miss))
    return j, worst


SHARE_ZERO_NM = 1e-3  # [N m] an engine-path share this close to zero is zero (best_gears)


class PowerManagementProblem:
    """The benchmark problem for one truck, cycle and fidelity, as both methods share it (module docstring).

    A method subclasses it, sets ``nz`` (controls per interval) and poses its NLPs in ``_build``.

    Parameters
    ----------
    truck, cycle, fidelity
        The truck, the drive cycle and the accumulator fidelity (isothermal | adiabatic | thermal).
    soc_initial, soc_final
        Initial SOC and the terminal condition's target (None: the initial SOC).
    options
        The method and its settings.
    gas_temperature_initial_k
        Initial gas temperature (thermal; None: ambient).
    final_state
        The node state at the end fixed instead of the terminal condition (a window's NLP between the states of
        the rest of the cycle); (SOC, T / T_amb) for thermal.
    solver_factory
        Builds the IPOPT instances (default CasADi's ``nlpsol``): a seam for stand-in solvers in tests.
    on_solve
        Called with a :class:`~hhv_nlp.ocp.ipopt.SolveRecord` after every IPOPT solve (a trace).
    """

    nz: int  # controls per interval, set by the method
    label = "benchmark NLP"  # prefix of the printed progress lines

    def __init__(self, truck: Truck, cycle: Cycle, fidelity: str = "adiabatic", soc_initial: float = 0.5,
                 soc_final: float | None = None, options: BenchmarkOptions = BenchmarkOptions(),
                 gas_temperature_initial_k: float | None = None, final_state: np.ndarray | None = None,
                 solver_factory: SolverFactory | None = None,
                 on_solve: Callable[[SolveRecord], None] | None = None):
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
        self.final_state = None if final_state is None else np.asarray(final_state, float).copy()
        self.solver_factory: SolverFactory = nlpsol_ipopt if solver_factory is None else solver_factory
        self.on_solve = on_solve
        self.G = truck.driveline.n_gears
        self.notes: list[str] = []  # steps of the heuristic that did not succeed (reported in the results)
        self.failed_seconds = 0.0  # time of the solves that failed (the heuristic goes on without them)
        self.nx = 2 if fidelity == "thermal" else 1
        self._parameters()
        self._build()
        self.build_seconds = time.perf_counter() - t0

    def _build(self) -> None:
        raise NotImplementedError

    # ------------------------------------------------------------------ data per interval
    def _parameters(self) -> None:
        truck, cycle = self.truck, self.cycle
        dl = truck.driveline
        N = cycle.n_intervals
        c = interval.conditions(truck, cycle)
        T_req, w_prop, ratio, box, w_pm, moving = c.T_req, c.w_prop, c.ratio, c.box, c.w_pm, c.moving
        # gears excluded whatever the engine delivers: infeasible at zero engine-path torque (speed limits; in the
        # governor range the engine's own inertia and accessories alone can exceed the full-load torque)
        w_e, T_e, T_max, w_in = engine_points_all_gears(truck, cycle.v_mean, cycle.accel, np.zeros(N))
        gears = np.arange(1, self.G + 1)[:, None]
        locked = ~np.isin(gears, dl.converter_gears)
        allowed = gear_feasibility(truck, w_e, T_e, T_max, w_in) & moving[None, :]
        # the engine path's lowest propshaft torque per gear, the brake taking the surplus (the plant model's one
        # rule, lowest_share): without fuel cut, where the engine torque is zero (below it the fuel map is clamped,
        # a kink; while the engine's own inertia decelerates this is above zero); with fuel cut, closed throttle
        self.Tg_min = np.where(locked & allowed, lowest_shares(truck, cycle.v_mean, cycle.accel), 0.0) / KNM
        idle_fuel = interval.idle_fuel_rate(truck)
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

    # ------------------------------------------------------------------ hydraulics of one interval
    def gas_temperature(self, v, theta, truck: Truck | None = None):
        """Gas temperature [K] at specific volume ``v`` for the fidelity (``theta``: the thermal state T / T_amb);
        symbolic or numeric."""
        truck = self.truck if truck is None else truck
        if self.fidelity == "isothermal":
            return truck.thermal.ambient_temperature_k + 0.0 * v
        if self.fidelity == "adiabatic":
            # the isentrope tabulated at this problem's design; with a symbolic design, to first order in it
            return acc.isentrope_temperature(truck.accumulator, truck.thermal, v, self.truck.accumulator)
        return theta * truck.thermal.ambient_temperature_k

    def _node(self, s, truck: Truck | None = None):
        """(gas specific volume, temperature, pressure difference, gas pressure) at node state ``s``; ``truck``:
        this problem's, or the same with a symbolic design (the collocation method's ``design_model``)."""
        truck = self.truck if truck is None else truck
        v = acc.specific_volume_from_soc(truck.accumulator, s[0])
        T = self.gas_temperature(v, s[1] if self.nx == 2 else None, truck)
        return v, T, truck.pressure_difference(v, T), gas.pressure(T, v)

    def _rhs(self, s, xp, xm, e, w_pm, truck: Truck | None = None):
        """(d state/dt, pressure difference) with the stroke held (:func:`hhv_nlp.models.interval.rates`)."""
        truck = self.truck if truck is None else truck
        v, T, dp, _ = self._node(s, truck)
        q, _, dT, _ = interval.rates(truck, self.fidelity, v, T, xp, xm, e, w_pm, dp)
        dsoc = -q / truck.accumulator.fluid_volume_m3
        if self.fidelity != "thermal":
            return dsoc, dp
        return ca.vertcat(dsoc, dT / truck.thermal.ambient_temperature_k), dp

    def _interval_dynamics(self, s0, s1, xp, xm, e, w_pm, dt, truck: Truck | None = None):
        """(defect of the transcription, PM shaft torque at the interval's mean pressure difference) for the stroke
        parts and clutch held between node states ``s0`` and ``s1``; symbolic."""
        truck = self.truck if truck is None else truck
        defect, dp_mean = interval_defect(lambda s: self._rhs(s, xp, xm, e, w_pm, truck), s0, s1, dt,
                                          self.options.transcription)
        return defect, pm.shaft_torque(truck.pm, truck.pm_displacement_m3, xp, xm, w_pm, dp_mean, e)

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

    # ------------------------------------------------------------------ pricing
    def priced_alternatives(self, S: np.ndarray, lam: np.ndarray, own: np.ndarray):
        """Costate prices of every interval's alternatives at node states ``S`` (nx, N+1), defect multipliers
        ``lam`` (nx, N) and signed strokes ``own`` (N,).

        With the nodes' states held, the part of the Lagrangian that depends on interval k's controls is
        H_k(u) = fuel_k(u) + lambda_k' defect_k(s_k, s_k+1, u), evaluated for the declutched unit and for engaged
        strokes, each with the best gear at the resulting PM torque.

        Returns (H (N, n_c) [g], strokes (N, n_c), gears (N, n_c), soc_defect (N, n_c)): column 0 is the declutched
        unit, columns 1 .. n_c - 2 engaged strokes on a uniform grid over [-1, 1], the last column the interval's own
        stroke engaged; H is inf where an alternative is impossible (no gear delivers the engine's share, or the box
        is not connected). ``soc_defect`` is the SOC defect with the nodes held: the difference between two columns
        is the change of the interval's SOC increment that choosing one instead of the other induces.
        """
        N = self.cycle.n_intervals
        strokes = np.concatenate([np.zeros((N, 1)), np.tile(np.linspace(-1.0, 1.0, STROKE_CANDIDATES), (N, 1)),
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

    def best_gears(self, T_pm: np.ndarray, brake: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        """Best gear per interval for the engine's share T_req - T_pm + b, from the model (the DP's rule); where no
        gear can deliver that share (a PM torque short of what the engine needs beside it), the gear ``fallback``
        (e.g. the solution's own), which must be allowed."""
        share = self.T_req - T_pm + brake
        # a relaxed solution in neutral (weight 1) leaves the gears' weights at IPOPT's interior ~1e-9, so its share
        # is a hair above zero; SHARE_ZERO_NM decides it as the zero it is (the neutral rule needs share <= 0)
        share = np.where(np.abs(share) < SHARE_ZERO_NM, 0.0, share)
        rate, gear = best_gear(self.truck, self.cycle.v_mean, self.cycle.accel, share)
        # best_gear answers gear 1 where no gear can deliver; gear 1 may not be allowed at that speed, and a gear
        # the interval's model does not evaluate would run without fuel or limits in the integer solve
        return np.where(self.moving, np.where(np.isfinite(rate), gear, fallback), 0)

    # ------------------------------------------------------------------ layout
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

    # ------------------------------------------------------------------ solving
    def ipopt_settings(self, quiet: bool, max_iter: int) -> dict:
        """IPOPT's options for a solve of at most ``max_iter`` iterations: the tolerance and, when
        ``acceptable_tol`` is set, the acceptable stop (options docstring)."""
        o = self.options
        extra = {} if o.acceptable_tol is None else {
            "acceptable_tol": o.acceptable_tol, "acceptable_obj_change_tol": o.acceptable_obj_change_tol,
            "acceptable_constr_viol_tol": 1e-6, "acceptable_iter": 15}
        return ipopt_options(quiet, max_iter, o.tol, extra)

    def _ipopt(self, solver, what: str, quiet: bool, iteration_limit: int, feasible_at_limit: bool,
               **args) -> IpoptResult:
        """One solve through :func:`~hhv_nlp.ocp.ipopt.run_ipopt` with this problem's trace; an iterate used at
        the iteration limit is noted."""
        result = run_ipopt(solver, what, quiet, label=self.label, feasible_at_limit=feasible_at_limit,
                           iteration_limit=iteration_limit, on_solve=self.on_solve, **args)
        note = result.limit_note()
        if note is not None:
            self.note(note, quiet)
        return result

    def note(self, text: str, quiet: bool, printed_suffix: str = "") -> None:
        """Record a heuristic step that did not succeed (``notes``, reported in the results) and print it."""
        self.notes.append(text)
        if not quiet:
            print(f"  {self.label}: {text}{printed_suffix}")

    def report(self, quiet: bool) -> Callable[[str], None]:
        """A printer of progress lines with this method's label (a no-op when ``quiet``)."""
        def show(text: str) -> None:
            if not quiet:
                print(f"  {self.label}: {text}")
        return show
