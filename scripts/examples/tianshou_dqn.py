"""Train Tianshou's masked DQN on ``hrc_asp/AssemblySequence-v0``.

    python scripts/examples/tianshou_dqn.py [--steps 20000] [--seed 0]

``observation_format="tianshou"`` gives ``Dict(obs=..., mask=...)`` observations, the keys that
Tianshou's Q-learning policies read to mask their greedy and random actions, and fixed-shape
infos, which its replay buffer stores. Everything else is Tianshou's own: its vector envs, its
Collector and its off-policy trainer (double DQN, 3-step returns, a target network).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import torch
from tianshou.algorithm import DQN
from tianshou.algorithm.modelfree.dqn import DiscreteQLearningPolicy
from tianshou.algorithm.optim import AdamOptimizerFactory
from tianshou.data import Batch, Collector, VectorReplayBuffer
from tianshou.env import DummyVectorEnv
from tianshou.trainer import OffPolicyTrainerParams
from tianshou.utils.net.common import Net

import hrc_asp  # noqa: F401  (registers the environments)
from hrc_asp.mdp.verdict import info_verdict


def make_env() -> gym.Env:
    return gym.make("hrc_asp/AssemblySequence-v0", problem="airplane", invalid_action="raise",
                    observation_format="tianshou")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    train_envs = DummyVectorEnv([make_env for _ in range(4)])
    test_envs = DummyVectorEnv([make_env for _ in range(2)])
    train_envs.seed(args.seed)
    test_envs.seed(args.seed + 1)
    env = make_env()

    net = Net(state_shape=env.observation_space["obs"].shape, action_shape=env.action_space.n,
              hidden_sizes=[128, 128])
    policy = DiscreteQLearningPolicy(model=net, action_space=env.action_space,
                                     eps_training=0.2, eps_inference=0.0)
    algorithm = DQN(policy=policy, optim=AdamOptimizerFactory(lr=1e-3), gamma=0.99,
                    n_step_return_horizon=3, target_update_freq=100)
    buffer = VectorReplayBuffer(20_000, len(train_envs))
    algorithm.run_training(OffPolicyTrainerParams(
        training_collector=Collector(algorithm, train_envs, buffer, exploration_noise=True),
        test_collector=Collector(algorithm, test_envs),
        max_epochs=1, epoch_num_steps=args.steps, collection_step_num_env_steps=16,
        test_step_num_episodes=2, batch_size=64, update_step_num_gradient_steps_per_sample=0.25,
        show_progress=False, verbose=False))

    policy.eval()  # the greedy policy, once
    observation, info = env.reset(seed=args.seed)
    done = False
    with torch.no_grad():
        while not done:
            batch = Batch(obs=Batch(obs=observation["obs"][None], mask=observation["mask"][None]),
                          info={})
            observation, _, terminated, truncated, info = env.step(int(policy(batch).act[0]))
            done = terminated or truncated
    print(f"Tianshou DQN after {args.steps} steps: {info['deterministic_time']:g} t.u., "
          f"sequence {env.unwrapped.sequence()} ({info_verdict(info)})")


if __name__ == "__main__":
    main()
