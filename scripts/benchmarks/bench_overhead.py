"""Per-step cost of the training stack over plain Stable-Baselines3 on the bare environment.

For DQN and A2C, in one run and interleaved, this times the same number of environment steps
with the same network and hyperparameters in two ways:

* bare: Stable-Baselines3's own ``DQN`` / ``A2C`` on ``AssemblySequenceEnv`` (penalize mode,
  no masks), no episode logger, no callback;
* ours: ``hrc_asp.train("dqn" | "a2c", ...)``: the shared ``EpisodeLogger`` wrapper, the
  episode-budget callback and action masking.

``overhead = ours / bare - 1`` on the median wall time per step; the goal is at most 10 %.
Negative means our stack is faster (its masked DQN, for example, evaluates the behaviour
policy without PyTorch's per-call overhead). Nothing is asserted; the script reports.

Usage::

    python scripts/benchmarks/bench_overhead.py [--episodes N] [--repeats R]
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time

import torch
from stable_baselines3 import A2C, DQN

import hrc_asp
from hrc_asp.envs import AssemblySequenceEnv
from hrc_asp.policies import get_learner
from hrc_asp.policies.sb3_policy import ACTIVATIONS

SEED = 0


def bare_dqn(steps: int) -> None:
    hp = get_learner("dqn").defaults
    model = DQN("MlpPolicy", AssemblySequenceEnv(invalid_action="penalize"),
                learning_rate=hp["learning_rate"], buffer_size=hp["buffer_size"],
                learning_starts=hp["learning_starts"], batch_size=hp["batch_size"],
                tau=hp["tau"], gamma=hp["gamma"], train_freq=hp["train_freq"],
                gradient_steps=hp["gradient_steps"],
                target_update_interval=hp["target_update_interval"],
                exploration_fraction=hp["exploration_fraction"],
                exploration_initial_eps=hp["exploration_initial_eps"],
                exploration_final_eps=hp["exploration_final_eps"],
                max_grad_norm=hp["max_grad_norm"],
                policy_kwargs={"net_arch": list(hp["net_arch"]),
                               "activation_fn": ACTIVATIONS[hp["activation_fn"]]},
                seed=SEED, device="cpu")
    model.learn(total_timesteps=steps)


def bare_a2c(steps: int) -> None:
    hp = get_learner("a2c").defaults
    model = A2C("MlpPolicy", AssemblySequenceEnv(invalid_action="penalize"),
                learning_rate=hp["learning_rate"], n_steps=hp["n_steps"], gamma=hp["gamma"],
                gae_lambda=hp["gae_lambda"], ent_coef=hp["ent_coef"], vf_coef=hp["vf_coef"],
                max_grad_norm=hp["max_grad_norm"], rms_prop_eps=hp["rms_prop_eps"],
                policy_kwargs={"net_arch": list(hp["net_arch"]),
                               "activation_fn": ACTIVATIONS[hp["activation_fn"]]},
                seed=SEED, device="cpu")
    model.learn(total_timesteps=steps)


def ours(name: str, steps: int) -> None:
    hrc_asp.train(name, "airplane", episodes=steps // 8, seed=SEED)


def timed(run, steps: int) -> float:
    start = time.perf_counter()
    run(steps)
    return (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=2500, help="episodes (8 steps each)")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    steps = args.episodes * 8
    pairs = {"dqn": (bare_dqn, functools.partial(ours, "dqn")),
             "a2c": (bare_a2c, functools.partial(ours, "a2c"))}
    print(f"{steps} steps per measurement, {args.repeats} interleaved repeats, median reported,"
          f" torch {torch.__version__}, 1 thread")
    print(f"{'algorithm':10} {'bare us/step':>13} {'ours us/step':>13} {'overhead':>9}  goal")
    for name, (bare, full) in pairs.items():
        bare_times, our_times = [], []
        for _ in range(args.repeats):
            bare_times.append(timed(bare, steps))
            our_times.append(timed(full, steps))
        b, o = statistics.median(bare_times), statistics.median(our_times)
        overhead = o / b - 1
        print(f"{name:10} {1e6 * b:13.1f} {1e6 * o:13.1f} {100 * overhead:8.1f}%  "
              f"<= 10 %: {'met' if overhead <= 0.10 else 'MISSED'}")


if __name__ == "__main__":
    main()
