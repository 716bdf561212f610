"""Gymnasium environment: the robot's side of the team assembly, the human played by its model."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from hrc_asp.envs.formats import not_started
from hrc_asp.envs.options import (
    RENDER_MODES,
    OwnStepLimit,
    check_robot_has_tasks,
    check_team_step_limit,
)
from hrc_asp.envs.team_env import TeamEnvBase
from hrc_asp.errors import InvalidActionError
from hrc_asp.mdp.agents import HUMAN, ROBOT
from hrc_asp.mdp.checks import action_in_range
from hrc_asp.problem.model import AssemblyProblem


class RobotAssistEnv(OwnStepLimit, TeamEnvBase, gym.Env):
    """Decide the robot's tasks while a simulated human works beside it.

    The team assembly (:class:`~hrc_asp.mdp.team.TeamAssembly`, as in
    ``hrc_asp.envs.hrc_assembly_v0``) seen by the robot alone: whenever the human is idle its
    model chooses the human's action (``HumanModel.choose``), seeing the robot's action of
    that step (``Decision.robot_plan``), and steps in which the robot could only WAIT (it is
    busy, or nothing is open to it) are played through, so each step here is a real choice
    of the robot. After a pick the robot lost to the human, the next step is the robot's new
    choice at the same instant.

    ## Action space
    ``Discrete(N + 1)``: start task ``a`` (``a < N``) or WAIT (``N``). An action outside the
    space (an integer out of range, or not an integer: see the PettingZoo environment) raises
    :class:`~hrc_asp.InvalidActionError` in both modes, as does an invalid one in ``"raise"``
    mode, before the simulated human moves.

    ## Observation space
    The robot's observation vector of the PettingZoo environment, ``Box(0, 1, (3N + 2T + 7,),
    float32)``, ``2 (K + 1)`` longer per setup attribute of ``K`` values beside the tool (see
    its docstring; both are built by
    :class:`~hrc_asp.envs.team_observation.TeamObservation`). ``observation_format``:
    ``"flat"`` (default, the vector alone; ``"box"`` is the same here), ``"dict"``
    (``{"observation", "action_mask"}``, int8 mask), ``"tianshou"`` (``{"obs", "mask"}``, bool
    mask) or ``"rllib"`` (``{"observations", "action_mask"}``, int8 mask).

    ## Action mask
    ``info["action_mask"]`` (bool, N + 1) at reset and after every step, the same as
    :meth:`action_masks` (sb3-contrib's convention) and as the mask of a Dict observation.
    While the episode runs it marks the robot's valid actions; on the last step (terminated or
    truncated) every action is marked valid, so a masked sampler never meets an empty mask
    (the convention of every environment of :mod:`hrc_asp.envs`).

    ## Rewards
    The team reward: eq. 16 on the makespan at the end, -1 if the human judges the finished
    assembly unwanted (its preference rules read on the team's start order, as in the
    PettingZoo environment); ``invalid_penalty`` (-1) for an invalid action in ``"penalize"``
    mode.

    ## Episode end
    Terminated when every task is finished; truncated after ``max_steps`` team steps (default
    ``10 N``; ``spec.max_episode_steps`` says so, without a ``TimeLimit`` wrapper). ``step()``
    or :meth:`action_masks` before the first ``reset()`` raise Gymnasium's
    :class:`~gymnasium.error.ResetNeeded` (also an ``InvalidActionError``).

    ## Info
    The robot's info of the PettingZoo environment, the same keys of fixed shapes at reset and
    every step: ``action_mask``, ``finished``, ``tasks_done``, ``makespan``, ``peak_fatigue``,
    ``unwanted`` (judged only when finished: False for an episode truncated unfinished, which
    is neither wanted nor unwanted), ``conflicts``, ``invalid_actions``. The ragged results are
    :meth:`schedule` and :meth:`sequence` (until the next reset), and with ``ragged_info=True``
    also the last info's ``schedule`` and ``sequence``.

    ## Rendering
    ``render_mode`` ``"ansi"`` (text Gantt chart), ``"human"`` (printed after every team step)
    or ``"rgb_array"`` (its picture, frames of one size).

    ## Arguments
    Those of the PettingZoo environment (``problem``, ``human_model``, ``human_options``,
    ``rules``, ``invalid_action``, ``invalid_penalty``, ``observation_format``,
    ``ragged_info``, ``render_mode``), with the step limit ``max_steps`` (Gymnasium's name)
    instead of ``max_cycles``. The eq. 16 normalizer is the team's own (:attr:`normalizer`).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": RENDER_MODES, "render_fps": 2}

    def __init__(self, problem: AssemblyProblem | str = "airplane", *,
                 max_steps: int | None = None, **options: Any) -> None:
        super().__init__(problem, "flat", **options)
        check_robot_has_tasks(self.problem)
        self.max_steps = check_team_step_limit(max_steps, self.problem.n_tasks, "max_steps")
        self.observation_space = self._space
        self.action_space = self._action_space
        self._penalize = self.invalid_action == "penalize"
        self._running = False  # an episode runs (reset, and its last step not taken)
        self._mask: np.ndarray | None = None

    def action_masks(self) -> np.ndarray:
        """The robot's valid actions now, as booleans (all True after the last step)."""
        if self._mask is None:
            raise not_started("action_masks()")
        return self._mask.copy()

    def _output(self):
        """The robot's observation now, and its info with the bool mask (only the robot's
        outputs are built: the human's are never seen here)."""
        observation, info = self._view.output(ROBOT, np.bool_, self._last, self.ragged_info,
                                              self._keys)
        self._mask = info["action_mask"].copy()
        return observation, info

    def _team_step(self, robot_action: int) -> tuple[float, bool, bool]:
        """One team step, the human played by its model; the robot's reward (with its
        invalid penalty), terminated, truncated. ``robot_action`` is a checked int."""
        team = self.team
        human_action = team.simulated_human_action(robot_action)  # the robot acted first
        if type(human_action) is not int or not 0 <= human_action <= team.wait:
            human_action = action_in_range(human_action, team.wait + 1, HUMAN)
        reward, terminated = team.step({ROBOT: robot_action, HUMAN: human_action},
                                       penalize=self._penalize)
        self._steps += 1
        truncated = not terminated and self._steps >= self.max_steps
        if terminated or truncated:
            self._last = True
            self._running = False
        if self.render_mode == "human":
            self.render()
        reward = float(reward)
        if ROBOT in team.invalid_agents:
            reward += self.invalid_penalty
        return reward, terminated, truncated

    def _play_through(self, reward: float, terminated: bool = False, truncated: bool = False,
                      ) -> tuple[float, bool, bool]:
        """Step the team while the robot can only WAIT; the summed reward and the episode's
        end."""
        team = self.team
        wait = team.wait
        while self._running and not team.task_mask(ROBOT):
            step_reward, terminated, truncated = self._team_step(wait)
            reward += step_reward
        return reward, terminated, truncated

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._rng = np.random.default_rng(seed)  # the team's generator drives it all
        self.team.reset(self._rng)
        self._steps = 0
        self._running, self._last = True, False
        if self.render_mode == "human":
            self.render()
        self._play_through(0.0)
        if not self._running:
            raise RuntimeError(f"{self.problem.name}: the simulated human finished the assembly "
                               "before the robot could start any task; there is no decision "
                               "for the robot to learn")
        return self._output()

    def step(self, action: int):
        if not self._running:
            if self._mask is None:
                raise not_started("step()")
            raise InvalidActionError("the episode has ended; call reset() before step()")
        team = self.team
        # Checked before the human moves (a Python int in range skips the call, for speed).
        if type(action) is not int or not 0 <= action <= team.wait:
            action = action_in_range(action, team.wait + 1, ROBOT)
        if not self._penalize and not team.mask_bits(ROBOT) >> action & 1:  # is_valid
            raise InvalidActionError(team.why_invalid(ROBOT, action))
        reward, terminated, truncated = self._play_through(*self._team_step(action))
        observation, info = self._output()
        return observation, reward, terminated, truncated, info
