"""Gymnasium environment: the robot's side of the team assembly, the human played by its model."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hrc_asp.envs.formats import (
    ObservationPacker,
    check_observation_format,
    not_started,
    observation_space_for,
)
from hrc_asp.envs.hrc_assembly_v0 import raw_env
from hrc_asp.envs.options import RENDER_MODES, OwnStepLimit, check_robot_has_tasks
from hrc_asp.errors import InvalidActionError
from hrc_asp.humans import HumanModel
from hrc_asp.mdp.checks import action_index
from hrc_asp.mdp.reward import RewardNormalizer
from hrc_asp.mdp.team import HUMAN, ROBOT
from hrc_asp.problem.model import AssemblyProblem


class RobotAssistEnv(OwnStepLimit, gym.Env):
    """Decide the robot's tasks while a simulated human works beside it.

    The team assembly of ``hrc_asp.envs.hrc_assembly_v0`` seen by the robot alone: whenever
    the human is idle its model chooses the human's action (``HumanModel.choose``), seeing
    the robot's action of that step (``Decision.robot_plan``), and steps in which the robot
    could only WAIT (it is busy, or nothing is open to it) are played through, so each step
    here is a real choice of the robot. After a pick the robot lost to the human, the next
    step is the robot's new choice at the same instant.

    ## Action space
    ``Discrete(N + 1)``: start task ``a`` (``a < N``) or WAIT (``N``). An action outside the
    space (an integer out of range, or not an integer: see the PettingZoo environment) raises
    :class:`~hrc_asp.InvalidActionError` in both modes, as does an invalid one in ``"raise"``
    mode, before the simulated human moves.

    ## Observation space
    The robot's observation vector of the PettingZoo environment, ``Box(0, 1, (3N + 2T + 7,),
    float32)`` (see its docstring). ``observation_format``: ``"flat"`` (default, the vector
    alone; ``"box"`` is the same here), ``"dict"`` (``{"observation", "action_mask"}``, int8
    mask), ``"tianshou"`` (``{"obs", "mask"}``, bool mask) or ``"rllib"``
    (``{"observations", "action_mask"}``, int8 mask); ``dict_observation=True`` is the older
    spelling of ``"dict"``.

    ## Action mask
    ``info["action_mask"]`` (bool, N + 1) at reset and after every step, the same as
    :meth:`action_masks` (sb3-contrib's convention) and as the mask of a Dict observation.
    While the episode runs it marks the robot's valid actions; on the last step (terminated or
    truncated) every action is marked valid, so a masked sampler never meets an empty mask
    (the convention of every environment of :mod:`hrc_asp.envs`).

    ## Rewards
    The team reward: eq. 16 on the makespan at the end, -1 if the human judges the assembly
    unwanted; ``invalid_penalty`` (-1) for an invalid action in ``"penalize"`` mode.

    ## Episode end
    Terminated when every task is finished; truncated after ``max_steps`` team steps (default
    ``10 N``; ``spec.max_episode_steps`` says so, without a ``TimeLimit`` wrapper). ``step()``
    or :meth:`action_masks` before the first ``reset()`` raise Gymnasium's
    :class:`~gymnasium.error.ResetNeeded` (also an ``InvalidActionError``).

    ## Info
    The robot's info of the PettingZoo environment, the same keys of fixed shapes at reset and
    every step: ``action_mask``, ``finished``, ``tasks_done``, ``makespan``, ``peak_fatigue``,
    ``unwanted``, ``conflicts``, ``invalid_actions``. The ragged results are
    :meth:`schedule` and :meth:`sequence` (until the next reset), and with ``ragged_info=True``
    also the last info's ``schedule`` and ``sequence``.

    ## Rendering
    ``render_mode`` ``"ansi"`` (text Gantt chart), ``"human"`` (printed after every team step)
    or ``"rgb_array"`` (its picture, frames of one size).

    ## Arguments
    Those of the PettingZoo environment (``problem``, ``human_model``, ``human_options``,
    ``stochastic``, ``invalid_action``, ``invalid_penalty``, ``max_steps``, ``ragged_info``,
    ``normalizer``, ``render_mode``, ``conflict_rule``, ``fatigue_constraint``),
    ``observation_format`` and ``dict_observation``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": RENDER_MODES, "render_fps": 2}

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
        observation_format: str | None = None,
        dict_observation: bool | None = None,
        ragged_info: bool = False,
        render_mode: str | None = None,
        conflict_rule: str = "redecide",
        fatigue_constraint: bool = False,
    ) -> None:
        self.observation_format = check_observation_format(observation_format,
                                                           dict_observation, "flat")
        self.team_env = raw_env(problem, human_model=human_model, human_options=human_options,
                                stochastic=stochastic, invalid_action=invalid_action,
                                invalid_penalty=invalid_penalty, max_steps=max_steps,
                                ragged_info=ragged_info, normalizer=normalizer,
                                render_mode=render_mode, conflict_rule=conflict_rule,
                                fatigue_constraint=fatigue_constraint)
        self.problem = self.team_env.problem
        check_robot_has_tasks(self.problem)
        self.max_steps = self.team_env.max_steps
        self.render_mode = render_mode
        self.dict_observation = self.observation_format == "dict"
        n = self.problem.n_tasks
        vector = self.team_env.observation_space(ROBOT)["observation"]
        self.observation_space = observation_space_for(self.observation_format, vector, n + 1)
        self._pack = ObservationPacker(self.observation_format)
        self.action_space = spaces.Discrete(n + 1)
        self._mask: np.ndarray | None = None

    @property
    def team(self):
        return self.team_env.team

    @property
    def invalid_action(self) -> str:
        """What an invalid action does: ``"penalize"`` or ``"raise"`` (see the class)."""
        return self.team_env.invalid_action

    @property
    def human(self) -> HumanModel:
        return self.team_env.human

    def action_masks(self) -> np.ndarray:
        """The robot's valid actions now, as booleans (all True after the last step)."""
        if self._mask is None:
            raise not_started("action_masks()")
        return self._mask.copy()

    def schedule(self) -> dict[str, list[tuple[int, float, float]]]:
        """Each agent's tasks so far as ``(task id, start, end)`` (valid until the next reset)."""
        return self.team_env.schedule()

    def sequence(self) -> list[int]:
        """The task ids started so far, in start order (valid until the next reset)."""
        return self.team_env.sequence()

    def _output(self):
        """The robot's observation now, and its info with the bool mask (only the robot's
        outputs are built: the human's are never seen here)."""
        vector, info = self.team_env.agent_output(ROBOT, np.bool_)
        mask = info["action_mask"]
        self._mask = mask.copy()
        return self._pack(vector, mask), info

    def _team_step(self, robot_action: int) -> tuple[float, bool, bool]:
        """One team step, the human played by its model; the robot's reward (with its
        invalid penalty), terminated, truncated. ``robot_action`` is a checked int."""
        env = self.team_env
        team = env.team
        human_action = team.simulated_human_action(robot_action)  # the robot acted first
        actions = {ROBOT: robot_action, HUMAN: human_action}
        if type(human_action) is int and 0 <= human_action <= team.wait:
            reward, terminated, truncated = env.step_checked(actions)
        else:  # the PettingZoo environment's checks and errors
            reward, terminated, truncated = env.step_team(actions)
        if ROBOT in team.invalid_agents:
            reward += env.invalid_penalty
        return reward, terminated, truncated

    def _play_through(self, reward: float, terminated: bool = False, truncated: bool = False,
                      ) -> tuple[float, bool, bool]:
        """Step the team while the robot can only WAIT; the summed reward and the episode's
        end."""
        env = self.team_env
        team = env.team
        wait = team.wait
        while env.agents and not team.task_mask(ROBOT):
            step_reward, terminated, truncated = self._team_step(wait)
            reward += step_reward
        return reward, terminated, truncated

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.team_env.reset_team(seed=seed)  # its generator drives it all
        self._play_through(0.0)
        if not self.team_env.agents:
            raise RuntimeError(f"{self.problem.name}: the simulated human finished the assembly "
                               "before the robot could start any task; there is no decision "
                               "for the robot to learn")
        return self._output()

    def step(self, action: int):
        env = self.team_env
        if not env.agents:
            if self._mask is None:
                raise not_started("step()")
            raise InvalidActionError("the episode has ended; call reset() before step()")
        n = self.problem.n_tasks
        action = action_index(action, n + 1, ROBOT)  # checked before the human moves
        if not 0 <= action <= n:
            raise InvalidActionError(f"{ROBOT}: action {action} is outside Discrete({n + 1})")
        if env.invalid_action == "raise" and not self.team.is_valid(ROBOT, action):
            raise InvalidActionError(self.team.why_invalid(ROBOT, action))
        reward, terminated, truncated = self._play_through(*self._team_step(action))
        observation, info = self._output()
        return observation, float(reward), terminated, truncated, info

    def render(self):
        return self.team_env.render()
