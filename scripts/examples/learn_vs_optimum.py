"""Train tabular Q-Learning on the paper's airplane and compare it with the exact optimum.

    python scripts/examples/learn_vs_optimum.py [--episodes 3000] [--seed 0]

The exact solver gives the best wanted sequence; the learner gets only what the Gymnasium
environment shows it. Prints both sequences and the gap.
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import hrc_asp
from hrc_asp.mdp.verdict import info_verdict
from hrc_asp.policies import rollout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    best = hrc_asp.solve("airplane")
    print(f"exact: {best.best_wanted_time:g} t.u., sequence {list(best.best_wanted_sequence)}")

    result = hrc_asp.train("qlearning", "airplane", episodes=args.episodes, seed=args.seed)
    env = gym.make("hrc_asp/AssemblySequence-v0", problem="airplane")
    final = rollout(result.policy, env, seed=args.seed)
    time = final["deterministic_time"]
    gap = 100 * (time - best.best_wanted_time) / best.best_wanted_time
    unwanted = sum(record.unwanted for record in result.records)
    print(f"learned after {args.episodes} episodes: {time:g} t.u. ({gap:+.1f} %), sequence "
          f"{final['sequence']} ({info_verdict(final)}); "
          f"{unwanted} unwanted assemblies while learning")


if __name__ == "__main__":
    main()
