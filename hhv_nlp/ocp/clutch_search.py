"""The costate-priced clutch search, one implementation for both methods of the power-management NLP.

From the best integer solution, its own multipliers price every interval's alternatives
(:meth:`~hhv_nlp.ocp.pm_problem.PowerManagementProblem.priced_alternatives`): with the nodes' states held, the
part of the Lagrangian that depends on interval k's controls is H_k(u) = fuel_k(u) + lambda_k' defect_k(s_k,
s_k+1, u) (lambda_k: multipliers of its defect constraints, the costate; -lambda_k is the cost-to-go's slope in g
per unit state), evaluated for "declutched" and for engaged strokes on a grid of 81 plus its own stroke, each with
the best gear at the resulting PM torque. Intervals whose best alternative flips the clutch save the difference
in H, to first order in the SOC change the flip induces (the change of the interval's SOC defect, |dSOC_k|); the
cost-to-go is curved, so a price is only trusted for small changes. A move (``clutch_search_moves: trust``, the
default) therefore goes through the flips in order of saving per unit |dSOC_k| and takes each one that still fits
in a trust radius on their summed |dSOC_k| (``clutch_search_trust``; a flip too large for what is left is passed
over; if none fits, the first alone: :func:`trust_move`); with ``gain`` it takes the top
``clutch_search_fraction`` of the flips by saving alone (the first version of the search, which tends to try the
large, badly priced flips first). Each flipped interval's gear is set to the alternative's and the integer
problem re-solved by the method (:class:`ClutchSearch`'s ``resolve``). A re-solve that saves at least
MIN_SAVING_G is kept and re-priced, and when it saved at least half its price the radius doubles (up to
TRUST_GROWTH times the first); otherwise the radius (or the fraction) halves, and a single flip that fails is not
tried again (and leaves the radius as it was). Every move is checked by a re-solve, so the returned cost never
rises.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from hhv_nlp.ocp.pm_options import BenchmarkOptions

TRUST_GROWTH = 4.0  # the clutch search's trust radius grows up to this multiple of clutch_search_trust
# a re-solved move is kept only if it saves at least this [g]: IPOPT's tolerance makes smaller differences
# between two re-solves noise, and a search that accepted them would re-price and move on noise
MIN_SAVING_G = 1e-6


def saves(best_cost: float, candidate_cost: float) -> bool:
    """Whether a re-solved move with ``candidate_cost`` is kept against the best solution's ``best_cost`` [g]:
    the one acceptance rule of the searches (both methods' clutch search, the window search)."""
    return candidate_cost < best_cost - MIN_SAVING_G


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


@dataclass(frozen=True)
class Priced:
    """A solution's priced alternatives (:meth:`~hhv_nlp.ocp.pm_problem.PowerManagementProblem.priced_alternatives`:
    H, strokes, gears, soc_defect, each (N, n_c), the last column its own stroke) and its own decisions."""

    H: np.ndarray
    strokes: np.ndarray
    gears: np.ndarray
    soc_defect: np.ndarray
    engaged: np.ndarray  # (N,) the solution's clutch (0/1)
    gear: np.ndarray  # (N,) the solution's gears (0 stopped)


@dataclass(frozen=True)
class ClutchMove:
    """One move of the search: the flipped intervals and the integer decisions to re-solve with."""

    flipped: np.ndarray  # intervals whose clutch flips
    columns: np.ndarray  # (N,) each interval's cheapest alternative (a column of the prices)
    engaged: np.ndarray  # (N,) the clutch with the flips
    gears: np.ndarray  # (N,) the gears, the flipped intervals' set to their alternative's
    what: str  # description of the re-solve


@dataclass(frozen=True)
class Resolved:
    """What a method's re-solve of a move gives back: the candidate solution (None if the re-solve failed), the
    iterations and seconds to count, IPOPT's status if it failed."""

    candidate: Any
    iterations: int
    seconds: float
    failed: str | None


@dataclass
class ClutchSearch:
    """The search, parameterised by the method: how a solution is priced, re-solved and costed, and where its
    notes go.

    Attributes
    ----------
    options
        ``clutch_search_passes``, ``clutch_search_moves``, ``clutch_search_trust``, ``clutch_search_fraction``.
    needs_pm
        (N,) intervals where the engine alone cannot follow the cycle (their clutch never flips).
    price
        A solution -> its :class:`Priced` alternatives.
    resolve
        (best solution, :class:`ClutchMove`, the best's :class:`Priced`) -> :class:`Resolved`.
    cost
        A solution -> its cost [g].
    note
        Records a note (text) in the method's results.
    report
        Prints a progress line (text), or nothing when quiet.
    """

    options: BenchmarkOptions
    needs_pm: np.ndarray
    price: Callable[[Any], Priced]
    resolve: Callable[[Any, ClutchMove, Priced], Resolved]
    cost: Callable[[Any], float]
    note: Callable[[str], None]
    report: Callable[[str], None]

    def run(self, best):
        """The search from the best integer solution ``best`` (module docstring). Returns (best, iterations,
        seconds)."""
        o = self.options
        N = len(self.needs_pm)
        rows = np.arange(N)
        by_trust = o.clutch_search_moves == "trust"
        trust, fraction = o.clutch_search_trust, o.clutch_search_fraction
        barred: set[int] = set()  # single flips that did not pay
        failures: list[str] = []
        iterations, t_solve, accepted = 0, 0.0, 0
        flip = None  # the priced flips of ``best``, computed again only when a move is accepted
        for n in range(1, o.clutch_search_passes + 1):
            if flip is None:
                priced = self.price(best)
                H, D, engaged = priced.H, priced.soc_defect, priced.engaged
                now = np.where(engaged > 0.5, H.shape[1] - 1, 0)  # column of the current decision
                j = np.argmin(H, axis=1)
                with np.errstate(invalid="ignore"):  # inf - inf where nothing is possible: no gain (nan)
                    gain = H[rows, now] - H[rows, j]
                dsoc = np.abs(D[rows, j] - D[rows, now])
                flip = ((j > 0) != (engaged > 0.5)) & (gain > 1e-9) & ~(self.needs_pm > 0)
            idx = np.array([k for k in np.nonzero(flip)[0] if k not in barred], dtype=int)
            if len(idx) == 0:
                break
            if by_trust:  # saving per unit SOC change first, filling the trust radius
                idx = idx[np.argsort(-gain[idx] / np.maximum(dsoc[idx], 1e-9))]
                top = idx[trust_move(dsoc[idx], trust)]
            else:  # the largest savings first
                top = idx[np.argsort(-gain[idx])[: max(1, int(round(fraction * len(idx))))]]
            new_engaged, new_gear = engaged.copy(), priced.gear.copy()
            new_engaged[top] = 1.0 - engaged[top]
            new_gear[top] = priced.gears[top, j[top]]
            what = (f"clutch search {n}: {len(top)} of {len(idx)} priced flips (saving {gain[top].sum():.2f} g, "
                    f"SOC change {dsoc[top].sum():.3f})")
            out = self.resolve(best, ClutchMove(top, j, new_engaged, new_gear, what), priced)
            iterations, t_solve = iterations + out.iterations, t_solve + out.seconds
            if out.failed:
                failures.append(out.failed)
            if out.candidate is not None and saves(self.cost(best), self.cost(out.candidate)):
                if self.cost(best) - self.cost(out.candidate) >= 0.5 * gain[top].sum():
                    # the prices held: a larger radius next (a trust region's rule), up to TRUST_GROWTH times the
                    # first one
                    trust = min(2.0 * trust, TRUST_GROWTH * o.clutch_search_trust)
                best, accepted, flip = out.candidate, accepted + 1, None
                continue
            if len(top) == 1:
                barred.add(int(top[0]))
            if len(top) > 1 or not by_trust:  # a single flip that fails says nothing of the others' prices
                trust, fraction = trust / 2.0, fraction / 2.0
        search_summary("clutch search", failures, accepted, self.cost(best), self.note, self.report)
        return best, iterations, t_solve


def search_summary(name: str, failures: list[str], accepted: int, cost: float, note: Callable[[str], None],
                   report: Callable[[str], None]) -> None:
    """Note a search's failed re-solves and print what it accepted."""
    if failures:
        note(f"{name}: {len(failures)} re-solve(s) failed (IPOPT {', '.join(sorted(set(failures)))}); "
             "those moves were rejected")
    report(f"{name}: {accepted} move(s) accepted, cost {cost:.3f} g")
