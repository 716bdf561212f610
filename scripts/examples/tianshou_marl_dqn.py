"""Train Tianshou's multi-agent DQN, one masked DQN per agent, on the PettingZoo team env.

    python scripts/examples/tianshou_marl_dqn.py [--steps 20000] [--seed 0]

``hrc_assembly_v0.env()`` (AEC, observations ``Dict(observation=..., action_mask=...)``) goes
into Tianshou's ``PettingZooEnv`` wrapper unchanged: the wrapper turns the action mask into
``mask``, and the fixed-shape infos fit its replay buffer. ``MultiAgentOffPolicyAlgorithm``
(Tianshou's multi-agent policy manager) gives the robot and the human a DQN each; both
maximize the team reward. The greedy pair is then played once: the line printed gives the
makespan and each agent's tasks.
"""

from __future__ import annotations

import argparse
import logging

import numpy as np
import torch
from tianshou.algorithm import DQN
from tianshou.algorithm.modelfree.dqn import DiscreteQLearningPolicy
from tianshou.algorithm.multiagent.marl import MultiAgentOffPolicyAlgorithm
from tianshou.algorithm.optim import AdamOptimizerFactory
from tianshou.data import Batch, Collector, VectorReplayBuffer
from tianshou.env import DummyVectorEnv, PettingZooEnv
from tianshou.trainer import OffPolicyTrainerParams
from tianshou.utils.net.common import Net

from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.mdp.verdict import info_verdict


def make_env() -> PettingZooEnv:
    return PettingZooEnv(hrc_assembly_v0.env("airplane", invalid_action="raise"))


def agent_dqn(env: PettingZooEnv) -> DQN:
    """One agent's masked double DQN (3-step returns, a target network)."""
    net = Net(state_shape=env.observation_space["observation"].shape,
              action_shape=env.action_space.n, hidden_sizes=[128, 128])
    policy = DiscreteQLearningPolicy(model=net, action_space=env.action_space,
                                     eps_training=0.2, eps_inference=0.0)
    return DQN(policy=policy, optim=AdamOptimizerFactory(lr=1e-3), gamma=0.99,
               n_step_return_horizon=3, target_update_freq=100)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    # The collector's statistics warn about the two-column (robot, human) returns; the trainer
    # averages them (multi_agent_return_reduction below).
    logging.getLogger("tianshou.data.stats").setLevel(logging.ERROR)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    train_envs = DummyVectorEnv([make_env for _ in range(4)])
    test_envs = DummyVectorEnv([make_env for _ in range(2)])
    train_envs.seed(args.seed)
    test_envs.seed(args.seed + 1)
    env = make_env()

    algorithm = MultiAgentOffPolicyAlgorithm(algorithms=[agent_dqn(env) for _ in env.agents],
                                             env=env)
    buffer = VectorReplayBuffer(20_000, len(train_envs))
    algorithm.run_training(OffPolicyTrainerParams(
        training_collector=Collector(algorithm, train_envs, buffer, exploration_noise=True),
        test_collector=Collector(algorithm, test_envs),
        max_epochs=1, epoch_num_steps=args.steps, collection_step_num_env_steps=16,
        test_step_num_episodes=2, batch_size=64, update_step_num_gradient_steps_per_sample=0.25,
        multi_agent_return_reduction=lambda returns: returns.mean(axis=1),
        show_progress=False, verbose=False))

    algorithm.eval()  # the greedy pair, once
    observation, info = env.reset(seed=args.seed)
    done = False
    with torch.no_grad():
        while not done:
            policy = algorithm.get_algorithm(observation["agent_id"]).policy
            batch = Batch(obs=Batch(obs=np.asarray(observation["obs"])[None],
                                    mask=np.asarray(observation["mask"])[None]), info={})
            observation, _, terminated, truncated, info = env.step(int(policy(batch).act[0]))
            done = terminated or truncated
    schedule = {agent: [task for task, _, _ in work]
                for agent, work in env.env.unwrapped.schedule().items()}
    print(f"Tianshou MARL DQN after {args.steps} steps: makespan {info['makespan']:.2f} t.u., "
          f"robot {schedule['robot']}, human {schedule['human']}"
          f" ({info_verdict(info)})")


if __name__ == "__main__":
    main()
