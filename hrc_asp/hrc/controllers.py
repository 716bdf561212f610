"""Robot controllers for the team assembly, saved HRC policies, and evaluation episodes.

A saved HRC policy is a saved policy like any other (:mod:`hrc_asp.policies.saved`): a
``policy.json`` whose ``"trained_on"`` records what it was trained on, beside ``weights.pt``
(the MaskablePPO network's tensors), read back without unpickling anything.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.errors import PolicyFileError
from hrc_asp.humans import make_human
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly, human_alone
from hrc_asp.policies import load_policy
from hrc_asp.policies.saved import HRC_ALGORITHM, POLICY_FILE, WEIGHTS_FILE, is_policy_folder
from hrc_asp.seeding import trial_seeds

#: ``controller(team, observation_vector, mask) -> action`` for one agent of the team.
Controller = Callable[[TeamAssembly, np.ndarray, np.ndarray], int]
#: What ``trained_on['mode']`` of a human-robot policy says it was trained as.
HRC_MODES = ("robot", "pair")
ROBOT_CONTROLLERS = ("random", "greedy")


def random_controller(rng: np.random.Generator) -> Controller:
    """A uniformly random valid action (WAIT included when it is valid)."""
    def choose(team: TeamAssembly, observation: np.ndarray, mask: np.ndarray) -> int:
        return int(rng.choice(np.flatnonzero(mask)))
    return choose


def waiting_work(problem: Any) -> tuple[float, ...]:
    """Per action: the longest chain of (human) base time of the tasks that wait for it."""
    n = problem.n_tasks
    followers = [[b for b in range(n) if problem.prerequisite_masks[b] >> a & 1]
                 for a in range(n)]
    tail: dict[int, float] = {}

    def chain(a: int) -> float:
        if a not in tail:
            tail[a] = max((problem.base_times[b] + chain(b) for b in followers[a]), default=0.0)
        return tail[a]

    return tuple(chain(a) for a in range(n))


def greedy_robot(problem: Any) -> Controller:
    """Critical path first (Hu's list-scheduling rule): the valid task with the most work
    waiting for it, the robot's quicker one on a tie; WAIT when nothing is open.

    Shortest-task-first, the other classic rule, is the simulated human's own rule: a robot
    following it picks the human's task at every joint decision and loses the conflict
    (under the ``"wait"`` conflict rule it then never works at all).
    """
    tail = waiting_work(problem)

    def choose(team: TeamAssembly, observation: np.ndarray, mask: np.ndarray) -> int:
        tasks = np.flatnonzero(mask[:-1])
        if not tasks.size:
            return team.wait
        return int(max(tasks, key=lambda a: (tail[a], -team.expected_time(ROBOT, int(a)), -a)))
    return choose


def policy_controller(model: Any) -> Controller:
    """A trained ``MaskablePPO``, or a loaded policy network, acting greedily on the agent's
    observation and mask."""
    from hrc_asp.hrc.training import masked_action

    def choose(team: TeamAssembly, observation: np.ndarray, mask: np.ndarray) -> int:
        return masked_action(model, observation, mask)
    return choose


def save_hrc_policy(model: Any, folder: Path, facts: dict[str, Any]) -> Path:
    """Write a trained HRC policy (a MaskablePPO model) as a saved policy, with the ``facts``
    of what it was trained on (and its observation shape) as its ``trained_on``."""
    from hrc_asp.policies.sb3_policy import SB3Policy

    trained_on = {**facts, "observation_shape": list(model.observation_space.shape)}
    return SB3Policy(model, HRC_ALGORITHM).save(folder, trained_on=trained_on)


def load_hrc_policy(folder: Path, *, observation_space: Any = None, action_space: Any = None,
                    ) -> tuple[Any, dict[str, Any]]:
    """The policy network and facts written by :func:`save_hrc_policy` (or by the older HRC
    layout, which :func:`~hrc_asp.policies.load_policy` also reads).

    The network acts like the trained model (``predict(observation, action_masks=...,
    deterministic=True)``). With spaces given, it is checked to fit them. A missing, broken or
    foreign folder raises :class:`PolicyFileError` naming it; nothing in it is unpickled or
    imported.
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
    return network, dict(policy.trained_on or {})


def robot_controller(spec: str, problem: Any, seed: int = 0, *, observation_space: Any = None,
                     action_space: Any = None) -> tuple[Controller, dict[str, Any]]:
    """``random``, ``greedy`` or the folder of a saved policy (checked against the spaces when
    given); with the policy's facts."""
    if spec == "random":
        # The environment is reset with ``seed``: the robot draws from its own stream.
        return random_controller(np.random.default_rng(trial_seeds(seed).learner)), {}
    if spec == "greedy":
        return greedy_robot(problem), {}
    model, facts = load_hrc_policy(Path(spec), observation_space=observation_space,
                                   action_space=action_space)
    return policy_controller(model), facts


def play_team_episode(env: Any, robot: Controller, human: Controller | None,
                      seed: int | None) -> dict[str, Any]:
    """One episode of the PettingZoo environment (``human=None``: the human model chooses);
    the robot's final info with the team's summary (:meth:`TeamAssembly.summary`: also the
    ``schedule``, ``sequence``, ``rests`` and ``fatigue_trace``)."""
    observations, _ = env.reset(seed=seed)
    team = env.team
    infos: dict[str, Any] = {}
    while env.agents:
        actions = {}
        for agent, controller in ((ROBOT, robot), (HUMAN, human)):
            obs = observations[agent]
            if controller is None:  # the robot acted first: the human may see its plan
                actions[agent] = team.simulated_human_action(actions.get(ROBOT))
            else:
                actions[agent] = controller(team, obs["observation"],
                                            obs["action_mask"].astype(bool))
        observations, _, _, _, infos = env.step(actions)
    return {**infos[ROBOT], **team.summary()}


def human_alone_episode(problem: Any, human_model: Any, options: dict[str, Any] | None,
                        sequence_ids: list[int], seed: int,
                        rules: TeamRules | None = None) -> dict[str, Any]:
    """The human doing the single-agent best wanted sequence alone under the team's ``rules``
    (resting, under the fatigue constraint, before a task that would take it over its fatigue
    limit): the team's summary and the human's ``fatigue_limit`` (a randomized human's own)."""
    human = make_human(human_model, problem, **(options or {}))
    summary = human_alone(problem, human, sequence_ids, np.random.default_rng(seed), rules)
    return {**summary, "fatigue_limit": human.fatigue_limit}
