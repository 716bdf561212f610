"""Maximum-likelihood fit of the fitted human's parameters to recorded episodes.

:func:`fit_human` holds some episodes out (drawn by the seed), maximizes the log-likelihood
(:mod:`.likelihood`: choices and durations) of the others with SciPy's bounded L-BFGS-B from
a few starts (the model's defaults, then points drawn by the seed), and scores the choices of
the held-out episodes. A parameter the data cannot pin down is said so in
:attr:`FitResult.notes`: one the data gives no evidence about is kept at its default, one
whose likelihood keeps rising to a bound is left at that bound (the data gives only a limit).

What each part says: the durations pin the fatigue (``fatigue_rate``, ``recovery_rate``,
``slowdown``) and ``speed``; the choices pin ``beta``, the rest rule and, when a rule-breaking
task is ever taken, ``rule_penalty``. In a study with people the task times are those of the
study's body model (the simulated fatigue the page shows), so the durations recover that
model, and the person is described by their choices under it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from hrc_asp.checks import check_number
from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.fitting.likelihood import (
    FitData,
    choice_log_likelihoods,
    decision_log_probabilities,
    duration_log_likelihood,
    fit_data,
    fitted_fatigue,
)
from hrc_asp.experiments.fitting.timeline import EpisodeTimeline, recorded_timelines
from hrc_asp.humans.fitted import FITTED_DEFAULTS

#: The fitted parameters, their bounds and whether they are searched on a log scale.
BOUNDS: dict[str, tuple[float, float, bool]] = {
    "fatigue_rate": (1e-4, 1.0, True),
    "recovery_rate": (1e-4, 1.0, True),
    "slowdown": (0.0, 5.0, False),
    "speed": (0.1, 10.0, True),
    "beta": (1e-3, 20.0, True),
    "rule_penalty": (0.01, 100.0, True),
    "rest_threshold": (0.0, 1.0, False),
    # A deterministic threshold (the fatigued human's rule) pushes the sharpness to its upper
    # bound; 1e4 makes the logistic a step at a fatigue difference of about 0.001.
    "rest_sharpness": (0.1, 1e4, True),
}
#: The parameters of the choice rule alone (the fatigue and the durations do not depend on
#: them): searched once more with the others fixed, since the durations' sharp likelihood can
#: stop a joint search before the flatter choice part has converged.
CHOICE_PARAMETERS = ("beta", "rule_penalty", "rest_threshold", "rest_sharpness")
#: Starts of the search: the defaults, then this many drawn by the seed.
DRAWN_STARTS = 2


@dataclass(frozen=True)
class FitResult:
    """A fit: the parameters (every option of the fitted human), what is known about each, and
    the scores on the training and held-out episodes."""

    parameters: dict[str, float]
    standard_errors: dict[str, float | None]
    notes: dict[str, str]
    log_likelihood: float  # choices and durations, training episodes
    choice_log_likelihood: float  # training episodes
    duration_sigma: float
    heldout_log_likelihood: float | None  # choices, per decision
    heldout_accuracy: float | None
    train: tuple[EpisodeTimeline, ...] = field(repr=False)
    heldout: tuple[EpisodeTimeline, ...] = field(repr=False)
    seed: int = 0
    holdout: float = 0.2

    @property
    def n_decisions(self) -> int:
        return sum(len(t.decisions) for t in self.train)


def choice_accuracy(log_p: np.ndarray, chosen: np.ndarray) -> float:
    """The share of decisions where the recorded choice is the most probable action (ties
    share the credit); ``log_p`` is ``(D, actions)``."""
    best = log_p.max(axis=1, keepdims=True)
    top = np.isclose(log_p, best, rtol=0, atol=1e-12) & np.isfinite(log_p)
    hits = top[np.arange(len(chosen)), chosen] / top.sum(axis=1)
    return float(hits.mean())


class _Objective:
    """The negative log-likelihood of a parameter vector (the free parameters, some on a log
    scale), with the fatigue of each ``(fatigue_rate, recovery_rate)`` remembered."""

    def __init__(self, data: FitData, free: list[str], fixed: dict[str, float]) -> None:
        self.data, self.free, self.fixed = data, free, fixed
        self._fatigue: dict[tuple[float, float], np.ndarray] = {}

    def parameters(self, x: np.ndarray) -> dict[str, float]:
        p = dict(self.fixed)
        for name, value in zip(self.free, x, strict=True):
            p[name] = float(math.exp(value) if BOUNDS[name][2] else value)
        return p

    def point(self, p: dict[str, float]) -> np.ndarray:
        return np.array([math.log(p[n]) if BOUNDS[n][2] else p[n] for n in self.free])

    def fatigue(self, p: dict[str, float]) -> np.ndarray:
        key = (p["fatigue_rate"], p["recovery_rate"])
        found = self._fatigue.get(key)
        if found is None:
            if len(self._fatigue) > 256:
                self._fatigue.clear()
            found = self._fatigue[key] = fitted_fatigue(self.data, *key)
        return found

    def log_likelihood(self, p: dict[str, float]) -> tuple[float, float, float]:
        """Choices and durations together, the choices alone, sigma."""
        fatigue = self.fatigue(p)
        choices = float(choice_log_likelihoods(self.data, fatigue, p).sum())
        durations, sigma = duration_log_likelihood(self.data, fatigue, p)
        return choices + durations, choices, sigma

    def __call__(self, x: np.ndarray) -> float:
        value = -self.log_likelihood(self.parameters(x))[0]
        return value if math.isfinite(value) else 1e300


def _held_out(timelines: list[EpisodeTimeline], holdout: float,
              seed: int) -> tuple[list[EpisodeTimeline], list[EpisodeTimeline]]:
    n_out = round(holdout * len(timelines))
    if holdout > 0 and len(timelines) >= 2:
        n_out = min(max(n_out, 1), len(timelines) - 1)
    order = np.random.default_rng(seed).permutation(len(timelines))
    out = set(order[:n_out].tolist())
    return ([t for i, t in enumerate(timelines) if i not in out],
            [t for i, t in enumerate(timelines) if i in out])


def _evidence(data: FitData) -> tuple[dict[str, str], dict[str, float]]:
    """The parameters the training data cannot fit, why, and the values they keep: their
    defaults where the data says nothing, a bound where it gives only a limit."""
    notes = {"fatigue_limit": "not fitted (kept at the default): a fatigue limit shapes only "
                              "the verdict, which the choices and durations do not show"}
    values: dict[str, float] = {}
    offered = data.breaks & data.valid
    if not offered.any():
        notes["rule_penalty"] = ("not fitted (kept at the default): no decision offered a task "
                                 "that breaks a preference rule")
    else:
        n = offered.shape[1]
        taken = np.zeros(data.n_decisions, bool)
        tasks = data.chosen < n
        taken[tasks] = offered[np.flatnonzero(tasks), data.chosen[tasks]]
        if not taken.any():
            high = BOUNDS["rule_penalty"][1]
            notes["rule_penalty"] = (
                f"a lower limit only, set to the bound {high:g}: {int(offered.any(axis=1).sum())} "
                "decisions offered a task that breaks a preference rule and none was taken, so "
                "the likelihood rises with the penalty without end")
            values["rule_penalty"] = high
    if not data.can_rest.any():
        for name in ("rest_threshold", "rest_sharpness"):
            notes[name] = ("not fitted (kept at the default): the human could never rest "
                           "while the robot worked")
    if not (data.valid.sum(axis=1) >= 2).any():
        notes["beta"] = "not fitted (kept at the default): no decision offered two tasks"
    if not len(data.duration_rows):
        notes["speed"] = "not fitted (kept at the default): no finished task of the human"
    return notes, values


def _hessian_errors(objective: _Objective, p: dict[str, float],
                    names: list[str]) -> dict[str, float | None]:
    """Standard errors from the inverse of the negative log-likelihood's Hessian (central
    differences in the parameters themselves); None where it is not positive definite."""
    if not names:
        return {}

    def f(q: dict[str, float]) -> float:
        return -objective.log_likelihood(q)[0]

    steps = [1e-4 * max(abs(p[n]), 1e-2) for n in names]
    k = len(names)
    hessian = np.zeros((k, k))
    base = f(p)
    for i in range(k):
        for j in range(i, k):
            def at(si: int, sj: int, i: int = i, j: int = j) -> float:
                q = dict(p)
                q[names[i]] += si * steps[i]
                q[names[j]] += sj * steps[j]
                return f(q)
            if i == j:
                value = (at(1, 0) - 2 * base + at(-1, 0)) / steps[i] ** 2
            else:
                value = (at(1, 1) - at(1, -1) - at(-1, 1) + at(-1, -1)) / (4 * steps[i] * steps[j])
            hessian[i, j] = hessian[j, i] = value
    try:
        covariance = np.linalg.inv(hessian)
        variances = np.diag(covariance)
    except np.linalg.LinAlgError:
        return dict.fromkeys(names)
    return {n: (math.sqrt(v) if v > 0 and math.isfinite(v) else None)
            for n, v in zip(names, variances, strict=True)}


def _polished_choice(objective: _Objective, p: dict[str, float],
                     notes: dict[str, str]) -> dict[str, float]:
    """``p`` with its choice parameters (:data:`CHOICE_PARAMETERS`) searched again with the
    fatigue and duration parameters fixed; ``p`` itself if that finds nothing better."""
    names = [n for n in CHOICE_PARAMETERS if n in objective.free and n not in notes]
    if not names:
        return p
    fixed = {n: v for n, v in p.items() if n not in names}
    inner = _Objective(objective.data, names, fixed)
    bounds = [(math.log(lo), math.log(hi)) if log else (lo, hi)
              for lo, hi, log in (BOUNDS[n] for n in names)]
    result = minimize(inner, inner.point(p), method="L-BFGS-B", bounds=bounds,
                      options={"maxiter": 500})
    return inner.parameters(result.x) if result.fun < inner(inner.point(p)) else p


def _step_rests(data: FitData, p: dict[str, float], notes: dict[str, str]) -> list[str]:
    """Where the fitted fatigue separates the rests (the human rested at every chance above
    some fatigue and at none below, as the fatigued human's rule does), the likelihood rises
    with the sharpness without end and is flat in the threshold across the gap: put the
    sharpness at its bound and the threshold in the middle of the gap, and say so (or that the
    data gives only a limit, when it has rests or work on one side only). The parameters it
    settles (no standard error then)."""
    fatigue = fitted_fatigue(data, p["fatigue_rate"], p["recovery_rate"])
    wait = data.valid.shape[1]  # WAIT's index: after the (most) tasks
    rested = data.can_rest & (data.chosen == wait)
    worked = data.can_rest & (data.chosen != wait)
    high = float(fatigue[rested].min()) if rested.any() else None
    low = float(fatigue[worked].max()) if worked.any() else None
    if low is not None and high is not None and low < high:
        p["rest_threshold"] = (low + high) / 2
        p["rest_sharpness"] = BOUNDS["rest_sharpness"][1]
        notes["rest_threshold"] = (
            f"the rests are a step in fatigue: any threshold in ({low:.4g}, {high:.4g}] fits "
            "them equally (the highest fatigue at which the human worked on while it could "
            "rest, the lowest at which it rested); the middle is kept")
        notes["rest_sharpness"] = (f"at the bound {p['rest_sharpness']:g}: the rests are a "
                                   "step, so the likelihood rises with the sharpness without end")
        return ["rest_threshold", "rest_sharpness"]
    if high is not None and low is None:
        notes["rest_threshold"] = (
            f"an upper limit only: the human rested at every chance, the least tired at "
            f"fatigue {high:.4g}, so the threshold is at most that")
        return ["rest_threshold"]
    if low is not None and high is None:
        notes["rest_threshold"] = (
            f"a lower limit only: the human never rested, at fatigue up to {low:.4g}, so the "
            "threshold is above that")
        return ["rest_threshold"]
    return []


def fit_timelines(timelines: Sequence[EpisodeTimeline], *, holdout: float = 0.2,
                  seed: int = 0) -> FitResult:
    """:func:`fit_human` on timelines already read."""
    holdout = check_number(holdout, "holdout", 0, 0.9)
    timelines = list(timelines)
    if not timelines:
        raise ConfigurationError("no recorded episode to fit")
    train, heldout = _held_out(timelines, holdout, seed)
    data = fit_data(train)
    notes, limits = _evidence(data)
    defaults = {n: float(v) for n, v in FITTED_DEFAULTS.items()}
    free = [n for n in BOUNDS if n not in notes]
    fixed = {n: limits.get(n, v) for n, v in defaults.items() if n not in free}
    objective = _Objective(data, free, fixed)
    bounds = [(math.log(lo), math.log(hi)) if log else (lo, hi)
              for lo, hi, log in (BOUNDS[n] for n in free)]
    low, high = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])
    rng = np.random.default_rng(seed)
    starts = [np.clip(objective.point(defaults), low, high)]
    starts += [low + (high - low) * rng.random(len(free)) for _ in range(DRAWN_STARTS)]
    found = [minimize(objective, start, method="L-BFGS-B", bounds=bounds,
                      options={"maxiter": 500}) for start in starts]
    best = min(found, key=lambda result: result.fun)  # the first of equals
    fitted = _polished_choice(objective, objective.parameters(best.x), notes)
    p = {n: fitted[n] for n in defaults}  # in the model's order
    at_bound = []
    for n, (lo, hi) in zip(free, bounds, strict=True):
        value = math.log(p[n]) if BOUNDS[n][2] else p[n]
        if min(value - lo, hi - value) < 1e-6 * max(1.0, hi - lo):
            edge = BOUNDS[n][0] if value - lo < hi - value else BOUNDS[n][1]
            notes[n] = (f"at the bound {edge:g}: the likelihood keeps rising towards it, so "
                        "the data gives only a limit")
            at_bound.append(n)
    if {"rest_threshold", "rest_sharpness"} <= set(free):
        at_bound += _step_rests(data, p, notes)
    total, choices, sigma = objective.log_likelihood(p)
    errors = _hessian_errors(objective, p, [n for n in free if n not in at_bound])
    heldout_ll = heldout_acc = None
    if heldout:
        held = fit_data(heldout)
        fatigue = fitted_fatigue(held, p["fatigue_rate"], p["recovery_rate"])
        heldout_ll = float(choice_log_likelihoods(held, fatigue, p).mean())
        heldout_acc = choice_accuracy(decision_log_probabilities(held, fatigue, p), held.chosen)
    return FitResult(parameters=p, standard_errors={n: errors.get(n) for n in defaults},
                     notes=notes, log_likelihood=total, choice_log_likelihood=choices,
                     duration_sigma=sigma, heldout_log_likelihood=heldout_ll,
                     heldout_accuracy=heldout_acc, train=tuple(train), heldout=tuple(heldout),
                     seed=seed, holdout=holdout)


def fit_human(recordings: Iterable[str | Path], *, holdout: float = 0.2,
              seed: int = 0) -> FitResult:
    """Fit the fitted human to the recordings (files or folders of ``*.jsonl``) by maximum
    likelihood, holding out a share ``holdout`` of the episodes (drawn by ``seed``)."""
    return fit_timelines(recorded_timelines(recordings), holdout=holdout, seed=seed)
