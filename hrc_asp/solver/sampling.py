"""Sampled estimates of the statistics of all sequences, for problems too large for the DP.

Each sample is a random feasible sequence, built by picking uniformly among the open tasks;
its weight is the product of the numbers of open tasks along the way. The mean weight is
Knuth's unbiased estimator of the number of sequences, and weighting each sample's time (eq.
17) and verdict by its weight estimates the mean time and the unwanted fraction over all
sequences (ratio estimators: consistent, not unbiased). The min and max are those of the
samples drawn, not of all sequences. The same seed gives the same estimates.

Weights are exact integers and are combined in log space: with a hundred or more tasks in any
order they pass what a float holds. ``log10_sequences`` is always given; ``sequences`` and its
standard error are None where they would not fit a float.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hrc_asp.checks import check_integer
from hrc_asp.problem.model import AssemblyProblem


@dataclass(frozen=True)
class SampledStats:
    """Estimates from ``samples`` random sequences (see the module doc)."""

    problem: str
    tasks: int
    samples: int
    seed: int
    log10_sequences: float
    sequences: float | None  # None: beyond a float (see log10_sequences)
    sequences_standard_error: float | None
    mean_time: float
    sampled_min_time: float
    sampled_max_time: float
    unwanted_fraction: float

    def stats_dict(self) -> dict[str, object]:
        """The JSON document of ``hrc-asp stats --samples N --json``."""
        return {
            "problem": self.problem,
            "tasks": self.tasks,
            "estimate": True,
            "samples": self.samples,
            "seed": self.seed,
            "sequences": {"estimate": self.sequences,
                          "standard_error": self.sequences_standard_error,
                          "log10_estimate": self.log10_sequences},
            "time": {"mean_estimate": self.mean_time, "sampled_min": self.sampled_min_time,
                     "sampled_max": self.sampled_max_time},
            "unwanted_fraction_estimate": self.unwanted_fraction,
        }


def sample_stats(problem: AssemblyProblem, samples: int, seed: int = 0) -> SampledStats:
    """Estimate the statistics of all sequences from ``samples`` random ones (module doc)."""
    check_integer(samples, "samples", 1)
    rng = np.random.default_rng(seed)
    weights, times, unwanted = [], [], []
    for _ in range(samples):
        done, weight, actions = 0, 1, []
        for _ in range(problem.n_tasks):
            ready = problem.open_tasks(done)
            options = [i for i in range(problem.n_tasks) if ready >> i & 1]
            weight *= len(options)
            action = options[int(rng.integers(len(options)))]
            actions.append(action)
            done |= 1 << action
        weights.append(weight)
        times.append(problem.sequence_time(actions))
        unwanted.append(problem.is_unwanted(problem.ids_of(actions)))
    logs = np.array([math.log(w) for w in weights])  # math.log takes integers of any size
    top = float(logs.max())
    scaled = np.exp(logs - top)  # the weights over the largest, in (0, 1]
    total = math.fsum(scaled)
    log_mean = top + math.log(total / samples)  # natural log of the estimated count
    spread = float(scaled.std(ddof=1)) / math.sqrt(samples) if samples > 1 else math.inf
    return SampledStats(
        problem=problem.name, tasks=problem.n_tasks, samples=samples, seed=seed,
        log10_sequences=log_mean / math.log(10), sequences=_float_or_none(log_mean),
        sequences_standard_error=(math.inf if spread == math.inf
                                  else _float_or_none(top + math.log(spread)) if spread > 0
                                  else 0.0),
        mean_time=math.fsum(float(w) * t for w, t in zip(scaled, times, strict=True)) / total,
        sampled_min_time=min(times), sampled_max_time=max(times),
        unwanted_fraction=math.fsum(float(w) for w, u in zip(scaled, unwanted, strict=True)
                                    if u) / total)


def _float_or_none(log_value: float) -> float | None:
    """``exp(log_value)``, or None beyond the float range."""
    try:
        return math.exp(log_value)
    except OverflowError:
        return None
