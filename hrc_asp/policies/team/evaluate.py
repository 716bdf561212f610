"""Evaluation episodes of a team: a robot policy beside the simulated human (or a second
policy), the human alone, and the robot a command names (``random``, ``greedy`` or a saved
team policy).

A saved team policy is a saved policy like any other (:mod:`hrc_asp.policies.saved`): a
``policy.json`` whose ``"trained_on"`` records what it was trained on (its ``"mode"``, robot or
pair, among it), beside ``weights.pt`` (the MaskablePPO network's tensors), read back without
unpickling anything.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.errors import PolicyFileError
from hrc_asp.humans import make_human
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT, human_alone
from hrc_asp.mdp.verdict import info_verdict
from hrc_asp.policies import load_policy
from hrc_asp.policies.base import Policy
from hrc_asp.policies.baselines import RandomPolicy
from hrc_asp.policies.saved import POLICY_FILE, WEIGHTS_FILE, is_policy_folder
from hrc_asp.policies.team.baselines import GreedyRobotPolicy
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.seeding import trial_seeds

#: What ``trained_on['mode']`` of a team policy says it was trained as.
HRC_MODES = ("robot", "pair")
#: The robots a command may name instead of a saved policy's folder.
ROBOT_POLICIES = ("random", "greedy")


def load_team_policy(folder: str | Path, *, observation_space: Any = None,
                     action_space: Any = None) -> Policy:
    """The MaskablePPO team policy saved in ``folder`` (what it was trained on: its
    ``trained_on``), checked to fit the spaces when they are given.

    A missing, broken or foreign folder (a single-agent policy among them) raises
    :class:`PolicyFileError` naming it; nothing in it is unpickled or imported.
    """
    folder = Path(folder)
    if not is_policy_folder(folder):
        raise PolicyFileError(f"{folder}: not a saved HRC policy (needs {POLICY_FILE} and "
                              f"{WEIGHTS_FILE}; write one with 'hrc-asp train-hrc')")
    policy = load_policy(folder)
    network = getattr(policy, "network", None)
    mode = (policy.trained_on or {}).get("mode")
    if network is not None and mode not in HRC_MODES:
        raise PolicyFileError(f"{folder}: not a human-robot policy (a single-agent "
                              f"{policy.algorithm} policy; write one with 'hrc-asp train-hrc')")
    if network is None:
        raise PolicyFileError(f"{folder}: not a MaskablePPO policy (a {policy.algorithm} "
                              "policy)")
    if "action_masks" not in inspect.signature(network.predict).parameters:
        raise PolicyFileError(f"{folder}: not a MaskablePPO policy ({type(network).__name__} "
                              "takes no action masks)")
    policy.check_spaces(observation_space, action_space)
    return policy


def robot_policy(spec: str, problem: AssemblyProblem, seed: int = 0, *,
                 observation_space: Any = None, action_space: Any = None) -> Policy:
    """The robot ``spec`` names: ``random`` (drawing from the learner's stream of ``seed``:
    the environment is reset with ``seed``), ``greedy``, or the folder of a saved team policy
    (checked against the spaces when they are given)."""
    if spec == "random":
        return RandomPolicy(trial_seeds(seed).learner)
    if spec == "greedy":
        return GreedyRobotPolicy(problem)
    return load_team_policy(Path(spec), observation_space=observation_space,
                            action_space=action_space)


def play_team_episode(env: Any, robot: Policy, human: Policy | None,
                      seed: int | None) -> dict[str, Any]:
    """One episode of the PettingZoo environment (``human=None``: the human model chooses);
    the robot's final info with the team's summary (:meth:`TeamAssembly.summary`: also the
    ``schedule``, ``sequence``, ``rests`` and ``fatigue_trace``)."""
    observations, _ = env.reset(seed=seed)
    team = env.team
    infos: dict[str, Any] = {}
    while env.agents:
        actions = {}
        for agent, policy in ((ROBOT, robot), (HUMAN, human)):
            obs = observations[agent]
            if policy is None:  # the robot acted first: the human may see its plan
                actions[agent] = team.simulated_human_action(actions.get(ROBOT))
            else:
                actions[agent] = policy.act(obs["observation"], obs["action_mask"].astype(bool))
        observations, _, _, _, infos = env.step(actions)
    return {**infos[ROBOT], **team.summary()}


def judged_unwanted(summary: dict[str, Any], where: str) -> bool:
    """Whether the evaluation episode ``summary`` (of :func:`play_team_episode` or
    :func:`human_alone_episode`) was judged unwanted. A study counts finished assemblies
    only: one cut off unfinished is neither wanted nor unwanted, and raises ``RuntimeError``
    naming ``where`` (an evaluation under ``invalid_action="raise"`` always finishes)."""
    verdict = info_verdict(summary)
    if verdict == "cut off":
        raise RuntimeError(f"{where}: the episode was cut off unfinished after "
                           f"{len(summary['sequence'])} task starts, so it has no verdict")
    return verdict == "unwanted"


def human_alone_episode(problem: Any, human_model: Any, options: dict[str, Any] | None,
                        sequence_ids: list[int], seed: int,
                        rules: TeamRules | None = None) -> dict[str, Any]:
    """The human doing the single-agent best wanted sequence alone under the team's ``rules``
    (resting, under the fatigue constraint, before a task that would take it over its fatigue
    limit): the team's summary and the human's ``fatigue_limit`` (a randomized human's own)."""
    human = make_human(human_model, problem, **(options or {}))
    summary = human_alone(problem, human, sequence_ids, np.random.default_rng(seed), rules)
    return {**summary, "fatigue_limit": human.fatigue_limit}


__all__ = ["HRC_MODES", "ROBOT_POLICIES", "human_alone_episode", "judged_unwanted",
           "load_team_policy", "play_team_episode", "robot_policy"]
