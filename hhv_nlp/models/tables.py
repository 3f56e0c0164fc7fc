"""Smooth lookup tables usable symbolically (CasADi) and numerically (numpy), one object for both.

CasADi's ``interpolant(..., 'bspline')`` evaluates to 0 outside its grid, which would, for example, make an
engine slightly below idle burn no fuel. Every table here therefore clamps its inputs to the grid first; the
solvers' bounds keep operating points inside the grid, so the clamp only guards against round-off.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

from hhv_nlp.models import mathops as mo


class SmoothTable:
    """C2 cubic B-spline through gridded values, clamped to the grid.

    Parameters
    ----------
    name : CasADi function name.
    grids : one increasing 1-D grid per input dimension.
    values : array of shape ``tuple(len(g) for g in grids)``.
    """

    def __init__(self, name: str, grids: Sequence[np.ndarray], values: np.ndarray):
        self.grids = [np.asarray(g, dtype=float) for g in grids]
        values = np.asarray(values, dtype=float)
        if values.shape != tuple(len(g) for g in self.grids):
            raise ValueError(f"table {name}: values shape {values.shape} does not match the grids")
        self.lower = [float(g[0]) for g in self.grids]
        self.upper = [float(g[-1]) for g in self.grids]
        self.fun = ca.interpolant(name, "bspline", self.grids, values.ravel(order="F"))
        self._mapped: dict[int, ca.Function] = {}

    def _map(self, n: int) -> ca.Function:
        # Function.map evaluates a batch about 3x faster than calling the function on a matrix
        f = self._mapped.get(n)
        if f is None:
            if len(self._mapped) > 64:
                self._mapped.clear()
            f = self._mapped[n] = self.fun.map(n)
        return f

    def __call__(self, *args):
        if len(args) != len(self.grids):
            raise TypeError(f"table takes {len(self.grids)} inputs, got {len(args)}")
        clamped = [mo.fmin(mo.fmax(a, lo), hi) for a, lo, hi in zip(args, self.lower, self.upper, strict=True)]
        if mo.is_symbolic(*clamped):
            cols = [a if mo.is_symbolic(a) else ca.DM(np.asarray(a, dtype=float)) for a in clamped]
            n = max(c.numel() for c in cols)
            if n == 1:
                return self.fun(ca.vertcat(*cols))
            # a column of n points per input (scalars repeated): one evaluation per point, a column back
            rows = [ca.repmat(ca.reshape(c, 1, c.numel()), 1, n // c.numel()) for c in cols]
            return ca.reshape(self.fun(ca.vertcat(*rows)), n, 1)
        arrs = np.broadcast_arrays(*[np.asarray(a, dtype=float) for a in clamped])
        shape = arrs[0].shape
        if arrs[0].size == 0:
            return np.zeros(shape)
        flat = np.vstack([a.reshape(1, -1) for a in arrs])
        out = np.asarray(self._map(flat.shape[1])(flat)).reshape(shape)
        return float(out) if shape == () else out
