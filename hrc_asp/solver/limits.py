"""Cheap checks, before any work, that a problem fits the exact solver's limits."""

from __future__ import annotations

import math

from hrc_asp.errors import SolverLimitError
from hrc_asp.problem.graph import maximum_antichain
from hrc_asp.problem.model import AssemblyProblem

MAX_SOLVER_TASKS = 60
MAX_LAYER_STATES = 20_000_000


def check_task_count(problem: AssemblyProblem) -> None:
    """Raise :class:`SolverLimitError` for a problem of more than :data:`MAX_SOLVER_TASKS` tasks
    (done-sets are bit masks in 64-bit integers)."""
    if problem.n_tasks > MAX_SOLVER_TASKS:
        raise SolverLimitError(f"{problem.source}: the exact solver handles at most "
                               f"{MAX_SOLVER_TASKS} tasks, got {problem.n_tasks}")


def check_solver_limits(problem: AssemblyProblem) -> None:
    """Raise :class:`SolverLimitError` now if the exact solver surely cannot handle ``problem``.

    Cheap (no DP): more than :data:`MAX_SOLVER_TASKS` tasks, or so many tasks that can be
    done in any order that some DP layer must exceed :data:`MAX_LAYER_STATES`. With ``a``
    such tasks (a maximum antichain) and ``B`` the tasks below them, every ``B`` plus ``j`` of
    them is a done-set, and each can go on with any of the other ``a - j``: building the next
    layer needs at least ``C(a, j) * (a - j)`` candidate states. Passing this check does not
    promise that the solve fits; the DP still checks every layer before building it.
    """
    check_task_count(problem)
    a = len(maximum_antichain(problem.prerequisite_masks))
    needed = max(math.comb(a, j) * (a - j) for j in range(a))
    if needed > MAX_LAYER_STATES:
        raise SolverLimitError(
            f"{problem.source}: {a} tasks can be done in any order, so a DP layer would be "
            f"built from at least {needed:,} candidate states (limit {MAX_LAYER_STATES:,}); "
            f"the exact solver cannot handle this problem")
