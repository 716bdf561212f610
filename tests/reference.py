"""Independent reference implementations for the tests: eq. 18 and brute force.

Written from the problem's tasks, corrections and rules directly (not from the cached
matrices and bit masks the library uses), so that a shared mistake is unlikely.
"""

from __future__ import annotations

import itertools
import statistics

import numpy as np

from hrc_asp import AssemblyProblem
from hrc_asp.envs import AssemblySequenceEnv


def task_time(problem: AssemblyProblem, task_id: int, done_ids: set[int], tool: int) -> float:
    """Eq. 18 for one task: base + corrections of done tasks + tool change."""
    task = next(t for t in problem.tasks if t.id == task_id)
    t = float(task.base_time)
    t += sum(c.delta for c in problem.corrections if c.task == task_id and c.done in done_ids)
    if tool != task.tool and (tool != 0 or problem.first_pickup_is_change):
        t += problem.tool_change_time
    return t


def sequence_time(problem: AssemblyProblem, ids: list[int] | tuple[int, ...]) -> float:
    """Eq. 17 (deterministic) for a sequence of task ids."""
    done: set[int] = set()
    tool = 0
    total = 0.0
    for tid in ids:
        total += task_time(problem, tid, done, tool)
        done.add(tid)
        tool = next(t.tool for t in problem.tasks if t.id == tid)
    return total


def respects_precedence(problem: AssemblyProblem, ids: tuple[int, ...]) -> bool:
    position = {tid: n for n, tid in enumerate(ids)}
    return all(position[p] < position[t.id] for t in problem.tasks for p in t.after)


def brute_force(problem: AssemblyProblem) -> dict[str, object]:
    """Every feasible permutation: count, min, max, mean, optimal set, wanted count and best."""
    feasible = [ids for ids in itertools.permutations(t.id for t in problem.tasks)
                if respects_precedence(problem, ids)]
    times = {ids: sequence_time(problem, ids) for ids in feasible}
    best = min(times.values())
    wanted = [ids for ids in feasible if not problem.is_unwanted(ids)]
    return {
        "count": len(feasible),
        "min": best,
        "max": max(times.values()),
        "mean": statistics.fmean(times.values()),
        "optimal": sorted(ids for ids, t in times.items() if abs(t - best) < 1e-9),
        "wanted": len(wanted),
        "best_wanted": min((times[ids] for ids in wanted), default=None),
        "times": times,
    }


def reachable_observations(n_episodes: int) -> tuple[AssemblySequenceEnv, np.ndarray, np.ndarray]:
    """The airplane environment, and the observations and masks of ``n_episodes`` episodes of
    uniformly random valid actions (seeded, so the same every run)."""
    env = AssemblySequenceEnv("airplane", invalid_action="raise")
    rng = np.random.default_rng(0)
    observations, masks = [], []
    for _ in range(n_episodes):
        obs, info = env.reset(seed=int(rng.integers(1 << 30)))
        while True:
            observations.append(obs)
            masks.append(info["action_mask"])
            obs, _, terminated, _, info = env.step(int(rng.choice(np.flatnonzero(
                info["action_mask"]))))
            if terminated:
                break
    return env, np.array(observations), np.array(masks)
