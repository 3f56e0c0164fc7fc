"""Tasks: what a problem file's ``task`` asks for. One module per task, each with the same two functions:

- ``options(p, design, src, base, cycle)``: the task's ``solver`` mapping validated (defaults filled), with any
  other check the task makes of the problem, raising :class:`~hhv_nlp.schema.ProblemError`. It runs while the
  problem file is read, so it imports no solver.
- ``run(problem, quiet)``: solve a validated :class:`~hhv_nlp.problem.Problem`; returns (Results, figure writer).
  Solvers are imported here, on use.

A task whose evaluations run in parallel sets ``PARALLEL = True``: ``hhv-nlp solve --workers / --scheduler`` apply
to it (``problem.solver["workers"]`` and ``problem.solver["scheduler"]``) and are refused for the others.

A new task is a new module and a line in :data:`TASKS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hhv_nlp.tasks import (
    acceleration,
    benchmark,
    codesign,
    dp,
    gradeability,
    pipeline,
    sequential_design,
    simulate,
)


@dataclass(frozen=True)
class Task:
    name: str
    options: Callable[..., dict]
    run: Callable[[Any, bool], tuple]
    parallel: bool = False  # solve --workers / --scheduler apply (module docstring)


TASKS: dict[str, Task] = {m.NAME: Task(m.NAME, m.options, m.run, getattr(m, "PARALLEL", False))
                          for m in (simulate, acceleration, gradeability, dp, benchmark, sequential_design, pipeline,
                                    codesign)}
