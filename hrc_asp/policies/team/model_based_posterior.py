"""The robot's posterior over its partner: importance weights over particles of the family
(:mod:`~hrc_asp.policies.team.model_based_family`), updated from what it observes.

Between two robot decisions (a *window*) the robot sees the works started (who, which task,
start and end) and the human's fatigue at both ends; at the end of an assembly the verdict
and the peak fatigue. From the works it rebuilds each of the human's decisions in the window
(the human decides at every team step it is idle: the robot's decision and every completion)
with what the human saw: the valid tasks, the tasks started, whether the robot was busy, the
robot's plan (its action at its decision, WAIT in the steps played through). Each particle,
started at the observed fatigue, predicts its fatigue along the observed work and rest
(:mod:`hrc_asp.humans.fatigue`) and scores

- each choice by its own choice rule (rest at its threshold while the robot works, the
  quickest wanted task left to the robot with its adaptability, or the Boltzmann softmax of
  :mod:`hrc_asp.humans.boltzmann`), mixed with ``noise`` of a uniform choice;
- each of the human's observed durations against its slowed duration (a normal error of
  ``duration_error`` relative, or the rules' ``std_fraction`` under stochastic times);
- the fatigue observed at the window's end (a normal error of ``fatigue_error``);
- the verdict: the rules broken, or the peak above its fatigue limit (mixed with ``noise``).

When the effective sample size falls below half the particles they are resampled
(systematic) and jittered by the Liu-West kernel (shrinkage ``a = sqrt(1 - h^2)``), on a log
scale for the rates, kept inside the prior's bounds; each keeps its choice-model
probabilities (the choice model is summed out exactly, never jittered).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from hrc_asp.humans.adaptive import alternative_to
from hrc_asp.humans.base import Decision, quickest_wanted_task
from hrc_asp.humans.boltzmann import CHOICE_DEFAULTS, boltzmann_probabilities, choice_costs
from hrc_asp.humans.builtin import PreferenceHuman
from hrc_asp.humans.fatigue import fatigue_after_rest, fatigue_after_work, slowed_duration
from hrc_asp.mdp.agents import HUMAN, ROBOT
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import TeamAssembly
from hrc_asp.policies.team.model_based_family import (
    ADAPTIVE,
    BOLTZMANN,
    BOUNDS,
    CHOICE_PRIOR,
    CHOICES,
    FIELDS,
    KINDS,
    LIMIT,
    LOG_FIELDS,
    RATE,
    RECOVERY,
    REST,
    SLOWDOWN,
    sample_prior,
)
from hrc_asp.policies.team.model_based_sim import TeamView
from hrc_asp.problem.model import AssemblyProblem


@dataclass(frozen=True)
class HumanEvent:
    """One decision of the human, rebuilt from the works (durations: eq. 18, unslowed)."""

    clock: float
    decision: Decision
    chosen: int
    quickest: int  # the quickest wanted task (WAIT when none is valid)
    alternative: int | None  # its choice if it leaves ``quickest`` to the robot
    tasks: np.ndarray  # the valid tasks
    nominal: np.ndarray  # their eq. 18 times
    breaks: np.ndarray  # 1 where doing the task next breaks a rule
    duration: float | None  # the observed time of the task it chose


class PartnerPosterior:
    """Weighted particles over the partner family; see the module docstring."""

    def __init__(self, problem: AssemblyProblem, rules: TeamRules | None, particles: int,
                 rng: np.random.Generator, *, noise: float = 0.02,
                 duration_error: float = 0.01, fatigue_error: float = 0.005,
                 jitter: float = 0.1) -> None:
        self.problem = problem
        self.rules = TeamRules() if rules is None else rules
        self.rng = rng
        self.values = sample_prior(particles, rng)
        #: Each particle's choice-model probabilities (log), given what it was shown.
        self.choice_log = np.tile(np.log(CHOICE_PRIOR), (particles, 1))
        self.log_weights = np.zeros(particles)
        self.noise, self.fatigue_error, self.jitter = noise, fatigue_error, jitter
        self.duration_error = self.rules.std_fraction if self.rules.stochastic \
            else duration_error
        self._loads = problem.ergonomic_loads
        # A team of the problem for eq. 18 times (its human is never asked).
        self._calc = TeamAssembly(problem, PreferenceHuman(problem), self.rules)
        self.resamples = 0

    # ------------------------------------------------------------------ summaries
    @property
    def weights(self) -> np.ndarray:
        w = np.exp(self.log_weights - self.log_weights.max())
        return w / w.sum()

    def effective_size(self) -> float:
        w = self.weights
        return float(1.0 / np.sum(w * w))

    @property
    def size(self) -> int:
        return len(self.log_weights)

    def choice_probabilities(self) -> np.ndarray:
        """Each particle's choice-model probabilities, ``(size, len(CHOICES))``."""
        p = np.exp(self.choice_log - self.choice_log.max(axis=1, keepdims=True))
        return p / p.sum(axis=1, keepdims=True)

    def choice_posterior(self) -> np.ndarray:
        """The posterior probability of each choice model."""
        return self.weights @ self.choice_probabilities()

    def kinds(self) -> dict[str, float]:
        """The posterior probability of each kind of choice model."""
        posterior = self.choice_posterior()
        return {name: float(sum(p for p, c in zip(posterior, CHOICES, strict=True)
                                if c.kind == kind)) for kind, name in enumerate(KINDS)}

    def mean(self) -> dict[str, float]:
        """The posterior mean of every field, and of ``adaptability`` and ``beta`` given their
        kinds (NaN where the kind has no mass)."""
        out = dict(zip(FIELDS, (float(v) for v in self.weights @ self.values), strict=True))
        posterior = self.choice_posterior()
        for name, kind in (("adaptability", ADAPTIVE), ("beta", BOLTZMANN)):
            mass = [(p, c.value) for p, c in zip(posterior, CHOICES, strict=True)
                    if c.kind == kind]
            total = sum(p for p, _ in mass)
            out[name] = sum(p * v for p, v in mass) / total if total > 0 else math.nan
        return out

    def sample(self, count: int, rng: np.random.Generator,
               choice: int | None = None) -> list[tuple[int, int]]:
        """``count`` partners drawn by weight: ``(particle, choice model)`` pairs; with
        ``choice``, all of that choice model (particles drawn by their weight given it)."""
        choices = self.choice_probabilities()
        if choice is not None:
            given = self.weights * choices[:, choice]
            index = rng.choice(self.size, size=count, p=given / given.sum())
            return [(int(i), choice) for i in index]
        index = rng.choice(self.size, size=count, p=self.weights)
        return [(int(i), int(rng.choice(len(CHOICES), p=choices[i]))) for i in index]

    def sample_choice(self, rng: np.random.Generator) -> int:
        """One choice model drawn from its posterior."""
        posterior = self.choice_posterior()
        return int(rng.choice(len(CHOICES), p=posterior / posterior.sum()))

    # ------------------------------------------------------------------ the window
    def events(self, before: TeamView, robot_action: int, after: TeamView) -> list[HumanEvent]:
        """The human's decisions from the robot's decision ``before`` (it took
        ``robot_action``) to ``after`` (its next decision, or the end)."""
        problem, calc = self.problem, self._calc
        n = problem.n_tasks
        works, c0, c1 = after.works, before.clock, after.clock
        instants = sorted({c0} | {w.end for w in works if c0 < w.end < c1})
        human_until = max((w.end for w in before.works if w.agent == HUMAN), default=-math.inf)
        known = len(before.works)
        events = []
        for tau in instants:
            if human_until > tau:
                continue  # the human is busy: it does not decide
            chosen_work = next((w for w in works[known:] if w.agent == HUMAN and w.start == tau),
                               None)
            done = 0
            for w in works:
                if w.end <= tau and w.start < tau:
                    done |= 1 << w.action
            robot = next((w for w in works if w.agent == ROBOT and w.start < tau < w.end), None)
            started = tuple(w.action for w in works if w.start < tau)
            human_setup = next((problem.times.setup_of[w.action] for w in reversed(works)
                                if w.agent == HUMAN and w.start < tau), 0)
            calc.done_mask = done
            calc.setups[HUMAN] = human_setup
            open_tasks = problem.open_tasks(done) & ~(0 if robot is None else 1 << robot.action)
            tasks = np.array([a for a in range(n) if open_tasks >> a & 1], dtype=np.int64)
            mask = np.zeros(n + 1, dtype=bool)
            mask[tasks] = True
            mask[n] = robot is not None or not tasks.size
            nominal = np.array([calc.nominal_time(HUMAN, int(a)) for a in tasks])
            durations = [math.inf] * n
            for a, t in zip(tasks, nominal, strict=True):
                durations[int(a)] = float(t)
            decision = Decision(action_mask=mask, durations=tuple(durations), done_mask=done,
                                started=started, robot_busy=robot is not None, clock=tau,
                                robot_plan=robot_action if tau == c0 else n)
            quickest = quickest_wanted_task(problem, decision)
            alternative = alternative_to(problem, decision, quickest) \
                if quickest != n else None
            zero = replace(decision, durations=(0.0,) * n)
            breaks = choice_costs(problem, zero, [int(a) for a in tasks], 1.0) \
                if tasks.size else np.zeros(0)
            chosen = n if chosen_work is None else chosen_work.action
            duration = None if chosen_work is None else chosen_work.end - chosen_work.start
            if chosen_work is not None:
                human_until = chosen_work.end
            events.append(HumanEvent(tau, decision, chosen, quickest, alternative, tasks,
                                     nominal, breaks, duration))
        return events

    def _fatigue_at(self, fatigue: float, start: float, stop: float, works: list,
                    rate: float, recovery: float) -> float:
        """A particle's fatigue at ``stop`` from ``fatigue`` at ``start``, along the human's
        observed ``works`` (working) and the gaps between them (resting)."""
        t = start
        for w in works:
            if w.end <= t or w.start >= stop:
                continue
            if w.start > t:
                fatigue = fatigue_after_rest(fatigue, recovery, w.start - t)
                t = w.start
            end = min(w.end, stop)
            fatigue = fatigue_after_work(fatigue, self._loads[w.action], rate, end - t)
            t = end
        if stop > t:
            fatigue = fatigue_after_rest(fatigue, recovery, stop - t)
        return fatigue

    def _choice_probabilities(self, event: HumanEvent, row: np.ndarray,
                              fatigue: float) -> np.ndarray:
        """The probability of the observed choice under each choice model (mixed with the
        uniform ``noise``), for a particle of values ``row`` at ``fatigue``."""
        decision, wait = event.decision, event.decision.wait
        valid = int(decision.action_mask.sum())
        p = np.empty(len(CHOICES))
        if (fatigue >= row[REST] and decision.robot_busy and decision.action_mask[wait]) \
                or not event.tasks.size:
            p[:] = float(event.chosen == wait)  # it rests, or nothing else is valid
        else:
            quickest = float(event.chosen == event.quickest)
            adapts = decision.robot_plan == event.quickest and event.alternative is not None
            costs = None
            if event.chosen != wait:
                costs = (slowed_duration(event.nominal, fatigue, row[SLOWDOWN])
                         + CHOICE_DEFAULTS["rule_penalty"] * event.breaks)
                at = int(np.searchsorted(event.tasks, event.chosen))
            for i, (kind, value) in enumerate(CHOICES):
                if kind == BOLTZMANN:
                    p[i] = 0.0 if costs is None else \
                        float(boltzmann_probabilities(costs, value)[at])
                elif kind == ADAPTIVE and adapts:
                    p[i] = value * (event.chosen == event.alternative) + (1 - value) * quickest
                else:
                    p[i] = quickest
        return (1 - self.noise) * p + self.noise / valid

    def window_log_likelihood(self, before: TeamView, robot_action: int,
                              after: TeamView) -> tuple[np.ndarray, np.ndarray]:
        """Each particle's log-likelihood of what the window showed: the part every choice
        model shares ``(size,)`` and the choices' under each ``(size, len(CHOICES))``."""
        events = self.events(before, robot_action, after)
        human_works = [w for w in after.works if w.agent == HUMAN]
        c0, c1 = before.clock, after.clock
        out = np.zeros(self.size)
        choices = np.zeros((self.size, len(CHOICES)))
        error = self.duration_error
        for i, row in enumerate(self.values):
            rate, recovery = float(row[RATE]), float(row[RECOVERY])
            fatigue, t, ll = before.fatigue, c0, 0.0
            for event in events:
                fatigue = self._fatigue_at(fatigue, t, event.clock, human_works, rate, recovery)
                t = event.clock
                choices[i] += np.log(self._choice_probabilities(event, row, fatigue))
                if event.duration is not None:
                    a = int(np.searchsorted(event.tasks, event.chosen))
                    predicted = slowed_duration(float(event.nominal[a]), fatigue,
                                                float(row[SLOWDOWN]))
                    ll += _normal(event.duration, predicted, error * predicted)
            fatigue = self._fatigue_at(fatigue, t, c1, human_works, rate, recovery)
            ll += _normal(after.fatigue, fatigue, self.fatigue_error)
            out[i] = ll
        return out, choices

    def update(self, before: TeamView, robot_action: int, after: TeamView) -> None:
        """Weigh the particles by a window's evidence (resampling when they degenerate)."""
        shared, choices = self.window_log_likelihood(before, robot_action, after)
        joint = self.choice_log + choices
        top = joint.max(axis=1, keepdims=True)
        total = top[:, 0] + np.log(np.exp(joint - top).sum(axis=1))
        self.log_weights += shared + total
        self.choice_log = joint - total[:, None]
        self._normalize()

    def judge(self, after: TeamView, unwanted: bool) -> None:
        """Weigh the particles by a finished assembly's verdict."""
        problem = self.problem
        started = [w.action for w in after.works]
        broken = problem.is_unwanted(problem.ids_of(started))
        predicted = broken | (after.peak_fatigue > self.values[:, LIMIT])
        p = np.where(predicted == bool(unwanted), 1 - self.noise, self.noise)
        self.log_weights += np.log(p)
        self._normalize()

    def _normalize(self) -> None:
        self.log_weights -= self.log_weights.max()
        if self.effective_size() < self.size / 2:
            self._resample()

    def _resample(self) -> None:
        """Systematic resampling, then the Liu-West jitter (module docstring)."""
        size = self.size
        positions = (self.rng.random() + np.arange(size)) / size
        index = np.minimum(np.searchsorted(np.cumsum(self.weights), positions), size - 1)
        weights = self.weights
        values = self._to_scale(self.values)
        mean = weights @ values
        spread = np.sqrt(np.maximum(weights @ (values - mean) ** 2, 0.0))
        h = self.jitter
        shrink = math.sqrt(1 - h * h)
        chosen = values[index]
        moved = shrink * chosen + (1 - shrink) * mean + h * spread * self.rng.standard_normal(
            chosen.shape)
        self.values = self._from_scale(moved)
        self.choice_log = self.choice_log[index]
        self.log_weights = np.zeros(size)
        self.resamples += 1

    @staticmethod
    def _to_scale(values: np.ndarray) -> np.ndarray:
        out = values.copy()
        out[:, LOG_FIELDS] = np.log(out[:, LOG_FIELDS])
        return out

    @staticmethod
    def _from_scale(values: np.ndarray) -> np.ndarray:
        out = values.copy()
        out[:, LOG_FIELDS] = np.exp(out[:, LOG_FIELDS])
        return np.clip(out, BOUNDS[:, 0], BOUNDS[:, 1])


def _normal(x: float, mean: float, sd: float) -> float:
    """The log-density of ``N(mean, sd^2)`` at ``x``, up to a constant."""
    sd = max(sd, 1e-9)
    z = (x - mean) / sd
    return -0.5 * z * z - math.log(sd)


__all__ = ["HumanEvent", "PartnerPosterior"]
