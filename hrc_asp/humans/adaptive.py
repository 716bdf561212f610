"""A human who usually adapts to the robot's plan and sometimes ignores it.

The human adaptability model of Nikolaidis, Hsu and Srinivasa (2017, *Human-robot mutual
adaptation in collaborative tasks: Models and experiments*, International Journal of Robotics
Research 36(5-7), 618-634) describes a human partner by its adaptability ``alpha`` in
``[0, 1]``: when the robot's plan differs from the human's own, the human switches to the
robot's plan with probability ``alpha`` and keeps its own with probability ``1 - alpha``.

In the team assembly the plans meet at one point: both agents pick the same task. The
adaptive human is the fatigued human (:class:`~hrc_asp.humans.builtin.FatiguedHuman`: same
fatigue, durations, judging and rule for resting) who sees the robot's action first
(:attr:`Decision.robot_plan`, given by ``RobotAssist-v0`` and the team episodes of
:mod:`hrc_asp.policies.team.evaluate`). Its choice at a decision is:

1. ``c``, the fatigued human's choice (rest, or the quickest task that breaks no rule);
2. if ``robot_plan`` is a task (not WAIT, not None) equal to ``c`` and the human has an
   alternative, then with probability ``alpha`` (option ``adaptability``) the human leaves
   the task to the robot and takes the alternative: its quickest wanted task among the other
   valid tasks (:func:`~hrc_asp.humans.base.quickest_wanted_task` with ``c`` masked out),
   or WAIT when WAIT is valid and no other task is;
3. otherwise (no plan seen, another plan, no alternative, or with probability
   ``1 - alpha``) it keeps ``c``: it ignores the robot's plan, takes the task, and the robot,
   losing the pick, decides again (``conflict_rule`` ``"redecide"``).

In :class:`~hrc_asp.mdp.team.TeamAssembly` WAIT is valid for an idle human only while a task
is in progress, so when both agents are idle the human adapts only if it has another task.

Random draws: one uniform ``u = rng.random()`` from the generator given to
:meth:`~hrc_asp.humans.base.HumanModel.reset`, drawn only in step 2 (the robot planned the
human's task and an alternative exists) and only when ``0 < alpha < 1``; the human adapts
when ``u < alpha``. No other decision draws, so a seed fixes every choice. ``adaptability``
0 never draws and is the fatigued human exactly (the environment's generator, which also
draws stochastic task times, is left as the fatigued human leaves it); 1 never draws and
always leaves a planned task to the robot when it can.

The human cannot tell whether the robot's action is valid for the robot: an invalid robot
action that an environment replaces by WAIT (``invalid_action="penalize"``) is still a plan
the human may adapt to.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, ClassVar

import numpy as np

from hrc_asp.errors import ConfigurationError
from hrc_asp.humans.base import Decision, one_hot, quickest_wanted_task
from hrc_asp.humans.builtin import FatiguedHuman
from hrc_asp.problem.model import AssemblyProblem


def alternative_to(problem: AssemblyProblem, decision: Decision, action: int) -> int | None:
    """The human's choice if it leaves task ``action`` to the robot; None: no alternative.

    The quickest wanted task among the other valid tasks (else the quickest of them), else
    WAIT when WAIT is valid.
    """
    mask = decision.action_mask.copy()
    mask[action] = False
    choice = quickest_wanted_task(problem, replace(decision, action_mask=mask))
    if choice == decision.wait and not mask[decision.wait]:
        return None
    return choice


class AdaptiveHuman(FatiguedHuman):
    """The fatigued human who leaves a task the robot plans to take to the robot, with
    probability ``adaptability`` (Nikolaidis, Hsu and Srinivasa 2017).

    See :mod:`hrc_asp.humans.adaptive` for the rule and when it draws.
    Options: the fatigued human's and ``adaptability`` (alpha in [0, 1], default 0.7).
    """

    name: ClassVar[str] = "adaptive"
    defaults: ClassVar[dict[str, Any]] = {**FatiguedHuman.defaults, "adaptability": 0.7}

    def __init__(self, problem: AssemblyProblem, **options: Any) -> None:
        # FatiguedHuman checks every option as a finite number >= 0 (adaptability too).
        super().__init__(problem, **options)
        alpha = self.options["adaptability"]
        if alpha > 1:
            raise ConfigurationError(f"human model {self.name!r}: option 'adaptability' is a "
                                     f"probability in [0, 1], got {alpha!r}")

    @property
    def adaptability(self) -> float:
        """Alpha: the probability of leaving a task the robot plans to take to the robot."""
        return self.options["adaptability"]

    def _choices(self, decision: Decision) -> tuple[int, int | None]:
        """The fatigued human's choice and the alternative it takes with probability alpha
        (None: it keeps its choice)."""
        choice = FatiguedHuman.choose(self, decision)
        plan = decision.robot_plan
        if plan is None or plan == decision.wait or plan != choice:
            return choice, None  # no plan seen, the robot waits, or no conflict
        return choice, alternative_to(self.problem, decision, choice)  # None: nothing else

    def choose(self, decision: Decision) -> int:
        choice, alternative = self._choices(decision)
        if alternative is None:
            return choice
        alpha = self.options["adaptability"]
        if alpha == 1.0 or (alpha > 0.0 and self.rng.random() < alpha):
            return alternative
        return choice

    def choice_probabilities(self, decision: Decision) -> np.ndarray:
        choice, alternative = self._choices(decision)
        probabilities = one_hot(decision, choice)
        if alternative is not None:
            alpha = self.options["adaptability"]
            probabilities[choice] = 1.0 - alpha
            probabilities[alternative] += alpha
        return probabilities
