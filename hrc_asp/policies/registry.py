"""The one registry of learners: every name the library, the studies and ``hrc-asp`` know.

An entry names its class as ``"module:Class"`` and is imported on first use, so that
``import hrc_asp`` and the command line's help need neither torch nor Stable-Baselines3. A new
learner is its class (a :class:`~hrc_asp.policies.learner.Learner`) and one line in
:data:`LEARNERS`; the studies, the command line and :func:`~hrc_asp.policies.load_policy` take
it from here.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from hrc_asp.errors import ConfigurationError

if TYPE_CHECKING:
    from hrc_asp.policies.learner import Learner

#: Who a learner trains: the single-agent assembly, the robot beside a simulated human, or the
#: robot and the human together.
Agents = Literal["single", "robot", "pair"]
AGENTS: tuple[str, ...] = ("single", "robot", "pair")


@dataclass(frozen=True)
class LearnerEntry:
    """One registered learner: its name, where its class lives, whom it trains, its cost."""

    name: str
    #: ``"module:Class"``, imported on first use.
    target: str
    agents: Agents
    #: A rank, unique among the entries: larger is slower (a study starts its slowest trials
    #: first; only the order matters, no number of a trial depends on it).
    cost: int
    description: str

    def load(self) -> type[Learner]:
        """The learner class (imported now, if it was not yet)."""
        module, _, attribute = self.target.partition(":")
        cls: type[Learner] = getattr(importlib.import_module(module), attribute)
        if cls.name != self.name:  # a registry typo, caught on first use
            raise RuntimeError(f"{self.target} is named {cls.name!r}, registered as "
                               f"{self.name!r}")
        return cls


_P = "hrc_asp.policies."
LEARNERS: dict[str, LearnerEntry] = {entry.name: entry for entry in (
    LearnerEntry("qlearning", _P + "qlearning:QLearning", "single", 3,
                 "tabular Q-Learning (eq. 5), masked"),
    LearnerEntry("dqn", _P + "dqn:DQN", "single", 6,
                 "Stable-Baselines3 DQN, masked selection, exploration and target max"),
    LearnerEntry("a2c", _P + "a2c:A2C", "single", 8,
                 "A2C with action masks (sb3-contrib MaskablePPO configured as A2C)"),
    LearnerEntry("ppo", _P + "ppo:PPO", "single", 7, "sb3-contrib MaskablePPO"),
    LearnerEntry("rainbow", _P + "rainbow.training:Rainbow", "single", 10,
                 "Rainbow (all six parts), unmasked, invalid actions penalized, as in the "
                 "paper"),
    LearnerEntry("rainbow-masked", _P + "rainbow.training:RainbowMasked", "single", 9,
                 "Rainbow with action masks"),
    LearnerEntry("model-based", _P + "model_based.learner:ModelBased", "single", 4,
                 "Thompson sampling on a learned time model and preference belief, planned "
                 "by DP; the time model learns from the signal its time_signal names"),
    LearnerEntry("model-based-episode", _P + "model_based.episode_learner:EpisodeModelBased",
                 "single", 5,
                 "the model-based learner with its time model learning from each episode's "
                 "total time only, as the paper's learners see it (time_signal = episode)"),
    LearnerEntry("random", _P + "baselines:RandomBaseline", "single", 1,
                 "uniformly random valid action"),
    LearnerEntry("greedy", _P + "baselines:GreedyBaseline", "single", 2,
                 "quickest valid task next"),
    LearnerEntry("robot-random", _P + "team.baselines:RobotRandom", "robot", 1,
                 "uniformly random valid robot action beside the simulated human"),
    LearnerEntry("robot-greedy", _P + "team.baselines:RobotGreedy", "robot", 2,
                 "critical path first, the robot's quicker task on a tie"),
    LearnerEntry("robot-model-based", _P + "team.model_based:RobotModelBased", "robot", 5,
                 "a posterior over the partner's fatigue, rest, rationality and "
                 "adaptability from what the robot observes, planned against by search"),
    LearnerEntry("robot-ppo", _P + "team.ppo:RobotPPO", "robot", 6,
                 "the robot's MaskablePPO on RobotAssist-v0, the human played by its model"),
    LearnerEntry("pair-ppo", _P + "team.ppo:PairPPO", "pair", 7,
                 "one MaskablePPO policy shared by robot and human (PettingZoo env through "
                 "SuperSuit)"),
)}

#: The paper's algorithms: what ``hrc-asp reproduce`` runs by default.
PAPER_ALGORITHMS = ("qlearning", "dqn", "a2c", "rainbow")


def learner_entry(name: str) -> LearnerEntry:
    """The entry called ``name``; a clear error naming the known ones otherwise."""
    try:
        return LEARNERS[name]
    except KeyError:
        raise ConfigurationError(f"unknown algorithm {name!r} (known: "
                                 f"{', '.join(LEARNERS)})") from None


def get_learner(name: str) -> type[Learner]:
    """The learner class called ``name`` (imported on first use); unknown names raise
    :class:`~hrc_asp.errors.ConfigurationError` naming the known ones."""
    return learner_entry(name).load()


def learner_names(agents: Agents | None = None) -> tuple[str, ...]:
    """The registered names, in registry order; only those training ``agents`` if given."""
    if agents is not None and agents not in AGENTS:
        raise ConfigurationError(f"agents must be one of {', '.join(AGENTS)}, got {agents!r}")
    return tuple(name for name, entry in LEARNERS.items()
                 if agents is None or entry.agents == agents)


def slowest_first(names: Iterable[str]) -> list[str]:
    """``names`` by cost, the slowest first (ties keep their order); unknown names raise."""
    return sorted(names, key=lambda name: -learner_entry(name).cost)


__all__ = [
    "AGENTS",
    "LEARNERS",
    "PAPER_ALGORITHMS",
    "Agents",
    "LearnerEntry",
    "get_learner",
    "learner_entry",
    "learner_names",
    "slowest_first",
]
