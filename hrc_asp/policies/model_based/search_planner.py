"""Planning at product size: the exact DP where it fits, the solver's local search beyond,
warm-started from the previous episode's plan.

How optimality is traded for time:

* The exact DP (:func:`~hrc_asp.policies.model_based.planner.plan`) runs while every layer
  holds at most ``max_states`` (done set, last task) states and it has evaluated at most
  ``dp_work`` steps in all; its plan is the model's optimum.
  A plan of all tasks whose DP overflows marks the model as too large, and later plans of all
  tasks go straight to the search (the learned prerequisites only shrink, so the state count
  only grows).
* Beyond, the model becomes the solver's :class:`~hrc_asp.solver.local_search.SequenceCosts`
  (float costs scaled to int64 at a resolution of about 1e-12 of the largest sequence cost):
  base times, corrections plus ``before`` penalties as pairwise costs, transitions plus
  ``adjacent`` penalties as path costs, and the ``position`` penalties of the first and the
  last position as the path's start and end costs. Penalties of the positions in between are
  not seen by the search's moves (a position cost depends on the whole prefix); every
  candidate is judged on the full model, penalties included, so they still decide between the
  start and the searched sequence. Forbidden rules are hard: ``before`` rules are precedence,
  ``adjacent`` rules forbid neighbours, ``position`` rules are checked on every move.
* The search starts from the cheapest of the previous plan, the best wanted sequence the
  caller remembers and the greedy construction, and spends ``search_work`` evaluated moves
  cold (no previous plan) or ``warm_work`` warm. If the model moved so little since the
  previous plan that no sequence's cost changed by more than ``skip_tolerance`` of the plan's
  cost (a bound summed over the cost terms), the previous plan is kept without a search: it is
  then within its earlier gap plus ``2 * skip_tolerance`` of the new model's optimum.
* Where the greedy construction finds no start within :data:`CONSTRUCT_STEPS_PER_TASK` steps
  per task (drawn rules can leave few sequences, and dead ends) and no earlier sequence obeys
  the drawn rules, the DP keeps the ``beam_width`` cheapest states of every layer (a beam search;
  None if it loses every completion).
* The answer is never worse, on the full model, than the start it was searched from. Work is
  counted, not timed: the same models, in the same order, give the same plans on any machine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hrc_asp.errors import SolverLimitError
from hrc_asp.policies.model_based.planner import Model, Plan, TooManyStates, plan
from hrc_asp.solver.local_search import SequenceCosts, construct_costs, improve_costs

#: Steps (backtracking included) the greedy construction may take per task to do.
CONSTRUCT_STEPS_PER_TASK = 20
#: Integer units per largest possible sequence cost when float costs are scaled to int64.
RESOLUTION = 1e12


@dataclass(frozen=True)
class _Local:
    """A model restricted to the tasks still to do, as float arrays of the local search's
    form, with the hard rules as its precedence and checks."""

    tasks: np.ndarray  # local index -> task
    base: np.ndarray  # (m,)
    path: np.ndarray  # (m + 1, m): [previous (m: the start), next]
    end: np.ndarray  # (m,)
    pairwise: np.ndarray  # (m, m)
    middle: np.ndarray  # (m, m): position penalties the moves do not see, [a, local position]
    prereq: tuple[int, ...]
    forbidden_after: tuple[frozenset[int], ...]
    forbidden_positions: tuple[frozenset[int], ...]

    def same_rules(self, other: _Local) -> bool:
        return np.array_equal(self.tasks, other.tasks) and self.prereq == other.prereq and \
            self.forbidden_after == other.forbidden_after and \
            self.forbidden_positions == other.forbidden_positions

    def integer(self) -> SequenceCosts:
        """The solver's form, scaled to int64."""
        magnitude = np.abs(self.base).sum() + np.abs(self.path).max(initial=0.0) * \
            (len(self.base) + 1) + np.abs(self.end).max(initial=0.0) + \
            np.abs(self.pairwise).sum()
        unit = RESOLUTION / magnitude if magnitude > 0 else 1.0

        def scaled(x: np.ndarray) -> np.ndarray:
            return np.rint(x * unit).astype(np.int64)

        return SequenceCosts(int(scaled(self.base).sum()), scaled(self.path),
                             scaled(self.pairwise), self.prereq, self.forbidden_after,
                             self.forbidden_positions, end=scaled(self.end))

    def change_bound(self, other: _Local) -> float:
        """The most any sequence's cost can differ between two local models of one task set."""
        path = np.abs(self.path - other.path).max(axis=0).sum()
        pair = np.abs(self.pairwise - other.pairwise)
        return float(np.abs(self.base - other.base).sum() + path +
                     np.abs(self.end - other.end).max(initial=0.0) +
                     np.triu(np.maximum(pair, pair.T), 1).sum() +
                     np.abs(self.middle - other.middle).max(axis=1, initial=0.0).sum())


