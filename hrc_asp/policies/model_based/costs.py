"""What a learned time model says each step costs, in the one form every planner reads.

Under eq. 18 the time of task ``a`` done after the set ``D`` with task ``l`` the last one done
is ``base[a] + sum of corrections[k, a] over k in D + transition[l, a]``: the transition holds
every setup cost (the setup held after ``l`` is ``l``'s own), row ``n`` the start, with nothing
held. Both time models (the paper's episode totals and the per-step clock) report their
beliefs as :class:`StepCosts`, so the planners and the saved policy never depend on which one
learned them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class StepCosts:
    """A time model's step costs: ``base[a]``, ``corrections[k, a]`` (added once ``k`` is
    done) and ``transition[l, a]`` (``l = n``: the first task)."""

    base: np.ndarray
    corrections: np.ndarray
    transition: np.ndarray

    @property
    def n_tasks(self) -> int:
        return len(self.base)

    def step_times(self, sequence: Sequence[int]) -> np.ndarray:
        """Each step's time when the tasks are done in this order."""
        n = self.n_tasks
        order = np.asarray(sequence, dtype=np.int64)
        times = np.empty(order.size)
        done = np.zeros(n, dtype=bool)
        last = n
        for k, a in enumerate(order):
            times[k] = self.base[a] + self.corrections[done, a].sum() + self.transition[last, a]
            done[a] = True
            last = a
        return times

    def sequence_time(self, sequence: Sequence[int]) -> float:
        """The total time of a (full or partial) sequence."""
        return float(self.step_times(sequence).sum())


def transition_matrix(values: np.ndarray, change: np.ndarray,
                      from_to: Sequence[np.ndarray | None] | None = None) -> np.ndarray:
    """``transition[l, a]`` from each task's setup codes ``values[a, j]`` (attribute ``j``; the
    tool first) and each attribute's change cost ``change[j]``, or its own cost
    ``from_to[j][held - 1, needs - 1]`` per pair of values where given. Row ``n`` is the start:
    nothing is held, so nothing changes (a first pickup, if it costs, is in every sequence)."""
    values = np.asarray(values, dtype=np.int64).reshape(len(values), -1)
    n, m = values.shape
    out = np.zeros((n + 1, n))
    for j in range(m):
        held, needs = values[:, j][:, None], values[:, j][None, :]
        changed = held != needs
        table = None if from_to is None else from_to[j]
        if table is None:
            out[:n] += changed * float(change[j])
        else:
            out[:n] += changed * np.asarray(table)[held - 1, needs - 1]
    return out


class TimeBelief(Protocol):
    """A posterior over step costs, updated after every finished episode."""

    #: The time unit its priors are relative to (the first episode's time).
    scale: float

    def learn(self, sequence: Sequence[int], step_times: Sequence[float]) -> None:
        """One finished episode: its actions and each step's measured time."""

    def sample(self, rng: np.random.Generator) -> StepCosts:
        """Step costs drawn from the posterior (Thompson sampling)."""

    def mean(self) -> StepCosts:
        """The posterior mean's step costs."""

    def predict(self, sequence: Sequence[int]) -> float:
        """The posterior mean's total time of a finished sequence."""
