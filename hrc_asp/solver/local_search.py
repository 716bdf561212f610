"""A primal heuristic for long sequences: a greedy start and an iterated segment-exchange search.

A sequence's time (eq. 18) is a constant (the base times) plus a path cost (each task's setup
time given the previous task's setup) plus a pairwise cost (``C[k, i]`` for every ``k`` done
before ``i``). Routing libraries search the path cost only: the pairwise term depends on the
whole order, so the search here is written for eq. 18 itself. Even on pure path costs (TSPLIB
sequential ordering problems, precedence as ``cumul(j) < cumul(i)`` constraints) OR-Tools'
``RoutingModel`` with guided local search, started from :func:`construct`, ended 6.5-44 %
above the optimum after 30 s where this search is within 0-8.6 % after 6 s (ESC47, ft53.1,
prob.42, kro124p.1, rbg048a), so it serves both.

Its move is the path-preserving 3-exchange of the sequential ordering problem (Gambardella &
Dorigo 2000, "SOP-3-exchange"): two adjacent segments ``A B`` become ``B A``; every block move
(Or-opt) is one. From one cut (an edge of the sequence) the search takes the cut as the first
one with a block of up to :data:`SEGMENT_LENGTH` tasks moved later past a segment of any
length, and, on the reversed sequence (costs and precedence transposed), as the last one with
a block moved earlier. All (block, end) pairs of one cut are evaluated at once with NumPy:

- precedence: a right segment ends before the first task that waits for the block (so no task
  passes its latest predecessor or its earliest successor);
- the path part of the change is six setup entries; the pairwise part is the sum of
  ``C[r, l] - C[l, r]`` over the block's tasks ``l`` and the passed tasks ``r`` (cumulative sums);
- preference rules keep the sequence wanted: "before" rules are precedence, adjacency rules
  forbid new neighbours, position rules are checked on the best candidates.

A full descent (best move per cut, cuts in a seeded order) reaches a local optimum; then an
iterated local search reorders a random window of :data:`KICK_LENGTH` tasks at random (which
no single exchange undoes), descends from the cuts the change touched, and keeps the result if
it is no worse than the current sequence or within :data:`SLACK` per mille of the best.
``work`` counts evaluated moves (plus :data:`STEP_WORK` per search from a cut), so the answer
depends only on the problem, the start, the seed and ``work``, never on the machine's speed.
"""

from __future__ import annotations

import copy
import random
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hrc_asp.errors import ConfigurationError, SolverLimitError
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.solver.dp import IntegerTimes

#: Moves :func:`improve` evaluates by default (20-30 CPU seconds at 50-100 tasks).
DEFAULT_WORK = 1_000_000_000

#: Steps the greedy construction may take before it gives up (backtracking included).
CONSTRUCT_STEPS = 200_000

#: The longest block a move takes past a segment of any length (in either direction).
SEGMENT_LENGTH = 30

#: How many tasks a perturbation reorders.
KICK_LENGTH = 10

#: How far (per mille) above the best time a perturbed sequence may be and still be kept.
SLACK = 10

#: The work of one search from a cut, beside its evaluated moves (its NumPy calls).
STEP_WORK = 1024


@dataclass(frozen=True)
class SequenceCosts:
    """Eq. 18's structure in integers, for a model not read from a problem file.

    A sequence of the ``n`` tasks costs ``base`` + ``path[previous, next]`` for each step
    (row ``n``: the first step) + ``end[last]`` + ``pairwise[k, i]`` for every ``k`` done
    before ``i``. ``prereq[i]``: the bit mask of the tasks ``i`` waits for;
    ``forbidden_after[i]``: the tasks ``i`` may not directly follow; ``forbidden_positions[i]``:
    the positions (0-based) ``i`` may not take.
    """

    base: int
    path: np.ndarray
    pairwise: np.ndarray
    prereq: Sequence[int]
    forbidden_after: Sequence[frozenset[int]]
    forbidden_positions: Sequence[frozenset[int]]
    end: np.ndarray | None = None

    @property
    def n_tasks(self) -> int:
        return len(self.prereq)


