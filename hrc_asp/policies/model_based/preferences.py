"""A belief over which preference rules the user has, from wanted and unwanted verdicts.

The candidates are every rule of the kinds a problem file can hold (see
:class:`~hrc_asp.problem.model.PreferenceConstraints`), each decided at one step of a
sequence: ``position(a, k)`` is broken by doing ``a`` when ``k`` tasks are done,
``adjacent(f, t)`` by doing ``t`` right after ``f``, and ``before(f, t)`` by doing ``f`` while
``t`` is not done. A wanted sequence rules out every rule it breaks; an unwanted one says that
at least one rule it breaks, not yet ruled out, is present (a clause). Rules are a priori
present independently, each with its own prior (uniform, about ``expected_rules`` of them,
until :meth:`RuleBelief.set_prior` gives a structured one). The presence probabilities given
the clauses are exact over the ``EXACT_CLAUSES`` shortest clauses that no other implies (a
dynamic programme over which of them the present rules cover); a longer clause beyond those
raises its members to its own one-clause value where that is higher.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hrc_asp.problem.parts import RULE_TYPES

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


#: How many clauses (the shortest) the presence probabilities are exact over.
EXACT_CLAUSES = 12


class RuleBelief:
    """Presence probabilities of the candidate rules of ``n_tasks`` tasks."""

    def __init__(self, n_tasks: int, expected_rules: float) -> None:
        n = n_tasks
        self.n_tasks = n
        self.live = np.ones(3 * n * n, dtype=bool)  # not ruled out by a wanted sequence
        diagonal = np.arange(n) * (n + 1)
        self.live[n * n + diagonal] = False  # adjacent(a, a), before(a, a): not rules
        self.live[2 * n * n + diagonal] = False
        #: The uniform prior, until :meth:`set_prior` gives each candidate its own.
        self.p0 = min(0.5, float(expected_rules) / max(1, int(self.live.sum())))
        self.prior = np.full(self.live.size, self.p0)
        self.clauses: list[np.ndarray] = []
        self.wanted_seen = 0
        self._posterior: np.ndarray | None = None

    def set_prior(self, prior: np.ndarray) -> None:
        """Give each candidate its own prior presence probability (at most 0.5)."""
        prior = np.asarray(prior, dtype=float)
        if prior.shape != self.live.shape or not np.isfinite(prior).all() or (prior < 0).any():
            raise ValueError(f"a rule prior must be {self.live.size} probabilities")
        self.prior = np.minimum(prior, 0.5)
        self._posterior = None

    def update(self, sequence: Sequence[int], unwanted: bool) -> None:
        """Learn from one finished sequence and its verdict."""
        rules = broken_rules(sequence, self.n_tasks)
        if unwanted:
            self.clauses.append(rules)
        else:
            self.live[rules] = False
            self.wanted_seen += 1
        self._posterior = None

    def probabilities(self) -> np.ndarray:
        """Each candidate's presence probability (0 for ruled-out ones)."""
        if self._posterior is None:
            self._posterior = self._compute()
        return self._posterior.copy()

    def chance_unwanted(self, broken: np.ndarray) -> float:
        """The chance that a sequence breaking the candidates ``broken`` is unwanted: that one
        of them is present, given every verdict so far. Exact over the clauses
        :meth:`probabilities` treats exactly (a sequence that breaks every member of an
        unwanted verdict's clause is unwanted for certain, whatever the members' marginals);
        beyond them, a clause it breaks whole still makes it certain."""
        broken = np.asarray(broken, dtype=np.int64)
        broken = broken[self.live[broken]]
        if not broken.size:
            return 0.0
        prior = np.where(self.live, self.prior, 0.0)
        clauses = _minimal([c[self.live[c]] for c in self.clauses])
        if any(np.isin(c, broken).all() for c in clauses):
            return 1.0
        none = np.exp(np.log1p(-np.minimum(prior[broken], 1.0 - 1e-12)).sum())
        exact = clauses[:EXACT_CLAUSES]
        if exact:
            without = prior.copy()
            without[broken] = 0.0
            full = (1 << len(exact)) - 1
            before = _coverage(prior, exact)[2][full]
            after = _coverage(without, exact)[2][full]
            if before > 0.0:
                none *= after / before
        return float(min(1.0, max(0.0, 1.0 - none)))

    def _compute(self) -> np.ndarray:
        prior = np.where(self.live, self.prior, 0.0)
        clauses = _minimal([c[self.live[c]] for c in self.clauses])
        p = _exact(prior, clauses[:EXACT_CLAUSES])
        for members in clauses[EXACT_CLAUSES:]:
            raised = prior[members] / -np.expm1(np.log1p(-prior[members]).sum())
            p[members] = np.maximum(p[members], raised)
        return np.minimum(p, 1.0)

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """A rule set drawn for Thompson sampling: each live rule with its presence
        probability, then a member of every clause that the draw leaves unexplained (by
        those probabilities)."""
        p = self.probabilities()
        present = self.live & (rng.random(self.live.size) < p)
        for clause in self.clauses:
            members = clause[self.live[clause]]
            if members.size and not present[members].any():
                weights = p[members]
                total = weights.sum()
                pick = rng.choice(members.size, p=weights / total) if total > 0 \
                    else rng.integers(members.size)
                present[members[pick]] = True
        return present

    def held(self, least: float = 0.1, most: int = 20) -> list[tuple[int, float]]:
        """The candidates most likely present, as (index, probability), likeliest first: at
        most ``most``, each at least ``least``."""
        p = self.probabilities()
        order = np.argsort(-p, kind="stable")[:most]
        return [(int(r), float(p[r])) for r in order if p[r] >= least]

    def as_blocks(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A per-rule array as the planner's ``position[a, k]``, ``adjacent[f, t]`` and
        ``before[f, t]`` matrices."""
        n = self.n_tasks
        blocks = values.reshape(3, n, n)
        return blocks[0], blocks[1], blocks[2]


def _minimal(clauses: list[np.ndarray]) -> list[np.ndarray]:
    """The non-empty clauses that no other one implies (none holds another's members all),
    shortest first. An empty clause (a verdict no candidate explains) says nothing."""
    kept: list[np.ndarray] = []
    for clause in sorted((c for c in clauses if c.size), key=len):
        if not any(np.isin(k, clause).all() for k in kept):
            kept.append(clause)
    return kept


def _coverage(prior: np.ndarray, clauses: list[np.ndarray]
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The clauses' members, each member's signature (the clauses it lies in, as bits) and
    ``at_least[s]``: the chance that every clause of the set ``s`` has a present member, by a
    dynamic programme over the set of clauses covered, one step per group of rules that lie
    in the same clauses."""
    m = len(clauses)
    members = np.unique(np.concatenate(clauses))
    signature = np.zeros(members.size, dtype=np.int64)
    for j, clause in enumerate(clauses):
        signature[np.searchsorted(members, clause)] |= 1 << j
    groups, group_of = np.unique(signature, return_inverse=True)
    some = -np.expm1(np.bincount(group_of, weights=np.log1p(-prior[members]),
                                 minlength=groups.size))  # a member of the group present
    size = 1 << m
    index = np.arange(size)
    covered = np.zeros(size)
    covered[0] = 1.0
    for group, chance in zip(groups, some, strict=True):
        covered = covered * (1.0 - chance) + np.bincount(index | group,
                                                         weights=covered * chance,
                                                         minlength=size)
    at_least = covered  # at_least[s]: the clauses of s are all covered
    for j in range(m):
        view = at_least.reshape(-1, 2, 1 << j)
        view[:, 0, :] += view[:, 1, :]
    return members, signature, at_least


def _exact(prior: np.ndarray, clauses: list[np.ndarray]) -> np.ndarray:
    """Presence probabilities given that every clause has a present member, exactly."""
    p = prior.copy()
    if not clauses:
        return p
    members, signature, at_least = _coverage(prior, clauses)
    full = len(at_least) - 1
    if at_least[full] <= 0.0:
        return p
    p[members] = prior[members] * at_least[full & ~signature] / at_least[full]
    return p


def rule_record(index: int, n_tasks: int, probability: float,
                ids: Sequence[int] | None = None) -> dict[str, Any]:
    """One candidate as a report names it: its kind and tasks as a problem file's
    ``[[preferences]]`` do (task ids where ``ids`` maps action indices to them, 1-based
    positions), the action indices, and the probability."""
    n = n_tasks
    kind, first, second = KINDS[index // (n * n)], index % (n * n) // n, index % n

    def task(action: int) -> int:
        return int(ids[action]) if ids is not None else action

    if kind == "position":
        named: dict[str, Any] = {"task": task(first), "position": second + 1}
    else:
        named = {"first": task(first), "then": task(second)}
    return {"kind": kind, **named, "actions": [first, second],
            "probability": round(float(probability), 4)}



def describe_rules(records: Sequence[dict[str, Any]]) -> str:
    """Reported rules in words, as ``hrc-asp train`` prints them: each rule and its chance."""
    words = []
    for r in records:
        fields = {k: r[k] for k in ("task", "position", "first", "then") if k in r}
        rule = RULE_TYPES[r["kind"]](**fields)
        words.append(f"{rule.describe()} ({float(r['probability']):.0%})")
    return "; ".join(words)
