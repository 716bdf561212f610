"""The robots a play session plays beside: each acts on the team's state (or its own
observation) and may learn from what it sees of its partner, across that partner's episodes.

A :class:`SessionRobot` is asked for its move (:meth:`SessionRobot.act`) at every team step,
told what the step did (:meth:`SessionRobot.observe`) and, at the end of a finished assembly,
the verdict (:meth:`SessionRobot.judge`). :func:`session_robot` builds one from its spec:
``greedy``, ``random``, ``model-based`` (the ``robot-model-based`` policy, whose posterior
over its partner learns from each step and verdict) or the folder of a saved team policy.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from hrc_asp.envs.hrc_assembly_v0 import parallel_env
from hrc_asp.errors import ConfigurationError
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import TeamAssembly
from hrc_asp.policies.base import Policy
from hrc_asp.policies.team.evaluate import robot_policy
from hrc_asp.policies.team.model_based import (
    ModelBasedRobotPolicy,
    RobotModelBased,
    prior_policy,
)
from hrc_asp.policies.team.model_based_sim import TeamView
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.seeding import trial_seeds

#: The specs of the model-based robot.
MODEL_BASED = ("model-based", "robot-model-based")


@runtime_checkable
class SessionRobot(Protocol):
    """A robot of a play session (module docstring)."""

    def act(self, team: TeamAssembly, observation: Any, mask: np.ndarray) -> int:
        """The robot's move now (a task index or WAIT), from the team's state or the robot's
        ``observation`` and action ``mask``."""
        ...

    def observe(self, before: TeamView, action: int, after: TeamView) -> None:
        """What one team step did: the state ``before``, the robot's ``action``, ``after``."""
        ...

    def judge(self, after: TeamView, unwanted: bool) -> None:
        """The verdict on a finished assembly."""
        ...


class PolicyRobot:
    """A robot policy that acts on its observation vector and mask, and learns nothing."""

    def __init__(self, policy: Policy, spec: str | None = None) -> None:
        self.policy = policy
        #: The spec it was built from (what a recording names it by).
        self.spec = policy.algorithm if spec is None else spec

    def act(self, team: TeamAssembly, observation: Any, mask: np.ndarray) -> int:
        return int(self.policy.act(observation, np.asarray(mask, dtype=bool)))

    def observe(self, before: TeamView, action: int, after: TeamView) -> None:
        return None

    def judge(self, after: TeamView, unwanted: bool) -> None:
        return None


class ModelBasedRobot:
    """The model-based robot (:mod:`hrc_asp.policies.team.model_based`): it plans on the
    team's observed state, and its posterior over the partner learns from every team step (a
    window of one step: the human's choice there, its durations and its fatigue after) and
    every verdict, as ``RobotModelBased`` learns beside its simulated partner."""

    spec = "model-based"

    def __init__(self, policy: ModelBasedRobotPolicy) -> None:
        self.policy = policy

    def act(self, team: TeamAssembly, observation: Any, mask: np.ndarray) -> int:
        mask = np.asarray(mask, dtype=bool)
        tasks = np.flatnonzero(mask[:-1])
        if not tasks.size:
            return len(mask) - 1
        action = self.policy.plan(TeamView.of(team))
        return action if mask[action] else int(tasks[0])

    def observe(self, before: TeamView, action: int, after: TeamView) -> None:
        self.policy.posterior.update(before, action, after)

    def judge(self, after: TeamView, unwanted: bool) -> None:
        self.policy.posterior.judge(after, unwanted)

    def belief(self) -> dict[str, Any]:
        """The posterior's mean of each field, its choice models and its best particle."""
        return self.policy.belief()


def model_based_policy(problem: AssemblyProblem, rules: TeamRules | None, seed: int,
                       hyperparameters: dict[str, Any] | None = None,
                       ) -> ModelBasedRobotPolicy:
    """The ``robot-model-based`` policy at its prior, built as its learner builds it (its
    generator from the learner's stream of ``seed``)."""
    hp = {**RobotModelBased.defaults, **(hyperparameters or {})}
    unknown = sorted(set(hp) - set(RobotModelBased.defaults))
    if unknown:
        raise ConfigurationError(f"model-based robot: unknown hyperparameter {unknown[0]!r} "
                                 f"(known: {', '.join(RobotModelBased.defaults)})")
    if hp["explore"]:
        raise ConfigurationError("model-based robot: 'explore' (one choice model drawn per "
                                 "assembly) is for training; a play session plans beside the "
                                 "whole posterior")
    rules = TeamRules() if rules is None else rules
    return prior_policy(problem, rules, hp, np.random.default_rng(trial_seeds(seed).learner))


def session_robot(spec: str, problem: AssemblyProblem, rules: TeamRules | None = None,
                  seed: int = 0, *, hyperparameters: dict[str, Any] | None = None,
                  ) -> SessionRobot:
    """The robot ``spec`` names, deterministic per ``seed``: ``greedy``, ``random`` (the
    learner's stream of ``seed``), ``model-based`` (with its ``hyperparameters``) or the folder
    of a saved team policy (checked against the problem's spaces)."""
    if spec in MODEL_BASED:
        return ModelBasedRobot(model_based_policy(problem, rules, seed, hyperparameters))
    if hyperparameters:
        raise ConfigurationError(f"robot {spec!r} takes no hyperparameters")
    spaces: dict[str, Any] = {}
    if spec not in ("greedy", "random"):
        env = parallel_env(problem, rules=rules)
        spaces = {"observation_space": env.observation_space("robot")["observation"],
                  "action_space": env.action_space("robot")}
    return PolicyRobot(robot_policy(spec, problem, seed, **spaces), spec)


def as_session_robot(robot: Policy | SessionRobot) -> SessionRobot:
    """``robot`` as a session robot (a policy acts on its observation and learns nothing)."""
    if isinstance(robot, Policy):
        return PolicyRobot(robot)
    if isinstance(robot, SessionRobot):
        return robot
    raise ConfigurationError(f"a session's robot is a Policy or a SessionRobot, got {robot!r}")


__all__ = ["MODEL_BASED", "ModelBasedRobot", "PolicyRobot", "SessionRobot",
           "as_session_robot", "model_based_policy", "session_robot"]
