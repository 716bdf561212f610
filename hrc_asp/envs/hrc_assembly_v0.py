"""PettingZoo environment: a robot and a human assemble together in continuous time.

``env()`` gives the AEC version, ``parallel_env()`` the Parallel one; ``raw_env`` is the
Parallel class itself. The dynamics are :class:`hrc_asp.mdp.team.TeamAssembly`.

## Agents
``robot`` and ``human``. Both stay in the episode until it ends; at every step both act.

## Action space
``Discrete(N + 1)`` for each agent: action ``a < N`` starts the ``a``-th task of the problem
file, ``N`` is WAIT. A busy agent can only WAIT; an idle agent may WAIT while some task is in
progress. When nothing is in progress, an idle agent that can start a task must start one,
so the team never stalls. If both pick the same task the human gets it and the robot waits.
What an invalid action does is ``invalid_action``: ``"penalize"`` (the default: the agent
waits this step and is rewarded ``invalid_penalty``, -1; PettingZoo's seed tests send
unmasked random actions) or ``"raise"`` (:class:`~hrc_asp.InvalidActionError` naming the
agent and the reason, a guard for masked learners). An action outside the space raises
in both modes, before anything changes: an integer out of range, or a value that is not
an integer (a float, string, ``None``, bool or array; Python and NumPy integers and 0-d
integer arrays are integers). ``step`` takes a dict; a missing agent waits.

## Observation space
``Dict({"observation": Box(0, 1, (3N + 2T + 7,)), "action_mask": Box(0, 1, (N + 1,), int8)})``
(PettingZoo's masking convention) with ``T`` tools. The observation holds, in order: the
finished tasks (N), the tasks the other agent is doing (N), the agent's own tool and the
other's (one-hot, T + 1 each, index 0 = none), the other agent's remaining time, a 1 for the
human (so one shared policy can play both), the human's fatigue, the last task started
(one-hot, N + 1, index 0 = none) and the clock. Times are divided by the sum of all tasks'
longer base times and clipped at 1; fatigue is clipped to [0, 1]. An agent's own task is not
in its observation (a busy agent can only WAIT).

## Rewards
One team reward for both agents, only at the end: eq. 16 on the makespan, -1 if the human
model judges the assembly unwanted (its preference rules, and for the fatigued human also a
fatigue limit). The normalizer's history persists across episodes.

## Episode end
Terminated for both when every task is finished (at most N steps with valid actions: each
step ends with a completion); truncated after ``max_steps`` steps (default ``10 N``), a guard
against invalid actions in ``"penalize"`` mode.

## Info
At the end, for both agents: ``makespan``, ``schedule`` (each agent's ``(task id, start,
end)`` list), ``sequence`` (task ids in start order), ``peak_fatigue``, ``unwanted``,
``finished``, ``conflicts`` (times both picked the same task) and ``invalid_actions`` per
agent.

## Arguments
``problem`` (name, path or object; default ``"airplane"``), ``human_model`` (a registered
name, an entry-point name, ``module:Class``, a class, or an instance for this problem, which
each environment copies; default: the problem's ``[human] model``), ``human_options`` (the
model's parameters), ``stochastic``, ``invalid_action``, ``invalid_penalty``, ``max_steps``,
``normalizer``, ``render_mode`` (``"ansi"`` text Gantt chart, ``"rgb_array"`` picture).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from hrc_asp.envs.options import (
    check_invalid_action,
    check_invalid_penalty,
    check_max_steps,
    check_render_mode,
    human_for,
)
from hrc_asp.errors import InvalidActionError
from hrc_asp.humans import HumanModel
from hrc_asp.mdp.checks import action_index
from hrc_asp.mdp.reward import RewardNormalizer
from hrc_asp.mdp.team import AGENTS, HUMAN, ROBOT, TeamAssembly
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem

#: What ``invalid_action`` may be: take the action as WAIT and penalize it, or raise.
INVALID_ACTION_MODES = ("penalize", "raise")


def env(**kwargs: Any):
    """The AEC environment (PettingZoo's order-enforcing conversion of the Parallel one)."""
    return parallel_to_aec(raw_env(**kwargs))


def parallel_env(**kwargs: Any) -> raw_env:
    """The Parallel environment."""
    return raw_env(**kwargs)


class raw_env(ParallelEnv):  # lower case: PettingZoo's naming convention
    """A robot and a simulated human share an assembly; see the module docstring."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "hrc_assembly_v0",
        "render_modes": ["ansi", "rgb_array"],
        "is_parallelizable": True,
        "render_fps": 2,
    }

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
        render_mode: str | None = None,
    ) -> None:
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.invalid_action = check_invalid_action(invalid_action, INVALID_ACTION_MODES)
        self.invalid_penalty = check_invalid_penalty(invalid_penalty)
        self.problem = load_problem(problem)
        human = human_for(self.problem, human_model, human_options)
        self.team = TeamAssembly(self.problem, human, stochastic=stochastic,
                                 normalizer=normalizer)
        n, tools = self.problem.n_tasks, self.problem.n_tools
        self.max_steps = check_max_steps(max_steps, n)
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._size = 3 * n + 2 * tools + 7
        self._time_scale = float(sum(max(h, r) for h, r in
                                     zip(self.problem.base_times, self.problem.robot_times,
                                         strict=True)))
        self._steps = 0
        self._rng = np.random.default_rng()
        self._space = spaces.Dict({
            "observation": spaces.Box(0.0, 1.0, (self._size,), dtype=np.float32),
            "action_mask": spaces.Box(0, 1, (n + 1,), dtype=np.int8),
        })
        self._action_space = spaces.Discrete(n + 1)
        self.state_space = spaces.Box(0.0, 1.0, (2 * self._size,), dtype=np.float32)

    @property
    def human(self) -> HumanModel:
        return self.team.human

    @property
    def normalizer(self) -> RewardNormalizer:
        return self.team.normalizer

    def observation_space(self, agent: str) -> spaces.Space:
        """The same space object for both agents (SuperSuit's vector envs need them equal)."""
        return self._space

    def action_space(self, agent: str) -> spaces.Space:
        return self._action_space

    # ------------------------------------------------------------------ observations
    def observe_agent(self, agent: str) -> dict[str, np.ndarray]:
        """The agent's observation now (a fresh array)."""
        team = self.team
        n, tools = self.problem.n_tasks, self.problem.n_tools
        other = HUMAN if agent == ROBOT else ROBOT
        vector = np.zeros(self._size, dtype=np.float32)
        for a in range(n):
            vector[a] = team.done_mask >> a & 1
        work = team.running.get(other)
        if work is not None:
            vector[n + work.action] = 1.0
        k = 2 * n
        vector[k + team.tools[agent]] = 1.0
        k += tools + 1
        vector[k + team.tools[other]] = 1.0
        k += tools + 1
        if work is not None:
            vector[k] = min(1.0, (work.end - team.clock) / self._time_scale)
        vector[k + 1] = 1.0 if agent == HUMAN else 0.0
        vector[k + 2] = min(1.0, max(0.0, team.human.fatigue))
        last = team.works[-1].action + 1 if team.works else 0
        vector[k + 3 + last] = 1.0
        vector[k + 4 + n] = min(1.0, team.clock / self._time_scale)
        return {"observation": vector, "action_mask": team.action_mask(agent).astype(np.int8)}

    def _observations(self) -> dict[str, dict[str, np.ndarray]]:
        return {agent: self.observe_agent(agent) for agent in self.possible_agents}

    # ------------------------------------------------------------------ PettingZoo API
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.team.reset(self._rng)
        self.agents = list(self.possible_agents)
        self._steps = 0
        return self._observations(), {agent: {} for agent in self.agents}

    def step(self, actions: dict[str, int]):
        if not self.agents:
            raise InvalidActionError("the episode has ended; call reset() before step()")
        if type(actions) is not dict and not isinstance(actions, Mapping):
            raise InvalidActionError(f"actions must be a dict of agent -> action, got "
                                     f"{actions!r}")
        n = self.problem.n_tasks
        checked: dict[str, int] = {}
        for agent, action in actions.items():
            if agent not in self.possible_agents:
                raise InvalidActionError(f"unknown agent {agent!r} (agents: "
                                         f"{', '.join(self.agents)})")
            index = action if type(action) is int else action_index(action, n + 1, agent)
            if not 0 <= index <= n:
                raise InvalidActionError(f"{agent}: action {index} is outside Discrete({n + 1})")
            checked[agent] = index
        reward, finished = self.team.step(checked, penalize=self.invalid_action == "penalize")
        self._steps += 1
        truncated = not finished and self._steps >= self.max_steps
        observations = self._observations()
        rewards = {agent: float(reward) for agent in self.agents}
        for agent in self.team.invalid_agents:
            rewards[agent] += self.invalid_penalty
        terminations = {agent: finished for agent in self.agents}
        truncations = {agent: truncated for agent in self.agents}
        infos: dict[str, dict[str, Any]] = {agent: {} for agent in self.agents}
        if finished or truncated:
            summary = self.team.summary()
            infos = {agent: dict(summary) for agent in self.agents}
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self) -> str | np.ndarray | None:
        """A text Gantt chart (``ansi``) or its picture (``rgb_array``) of the schedule so far."""
        from hrc_asp.envs.gantt import gantt_rgb, gantt_text

        team = self.team
        schedule = team.schedule()
        if self.render_mode == "rgb_array":
            return gantt_rgb(schedule, f"{self.problem.name}: clock {team.clock:.1f} t.u.",
                             team.clock if team.finished else None)
        if self.render_mode == "ansi":
            ids = self.problem.task_ids
            running = {agent: ids[w.action] for agent, w in team.running.items()}
            head = (f"{self.problem.name}: clock {team.clock:.1f} t.u., "
                    f"{team.done_mask.bit_count()}/{self.problem.n_tasks} tasks finished, "
                    f"human fatigue {team.human.fatigue:.2f}")
            if team.finished:
                head += ", " + ("UNWANTED" if team.unwanted else "wanted")
            return head + "\n" + gantt_text(schedule, team.clock, running=running)
        return None

    def close(self) -> None:
        return None

    def state(self) -> np.ndarray:
        """The robot's and the human's observations side by side (for centralized critics)."""
        return np.concatenate([self.observe_agent(a)["observation"] for a in self.possible_agents])
