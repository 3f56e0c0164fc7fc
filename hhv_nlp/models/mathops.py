"""Backend-neutral elementary functions.

Every model equation is written once with these helpers. Called with CasADi symbols (SX/MX) they build
expression graphs for the NLPs; called with floats or numpy arrays they evaluate element-wise with numpy, so
simulation and DP run the very same equations vectorised over whole arrays.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*args: Any) -> bool:
    """True if any argument is a CasADi SX/MX/DM value (then CasADi operations are used)."""
    return any(isinstance(a, _CASADI_TYPES) for a in args)


def exp(x):
    return ca.exp(x) if is_symbolic(x) else np.exp(x)


def log(x):
    return ca.log(x) if is_symbolic(x) else np.log(x)


def sqrt(x):
    return ca.sqrt(x) if is_symbolic(x) else np.sqrt(x)


def fabs(x):
    return ca.fabs(x) if is_symbolic(x) else np.abs(x)


def fmax(a, b):
    return ca.fmax(a, b) if is_symbolic(a, b) else np.maximum(a, b)


def fmin(a, b):
    return ca.fmin(a, b) if is_symbolic(a, b) else np.minimum(a, b)


def cos(x):
    return ca.cos(x) if is_symbolic(x) else np.cos(x)


def sin(x):
    return ca.sin(x) if is_symbolic(x) else np.sin(x)


def if_else(cond, a, b):
    """Element-wise selection. Non-smooth: use in simulation/DP or where the NLP fixes the branch."""
    if is_symbolic(cond, a, b):
        return ca.if_else(cond, a, b)
    return np.where(cond, a, b)


def smooth_max(a, b, eps: float):
    """C-infinity approximation of max(a, b); error at most eps/2 where a == b, vanishing away from it."""
    d = a - b
    return b + 0.5 * (d + sqrt(d * d + eps * eps))


def smooth_min(a, b, eps: float):
    """C-infinity approximation of min(a, b), the mirror of :func:`smooth_max`."""
    d = a - b
    return a - 0.5 * (d + sqrt(d * d + eps * eps))
