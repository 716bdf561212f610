"""Train sb3-contrib's MaskablePPO directly on ``hrc_asp/AssemblySequence-v0``.

    python scripts/examples/maskable_ppo.py [--steps 20000] [--seed 0]

The environment's ``action_masks()`` follows sb3-contrib's convention, so no wrapper is needed.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
from sb3_contrib import MaskablePPO

import hrc_asp  # noqa: F401  (registers the environments)
from hrc_asp.mdp.verdict import info_verdict


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    env = gym.make("hrc_asp/AssemblySequence-v0", problem="airplane", invalid_action="raise")
    model = MaskablePPO("MlpPolicy", env, seed=args.seed, n_steps=256, verbose=0)
    model.learn(total_timesteps=args.steps)

    observation, info = env.reset(seed=args.seed)
    done = False
    while not done:
        action, _ = model.predict(observation, action_masks=env.unwrapped.action_masks(),
                                  deterministic=True)
        observation, _, terminated, truncated, info = env.step(int(action))
        done = terminated or truncated
    print(f"after {args.steps} steps: {info['deterministic_time']:g} t.u., sequence "
          f"{env.unwrapped.sequence()} ({info_verdict(info)})")


if __name__ == "__main__":
    main()
