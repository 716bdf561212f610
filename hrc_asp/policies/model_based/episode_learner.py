"""The model-based learner on the paper's time signal, registered beside the default one.

``model-based-episode`` is :class:`~hrc_asp.policies.model_based.learner.ModelBased` with
``time_signal = "episode"``: its time model reads each episode's total time only, as the
paper's learners do, so a study can run it beside ``model-based`` (whose default signal may
be another) and label each run by what it learns from. Same seed, same numbers as
``model-based`` given ``time_signal = "episode"``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any, ClassVar

from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.base import Policy, Progress, TrainResult
from hrc_asp.policies.model_based.learner import ModelBased, ModelBasedPolicy
from hrc_asp.policies.telemetry import Telemetry

#: The one time signal of ``model-based-episode``.
EPISODE_SIGNAL = "episode"


class EpisodeModelBasedPolicy(ModelBasedPolicy):
    """A :class:`ModelBasedPolicy` saved under ``model-based-episode`` (the same files)."""

    algorithm: ClassVar[str] = "model-based-episode"


class EpisodeModelBased(ModelBased):
    """The model-based learner that learns task times from each episode's total only."""

    name: ClassVar[str] = "model-based-episode"
    policy_class: ClassVar[type[Policy]] = EpisodeModelBasedPolicy
    defaults: ClassVar[dict[str, Any]] = {**ModelBased.defaults, "time_signal": EPISODE_SIGNAL}

    @classmethod
    def check_hyperparameters(cls, hyperparameters: Mapping[str, Any]) -> None:
        if hyperparameters["time_signal"] != EPISODE_SIGNAL:
            raise ConfigurationError(f"{cls.name}: time_signal is {EPISODE_SIGNAL!r} by "
                                     f"definition, got {hyperparameters['time_signal']!r} "
                                     f"(use {ModelBased.name} for another signal)")
        super().check_hyperparameters(hyperparameters)

    def _learn(self, budget: int, progress: Progress | None,
               telemetry: Telemetry | None) -> TrainResult:
        result = super()._learn(budget, progress, telemetry)
        mb = result.policy
        assert isinstance(mb, ModelBasedPolicy)
        policy = EpisodeModelBasedPolicy(mb.costs, mb.prereq, mb.risk,
                                         found_wanted=mb.found_wanted,
                                         max_states=mb.max_states, beam_width=mb.beam_width)
        return replace(result, algorithm=self.name, policy=policy)


__all__ = ["EPISODE_SIGNAL", "EpisodeModelBased", "EpisodeModelBasedPolicy"]
