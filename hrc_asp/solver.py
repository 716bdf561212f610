"""Exact solver: dynamic programming over (done-set, tool) states.

A task's time (eq. 18) depends only on which tasks are done and which tool is held, so the
best, worst, total and count of all sequences reaching a state are enough to extend them:
the DP visits each precedence-feasible done-set once per tool instead of enumerating the
sequences. For the optimum among *wanted* sequences the state also remembers the last task
when a preference rule is about adjacency; "before" and "position" rules are decided by the
done-set and its size. The layers (done-sets of equal size) are processed as NumPy arrays.

Full enumeration (:func:`enumerate_sequences`) is only for small problems, e.g. to plot the
distribution of all sequences' times.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from hrc_asp.problem import AssemblyProblem, PreferenceConstraints

MAX_SOLVER_TASKS = 60
MAX_LAYER_STATES = 20_000_000


def _tolerance(time: float | np.ndarray) -> float | np.ndarray:
    """How far apart two sums of task times may be and still count as equal (rounding)."""
    return 1e-9 * np.maximum(1.0, np.abs(time))


class SolverLimitError(ValueError):
    """The problem is too large for the exact solver."""


@dataclass(frozen=True)
class Solution:
    """What the exact solver knows about a problem (deterministic times, task ids)."""

    problem: str
    tasks: int
    sequences: int
    min_time: float
    max_time: float
    mean_time: float
    optimal_time: float
    optimal_count: int
    optimal_sequences: tuple[tuple[int, ...], ...]
    wanted_sequences: int
    best_wanted_time: float | None
    best_wanted_sequence: tuple[int, ...] | None

    @property
    def unwanted_fraction(self) -> float:
        return 1.0 - self.wanted_sequences / self.sequences

    def stats_dict(self) -> dict[str, object]:
        """The JSON document of ``hrc-asp stats --json``."""
        return {
            "problem": self.problem,
            "tasks": self.tasks,
            "sequences": self.sequences,
            "time": {"min": self.min_time, "max": self.max_time, "mean": self.mean_time},
            "optimal": {"time": self.optimal_time, "count": self.optimal_count,
                        "sequences": [list(s) for s in self.optimal_sequences]},
            "unwanted_fraction": self.unwanted_fraction,
            "best_wanted": {"time": self.best_wanted_time,
                            "sequence": None if self.best_wanted_sequence is None
                            else list(self.best_wanted_sequence)},
        }

    def solve_dict(self) -> dict[str, object]:
        """The JSON document of ``hrc-asp solve --json``: the best wanted sequence."""
        sequence = None if self.best_wanted_sequence is None else list(self.best_wanted_sequence)
        return {"time": self.best_wanted_time, "sequence": sequence}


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
    prereq = [p | need for p, need in zip(problem.prerequisite_masks, rules.must_be_done,
                                          strict=True)]
    full = problem.full_mask

    # Shortcut 1: the precedences of wanted sequences must be acyclic (Kahn's algorithm).
    order: list[int] = []
    done, progress = 0, True
    while progress:
        progress = False
        for i in range(n):
            if not done >> i & 1 and not prereq[i] & ~done:
                done |= 1 << i
                order.append(i)
                progress = True
    if done != full:
        return False

    # Shortcut 2: the positions a task can take follow from its ancestors and descendants.
    ancestors = [0] * n
    for i in order:  # topological: ancestors' closures are known first
        closure = rest = prereq[i]
        while rest:
            low = rest & -rest
            closure |= ancestors[low.bit_length() - 1]
            rest ^= low
        ancestors[i] = closure
    for i in range(n):
        if rules.forbidden_positions[i]:
            n_descendants = sum(1 for j in range(n) if ancestors[j] >> i & 1)
            earliest, latest = ancestors[i].bit_count(), n - 1 - n_descendants
            if all(p in rules.forbidden_positions[i] for p in range(earliest, latest + 1)):
                return False

    def options(done: int, last: int) -> list[int]:
        position = done.bit_count()
        return [i for i in range(n)
                if not done >> i & 1 and not prereq[i] & ~done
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


@dataclass
class _Layer:
    """States with the same number of done tasks, sorted by key = done * width + memory."""

    keys: np.ndarray
    best: np.ndarray
    worst: np.ndarray
    count: np.ndarray
    total: np.ndarray
    best_count: np.ndarray


class _DynamicProgram:
    """The forward DP, over (done, tool) or, for adjacency rules, (done, last task)."""

    def __init__(self, problem: AssemblyProblem, rules: PreferenceConstraints | None,
                 ) -> None:
        n = problem.n_tasks
        if n > MAX_SOLVER_TASKS:
            raise SolverLimitError(f"the exact solver handles at most {MAX_SOLVER_TASKS} tasks, "
                                   f"got {n}")
        self.problem = problem
        self.rules = rules
        self.track_last = rules is not None and rules.track_last
        self.tools = np.array(problem.tools, dtype=np.int64)
        # Memory value m: the held tool (0 = none), or 1 + the last task's index (0 = none).
        self.width = n + 1 if self.track_last else problem.n_tools + 1
        self.tool_of_memory = (np.concatenate(([0], self.tools)) if self.track_last
                               else np.arange(self.width, dtype=np.int64))
        matrix = problem.correction_matrix
        self.column_terms = [[(k, float(matrix[k, i])) for k in np.flatnonzero(matrix[:, i])]
                             for i in range(n)]
        # Counts can pass 2**63 only for > 20 unconstrained tasks; Python ints never overflow.
        self.count_dtype = np.int64 if n <= 20 else object

    def step_times(self, i: int, done: np.ndarray, memory: np.ndarray) -> np.ndarray:
        """Eq. 18 for task ``i`` over arrays of states."""
        p = self.problem
        t = np.full(done.shape, p.base_times[i], dtype=np.float64)
        for k, delta in self.column_terms[i]:
            t += delta * ((done >> k) & 1)
        held = self.tool_of_memory[memory]
        change = held != p.tools[i]
        if not p.first_pickup_is_change:
            change &= held != 0
        return t + change * p.tool_change_time

    def allowed(self, i: int, done: np.ndarray, memory: np.ndarray, position: int) -> np.ndarray:
        """Which states may do task ``i`` next (precedence, and the rules for wanted ones)."""
        prereq = self.problem.prerequisite_masks[i]
        ok = ((done >> i) & 1 == 0) & (done & prereq == prereq)
        if self.rules is not None:
            need = self.rules.must_be_done[i]
            if position in self.rules.forbidden_positions[i]:
                ok &= False
            if need:
                ok &= done & need == need
            for j in self.rules.forbidden_after[i]:
                ok &= memory != j + 1
        return ok

    def next_memory(self, i: int) -> int:
        return i + 1 if self.track_last else int(self.tools[i])

    def run(self) -> list[_Layer]:
        one = np.ones(1, dtype=self.count_dtype)
        layers = [_Layer(np.zeros(1, np.int64), np.zeros(1), np.zeros(1), one, np.zeros(1),
                         one.copy())]
        for position in range(self.problem.n_tasks):
            layer = layers[-1]
            done, memory = np.divmod(layer.keys, self.width)
            parts = []
            for i in range(self.problem.n_tasks):
                ok = np.flatnonzero(self.allowed(i, done, memory, position))
                if ok.size == 0:
                    continue
                t = self.step_times(i, done[ok], memory[ok])
                keys = (done[ok] | (1 << i)) * self.width + self.next_memory(i)
                parts.append((keys, layer.best[ok] + t, layer.worst[ok] + t, layer.count[ok],
                              layer.total[ok] + layer.count[ok] * t, layer.best_count[ok]))
            if not parts:
                return layers  # no (wanted) sequence reaches a full assembly
            layers.append(self._merge(parts))
        return layers

    @staticmethod
    def _merge(parts: list[tuple[np.ndarray, ...]]) -> _Layer:
        columns = zip(*parts, strict=True)
        keys, best, worst, count, total, best_count = (np.concatenate(c) for c in columns)
        if keys.size > MAX_LAYER_STATES:
            raise SolverLimitError(f"a DP layer has {keys.size} states; the exact solver stops at "
                                   f"{MAX_LAYER_STATES}")
        order = np.argsort(keys, kind="stable")
        keys, best, worst, count, total, best_count = (
            a[order] for a in (keys, best, worst, count, total, best_count))
        starts = np.flatnonzero(np.concatenate(([True], keys[1:] != keys[:-1])))
        group_best = np.minimum.reduceat(best, starts)
        group_of = np.repeat(np.arange(starts.size), np.diff(np.append(starts, keys.size)))
        target = group_best[group_of]
        is_best = best <= target + _tolerance(target)
        return _Layer(
            keys=keys[starts],
            best=group_best,
            worst=np.maximum.reduceat(worst, starts),
            count=np.add.reduceat(count, starts),
            total=np.add.reduceat(total, starts),
            best_count=np.add.reduceat(np.where(is_best, best_count, 0).astype(count.dtype),
                                       starts),
        )

    def backtrack(self, layers: list[_Layer], limit: int) -> list[tuple[int, ...]]:
        """Up to ``limit`` optimal sequences (action indices), in lexicographic order of ids."""
        n = self.problem.n_tasks
        final = layers[n]
        target = float(final.best.min())
        found: list[tuple[int, ...]] = []
        tol = float(_tolerance(target))

        def walk(position: int, key: int, value: float, suffix: tuple[int, ...]) -> None:
            if len(found) >= limit:
                return
            if position == 0:
                found.append(suffix)
                return
            done, memory = divmod(key, self.width)
            prev = layers[position - 1]
            candidates = []
            for i in range(n):
                if not done >> i & 1 or (memory != self.next_memory(i)):
                    continue
                prev_done = done ^ (1 << i)
                lo, hi = np.searchsorted(prev.keys, [prev_done * self.width,
                                                     (prev_done + 1) * self.width])
                if lo == hi:
                    continue
                prev_keys = prev.keys[lo:hi]
                prev_done_arr, prev_memory = np.divmod(prev_keys, self.width)
                ok = self.allowed(i, prev_done_arr, prev_memory, position - 1)
                t = self.step_times(i, prev_done_arr, prev_memory)
                hit = ok & (np.abs(prev.best[lo:hi] + t - value) <= tol)
                for j in np.flatnonzero(hit):
                    candidates.append((self.problem.tasks[i].id, i, int(prev_keys[j]),
                                       float(prev.best[lo + j])))
            # The sequences are built from the end; sort so the output order is reproducible.
            for _, i, prev_key, prev_value in sorted(candidates):
                walk(position - 1, prev_key, prev_value, (i, *suffix))

        for j in np.flatnonzero(final.best <= target + tol):
            walk(n, int(final.keys[j]), float(final.best[j]), ())
        ids = sorted(tuple(self.problem.ids_of(s)) for s in found)
        return ids[:limit]


def solve(problem: AssemblyProblem | str, *, max_sequences: int = 100) -> Solution:
    """Exact statistics, optimum and best wanted sequence of a problem (deterministic times).

    ``max_sequences`` caps how many optimal sequences are listed; ``optimal_count`` is exact.
    """
    from hrc_asp.problem_io import load_problem

    problem = load_problem(problem)
    n = problem.n_tasks
    everything = _DynamicProgram(problem, None)
    layers = everything.run()
    final = layers[n]
    best_index = int(np.argmin(final.best))
    total_count = int(final.count.sum())
    optimal_time = float(final.best[best_index])
    optimal = everything.backtrack(layers, max_sequences)

    if problem.preferences:
        wanted = _DynamicProgram(problem, problem.constraints)
        wanted_layers = wanted.run()
        if len(wanted_layers) == n + 1:
            wanted_final = wanted_layers[n]
            wanted_count = int(wanted_final.count.sum())
            best_wanted_time: float | None = float(wanted_final.best.min())
            best_wanted: tuple[int, ...] | None = wanted.backtrack(wanted_layers, 1)[0]
        else:
            wanted_count, best_wanted_time, best_wanted = 0, None, None
    else:
        wanted_count, best_wanted_time, best_wanted = total_count, optimal_time, optimal[0]

    return Solution(
        problem=problem.name,
        tasks=n,
        sequences=total_count,
        min_time=optimal_time,
        max_time=float(final.worst.max()),
        mean_time=float(sum(final.total) / total_count),
        optimal_time=optimal_time,
        optimal_count=int(sum(final.best_count[final.best <= optimal_time
                                               + _tolerance(optimal_time)])),
        optimal_sequences=tuple(optimal),
        wanted_sequences=wanted_count,
        best_wanted_time=best_wanted_time,
        best_wanted_sequence=best_wanted,
    )


def enumerate_sequences(
    problem: AssemblyProblem, *, limit: int = 1_000_000
) -> Iterator[tuple[tuple[int, ...], float, bool]]:
    """Every feasible sequence as (task ids, deterministic time, unwanted), depth first.

    Meant for small problems (the distribution plot); raises :class:`SolverLimitError` after
    ``limit`` sequences rather than running for hours.
    """
    prereq = problem.prerequisite_masks
    full = problem.full_mask
    emitted = 0

    def extend(done: int, tool: int, time: float, seq: list[int]):
        nonlocal emitted
        if done == full:
            emitted += 1
            if emitted > limit:
                raise SolverLimitError(f"more than {limit} sequences; use solve() instead")
            ids = tuple(problem.ids_of(seq))
            yield ids, time, problem.is_unwanted(ids)
            return
        for i in range(problem.n_tasks):
            if done >> i & 1 or prereq[i] & ~done:
                continue
            seq.append(i)
            yield from extend(done | 1 << i, problem.tools[i],
                              time + problem.task_time(i, done, tool), seq)
            seq.pop()

    yield from extend(0, 0, 0.0, [])
