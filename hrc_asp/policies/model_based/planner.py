"""The cheapest sequence under a learned model by exact DP (a beam where a layer is too large).

A step's cost depends on the done set (corrections of the tasks already done, ``before``
rules), the number of done tasks (``position`` rules) and the last task (the setup held,
hence the transition; ``adjacent`` rules); so the DP runs layer by layer over (done set, last task)
states, keeping the cheapest way into each. A layer that would hold more than ``max_states``
states keeps only the ``beam_width`` cheapest (a beam search from there on): the bound is
checked before the next layer is built, so memory stays within ``max_states x n_tasks``
candidates whatever the problem.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hrc_asp.policies.model_based.costs import StepCosts
from hrc_asp.problem.graph import open_matrix
from hrc_asp.problem.model import AssemblyProblem


@dataclass(frozen=True)
class Model:
    """What the planner minimizes: step costs and rule penalties, and forbidden steps.

    ``costs`` are the learned model's step costs (eq. 18's form, see
    :class:`~hrc_asp.policies.model_based.costs.StepCosts`); ``prereq[a, b]``: ``a`` waits for
    ``b``. Rules come as ``position[a, k]``, ``adjacent[f, t]`` and ``before[f, t]`` matrices of
    penalties (``penalty``) and of forbidden steps (``forbidden``, booleans, or None).
    """

    costs: StepCosts
    prereq: np.ndarray
    penalty: tuple[np.ndarray, np.ndarray, np.ndarray]
    forbidden: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def n_tasks(self) -> int:
        return self.costs.n_tasks


def known_model(problem: AssemblyProblem) -> Model:
    """The model a problem itself defines: its step costs (eq. 18), precedence, and
    preference rules as forbidden steps, with no penalty. For benchmarks and tests that
    measure a planner against a known answer; the learner never reads a problem."""
    n = problem.n_tasks
    times = problem.times
    setup = np.array(times.setup_matrix(), dtype=float)
    held = np.array(times.setup_of)
    costs = StepCosts(np.array(times.base, dtype=float),
                      np.asarray(problem.correction_matrix, dtype=float),
                      np.vstack([setup[held], setup[0]]))
    prereq = np.array([[m >> b & 1 for b in range(n)] for m in problem.prerequisite_masks],
                      dtype=bool)
    rules = problem.constraints
    forbidden = np.zeros((3, n, n), dtype=bool)
    for a in range(n):
        forbidden[0, a, list(rules.forbidden_positions[a])] = True
        forbidden[1, list(rules.forbidden_after[a]), a] = True
        forbidden[2, a] = [rules.must_be_done[a] >> b & 1 for b in range(n)]
    zero = np.zeros((n, n))
    return Model(costs, prereq, (zero, zero, zero), (forbidden[0], forbidden[1], forbidden[2]))


@dataclass(frozen=True)
class Plan:
    """A planned sequence of actions, its penalty sum, and whether the search was exact."""

    sequence: list[int]
    penalty: float
    exact: bool


def _keys(done: np.ndarray) -> np.ndarray:
    """One integer per row of a boolean done matrix, equal for equal rows."""
    n = done.shape[1]
    if n <= 62:
        return done.astype(np.int64) @ (np.int64(1) << np.arange(n, dtype=np.int64))
    return np.unique(np.packbits(done, axis=1), axis=0, return_inverse=True)[1].ravel()


class TooManyStates(Exception):
    """The exact DP would hold more than ``max_states`` states in a layer, or evaluate more
    than its ``max_work`` steps (``beam_width=0``)."""


def plan(model: Model, *, done: np.ndarray | None = None, last: int = -1,
         max_states: int = 20_000, beam_width: int = 2_000,
         max_work: int | None = None) -> Plan | None:
    """The cheapest completion from ``done`` (none done by default) after ``last`` (-1: none),
    or None when forbidden steps leave no completion. With ``beam_width=0`` a layer of more
    than ``max_states`` states, or more than ``max_work`` steps evaluated in all, raises
    :class:`TooManyStates` instead of starting a beam."""
    n = model.n_tasks
    start = np.zeros(n, dtype=bool) if done is None else np.asarray(done, dtype=bool).copy()
    position, adjacent, before = model.penalty
    adjacent = np.vstack([adjacent, np.zeros(n)])  # row n: no last task yet
    if model.forbidden is not None:
        f_position, f_adjacent, f_before = model.forbidden
        f_adjacent = np.vstack([f_adjacent, np.zeros(n, dtype=bool)])
        f_before_t = f_before.T.astype(np.int64)
    costs = model.costs
    before_t = before.T
    states = start[None, :]
    lasts = np.array([last if last >= 0 else n])
    cost = np.zeros(1)
    penalty = np.zeros(1)
    history: list[tuple[np.ndarray, np.ndarray]] = []  # per layer: parent state, action
    exact = True
    work = 0
    for k in range(int(start.sum()), n):
        todo = ~states
        open_ = open_matrix(states, model.prereq)
        step_pen = (todo @ before_t) + position[:, k][None, :] + adjacent[lasts]
        if model.forbidden is not None:
            bad = ((todo.astype(np.int64) @ f_before_t) > 0) | f_position[:, k][None, :] | \
                f_adjacent[lasts]
            open_ &= ~bad
        parent, action = np.nonzero(open_)
        if parent.size == 0:
            return None
        work += parent.size
        if max_work is not None and work > max_work:
            raise TooManyStates(f"more than {max_work} steps evaluated by layer {k + 1}")
        step_time = (states.astype(float) @ costs.corrections)[parent, action] + \
            costs.base[action] + costs.transition[lasts[parent], action]
        pen = penalty[parent] + step_pen[parent, action]
        new_cost = cost[parent] + step_time + step_pen[parent, action]  # each penalty once
        new_states = states[parent]
        new_states[np.arange(parent.size), action] = True
        keys = _keys(new_states)
        order = np.lexsort((new_cost, action, keys))
        first = np.ones(order.size, dtype=bool)
        first[1:] = (np.diff(keys[order]) != 0) | (np.diff(action[order]) != 0)
        keep = order[first]
        if keep.size > max_states:
            if beam_width <= 0:
                raise TooManyStates(f"{keep.size} states in layer {k + 1}")
            exact = False
            keep = keep[np.argsort(new_cost[keep], kind="stable")[:beam_width]]
        history.append((parent[keep], action[keep]))
        states, lasts = new_states[keep], action[keep]
        cost, penalty = new_cost[keep], pen[keep]
    best = int(np.argmin(cost)) if cost.size else 0
    sequence: list[int] = []
    index = best
    for parents, actions in reversed(history):
        sequence.append(int(actions[index]))
        index = int(parents[index])
    sequence.reverse()
    return Plan(sequence, float(penalty[best]) if history else 0.0, exact)
