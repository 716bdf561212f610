"""Train one SB3 PPO policy for both agents of the team env, through SuperSuit's vector envs.

    python scripts/examples/supersuit_sb3_shared.py [--steps 20000] [--envs 2] [--seed 0]

Parameter sharing as SuperSuit does it: ``observation_format="flat"`` gives the parallel env
plain ``Box`` observations (the mask goes to ``info["action_mask"]``), which
``pettingzoo_env_to_vec_env_v1`` turns into a vector env with one slot per agent and
``concat_vec_envs_v1`` stacks into a Stable-Baselines3 ``VecEnv``. One PPO policy then acts
for the robot and the human alike (the observation says which one it is playing). PPO sees no
mask: an invalid action makes the agent wait and costs -1 (``invalid_action="penalize"``).
The greedy policy is then played once for both agents.
"""

from __future__ import annotations

import argparse

import supersuit as ss
from stable_baselines3 import PPO
from stable_baselines3.common.utils import set_random_seed

from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.mdp.verdict import info_verdict


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--envs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    env = hrc_assembly_v0.parallel_env("airplane", observation_format="flat")
    vec_env = ss.pettingzoo_env_to_vec_env_v1(env)
    vec_env = ss.concat_vec_envs_v1(vec_env, args.envs, num_cpus=0,
                                    base_class="stable_baselines3")
    # SB3's seed= would call the vector env's seed(), which SuperSuit's ConcatVecEnv lacks: seed
    # SB3's generators and reset the envs with the seed instead.
    set_random_seed(args.seed)
    vec_env.venv.reset(seed=args.seed)
    model = PPO("MlpPolicy", vec_env, n_steps=128, batch_size=64, verbose=0)
    model.learn(total_timesteps=args.steps)

    observations, infos = env.reset(seed=args.seed)
    while env.agents:
        actions = {agent: int(model.predict(observations[agent], deterministic=True)[0])
                   for agent in env.agents}
        observations, _, _, _, infos = env.step(actions)
    final = infos["robot"]
    schedule = {agent: [task for task, _, _ in work] for agent, work in env.schedule().items()}
    print(f"shared PPO after {args.steps} steps: makespan {final['makespan']:.2f} t.u., "
          f"robot {schedule['robot']}, human {schedule['human']} ({info_verdict(final)}, "
          f"{sum(final['invalid_actions'].values())} invalid actions)")


if __name__ == "__main__":
    main()
