"""What a tuning study searches: one learner on one problem and setting, the budget of a trial
(episodes, once per seed) and of the study (complete trials, a timeout); its files."""

from __future__ import annotations

import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.config import StudyConfigBase
from hrc_asp.policies.registry import learner_entry
from hrc_asp.policies.training import SETTINGS
from hrc_asp.seeding import check_seeds, seeds_text

STUDY_FILE = "study.log"
TRIALS_FILE = "trials.csv"
BEST_FILE = "best.toml"
#: The study's user attribute holding what it was made with (a resumed run must match it).
FACTS_ATTR = "hrc_asp_tune"


@dataclass(frozen=True, kw_only=True)
class TuneConfig(StudyConfigBase):
    """One search: a learner, a problem and setting, the training budget of a trial (its
    ``episodes``, once per seed of ``seeds``).

    :param trials: complete trials wanted in all (a resumed study counts its earlier ones).
    :param seed: the sampler's.
    :param timeout: seconds for this run: no new trial starts after it.
    """

    budgets: ClassVar[tuple[str, ...]] = ("episodes", "trials")

    algorithm: str = field(kw_only=False)
    seeds: tuple[int, ...] = (0, 1, 2)
    problem: str = "airplane"
    stochastic: bool = False
    trials: int = 20
    seed: int = 0
    timeout: float | None = None

    def __post_init__(self) -> None:
        learner_entry(self.algorithm)  # an unknown name raises
        super().__post_init__()
        check_seeds((self.seed,))
        if self.timeout is not None and not self.timeout > 0:
            raise ConfigurationError(f"timeout must be a positive number of seconds, got "
                                     f"{self.timeout!r}")

    @property
    def setting(self) -> str:
        return SETTINGS[1] if self.stochastic else SETTINGS[0]

    @property
    def study_name(self) -> str:
        return f"{self.algorithm}-{self.setting}"


def command_of(config: TuneConfig, out: Path) -> str:
    """The ``hrc-asp tune`` command line that runs ``config`` into ``out``."""
    words = ["hrc-asp", "tune", config.algorithm, "--problem", config.problem]
    if config.stochastic:
        words.append("--stochastic")
    words += ["--episodes", str(config.episodes), "--seeds", seeds_text(config.seeds),
              "--trials", str(config.trials), "--seed", str(config.seed), "--out", str(out)]
    return shlex.join(words)
