"""Ablations of tabular Q-Learning on the airplane (deterministic): which setting closes the gap.

Run from the repository root with the installed library, one process:

    .venv/bin/python docs/qlearning/ablate.py --seeds 20 --episodes 10000 [NAME ...]

Each line: the final gap to the best wanted time (mean of the last 100 training episodes, and
the greedy policy's own sequence), mean +/- std over seeds, the greedy sequences that are
unwanted, and the unwanted assemblies over the whole run.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import gymnasium as gym
import numpy as np

import hrc_asp
from hrc_asp.envs import AssemblySequenceEnv
from hrc_asp.errors import ConfigurationError
from hrc_asp.mdp.reward import RewardNormalizer
from hrc_asp.policies import rollout
from hrc_asp.policies.baselines import state_key
from hrc_asp.policies.qlearning import QLearning
from hrc_asp.problem.parts import BeforeRule


class FixedNormalizer(RewardNormalizer):
    """Eq. 16 with minT/maxT fixed to the problem's true extremes (not learnable; ablation only)."""

    def __init__(self, low: float, high: float) -> None:
        super().__init__()
        self.low, self.high = low, high

    def score(self, time: float, unwanted: bool) -> float:
        return -1.0 if unwanted else (self.high - time) / (self.high - self.low)


class WantedOnlyNormalizer(RewardNormalizer):
    """Eq. 16 whose history (minT, maxT, window) holds only wanted assemblies' times."""

    def __call__(self, time: float, unwanted: bool) -> float:
        reward = self.score(time, unwanted)
        if not unwanted:
            self.record(time)
        return reward


