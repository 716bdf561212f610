"""Exact references: the best wanted sequence and the statistics of all sequences.

The DP's limits are :data:`hrc_asp.solver.limits.MAX_DP_TASKS`,
:data:`~hrc_asp.solver.limits.MAX_LAYER_STATES` and a memory budget checked by
:func:`~hrc_asp.solver.limits.estimate_dp` before it runs; beyond them the bounded search
(:func:`~hrc_asp.solver.search.solve_bounded`: local search, decomposition bounds, CP-SAT)
gives the best wanted sequence found with a proven bound, for any size, and
:func:`solve_reference` chooses between the two. :func:`solve_team`
(:mod:`hrc_asp.solver.team`) gives the best robot-and-human schedule under the team dynamics,
:func:`solve_best_response` (:mod:`hrc_asp.solver.best_response`) the robot's best decisions
beside a fixed simulated human.
"""

from hrc_asp.errors import SolverLimitError
from hrc_asp.solver.best_response import BestResponse, solve_best_response
from hrc_asp.solver.cpsat import ReferenceSolution, solve_cpsat
from hrc_asp.solver.dp import Solution, enumerate_sequences, solve
from hrc_asp.solver.limits import DPEstimate, check_solver_limits, estimate_dp
from hrc_asp.solver.sampling import SampledStats, sample_stats
from hrc_asp.solver.select import choose_method, solve_reference
from hrc_asp.solver.team import TeamSolution, solve_team

__all__ = [
    "BestResponse",
    "DPEstimate",
    "ReferenceSolution",
    "SampledStats",
    "Solution",
    "SolverLimitError",
    "TeamSolution",
    "check_solver_limits",
    "choose_method",
    "enumerate_sequences",
    "estimate_dp",
    "sample_stats",
    "solve",
    "solve_best_response",
    "solve_cpsat",
    "solve_reference",
    "solve_team",
]
