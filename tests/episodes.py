"""Episodes the tests play beside a simulated human, with a fixed robot rule."""

from __future__ import annotations

from typing import Any

import numpy as np
from problems import AIRPLANE

from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN


def robot_assist_episode(model: str, options: dict[str, Any], seed: int,
                         stochastic: bool = False) -> tuple:
    """One RobotAssist episode on the airplane, the human simulated by ``model``; the robot
    takes the valid task quickest for the human (the fatigued human's own rule, so it plans the
    human's task often), else WAIT. Returns the makespan, peak fatigue, whether unwanted, the
    conflicts, the start order and every reward."""
    env = RobotAssistEnv(AIRPLANE, human_model=model, human_options=options,
                         rules=TeamRules(stochastic=stochastic), invalid_action="raise")
    _, info = env.reset(seed=seed)
    wait = AIRPLANE.n_tasks
    finished, rewards = False, []
    while not finished:
        tasks = np.flatnonzero(info["action_mask"][:-1])
        action = min(tasks, key=lambda a: (env.team.expected_time(HUMAN, int(a)), a)) \
            if tasks.size else wait
        _, reward, finished, truncated, info = env.step(int(action))
        assert not truncated
        rewards.append(reward)
    return (info["makespan"], info["peak_fatigue"], info["unwanted"], info["conflicts"],
            tuple(env.sequence()), tuple(rewards))
