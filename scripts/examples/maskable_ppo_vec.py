"""Train sb3-contrib's MaskablePPO on four copies of ``hrc_asp/AssemblySequence-v0``.

    python scripts/examples/maskable_ppo_vec.py [--steps 20000] [--envs 4] [--seed 0]

The environments come from Stable-Baselines3's ``make_vec_env`` as it is (it asks for
``render_mode="rgb_array"``, which every environment here offers). MaskablePPO reads each
copy's ``action_masks()`` through the vector env; on an episode's last step the mask allows
every action (the vector env resets that copy and ignores the action), so the masked sampler
never sees an empty mask. ``maskable_ppo.py`` is the same with one plain environment.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
from sb3_contrib import MaskablePPO
from stable_baselines3.common.env_util import make_vec_env

import hrc_asp  # noqa: F401  (registers the environments)
from hrc_asp.mdp.verdict import info_verdict


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--envs", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    env_kwargs = {"problem": "airplane", "invalid_action": "raise"}
    vec_env = make_vec_env("hrc_asp/AssemblySequence-v0", n_envs=args.envs, seed=args.seed,
                           env_kwargs=env_kwargs)
    model = MaskablePPO("MlpPolicy", vec_env, seed=args.seed, n_steps=64, batch_size=64,
                        verbose=0)
    model.learn(total_timesteps=args.steps)

    env = gym.make("hrc_asp/AssemblySequence-v0", **env_kwargs)  # the greedy policy, once
    observation, info = env.reset(seed=args.seed)
    done = False
    while not done:
        action, _ = model.predict(observation, action_masks=env.unwrapped.action_masks(),
                                  deterministic=True)
        observation, _, terminated, truncated, info = env.step(int(action))
        done = terminated or truncated
    print(f"MaskablePPO on {args.envs} envs after {args.steps} steps: "
          f"{info['deterministic_time']:g} t.u., sequence {env.unwrapped.sequence()}"
          f" ({info_verdict(info)})")


if __name__ == "__main__":
    main()
