"""What every study's configuration shares: its seeds and budgets, checked once.

Each study's configuration (``paper``, ``scaling``, ``teams``, ``cross_play``, ``tuning``) is a
frozen, keyword-only dataclass derived from :class:`StudyConfigBase`, which holds the seeds and
the episodes of a trial and checks them, and every other field the study names in
:attr:`~StudyConfigBase.budgets`, as positive integers. The two team studies (the five teams of
``hrc-asp hrc-study`` and ``hrc-asp cross-play``) share :class:`TeamStudyConfig` besides: the
problem, the robot's training steps and the team's rules, and their record form.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

from hrc_asp.checks import check_integer
from hrc_asp.errors import ConfigurationError
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.seeding import check_seeds


def check_study_seeds(seeds: tuple[int, ...]) -> None:
    """Refuse an empty list of seeds or a seed out of range (a
    :class:`~hrc_asp.errors.ConfigurationError` naming the first bad one)."""
    if not seeds:
        raise ConfigurationError("at least one seed is needed")
    check_seeds(seeds)


@dataclass(frozen=True, kw_only=True)
class StudyConfigBase:
    """The seeds a study runs and its budgets.

    :param seeds: the trial seeds (one trial per seed and whatever else the study crosses).
    :param episodes: the episodes of a trial: training episodes of a learner, or evaluation
        episodes of a team.
    """

    #: The fields that are budgets: each a positive integer.
    budgets: ClassVar[tuple[str, ...]] = ("episodes",)

    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    episodes: int = 10_000

    def __post_init__(self) -> None:
        check_study_seeds(self.seeds)
        for name in self.budgets:
            check_integer(getattr(self, name), name, 1)


@dataclass(frozen=True, kw_only=True)
class TeamStudyConfig(StudyConfigBase):
    """What the team studies share: the problem, the robot's training budget in environment
    steps, the team's rules, and evaluation episodes per seed (20 by default).

    :param problem: a built-in problem's name or a TOML file.
    :param robot_steps: the robot's training steps on ``RobotAssist-v0``.
    :param rules: the team dynamics' rules (:class:`~hrc_asp.mdp.rules.TeamRules`).
    """

    budgets: ClassVar[tuple[str, ...]] = ("robot_steps", "episodes")

    episodes: int = 20
    problem: str = "airplane"
    robot_steps: int = 50_000
    rules: TeamRules = field(default_factory=TeamRules)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.rules, TeamRules):
            raise ConfigurationError(f"rules must be a TeamRules, got {self.rules!r}")

    def as_dict(self) -> dict[str, Any]:
        """The configuration as JSON-ready data, the rules' fields beside the others (the
        study record's ``config``)."""
        facts = dataclasses.asdict(self)
        rules = facts.pop("rules")
        return {**facts, **rules}


__all__ = ["StudyConfigBase", "TeamStudyConfig", "check_study_seeds"]
