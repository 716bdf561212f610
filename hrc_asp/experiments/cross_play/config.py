"""What a cross-play study runs: the humans robots train beside, the held-out humans, and what
every team study has (problem, seeds, budgets, the team's rules); the record read back."""

from __future__ import annotations

import json
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hrc_asp.errors import ConfigurationError, StudyError
from hrc_asp.experiments.config import TeamStudyConfig
from hrc_asp.experiments.cross_play.humans import (
    DEFAULT_TRAIN_HUMANS,
    HumanSpec,
    default_heldout_humans,
)
from hrc_asp.experiments.cross_play.trial import CrossPlayTrial
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.output import terminal_safe
from hrc_asp.problem.io import load_problem
from hrc_asp.seeding import seeds_text

#: The study record in the run folder.
RECORD = "cross_play.json"


@dataclass(frozen=True, kw_only=True)
class CrossPlayConfig(TeamStudyConfig):
    """The cross-play study (``hrc-asp cross-play``): one robot per seed and training human,
    each evaluated beside every training and held-out human.

    :param train_humans: the humans a robot trains beside (specs or their text).
    :param heldout_humans: humans only evaluated beside (none may be a training human).
    """

    train_humans: tuple[HumanSpec, ...] = DEFAULT_TRAIN_HUMANS
    heldout_humans: tuple[HumanSpec, ...] = field(default_factory=default_heldout_humans)

    def __post_init__(self) -> None:
        super().__post_init__()
        train = tuple(HumanSpec.coerce(s) for s in self.train_humans)
        heldout = tuple(HumanSpec.coerce(s) for s in self.heldout_humans)
        object.__setattr__(self, "train_humans", train)
        object.__setattr__(self, "heldout_humans", heldout)
        if not train:
            raise ConfigurationError("cross-play needs at least one training human")
        seen: set[str] = set()
        for spec in (*train, *heldout):
            if spec.label in seen:
                raise ConfigurationError(f"human spec {spec.label!r} is named twice (a held-out "
                                         "human must not be a training human)")
            seen.add(spec.label)
        problem = load_problem(self.problem)
        for spec in (*train, *heldout):
            spec.check(problem)

    @property
    def evaluated(self) -> tuple[HumanSpec, ...]:
        """Every human the robots are evaluated beside: training humans, then held-out ones."""
        return (*self.train_humans, *self.heldout_humans)

    def trials(self) -> list[CrossPlayTrial]:
        """Per seed: the greedy robot's trial, then one per training human."""
        return [CrossPlayTrial(seed=seed, trained_with=spec, evaluated=self.evaluated,
                               problem=self.problem, robot_steps=self.robot_steps,
                               episodes=self.episodes, rules=self.rules)
                for seed in self.seeds for spec in (None, *self.train_humans)]

    def as_dict(self) -> dict[str, Any]:
        """The configuration as JSON (what :meth:`from_dict` reads back)."""
        return {**super().as_dict(),
                "train_humans": [s.as_dict() for s in self.train_humans],
                "heldout_humans": [s.as_dict() for s in self.heldout_humans]}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CrossPlayConfig:
        """The configuration :meth:`as_dict` wrote."""
        def specs(key: str) -> tuple[HumanSpec, ...]:
            return tuple(HumanSpec(s["model"], tuple(s["options"].items())) for s in data[key])

        return cls(problem=data["problem"], train_humans=specs("train_humans"),
                   heldout_humans=specs("heldout_humans"), seeds=tuple(data["seeds"]),
                   robot_steps=data["robot_steps"], episodes=data["episodes"],
                   rules=TeamRules.from_dict(data))

    def command(self) -> str:
        """The ``hrc-asp`` command line that runs this study."""
        parts = ["hrc-asp", "cross-play", "--problem", self.problem,
                 "--seeds", seeds_text(self.seeds),
                 "--robot-steps", str(self.robot_steps), "--episodes", str(self.episodes)]
        for option, specs in (("--train-human", self.train_humans),
                              ("--heldout-human", self.heldout_humans)):
            for spec in specs:
                parts += [option, spec.label]
        return shlex.join(parts + self.rules.command_arguments())


def read_config(out: Path) -> CrossPlayConfig:
    """The configuration recorded in ``out/cross_play.json``."""
    path = out / RECORD
    try:
        return CrossPlayConfig.from_dict(json.loads(path.read_text(encoding="utf-8"))["config"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise StudyError(f"{terminal_safe(path)}: not a cross-play study's record ({exc})"
                         ) from None
