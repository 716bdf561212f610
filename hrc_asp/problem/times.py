"""Eq. 18 compiled once per problem: the one rule of a task's deterministic time.

``t_i = base_i + sum of C[k, i] over the done tasks k + the setup time``, where the setup time
sums, over the problem's setup attributes (today one: the tool), the attribute's change time
when task ``i`` needs another value than the one held. Nothing is held before the first task
(value 0); taking the first value up counts as a change only where the attribute says so
(``first_pickup_is_change`` for the tool).

:class:`TaskTimes` is that rule, and the forms every fast path reads are derived from it here:
:meth:`AssemblyProblem.task_time <hrc_asp.problem.model.AssemblyProblem.task_time>` calls
:meth:`TaskTimes.time`; the MDP adds corrections as tasks are done and reads the setup time
from :attr:`TaskTimes.setup_times`; the DP and CP-SAT scale the same terms to exact integers
(:class:`~hrc_asp.solver.dp.IntegerTimes`) and build their setup costs with
:meth:`TaskTimes.setup_matrix`. A task's setup is one index (:attr:`TaskTimes.setup_of`), so
they all track "the setup held" as one number whatever the attributes. A new attribute is one
more :class:`SetupAttribute` in :attr:`AssemblyProblem.times
<hrc_asp.problem.model.AssemblyProblem.times>`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

T = TypeVar("T", int, float)


@dataclass(frozen=True)
class SetupAttribute:
    """One attribute of a task's setup (the tool): doing a task that needs another value than
    the one held costs ``change_time``.

    :param values: each task's value, in action order (at least 1; 0 means none held).
    :param first_is_change: whether taking the first value up (none held) is a change.
    """

    name: str
    values: tuple[int, ...]
    change_time: float
    first_is_change: bool = False

    def changes(self, held: int, needs: int) -> bool:
        """Whether a task that needs ``needs`` changes this attribute from ``held``."""
        return held != needs and (held != 0 or self.first_is_change)


class TaskTimes:
    """The task times of one problem (eq. 18), with the arrays the fast forms read.

    :param base: each task's base time, in action order.
    :param corrections: ``C[k, i]``, added to task ``i``'s time once task ``k`` is done.
    :param attributes: the setup attributes.
    """

    def __init__(self, base: Sequence[float], corrections: np.ndarray,
                 attributes: Sequence[SetupAttribute]) -> None:
        self.base = tuple(float(b) for b in base)
        self.corrections = corrections
        self.attributes = tuple(attributes)
        n = len(self.base)
        values = [tuple(a.values[i] for a in self.attributes) for i in range(n)]
        #: The setups, by index: 0 is nothing held yet, then each distinct setup a task needs,
        #: in sorted order (with the tool alone: index ``s`` is the ``s``-th smallest tool id).
        self.setups: tuple[tuple[int, ...], ...] = (
            (0,) * len(self.attributes), *sorted(set(values)))
        index = {setup: s for s, setup in enumerate(self.setups)}
        #: Each task's setup index (what is held once it is done).
        self.setup_of: tuple[int, ...] = tuple(index[v] for v in values)
        #: ``[s, i]``: the setup time of task ``i`` with setup ``s`` held (read-only).
        self.setup_times = np.array(self.setup_matrix([a.change_time for a in self.attributes]),
                                    dtype=np.float64).reshape(len(self.setups), n)
        self.setup_times.setflags(write=False)

    @property
    def n_tasks(self) -> int:
        return len(self.base)

    def setup_cost(self, held: Sequence[int], action: int, costs: Sequence[T]) -> T:
        """The setup time of ``action`` with the attribute values ``held``, each attribute that
        changes costing its entry of ``costs`` (the change times, or their exact integers)."""
        total = type(costs[0])(0) if costs else 0.0
        for attribute, value, cost in zip(self.attributes, held, costs, strict=True):
            if attribute.changes(value, attribute.values[action]):
                total += cost
        return total

    def setup_matrix(self, costs: Sequence[T]) -> list[list[T]]:
        """``[s][i]``: :meth:`setup_cost` of task ``i`` with setup ``s`` held, for ``costs``."""
        return [[self.setup_cost(held, i, costs) for i in range(self.n_tasks)]
                for held in self.setups]

    def time(self, action: int, done_mask: int, held: Sequence[int], *,
             base: float | None = None, changes: Sequence[float] | None = None) -> float:
        """The deterministic time of ``action`` (eq. 18) after the done set ``done_mask`` with
        the attribute values ``held`` (all 0 before the first task).

        ``base`` and ``changes`` replace the task's base time and the attributes' change
        times (an agent of a human-robot team has its own).
        """
        t = self.base[action] if base is None else base
        column = self.corrections[:, action]
        rest = done_mask
        while rest:
            low = rest & -rest
            t += column[low.bit_length() - 1]
            rest ^= low
        costs = [a.change_time for a in self.attributes] if changes is None else changes
        return float(t + self.setup_cost(held, action, costs))


__all__ = ["SetupAttribute", "TaskTimes"]
