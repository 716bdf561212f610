"""Planning time per episode of the model-based learner, beside one environment episode.

What is measured, in one process and one run, for each problem (the airplane and generated
problems of ``--tasks`` tasks with 3 preference rules): the learner trains for ``--episodes``
episodes, and the time of every episode's planning (drawing a model from the posterior and
planning on it, :meth:`_Learner.next_plan`) is recorded; the median over the episodes after
the first (which has nothing to plan) is reported. The environment's episode is timed on the
same environment with a masked random agent (reset included, median of ``--env-episodes``).
``ratio`` is planning time / environment episode time. The goals are at most 10 ms per episode
on the airplane and at most 200 ms on a 20-task problem; nothing is asserted, the script only
reports (and says whether the plans were exact or by beam search).

BLAS runs on one thread (set here unless the environment says otherwise): the matrices are
small (a 20-task time model has 192 weights), and threads only contend, above all on a machine
shared with other work, where multithreaded BLAS made the same planning ten times slower.

Usage::

    python scripts/benchmarks/bench_planning.py [--episodes N] [--tasks 20] [--seeds 0 1 2]
"""

from __future__ import annotations

import argparse
import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")  # before NumPy loads its BLAS

import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from hrc_asp import generate  # noqa: E402
from hrc_asp.envs.assembly_sequence import AssemblySequenceEnv  # noqa: E402
from hrc_asp.policies.model_based import ModelBased  # noqa: E402
from hrc_asp.policies.model_based import learner as learner_module  # noqa: E402


def planning_times(problem: Any, seed: int, episodes: int) -> tuple[list[float], bool]:
    """Seconds spent planning in each episode after the first, and whether a warning said
    that beam search replaced the exact DP."""
    times: list[float] = []
    original = learner_module._Belief.next_plan

    def timed(self: Any) -> list[int] | None:
        start = time.perf_counter()
        result = original(self)
        if self.time is not None:
            times.append(time.perf_counter() - start)
        return result

    learner_module._Belief.next_plan = timed  # type: ignore[method-assign]
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ModelBased(problem, seed).learn(episodes)
    finally:
        learner_module._Belief.next_plan = original  # type: ignore[method-assign]
    return times, any("beam search" in str(w.message) for w in caught)


def episode_time(problem: Any, episodes: int) -> float:
    """Median seconds of one environment episode with a masked random agent."""
    env = AssemblySequenceEnv(problem, invalid_action="raise")
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    times = []
    for _ in range(episodes):
        start = time.perf_counter()
        _, info = env.reset()
        while True:
            valid = np.flatnonzero(info["action_mask"])
            _, _, terminated, truncated, info = env.step(int(valid[rng.integers(valid.size)]))
            if terminated or truncated:
                break
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--episodes", type=int, default=60, help="training episodes per problem")
    parser.add_argument("--env-episodes", type=int, default=200,
                        help="random-agent episodes timed for the ratio")
    parser.add_argument("--tasks", type=int, default=20, help="size of the generated problems")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2],
                        help="generator seeds of the generated problems")
    args = parser.parse_args(argv)
    problems: list[tuple[str, Any, float]] = [("airplane", "airplane", 0.010)]
    problems += [(f"generate({args.tasks}, {s})", generate(args.tasks, s, n_preferences=3),
                  0.200) for s in args.seeds]
    print(f"{'problem':<18} {'plan ms/ep':>10} {'max ms':>8} {'env ms/ep':>10} {'ratio':>8} "
          f"{'search':>7} goal")
    for name, problem, goal in problems:
        times, beam = planning_times(problem, 0, args.episodes)
        plan_s = statistics.median(times)
        env_s = episode_time(problem, args.env_episodes)
        verdict = "met" if plan_s <= goal else "MISSED"
        print(f"{name:<18} {plan_s * 1e3:10.2f} {max(times) * 1e3:8.2f} {env_s * 1e3:10.3f} "
              f"{plan_s / env_s:8.1f} {'beam' if beam else 'exact':>7} <= {goal * 1e3:.0f} ms "
              f"{verdict}")


if __name__ == "__main__":
    main()