class ElapsedTimeInState(gym.ObservationWrapper):
    """Appends the clock (in half time units) to the observation: (done set, tool, elapsed).

    With it the episodic eq. 16 reward is a function of the state and action: the time already
    spent is part of the state, not averaged over the paths that reach a done set.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        digits = [*env.observation_space.nvec, 1000]
        self.observation_space = gym.spaces.MultiDiscrete(digits)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        clock = self.env.unwrapped.mdp.deterministic_time
        return np.append(observation, round(2 * clock))


class DenseReward(gym.Wrapper):
    """Same return as eq. 16 with a fixed normalizer, paid per step: -dt / span each task, and
    high / span at the end of a wanted assembly (an unwanted one is paid -1 in all).

    Without preferences every step's reward then depends only on (state, action), so the
    target of eq. 5 no longer mixes the times of the different paths into a done set.
    """

    def __init__(self, env: gym.Env, low: float, high: float) -> None:
        super().__init__(env)
        self.low, self.high, self.paid = low, high, 0.0

    def reset(self, **kwargs: Any) -> Any:
        self.paid = 0.0
        return self.env.reset(**kwargs)

    def step(self, action: int) -> Any:
        before = self.env.unwrapped.mdp.deterministic_time
        observation, _, terminated, truncated, info = self.env.step(action)
        span = self.high - self.low
        reward = -(self.env.unwrapped.mdp.deterministic_time - before) / span
        if terminated:
            reward = -1.0 - self.paid if info["unwanted"] else reward + self.high / span
        self.paid += reward
        return observation, reward, terminated, truncated, info


def variants() -> dict[str, tuple[str, dict[str, Any], dict[str, Any]]]:
    """name -> (problem variant, hyperparameters over the study's, environment options)."""
    fixed = {"normalizer": "fixed"}
    return {
        "baseline": ("airplane", {}, {}),
        "before": ("before", {}, {}),
        "no-prefs": ("none", {}, {}),
        "history": ("airplane", {}, {"observe_history": True}),
        "fixed-norm": ("airplane", {}, fixed),
        "before-fixed-norm": ("before", {}, fixed),
        "wanted-only-norm": ("airplane", {}, {"normalizer": "wanted"}),
        "no-outlier-filter": ("airplane", {}, {"normalizer": "nofilter"}),
        "elapsed-state": ("airplane", {}, {"elapsed": True}),
        "before-elapsed-state": ("before", {}, {"elapsed": True}),
        "before-fixed-elapsed": ("before", {}, {**fixed, "elapsed": True}),
        "no-prefs-fixed-norm": ("none", {}, fixed),
        "no-prefs-dense": ("none", {}, {"dense": True}),
        "before-dense": ("before", {}, {"dense": True}),
        "dense": ("airplane", {}, {"dense": True}),
        "history-dense": ("airplane", {}, {"dense": True, "observe_history": True}),
        "history-eps-end-0": ("airplane", {"epsilon_end": 0.0}, {"observe_history": True}),
        "history-decay-0.9": ("airplane", {"epsilon_decay_fraction": 0.9},
                              {"observe_history": True}),
        "eps-end-0": ("airplane", {"epsilon_end": 0.0}, {}),
        "before-eps-end-0": ("before", {"epsilon_end": 0.0}, {}),
        "decay-0.2": ("airplane", {"epsilon_decay_fraction": 0.2}, {}),
        "decay-0.9": ("airplane", {"epsilon_decay_fraction": 0.9}, {}),
        "lr-0.1": ("airplane", {"learning_rate": 0.1}, {}),
        "lr-0.6": ("airplane", {"learning_rate": 0.6}, {}),
        "lr-1.0": ("airplane", {"learning_rate": 1.0}, {}),
        "gamma-0.99": ("airplane", {"gamma": 0.99}, {}),
        "initial-q-1": ("airplane", {"initial_q": 1.0}, {}),
        "initial-q--1": ("airplane", {"initial_q": -1.0}, {}),
        "defaults": ("airplane", {"learning_rate": 0.1, "epsilon_decay_fraction": 0.2}, {}),
    }


def problem_variant(which: str) -> hrc_asp.AssemblyProblem:
    problem = hrc_asp.load_problem("airplane")
    if which == "before":  # unwanted when task 5 is done before task 2 (Markov in the done bits)
        return problem.replace(preferences=(BeforeRule(5, 2),))
    if which == "none":
        return problem.replace(preferences=())
    return problem


def make_normalizer(kind: str | None, problem: hrc_asp.AssemblyProblem) -> RewardNormalizer | None:
    if kind is None:
        return None
    if kind == "fixed":
        solution = hrc_asp.solve(problem)
        return FixedNormalizer(solution.best_wanted_time, solution.max_time)
    if kind == "wanted":
        return WantedOnlyNormalizer()
    if kind == "nofilter":
        return RewardNormalizer(n_std=1e12)  # no outlier filter in practice
    raise ConfigurationError(f"unknown normalizer {kind!r}")


def run(name: str, seeds: int, episodes: int) -> dict[str, Any]:
    which, given, env_options = variants()[name]
    problem = problem_variant(which)
    best = hrc_asp.solve(problem).best_wanted_time
    history = bool(env_options.get("observe_history", False))
    final, greedy, greedy_unwanted, unwanted = [], [], 0, []
    for seed in range(seeds):
        def factory() -> gym.Env:
            env: gym.Env = AssemblySequenceEnv(
                problem, invalid_action="raise", observe_history=history,
                normalizer=make_normalizer(env_options.get("normalizer"), problem))
            if env_options.get("elapsed"):
                env = ElapsedTimeInState(env)
            if env_options.get("dense"):
                solution = hrc_asp.solve(problem)
                env = DenseReward(env, solution.best_wanted_time, solution.max_time)
            return env
        result = QLearning(factory, seed, **given).learn(episodes)
        last = result.records[-100:]
        final.append(100 * (np.mean([r.deterministic_time for r in last]) / best - 1))
        unwanted.append(sum(r.unwanted for r in result.records))
        info = rollout(result.policy, factory(), seed=seed)
        greedy.append(100 * (info["deterministic_time"] / best - 1))
        greedy_unwanted += bool(info["unwanted"])
    return {"name": name, "final": final, "greedy": greedy, "greedy_unwanted": greedy_unwanted,
            "unwanted": unwanted}


def aliasing(problem: hrc_asp.AssemblyProblem) -> None:
    """How many paper states (done set, tool) are reached with different clocks.

    Eq. 16 pays only at the end, for the whole time; a state reached after different times
    then has no single value, and the max of eq. 5 mixes the paths that reached it.
    """
    clocks: dict[tuple[int, int], set[float]] = {}

    def walk(prefix: list[int]) -> None:
        env = AssemblySequenceEnv(problem, invalid_action="raise")
        _, info = env.reset(seed=0)
        for action in prefix:
            _, _, _, _, info = env.step(action)
        mdp = env.unwrapped.mdp
        clocks.setdefault((mdp.done_mask, mdp.tool), set()).add(mdp.deterministic_time)
        if len(prefix) < problem.n_tasks:
            for action in np.flatnonzero(info["action_mask"]):
                walk([*prefix, int(action)])

    walk([])
    spread = {state: max(c) - min(c) for state, c in clocks.items()}
    aliased = sum(s > 0 for s in spread.values())
    print(f"{len(clocks)} states (done set, tool); {aliased} reached with more than one clock; "
          f"largest spread {max(spread.values()):.1f} t.u.; mean spread over those "
          f"{sum(spread.values()) / max(aliased, 1):.2f} t.u.")


def bias(seeds: int, episodes: int) -> None:
    """How far the learned Q-values on the greedy path lie from their values given that path.

    No preferences, fixed normalizer: the true value of an action after a prefix is the best
    eq. 16 reward over the completions of that prefix.
    """
    problem = problem_variant("none")
    solution = hrc_asp.solve(problem)
    n, span = problem.n_tasks, solution.max_time - solution.best_wanted_time

    def make() -> AssemblySequenceEnv:
        return AssemblySequenceEnv(problem, invalid_action="raise", normalizer=FixedNormalizer(
            solution.best_wanted_time, solution.max_time))

    def best_from(prefix: list[int]) -> float:
        env = make()
        _, info = env.reset(seed=0)
        reward = 0.0
        for action in prefix:
            _, reward, _, _, info = env.step(action)
        if len(prefix) == n:
            return reward
        return max(best_from([*prefix, int(a)]) for a in np.flatnonzero(info["action_mask"]))

    chosen, others, wrong = [], [], 0
    for seed in range(seeds):
        table = QLearning(make, seed).learn(episodes).policy.table
        env = make()
        observation, info = env.reset(seed=0)
        prefix: list[int] = []
        while len(prefix) < n:
            q = table.get(state_key(observation, n), np.zeros(n))
            valid = np.flatnonzero(info["action_mask"])
            greedy = int(valid[np.argmax(q[valid])])
            true = {int(a): best_from([*prefix, int(a)]) for a in valid}
            chosen.append(q[greedy] - true[greedy])
            others += [q[a] - true[a] for a in true if a != greedy]
            wrong += true[greedy] < max(true.values()) - 1e-9
            observation, _, _, _, info = env.step(greedy)
            prefix.append(greedy)
    print(f"greedy actions: Q - value given the path {np.mean(chosen) * span:+.2f} t.u. "
          f"(n = {len(chosen)}); other actions {np.mean(others) * span:+.2f} t.u. "
          f"(median {np.median(others) * span:+.2f}, n = {len(others)}); "
          f"{wrong} greedy choices not optimal")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", default=list(variants()))
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=10_000)
    parser.add_argument("--aliasing", action="store_true",
                        help="count the states reached with different clocks, then stop")
    parser.add_argument("--bias", action="store_true",
                        help="compare learned Q-values with their true values, then stop")
    args = parser.parse_args()
    if args.bias:
        bias(args.seeds, args.episodes)
        return
    if args.aliasing:
        aliasing(problem_variant("none"))
        return
    print("| ablation | seeds | last-100 gap % | greedy gap % | greedy unwanted | unwanted |")
    print("|---|---|---|---|---|---|")
    for name in args.names:
        start = time.perf_counter()
        r = run(name, args.seeds, args.episodes)
        f, g, u = np.array(r["final"]), np.array(r["greedy"]), np.array(r["unwanted"])
        print(f"| {name} | {args.seeds} | {f.mean():.2f} ± {f.std():.2f} | "
              f"{g.mean():.2f} ± {g.std():.2f} | {r['greedy_unwanted']}/{args.seeds} | "
              f"{u.mean():.0f} ± {u.std():.0f} |  <!-- {time.perf_counter() - start:.0f} s -->",
              flush=True)


if __name__ == "__main__":
    main()