def _mask(bits: np.ndarray) -> int:
    return sum(1 << int(i) for i in np.flatnonzero(bits))


def local_model(model: Model, done: np.ndarray, last: int) -> _Local:
    """``model`` from the state (``done``, ``last``) on, over the tasks still to do."""
    n = model.n_tasks
    tasks = np.flatnonzero(~done)
    m, k0 = tasks.size, int(done.sum())
    costs, (position, adjacent, before) = model.costs, model.penalty
    held = last if last >= 0 else n
    grid = np.ix_(tasks, tasks)
    base = costs.base[tasks] + costs.corrections[done][:, tasks].sum(axis=0)
    path = np.vstack([costs.transition[grid] + adjacent[grid],
                      costs.transition[held, tasks] +
                      (adjacent[last, tasks] if last >= 0 else 0.0)])
    path[m] += position[tasks, k0]
    end = position[tasks, n - 1].copy() if m > 1 else np.zeros(m)
    middle = np.zeros((m, m))
    if m > 2:
        middle[:, 1:m - 1] = position[tasks, k0 + 1:n - 1]
    waits = model.prereq[grid]
    after: list[frozenset[int]] = [frozenset()] * m
    positions: list[frozenset[int]] = [frozenset()] * m
    if model.forbidden is not None:
        f_position, f_adjacent, f_before = model.forbidden
        waits = waits | f_before[grid]  # "a before j" forbidden: a waits for j
        first_bad = f_adjacent[last, tasks] if last >= 0 else np.zeros(m, dtype=bool)
        for i, a in enumerate(tasks):
            after[i] = frozenset(int(j) for j in np.flatnonzero(f_adjacent[tasks, a]))
            bad = set((np.flatnonzero(f_position[a, k0:]) ).tolist())
            if first_bad[i]:
                bad.add(0)
            positions[i] = frozenset(bad)
    return _Local(tasks, base, path, end, costs.corrections[grid] + before[grid], middle,
                  tuple(_mask(row) for row in waits), tuple(after), tuple(positions))


def value(local: _Local, order: list[int]) -> float:
    """The full cost (time and every penalty) of a local order."""
    o = np.asarray(order, dtype=np.int64)
    m = len(o)
    previous = np.concatenate([[m], o[:-1]])
    pair = local.pairwise[np.ix_(o, o)]
    return float(local.base.sum() + local.path[previous, o].sum() + local.end[o[-1]] +
                 np.triu(pair, 1).sum() + local.middle[o, np.arange(m)].sum())


def is_allowed(local: _Local, order: list[int]) -> bool:
    """Whether a local order does every task once and breaks no hard rule."""
    m = len(local.tasks)
    if sorted(order) != list(range(m)):
        return False
    done, previous = 0, -1
    for k, a in enumerate(order):
        if local.prereq[a] & ~done or k in local.forbidden_positions[a] or \
                previous in local.forbidden_after[a]:
            return False
        done |= 1 << a
        previous = a
    return True


def _ordered(prereq: tuple[int, ...]) -> bool:
    """Whether precedence bit masks admit an order (have no cycle)."""
    rest, done = set(range(len(prereq))), 0
    while rest:
        ready = [a for a in rest if not prereq[a] & ~done]
        if not ready:
            return False
        rest.difference_update(ready)
        done |= sum(1 << a for a in ready)
    return True


