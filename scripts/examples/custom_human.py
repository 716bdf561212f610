"""Plug a human model of your own into the team environment and play it beside a robot.

    python scripts/examples/custom_human.py [--episodes 5] [--seed 0]

``HurriedHuman`` takes the longest open task (its own rule, nothing learned) and never tires;
the robot takes the first open task. Prints each episode's makespan and who did what.
"""

from __future__ import annotations

import argparse
from typing import ClassVar

import numpy as np

from hrc_asp import TeamRules
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.humans import Decision, HumanModel, register_human_model
from hrc_asp.mdp.verdict import info_verdict


class HurriedHuman(HumanModel):
    """A human who starts the longest open task first and never tires."""

    name: ClassVar[str] = "hurried"

    def choose(self, decision: Decision) -> int:
        durations = np.where(decision.action_mask[:-1], decision.durations, -np.inf)
        if not np.isfinite(durations).any():
            return decision.wait
        return int(np.argmax(durations))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    register_human_model(HurriedHuman.name, HurriedHuman)
    env = hrc_assembly_v0.parallel_env(problem="airplane", human_model="hurried",
                                       rules=TeamRules(stochastic=True))
    for episode in range(args.episodes):
        observations, _ = env.reset(seed=args.seed + episode)
        infos = {}
        while env.agents:
            robot_mask = observations["robot"]["action_mask"]
            actions = {"robot": int(np.flatnonzero(robot_mask)[0]),
                       "human": env.human.choose(env.team.decision())}
            observations, _, _, _, infos = env.step(actions)
        final = infos["robot"]
        schedule = {agent: [task for task, _, _ in work]
                    for agent, work in env.schedule().items()}
        print(f"episode {episode}: makespan {final['makespan']:.2f} t.u., "
              f"robot {schedule['robot']}, human {schedule['human']} ({info_verdict(final)})")


if __name__ == "__main__":
    main()
