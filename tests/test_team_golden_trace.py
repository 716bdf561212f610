"""Seeded team episodes pinned to their full traces: the team environments' speed-ups must not
change an episode.

Each case plays seeded episodes of ``RobotAssist-v0`` and of the PettingZoo environment with a
seeded random agent (masked in ``"raise"`` mode, with a try of an invalid action now and then;
unmasked in ``"penalize"`` mode) and hashes everything they hand out: observations, rewards,
terminations, truncations, infos, ``state()``, the errors of refused actions, the rendered text,
and the team's summary at each end. The hashes were computed before the environments were
made faster; floats are rounded (12 significant digits, float32 vectors to 6 decimals) so that
a last-bit difference of another platform's ``exp`` does not count.
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np
import pytest
from problems import AIRPLANE

import hrc_asp
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.errors import InvalidActionError
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import ROBOT
from hrc_asp.problem.generator import SetupSpec
from hrc_asp.problem.parts import RobotSpec

_GENERATED = hrc_asp.generate(9, 3, n_tools=3, setups=[SetupSpec("direction", 3)])
GENERATED = _GENERATED.replace(robot=RobotSpec(cannot_do=[_GENERATED.task_ids[2]]))
PROBLEMS = {"airplane": AIRPLANE, "generated": GENERATED}
HUMANS: dict[str, tuple[str, dict[str, Any] | None]] = {
    "fatigued": ("fatigued", None),
    "boltzmann-fatigued": ("boltzmann-fatigued", None),
    "adaptive": ("adaptive", None),
    "randomized": ("randomized", {"fatigue_rate": "uniform(0.01, 0.06)",
                                  "recovery_rate": "choice(0.02, 0.05)",
                                  "fatigue_limit": "uniform(0.15, 0.4)"}),
}
RULES = {"verdict": TeamRules(),
         "constraint": TeamRules(fatigue_constraint=True),
         "stochastic-constraint-wait": TeamRules(stochastic=True, fatigue_constraint=True,
                                                 conflict_rule="wait")}
EPISODES = 4


def encoded(value: Any) -> Any:
    """``value`` as nested tuples of strings, floats rounded (see the module docstring)."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "f":
            value = np.round(value.astype(np.float64), 6)
        return ("array", str(value.dtype), value.shape, value.tolist())
    if isinstance(value, dict):
        return ("dict", tuple((key, encoded(item)) for key, item in value.items()))
    if isinstance(value, list | tuple):
        return (type(value).__name__, tuple(encoded(item) for item in value))
    if isinstance(value, float):
        return ("float", f"{value:.12g}")
    return (type(value).__name__, repr(value))


def env_options(human: str, rules: str, mode: str) -> dict[str, Any]:
    model, options = HUMANS[human]
    return {"human_model": model, "human_options": options, "rules": RULES[rules],
            "invalid_action": mode, "render_mode": "ansi"}


def parallel_trace(problem: str, human: str, rules: str, mode: str) -> list[Any]:
    env = hrc_assembly_v0.parallel_env(PROBLEMS[problem], ragged_info=True,
                                       **env_options(human, rules, mode))
    rng = np.random.default_rng(7)
    trace: list[Any] = []
    for episode in range(EPISODES):
        trace.append(encoded(env.reset(seed=episode)))
        while env.agents:
            actions = {}
            for agent in env.agents:
                mask = env.action_mask(agent)
                if mode == "penalize" and rng.random() < 0.3:
                    actions[agent] = int(rng.integers(len(mask)))
                else:
                    valid = mask.nonzero()[0]
                    actions[agent] = int(valid[int(rng.random() * len(valid))])
            if mode == "raise" and rng.random() < 0.1:
                try:
                    trace.append(env.check_action(ROBOT, int(rng.integers(len(mask)))))
                except InvalidActionError as error:
                    trace.append(str(error))
            trace.append(encoded(env.step(actions)))
            trace.append(encoded(env.state()))
            trace.append(env.render())
        trace.append(encoded(env.team.summary()))
    return trace


def robot_assist_trace(problem: str, human: str, rules: str, mode: str) -> list[Any]:
    env = RobotAssistEnv(PROBLEMS[problem], observation_format="dict", ragged_info=True,
                         **env_options(human, rules, mode))
    rng = np.random.default_rng(7)
    trace: list[Any] = []
    for episode in range(EPISODES):
        trace.append(encoded(env.reset(seed=episode)))
        ended = False
        while not ended:
            mask = env.action_masks()
            if mode == "penalize" and rng.random() < 0.3:
                action = int(rng.integers(len(mask)))
            else:
                if mode == "raise" and rng.random() < 0.1:
                    with pytest.raises(InvalidActionError) as refused:
                        env.step(len(mask) if rng.random() < 0.5 else 1.5)
                    trace.append(str(refused.value))
                valid = mask.nonzero()[0]
                action = int(valid[int(rng.random() * len(valid))])
            result = env.step(action)
            trace.append(encoded(result))
            trace.append(env.render())
            ended = result[2] or result[3]
        trace.append(encoded((env.team.summary(), env.sequence())))
    return trace


def digest(trace: list[Any]) -> str:
    return hashlib.sha256(repr(trace).encode()).hexdigest()[:16]


