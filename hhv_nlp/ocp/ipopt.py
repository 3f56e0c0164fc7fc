"""IPOPT through CasADi: options, progress output, and status handling.

A solve that does not end in success raises :class:`SolverFailure` carrying IPOPT's status and what it means,
so no caller ever reports a number from a failed solve.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile

import casadi as ca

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


class SolverFailure(RuntimeError):
    """A solver ended without a usable answer; the message carries its status and what it means."""

    def __init__(self, what: str, status: str, iterations: int | None = None, solver: str = "IPOPT"):
        self.status = status
        self.iterations = iterations
        meaning = STATUS_MEANING.get(status, f"see the {solver} documentation")
        it = f" after {iterations} iterations" if iterations is not None else ""
        super().__init__(f"{what}: {solver} status {status}{it}: {meaning}")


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
