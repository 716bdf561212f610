"""Team learners: the robot beside a simulated human, or robot and human together.

Every team learner is a :class:`~hrc_asp.policies.learner.Learner` whose budget is
environment steps (``learner.learn(steps=...)``), whose episode log holds one
:class:`~hrc_asp.policies.team.records.TeamEpisodeRecord` per finished team episode, and whose
policy acts through :meth:`Policy.act <hrc_asp.policies.base.Policy.act>` on the robot's
observation and mask, beside the simulated human's ``HumanModel.choose``:

- :mod:`~hrc_asp.policies.team.ppo`: ``robot-ppo`` and ``pair-ppo`` (MaskablePPO; imports
  torch and Stable-Baselines3, so it is not imported here);
- :mod:`~hrc_asp.policies.team.baselines`: ``robot-greedy`` and ``robot-random``;
- :mod:`~hrc_asp.policies.team.evaluate`: evaluation episodes and saved team policies;
- :mod:`~hrc_asp.policies.team.vec_env`, :mod:`~hrc_asp.policies.team.callbacks`: the
  vector environments and the callbacks the PPO learners train with.
"""

from __future__ import annotations

from hrc_asp.policies.team.baselines import GreedyRobotPolicy, RobotGreedy, RobotRandom
from hrc_asp.policies.team.evaluate import (
    HRC_MODES,
    ROBOT_POLICIES,
    human_alone_episode,
    load_team_policy,
    play_team_episode,
    robot_policy,
)
from hrc_asp.policies.team.records import TeamEpisodeRecord

__all__ = [
    "HRC_MODES",
    "ROBOT_POLICIES",
    "GreedyRobotPolicy",
    "RobotGreedy",
    "RobotRandom",
    "TeamEpisodeRecord",
    "human_alone_episode",
    "load_team_policy",
    "play_team_episode",
    "robot_policy",
]