class _Model:
    """Eq. 18 over a padded path: node ``n`` is the start (nothing held), ``n + 1`` the end."""

    def __init__(self, costs: SequenceCosts) -> None:
        n = self.n = costs.n_tasks
        path = np.asarray(costs.path, dtype=np.int64)
        if path.shape != (n + 1, n) or np.shape(costs.pairwise) != (n, n):
            raise ConfigurationError(f"sequence costs of {n} tasks: path must be ({n + 1}, {n}) "
                                     f"and pairwise ({n}, {n}), got {path.shape} and "
                                     f"{np.shape(costs.pairwise)}")
        self.w = np.zeros((n + 2, n + 2), dtype=np.int64)  # [previous, next]
        self.w[:n + 1, :n] = path
        if costs.end is not None:
            self.w[:n, n + 1] = costs.end
        self.w_rows = self.w.tolist()
        self.base = int(costs.base)
        self.c = np.asarray(costs.pairwise, dtype=np.int64)
        self.pairwise = bool(self.c.any())
        self.d = np.zeros((n + 2, n + 2), dtype=np.int64)  # [r, l]: C[r, l] - C[l, r]
        self.d[:n, :n] = self.c - self.c.T
        self.prereq = [*costs.prereq, 0, (1 << n) - 1]
        #: [a, b]: b waits directly for a (a precedence or a "before" rule; the end for all).
        self.succ = np.zeros((n + 2, n + 2), dtype=bool)
        self.succ[:n, n + 1] = True
        for b in range(n):
            rest = self.prereq[b]
            while rest:
                low = rest & -rest
                self.succ[low.bit_length() - 1, b] = True
                rest ^= low
        self.forbidden_after = list(costs.forbidden_after)
        self.bad: np.ndarray | None = None  # [previous, next]: an adjacency rule forbids it
        if any(self.forbidden_after):
            self.bad = np.zeros((n + 2, n + 2), dtype=bool)
            for b, firsts in enumerate(self.forbidden_after):
                for a in firsts:
                    self.bad[a, b] = True
        self.forbidden_positions = list(costs.forbidden_positions)
        self.ruled = [(a, p) for a, p in enumerate(self.forbidden_positions) if p]

    @classmethod
    def of(cls, problem: AssemblyProblem) -> _Model:
        """The model of a problem's times (in :class:`~hrc_asp.solver.dp.IntegerTimes` units)
        and wanted orders."""
        times = IntegerTimes(problem)
        setup = np.array(times.setup, dtype=np.int64)  # [s, i]
        held = np.array(problem.times.setup_of, dtype=np.int64)
        rules = problem.constraints
        return cls(SequenceCosts(int(sum(times.base)), np.vstack([setup[held], setup[0]]),
                                 times.corrections, rules.wanted_prerequisites,
                                 rules.forbidden_after, rules.forbidden_positions))

    def reversed(self) -> _Model:
        """The model of reversed sequences (path costs, pairwise costs and precedence
        transposed) for the moves :class:`_View` searches; :meth:`value` is not for it."""
        n = self.n
        other = copy.copy(self)
        other.w = np.ascontiguousarray(self.w.T)
        other.w_rows = other.w.tolist()
        other.d = np.ascontiguousarray(self.d.T)
        other.succ = np.ascontiguousarray(self.succ.T)
        other.succ[:n, n] = True  # the start is the reversed sequence's end
        other.succ[n + 1, :] = False
        if self.bad is not None:
            other.bad = np.ascontiguousarray(self.bad.T)
        other.ruled = [(a, frozenset(n - 1 - q for q in p)) for a, p in self.ruled]
        return other

    def value(self, sequence: Sequence[int]) -> int:
        """The exact time of ``sequence`` in integer units."""
        path = np.array([self.n, *sequence, self.n + 1], dtype=np.int64)
        total = self.base + int(self.w[path[:-1], path[1:]].sum())
        if self.pairwise:
            seq = np.asarray(sequence, dtype=np.int64)
            total += int(np.triu(self.c[np.ix_(seq, seq)], 1).sum())
        return total

    def is_wanted(self, sequence: Sequence[int]) -> bool:
        """Whether ``sequence`` does every task once, in a wanted order."""
        done, last = 0, -1
        for position, a in enumerate(sequence):
            if not (isinstance(a, int | np.integer) and 0 <= a < self.n) or done >> a & 1 \
                    or self.prereq[a] & ~done or position in self.forbidden_positions[a] \
                    or last in self.forbidden_after[a]:
                return False
            done |= 1 << a
            last = int(a)
        return done == (1 << self.n) - 1


