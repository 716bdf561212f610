"""Choosing the exact method: the DP when its memory estimate fits the budget, else CP-SAT."""

from __future__ import annotations

from hrc_asp.checks import check_integer
from hrc_asp.errors import ConfigurationError, SolverLimitError
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.solver.cpsat import DEFAULT_TIME_LIMIT, ReferenceSolution, solve_cpsat
from hrc_asp.solver.dp import Solution, solve
from hrc_asp.solver.limits import (
    DEFAULT_MEMORY_LIMIT,
    check_solver_limits,
    check_task_count,
    estimate_dp,
)

METHODS = ("auto", "dp", "cp-sat")


def choose_method(problem: AssemblyProblem, method: str = "auto",
                  memory_limit: int = DEFAULT_MEMORY_LIMIT) -> str:
    """``"dp"`` or ``"cp-sat"``: the DP when :func:`~hrc_asp.solver.limits.estimate_dp` says it
    fits ``memory_limit`` bytes (or it is asked for), else CP-SAT.

    Asking for ``"dp"`` on a problem whose estimate does not fit raises
    :class:`SolverLimitError` before any DP memory is spent.
    """
    if method not in METHODS:
        raise ConfigurationError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    check_integer(memory_limit, "memory_limit", 1, what="a positive number of bytes")
    if method == "cp-sat":
        return method
    check_task_count(problem)
    try:
        check_solver_limits(problem)  # cheap: refuses at once what surely cannot fit
    except SolverLimitError:
        if method == "dp":
            raise
        return "cp-sat"
    estimate = estimate_dp(problem, memory_limit)
    if estimate.fits:
        return "dp"
    if method == "dp":
        raise SolverLimitError(f"{problem.source}: {estimate.reason}; raise the memory limit "
                               f"or use CP-SAT (method 'cp-sat')")
    return "cp-sat"


def reference_from_dp(solution: Solution) -> ReferenceSolution:
    """The DP's answer as a :class:`ReferenceSolution` (optimal; the bound is the time)."""
    found = solution.best_wanted_sequence is not None
    return ReferenceSolution(
        problem=solution.problem, tasks=solution.tasks, time=solution.best_wanted_time,
        sequence=solution.best_wanted_sequence, optimal=True,
        lower_bound=solution.best_wanted_time, method="dp",
        status="optimal" if found else "infeasible", wanted_sequences=solution.wanted_sequences)


def solve_reference(problem: AssemblyProblem | str, *, method: str = "auto",
                    time_limit: float = DEFAULT_TIME_LIMIT,
                    memory_limit: int = DEFAULT_MEMORY_LIMIT, num_workers: int = 0,
                    seed: int = 0, deterministic_limit: float | None = None
                    ) -> ReferenceSolution:
    """The best wanted sequence by the exact DP where it fits ``memory_limit``, else by CP-SAT.

    ``method`` forces one (``"dp"`` or ``"cp-sat"``); ``time_limit`` (seconds), ``num_workers``,
    ``seed`` and ``deterministic_limit`` are CP-SAT's (see
    :func:`~hrc_asp.solver.cpsat.solve_cpsat`). The DP's answer is the one
    ``solve(problem, max_sequences=1)`` gives.
    """
    problem = load_problem(problem)
    if choose_method(problem, method, memory_limit) == "dp":
        return reference_from_dp(solve(problem, max_sequences=1))
    return solve_cpsat(problem, time_limit=time_limit, num_workers=num_workers, seed=seed,
                       deterministic_limit=deterministic_limit)
