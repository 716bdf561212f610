"""The prior presence probability of each candidate preference rule, from what the masks showed.

A person's rules tend to be few, about tasks near each other in the order, and about the ends
of the sequence. The prior spends ``expected_rules`` over the three kinds alike; within a kind,
``STRUCTURED`` of it goes to the rules that the inferred prerequisites leave possible, weighted
(``position(a, k)`` by closeness of ``k`` to an end, ``adjacent``/``before`` by closeness of
the two tasks' places in the order), ``RELEVANT`` uniformly to those possible rules, and the
rest uniformly to every candidate, so that any rule, a uniformly drawn one too, keeps a
chance and is still found, only later.

A rule is possible where the prerequisites (``prereq[a, b]``: ``a`` waits for ``b``, a
superset of the true ones) let a sequence break it: ``position(a, k)`` where ``k`` lies
between the numbers of ``a``'s ancestors and ``n - 1`` minus its descendants,
``before(f, t)`` where neither task waits for the other, ``adjacent(f, t)`` where ``f`` does
not wait for ``t`` and no task stands between them.
"""

from __future__ import annotations

import numpy as np

#: Share of a kind's expected rules spread over its possible rules by weight.
STRUCTURED = 0.6
#: Share spread uniformly over its possible rules; the rest goes to every candidate.
RELEVANT = 0.3


def ancestors(prereq: np.ndarray) -> np.ndarray:
    """``anc[a, b]``: ``a`` waits for ``b``, directly or through other tasks."""
    anc = np.asarray(prereq, dtype=bool).copy()
    while True:
        grown = anc | ((anc.astype(np.int32) @ anc.astype(np.int32)) > 0)
        if np.array_equal(grown, anc):
            return anc
        anc = grown


def possible_rules(prereq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which ``position[a, k]``, ``adjacent[f, t]``, ``before[f, t]`` rules a sequence that
    keeps ``prereq`` can break."""
    n = prereq.shape[0]
    anc = ancestors(prereq)
    np.fill_diagonal(anc, False)
    earliest, latest = anc.sum(axis=1), n - 1 - anc.sum(axis=0)
    k = np.arange(n)
    position = (k[None, :] >= earliest[:, None]) & (k[None, :] <= latest[:, None])
    off = ~np.eye(n, dtype=bool)
    before = off & ~anc & ~anc.T
    between = (anc.astype(np.int32) @ anc.astype(np.int32)) > 0  # t waits for x, x for f
    adjacent = off & ~anc & ~between.T
    return position, adjacent, before


def _spread(mass: float, weights: np.ndarray) -> np.ndarray:
    total = weights.sum()
    return weights * (mass / total) if total > 0 else np.zeros_like(weights)


def rule_prior(prereq: np.ndarray, expected_rules: float) -> np.ndarray:
    """Each candidate's prior presence probability, in :func:`broken_rules`' index order."""
    n = prereq.shape[0]
    anc = ancestors(prereq)
    np.fill_diagonal(anc, False)
    middle = (anc.sum(axis=1) + n - 1 - anc.sum(axis=0)) / 2.0  # of each task's place window
    k = np.arange(n, dtype=float)
    near_end = 1.0 / (1.0 + np.minimum(k, n - 1 - k))
    near = 1.0 / (1.0 + np.abs(middle[:, None] - middle[None, :]))
    off = ~np.eye(n, dtype=bool)
    shapes = (np.broadcast_to(near_end[None, :], (n, n)), near, near)
    per_kind = float(expected_rules) / 3.0
    blocks = []
    for allowed, weight, candidates in zip(possible_rules(prereq), shapes,
                                           (np.ones((n, n), dtype=bool), off, off),
                                           strict=True):
        structured = _spread(per_kind * STRUCTURED, np.where(allowed, weight, 0.0))
        relevant = _spread(per_kind * RELEVANT, allowed.astype(float))
        rest = per_kind - structured.sum() - relevant.sum()
        blocks.append(structured + relevant + _spread(rest, candidates.astype(float)))
    return np.minimum(0.5, np.stack(blocks).reshape(-1))