def objective(problem: AssemblyProblem, sequence: Sequence[int]) -> int:
    """The exact time (eq. 17/18) of a sequence of action indices, in the integer units of
    :class:`~hrc_asp.solver.dp.IntegerTimes`."""
    return _Model.of(problem).value(sequence)


def construct(problem: AssemblyProblem, *, seed: int = 0) -> list[int]:
    """A wanted sequence by a greedy rule: next, the open task that adds the least setup time
    and pairwise cost against the tasks still to do; dead ends (position and adjacency rules)
    are backtracked. Ties are broken by ``seed``."""
    return _construct(_Model.of(problem), seed, problem.name)


def _construct(model: _Model, seed: int, name: str, limit: int = CONSTRUCT_STEPS) -> list[int]:
    """:func:`construct` on a compiled problem."""
    n, w = model.n, model.w
    d = model.d[:n, :n]
    rng = random.Random(seed)
    tie = np.array([rng.random() for _ in range(n)])
    full = (1 << n) - 1
    remaining = np.ones(n, dtype=np.int64)

    def choices(done: int, last: int) -> list[int]:
        position = done.bit_count()
        ready = [a for a in range(n) if not done >> a & 1 and not model.prereq[a] & ~done
                 and position not in model.forbidden_positions[a]
                 and last not in model.forbidden_after[a]]
        if not ready:
            return []
        held = n if last < 0 else last
        keys = 2 * w[held, ready] + d[ready] @ remaining
        return [ready[k] for k in np.lexsort((tie[ready], keys))[::-1]]  # best last

    sequence: list[int] = []
    stack = [choices(0, -1)]
    dead: set[tuple[int, int]] = set()
    done, steps = 0, 0
    while stack:
        if done == full:
            return sequence
        options = stack[-1]
        last = sequence[-1] if sequence else -1
        if not options:
            dead.add((done, last))
            stack.pop()
            if sequence:
                a = sequence.pop()
                done ^= 1 << a
                remaining[a] = 1
            continue
        steps += 1
        if steps > limit:
            break
        a = options.pop()
        if (done | 1 << a, a) in dead:
            continue
        sequence.append(a)
        done |= 1 << a
        remaining[a] = 0
        stack.append(choices(done, a))
    if done == full:
        return sequence
    why = "the preferences leave none" if not stack else \
        f"none within {limit} steps"
    raise SolverLimitError(f"{name}: the greedy construction found no wanted sequence "
                           f"({why})")


class _View:
    """The current sequence as one direction reads it (forward, or reversed with the model's
    costs and precedence transposed), with the arrays its moves read."""

    def __init__(self, model: _Model) -> None:
        self.model = model
        self.work = 0

    def set_path(self, path: list[int]) -> None:
        """Make ``path`` (padded) the current sequence and refresh what the moves read."""
        m = self.model
        self.path = path
        self.p = np.array(path, dtype=np.int64)
        self.pos = np.empty(m.n + 2, dtype=np.int64)
        self.pos[self.p] = np.arange(m.n + 2)
        self.edge = m.w[self.p[:-1], self.p[1:]]  # [t]: setup cost from path[t] to path[t + 1]
        self.after = m.succ[:, self.p]  # [a, t]: path[t] waits directly for a
        self.to_next = m.w[:, self.p[1:]]  # [a, t]: setup cost from a to path[t + 1]
        self.into = m.w[self.p].T  # [b, t]: setup cost from path[t] to b
        if m.pairwise:
            self.pair = m.d.T[:, self.p]  # [l, t]: C[path[t], l] - C[l, path[t]]

    def best_at(self, h: int, length: int) -> tuple[int, int, int]:
        """The best wanted exchange ``path[h+1..i]`` <-> ``path[i+1..j]`` with a left segment
        of at most ``length`` tasks, as (delta, i, j); delta 0 when none improves.

        All (i, j) at once: row k is the left segment ``path[h+1..h+1+k]``, column j the right
        end."""
        m, p, n = self.model, self.p, self.model.n
        rows = min(length, n - 1 - h)
        if rows <= 0:
            return 0, -1, -1
        a, b = self.path[h], self.path[h + 1]
        ends = np.arange(h + 1, h + 1 + rows)  # i of each row
        lefts = p[h + 1:h + 1 + rows]
        columns = np.arange(n + 1)
        right = columns[None, :] > ends[:, None]
        # Precedence: a right end may not pass a task that waits for the left segment.
        blocked = np.logical_or.accumulate(self.after[lefts, :n + 1], axis=0) & right
        valid = right & ~np.logical_or.accumulate(blocked, axis=1)
        delta = self.to_next[lefts] + (self.into[b, :n + 1] - self.edge)[None, :]
        delta += (m.w[a, p[h + 2:h + 2 + rows]] - self.edge[h] - self.edge[ends])[:, None]
        if m.pairwise:
            paired = np.cumsum(np.cumsum(self.pair[lefts, :n + 1], axis=0), axis=1)
            delta += paired - paired[np.arange(rows), ends][:, None]
        if m.bad is not None:
            valid &= ~(m.bad[lefts][:, p[1:]] | m.bad[p[:n + 1], b][None, :])
            valid &= ~m.bad[a, p[h + 2:h + 2 + rows]][:, None]
        self.work += STEP_WORK + rows * (n + 1)
        delta[~valid] = 0
        flat = int(delta.argmin())
        if delta.flat[flat] >= 0:
            return 0, -1, -1
        if not m.ruled:
            k, j = divmod(flat, n + 1)
            return int(delta.flat[flat]), h + 1 + k, j
        better = np.flatnonzero(delta < 0)
        for flat in better[np.argsort(delta.flat[better], kind="stable")]:
            k, j = divmod(int(flat), n + 1)
            if self.positions_ok(h, h + 1 + k, j):
                return int(delta.flat[flat]), h + 1 + k, j
        return 0, -1, -1

    def positions_ok(self, h: int, i: int, j: int) -> bool:
        """Whether the exchange (h, i, j) puts no task at a position a rule forbids it."""
        for a, forbidden in self.model.ruled:
            t = int(self.pos[a])
            if h < t <= i:
                t += j - i
            elif i < t <= j:
                t -= i - h
            else:
                continue
            if t - 1 in forbidden:
                return False
        return True


