"""The stochastic task time: a normal draw around the deterministic time, clipped below.

In the stochastic setting a task whose deterministic time (eq. 18) is ``t`` takes a time
drawn from ``N(t, (std_fraction * t)^2)`` (the paper's ``std_fraction`` is 0.1), clipped
below at :data:`MIN_TIME_FRACTION` ``* t``. The single-agent MDP and the team dynamics both
draw through :func:`draw_task_time`.
"""

from __future__ import annotations

import numpy as np

#: Stochastic task times are clipped below at this fraction of the task's deterministic time.
#: With the paper's ``std_fraction`` of 0.1 a draw that low is 9.9 standard deviations out,
#: so the clip only guards against a non-positive duration; with a large ``std_fraction`` it
#: does shape the distribution.
MIN_TIME_FRACTION = 0.01


def draw_task_time(rng: np.random.Generator, mean: float, std_fraction: float) -> float:
    """One stochastic time of a task whose deterministic time is ``mean``.

    One ``rng.normal`` call, so a seeded generator gives the same times in the same order.

    :param rng: the episode's generator.
    :param mean: the task's deterministic time ``t`` (eq. 18).
    :param std_fraction: the standard deviation relative to ``t``.
    """
    return max(float(rng.normal(mean, std_fraction * mean)), MIN_TIME_FRACTION * mean)
