"""Latin hypercubes with the maximin criterion (paper §7): of many random hypercubes, the one whose closest pair of
points lies farthest apart."""

from __future__ import annotations

import numpy as np
from scipy.spatial.distance import pdist
from scipy.stats import qmc


def min_distance(points: np.ndarray) -> float:
    """Smallest Euclidean distance between two rows of ``points`` (the maximin criterion's value)."""
    return float(np.min(pdist(points)))


def maximin_hypercube(n_points: int, n_dims: int, candidates: int, seed: int) -> tuple[np.ndarray, dict]:
    """The (n_points, n_dims) Latin hypercube in the unit cube with the largest minimum distance of ``candidates``
    random ones (scipy's ``qmc.LatinHypercube``, one point in each of the n_points intervals of every variable).

    Returns (points, info): info holds the chosen candidate's minimum distance, every candidate's, and the seed, so
    that the choice can be checked and repeated."""
    if n_points < 2 or candidates < 1:
        raise ValueError("a maximin hypercube needs at least 2 points and 1 candidate")
    rng = np.random.default_rng(seed)
    best, best_d, all_d = None, -1.0, []
    for _ in range(candidates):
        pts = qmc.LatinHypercube(d=n_dims, seed=rng).random(n_points)
        d = min_distance(pts)
        all_d.append(d)
        if d > best_d:
            best, best_d = pts, d
    return best, {"min_distance": best_d, "candidate_min_distances": all_d, "seed": seed}
