"""Sampled estimates of the statistics of all sequences, for problems too large for the DP.

Each sample is a random feasible sequence, built by picking uniformly among the open tasks;
its weight is the product of the numbers of open tasks along the way. The mean weight is
Knuth's unbiased estimator of the number of sequences, and weighting each sample's time (eq.
17) and verdict by its weight estimates the mean time and the unwanted fraction over all
sequences (ratio estimators: consistent, not unbiased). The min and max are those of the
samples drawn, not of all sequences. The same seed gives the same estimates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hrc_asp.errors import ConfigurationError
from hrc_asp.problem.model import AssemblyProblem


@dataclass(frozen=True)
class SampledStats:
    """Estimates from ``samples`` random sequences (see the module doc)."""

    problem: str
    tasks: int
    samples: int
    seed: int
    sequences: float
    sequences_standard_error: float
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
                          "standard_error": self.sequences_standard_error},
            "time": {"mean_estimate": self.mean_time, "sampled_min": self.sampled_min_time,
                     "sampled_max": self.sampled_max_time},
            "unwanted_fraction_estimate": self.unwanted_fraction,
        }


def sample_stats(problem: AssemblyProblem, samples: int, seed: int = 0) -> SampledStats:
    """Estimate the statistics of all sequences from ``samples`` random ones (module doc)."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ConfigurationError(f"samples must be a positive integer, got {samples!r}")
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
        weights.append(float(weight))
        times.append(problem.sequence_time(actions))
        unwanted.append(problem.is_unwanted(problem.ids_of(actions)))
    w = np.array(weights)
    total = math.fsum(weights)
    error = float(w.std(ddof=1) / math.sqrt(samples)) if samples > 1 else math.inf
    return SampledStats(
        problem=problem.name, tasks=problem.n_tasks, samples=samples, seed=seed,
        sequences=total / samples, sequences_standard_error=error,
        mean_time=math.fsum(wi * t for wi, t in zip(weights, times, strict=True)) / total,
        sampled_min_time=min(times), sampled_max_time=max(times),
        unwanted_fraction=math.fsum(wi for wi, u in zip(weights, unwanted, strict=True) if u)
        / total)
