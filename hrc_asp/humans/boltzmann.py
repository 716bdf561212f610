"""Boltzmann-rational (noisy-rational) humans: task choice by a softmax over the human's cost.

The noisy-rational model of human choice takes each valid action ``a`` with probability

    P(a) = exp(-beta * c(a)) / sum_b exp(-beta * c(b)),

a softmax (Luce-Shepard choice rule) over the human's own cost ``c``, with a rationality
parameter ``beta`` >= 0: ``beta = 0`` chooses uniformly, and as ``beta`` grows the choice
concentrates on the cheapest action. It is the choice model behind maximum-entropy inverse
reinforcement learning (Ziebart, Maas, Bagnell and Dey 2008, *Maximum entropy inverse
reinforcement learning*, AAAI, 1433-1438) and Bayesian inverse planning of human goals
(Baker, Saxe and Tenenbaum 2009, *Action understanding as inverse planning*, Cognition
113(3), 329-349), and the usual model of a human partner in HRI.

Here the human's cost of starting valid task ``a`` now is

    c(a) = d(a) + rule_penalty * [doing a next breaks a preference rule],

where ``d(a)`` is this human's expected time for ``a`` (:attr:`Decision.durations`, eq. 18
with the human model's slowdown) and the rule check is
:meth:`~hrc_asp.problem.model.PreferenceConstraints.breaks`, read as in
:func:`~hrc_asp.humans.base.quickest_wanted_task` (the tasks started so far count as done).
With a large ``beta`` the human takes the quickest task that breaks no rule, as the
preference human does (ties are shared equally instead of going to the lowest index).
The draw comes from the generator given to :meth:`HumanModel.reset`, so a seed fixes it.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from hrc_asp.checks import check_number
from hrc_asp.humans.base import Decision, HumanModel, one_hot
from hrc_asp.humans.builtin import FatiguedHuman
from hrc_asp.problem.model import AssemblyProblem

#: The choice parameters: ``beta`` per time unit of cost, ``rule_penalty`` in time units.
CHOICE_DEFAULTS: dict[str, float] = {"beta": 1.0, "rule_penalty": 100.0}


def valid_tasks(decision: Decision) -> list[int]:
    """The task actions (not WAIT) valid in ``decision``, in index order."""
    mask = decision.action_mask
    return [a for a in range(len(mask) - 1) if mask[a]]


def rule_breaks(problem: AssemblyProblem, decision: Decision, tasks: list[int]) -> np.ndarray:
    """Whether doing each of ``tasks`` next breaks a preference rule (the tasks started so far
    count as done)."""
    rules = problem.constraints
    last = decision.started[-1] if decision.started else -1
    started_mask = 0
    for a in decision.started:
        started_mask |= 1 << a
    return np.array([rules.breaks(a, started_mask, last) for a in tasks], dtype=bool)


def choice_costs(problem: AssemblyProblem, decision: Decision, tasks: list[int],
                 rule_penalty: float) -> np.ndarray:
    """The human's cost ``c(a) = d(a) + rule_penalty * breaks(a)`` of each of ``tasks``."""
    durations = np.array([decision.durations[a] for a in tasks], dtype=np.float64)
    return durations + rule_penalty * rule_breaks(problem, decision, tasks)


def boltzmann_probabilities(costs: np.ndarray, beta: float) -> np.ndarray:
    """The softmax ``exp(-beta c) / sum exp(-beta c)`` (computed from ``c - min c``)."""
    weights = np.exp(-beta * (costs - costs.min()))
    return weights / weights.sum()


def boltzmann_distribution(problem: AssemblyProblem, decision: Decision, beta: float,
                           rule_penalty: float) -> tuple[list[int], np.ndarray]:
    """The valid tasks (index order) and the Boltzmann probability of each (none: no task)."""
    tasks = valid_tasks(decision)
    if not tasks:
        return tasks, np.zeros(0)
    return tasks, boltzmann_probabilities(
        choice_costs(problem, decision, tasks, rule_penalty), beta)


def boltzmann_choice(problem: AssemblyProblem, decision: Decision, beta: float,
                     rule_penalty: float, rng: np.random.Generator) -> int:
    """A valid task drawn from the Boltzmann distribution (WAIT when no task is valid).

    One uniform draw ``u`` from ``rng`` picks the first task whose cumulative probability
    exceeds ``u`` (tasks in index order).
    """
    tasks, probabilities = boltzmann_distribution(problem, decision, beta, rule_penalty)
    if not tasks:
        return decision.wait
    u = rng.random()
    index = int(np.searchsorted(np.cumsum(probabilities), u, side="right"))
    return tasks[min(index, len(tasks) - 1)]


def boltzmann_action_probabilities(problem: AssemblyProblem, decision: Decision, beta: float,
                                   rule_penalty: float) -> np.ndarray:
    """:func:`boltzmann_choice`'s probability of each action (WAIT last: 1 when no task is
    valid, else 0)."""
    tasks, probabilities = boltzmann_distribution(problem, decision, beta, rule_penalty)
    if not tasks:
        return one_hot(decision, decision.wait)
    result = np.zeros(len(decision.action_mask), dtype=np.float64)
    result[tasks] = probabilities
    return result


def _checked_choice_options(model: str, options: dict[str, Any]) -> None:
    for key in CHOICE_DEFAULTS:
        options[key] = check_number(options[key], f"human model {model!r}: option {key!r}", 0)


class BoltzmannHuman(HumanModel):
    """A noisy-rational human who never tires: a softmax over time and broken preferences.

    See :mod:`hrc_asp.humans.boltzmann` for the model and its sources. An assembly is
    unwanted when it breaks a preference rule.

    Options: ``beta`` (rationality, per time unit; 0: uniform among valid tasks) and
    ``rule_penalty`` (the cost, in time units, of a task that breaks a preference rule).
    """

    name: ClassVar[str] = "boltzmann"
    defaults: ClassVar[dict[str, Any]] = dict(CHOICE_DEFAULTS)

    def __init__(self, problem: AssemblyProblem, **options: Any) -> None:
        super().__init__(problem, **options)
        _checked_choice_options(self.name, self.options)

    def choose(self, decision: Decision) -> int:
        return boltzmann_choice(self.problem, decision, self.options["beta"],
                                self.options["rule_penalty"], self.rng)

    def choice_probabilities(self, decision: Decision) -> np.ndarray:
        return boltzmann_action_probabilities(self.problem, decision, self.options["beta"],
                                              self.options["rule_penalty"])


class BoltzmannFatiguedHuman(FatiguedHuman):
    """The fatigued human (:class:`~hrc_asp.humans.builtin.FatiguedHuman`) choosing noisily.

    Fatigue, durations, judging and the decision to rest are the fatigued human's; when it
    does not rest it draws its task as :class:`BoltzmannHuman` does, over its fatigue-slowed
    durations.
    Options: those of both models.
    """

    name: ClassVar[str] = "boltzmann-fatigued"
    defaults: ClassVar[dict[str, Any]] = {**FatiguedHuman.defaults, **CHOICE_DEFAULTS}

    def choose(self, decision: Decision) -> int:
        if FatiguedHuman.choose(self, decision) == decision.wait:  # resting, or no task
            return decision.wait
        return boltzmann_choice(self.problem, decision, self.options["beta"],
                                self.options["rule_penalty"], self.rng)

    def choice_probabilities(self, decision: Decision) -> np.ndarray:
        if FatiguedHuman.choose(self, decision) == decision.wait:  # as choose decides
            return one_hot(decision, decision.wait)
        return boltzmann_action_probabilities(self.problem, decision, self.options["beta"],
                                              self.options["rule_penalty"])
