"""Transcription layer shared by the NLPs: direct collocation of x' = f(x, u) on a phase.

A phase has nodes x_0 .. x_N (states, columns), node controls u_0 .. u_N and, for Hermite-Simpson, midpoint
controls. The independent variable is normalised to [0, 1] and ``span`` multiplies the right-hand side, so
a free phase length (duration, or speed span in a speed-domain formulation) is just a decision variable.

- ``trapezoidal``: x_{k+1} - x_k = h/2 (f_k + f_{k+1})                                  (2nd order)
- ``hermite_simpson``: x_m = (x_k + x_{k+1})/2 + h/8 (f_k - f_{k+1}),
  x_{k+1} - x_k = h/6 (f_k + 4 f_m + f_{k+1})                                           (4th order)
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca

METHODS = ("trapezoidal", "hermite_simpson")


def collocation_defects(f: Callable, X, U, span, method: str = "trapezoidal", U_mid=None):
    """Defect constraints (to be set to zero) of one phase.

    Parameters
    ----------
    f : callable (x column, u column, s) -> dx/ds column, where s in [0, 1] is the normalised position.
    X : (nx, N+1) states at the nodes; U : (nu, N+1) controls at the nodes; U_mid : (nu, N) for Hermite-Simpson.
    span : phase length multiplying f (scalar, may be a decision variable).
    """
    N = X.shape[1] - 1
    h = 1.0 / N
    F = [span * f(X[:, k], U[:, k], k * h) for k in range(N + 1)]
    defects = []
    for k in range(N):
        if method == "trapezoidal":
            defects.append(X[:, k + 1] - X[:, k] - h / 2 * (F[k] + F[k + 1]))
        elif method == "hermite_simpson":
            if U_mid is None:
                raise ValueError("hermite_simpson needs midpoint controls")
            xm = 0.5 * (X[:, k] + X[:, k + 1]) + h / 8 * (F[k] - F[k + 1])
            fm = span * f(xm, U_mid[:, k], (k + 0.5) * h)
            defects.append(X[:, k + 1] - X[:, k] - h / 6 * (F[k] + 4 * fm + F[k + 1]))
        else:
            raise ValueError(f"unknown transcription {method!r}; expected one of {METHODS}")
    return ca.vertcat(*defects)


def interval_defect(f: Callable, x0, x1, h, method: str = "trapezoidal"):
    """Defect of one interval of length ``h`` with the control held, and the quadrature mean of an output.

    ``f(x) -> (dx/dt, aux)``: the right-hand side and any quantity to average over the interval (e.g. the PM's
    pressure difference, so its torque is taken at the interval's mean pressure). Trapezoidal weights (1, 1)/2;
    Hermite-Simpson weights (1, 4, 1)/6 with the Hermite midpoint state x_m = (x0 + x1)/2 + h/8 (f0 - f1).
    Returns (defect, mean of aux).
    """
    f0, a0 = f(x0)
    f1, a1 = f(x1)
    if method == "trapezoidal":
        return x1 - x0 - h / 2 * (f0 + f1), 0.5 * (a0 + a1)
    if method == "hermite_simpson":
        fm, am = f(0.5 * (x0 + x1) + h / 8 * (f0 - f1))
        return x1 - x0 - h / 6 * (f0 + 4 * fm + f1), (a0 + 4 * am + a1) / 6
    raise ValueError(f"unknown transcription {method!r}; expected one of {METHODS}")
