"""Train RLlib's PPO with action masking on the parallel team env (the ``[rllib]`` extra).

    python scripts/examples/rllib_masked_ppo.py [--iterations 20] [--policies shared] [--seed 0]

RLlib pins its own Gymnasium, so this runs in a venv of its own: ``make rllib-check`` builds
``.venv-rllib`` and runs this script there with a tiny budget. ``observation_format="rllib"``
gives ``Dict(observations=..., action_mask=...)``, the keys of RLlib's action-masking
RLModule (``ray.rllib.examples.rl_modules.classes.action_masking_rlm``); the parallel env goes
into RLlib's ``ParallelPettingZooEnv`` as it is. ``--policies shared`` trains one policy for
both agents (the observation says which one it plays), ``per-agent`` one each. An iteration
samples 256 team steps on the local env runner. The greedy policy is then played once.
"""

from __future__ import annotations

import argparse

import ray
import torch
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
from ray.rllib.examples.rl_modules.classes.action_masking_rlm import ActionMaskingTorchRLModule
from ray.tune.registry import register_env

from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.mdp.verdict import info_verdict

AGENTS = ("robot", "human")


def make_env(config: dict | None = None) -> ParallelPettingZooEnv:
    return ParallelPettingZooEnv(hrc_assembly_v0.parallel_env("airplane",
                                                              observation_format="rllib"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=20)
    parser.add_argument("--policies", choices=["shared", "per-agent"], default="shared")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    register_env("hrc_assembly_v0", make_env)
    policy_ids = ["shared"] if args.policies == "shared" else list(AGENTS)

    def policy_of(agent: str, *_: object, **__: object) -> str:
        return "shared" if args.policies == "shared" else agent

    module = RLModuleSpec(module_class=ActionMaskingTorchRLModule,
                          model_config={"head_fcnet_hiddens": [64, 64]})
    config = (
        PPOConfig()
        .environment("hrc_assembly_v0")
        .env_runners(num_env_runners=0)
        .learners(num_learners=0)
        .training(train_batch_size_per_learner=256, minibatch_size=64, num_epochs=4, lr=3e-4)
        .multi_agent(policies=set(policy_ids), policy_mapping_fn=policy_of)
        .rl_module(rl_module_spec=MultiRLModuleSpec(
            rl_module_specs={policy: module for policy in policy_ids}))
        .debugging(seed=args.seed)
    )
    algorithm = config.build_algo()
    for _ in range(args.iterations):
        algorithm.train()

    env = make_env()  # the greedy policy, once
    observations, infos = env.reset(seed=args.seed)
    done = False
    while not done:
        actions = {}
        for agent, observation in observations.items():
            batch = {Columns.OBS: {key: torch.as_tensor(value)[None]
                                   for key, value in observation.items()}}
            output = algorithm.get_module(policy_of(agent)).forward_inference(batch)
            actions[agent] = int(output[Columns.ACTION_DIST_INPUTS][0].argmax())
        observations, _, terminated, truncated, infos = env.step(actions)
        done = terminated["__all__"] or truncated["__all__"]
    algorithm.stop()
    ray.shutdown()
    final = infos["robot"]
    schedule = {agent: [task for task, _, _ in work]
                for agent, work in env.par_env.schedule().items()}
    print(f"RLlib PPO ({args.policies}) after {args.iterations} iterations: makespan "
          f"{final['makespan']:.2f} t.u., robot {schedule['robot']}, human {schedule['human']}"
          f" ({info_verdict(final)})")


if __name__ == "__main__":
    main()
