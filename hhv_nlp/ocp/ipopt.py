"""IPOPT through CasADi: options, progress output, status handling and the one solve wrapper.

A solve that does not end in success raises :class:`SolverFailure` carrying IPOPT's status and what it means,
so no caller ever reports a number from a failed solve. :func:`run_ipopt` is the one place where an
``nlpsol`` solve is run, checked for an interrupt, its constraint violation measured and the one rule for
"feasible at the iteration limit" applied (:data:`FEASIBLE_AT_LIMIT`); both power-management methods solve
through it.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from hhv_nlp import interrupts

STATUS_MEANING = {
    "Solve_Succeeded": "optimal solution found",
    "Solved_To_Acceptable_Level": "solution found to IPOPT's acceptable (looser) tolerances",
    "Infeasible_Problem_Detected": "the constraints cannot all be met: the request is not physically possible "
                                   "for this truck (or the bounds contradict each other)",
    "Restoration_Failed": "IPOPT could not find a feasible point from here: the request is most likely "
                          "infeasible, or badly scaled",
    "Maximum_Iterations_Exceeded": "iteration limit reached before convergence; raise solver.max_iter or check "
                                   "the problem's scaling",
    "Maximum_CpuTime_Exceeded": "time limit reached before convergence",
    "Search_Direction_Becomes_Too_Small": "no further progress possible; the result is not certified optimal",
    "Diverging_Iterates": "iterates diverge: the problem is probably unbounded or badly scaled",
    "Invalid_Number_Detected": "a function returned NaN or Inf: a model was evaluated outside its domain",
    "Error_In_Step_Computation": "the linear solver failed: the problem is probably degenerate",
    "User_Requested_Stop": "stopped by request",
    "infeasible_terminal_condition": "no control sequence on the grids reaches the demanded final SOC from the "
                                     "initial state on this cycle (widen the window, or ask for a reachable SOC)",
    "cycle_not_followable": "some interval demands more tractive force than the engine in any gear plus the PM at "
                            "full stroke and the pressure limit can give: the truck cannot follow this cycle",
    "target_speed_not_reached": "the truck does not reach the target speed within the time limit",
    "grade_not_climbable": "no gear holds any steady speed on this grade with the engine alone: the truck cannot "
                           "climb it",
    "cross_check_failed": "two independent methods disagree: one of them failed on this input; the result is not "
                          "reported",
    "trace_not_followed": "the truck cannot follow the cycle in some intervals (it lacks the tractive force): the "
                          "fuel figures would not be those of this cycle; set solver.allow_trace_miss: true to "
                          "report them anyway",
}
SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
AT_LIMIT = "Maximum_Iterations_Exceeded"
# a solve stopped at its iteration limit whose last iterate violates no constraint or bound by more than this is a
# feasible point (not certified optimal); callers that allow it (feasible_at_limit) use it
FEASIBLE_AT_LIMIT = 1e-6


class SolverFailure(RuntimeError):
    """A solver ended without a usable answer; the message carries its status and what it means."""

    def __init__(self, what: str, status: str, iterations: int | None = None, solver: str = "IPOPT"):
        self.status = status
        self.iterations = iterations
        self._args = (what, status, iterations, solver)
        meaning = STATUS_MEANING.get(status, f"see the {solver} documentation")
        it = f" after {iterations} iterations" if iterations is not None else ""
        super().__init__(f"{what}: {solver} status {status}{it}: {meaning}")

    def __reduce__(self):
        # rebuilt from its arguments, so that a failure in a worker process reaches the parent intact
        return (type(self), self._args)


def ipopt_options(quiet: bool, max_iter: int = 3000, tol: float = 1e-8, extra: dict | None = None) -> dict:
    opts = {
        "ipopt.max_iter": max_iter,
        "ipopt.tol": tol,
        "ipopt.print_level": 0 if quiet else 5,
        "ipopt.sb": "yes",
        "print_time": False,
    }
    if extra:
        opts.update({k if k.startswith("ipopt.") else f"ipopt.{k}": v for k, v in extra.items()})
    return opts


# builds an IPOPT instance: (name, problem dict of ca.nlpsol, options) -> a callable solver with .stats()
SolverFactory = Callable[[str, dict, dict], Callable]


def nlpsol_ipopt(name: str, nlp: dict, options: dict):
    """The default :data:`SolverFactory`: CasADi's IPOPT interface."""
    return ca.nlpsol(name, "ipopt", nlp, options)


@dataclass(frozen=True)
class SolveRecord:
    """What one IPOPT solve left in a trace (:func:`run_ipopt`'s ``on_solve``)."""

    what: str  # the caller's description of the solve
    status: str  # IPOPT's return status
    iterations: int
    seconds: float
    cost: float  # objective at the returned point
    violation: float  # largest constraint or bound violation at the returned point
    used: bool  # the returned point counts: success, or feasible at the iteration limit where allowed
    iteration_limit: int | None  # the instance's max_iter, when the caller gave it
    feasible_at_limit: bool  # whether a feasible iterate at the limit was allowed to count


