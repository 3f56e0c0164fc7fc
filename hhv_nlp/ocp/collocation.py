"""The collocation method of the power-management NLP (task ``benchmark``, ``solver.method: collocation``; paper
§8, DESIGN §4.2).

The same optimal-control problem as the DP (``hhv_nlp/dp.py``), posed as one whole-cycle direct-collocation NLP
with relaxed gears (partial outer convexification) and clutch (:mod:`hhv_nlp.ocp.collocation_transcription`:
the decision vector, the NLP, its bounds and guesses). Integer decisions, in six steps:

1. relaxed: gears and clutch continuous. It is the per-interval convex hull of the integer problem (time sharing
   inside an interval), so its cost is a lower bound, reported as ``relaxed_cost_g`` (up to local optimality).
   If it fails from a start other than the rules' in a way a start can cause, it is solved again from the
   baseline rules' simulation (``relaxed_retry: rules``, the default; noted);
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
   can open (zero stroke), changes anything (``rounding_passes``); steps 1-4: :mod:`hhv_nlp.ocp.collocation_rounding`;
5. clutch search (``clutch_search_passes``; :mod:`hhv_nlp.ocp.clutch_search`, shared with the envelope method):
   flips of the clutch priced by the best integer solution's multipliers, taken inside a trust radius on their
   summed SOC change, each move checked by an integer re-solve (:meth:`BenchmarkNLP.resolve_move`). A re-solve
   stops after ``clutch_search_max_iter`` iterations (default ``max_iter``); its last iterate then counts only if
   it meets every constraint to FEASIBLE_AT_LIMIT (it is a feasible integer solution, noted), else the move
   fails. The best integer solution is returned;
6. window search (``window_search_passes``, off by default; :mod:`hhv_nlp.ocp.window_search`): windows of
   intervals re-chosen at the costate prices with the window's own SOC use held, each checked by a re-solve, of
   the whole cycle or (``window_search_margin``) of the window and its margin alone
   (:mod:`hhv_nlp.ocp.local_problems`).

With ``search_from`` (a results folder, e.g. an earlier NLP result on the same cycle) steps 1-4 are skipped: the
integer problem is solved with that result's gears and clutch fixed, from its trajectory, and step 5 goes on
from there (then step 6; the relaxed figures are then nan, null in the results).

Every re-solve of a search move is logged in ``BenchmarkNLP.moves`` (:class:`SearchMove`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hhv_nlp.ocp.clutch_search import ClutchMove, ClutchSearch, Priced, Resolved
from hhv_nlp.ocp.collocation_rounding import clutch_continuation, relaxed_solve, round_integers
from hhv_nlp.ocp.collocation_transcription import I_E, I_TPM, I_XM, I_XP, CollocationTranscription
from hhv_nlp.ocp.ipopt import SolverFailure
from hhv_nlp.ocp.local_problems import local_problem, solve_locally
from hhv_nlp.ocp.pm_options import read_warm_start
from hhv_nlp.ocp.pm_problem import KNM
from hhv_nlp.ocp.pm_solution import BenchmarkSolution, benchmark_solution
from hhv_nlp.ocp.window_search import window_search


@dataclass(frozen=True)
class SearchMove:
    """One re-solve of a search move (clutch or window search), as :meth:`BenchmarkNLP.resolve_move` ran it."""

    what: str
    start: np.ndarray  # the best solution the move starts from (decision vector)
    x0: np.ndarray  # the re-solve's first guess
    gears: np.ndarray  # (N,) the gears fixed
    engaged: np.ndarray  # (N,) the clutch fixed
    free: np.ndarray | None  # (N,) bool: the intervals re-solved as their own NLP; None: the whole cycle
    x: np.ndarray | None  # the re-solved whole-cycle point (merged with the held part), None if it failed
    cost: float  # its cost [g] (nan if it failed)
    failed: str | None  # IPOPT's status if the re-solve failed


class BenchmarkNLP(CollocationTranscription):
    """The collocation method for one truck, cycle and fidelity; solve with :meth:`solve` (module docstring).

    Constructor parameters: :class:`~hhv_nlp.ocp.pm_problem.PowerManagementProblem`."""

    def __init__(self, *args, **kwargs):
        # sub-cycle NLPs of the window search with a margin, most recently used last (local_problems.py)
        self.local_problems: dict[tuple[int, int], BenchmarkNLP] = {}
        self.moves: list[SearchMove] = []  # the searches' re-solves of the last solve, in order
        super().__init__(*args, **kwargs)

    def solve(self, quiet: bool = True, x0: np.ndarray | None = None) -> BenchmarkSolution:
        """Relaxed solve, clutch continuation, rounding and integer re-solves, then the searches (module docstring).

        Raises SolverFailure with IPOPT's status when the relaxed solve or the first integer solve fails (no
        number is returned then); a failed continuation step or later pass is recorded in ``notes`` instead."""
        self.notes, self.moves = [], []
        self.failed_seconds = 0.0
        if self.options.search_from != "none":
            return self._search_from(read_warm_start(self.options.search_from, self.cycle.n_intervals, self.nx == 2),
                                     quiet)
        lbx, ubx = self.bounds()
        sol, stats, t_solve = relaxed_solve(self, x0, lbx, ubx, quiet)
        iterations = int(stats.get("iter_count", 0))
        x = np.asarray(sol["x"]).ravel()
        relaxed_cost = float(sol["f"])
        relaxed_fuel = float(np.sum(np.asarray(self.fuel_fun(x))))
        passes = 0
        status = stats.get("return_status", "unknown")
        if not self.options.relaxed_only:
            x, threshold, n_iter, t = clutch_continuation(self, x, ubx, quiet)
            t_solve += t
            iterations += n_iter
            best, passes, n_iter, t = round_integers(self, x, threshold, quiet)
            best, n_iter2, t2 = self._search(best, quiet)
            t_solve += t + t2
            iterations += n_iter + n_iter2
            x, sol, stats = best
            status = stats.get("return_status", "unknown")
        return self._solution(x, sol, relaxed_cost, relaxed_fuel, passes, iterations, t_solve + self.failed_seconds,
                              status)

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
        self.notes, self.moves, self.failed_seconds = [], [], 0.0
        (x, sol, stats), iterations, t = self._fixed_integers_of(ts, "gears and clutch of the given result fixed",
                                                                 quiet)
        return self._solution(x, sol, np.nan, np.nan, 0, iterations, t, stats.get("return_status", "unknown"))

    def _fixed_integers_of(self, ts, what: str, quiet: bool):
        """((x, sol, stats), iterations, seconds) of the integer problem with the gears and clutch of time series
        ``ts`` fixed, solved from its trajectory; raises SolverFailure when the solve fails."""
        gears, engaged = self.integers_of(ts)
        lbx, ubx = self.bounds(gears, engaged)
        sol, stats, t = self.solve_once(self.integer_guess(self.timeseries_guess(ts), gears, engaged), lbx, ubx,
                                        what, quiet)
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

    # ------------------------------------------------------------------ steps 5 and 6
    def _search(self, best, quiet: bool):
        """Steps 5 and 6 of the module docstring (each if its passes are > 0) from the best integer solution
        ``best`` = (x, sol, stats). Returns (best, iterations, seconds)."""
        iterations, t_solve = 0, 0.0
        for passes, step in ((self.options.clutch_search_passes, self._clutch_search),
                             (self.options.window_search_passes, lambda b, q: window_search(self, b, q))):
            if passes > 0:
                best, n_iter, t = step(best, quiet)
                iterations += n_iter
                t_solve += t
        return best, iterations, t_solve

    def _clutch_search(self, best, quiet: bool):
        """Step 5: the shared clutch search with this method's pricing and re-solve."""
        def price(b) -> Priced:
            x, sol, _ = b
            H, strokes, gears, D = self.clutch_prices(x, sol["lam_g"])
            return Priced(H, strokes, gears, D, self.clutch_state(x), self.solution_gears(x))

        def resolve(b, move: ClutchMove, _: Priced) -> Resolved:
            return Resolved(*self.resolve_move(b, move.gears, move.engaged, move.what, quiet))

        search = ClutchSearch(self.options, self.needs_pm, price, resolve, lambda b: float(b[1]["f"]),
                              lambda text: self.note(text, quiet), self.report(quiet))
        return search.run(best)

    def local_problem(self, a0: int, a1: int, S: np.ndarray) -> BenchmarkNLP:
        """The NLP of intervals a0 .. a1 - 1 alone between the node states ``S[:, a0]`` and ``S[:, a1]``
        (:func:`hhv_nlp.ocp.local_problems.local_problem`; kept for reuse)."""
        return local_problem(self, a0, a1, S)

    def resolve_move(self, best, gears: np.ndarray, engaged: np.ndarray, what: str, quiet: bool,
                     strokes: tuple[np.ndarray, np.ndarray] | None = None, free: np.ndarray | None = None):
        """Re-solve of a search move: the integer problem with ``gears`` and ``engaged`` fixed, from ``best`` =
        (x, sol, stats) projected on them (and, given ``strokes`` = (intervals, strokes), those strokes set in the
        guess), stopped after ``clutch_search_max_iter`` iterations, a feasible last iterate counting. Given
        ``free`` (bool, (N,)), only those intervals are re-solved
        (:func:`hhv_nlp.ocp.local_problems.solve_locally`). Logged in ``moves``.

        Returns (the re-solved (x, sol, stats), or None if it failed; its iterations; its seconds; IPOPT's status
        if it failed, else None). Whether it is kept is the search's rule
        (:func:`hhv_nlp.ocp.clutch_search.saves`)."""
        x0 = self.integer_guess(best[0], gears, engaged)
        if strokes is not None:
            S, Z = self.split(x0)
            k, x_new = strokes
            Z[I_XP, k], Z[I_XM, k] = np.maximum(x_new, 0.0), np.maximum(-x_new, 0.0)
            x0 = self.join(S, Z)
        try:
            if free is not None:
                sol, stats, t = solve_locally(self, best, x0, gears, engaged, free, what, quiet)
            else:
                lbx, ubx = self.bounds(gears, engaged)
                sol, stats, t = self.solve_once(x0, lbx, ubx, what, quiet, max_iter=self.options.clutch_search_max_iter,
                                                feasible_at_limit=True)
        except SolverFailure as err:
            self.moves.append(SearchMove(what, best[0], x0, gears.copy(), engaged.copy(), free, None, np.nan,
                                         err.status))
            return None, 0, 0.0, err.status
        x = np.asarray(sol["x"]).ravel()
        self.moves.append(SearchMove(what, best[0], x0, gears.copy(), engaged.copy(), free, x, float(sol["f"]), None))
        return (x, sol, stats), int(stats.get("iter_count", 0)), t, None

    # ------------------------------------------------------------------ results
    def _solution(self, x, sol, relaxed_cost, relaxed_fuel, passes, iterations, t_solve, status) -> BenchmarkSolution:
        S, Z = self.split(x)
        return benchmark_solution(self, S, T_pm=Z[I_TPM] * KNM, x=Z[I_XP] - Z[I_XM], engaged=np.round(Z[I_E]),
                                  gear=self.solution_gears(x), fuel_g=np.asarray(self.fuel_fun(x)).ravel(),
                                  total_cost=float(sol["f"]), relaxed_cost=relaxed_cost, relaxed_fuel_g=relaxed_fuel,
                                  rounding_passes=passes, iterations=iterations, solve_seconds=t_solve,
                                  status=status, decision=x, multipliers=np.asarray(sol["lam_g"]).ravel())
