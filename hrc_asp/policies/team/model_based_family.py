"""The partner family the model-based robot infers over, and its prior.

A partner is the fatigued human (:class:`~hrc_asp.humans.builtin.FatiguedHuman`: fatigue and
recovery by :mod:`hrc_asp.humans.fatigue`, slowed by fatigue, resting while the robot works
once tired, judging by the preference rules and its fatigue limit) with one of three ways
of choosing its task (its *kind*):

- ``fatigued``: the quickest task that breaks no rule;
- ``adaptive`` (:mod:`hrc_asp.humans.adaptive`): the same, left to the robot with
  probability ``adaptability`` when the robot plans it;
- ``boltzmann-fatigued`` (:mod:`hrc_asp.humans.boltzmann`): a softmax of rationality
  ``beta`` over duration plus rule penalty.

Its preference rules are the problem's (the robot knows the problem it assembles). A
particle is one row of :data:`FIELDS` values; the posterior holds each particle's kind as
probabilities (the kind is summed out of its weight). :func:`partner` builds a particle of
a kind as a registered human model (:func:`~hrc_asp.humans.make_human`).

The prior (:func:`sample_prior`), wide enough for the built-in roster and the randomized
population (``fatigue_rate`` in [0.01, 0.04], ``recovery_rate`` in [0.025, 0.10]):

==================  =========================================
``fatigue_rate``    log-uniform on [0.005, 0.08]
``recovery_rate``   log-uniform on [0.0125, 0.2]
``slowdown``        uniform on [0, 1]
``rest_threshold``  uniform on [0.15, 0.45]
``fatigue_limit``   uniform on [0.35, 0.55]
kind                each of :data:`KINDS` with probability 1/3
``beta``            log-uniform on [0.1, 10] (Boltzmann partners)
``adaptability``    uniform on [0, 1] (adaptive partners)
==================  =========================================

The lower end of the fatigue limit's prior is how tired the robot lets a new partner get
before verdicts tell it more: a wanted assembly rules out every limit below its peak.
"""

from __future__ import annotations

import numpy as np

from hrc_asp.humans import make_human
from hrc_asp.humans.base import HumanModel
from hrc_asp.problem.model import AssemblyProblem

#: The continuous parameters of a particle, in column order.
FIELDS = ("fatigue_rate", "recovery_rate", "slowdown", "rest_threshold", "fatigue_limit",
          "beta", "adaptability")
RATE, RECOVERY, SLOWDOWN, REST, LIMIT, BETA, ALPHA = range(len(FIELDS))
#: Each field's prior support (the jitter keeps particles inside it).
BOUNDS = np.array([(0.005, 0.08), (0.0125, 0.2), (0.0, 1.0), (0.15, 0.45), (0.35, 0.55),
                   (0.1, 10.0), (0.0, 1.0)])
#: Fields drawn (and jittered) on a log scale.
LOG_FIELDS = (RATE, RECOVERY, BETA)
#: The kinds of partner, by index.
KINDS = ("fatigued", "adaptive", "boltzmann-fatigued")
FATIGUED, ADAPTIVE, BOLTZMANN = 0, 1, 2
#: The kinds' prior probabilities.
KIND_PRIOR = np.full(len(KINDS), 1.0 / len(KINDS))


def sample_prior(size: int, rng: np.random.Generator) -> np.ndarray:
    """``size`` particles' values from the prior (module docstring), ``(size, len(FIELDS))``
    (every particle may be any kind: see :data:`KIND_PRIOR`)."""
    values = np.empty((size, len(FIELDS)))
    for f, (low, high) in enumerate(BOUNDS):
        u = rng.random(size)
        values[:, f] = (np.exp(np.log(low) + u * (np.log(high) - np.log(low)))
                        if f in LOG_FIELDS else low + u * (high - low))
    return values


def partner(problem: AssemblyProblem, row: np.ndarray, kind: int) -> HumanModel:
    """The human model of one particle."""
    options = {name: float(row[f]) for f, name in enumerate(FIELDS[:LIMIT + 1])}
    if kind == BOLTZMANN:
        return make_human(KINDS[kind], problem, beta=float(row[BETA]), **options)
    if kind == ADAPTIVE:
        return make_human(KINDS[kind], problem, adaptability=float(row[ALPHA]), **options)
    return make_human(KINDS[kind], problem, **options)


def describe(row: np.ndarray, kind: int) -> dict[str, float | str]:
    """One particle as a dictionary (its kind and the fields that kind has)."""
    out: dict[str, float | str] = {"model": KINDS[kind]}
    for f, name in enumerate(FIELDS):
        if (f == BETA and kind != BOLTZMANN) or (f == ALPHA and kind != ADAPTIVE):
            continue
        out[name] = float(row[f])
    return out


__all__ = ["BOUNDS", "FIELDS", "KINDS", "KIND_PRIOR", "describe", "partner", "sample_prior"]
