"""Static analysis of a problem: facts decided before any learning or solving.

:func:`has_wanted_sequence` tells whether the preferences leave any wanted sequence; loading
warns when they leave none, and the generator draws until they leave some.
"""

from __future__ import annotations

from hrc_asp.problem.graph import ancestor_masks, open_tasks, topological_order
from hrc_asp.problem.model import AssemblyProblem

#: Default budget of :func:`has_wanted_sequence` when called on files a user hands us.
WANTED_SEARCH_WORK = 2_000_000


def has_wanted_sequence(problem: AssemblyProblem, max_work: int | None = None) -> bool | None:
    """Whether some feasible sequence breaks no preference rule.

    Two exact shortcuts prove "no" cheaply: a "before" rule acts, for wanted sequences, as an
    extra precedence, so a cycle through real and extra precedences leaves no wanted sequence;
    and a task forbidden at every position it can take leaves none. Otherwise a depth-first
    search over (done-set, last task) decides, skipping states known to be dead ends. That
    search is exponential at worst; with ``max_work`` it gives up (returns ``None``) after
    that many task checks, so validating a hostile file stays fast.
    """
    rules = problem.constraints
    n = problem.n_tasks
    prereq = list(rules.wanted_prerequisites)
    full = problem.full_mask

    # Shortcut 1: the precedences of wanted sequences must be acyclic.
    if topological_order(prereq) is None:
        return False

    # Shortcut 2: the positions a task can take follow from its ancestors and descendants.
    ancestors = ancestor_masks(prereq)
    for i in range(n):
        if rules.forbidden_positions[i]:
            n_descendants = sum(1 for j in range(n) if ancestors[j] >> i & 1)
            earliest, latest = ancestors[i].bit_count(), n - 1 - n_descendants
            if all(p in rules.forbidden_positions[i] for p in range(earliest, latest + 1)):
                return False

    def options(done: int, last: int) -> list[int]:
        position, ready = done.bit_count(), open_tasks(done, prereq)
        return [i for i in range(n)
                if ready >> i & 1
                and position not in rules.forbidden_positions[i]
                and last not in rules.forbidden_after[i]]

    dead: set[tuple[int, int]] = set()
    work = 0
    stack = [(0, -1, iter(options(0, -1)))]
    while stack:
        done, last, choices = stack[-1]
        i = next(choices, None)
        if i is None:
            dead.add((done, last if rules.track_last else -1))
            stack.pop()
            continue
        now = done | 1 << i
        if now == full:
            return True
        if (now, i if rules.track_last else -1) in dead:
            continue
        work += n
        if max_work is not None and work > max_work:
            return None
        stack.append((now, i, iter(options(now, i))))
    return False
