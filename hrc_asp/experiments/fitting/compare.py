"""The fitted human beside every preset: how well each predicts the held-out choices.

Each model's probability of every action at a recorded decision is its own
:meth:`~hrc_asp.humans.base.HumanModel.choice_probabilities`, with its fatigue replayed over
the recorded timeline by its own equations (:func:`~.timeline.replayed`) and its own times
for the tasks. A deterministic model gives the recorded choice probability 0 wherever it
would have chosen otherwise, so every model's probabilities are mixed with a lapse: with
probability :data:`LAPSE` the human takes a valid action at random (uniformly), the same for
every model, the fitted one included. The score is the choices' log-likelihood per decision
and the choice accuracy (the share of decisions where the recorded choice is the model's most
probable action, ties sharing the credit); the durations are not part of it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.fitting.fit import FitResult, choice_accuracy
from hrc_asp.experiments.fitting.timeline import EpisodeTimeline, replayed
from hrc_asp.humans.base import HumanModel
from hrc_asp.humans.fitted import FittedHuman
from hrc_asp.humans.registry import make_human

#: The chance that a human takes a valid action at random instead of the model's choice.
LAPSE = 0.01
#: The models the fitted one is compared with: every registered preset of a simulated human.
PRESETS: tuple[str, ...] = (
    "preference", "fatigued", "fatigued-fast", "fatigued-slow", "fatigued-slow-recovery",
    "fatigued-fast-recovery", "boltzmann", "boltzmann-fatigued", "adaptive")


@dataclass(frozen=True)
class ModelScore:
    """One model's score on the held-out choices."""

    model: str
    log_likelihood: float  # per decision, with the lapse
    accuracy: float
    decisions: int

    def as_dict(self) -> dict[str, Any]:
        return {"model": self.model, "log_likelihood": self.log_likelihood,
                "accuracy": self.accuracy, "decisions": self.decisions}


def model_probabilities(model: Any, timelines: Sequence[EpisodeTimeline], *,
                        lapse: float = LAPSE) -> tuple[np.ndarray, np.ndarray]:
    """Every action's probability under ``model`` (a spec, or a function of the problem that
    builds the model) at every decision of ``timelines``, with the lapse, ``(D, N + 1)``
    (WAIT last), and the recorded choices."""
    build = model if callable(model) else (lambda problem: make_human(model, problem))
    n = max(t.problem.n_tasks for t in timelines)
    rows, chosen = [], []
    humans: dict[int, HumanModel] = {}
    for timeline in timelines:
        problem = timeline.problem
        human = humans.get(id(problem))
        if human is None:
            human = humans[id(problem)] = build(problem)
        for recorded in replayed(human, timeline):
            durations = [human.duration(a, t) for a, t in zip(recorded.tasks, recorded.nominal,
                                                             strict=True)]
            decision = recorded.decision(problem.n_tasks, durations)
            p = human.choice_probabilities(decision)
            if p is None:
                raise ConfigurationError(f"human model {human.name!r} does not give its choice "
                                         "probabilities, so it cannot be scored")
            valid = decision.action_mask.astype(np.float64)
            p = (1.0 - lapse) * p + lapse * valid / valid.sum()
            row = np.zeros(n + 1)
            row[:problem.n_tasks] = p[:-1]
            row[n] = p[-1]
            rows.append(row)
            chosen.append(n if recorded.chosen == problem.n_tasks else recorded.chosen)
    return np.array(rows), np.array(chosen, np.int64)


def score(label: str, model: Any, timelines: Sequence[EpisodeTimeline], *,
          lapse: float = LAPSE) -> ModelScore:
    """``model``'s :class:`ModelScore` on ``timelines``."""
    probabilities, chosen = model_probabilities(model, timelines, lapse=lapse)
    with np.errstate(divide="ignore"):
        log_p = np.log(probabilities)
    picked = log_p[np.arange(len(chosen)), chosen]
    return ModelScore(label, float(picked.mean()), choice_accuracy(log_p, chosen), len(chosen))


def compare_models(result: FitResult, timelines: Sequence[EpisodeTimeline] | None = None, *,
                   models: Sequence[str] = PRESETS, lapse: float = LAPSE) -> list[ModelScore]:
    """The fitted model's score and every preset's on ``timelines`` (default: the fit's
    held-out episodes), the fitted model first."""
    timelines = result.heldout if timelines is None else tuple(timelines)
    if not timelines:
        raise ConfigurationError("no held-out episode to compare the models on (holdout 0)")
    scores = [score("fitted", lambda problem: FittedHuman(problem, **result.parameters),
                    timelines, lapse=lapse)]
    scores += [score(name, name, timelines, lapse=lapse) for name in models]
    return scores
