"""A belief over which preference rules the user has, from wanted and unwanted verdicts.

The candidates are every rule of the kinds a problem file can hold (see
:class:`~hrc_asp.problem.model.PreferenceConstraints`), each decided at one step of a
sequence: ``position(a, k)`` is broken by doing ``a`` when ``k`` tasks are done,
``adjacent(f, t)`` by doing ``t`` right after ``f``, and ``before(f, t)`` by doing ``f`` while
``t`` is not done. A wanted sequence rules out every rule it breaks; an unwanted one says that
at least one rule it breaks, not yet ruled out, is present (a clause). Rules are a priori
present independently with probability ``p0`` (about ``expected_rules`` of them); a rule's
presence probability is ``p0``, raised to ``p0 / (1 - (1 - p0)^k)`` by a clause with ``k``
members left (the exact value for one clause; the largest over its clauses otherwise).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: Kinds of candidate rules, in the order of their blocks of ``n * n`` indices.
KINDS = ("position", "adjacent", "before")


def broken_rules(sequence: Sequence[int], n_tasks: int) -> np.ndarray:
    """Indices of the candidate rules that a (partial) sequence of actions breaks."""
    n = n_tasks
    done = np.zeros(n, dtype=bool)
    broken: list[int] = []
    last = -1
    for k, a in enumerate(sequence):
        broken.append(a * n + k)
        if last >= 0:
            broken.append(n * n + last * n + a)
        broken.extend((2 * n * n + a * n + np.flatnonzero(~done)).tolist())
        done[a] = True
        last = a
    return _drop_self(np.array(broken, dtype=np.int64), n)


def _drop_self(rules: np.ndarray, n: int) -> np.ndarray:
    """Without ``before(a, a)`` (``a`` is not done while being done: no rule)."""
    local = rules - 2 * n * n
    self_before = (local >= 0) & (local // n == local % n)
    return np.unique(rules[~self_before])


class RuleBelief:
    """Presence probabilities of the candidate rules of ``n_tasks`` tasks."""

    def __init__(self, n_tasks: int, expected_rules: float) -> None:
        n = n_tasks
        self.n_tasks = n
        self.live = np.ones(3 * n * n, dtype=bool)  # not ruled out by a wanted sequence
        diagonal = np.arange(n) * (n + 1)
        self.live[n * n + diagonal] = False  # adjacent(a, a), before(a, a): not rules
        self.live[2 * n * n + diagonal] = False
        self.p0 = min(0.5, float(expected_rules) / max(1, int(self.live.sum())))
        self.clauses: list[np.ndarray] = []
        self.wanted_seen = 0

    def update(self, sequence: Sequence[int], unwanted: bool) -> None:
        """Learn from one finished sequence and its verdict."""
        rules = broken_rules(sequence, self.n_tasks)
        if unwanted:
            self.clauses.append(rules)
        else:
            self.live[rules] = False
            self.wanted_seen += 1

    def probabilities(self) -> np.ndarray:
        """Each candidate's presence probability (0 for ruled-out ones)."""
        p = np.where(self.live, self.p0, 0.0)
        for clause in self.clauses:
            members = clause[self.live[clause]]
            if members.size:  # an empty clause: the verdict has no explanation among candidates
                raised = self.p0 / (1.0 - (1.0 - self.p0) ** members.size)
                p[members] = np.maximum(p[members], raised)
        return p

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """A rule set drawn for Thompson sampling: each live rule with ``p0``, then one member
        of every clause that the draw leaves unexplained."""
        present = self.live & (rng.random(self.live.size) < self.p0)
        for clause in self.clauses:
            members = clause[self.live[clause]]
            if members.size and not present[members].any():
                present[members[rng.integers(members.size)]] = True
        return present

    def as_blocks(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A per-rule array as the planner's ``position[a, k]``, ``adjacent[f, t]`` and
        ``before[f, t]`` matrices."""
        n = self.n_tasks
        blocks = values.reshape(3, n, n)
        return blocks[0], blocks[1], blocks[2]
