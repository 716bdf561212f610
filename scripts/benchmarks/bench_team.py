"""Steps per second of the human-robot environments, against CartPole-v1 in the same run.

What is measured, in one process (same method as ``bench_env.py``: pre-drawn uniforms, resets
inside the timed region, interleaved repeats, medians):

* ``TeamAssembly``: the plain-Python team dynamics, both agents acting at random among their
  valid actions (one step = one joint decision);
* ``hrc_assembly_v0`` Parallel: the PettingZoo environment with its observations and masks,
  fatigued human, both agents masked random;
* ``RobotAssist-v0``: the robot's Gymnasium view, masked random robot, the human played by the
  fatigued model (one step = one robot decision, the forced WAITs played through inside);
* ``CartPole-v1``: the reference.

A ratio of 0.2 means a fifth of CartPole-v1's steps per second. The goals (the ``goal``
column): ``RobotAssist-v0`` at least 0.5 and the Parallel environment at least 1.0 of
CartPole-v1's steps per second in the same run; ``TeamAssembly`` has none (it is what both
pay underneath). Compare the paired ratios, not the steps per second: the machine's load
moves both.

Usage::

    python scripts/benchmarks/bench_team.py [--steps N] [--repeats R]
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np
from bench_env import SEED, Case, bench_cartpole, measure, report

import hrc_asp
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.humans import make_human
from hrc_asp.mdp.team import AGENTS, TeamAssembly


def bench_team(draws: list[float]) -> float:
    problem = hrc_asp.load_problem("airplane")
    team = TeamAssembly(problem, make_human("fatigued", problem))
    team.reset(np.random.default_rng(SEED))
    gc.collect()
    start = time.perf_counter()
    for u in draws:
        actions = {}
        for agent in AGENTS:
            valid = team.action_mask(agent).nonzero()[0]
            actions[agent] = int(valid[int(u * len(valid))])
        _, finished = team.step(actions)
        if finished:
            team.reset()
    return len(draws) / (time.perf_counter() - start)


def bench_parallel(draws: list[float]) -> float:
    env = hrc_assembly_v0.parallel_env(invalid_action="raise")
    observations, _ = env.reset(seed=SEED)
    gc.collect()
    start = time.perf_counter()
    for u in draws:
        actions = {}
        for agent in env.agents:
            valid = observations[agent]["action_mask"].nonzero()[0]
            actions[agent] = int(valid[int(u * len(valid))])
        observations, *_ = env.step(actions)
        if not env.agents:
            observations, _ = env.reset()
    return len(draws) / (time.perf_counter() - start)


def bench_robot_assist(draws: list[float]) -> float:
    env = RobotAssistEnv(invalid_action="raise")
    _, info = env.reset(seed=SEED)
    gc.collect()
    start = time.perf_counter()
    for u in draws:
        valid = info["action_mask"].nonzero()[0]
        _, _, terminated, truncated, info = env.step(int(valid[int(u * len(valid))]))
        if terminated or truncated:
            _, info = env.reset()
    return len(draws) / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--steps", type=int, default=50_000,
                        help="env steps per measurement (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=5,
                        help="interleaved measurements per benchmark (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.repeats < 1:
        parser.error("--steps and --repeats must be >= 1")
    draws = np.random.default_rng(SEED).random(args.steps).tolist()
    cases = [
        Case("CartPole-v1 (reference)", bench_cartpole, None, []),
        Case("TeamAssembly (core)", bench_team, None, []),
        Case("hrc_assembly_v0 Parallel", bench_parallel, 1.0, []),
        Case("RobotAssist-v0", bench_robot_assist, 0.5, []),
    ]
    print(f"airplane, fatigued human; {args.steps} steps per measurement, {args.repeats} "
          "interleaved repeats, median reported; resets included")
    wall = measure(cases, draws, args.repeats)
    report(cases)
    print(f"\ntotal wall time {wall:.1f} s")


if __name__ == "__main__":
    main()
