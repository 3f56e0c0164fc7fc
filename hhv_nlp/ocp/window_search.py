"""The collocation method's window search (step 6 of :mod:`hhv_nlp.ocp.collocation`, off by default).

The flips of the clutch search move stored energy between an interval and the rest of the cycle one interval at
a time, so they cannot rank the coordinated change of a launch (stroke hard in a few intervals, declutch the
others: the NLP otherwise keeps thin strokes, a local optimum of the concave engine map). For windows of
``window_search_length`` intervals (overlapping by two thirds), every interval of the window re-picks among the
same priced alternatives with one extra multiplier for the window, found by bisection so that the window's summed
SOC defect stays what it is (:func:`window_reallocation`): the window's own SOC use is moved between its
intervals and the states at its ends stay near where they were, where the prices hold. The window with the
largest priced saving is re-solved (its gears, clutch and, in the guess, strokes set to the choice; if that
re-solve fails, once more from the guess without the strokes); a result that saves (:func:`~hhv_nlp.ocp.
clutch_search.saves`) is kept and re-priced, a window that does not pay is not tried again. As in the clutch
search every move is checked by a re-solve. With ``window_search_margin`` m the re-solve frees only the window and
m intervals either side and holds the rest of the cycle at the best solution (:mod:`hhv_nlp.ocp.local_problems`).
A local re-solve cannot move the states at its run's ends; with ``window_search_polish`` n, once no untried
window is priced as paying, the whole cycle is re-solved with the best solution's integers (up to n times, each
a pass), and one that pays re-prices and opens every window again.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hhv_nlp.ocp.clutch_search import saves, search_summary
from hhv_nlp.ocp.pm_problem import budget_choice

if TYPE_CHECKING:  # annotations only: the method imports this module
    from hhv_nlp.ocp.collocation import BenchmarkNLP

WINDOW_BUDGET_MISS = 0.01  # a window move whose choice misses the window's SOC use by more [-] is not tried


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



def window_search(nlp: BenchmarkNLP, best, quiet: bool):
    """The window search (module docstring) of the collocation method ``nlp`` from its best integer solution
    ``best`` = (x, sol, stats). Returns (best, iterations, seconds)."""
    N, W = nlp.cycle.n_intervals, nlp.options.window_search_length
    starts = range(0, max(N - W, 0) + 1, max(1, W // 3))  # windows overlapping by two thirds
    barred: set[int] = set()  # windows whose move did not pay
    failures: list[str] = []
    retried: list[str] = []  # statuses of re-solves from the strokes' guess that were tried again
    iterations, t_solve, accepted = 0, 0.0, 0
    polished, polish_gain = 0, 0.0  # whole-cycle re-solves of the current integers, and what they saved [g]
    moves = None  # the priced window moves of ``best``, computed again only when a move is accepted
    keep = nlp.needs_pm > 0
    for n in range(1, nlp.options.window_search_passes + 1):
        x, sol, _ = best
        if moves is None:
            H, strokes, gears_c, D = nlp.clutch_prices(x, sol["lam_g"])
            engaged, gear = nlp.clutch_state(x), nlp.solution_gears(x)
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
            if polished >= nlp.options.window_search_polish or nlp.options.window_search_margin is None:
                break
            polished += 1
            better, n_iter, t, failed = _kept(nlp, best, gear, engaged, f"window search {n}: the whole cycle "
                                              f"re-solved with its integers (polish {polished})", quiet)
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
        new_engaged[k] = (choice > 0) * (nlp.ratio[k] > 0)
        new_gear[k] = np.where(nlp.moving[k], gears_c[k, choice], 0)
        what = (f"window search {n}: intervals {a}-{k[-1]}, {n_flips} clutch flips (saving {saving:.2f} g at "
                "the window's own SOC use)")
        free, m = None, nlp.options.window_search_margin
        if m is not None:
            free = np.zeros(N, dtype=bool)
            free[max(0, a - m):min(N, a + W + m)] = True
        better, n_iter, t, failed = _kept(nlp, best, new_gear, new_engaged, what, quiet, (k, strokes[k, choice]),
                                          free)
        iterations, t_solve = iterations + n_iter, t_solve + t
        if failed:
            # the priced strokes set in the guess can start IPOPT where it does not recover (restoration,
            # local infeasibility); the same integers from the plain projection of ``best`` often solve
            retried.append(failed)
            better, n_iter, t, failed = _kept(nlp, best, new_gear, new_engaged,
                                              f"{what}, again from the guess without its strokes", quiet, None, free)
            iterations, t_solve = iterations + n_iter, t_solve + t
        if failed:
            failures.append(failed)
        if better is not None:
            best, accepted, moves = better, accepted + 1, None
            continue
        barred.add(a)
    if retried:
        nlp.note(f"window search: {len(retried)} re-solve(s) from the guess with the window's strokes failed "
                 f"(IPOPT {', '.join(sorted(set(retried)))}) and were tried again without them", quiet)
    if polished and not quiet:
        print(f"  benchmark NLP: window search: {polished} whole-cycle re-solve(s) saved {polish_gain:.3f} g")
    search_summary("window search", failures, accepted, float(best[1]["f"]), lambda text: nlp.note(text, quiet),
                   nlp.report(quiet))
    return best, iterations, t_solve


def _kept(nlp: BenchmarkNLP, best, gears: np.ndarray, engaged: np.ndarray, what: str, quiet: bool,
          strokes: tuple[np.ndarray, np.ndarray] | None = None, free: np.ndarray | None = None):
    """:meth:`BenchmarkNLP.resolve_move` with the searches' acceptance rule: (the re-solved solution if it
    saves against ``best``, else None; iterations; seconds; IPOPT's status if the re-solve failed)."""
    cand, n_iter, t, failed = nlp.resolve_move(best, gears, engaged, what, quiet, strokes, free)
    better = cand if cand is not None and saves(float(best[1]["f"]), float(cand[1]["f"])) else None
    return better, n_iter, t, failed
