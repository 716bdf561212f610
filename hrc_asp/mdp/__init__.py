"""Plain-Python dynamics: the single-agent MDP, the team's continuous-time dynamics, the reward.

Both dynamics draw stochastic task times with :mod:`hrc_asp.mdp.times`, check actions and
numbers with :mod:`hrc_asp.mdp.checks` and keep per-state results in :mod:`hrc_asp.mdp.cache`;
the team's options travel as one value, :class:`~hrc_asp.mdp.rules.TeamRules`.

Nothing here imports Gymnasium or PettingZoo; :mod:`hrc_asp.envs` adapts these to them.
"""

from hrc_asp.errors import InvalidActionError
from hrc_asp.mdp.assembly import AssemblyMDP
from hrc_asp.mdp.reward import RewardNormalizer
from hrc_asp.mdp.rules import CONFLICT_RULES, TeamRules
from hrc_asp.mdp.team import AGENTS, HUMAN, ROBOT, TeamAssembly, human_alone

__all__ = [
    "AGENTS",
    "CONFLICT_RULES",
    "HUMAN",
    "ROBOT",
    "AssemblyMDP",
    "InvalidActionError",
    "RewardNormalizer",
    "TeamAssembly",
    "TeamRules",
    "human_alone",
]
