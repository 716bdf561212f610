"""The built-in human models: the paper's preference-only human and a fatigued human."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from hrc_asp.checks import check_number
from hrc_asp.errors import ConfigurationError
from hrc_asp.humans.base import (
    Decision,
    FinishedAssembly,
    HumanModel,
    Pruning,
    one_hot,
    quickest_wanted_task,
)
from hrc_asp.humans.fatigue import (
    fatigue_after_rest,
    fatigue_after_work,
    over_limit,
    slowed_duration,
)


class PreferenceHuman(HumanModel):
    """The paper's user: never tires; an assembly is unwanted when it breaks a preference rule.

    Simulated, this human takes the quickest task that breaks no preference rule.
    """

    name: ClassVar[str] = "preference"

    def choose(self, decision: Decision) -> int:
        return quickest_wanted_task(self.problem, decision)

    def choice_probabilities(self, decision: Decision) -> np.ndarray:
        return one_hot(decision, PreferenceHuman.choose(self, decision))


class FatiguedHuman(HumanModel):
    """A human who tires with each task's ergonomic load and recovers while idle.

    Fatigue follows :mod:`hrc_asp.humans.fatigue` (Jaber and Neumann 2010). An assembly is
    unwanted when it breaks a preference rule or the human's fatigue passed ``fatigue_limit``.
    Simulated, this human rests (WAIT) while the robot works once fatigue reaches
    ``rest_threshold``, and otherwise takes the quickest task that breaks no preference rule.

    Options: ``fatigue_rate`` (lambda at load 1, per time unit), ``recovery_rate`` (mu, per
    time unit), ``slowdown`` (relative extra time at fatigue 1), ``fatigue_limit`` and
    ``rest_threshold`` (fatigue levels in [0, 1]).
    """

    name: ClassVar[str] = "fatigued"
    defaults: ClassVar[dict[str, Any]] = {
        "fatigue_rate": 0.02,
        "recovery_rate": 0.05,
        "slowdown": 0.5,
        "fatigue_limit": 0.4,
        "rest_threshold": 0.3,
    }
    #: Fatigue only slows this human (``slowdown >= 0``, fatigue in [0, 1)); its state is the
    #: fatigue; its verdict is the preference rules and the fatigue limit.
    pruning: ClassVar[Pruning] = Pruning(never_quicker=True, dominance=True,
                                         fatigue_verdict=True)

    def __init__(self, problem, **options: Any) -> None:
        super().__init__(problem, **options)
        for key in self.defaults:
            self.options[key] = check_number(self.options[key],
                                             f"human model {self.name!r}: option {key!r}", 0)
        for key in ("fatigue_limit", "rest_threshold"):
            if self.options[key] > 1:
                raise ConfigurationError(f"human model {self.name!r}: option {key!r} is a fatigue "
                                         f"level in [0, 1], got {self.options[key]!r}")
        self._loads = problem.ergonomic_loads
        self._fatigue = 0.0

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self._fatigue = 0.0

    @property
    def fatigue(self) -> float:
        return self._fatigue

    def duration(self, action: int, nominal: float) -> float:
        return slowed_duration(nominal, self._fatigue, self.options["slowdown"])

    def work(self, action: int, dt: float) -> None:
        self._fatigue = fatigue_after_work(self._fatigue, self._loads[action],
                                           self.options["fatigue_rate"], dt)

    def rest(self, dt: float) -> None:
        self._fatigue = fatigue_after_rest(self._fatigue, self.options["recovery_rate"], dt)

    @property
    def fatigue_limit(self) -> float:
        return self.options["fatigue_limit"]

    def fatigue_after_task(self, action: int, nominal: float, fatigue: float) -> float:
        options = self.options
        duration = slowed_duration(nominal, fatigue, options["slowdown"])
        return fatigue_after_work(fatigue, self._loads[action], options["fatigue_rate"],
                                  duration)

    def fatigue_after_idle(self, fatigue: float, dt: float) -> float:
        return fatigue_after_rest(fatigue, self.options["recovery_rate"], dt)

    def judge(self, assembly: FinishedAssembly) -> bool:
        return super().judge(assembly) or over_limit(assembly.peak_fatigue, self.fatigue_limit)

    def choose(self, decision: Decision) -> int:
        mask = decision.action_mask
        if (self._fatigue >= self.options["rest_threshold"] and decision.robot_busy
                and mask[decision.wait]):
            return decision.wait
        return quickest_wanted_task(self.problem, decision)

    def choice_probabilities(self, decision: Decision) -> np.ndarray:
        return one_hot(decision, FatiguedHuman.choose(self, decision))
