"""Smooth lookup tables usable symbolically (CasADi) and numerically (numpy), one object for both.

One spline, two evaluators: the cubic spline that interpolates the table with not-a-knot end conditions is unique,
so CasADi's B-spline interpolant (symbolic, differentiable) and SciPy's B-spline built by the same rule
(numeric, vectorised: the DP's and the envelope's tables evaluate millions of points) are the same function; the
constructor checks that they agree to round-off.

CasADi's ``interpolant(..., 'bspline')`` evaluates to 0 outside its grid, which would, for example, make an
engine slightly below idle burn no fuel. Every table here therefore clamps its inputs to the grid first; the
solvers' bounds keep operating points inside the grid, so the clamp only guards against round-off.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np
from scipy.interpolate import BSpline, NdBSpline, make_interp_spline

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
        self.fun = ca.interpolant(name, "bspline", self.grids, values.ravel(order="F"),
                                  {"algorithm": "not_a_knot"})
        self._numeric = _scipy_spline(self.grids, values)
        self._check_same_function(name)

    def _check_same_function(self, name: str) -> None:
        """The two evaluators at the grid nodes and between them (where a different spline would show)."""
        between = [np.sort(np.concatenate([g, 0.5 * (g[1:] + g[:-1])])) for g in self.grids]
        pts = np.vstack([m.ravel() for m in np.meshgrid(*between, indexing="ij")])
        ref = np.asarray(self.fun.map(pts.shape[1])(pts)).ravel()
        got = self._evaluate(pts)
        scale = max(1.0, float(np.max(np.abs(ref))))
        if not np.allclose(got, ref, rtol=0.0, atol=1e-9 * scale):
            raise RuntimeError(f"table {name}: CasADi's and SciPy's splines differ by "
                               f"{np.max(np.abs(got - ref)):.3g}; this CasADi builds its B-spline another way")

    def _evaluate(self, flat: np.ndarray) -> np.ndarray:
        """Numeric values at the columns of ``flat`` (one row per input)."""
        if flat.shape[0] == 1:
            return self._numeric(flat[0])
        return self._numeric(flat.T)

    def end_slopes(self) -> tuple[float, float]:
        """A one-input table's slope at its two ends (the spline's own derivative there)."""
        if len(self.grids) != 1:
            raise ValueError("end_slopes: a table of one input only")
        dv = self._numeric.derivative()
        return float(dv(self.lower[0])), float(dv(self.upper[0]))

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
        out = self._evaluate(np.vstack([a.reshape(1, -1) for a in arrs])).reshape(shape)
        return float(out) if shape == () else out


def _scipy_spline(grids: Sequence[np.ndarray], values: np.ndarray) -> BSpline | NdBSpline:
    """The not-a-knot cubic interpolating spline of a gridded table, as SciPy's B-spline.

    A tensor-product interpolant is built one axis at a time: interpolating the coefficients of the previous axes
    along the next one gives the tensor-product coefficients."""
    if len(grids) == 1:
        return make_interp_spline(grids[0], values, k=3)
    knots, coef = [], values
    for axis, g in enumerate(grids):
        spl = make_interp_spline(g, coef, k=3, axis=axis)
        knots.append(spl.t)
        coef = np.moveaxis(spl.c, 0, axis)
    return NdBSpline(tuple(knots), coef, 3)
