"""Exact references: the best wanted sequence and the statistics of all sequences.

The solver's limits are :data:`hrc_asp.solver.limits.MAX_SOLVER_TASKS` and
:data:`~hrc_asp.solver.limits.MAX_LAYER_STATES` (set them there to change them).
"""

from hrc_asp.errors import SolverLimitError
from hrc_asp.solver.dp import Solution, enumerate_sequences, solve
from hrc_asp.solver.limits import check_solver_limits

__all__ = [
    "Solution",
    "SolverLimitError",
    "check_solver_limits",
    "enumerate_sequences",
    "solve",
]
