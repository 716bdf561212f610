"""Steps per second of the masked assembly environment as problems grow, against CartPole-v1.

What is measured, in one process (same method as ``bench_env.py``: pre-drawn uniforms, resets
inside the timed region, interleaved repeats after one warm-up pass each, medians):

* ``AssemblySequenceEnv`` (deterministic, built directly, as a training script hands it to
  sb3-contrib's ``MaskablePPO``), driven the way MaskablePPO drives it: each step asks
  ``action_masks()``, picks uniformly among the valid actions
  and calls ``step``; ``reset`` when an episode ends. Problems: the airplane (8 tasks) and
  product-like problems of 24, 48 and 100 tasks
  (:func:`hrc_asp.problem.product.generate_product` with seed 0, default options);
* ``CartPole-v1``: ``gymnasium.make("CartPole-v1")`` with uniformly random actions.

**ratio** = median steps/s / CartPole-v1's median steps/s from the same run. Goals: >= 2.0 at
8 tasks, >= 1.0 at 48 tasks; nothing is asserted, the script only reports. ``--profile`` also
runs cProfile on the step loop at 8 and 48 tasks and prints the top functions.

Usage::

    python scripts/benchmarks/bench_env_scale.py [--steps N] [--repeats R] [--sizes 8 24 48 100]
        [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import platform
import pstats
import sys
import time

import gymnasium as gym
import numpy as np
from bench_env import SEED, Case, bench_cartpole, measure, report

import hrc_asp
from hrc_asp.envs.assembly_sequence import AssemblySequenceEnv
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.product import generate_product

GOALS = {8: 2.0, 48: 1.0}


def problem_of(n_tasks: int) -> AssemblyProblem:
    """The airplane for 8 tasks, else the seed-0 product-like problem of ``n_tasks``."""
    if n_tasks == 8:
        return hrc_asp.load_problem("airplane")
    return generate_product(n_tasks, 0)


def run_masked(env: AssemblySequenceEnv, draws: list[float]) -> None:
    """The masked random agent's loop: ``action_masks``, a valid action, ``step``."""
    step, reset, masks = env.step, env.reset, env.action_masks
    for u in draws:
        valid = masks().nonzero()[0]
        _, _, terminated, truncated, _ = step(int(valid[int(u * len(valid))]))
        if terminated or truncated:
            reset()


def bench_masked(draws: list[float], problem: AssemblyProblem) -> float:
    """Steps/s of ``AssemblySequenceEnv`` with masked random actions."""
    env = AssemblySequenceEnv(problem)
    env.reset(seed=SEED)
    gc.collect()
    start = time.perf_counter()
    run_masked(env, draws)
    return len(draws) / (time.perf_counter() - start)


def profile(problem: AssemblyProblem, steps: int, top: int = 15) -> None:
    """cProfile of the masked loop on ``problem``: the ``top`` functions by own time."""
    env = AssemblySequenceEnv(problem)
    env.reset(seed=SEED)
    draws = np.random.default_rng(SEED).random(steps).tolist()
    profiler = cProfile.Profile()
    profiler.runcall(run_masked, env, draws)
    print(f"\ncProfile: {problem.name} ({problem.n_tasks} tasks), {steps} steps")
    pstats.Stats(profiler, stream=sys.stdout).sort_stats("tottime").print_stats(top)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--steps", type=int, default=100_000,
                        help="env steps per measurement (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=5,
                        help="interleaved measurements per benchmark; the median is reported "
                             "(default: %(default)s)")
    parser.add_argument("--sizes", type=int, nargs="+", default=[8, 24, 48, 100],
                        help="task counts (8 is the airplane; default: %(default)s)")
    parser.add_argument("--profile", action="store_true",
                        help="also profile the step loop at 8 and 48 tasks")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.repeats < 1 or min(args.sizes) < 2:
        parser.error("--steps and --repeats must be >= 1, --sizes >= 2")

    print(f"python {platform.python_version()} ({platform.python_implementation()}), "
          f"numpy {np.__version__}, gymnasium {gym.__version__}, hrc_asp {hrc_asp.__version__}")
    print(f"platform {platform.platform()}, {platform.machine()}")
    print(f"{args.steps} steps per measurement, {args.repeats} interleaved repeats, median "
          "reported; resets included")
    sys.stdout.flush()

    draws = np.random.default_rng(SEED).random(args.steps).tolist()
    cases = [Case("CartPole-v1 (reference)", bench_cartpole, None, [])]
    for n in args.sizes:
        problem = problem_of(n)
        cases.append(Case(f"masked env, {problem.name} ({n})",
                          lambda d, p=problem: bench_masked(d, p), GOALS.get(n), []))
    wall = measure(cases, draws, args.repeats)
    report(cases)
    print(f"\ntotal wall time {wall:.1f} s")
    if args.profile:
        for n in (8, 48):
            profile(problem_of(n), min(args.steps, 50_000))


if __name__ == "__main__":
    main()