def _penalty(model: Model, sequence: list[int], done: np.ndarray, last: int) -> float:
    """The rule penalties a completion collects."""
    position, adjacent, before = model.penalty
    done = done.copy()
    total = 0.0
    for k, a in enumerate(sequence, start=int(done.sum())):
        total += position[a, k] + before[a, ~done].sum() + (adjacent[last, a] if last >= 0
                                                            else 0.0)
        done[a] = True
        last = a
    return float(total)


class Planner:
    """Plans one model after another (see the module): the DP where it fits, else the local
    search warm-started from the previous plan; remembers what the next plan starts from."""

    def __init__(self, *, max_states: int, beam_width: int, search_work: int, warm_work: int,
                 skip_tolerance: float, dp_work: int | None = None) -> None:
        self.max_states, self.beam_width, self.dp_work = max_states, beam_width, dp_work
        self.search_work, self.warm_work = search_work, warm_work
        self.skip_tolerance = skip_tolerance
        self.too_large = False  # a plan of all tasks overflowed the DP
        self.previous: tuple[_Local, list[int]] | None = None  # the last full plan's model
        self.wanted: list[int] | None = None  # a wanted sequence to start from
        self.calls = 0
        self.last_work = 0  # evaluated moves of the last plan (0: DP or skipped)

    def remember(self, sequence: list[int]) -> None:
        """A wanted sequence (the fastest one met) that later searches start from."""
        self.wanted = [int(a) for a in sequence]

    def plan(self, model: Model, *, done: np.ndarray | None = None, last: int = -1) -> Plan | None:
        """The planned completion from (``done``, ``last``); None when the hard rules leave
        none."""
        n = model.n_tasks
        done = np.zeros(n, dtype=bool) if done is None else np.asarray(done, dtype=bool)
        full = not done.any()
        self.calls += 1
        self.last_work = 0
        if not (full and self.too_large):
            try:
                return plan(model, done=done, last=last, max_states=self.max_states,
                            beam_width=0, max_work=self.dp_work)
            except TooManyStates:
                self.too_large |= full
        return self._search(model, done, last, full)

    def _search(self, model: Model, done: np.ndarray, last: int, full: bool) -> Plan | None:
        local = local_model(model, done, last)
        tasks = local.tasks
        where = {int(t): i for i, t in enumerate(tasks)}
        starts: list[list[int]] = []
        previous = self.previous if full else None
        known = ([] if previous is None else [previous[1]]) + \
            ([] if self.wanted is None else [self.wanted])
        for sequence in known:
            if set(sequence) >= set(where):
                order = [where[a] for a in sequence if a in where]
                if is_allowed(local, order):
                    starts.append(order)
        if previous is not None and starts and starts[0] == previous[1] and \
                previous[0].same_rules(local) and local.change_bound(previous[0]) <= \
                self.skip_tolerance * abs(value(local, starts[0])):
            return self._done(model, local, starts[0], done, last, full)
        if not starts and not _ordered(local.prereq):
            return None  # drawn "before" rules close a cycle: no sequence obeys them all
        warm = bool(starts)
        costs = local.integer()
        try:
            starts.append(construct_costs(costs, seed=self.calls,
                                          steps=CONSTRUCT_STEPS_PER_TASK * len(tasks)))
        except SolverLimitError:
            if not starts:  # no start: the DP's beam, or nothing when the rules leave none
                found = plan(model, done=done, last=last, max_states=self.beam_width,
                             beam_width=self.beam_width)
                return found
        start = min(starts, key=lambda order: value(local, order))
        work = self.warm_work if warm else self.search_work
        order, _ = improve_costs(costs, start, work=work, seed=self.calls)
        self.last_work = work
        if value(local, order) > value(local, start):
            order = start
        return self._done(model, local, order, done, last, full)

    def _done(self, model: Model, local: _Local, order: list[int], done: np.ndarray,
              last: int, full: bool) -> Plan:
        sequence = [int(local.tasks[i]) for i in order]
        if full:
            self.previous = (local, sequence)
        return Plan(sequence, _penalty(model, sequence, done, last), False)
