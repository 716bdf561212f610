"""The log-likelihood of the fitted human's parameters on recorded episodes.

Two parts, for a parameter vector:

- the choices: at every decision the log-probability of the recorded choice under the fitted
  human's rule (:func:`~hrc_asp.humans.fitted.choice_log_probabilities`: a Boltzmann choice
  over its times, a soft rule for resting), with the fatigue replayed over the recorded
  timeline by the model's own equations (:func:`~.timeline.replay_fatigue`);
- the durations: each task the human finished took ``nominal * (1 + slowdown * F) / speed``
  times a log-normal error (the log of the ratio is normal with mean 0 and a standard
  deviation ``sigma``, its maximum-likelihood value, at least :data:`SIGMA_FLOOR`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hrc_asp.experiments.fitting.timeline import EpisodeTimeline, fatigue_steps
from hrc_asp.humans.boltzmann import rule_breaks
from hrc_asp.humans.fatigue import fatigue_after_rest, fatigue_after_work
from hrc_asp.humans.fitted import (
    choice_log_probabilities,
    fitted_duration,
)

#: The smallest standard deviation of a duration's log-normal error (0.01 %): deterministic
#: task times would otherwise make the likelihood unbounded. It is kept small so that exact
#: times pin the fatigue parameters: at 1 % the fatigue rate and the slowdown, which act on the
#: durations almost only through their product, drifted to fit the rests (salbp/gunther+hrc,
#: 50 episodes: fatigue rate +17 %, slowdown -13 %).
SIGMA_FLOOR = 1e-4


@dataclass(frozen=True)
class FitData:
    """The decisions of some episodes as arrays: ``D`` decisions over ``N`` tasks (the most
    of any problem; WAIT is column ``N``) and ``K`` observed durations."""

    timelines: tuple[EpisodeTimeline, ...]
    nominal: np.ndarray  # (D, N) eq. 18 times of the valid tasks (1 elsewhere)
    valid: np.ndarray  # (D, N) the tasks the human could start
    breaks: np.ndarray  # (D, N) doing the task next breaks a preference rule
    can_rest: np.ndarray  # (D,) the robot was busy and WAIT valid
    chosen: np.ndarray  # (D,) the recorded choice (N: WAIT)
    duration_rows: np.ndarray  # (K,) the decision that started each finished task
    duration_nominal: np.ndarray  # (K,)
    duration_observed: np.ndarray  # (K,)
    #: Per timeline, :func:`~.timeline.fatigue_steps` with each task's ergonomic load (-1: idle).
    fatigue_steps: tuple[tuple[tuple[float, float, bool], ...], ...]

    @property
    def n_decisions(self) -> int:
        return len(self.chosen)


def fit_data(timelines: Sequence[EpisodeTimeline]) -> FitData:
    """The arrays of ``timelines`` (in their order)."""
    n = max(t.problem.n_tasks for t in timelines)
    decisions = [(t, d) for t in timelines for d in t.decisions]
    shape = (len(decisions), n)
    nominal, valid, breaks = np.ones(shape), np.zeros(shape, bool), np.zeros(shape, bool)
    can_rest, chosen = np.zeros(len(decisions), bool), np.zeros(len(decisions), np.int64)
    for row, (timeline, d) in enumerate(decisions):
        tasks = list(d.tasks)
        nominal[row, tasks] = d.nominal
        valid[row, tasks] = True
        breaks[row, tasks] = rule_breaks(timeline.problem, d.decision(timeline.problem.n_tasks),
                                         tasks)
        can_rest[row] = d.robot_busy and d.can_wait
        chosen[row] = n if d.chosen == timeline.problem.n_tasks else d.chosen
    rows, nominals, observed, offset = [], [], [], 0
    for timeline in timelines:
        for index, t, duration in timeline.durations:
            rows.append(offset + index)
            nominals.append(t)
            observed.append(duration)
        offset += len(timeline.decisions)
    steps = tuple(tuple((-1.0 if a < 0 else t.problem.ergonomic_loads[a], dt, at)
                        for a, dt, at in fatigue_steps(t)) for t in timelines)
    return FitData(tuple(timelines), nominal, valid, breaks, can_rest, chosen,
                   np.array(rows, np.int64), np.array(nominals), np.array(observed), steps)


def fitted_fatigue(data: FitData, fatigue_rate: float, recovery_rate: float) -> np.ndarray:
    """The fitted human's fatigue at every decision of ``data``: what
    :func:`~.timeline.replay_fatigue` gives for it, by the same equations
    (:mod:`hrc_asp.humans.fatigue`, which it works and rests by) called directly (speed)."""
    fatigue: list[float] = []
    record = fatigue.append
    for steps in data.fatigue_steps:
        f = 0.0
        for load, dt, at_decision in steps:
            if load < 0:
                if dt > 0:
                    f = fatigue_after_rest(f, recovery_rate, dt)
            else:
                f = fatigue_after_work(f, load, fatigue_rate, dt)
            if at_decision:
                record(f)
    return np.array(fatigue)


def decision_log_probabilities(data: FitData, fatigue: np.ndarray,
                               p: dict[str, float]) -> np.ndarray:
    """Every action's log-probability at every decision of ``data`` under parameters ``p``
    (with ``fatigue`` at each decision), ``(D, N + 1)``."""
    durations = fitted_duration(data.nominal, fatigue[:, None], p["slowdown"], p["speed"])
    return choice_log_probabilities(
        durations, data.breaks, data.valid, data.can_rest, fatigue, beta=p["beta"],
        rule_penalty=p["rule_penalty"], rest_threshold=p["rest_threshold"],
        rest_sharpness=p["rest_sharpness"])


def choice_log_likelihoods(data: FitData, fatigue: np.ndarray, p: dict[str, float]) -> np.ndarray:
    """The log-probability of each recorded choice under parameters ``p``."""
    log_p = decision_log_probabilities(data, fatigue, p)
    return log_p[np.arange(data.n_decisions), data.chosen]


def duration_log_likelihood(data: FitData, fatigue: np.ndarray,
                            p: dict[str, float]) -> tuple[float, float]:
    """The durations' log-likelihood under ``p`` with the best ``sigma``, and that sigma."""
    if not len(data.duration_rows):
        return 0.0, SIGMA_FLOOR
    predicted = fitted_duration(data.duration_nominal, fatigue[data.duration_rows],
                                p["slowdown"], p["speed"])
    observed = data.duration_observed
    residual = np.log(observed) - np.log(predicted)
    sigma = max(math.sqrt(float(np.mean(residual ** 2))), SIGMA_FLOOR)
    k = len(residual)
    value = (-float(np.log(observed).sum()) - k * (math.log(sigma) + 0.5 * math.log(2 * math.pi))
             - float(np.sum(residual ** 2)) / (2 * sigma ** 2))
    return value, sigma
