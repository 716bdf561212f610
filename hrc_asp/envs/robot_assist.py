"""Gymnasium environment: the robot's side of the team assembly, the human played by its model."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hrc_asp.envs.hrc_assembly_v0 import raw_env
from hrc_asp.envs.options import check_robot_has_tasks
from hrc_asp.errors import InvalidActionError
from hrc_asp.humans import HumanModel
from hrc_asp.mdp.checks import action_index
from hrc_asp.mdp.reward import RewardNormalizer
from hrc_asp.mdp.team import HUMAN, ROBOT
from hrc_asp.problem.model import AssemblyProblem


class RobotAssistEnv(gym.Env):
    """Decide the robot's tasks while a simulated human works beside it.

    The team assembly of ``hrc_asp.envs.hrc_assembly_v0`` seen by the robot alone: at every
    decision the human model chooses the human's action (``HumanModel.choose``), and steps in
    which the robot could only WAIT (it is busy, or nothing is open to it) are played through,
    so each step here is a real choice of the robot.

    ## Action space
    ``Discrete(N + 1)``: start task ``a`` (``a < N``) or WAIT (``N``). The valid actions are in
    ``info["action_mask"]`` and :meth:`action_masks` (sb3-contrib's convention), and, with
    ``dict_observation=True``, in the observation. An action outside the space (an integer
    out of range, or not an integer: see the PettingZoo environment) raises
    :class:`~hrc_asp.InvalidActionError` in both modes, as does an invalid one in ``"raise"``
    mode, before the simulated human moves.

    ## Observation space
    The robot's observation vector of the PettingZoo environment, ``Box(0, 1, (3N + 2T + 7,))``
    (see its docstring); with ``dict_observation=True`` a ``Dict`` with ``"action_mask"``.

    ## Rewards
    The team reward: eq. 16 on the makespan at the end, -1 if the human judges the assembly
    unwanted; ``invalid_penalty`` (-1) for an invalid action in ``"penalize"`` mode.

    ## Episode end
    Terminated when every task is finished; truncated after ``max_steps`` team steps.
    The last info holds ``makespan``, ``schedule``, ``sequence``, ``peak_fatigue``,
    ``unwanted``, ``finished``, ``conflicts`` and ``invalid_actions``.

    ## Arguments
    Those of the PettingZoo environment (``problem``, ``human_model``, ``human_options``,
    ``stochastic``, ``invalid_action``, ``invalid_penalty``, ``max_steps``, ``normalizer``,
    ``render_mode``), and ``dict_observation``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["ansi", "rgb_array"], "render_fps": 2}

    def __init__(
        self,
        problem: AssemblyProblem | str = "airplane",
        *,
        human_model: str | type[HumanModel] | HumanModel | None = None,
        human_options: dict[str, Any] | None = None,
        stochastic: bool = False,
        invalid_action: str = "penalize",
        invalid_penalty: float = -1.0,
        max_steps: int | None = None,
        normalizer: RewardNormalizer | None = None,
        dict_observation: bool = False,
        render_mode: str | None = None,
    ) -> None:
        self.team_env = raw_env(problem, human_model=human_model, human_options=human_options,
                                stochastic=stochastic, invalid_action=invalid_action,
                                invalid_penalty=invalid_penalty, max_steps=max_steps,
                                normalizer=normalizer, render_mode=render_mode)
        self.problem = self.team_env.problem
        check_robot_has_tasks(self.problem)
        self.render_mode = render_mode
        self.dict_observation = bool(dict_observation)
        space = self.team_env.observation_space(ROBOT)
        self.observation_space = space if self.dict_observation else space["observation"]
        self.action_space = spaces.Discrete(self.problem.n_tasks + 1)
        self._last: dict[str, np.ndarray] = {}

    @property
    def team(self):
        return self.team_env.team

    @property
    def human(self) -> HumanModel:
        return self.team_env.human

    def action_masks(self) -> np.ndarray:
        """The robot's valid actions now, as booleans."""
        return self._last["action_mask"].astype(bool)

    def _output(self, observation: dict[str, np.ndarray]):
        """The observation to return (the arrays are fresh; the mask is kept, read-only)."""
        self._last = observation
        observation["action_mask"].setflags(write=False)
        if self.dict_observation:
            return {"observation": observation["observation"],
                    "action_mask": observation["action_mask"].copy()}
        return observation["observation"]

    def _play_through(self, observations, reward: float, info: dict[str, Any]):
        """Step the team while the robot can only WAIT; return the robot's next outputs."""
        env = self.team_env
        terminated = truncated = False
        while env.agents:
            mask = observations[ROBOT]["action_mask"]
            if mask[:-1].any():
                break
            observations, rewards, terms, truncs, infos = env.step(
                {ROBOT: self.problem.n_tasks, HUMAN: self.human.choose(self.team.decision())})
            reward += rewards[ROBOT]
            terminated, truncated = terms[ROBOT], truncs[ROBOT]
            info = infos[ROBOT]
        return observations, reward, terminated, truncated, info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        observations, _ = self.team_env.reset(seed=seed)  # its generator drives human and times
        observations, _, _, _, info = self._play_through(observations, 0.0, {})
        if not self.team_env.agents:
            raise RuntimeError(f"{self.problem.name}: the simulated human finished the assembly "
                               "before the robot could start any task; there is no decision "
                               "for the robot to learn")
        info = dict(info)
        info["action_mask"] = observations[ROBOT]["action_mask"].astype(bool)
        return self._output(observations[ROBOT]), info

    def step(self, action: int):
        env = self.team_env
        if not env.agents:
            raise InvalidActionError("the episode has ended; call reset() before step()")
        n = self.problem.n_tasks
        action = action_index(action, n + 1, ROBOT)  # checked before the human moves
        if not 0 <= action <= n:
            raise InvalidActionError(f"{ROBOT}: action {action} is outside Discrete({n + 1})")
        if env.invalid_action == "raise" and not self.team.is_valid(ROBOT, action):
            raise InvalidActionError(self.team.why_invalid(ROBOT, action))
        human_action = self.human.choose(self.team.decision())
        observations, rewards, terms, truncs, infos = env.step({ROBOT: action,
                                                               HUMAN: human_action})
        reward, terminated, truncated = rewards[ROBOT], terms[ROBOT], truncs[ROBOT]
        info = infos[ROBOT]
        if not (terminated or truncated):
            observations, reward, terminated, truncated, info = self._play_through(
                observations, reward, info)
        info = dict(info)
        info["action_mask"] = observations[ROBOT]["action_mask"].astype(bool)
        return self._output(observations[ROBOT]), float(reward), terminated, truncated, info

    def render(self):
        return self.team_env.render()