@dataclass
class IpoptResult:
    """One solve's outcome: ``sol`` (x, f, g, lam_g, ... as CasADi returns them), IPOPT's ``stats``, its wall
    time, the violation at the returned point, and whether that point counts (``used``)."""

    what: str
    sol: dict
    stats: dict
    seconds: float
    violation: float
    used: bool

    @property
    def status(self) -> str:
        return self.stats.get("return_status", "unknown")

    @property
    def at_limit(self) -> bool:
        """Used although IPOPT stopped at its iteration limit (a feasible, not certified optimal, iterate)."""
        return self.used and self.status not in SUCCESS

    @property
    def x(self) -> np.ndarray:
        return np.asarray(self.sol["x"]).ravel()

    @property
    def cost(self) -> float:
        return float(self.sol["f"])

    def limit_note(self) -> str | None:
        """The note a caller records when it uses an iterate at the limit (None otherwise)."""
        if not self.at_limit:
            return None
        return (f"{self.what}: IPOPT {self.status}; its last iterate (constraint violation {self.violation:.1e}) "
                "was used")

    def failure(self, context: str) -> SolverFailure:
        """The exception for a solve that does not count, named by ``context``."""
        return SolverFailure(context, self.status, self.stats.get("iter_count"))


def constraint_violation(sol: dict, lbx, ubx, lbg, ubg) -> float:
    """Largest violation of a constraint (``lbg`` <= g <= ``ubg``) or bound (``lbx`` <= x <= ``ubx``) at a
    solver's returned point ``sol``."""
    g, x = np.asarray(sol["g"]).ravel(), np.asarray(sol["x"]).ravel()
    return float(max(np.max(np.maximum(lbg - g, 0.0), initial=0.0), np.max(np.maximum(g - ubg, 0.0), initial=0.0),
                     np.max(np.maximum(lbx - x, 0.0), initial=0.0), np.max(np.maximum(x - ubx, 0.0), initial=0.0)))


def run_ipopt(solver, what: str, quiet: bool, *, x0, lbx, ubx, lbg, ubg, p, label: str = "IPOPT",
              feasible_at_limit: bool = False, iteration_limit: int | None = None,
              on_solve: Callable[[SolveRecord], None] | None = None) -> IpoptResult:
    """One solve of an ``nlpsol`` instance ``solver`` from ``x0`` within the bounds, and the one rule for what it
    returned: the point counts (``used``) if IPOPT succeeded, or, with ``feasible_at_limit``, if it stopped at its
    iteration limit with a last iterate that meets every constraint and bound to FEASIBLE_AT_LIMIT. A Ctrl-C or
    SIGTERM during the solve raises here (CasADi reports it as a failed solve). Never raises for a failed solve:
    the caller decides (:meth:`IpoptResult.failure`). ``on_solve`` is given a :class:`SolveRecord` of every solve
    (a trace for tests and diagnostics); ``label`` prefixes the printed progress lines."""
    if not quiet:
        print(f"  {label}: {what}")
    t0 = time.perf_counter()
    with output(quiet):
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=p)
    interrupts.check()  # CasADi reports a Ctrl-C inside IPOPT as a failed solve
    stats = dict(solver.stats())
    status = stats.get("return_status", "unknown")
    viol = constraint_violation(sol, lbx, ubx, lbg, ubg)
    used = status in SUCCESS or (feasible_at_limit and status == AT_LIMIT and viol <= FEASIBLE_AT_LIMIT)
    result = IpoptResult(what, sol, stats, time.perf_counter() - t0, viol, used)
    iterations = int(stats.get("iter_count") or 0)
    if on_solve is not None:
        on_solve(SolveRecord(what, status, iterations, result.seconds, result.cost, viol, used, iteration_limit,
                             feasible_at_limit))
    if not quiet:
        print(f"  {label}: {what}: cost {result.cost:.3f} g, {status}, {iterations} iterations, "
              f"{result.seconds:.1f} s")
    return result


def solve_opti(opti: ca.Opti, what: str, quiet: bool = True, max_iter: int = 3000, tol: float = 1e-8,
               extra: dict | None = None):
    """Solve an Opti problem with IPOPT; returns (solution, stats). Raises SolverFailure unless it succeeded."""
    opti.solver("ipopt", ipopt_options(quiet, max_iter, tol, extra))
    try:
        with _stderr_held():
            sol = opti.solve()
    except RuntimeError:
        interrupts.check()  # CasADi reports a Ctrl-C inside IPOPT as a failed solve
        stats = opti.stats()
        raise SolverFailure(what, stats.get("return_status", "unknown"), stats.get("iter_count")) from None
    interrupts.check()
    stats = sol.stats()
    if stats.get("return_status") not in SUCCESS:
        raise SolverFailure(what, stats.get("return_status", "unknown"), stats.get("iter_count"))
    return sol, stats


@contextlib.contextmanager
def _stderr_held():
    """Hold what C++ code writes to the process's stderr during a solve and pass it on afterwards, less
    CasADi's warning that it caught a Ctrl-C: the run reports the interrupt in its one line
    (:mod:`hhv_nlp.interrupts`), so that warning would only be a second one. No-op where stderr is no file."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), fd)
        try:
            yield
        finally:
            with interrupts.deferred():  # a second Ctrl-C here must not leave stderr on the held file
                with contextlib.suppress(OSError, ValueError):
                    sys.stderr.flush()
                os.dup2(saved, fd)
                os.close(saved)
            held.seek(0)
            lines = held.read().decode(errors="replace").splitlines(keepends=True)
            if interrupts.received() is not None:
                lines = [ln for ln in lines if not ("CasADi" in ln and "WARNING" in ln)]
            if lines:
                sys.stderr.write("".join(lines))
                sys.stderr.flush()


@contextlib.contextmanager
def output(quiet: bool):
    """Context in which IPOPT prints its iteration lines, or (``quiet``) prints nothing: CasADi routes IPOPT's
    output through Python's ``sys.stdout``, so one printing IPOPT instance serves quiet solves too."""
    with _stderr_held():
        if not quiet:
            yield
            return
        with open(os.devnull, "w") as sink, contextlib.redirect_stdout(sink):
            yield
