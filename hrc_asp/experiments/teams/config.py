"""What the team study runs: the problem, the human model beside the robot, seeds, budgets
and the team's rules."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from hrc_asp.experiments.config import TeamStudyConfig
from hrc_asp.experiments.teams.trial import HRCTrial

#: Seconds the exact team optimum may search (past it: the best found, not proven optimal).
OPTIMUM_TIME_LIMIT = 60.0


@dataclass(frozen=True, kw_only=True)
class HRCStudyConfig(TeamStudyConfig):
    """The team study (``hrc-asp hrc-study``): the five teams beside one human model.

    :param human_model: a registered human model or ``module:Class`` (None: the problem's
        ``[human]`` model).
    :param human_options: the model's parameters.
    :param joint_steps: the pair's training steps (of all agent slots together).
    """

    budgets: ClassVar[tuple[str, ...]] = ("robot_steps", "joint_steps", "episodes")

    human_model: str | None = None
    human_options: dict[str, Any] = field(default_factory=dict)
    joint_steps: int = 100_000

    def trial(self, seed: int) -> HRCTrial:
        """The trial of one seed."""
        return HRCTrial(seed=seed, problem=self.problem, human_model=self.human_model,
                        human_options=self.human_options, rules=self.rules,
                        robot_steps=self.robot_steps, joint_steps=self.joint_steps,
                        episodes=self.episodes)

    def trials(self) -> list[HRCTrial]:
        """One trial per seed."""
        return [self.trial(seed) for seed in self.seeds]
