"""Precedence graphs as bit masks over action indices: the open-task rule, closures, antichains.

Plain functions on ``prerequisite_masks`` (bit ``j`` of entry ``i``: task ``i`` waits for
task ``j``), shared by the problem model, the static analysis, the solver and the dynamics of
:mod:`hrc_asp.mdp`.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np


def set_bits(mask: int) -> Iterator[int]:
    """The indices of the bits set in ``mask``, lowest first."""
    while mask:
        low = mask & -mask
        yield low.bit_length() - 1
        mask ^= low


def is_open(task: int, done_mask: int | np.ndarray, prerequisite_mask: int) -> bool | np.ndarray:
    """Whether ``task`` may be done next: it is not done and every task it waits for is done.

    The open-task rule, asked here by every layer: the MDP's action mask, the team's task
    masks, the solver, feasibility and the wanted-sequence search (which adds the "before"
    rules to ``prerequisite_mask``).

    :param task: the task's action index.
    :param done_mask: a done set (bit ``k``: task ``k`` is done), or a NumPy integer array of
        done sets, for which the answer is a boolean array (the solver judges a whole layer
        of states at once).
    :param prerequisite_mask: the task's entry of ``prerequisite_masks``.
    """
    return ((done_mask >> task) & 1 | prerequisite_mask & ~done_mask) == 0  # neither is left


def open_tasks(done_mask: int, prerequisite_masks: Sequence[int]) -> int:
    """The bit mask of the tasks open after the done set ``done_mask`` (see :func:`is_open`)."""
    # is_open written out: the MDP and the team call this for every state they have not
    # cached, which on large problems is most states.
    mask, not_done = 0, ~done_mask
    for task, prerequisites in enumerate(prerequisite_masks):
        if not ((done_mask >> task) & 1 | prerequisites & not_done):
            mask |= 1 << task
    return mask


def dependant_lists(prerequisite_masks: Sequence[int]) -> list[list[int]]:
    """Per task, the tasks that wait for it directly (in increasing order)."""
    dependants: list[list[int]] = [[] for _ in prerequisite_masks]
    for task, prerequisites in enumerate(prerequisite_masks):
        for prerequisite in set_bits(prerequisites):
            dependants[prerequisite].append(task)
    return dependants


def open_after(open_mask: int, done_mask: int, task: int, dependants: Sequence[int],
               prerequisite_masks: Sequence[int]) -> int:
    """:func:`open_tasks` after doing ``task``, from the open tasks before it: ``task`` closes
    and only the tasks waiting for it can open (the MDP's step, without a pass over all tasks).

    :param open_mask: ``open_tasks(done_mask, prerequisite_masks)``.
    :param done_mask: the done set before ``task``.
    :param dependants: ``dependant_lists(prerequisite_masks)[task]``.
    """
    done = done_mask | 1 << task
    mask = open_mask & ~(1 << task)
    for waiting in dependants:
        if not prerequisite_masks[waiting] & ~done:  # is_open: not done, nothing left
            mask |= 1 << waiting
    return mask


def open_matrix(done: np.ndarray, prerequisites: np.ndarray) -> np.ndarray:
    """The open-task rule on boolean done matrices, for whole batches of states at once.

    :param done: ``(..., n)`` done bits (booleans or 0/1 numbers).
    :param prerequisites: ``(n, n)``, entry ``[a, b]`` true when task ``a`` waits for ``b``.
    :return: ``(..., n)`` booleans, True where the task is open.
    """
    done = np.asarray(done, dtype=np.float32)
    missing = (1.0 - done) @ np.asarray(prerequisites, dtype=np.float32).T  # per task
    return (done < 0.5) & (missing < 0.5)


def topological_order(prerequisite_masks: Sequence[int]) -> list[int] | None:
    """The tasks in an order that respects every prerequisite (Kahn's algorithm), or None when
    a precedence cycle leaves some never open."""
    n = len(prerequisite_masks)
    waiting = [mask.bit_count() for mask in prerequisite_masks]  # prerequisites not yet done
    dependants = dependant_lists(prerequisite_masks)
    order = [task for task in range(n) if not waiting[task]]
    for done in order:  # the list grows as tasks open
        for task in dependants[done]:
            waiting[task] -= 1
            if not waiting[task]:
                order.append(task)
    return order if len(order) == n else None


def ancestor_masks(prerequisite_masks: Sequence[int]) -> list[int]:
    """Per task, the bit mask of every task it waits for, directly or not (transitive closure).

    One pass in topological order; with a precedence cycle (validation refuses those, the
    wanted-sequence search may meet one through "before" rules) tasks on it become their own
    ancestors, found by repeated passes.
    """
    n = len(prerequisite_masks)
    ancestors = [0] * n
    order = topological_order(prerequisite_masks)
    if order is not None:
        for i in order:  # every prerequisite's closure is known before its dependants'
            ancestors[i] = _closure(prerequisite_masks[i], ancestors)
        return ancestors
    changed = True
    while changed:  # at most n rounds
        changed = False
        for i in range(n):
            closure = _closure(prerequisite_masks[i], ancestors)
            if closure != ancestors[i]:
                ancestors[i], changed = closure, True
    return ancestors


def _closure(prerequisites: int, ancestors: Sequence[int]) -> int:
    """``prerequisites`` with the ``ancestors`` of each of them."""
    closure = prerequisites
    for task in set_bits(prerequisites):
        closure |= ancestors[task]
    return closure


def maximum_antichain(prerequisite_masks: Sequence[int]) -> list[int]:
    """A largest set of tasks no two of which are ordered by precedence (action indices).

    Dilworth/König: a maximum matching between "u before v" pairs gives a minimum chain
    cover, and the vertex cover found from it leaves a maximum antichain (the augmenting-path
    search on bit masks is instant at the solver's sizes). Written here rather than taken from
    networkx (``hopcroft_karp_matching`` + ``to_vertex_cover``), whose import alone costs about
    as much as the whole command line's start-up, paid on every ``solve``.
    """
    n = len(prerequisite_masks)
    ancestors = ancestor_masks(prerequisite_masks)
    later = [0] * n  # later[u]: the tasks that must come after u
    for v in range(n):
        for u in range(n):
            if ancestors[v] >> u & 1:
                later[u] |= 1 << v
    match_of_right = [-1] * n

    def augment(u: int, seen: list[bool]) -> bool:
        for v in set_bits(later[u]):
            if not seen[v]:
                seen[v] = True
                if match_of_right[v] < 0 or augment(match_of_right[v], seen):
                    match_of_right[v] = u
                    return True
        return False

    matched_left = [False] * n
    for u in range(n):
        matched_left[u] = augment(u, [False] * n)
    # König: alternate from the unmatched left vertices (free edges right, matched edges back).
    left_reached, right_reached = [False] * n, [False] * n
    stack = [u for u in range(n) if not matched_left[u]]
    for u in stack:
        left_reached[u] = True
    while stack:
        u = stack.pop()
        for v in set_bits(later[u]):
            if not right_reached[v]:
                right_reached[v] = True
                w = match_of_right[v]
                if w >= 0 and not left_reached[w]:
                    left_reached[w] = True
                    stack.append(w)
    return [x for x in range(n) if left_reached[x] and not right_reached[x]]
