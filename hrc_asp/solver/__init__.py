"""Exact references: the best wanted sequence and the statistics of all sequences."""

from hrc_asp.errors import SolverLimitError
from hrc_asp.solver.dp import Solution, enumerate_sequences, solve
from hrc_asp.solver.limits import MAX_LAYER_STATES, MAX_SOLVER_TASKS, check_solver_limits

__all__ = [
    "MAX_LAYER_STATES",
    "MAX_SOLVER_TASKS",
    "Solution",
    "SolverLimitError",
    "check_solver_limits",
    "enumerate_sequences",
    "solve",
]
