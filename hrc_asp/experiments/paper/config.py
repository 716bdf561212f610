"""What part of the paper's study to run: algorithms x settings x seeds x episodes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hrc_asp.checks import check_integer
from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.config import StudyConfigBase
from hrc_asp.experiments.paper.metrics import WINDOW
from hrc_asp.experiments.paper.trial import Trial
from hrc_asp.policies.registry import (
    PAPER_ALGORITHMS,
    get_learner,
    learner_entry,
    learner_names,
    slowest_first,
)
from hrc_asp.policies.training import SETTINGS


def check_trial_episodes(value: object, name: str) -> int:
    """``value``, if a trial of that many episodes can be reported: the report averages the
    last :data:`~hrc_asp.experiments.paper.metrics.WINDOW` of them."""
    return check_integer(value, name, WINDOW, what=f"an integer of at least {WINDOW} (the "
                                                   f"report averages the last {WINDOW})")


@dataclass(frozen=True, kw_only=True)
class StudyConfig(StudyConfigBase):
    """Which part of the paper's study to run (the whole study by default: the paper's
    algorithms x both settings x 20 seeds x 10 000 episodes).

    :param observe_history: the environment's ``observe_history`` (last task, broken rule).
    :param hyperparameters: over each algorithm's defaults, the same for every algorithm of
        the study; part of each trial's signature.
    """

    seeds: tuple[int, ...] = tuple(range(20))
    algorithms: tuple[str, ...] = PAPER_ALGORITHMS
    settings: tuple[str, ...] = SETTINGS
    problem: str = "airplane"
    observe_history: bool = False
    hyperparameters: dict[str, Any] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_trial_episodes(self.episodes, "episodes")
        for name in self.algorithms:
            if learner_entry(name).agents != "single":  # an unknown name raises too
                raise ConfigurationError(f"{name} is not a single-agent learner; the study "
                                         f"runs {', '.join(learner_names('single'))}")
            # Unknown keys and values of the wrong type raise here, before any trial. (Without
            # overrides there is nothing to check, and the check imports the learner, torch
            # included.)
            if self.hyperparameters:
                get_learner(name).merged_hyperparameters(self.hyperparameters)
        for setting in self.settings:
            if setting not in SETTINGS:
                raise ConfigurationError(f"unknown setting {setting!r} (known: "
                                         f"{', '.join(SETTINGS)})")

    def trials(self) -> list[Trial]:
        """Every trial, the slowest learners' first (so the pool's last trials are short)."""
        return [Trial(a, s, seed, self.episodes, self.problem, dict(self.hyperparameters),
                      self.observe_history)
                for a in slowest_first(self.algorithms) for s in self.settings
                for seed in self.seeds]


#: ``hrc-asp reproduce --quick``: every algorithm of the paper, 3 seeds, 1000 episodes.
QUICK = StudyConfig(seeds=(0, 1, 2), episodes=1000)