class _Search:
    """One sequence under the segment-exchange search, read forward and backward: a forward
    exchange with a short left segment moves a block later, a backward one moves it earlier."""

    def __init__(self, model: _Model, sequence: Sequence[int], value: int) -> None:
        self.model = model
        self.forward, self.backward = _View(model), _View(model.reversed())
        self.set_path([model.n, *sequence, model.n + 1], value)

    @property
    def work(self) -> int:
        return self.forward.work + self.backward.work

    def set_path(self, path: list[int], value: int) -> None:
        """Make ``path`` (padded) the current sequence, whose time is ``value``."""
        self.path, self.value = path, value
        self.forward.set_path(path)
        self.backward.set_path(path[::-1])

    def exchange(self, h: int, i: int, j: int, delta: int) -> None:
        """Apply the forward exchange (h, i, j), whose change of the time is ``delta``."""
        path = self.path
        self.set_path(path[:h + 1] + path[i + 1:j + 1] + path[h + 1:i + 1] + path[j + 1:],
                      self.value + delta)

    def best_from(self, q: int) -> tuple[int, int, int, int]:
        """The best exchange (delta, h, i, j) whose first or last cut is the edge after
        position ``q``; delta 0 when none improves."""
        n = self.model.n
        best = (0, -1, -1, -1)
        if q <= n - 2:
            delta, i, j = self.forward.best_at(q, SEGMENT_LENGTH)
            best = (delta, q, i, j)
        if 2 <= q <= n:  # reversed positions t are n + 1 - t forward
            delta, i, j = self.backward.best_at(n - q, SEGMENT_LENGTH)
            if delta < best[0]:
                best = (delta, n - j, n - i, q)
        return best

    def improve_at(self, q: int) -> tuple[int, ...]:
        """Apply the best exchange cut at ``q``, if it improves; the cuts it made."""
        delta, h, i, j = self.best_from(q)
        if delta >= 0:
            return ()
        self.exchange(h, i, j, delta)
        return h, h + j - i, j

    def descend(self, rng: random.Random, work: int) -> None:
        """Best-move descent from every cut in a seeded order, until no move improves or
        ``work`` moves are evaluated."""
        cuts = list(range(self.model.n + 1))
        improved = True
        while improved and self.work < work:
            improved = False
            rng.shuffle(cuts)
            for q in cuts:
                improved |= bool(self.improve_at(q))
                if self.work >= work:
                    return

    def descend_near(self, cuts: Sequence[int], work: int) -> None:
        """Descent from the cuts next to ``cuts`` and those its moves make (the moves a
        perturbation most likely opened), until none improves or ``work`` is spent."""
        n = self.model.n
        stack = [c + d for c in cuts for d in (1, -1, 0) if 0 <= c + d <= n]
        while stack and self.work < work:
            stack.extend(c + d for c in self.improve_at(stack.pop()) for d in (1, -1, 0)
                         if 0 <= c + d <= n)

    def kick(self, rng: random.Random) -> range | None:
        """Reorder a random window of the sequence at random, as precedence allows (a change
        no single exchange undoes): the cuts it touched, or None if no try stayed wanted."""
        m, n, path = self.model, self.model.n, self.path
        width = min(KICK_LENGTH, n)
        for _ in range(20):
            start = rng.randrange(n - width + 1) + 1  # path[start:start + width]
            window = path[start:start + width]
            inside = sum(1 << a for a in window)
            order: list[int] = []
            done = ~inside  # everything outside the window is in place
            rest = list(window)
            while rest:
                ready = [a for a in rest if not m.prereq[a] & ~done]
                a = ready[rng.randrange(len(ready))]
                rest.remove(a)
                order.append(a)
                done |= 1 << a
            new = path[:start] + order + path[start + width:]
            if new != path and m.is_wanted(new[1:-1]):
                self.set_path(new, m.value(new[1:-1]))
                return range(start - 1, start + width)
        return None


