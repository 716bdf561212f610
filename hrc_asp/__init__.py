"""hrc-asp: assembly sequence planning with reinforcement learning and human-robot collaboration.

Importing the package registers the Gymnasium environments ``hrc_asp/AssemblySequence-v0`` and
``hrc_asp/RobotAssist-v0``; the PettingZoo team environment is ``hrc_asp.envs.hrc_assembly_v0``.
:func:`train` trains any registered learner by name (``hrc_asp.policies.registry``); the
learning libraries are imported only then.
"""

from hrc_asp.envs import register_envs
from hrc_asp.errors import HrcAspError, InvalidActionError, ProblemError, ProblemWarning
from hrc_asp.mdp import AssemblyMDP, RewardNormalizer, TeamRules
from hrc_asp.policies.training import train
from hrc_asp.problem import (
    AdjacentRule,
    AssemblyProblem,
    BeforeRule,
    Correction,
    PositionRule,
    RobotSpec,
    Task,
    builtin_problems,
    generate,
    load_problem,
    parse_problem,
    problem_to_toml,
)
from hrc_asp.solver import (
    BestResponse,
    Solution,
    SolverLimitError,
    TeamSolution,
    enumerate_sequences,
    solve,
    solve_best_response,
    solve_team,
)

__version__ = "0.1.0"

register_envs()

__all__ = [
    "AdjacentRule",
    "AssemblyMDP",
    "AssemblyProblem",
    "BeforeRule",
    "BestResponse",
    "Correction",
    "HrcAspError",
    "InvalidActionError",
    "PositionRule",
    "ProblemError",
    "ProblemWarning",
    "RewardNormalizer",
    "RobotSpec",
    "Solution",
    "SolverLimitError",
    "Task",
    "TeamRules",
    "TeamSolution",
    "builtin_problems",
    "enumerate_sequences",
    "generate",
    "load_problem",
    "parse_problem",
    "problem_to_toml",
    "solve",
    "solve_best_response",
    "solve_team",
    "train",
]
