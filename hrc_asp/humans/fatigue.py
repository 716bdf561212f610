"""The fatigue-recovery equations of the simulated human.

Fatigue ``F`` in [0, 1) follows the exponential fatigue and recovery model of Jaber and
Neumann (2010), *Modelling worker fatigue and recovery in dual-resource constrained systems*,
Computers & Industrial Engineering 59(1), 75-84 (after Konz 1998, *Work/rest: part II*,
International Journal of Industrial Ergonomics 22, 73-99):

- while working, fatigue accumulates as ``F(t) = 1 - (1 - F0) exp(-lambda * t)``;
- while resting, it recovers as ``F(t) = F0 exp(-mu * t)``.

As in Peternel et al. (2018), *Robot adaptation to human physical fatigue in human-robot
co-manipulation*, Autonomous Robots 42, 1011-1021, the accumulation rate scales with the
effort the task demands: ``lambda = fatigue_rate * load``, where ``load`` is the task's
ergonomic load as a share of the human's capacity. A fatigued human works more slowly: a task
started at fatigue ``F`` takes ``nominal * (1 + slowdown * F)``.
"""

from __future__ import annotations

import math


def fatigue_after_work(fatigue: float, load: float, fatigue_rate: float, duration: float) -> float:
    """Fatigue after working ``duration`` time units on a task of ergonomic ``load``."""
    return 1.0 - (1.0 - fatigue) * math.exp(-fatigue_rate * load * duration)


def fatigue_after_rest(fatigue: float, recovery_rate: float, duration: float) -> float:
    """Fatigue after resting (idle) for ``duration`` time units."""
    return fatigue * math.exp(-recovery_rate * duration)


def over_limit(peak_fatigue: float, limit: float | None) -> bool:
    """Whether a peak fatigue passed the fatigue limit (never without a limit): what makes the
    fatigued human judge an assembly unwanted."""
    return limit is not None and peak_fatigue > limit


def slowed_duration(nominal: float, fatigue: float, slowdown: float) -> float:
    """A task's duration for a human who starts it at ``fatigue``."""
    return nominal * (1.0 + slowdown * fatigue)
