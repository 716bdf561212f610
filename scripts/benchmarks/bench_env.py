"""Steps per second of the assembly MDP, its Gymnasium environment and CartPole-v1.

What is measured, all in one process and one run:

* ``AssemblyMDP``: the plain-Python core (:class:`hrc_asp.AssemblyMDP`), deterministic and
  stochastic, driven by a masked random agent: each step picks a uniformly random action among
  ``mdp.valid_actions()``;
* ``AssemblySequence-v0``: ``gymnasium.make("hrc_asp/AssemblySequence-v0")`` (so with
  Gymnasium's default wrappers), deterministic and stochastic, with a masked random agent that
  picks uniformly among the set entries of ``info["action_mask"]``;
* ``CartPole-v1``: the reference, ``gymnasium.make("CartPole-v1")`` with uniformly random
  actions.

Every loop draws its randomness the same way: one pre-drawn list of uniforms in [0, 1) (made
with NumPy before any timing starts, the same list for every benchmark), turned into an action
with ``int(u * n)``. Every loop resets when an episode ends (terminated or truncated), and the
reset is inside the timed region, so "steps/s" is ``step() calls / wall time including
resets``. Environments are built outside the timed region. Each measurement is repeated
``--repeats`` times, interleaved (the benchmarks take turns, in a rotating order) after one
untimed warm-up pass each, and the median is reported together with the min..max spread.

How to read the ratio: ``ratio = median steps/s / median steps/s of CartPole-v1`` measured in
the same run, so it cancels most of the machine's speed; 2.0 means twice as many steps per
second as CartPole-v1. The "paired" range is the spread of the per-repeat ratios (each repeat's
measurements ran back to back), a hint of how noisy the machine was. The goals checked in the
last column are ratio >= 1.0 for the Gymnasium environment and >= 3.0 for the core MDP; nothing
is asserted, the script only reports.

Usage::

    python scripts/benchmarks/bench_env.py [--steps N] [--repeats R] [--problem NAME_OR_PATH]
"""

from __future__ import annotations

import argparse
import gc
import platform
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

import hrc_asp

SEED = 12345


def bench_cartpole(draws: list[float]) -> float:
    """Steps/s of ``CartPole-v1`` with uniformly random actions."""
    env = gym.make("CartPole-v1")
    env.reset(seed=SEED)
    n_actions = int(env.action_space.n)
    step, reset = env.step, env.reset
    gc.collect()
    start = time.perf_counter()
    for u in draws:
        _, _, terminated, truncated, _ = step(int(u * n_actions))
        if terminated or truncated:
            reset()
    elapsed = time.perf_counter() - start
    env.close()
    return len(draws) / elapsed


def bench_env(draws: list[float], problem: str, stochastic: bool) -> float:
    """Steps/s of ``hrc_asp/AssemblySequence-v0`` with masked random actions."""
    env = gym.make("hrc_asp/AssemblySequence-v0", problem=problem, stochastic=stochastic)
    _, info = env.reset(seed=SEED)
    step, reset = env.step, env.reset
    gc.collect()
    start = time.perf_counter()
    for u in draws:
        valid = info["action_mask"].nonzero()[0]
        _, _, terminated, truncated, info = step(valid[int(u * len(valid))])
        if terminated or truncated:
            _, info = reset()
    elapsed = time.perf_counter() - start
    env.close()
    return len(draws) / elapsed


def bench_mdp(draws: list[float], problem: str, stochastic: bool) -> float:
    """Steps/s of the plain-Python ``AssemblyMDP`` with masked random actions."""
    mdp = hrc_asp.AssemblyMDP(problem, stochastic=stochastic)
    mdp.reset(rng=np.random.default_rng(SEED))
    step, reset, valid_actions = mdp.step, mdp.reset, mdp.valid_actions
    gc.collect()
    start = time.perf_counter()
    for u in draws:
        valid = valid_actions()
        _, finished = step(valid[int(u * len(valid))])
        if finished:
            reset()
    elapsed = time.perf_counter() - start
    return len(draws) / elapsed


@dataclass
class Case:
    name: str
    run: Callable[[list[float]], float]
    goal: float | None  # minimum ratio to CartPole-v1, None for the reference itself
    rates: list[float]


REFERENCE = "CartPole-v1 (reference)"


def make_cases(problem: str) -> list[Case]:
    return [
        Case(REFERENCE, bench_cartpole, None, []),
        Case("AssemblyMDP deterministic", lambda d: bench_mdp(d, problem, False), 3.0, []),
        Case("AssemblyMDP stochastic", lambda d: bench_mdp(d, problem, True), 3.0, []),
        Case("AssemblySequence-v0 deterministic", lambda d: bench_env(d, problem, False), 1.0,
             []),
        Case("AssemblySequence-v0 stochastic", lambda d: bench_env(d, problem, True), 1.0, []),
    ]


def measure(cases: list[Case], draws: list[float], repeats: int) -> float:
    """Warm every case up, then run ``repeats`` interleaved rounds; return the wall time."""
    wall = time.perf_counter()
    warm = draws[: min(len(draws), 5_000)]
    for case in cases:
        case.run(warm)
    for r in range(repeats):
        shift = r % len(cases)
        for case in cases[shift:] + cases[:shift]:
            case.rates.append(case.run(draws))
    return time.perf_counter() - wall


def report(cases: list[Case]) -> None:
    """Print medians and ratios to the first case (the reference)."""
    reference = cases[0]
    ref_median = statistics.median(reference.rates)
    header = (f"{'benchmark':<34} {'median steps/s':>14} {'min..max steps/s':>22} "
              f"{'ratio':>6} {'paired ratios':>13}  goal")
    print()
    print(header)
    print("-" * len(header))
    for case in cases:
        median = statistics.median(case.rates)
        ratio = median / ref_median
        paired = [a / b for a, b in zip(case.rates, reference.rates, strict=True)]
        spread = f"{min(case.rates):,.0f}..{max(case.rates):,.0f}"
        if case.goal is None:
            goal = "-"
        else:
            goal = f">= {case.goal:.1f} {'met' if ratio >= case.goal else 'MISSED'}"
        print(f"{case.name:<34} {median:>14,.0f} {spread:>22} {ratio:>6.2f} "
              f"{f'{min(paired):.2f}..{max(paired):.2f}':>13}  {goal}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--steps", type=int, default=250_000,
                        help="env steps per measurement (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=9,
                        help="interleaved measurements per benchmark; the median is reported "
                             "(default: %(default)s)")
    parser.add_argument("--problem", default="airplane",
                        help="built-in problem name or TOML path (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.repeats < 1:
        parser.error("--steps and --repeats must be >= 1")

    problem = hrc_asp.load_problem(args.problem)
    print(f"python {platform.python_version()} ({platform.python_implementation()}), "
          f"numpy {np.__version__}, gymnasium {gym.__version__}, hrc_asp {hrc_asp.__version__}")
    print(f"platform {platform.platform()}, {platform.machine()}")
    print(f"problem {problem.name} ({problem.n_tasks} tasks); {args.steps} steps per measurement, "
          f"{args.repeats} interleaved repeats, median reported; resets included")
    sys.stdout.flush()

    draws = np.random.default_rng(SEED).random(args.steps).tolist()
    cases = make_cases(args.problem)
    wall = measure(cases, draws, args.repeats)
    report(cases)
    print(f"\ntotal wall time {wall:.1f} s")


if __name__ == "__main__":
    main()
