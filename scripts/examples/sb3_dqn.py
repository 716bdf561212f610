"""Train Stable-Baselines3's DQN, without an action mask, on ``hrc_asp/AssemblySequence-v0``.

    python scripts/examples/sb3_dqn.py [--steps 20000] [--seed 0]

Plain DQN never sees the mask. The environment's default ``invalid_action="penalize"`` answers
an invalid action with a reward of -1 and an unchanged state, and cuts the episode off after
10 N steps, so the agent has to learn the precedence rules from that penalty. The greedy policy
is then played once: the line printed says how far it got, its time (eq. 17) and its sequence.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
from stable_baselines3 import DQN

import hrc_asp  # noqa: F401  (registers the environments)
from hrc_asp.mdp.verdict import info_verdict


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    env = gym.make("hrc_asp/AssemblySequence-v0", problem="airplane")
    # Learning starts after a quarter of a short budget; exploration decays over its first half.
    model = DQN("MlpPolicy", env, seed=args.seed, learning_starts=min(1_000, args.steps // 4),
                buffer_size=50_000, batch_size=64, train_freq=4, target_update_interval=500,
                exploration_fraction=0.5, verbose=0)
    model.learn(total_timesteps=args.steps)

    observation, info = env.reset(seed=args.seed)
    done = False
    while not done:
        action, _ = model.predict(observation, deterministic=True)
        observation, _, terminated, truncated, info = env.step(int(action))
        done = terminated or truncated
    n = env.unwrapped.problem.n_tasks
    print(f"DQN after {args.steps} steps: {info['tasks_done']}/{n} tasks, "
          f"{info['deterministic_time']:g} t.u., sequence {env.unwrapped.sequence()} "
          f"({info_verdict(info)})")


if __name__ == "__main__":
    main()
