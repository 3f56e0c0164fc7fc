"""The simultaneous co-design: the six Table 1 design variables and the power-management trajectories in one
IPOPT NLP (the envelope method's integer problem with the design as variables).

The benchmark's integer choices (the gear of every interval, the PM's clutch and box stage, each stroke's
direction) are not smooth in the design, so the co-design is a pattern search on the benchmark NLP's cost
(:func:`codesign`), with the benchmark NLP (:class:`~hhv_nlp.ocp.envelope.EnvelopeNLP`) solved at every design it
tries, from a neighbouring solution's integers (:meth:`EnvelopeNLP.solve_from`: its integer solve and clutch
search, without the relaxed solve and rounding that take most of its time from scratch):

1. its search step is the joint NLP: the best benchmark solution's integers held, every trajectory and the design
   free (:meth:`EnvelopeNLP.joint_problem`, the same plant model with the design as a CasADi input, its
   derivatives assembled per interval with the design as columns shared by every interval), from that solution;
   its design is then solved from the joint NLP's optimum;
2. its poll step moves each design variable by ±2 %, solved from the best solution's integers, and solves the
   benchmark from scratch at the best design itself, whose rounding sees other integers.

The loop has converged when the poll saves nothing beyond the benchmark's resolution. The result is the best
benchmark solution found, so the answer is always a benchmark solution at a design, never the joint NLP's own
figure. A last joint NLP at the
optimum's integers, the design within TRUST_MIN of the optimum, gives the worth of the active design bounds and
of the pressure limit (``sensitivity``).

Path constraints of the joint NLP beyond the benchmark's: the PM's speed limit (it falls with the displacement)
in every interval it is engaged, at the box stage the benchmark chose there (a row per interval); the pressure
limit and SOC in [0, 1] are the benchmark's own rows and bounds, which the design enters through the plant model.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hhv_nlp.models.design import DESIGN_NAMES
from hhv_nlp.ocp.ipopt import SolverFailure, ipopt_options, run_ipopt

# a re-solve from a joint optimum (``start``) starts near it: a small first barrier parameter and bound push keep
# IPOPT there (with IPOPT's defaults, a re-solve with an upper bound raised 1 % wandered to a worse local optimum).
# From the benchmark's solution IPOPT's defaults are kept: its first, larger barrier steps found the better of two
# local optima on the two-launch cycle (171.71 against 172.38 g with this start)
WARM_START = {"ipopt.mu_init": 1e-5, "ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6}
# The interval models have kinks (the engine map's clamp at zero torque, the PM's losses at zero pressure drop).
# Where the optimum sits on one, IPOPT reaches it in a few dozen iterations and then its dual infeasibility stays
# at 0.1-1 while the objective no longer moves, until the restoration phase fails (two-launch cycle at 200 bar,
# the accumulator held: the objective final at iteration 11, Restoration_Failed at 381). A feasible iterate
# (1e-8) at complementarity 1e-6 whose objective has not moved by 1e-10 (relative) for 10 iterations ends the
# solve as acceptable: the status says so (Solved_To_Acceptable_Level), and the loop checks every design it
# takes by the benchmark NLP anyway.
STALLED_STOP = {"ipopt.acceptable_tol": 1e3, "ipopt.acceptable_constr_viol_tol": 1e-8,
                "ipopt.acceptable_compl_inf_tol": 1e-6, "ipopt.acceptable_obj_change_tol": 1e-10,
                "ipopt.acceptable_iter": 10}


@dataclass
class JointSolve:
    """One joint NLP: the design it found, its cost [g] at the held integers, IPOPT's status and iterations, the
    multiplier of each design variable's active bound as d cost / d bound [g per unit of the variable] (negative:
    raising that bound saves fuel; 0 where no bound is active), whether a speed-limit row is active, the worth
    of the pressure limit as d cost / d p_max [g per bar] (the pressure rows' multipliers summed; 0 where the
    limit is nowhere reached), and the trajectories it found (the integer problem's x, to start a re-solve
    from)."""

    design: dict
    cost_g: float
    status: str
    iterations: int
    seconds: float
    bound_multipliers: dict
    speed_rows_active: bool
    pressure_g_per_bar: float = 0.0
    x: np.ndarray = field(default=None, repr=False)


@dataclass
class CoDesignPass:
    """A design the loop solved the benchmark at: its cost and fuel [g], the wall time of that benchmark solve
    (build included; 0 for a poll's, solved on the executor) [s], and the joint NLP solved from it."""

    design: dict
    benchmark_cost_g: float
    benchmark_fuel_g: float
    joint: JointSolve | None = None
    joint_failures: list[str] = field(default_factory=list)  # IPOPT's status of each failed joint NLP from here
    seconds: float = 0.0


@dataclass
class CoDesignResult:
    design: dict
    solution: object  # the BenchmarkSolution at the design
    nlp: object  # the EnvelopeNLP at the design
    passes: list[CoDesignPass] = field(default_factory=list)
    seconds: float = 0.0
    polls: list = field(default_factory=list)  # the Poll of each poll step, in order
    converged: bool = False  # the last poll, at the smallest step, around the design, saved nothing
    # the joint NLP at the optimum's integers, the design within TRUST_MIN of it: the worth of its active bounds
    # and of the pressure limit there (None where it failed)
    sensitivity: JointSolve | None = None


def joint_nlp(env, sol, lower: np.ndarray, upper: np.ndarray, quiet: bool = True, max_iter: int = 300,
              tol: float = 1e-8, trust: float = 1.0, start: JointSolve | None = None) -> JointSolve:
    """The joint NLP (module docstring, :meth:`EnvelopeNLP.joint_problem`) at the integers of ``sol``, the
    benchmark solution of ``env``; the design between ``lower`` and ``upper`` (Table 1 units, order of
    DESIGN_NAMES; lower = upper holds one), within ``trust`` of the benchmark's design in unit-cube
    coordinates; from the benchmark solution, or from the optimum of another joint NLP ``start`` (its
    trajectories and design: a re-solve with a bound moved stays on the same local optimum)."""
    t0 = time.perf_counter()
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    span = upper - lower
    problem, (lbS, ubS, lbZ, ubZ), lbg, ubg, rows = env.joint_problem(sol.gear, sol.engaged, lower, upper, sol.x)
    lbx, ubx = env.join(lbS, lbZ), env.join(ubS, ubZ)
    # its derivatives assembled from one interval's (ocp.separable), as the benchmark's own NLPs
    solver = ca.nlpsol("codesign", "ipopt", problem.nlp, {**ipopt_options(quiet, max_iter, tol),
                                                          **(WARM_START if start is not None else {}),
                                                          **STALLED_STOP,
                                                          **problem.derivatives})

    def unit(design: np.ndarray) -> np.ndarray:
        return np.clip(np.where(span > 0, (design - lower) / np.where(span > 0, span, 1.0), 0.0), 0.0, 1.0)

    uc = unit(env_design_vector(env))
    lbu = np.where(span > 0, np.maximum(uc - trust, 0.0), 0.0)
    ubu = np.where(span > 0, np.minimum(uc + trust, 1.0), 0.0)
    if start is None:
        x0 = np.r_[np.asarray(sol.decision, float).ravel(), uc]
    else:
        x0 = np.r_[start.x, unit(np.array([start.design[n] for n in DESIGN_NAMES]))]
    x0 = np.clip(x0, np.r_[lbx, lbu], np.r_[ubx, ubu])
    res = run_ipopt(solver, "joint NLP (design and trajectories, integers held)", quiet, x0=x0,
                    lbx=np.r_[lbx, lbu], ubx=np.r_[ubx, ubu], lbg=lbg, ubg=ubg,
                    p=env.soc_final, label="co-design", feasible_at_limit=True)
    if not res.used:
        raise res.failure("co-design (joint NLP)")
    xs = np.asarray(res.sol["x"]).ravel()
    uo = np.clip(xs[len(lbx):], lbu, ubu)  # IPOPT relaxes bounds by about 1e-8: the design stays within them
    design = {n: float(v) for n, v in zip(DESIGN_NAMES, lower + span * uo, strict=True)}
    lam_u = np.asarray(res.sol["lam_x"]).ravel()[len(lbx):]
    # IPOPT's bound multiplier is -d cost / d (active bound) in unit coordinates (CasADi's sign: positive on an
    # upper bound, negative on a lower); per unit of the variable, d cost / d bound
    per_unit = np.where(span > 0, -lam_u / np.where(span > 0, span, 1.0), 0.0)
    lam_g = np.asarray(res.sol["lam_g"]).ravel()
    return JointSolve(design, float(res.sol["f"]), res.status, int(res.stats.get("iter_count", 0)),
                      time.perf_counter() - t0, {n: float(v) for n, v in zip(DESIGN_NAMES, per_unit, strict=True)},
                      bool(np.any(np.abs(lam_g[rows["speed"]]) > 1e-9)),
                      # g = (p - p_max) / 1e7 Pa, lam_g >= 0 where it binds: d cost / d p_max = -sum(lam) 1e-7 per Pa
                      float(-np.sum(np.maximum(lam_g[rows["pressure"]], 0.0)) * 1e-2), xs[:len(lbx)])


def env_design_vector(env) -> np.ndarray:
    """The design of a benchmark NLP's truck as a vector (order of DESIGN_NAMES, Table 1 units)."""
    from hhv_nlp.models.design import design_of

    return np.asarray(design_of(env.truck).as_vector(), float).ravel()


TRUST_START, TRUST_MAX, TRUST_MIN = 0.2, 0.5, 0.02  # the joint NLP's design move, in unit-cube coordinates
POLL_STEPS_PERCENT = (2.0,)  # the poll's moves, % of each variable's value
# The loop's designs are solved from a neighbour's integers (benchmark_at's start): the integer solve and this
# many clutch-search passes. On the duty cycle at the Table 3 design with the gas mass moved 2 %, the integer
# solve from the neighbour took 2.6 s (28 iterations) and 8 passes saved 0.01 g more (each ~1.7 s), where the
# benchmark from scratch took 80 s and found 0.27 g less; the benchmark from scratch differs between
# neighbouring designs by up to 3 g through its rounding, which the loop's comparisons would otherwise see.
WARM_CLUTCH_PASSES = 4
MAX_POLLS = 8


@dataclass
class Poll:
    """One poll: the benchmark NLP at the best design with each free variable moved by ±``step_percent``
    (:func:`~hhv_nlp.ocp.codesign.perturbed_designs`): (variable, signed move [%], value, cost [g] or None,
    IPOPT's status) per move, whether one saved enough to be taken (:func:`codesign`), and whether the moves
    were solved from the best design's integers (:func:`benchmark_at`'s start) rather than from scratch."""

    design: dict
    cost_g: float
    step_percent: float
    moves: list[tuple[str, float, float, float | None, str]]
    improved: bool
    from_known_integers: bool = False
    # the benchmark from scratch at the poll's own design, solved beside its moves where the best solution there
    # came from known integers (None where it did not): where its rounding finds other integers that save more
    # than the moves, the loop takes them and searches on from there
    centre_cost_g: float | None = None
    seconds: float = 0.0  # its wall time


def benchmark_at(build, design: dict, start: tuple | None = None) -> tuple:
    """The benchmark NLP ``build(design)`` solved: (cost [g] or None where it failed, IPOPT's status, the
    :class:`~hhv_nlp.ocp.pm_solution.BenchmarkSolution` or None). ``start``: (gears, engaged, x) of a known
    integer solution at a neighbouring design (:func:`known_integers`), from which the benchmark's integer solve
    and a clutch search of WARM_CLUTCH_PASSES passes start (:meth:`EnvelopeNLP.solve_from`); where that integer
    solve fails, the benchmark from scratch."""
    env = build(design)
    try:
        if start is not None:
            try:
                sol = env.solve_from(*start, quiet=True, passes=WARM_CLUTCH_PASSES)
                return float(sol.total_cost), sol.status, sol
            except SolverFailure:
                pass
        sol = env.solve(quiet=True)
    except SolverFailure as exc:
        return None, exc.status, None
    return float(sol.total_cost), sol.status, sol


def known_integers(sol, x: np.ndarray | None = None) -> tuple:
    """(gears, engaged, x) of the benchmark solution ``sol`` for :func:`benchmark_at`: its integers, and its own
    trajectories or ``x`` (a joint NLP's at those integers)."""
    return (np.asarray(sol.gear), np.asarray(sol.engaged), np.asarray(sol.decision if x is None else x, float))


def serial_evaluate(build):
    """The poll's evaluator in this process: :func:`benchmark_at` of each design from its start (None: from
    scratch)."""
    return lambda designs, starts: [benchmark_at(build, d, st) for d, st in zip(designs, starts, strict=True)]


def codesign(build, start: dict, lower, upper, max_passes: int = 12, tol_g: float = 0.05,
             quiet: bool = True, evaluate=None, poll_steps: tuple[float, ...] = POLL_STEPS_PERCENT,
             max_polls: int = MAX_POLLS, poll_tolerance_percent: float = 0.1) -> CoDesignResult:
    """The co-design loop (module docstring) from design ``start``; ``build(design)`` returns the benchmark NLP
    (an :class:`~hhv_nlp.ocp.envelope.EnvelopeNLP`) at a design.

    Two moves alternate, each accepted only when the benchmark at the new design (solved from known integers,
    :func:`benchmark_at`) saves more than ``tol_g``:

    - the **search**: the joint NLP at the best benchmark solution's integers, the design within a trust region in
      unit-cube coordinates (TRUST_START; grown by half on success to at most TRUST_MAX, halved on failure);
    - the **poll**, once the search stalls (its saving at its own integers below ``tol_g``, or its trust region
      below TRUST_MIN, or ``max_passes`` joint NLPs solved): the benchmark at every free variable moved by
      ±``poll_steps[i]`` % from the best solution's integers, and the first time at a design the benchmark from
      scratch there (``evaluate(designs, starts)``: (cost or None, status, solution or None) each; default in
      this process). The solve from scratch sees the savings of other integers (a gear, a box stage), which the
      search holds. A poll whose best saves more than ``poll_tolerance_percent`` of the cost (the benchmark's
      resolution) restarts the search there; one that does not moves on to the next, smaller step.

    The loop ends when the poll at the last (smallest) step saves nothing, the optimum's own check
    (``converged``), or after ``max_polls`` polls. Raises SolverFailure when the first benchmark solve fails."""
    t0 = time.perf_counter()
    env = build(dict(start))
    sol = env.solve(quiet=quiet)
    best = (env, sol, dict(start))
    passes = [CoDesignPass(dict(start), float(sol.total_cost), float(np.sum(sol.fuel_g)),
                           seconds=time.perf_counter() - t0)]
    polls: list[Poll] = []
    evaluate = remembered(evaluate or serial_evaluate(build))
    trust, joints, step, searching = TRUST_START, 0, 0, True
    from_scratch = {tuple(float(start[n]) for n in DESIGN_NAMES)}  # the designs solved from scratch
    say = (lambda m: None) if quiet else (lambda m: print(f"  co-design: {m}", flush=True))
    say(f"benchmark at the start: {sol.total_cost:.3f} g")
    while True:
        if searching and joints < max_passes:
            joints += 1
            env, sol, design = best
            searching, trust, accepted = _search(env, sol, design, build, lower, upper, trust, tol_g, passes, say,
                                                 joints)
            if accepted is not None:
                best = accepted
            if searching:
                continue
        if len(polls) >= max_polls:
            break
        env, sol, design = best
        key = tuple(float(design[n]) for n in DESIGN_NAMES)
        p, poll_solutions, centre = poll(evaluate, design, float(sol.total_cost), lower, upper, poll_steps[step],
                                         max(tol_g, 1e-2 * poll_tolerance_percent * float(sol.total_cost)), say,
                                         known_integers(sol), centre=key not in from_scratch)
        from_scratch.add(key)
        polls.append(p)
        if p.improved:
            costs = [np.inf if m[3] is None else m[3] for m in p.moves]
            if centre is not None and float(centre.total_cost) <= min(costs, default=np.inf):
                d_new, sol_new, env_new = design, centre, env
            else:
                k = int(np.argmin(costs))
                d_new = _moved(design, p.moves[k])
                sol_new, env_new = poll_solutions[k], build(d_new)
            passes.append(CoDesignPass(d_new, float(sol_new.total_cost), float(np.sum(sol_new.fuel_g))))
            best = (env_new, sol_new, d_new)
            trust, searching = TRUST_START, True
        elif step + 1 < len(poll_steps):
            step += 1
        else:
            break
    env, sol, design = best
    try:
        sensitivity = joint_nlp(env, sol, lower, upper, True, trust=TRUST_MIN)
    except SolverFailure as exc:
        sensitivity = None
        say(f"the joint NLP at the optimum failed ({exc.status}): no multipliers")
    converged = bool(polls) and not polls[-1].improved and polls[-1].step_percent == poll_steps[-1] and (
        polls[-1].design == design)
    return CoDesignResult(design, sol, env, passes, time.perf_counter() - t0, polls, converged, sensitivity)


def _search(env, sol, design, build, lower, upper, trust, tol_g, passes, say, k):
    """One search move (:func:`codesign`): (whether to search on, the trust region, the accepted (env, solution,
    design) or None)."""
    try:
        joint = joint_nlp(env, sol, lower, upper, True, trust=trust)
    except SolverFailure as exc:
        say(f"search {k}: joint NLP failed ({exc.status}); trust region {trust:g} -> {trust / 2:g}")
        next(p for p in reversed(passes) if p.design == design).joint_failures.append(f"{exc.status} (trust "
                                                                                     f"{trust:g})")
        return trust / 2 >= TRUST_MIN, trust / 2, None
    passes[-1].joint = joint
    say(f"search {k}: joint NLP {joint.cost_g:.3f} g at its integers ({joint.status}, {joint.iterations} "
        f"iterations, {joint.seconds:.0f} s, trust {trust:g})")
    if sol.total_cost - joint.cost_g < tol_g:
        return False, trust, None
    t0 = time.perf_counter()
    env2 = build(joint.design)
    cost2, status2, sol2 = benchmark_at(lambda _: env2, joint.design, known_integers(sol, joint.x))
    cost2 = np.inf if cost2 is None else cost2
    passes.append(CoDesignPass(dict(joint.design), cost2, float(np.sum(sol2.fuel_g)) if sol2 else np.nan,
                               seconds=time.perf_counter() - t0))
    say(f"search {k}: benchmark at its design {cost2:.3f} g ({status2}, {time.perf_counter() - t0:.0f} s)")
    if cost2 < sol.total_cost - tol_g:
        return True, min(1.5 * trust, TRUST_MAX), (env2, sol2, dict(joint.design))
    return trust / 2 >= TRUST_MIN, trust / 2, None


def remembered(evaluate):
    """``evaluate`` (designs, starts -> (cost or None, status, solution or None) each) that solves each design
    once from each start (a poll's move cut short by a bound lands on the same design at every step, and a poll
    that moved nothing is asked again: the benchmark NLP gives the same answer there)."""
    seen: dict[tuple, tuple] = {}

    def once(designs: list[dict], starts: list | None = None) -> list[tuple]:
        starts = [None] * len(designs) if starts is None else starts
        keys = [(None if st is None else hash(np.asarray(st[2]).tobytes()), *(float(d[n]) for n in DESIGN_NAMES))
                for d, st in zip(designs, starts, strict=True)]
        todo = list(dict.fromkeys(k for k in keys if k not in seen))
        if todo:
            by_key = {k: (d, st) for k, d, st in zip(keys, designs, starts, strict=True)}
            got = evaluate([by_key[k][0] for k in todo], [by_key[k][1] for k in todo])
            seen.update(zip(todo, got, strict=True))
        return [seen[k] for k in keys]
    return once


def perturbed_designs(design: dict, lower, upper, percent: float) -> list[tuple[str, float, dict]]:
    """Each free variable of ``design`` moved by ±``percent`` of its value, within [lower, upper]: (variable,
    signed move [%], design). A move that the bound cuts to less than a tenth (the variable on that bound) is left
    out; one the bound shortens less is kept, at the bound."""
    out = []
    for i, n in enumerate(DESIGN_NAMES):
        if upper[i] <= lower[i]:
            continue
        for sign in (-1.0, 1.0):
            want = design[n] * sign * percent / 100.0
            v = float(np.clip(design[n] + want, lower[i], upper[i]))
            if abs(v - design[n]) < 0.1 * abs(want):  # on (or next to) that bound
                continue
            out.append((n, 100.0 * (v - design[n]) / design[n], dict(design, **{n: v})))
    return out


def poll(evaluate, design, cost, lower, upper, step, saving_g, say, start: tuple | None = None,
         centre: bool = False):
    """One poll (:class:`Poll`): the benchmark solutions of its moves (``evaluate``: from the known integers
    ``start``, or from scratch), and with ``centre`` the benchmark from scratch at ``design`` itself, solved beside
    them. It improves where a move (or the centre) saves more than ``saving_g``. Returns the poll, the solutions
    of its moves and that of the centre (None where not solved or failed)."""
    t0 = time.perf_counter()
    moves = perturbed_designs(design, lower, upper, step)
    say(f"poll: the benchmark at {len(moves)} designs {step:g} % from the best ({cost:.3f} g)"
        + ("" if start is None else ", from its integers") + (", and from scratch at it" if centre else ""))
    designs = [d for _, _, d in moves] + ([dict(design)] if centre else [])
    got = evaluate(designs, [start] * len(moves) + ([None] if centre else []))
    mid = got.pop() if centre else (None, "", None)
    entries = [(n, pct, d[n], c, st) for (n, pct, d), (c, st, _) in zip(moves, got, strict=True)]
    costs = [np.inf if c is None else c for _, _, _, c, _ in entries]
    best_cost = min(costs + [np.inf if mid[0] is None else mid[0]])
    improved = best_cost < cost - saving_g
    if costs:
        k = int(np.argmin(costs))
        say(f"poll {step:g} %: best {entries[k][0]} {entries[k][1]:+.2f} %: {costs[k]:.3f} g ("
            + ("saves" if costs[k] < cost - saving_g else "saves no") + f" more than {saving_g:.3g} g)")
    if centre:
        say(f"poll {step:g} %: from scratch at its design: " + ("failed" if mid[0] is None else f"{mid[0]:.3f} g ("
            + ("saves" if mid[0] < cost - saving_g else "saves no") + f" more than {saving_g:.3g} g)"))
    return (Poll(dict(design), cost, step, entries, improved, start is not None, mid[0], time.perf_counter() - t0),
            [g[2] for g in got], mid[2])


def _moved(design: dict, move: tuple) -> dict:
    return dict(design, **{move[0]: move[2]})
