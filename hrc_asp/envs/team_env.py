"""What the two team environments share: their options, their team and what they read of it.

The PettingZoo environment (:class:`hrc_asp.envs.hrc_assembly_v0.parallel_env`) and
``RobotAssist-v0`` (:class:`hrc_asp.envs.robot_assist.RobotAssistEnv`) are one
:class:`~hrc_asp.mdp.team.TeamAssembly` seen through one
:class:`~hrc_asp.envs.team_observation.TeamObservation`; :class:`TeamEnvBase` builds both from
the options they take alike, and answers what they answer alike. Each adds its step limit
(PettingZoo's ``max_cycles``, Gymnasium's ``max_steps``) and its API.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from hrc_asp.envs.formats import observation_space_for
from hrc_asp.envs.options import (
    TEAM_INVALID_ACTIONS,
    check_invalid_action,
    check_invalid_penalty,
    check_render_mode,
    team_for,
)
from hrc_asp.envs.team_observation import TeamObservation, render_team
from hrc_asp.errors import ConfigurationError
from hrc_asp.humans import HumanModel
from hrc_asp.mdp.reward import RewardNormalizer
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.wrappers import FORMATS, check_observation_format


class TeamEnvBase:
    """A team environment's options checked, its team built, and its shared read-outs.

    :param default_format: the environment's ``observation_format`` when none is given.
    The other arguments are those of both environments (see their docstrings).
    """

    metadata: ClassVar[dict[str, Any]]
    #: The format's observation space around the team's vector (the same for both agents).
    _space: spaces.Space

    def __init__(
        self,
        problem: AssemblyProblem | str,
        default_format: str,
        *,
        human_model: str | type[HumanModel] | HumanModel | None = None,
        human_options: dict[str, Any] | None = None,
        rules: TeamRules | None = None,
        invalid_action: str = "penalize",
        invalid_penalty: float = -1.0,
        observation_format: str | None = None,
        ragged_info: bool = False,
        render_mode: str | None = None,
    ) -> None:
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.invalid_action = check_invalid_action(invalid_action, TEAM_INVALID_ACTIONS)
        self.invalid_penalty = check_invalid_penalty(invalid_penalty)
        self.observation_format = check_observation_format(observation_format, default_format)
        self.ragged_info = bool(ragged_info)
        self.team = team_for(problem, human_model, human_options, rules)
        self.problem = self.team.problem
        self._view = TeamObservation(self.team)
        n_actions = self.problem.n_tasks + 1
        self._space = observation_space_for(self.observation_format, self._view.space, n_actions)
        #: Where a Dict observation holds the vector and the mask (None: the vector alone).
        self._keys = FORMATS[self.observation_format].keys
        self._action_space = spaces.Discrete(n_actions)
        self._rng = np.random.default_rng()  # the team's; seeded by reset(seed=...)
        self._steps = 0  # team steps of this episode
        self._last = False  # the episode's last step was taken (every action is then valid)

    @property
    def human(self) -> HumanModel:
        return self.team.human

    @property
    def rules(self) -> TeamRules:
        """The team dynamics' rules."""
        return self.team.rules

    @property
    def normalizer(self) -> RewardNormalizer:
        """The eq. 16 normalizer, whose history spans episodes; assign one to several
        environments to share it."""
        return self.team.normalizer

    @normalizer.setter
    def normalizer(self, normalizer: RewardNormalizer) -> None:
        if not isinstance(normalizer, RewardNormalizer):
            raise ConfigurationError(f"normalizer must be a RewardNormalizer, got {normalizer!r}")
        self.team.normalizer = normalizer

    def schedule(self) -> dict[str, list[tuple[int, float, float]]]:
        """Each agent's tasks so far as ``(task id, start, end)`` (valid until the next reset)."""
        return self.team.schedule()

    def sequence(self) -> list[int]:
        """The task ids started so far, in start order (valid until the next reset)."""
        return self.problem.ids_of(self.team.started)

    def render(self) -> str | np.ndarray | None:
        """A text Gantt chart (``ansi``; printed for ``human``) or its picture (``rgb_array``)
        of the schedule so far."""
        return render_team(self.team, self.render_mode)


__all__ = ["TeamEnvBase"]
