"""Steps 1-4 of the collocation method (:mod:`hhv_nlp.ocp.collocation`): relaxation, clutch continuation,
rounding and the integer passes, each a function of the method's problem.

1. relaxed: gears and clutch continuous (:func:`relaxed_solve`); a failure a start can cause (RETRY_STATUSES) is
   solved again from the baseline rules' simulation (``relaxed_retry: rules``);
2. clutch continuation (:func:`clutch_continuation`): the losses weighted by |x| / (|x| + eps) for the decreasing
   eps of ``clutch_smoothing``; a step that fails ends it, the last solved step is rounded;
3. and 4. rounding (:func:`round_integers`): the clutch engaged where |x| > the last eps (and wherever the engine
   alone cannot follow the cycle), a solve with the gears relaxed, each interval's best gear at its PM torque,
   then integer solves while the best gear or an openable clutch changes (``rounding_passes``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hhv_nlp.ocp.collocation_transcription import I_B, I_E, I_TPM, I_XM, I_XP
from hhv_nlp.ocp.ipopt import SolverFailure
from hhv_nlp.ocp.pm_problem import KNM

if TYPE_CHECKING:  # annotations only: the method imports this module
    from hhv_nlp.ocp.collocation import BenchmarkNLP

# statuses of a relaxed solve that a different start can cure (not Infeasible_Problem_Detected: the problem's own)
RETRY_STATUSES = ("Restoration_Failed", "Maximum_Iterations_Exceeded", "Error_In_Step_Computation",
                  "Invalid_Number_Detected", "Search_Direction_Becomes_Too_Small")


def relaxed_solve(nlp: BenchmarkNLP, x0: np.ndarray | None, lbx, ubx, quiet: bool):
    """Step 1 from ``x0`` (None: the ``warm_start`` guess). If it fails in a way a start can cause and the start
    was not the rules' (option ``relaxed_retry: rules``), it is solved again from the baseline rules'
    simulation and the failure noted: on three whole public cycles the default start ends in restoration
    failure or at the iteration limit where the rules start converges (docs/collocation.md).
    Returns (sol, stats, seconds) of :meth:`~hhv_nlp.ocp.collocation_transcription.CollocationTranscription.
    solve_once`."""
    start = "given" if x0 is not None else {"none": "default"}.get(nlp.options.warm_start, nlp.options.warm_start)
    try:
        return nlp.solve_once(nlp.warm_start_guess() if x0 is None else x0, lbx, ubx, "relaxed gears and clutch",
                              quiet)
    except SolverFailure as err:
        if nlp.options.relaxed_retry != "rules" or start == "rules" or err.status not in RETRY_STATUSES:
            raise
        nlp.note(f"relaxed solve from the {start} start: IPOPT {err.status} after {err.iterations} "
                 "iterations; solved again from the baseline rules' simulation", quiet)
    return nlp.solve_once(nlp.rules_guess(), lbx, ubx, "relaxed gears and clutch, from the rules start", quiet)


def clutch_continuation(nlp: BenchmarkNLP, x: np.ndarray, ubx: np.ndarray, quiet: bool):
    """Step 2 from the relaxed solution ``x``: one solve per eps of ``clutch_smoothing``, each from the last. A
    step that ends at its iteration limit hands its last iterate on if that meets every constraint to
    FEASIBLE_AT_LIMIT (noted); a step that fails ends the continuation (noted), the rounding goes on from the
    last solved step. Returns (x, threshold of the rounding: the last solved eps, iterations, seconds)."""
    lbs, _ = nlp.bounds()
    S, Z = nlp.split(lbs)
    Z[I_E] = nlp.ratio > 0  # e is not used while smoothing; fixed so x+ + x- <= 1
    lbs = nlp.join(S, Z)
    threshold = 1e-3  # the relaxed solution's own strokes if no continuation step succeeds
    iterations, t_solve = 0, 0.0
    for eps in nlp.options.clutch_smoothing:
        try:
            sol, stats, t = nlp.solve_once(x, lbs, ubx, f"clutch smoothed over eps = {eps:g}", quiet, eps,
                                           min(nlp.options.max_iter, nlp.options.continuation_max_iter),
                                           feasible_at_limit=True)
        except SolverFailure as err:
            # a continuation step only improves the rounding: keep the last solved step and go on
            nlp.note(f"clutch continuation stopped at eps = {eps:g}: IPOPT {err.status}", quiet,
                     printed_suffix="; rounding from the last solved step")
            break
        t_solve += t
        iterations += int(stats.get("iter_count", 0))
        x = np.asarray(sol["x"]).ravel()
        threshold = eps
    return x, threshold, iterations, t_solve


def round_integers(nlp: BenchmarkNLP, x: np.ndarray, threshold: float, quiet: bool):
    """Steps 3 and 4: integer solution from a (continuation) solution ``x``: the clutch engaged where |x| >
    ``threshold`` (and where the engine alone cannot follow the cycle), a solve with gears relaxed, each
    interval's best gear at its PM torque, then integer solves while the best gear or an openable clutch changes.
    With ``rounding_gear_solve: false`` the solve with gears relaxed is skipped and the gears are picked at the
    continuation's PM torque (none where the clutch was rounded open).

    Returns ((x, sol, stats) of the best integer solve, passes, iterations, seconds); raises SolverFailure
    when the first integer solve fails."""
    iterations, t_solve = 0, 0.0
    _, Z = nlp.split(x)
    engaged = np.maximum((Z[I_XP] + Z[I_XM]) > threshold, nlp.needs_pm)
    engaged = engaged.astype(float) * (nlp.ratio > 0)
    # the clutch first, gears still relaxed (the gear that is best depends on the PM torque)
    if nlp.options.rounding_gear_solve:
        lbx, ubx = nlp.bounds(None, engaged)
        try:
            sol, stats, t = nlp.solve_once(x, lbx, ubx, "clutch fixed, gears relaxed", quiet)
            t_solve += t
            iterations += int(stats.get("iter_count", 0))
            x = np.asarray(sol["x"]).ravel()
        except SolverFailure as err:  # the gears are then chosen at the continuation's PM torque
            nlp.note(f"clutch-fixed relaxed solve: IPOPT {err.status}; gears from the last step", quiet)
    _, Z = nlp.split(x)
    # without the solve: the continuation's PM torque, none where the clutch was rounded open
    T_pm = Z[I_TPM] if nlp.options.rounding_gear_solve else np.where(engaged > 0, Z[I_TPM], 0.0)
    gears = nlp.best_gears(T_pm * KNM, Z[I_B] * KNM, nlp.solution_gears(x))
    best = None
    tried: set = set()
    passes = 0
    for passes in range(1, nlp.options.rounding_passes + 1):
        tried.add((gears.tobytes(), engaged.tobytes()))
        lbx, ubx = nlp.bounds(gears, engaged)
        try:
            sol, stats, t = nlp.solve_once(nlp.integer_guess(x, gears, engaged), lbx, ubx,
                                           f"integer pass {passes}: gears and clutch fixed", quiet)
        except SolverFailure as err:
            if best is None:
                raise
            # a later pass is an improvement attempt; the best solved pass stands
            nlp.note(f"integer pass {passes}: IPOPT {err.status}; the best earlier pass is kept", quiet)
            sol = None
        if sol is not None:
            t_solve += t
            iterations += int(stats.get("iter_count", 0))
            if best is None or float(sol["f"]) < float(best[1]["f"]) - 1e-9:
                best = (np.asarray(sol["x"]).ravel(), sol, stats)
        # next candidate from the best integer solution: the model's best gear at its PM torque and the
        # clutch opened where the stroke is zero; stop when that was tried already
        x = best[0]
        _, Z = nlp.split(x)
        gears = nlp.best_gears(Z[I_TPM] * KNM, Z[I_B] * KNM, nlp.solution_gears(x))
        engaged = (nlp.clutch_state(x) * (((Z[I_XP] + Z[I_XM]) > 1e-4) | (nlp.needs_pm > 0))).astype(float)
        if (gears.tobytes(), engaged.tobytes()) in tried:
            break
    return best, passes, iterations, t_solve
