"""The partner family the model-based robot infers over, and its prior.

A partner is the fatigued human (:class:`~hrc_asp.humans.builtin.FatiguedHuman`: fatigue and
recovery by :mod:`hrc_asp.humans.fatigue`, slowed by fatigue, resting while the robot works
once tired, judging by the preference rules and its fatigue limit) with one of these ways
of choosing its task (its *choice model*, :data:`CHOICES`):

- ``fatigued``: the quickest task that breaks no rule;
- ``adaptive`` (:mod:`hrc_asp.humans.adaptive`): the same, left to the robot with
  probability ``adaptability`` when the robot plans it (a grid, :data:`ADAPTABILITIES`);
- ``boltzmann-fatigued`` (:mod:`hrc_asp.humans.boltzmann`): a softmax of rationality
  ``beta`` over duration plus rule penalty (a grid, :data:`BETAS`).

Its preference rules are the problem's (the robot knows the problem it assembles). A
particle is one row of :data:`FIELDS` values (its body: fatigue, rest and limit); the
posterior holds each particle's choice model as probabilities, summed out of its weight
exactly. :func:`partner` builds a particle with a choice model as a registered human model
(:func:`~hrc_asp.humans.make_human`).

The prior (:func:`sample_prior`, :data:`CHOICE_PRIOR`), wide enough for the built-in roster
and the randomized population (``fatigue_rate`` in [0.01, 0.04], ``recovery_rate`` in
[0.025, 0.10]):

==================  =========================================
``fatigue_rate``    log-uniform on [0.005, 0.08]
``recovery_rate``   log-uniform on [0.0125, 0.2]
``slowdown``        uniform on [0, 1]
``rest_threshold``  uniform on [0.15, 0.45]
``fatigue_limit``   uniform on [0.35, 0.55]
choice model        each kind 1/3, shared equally by its grid's values
==================  =========================================

The lower end of the fatigue limit's prior is how tired the robot lets a new partner get
before verdicts tell it more: a wanted assembly rules out every limit below its peak.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from hrc_asp.humans import make_human
from hrc_asp.humans.base import HumanModel
from hrc_asp.problem.model import AssemblyProblem

#: The continuous parameters of a particle, in column order.
FIELDS = ("fatigue_rate", "recovery_rate", "slowdown", "rest_threshold", "fatigue_limit")
RATE, RECOVERY, SLOWDOWN, REST, LIMIT = range(len(FIELDS))
#: Each field's prior support (the jitter keeps particles inside it).
BOUNDS = np.array([(0.005, 0.08), (0.0125, 0.2), (0.0, 1.0), (0.15, 0.45), (0.35, 0.55)])
#: Fields drawn (and jittered) on a log scale.
LOG_FIELDS = (RATE, RECOVERY)
#: The kinds of choice model.
KINDS = ("fatigued", "adaptive", "boltzmann-fatigued")
FATIGUED, ADAPTIVE, BOLTZMANN = 0, 1, 2
ADAPTABILITIES = (0.1, 0.3, 0.5, 0.7, 0.9)
BETAS = (0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 5.0, 10.0)


class Choice(NamedTuple):
    """One choice model: its kind and its parameter (adaptability or beta; 0: none)."""

    kind: int
    value: float


#: Every choice model, by index.
CHOICES: tuple[Choice, ...] = (Choice(FATIGUED, 0.0),
                               *(Choice(ADAPTIVE, a) for a in ADAPTABILITIES),
                               *(Choice(BOLTZMANN, b) for b in BETAS))
#: Their prior probabilities: each kind 1/3, shared equally by its values.
CHOICE_PRIOR = np.array([1.0 / (3 * sum(c.kind == choice.kind for c in CHOICES))
                         for choice in CHOICES])


def sample_prior(size: int, rng: np.random.Generator) -> np.ndarray:
    """``size`` particles' values from the prior (module docstring), ``(size, len(FIELDS))``."""
    values = np.empty((size, len(FIELDS)))
    for f, (low, high) in enumerate(BOUNDS):
        u = rng.random(size)
        values[:, f] = (np.exp(np.log(low) + u * (np.log(high) - np.log(low)))
                        if f in LOG_FIELDS else low + u * (high - low))
    return values


def partner(problem: AssemblyProblem, row: np.ndarray, choice: int) -> HumanModel:
    """The human model of one particle with choice model ``choice`` (an index of
    :data:`CHOICES`)."""
    options = {name: float(row[f]) for f, name in enumerate(FIELDS)}
    kind, value = CHOICES[choice]
    if kind == BOLTZMANN:
        return make_human(KINDS[kind], problem, beta=value, **options)
    if kind == ADAPTIVE:
        return make_human(KINDS[kind], problem, adaptability=value, **options)
    return make_human(KINDS[kind], problem, **options)


def describe(row: np.ndarray, choice: int) -> dict[str, float | str]:
    """One particle with a choice model, as a dictionary."""
    kind, value = CHOICES[choice]
    out: dict[str, float | str] = {"model": KINDS[kind]}
    out.update({name: float(row[f]) for f, name in enumerate(FIELDS)})
    if kind == ADAPTIVE:
        out["adaptability"] = value
    elif kind == BOLTZMANN:
        out["beta"] = value
    return out


__all__ = ["BOUNDS", "CHOICES", "CHOICE_PRIOR", "FIELDS", "KINDS", "Choice", "describe",
           "partner", "sample_prior"]