def improve(problem: AssemblyProblem, sequence: Sequence[int], *, work: int = DEFAULT_WORK,
            seed: int = 0) -> tuple[list[int], int]:
    """A wanted sequence no worse than ``sequence`` (a wanted sequence of action indices) and
    its exact time in :class:`~hrc_asp.solver.dp.IntegerTimes` units, by iterated local search
    with ``work`` evaluated moves; the same arguments give the same answer."""
    model = _Model.of(problem)
    if not model.is_wanted(list(sequence)):
        raise ConfigurationError(f"{problem.name}: improve needs a wanted sequence of all "
                                 f"{model.n} tasks (action indices)")
    if work < 0:
        raise ConfigurationError(f"work must be >= 0, got {work}")
    return _improve(model, [int(a) for a in sequence], work, seed)


def construct_costs(costs: SequenceCosts, *, seed: int = 0,
                    steps: int = CONSTRUCT_STEPS) -> list[int]:
    """:func:`construct` on sequence costs given as arrays, within ``steps`` steps (no wanted
    sequence in them raises :class:`~hrc_asp.errors.SolverLimitError`)."""
    return _construct(_Model(costs), seed, f"sequence costs of {costs.n_tasks} tasks", steps)


def improve_costs(costs: SequenceCosts, sequence: Sequence[int], *, work: int = DEFAULT_WORK,
                  seed: int = 0) -> tuple[list[int], int]:
    """:func:`improve` on sequence costs given as arrays: a wanted sequence no worse than the
    wanted ``sequence`` and its cost; the same arguments give the same answer."""
    model = _Model(costs)
    if not model.is_wanted(list(sequence)):
        raise ConfigurationError(f"sequence costs of {model.n} tasks: improve needs a wanted "
                                 "sequence of all tasks")
    if work < 0:
        raise ConfigurationError(f"work must be >= 0, got {work}")
    return _improve(model, [int(a) for a in sequence], work, seed)


def cost_of(costs: SequenceCosts, sequence: Sequence[int]) -> int:
    """The cost of a sequence under sequence costs given as arrays."""
    return _Model(costs).value(sequence)


def _improve(model: _Model, start: list[int], work: int, seed: int) -> tuple[list[int], int]:
    """:func:`improve` on a compiled problem."""
    if model.n < 3:
        return start, model.value(start)
    rng = random.Random(seed)
    search = _Search(model, start, model.value(start))
    search.descend(rng, work)
    best_path, best_value = search.path, search.value
    current_path, current_value = best_path, best_value
    while search.work < work:
        cuts = search.kick(rng)
        if cuts is None:
            break
        search.descend_near(cuts, work)
        if search.value <= max(current_value, best_value + best_value * SLACK // 1000):
            current_path, current_value = search.path, search.value
            if current_value < best_value:
                best_path, best_value = current_path, current_value
        else:
            search.set_path(current_path, current_value)
    return best_path[1:-1], best_value


__all__ = ["DEFAULT_WORK", "SequenceCosts", "construct", "construct_costs", "cost_of", "improve",
           "improve_costs", "objective"]