# Computed on the environments before they were made faster.
GOLDEN = {
    "airplane/fatigued/verdict/raise":
        {"parallel": "e505ce7530fa7e7b", "robot_assist": "ef81a487a09c4b11"},
    "airplane/fatigued/verdict/penalize":
        {"parallel": "e8a397f5c1921e1d", "robot_assist": "79ba70e492d5c38d"},
    "airplane/fatigued/constraint/raise":
        {"parallel": "1f56e7785a836752", "robot_assist": "c6991a7110c37d77"},
    "airplane/fatigued/constraint/penalize":
        {"parallel": "ce8e30595006eeae", "robot_assist": "bee251c31093f8d4"},
    "airplane/fatigued/stochastic-constraint-wait/raise":
        {"parallel": "af6e83c7c9440e98", "robot_assist": "bc97c41684ad6d07"},
    "airplane/fatigued/stochastic-constraint-wait/penalize":
        {"parallel": "7b6956ecf8b67df6", "robot_assist": "927d838801407e6f"},
    "airplane/boltzmann-fatigued/verdict/raise":
        {"parallel": "e505ce7530fa7e7b", "robot_assist": "5bad52737728856b"},
    "airplane/boltzmann-fatigued/verdict/penalize":
        {"parallel": "e8a397f5c1921e1d", "robot_assist": "91b5b9860fa39bc8"},
    "airplane/boltzmann-fatigued/constraint/raise":
        {"parallel": "1f56e7785a836752", "robot_assist": "5bad52737728856b"},
    "airplane/boltzmann-fatigued/constraint/penalize":
        {"parallel": "ce8e30595006eeae", "robot_assist": "d74189f5ec5d49d0"},
    "airplane/boltzmann-fatigued/stochastic-constraint-wait/raise":
        {"parallel": "af6e83c7c9440e98", "robot_assist": "aa2545c79debf70e"},
    "airplane/boltzmann-fatigued/stochastic-constraint-wait/penalize":
        {"parallel": "7b6956ecf8b67df6", "robot_assist": "7601faaf1ab7e021"},
    "airplane/adaptive/verdict/raise":
        {"parallel": "e505ce7530fa7e7b", "robot_assist": "af06f3c8d6dfdd6d"},
    "airplane/adaptive/verdict/penalize":
        {"parallel": "e8a397f5c1921e1d", "robot_assist": "b9970205810ec639"},
    "airplane/adaptive/constraint/raise":
        {"parallel": "1f56e7785a836752", "robot_assist": "72312b6ebb5a38bc"},
    "airplane/adaptive/constraint/penalize":
        {"parallel": "ce8e30595006eeae", "robot_assist": "88b3a5300aaa29d7"},
    "airplane/adaptive/stochastic-constraint-wait/raise":
        {"parallel": "af6e83c7c9440e98", "robot_assist": "3554f3beb7eb13a3"},
    "airplane/adaptive/stochastic-constraint-wait/penalize":
        {"parallel": "7b6956ecf8b67df6", "robot_assist": "c4cc129871af3e75"},
    "airplane/randomized/verdict/raise":
        {"parallel": "70370a567f37487e", "robot_assist": "601558b39ed70acc"},
    "airplane/randomized/verdict/penalize":
        {"parallel": "8a3487928df4a2bb", "robot_assist": "4ea559cf96b46c46"},
    "airplane/randomized/constraint/raise":
        {"parallel": "0d88bfa6f5768a2b", "robot_assist": "6f3e4c05ba257523"},
    "airplane/randomized/constraint/penalize":
        {"parallel": "9c954ca3c4b7f7cd", "robot_assist": "c2d09225584dfe96"},
    "airplane/randomized/stochastic-constraint-wait/raise":
        {"parallel": "ead0d3e8897a2ce4", "robot_assist": "bdd51ffaec35c559"},
    "airplane/randomized/stochastic-constraint-wait/penalize":
        {"parallel": "5f5c3994893e3a5d", "robot_assist": "2bda18a213bfaeaf"},
    "generated/fatigued/constraint/raise":
        {"parallel": "7a41e1b39fc15e66", "robot_assist": "e0b05035042d8d05"},
    "generated/fatigued/constraint/penalize":
        {"parallel": "415a04ff928f65e7", "robot_assist": "09da52ee0445dc59"},
    "generated/boltzmann-fatigued/constraint/raise":
        {"parallel": "7a41e1b39fc15e66", "robot_assist": "c4c5d188903b437c"},
    "generated/boltzmann-fatigued/constraint/penalize":
        {"parallel": "415a04ff928f65e7", "robot_assist": "09da52ee0445dc59"},
    "generated/adaptive/constraint/raise":
        {"parallel": "7a41e1b39fc15e66", "robot_assist": "d008acc9535712bb"},
    "generated/adaptive/constraint/penalize":
        {"parallel": "415a04ff928f65e7", "robot_assist": "3393c3bc252380a2"},
    "generated/randomized/constraint/raise":
        {"parallel": "7a41e1b39fc15e66", "robot_assist": "e0b05035042d8d05"},
    "generated/randomized/constraint/penalize":
        {"parallel": "415a04ff928f65e7", "robot_assist": "09da52ee0445dc59"},
}

CASES = [(problem, human, rules, mode) for problem in PROBLEMS for human in HUMANS
         for rules in RULES for mode in ("raise", "penalize")
         if problem == "airplane" or rules == "constraint"]


@pytest.mark.parametrize("case", CASES, ids="-".join)
def test_team_episodes_keep_their_traces(case):
    got = {"parallel": digest(parallel_trace(*case)),
           "robot_assist": digest(robot_assist_trace(*case))}
    assert got == GOLDEN["/".join(case)]
