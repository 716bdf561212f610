"""PettingZoo environment: a robot and a human assemble together in continuous time.

``env()`` gives the AEC version, ``parallel_env()`` the Parallel one; ``raw_env`` is the
Parallel class itself. The dynamics are :class:`hrc_asp.mdp.team.TeamAssembly`.

## Agents
``robot`` and ``human``. Both stay in the episode until it ends; at every step both act.

## Action space
``Discrete(N + 1)`` for each agent: action ``a < N`` starts the ``a``-th task of the problem
file, ``N`` is WAIT. A busy agent can only WAIT; an idle agent may WAIT while some task is in
progress. When nothing is in progress, an idle agent that can start a task must start one,
so the team never stalls. If both pick the same task the human gets it, and the robot
decides again at the same instant: the next step keeps the clock where it is and asks the
robot alone (the human is then busy), unless the robot has nothing else it could start
(``conflict_rule="wait"``: the robot waits for the next completion, the first version's
rule).
What an invalid action does is ``invalid_action``: ``"penalize"`` (the default: the agent
waits this step and is rewarded ``invalid_penalty``, -1; PettingZoo's seed tests send
unmasked random actions) or ``"raise"`` (:class:`~hrc_asp.InvalidActionError` naming the
agent and the reason, a guard for masked learners). An action outside the space raises
in both modes, before anything changes: an integer out of range, or a value that is not
an integer (a float, string, ``None``, bool or array; Python and NumPy integers and 0-d
integer arrays are integers). ``step`` takes a dict; a missing agent waits.

## Observation space
The observation vector ``Box(0, 1, (3N + 2T + 7,), float32)`` with ``T`` tools holds, in order:
the finished tasks (N), the tasks the other agent is doing (N), the agent's own tool and the
other's (one-hot, T + 1 each, index 0 = none), the other agent's remaining time, a 1 for the
human (so one shared policy can play both), the human's fatigue, the last task started
(one-hot, N + 1, index 0 = none) and the clock. Times are divided by the sum of all tasks'
longer base times and clipped at 1; fatigue is clipped to [0, 1]. An agent's own task is not
in its observation (a busy agent can only WAIT). ``observation_format`` says how the vector
and the action mask are handed out (the same space object for both agents):

* ``"dict"`` (default): ``Dict({"observation": vector, "action_mask": Box(0, 1, (N + 1,),
  int8)})``, PettingZoo's masking convention (Tianshou's ``PettingZooEnv`` reads it);
* ``"flat"``: the vector alone, the mask in the info and :meth:`raw_env.action_mask`
  (SuperSuit's ``flatten_v0``, ``dtype_v0``, ``pad_observations_v0``, ``black_death_v3``;
  RLlib's default model); ``"box"`` is the same here (the vector is a ``Box`` already; it
  one-hot encodes the single-agent environment's ``MultiDiscrete`` state);
* ``"tianshou"``: ``Dict({"obs": vector, "mask": Box(0, 1, (N + 1,), bool)})``;
* ``"rllib"``: ``Dict({"observations": vector, "action_mask": Box(0, 1, (N + 1,),
  int8)})``, the keys of RLlib's action-masking module (its logarithm of the mask turns the
  0/1 integers into 0 and -inf).

``observation_spaces`` and ``action_spaces`` are the per-agent dicts; ``state()`` is both
vectors side by side (``state_space``).

## Action mask
Each agent's info holds ``action_mask`` (int8 0/1, N + 1: PettingZoo's convention, which
Gymnasium's ``action_space(agent).sample(mask=...)`` takes) at reset and after every step, the
same as the mask of a Dict observation and as :meth:`raw_env.action_mask` (bool). While the
episode runs it marks the agent's valid actions. On the last step (terminated or truncated)
every action is marked valid: nothing is done with the next action, so a masked sampler never
meets an empty mask (the convention of every environment of :mod:`hrc_asp.envs`). A learner
that bootstraps from a truncated last step (``max_cycles`` below what the episode needs)
should not take its maximum over that mask.

## Rewards
One team reward for both agents, only at the end: eq. 16 on the makespan, -1 if the human
model judges the assembly unwanted (its preference rules, and for the fatigued human also a
fatigue limit). The normalizer's history persists across episodes.

## Episode end
Terminated for both when every task is finished (with valid actions at most N steps that
end with a completion, plus the picks the robot lost and decides again and the rests the
fatigue constraint forces); truncated after ``max_cycles`` steps (default ``10 N``; below
N an episode is cut off before it can finish), a guard against invalid actions in
``"penalize"`` mode. ``step()`` before the first ``reset()`` raises Gymnasium's
:class:`~gymnasium.error.ResetNeeded` (also an ``InvalidActionError``); after the end it raises
``InvalidActionError`` ("the episode has ended").

## Info
Each agent's info has the same keys, of fixed shapes, at reset and after every step (replay
buffers that store infos need that): ``action_mask``, ``finished``, ``tasks_done`` (int),
``makespan`` (the clock so far), ``peak_fatigue``, ``unwanted`` (the human model's verdict:
False until the end), ``conflicts`` (times both picked the same task) and ``invalid_actions``
(``{"robot": int, "human": int}``). The ragged results are methods, valid until the next
reset: :meth:`raw_env.schedule` (each agent's ``(task id, start, end)`` list) and
:meth:`raw_env.sequence` (task ids in start order); with ``ragged_info=True`` the last infos
also hold them as ``schedule`` and ``sequence``.

## Rendering
``render_mode`` ``"ansi"`` (a text Gantt chart), ``"human"`` (that text printed at reset and
after every step; :meth:`raw_env.render` prints it and returns None) or ``"rgb_array"`` (its
picture, an ``(H, W, 3)`` uint8 frame of the same size for every call).

## Arguments
``problem`` (name, path or object; default ``"airplane"``; the only positional argument:
``env("airplane")``), ``human_model`` (a registered name, an entry-point name,
``module:Class``, a class, or an instance for this problem, which each environment copies;
default: the problem's ``[human] model``), ``human_options`` (the model's parameters),
``stochastic``, ``invalid_action``, ``invalid_penalty``, ``max_cycles`` (``max_steps`` is its
older name), ``observation_format``, ``ragged_info``, ``normalizer``, ``render_mode``,
``conflict_rule`` (``"redecide"``, the default: the robot that lost a pick decides again at the
same instant; ``"wait"``: it waits for the next completion) and ``fatigue_constraint`` (the
human may not start a task that would take it over its fatigue limit; see
:mod:`hrc_asp.mdp.team` for the rest this can force).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from hrc_asp.envs.formats import (
    ObservationPacker,
    check_observation_format,
    not_started,
    observation_space_for,
)
from hrc_asp.envs.options import (
    RENDER_MODES,
    check_invalid_action,
    check_invalid_penalty,
    check_max_cycles,
    check_render_mode,
    human_for,
)
from hrc_asp.errors import InvalidActionError
from hrc_asp.humans import HumanModel
from hrc_asp.mdp.cache import remember
from hrc_asp.mdp.checks import action_index
from hrc_asp.mdp.reward import RewardNormalizer
from hrc_asp.mdp.team import AGENTS, HUMAN, ROBOT, TeamAssembly
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem

#: What ``invalid_action`` may be: take the action as WAIT and penalize it, or raise.
INVALID_ACTION_MODES = ("penalize", "raise")


def env(*args: Any, **kwargs: Any):
    """The AEC environment (PettingZoo's order-enforcing conversion of the Parallel one)."""
    return parallel_to_aec(raw_env(*args, **kwargs))


def parallel_env(*args: Any, **kwargs: Any) -> raw_env:
    """The Parallel environment."""
    return raw_env(*args, **kwargs)


class raw_env(ParallelEnv):  # lower case: PettingZoo's naming convention
    """A robot and a simulated human share an assembly; see the module docstring."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "hrc_assembly_v0",
        "render_modes": RENDER_MODES,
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
        max_cycles: int | None = None,
        max_steps: int | None = None,
        observation_format: str | None = None,
        ragged_info: bool = False,
        normalizer: RewardNormalizer | None = None,
        render_mode: str | None = None,
        conflict_rule: str = "redecide",
        fatigue_constraint: bool = False,
    ) -> None:
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.invalid_action = check_invalid_action(invalid_action, INVALID_ACTION_MODES)
        self.invalid_penalty = check_invalid_penalty(invalid_penalty)
        self.observation_format = check_observation_format(observation_format, None, "dict")
        self.ragged_info = bool(ragged_info)
        self.problem = load_problem(problem)
        human = human_for(self.problem, human_model, human_options)
        self.team = TeamAssembly(self.problem, human, stochastic=stochastic,
                                 normalizer=normalizer, conflict_rule=conflict_rule,
                                 fatigue_constraint=fatigue_constraint)
        n, tools = self.problem.n_tasks, self.problem.n_tools
        self.max_cycles = self.max_steps = check_max_cycles(max_cycles, max_steps, n)
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._size = 3 * n + 2 * tools + 7
        self._time_scale = float(sum(max(h, r) for h, r in
                                     zip(self.problem.base_times, self.problem.robot_times,
                                         strict=True)))
        self._steps = 0
        self._started = False
        self._rng = np.random.default_rng()
        vector = spaces.Box(0.0, 1.0, (self._size,), dtype=np.float32)
        self._space = observation_space_for(self.observation_format, vector, n + 1)
        self._pack = ObservationPacker(self.observation_format)
        self._action_space = spaces.Discrete(n + 1)
        self.observation_spaces = {agent: self._space for agent in self.possible_agents}
        self.action_spaces = {agent: self._action_space for agent in self.possible_agents}
        self.state_space = spaces.Box(0.0, 1.0, (2 * self._size,), dtype=np.float32)
        self._all_valid = np.ones(n + 1, dtype=bool)
        self._last = False  # the episode's last step was taken (every action is then valid)
        # Bit sets -> read-only arrays (copied out): a zero vector holding the done tasks'
        # digits, and the masks (task bits, WAIT bit at N). Bounded by remember().
        self._done_digits: dict[int, np.ndarray] = {}
        self._mask_arrays: dict[int, dict[type, np.ndarray]] = {}
        self._all_valid_as = {np.bool_: self._all_valid, np.int8: self._all_valid.astype(np.int8)}
        # Offsets in the vector: other's task, own tool, other's tool, other's remaining time.
        self._offsets = (n, 2 * n, 2 * n + tools + 1, 2 * n + 2 * tools + 2)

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

    def action_mask(self, agent: str) -> np.ndarray:
        """The agent's action mask now, as booleans (the one of its info; all True after the
        last step)."""
        if not self._started:
            raise not_started("action_mask()")
        if agent not in self.possible_agents:
            raise InvalidActionError(f"unknown agent {agent!r} (agents: "
                                     f"{', '.join(self.possible_agents)})")
        return self._all_valid.copy() if self._last else self._mask_now(agent)

    def schedule(self) -> dict[str, list[tuple[int, float, float]]]:
        """Each agent's tasks so far as ``(task id, start, end)`` (valid until the next reset)."""
        return self.team.schedule()

    def sequence(self) -> list[int]:
        """The task ids started so far, in start order (valid until the next reset)."""
        return self.problem.ids_of(self.team.started)

    # ------------------------------------------------------------------ observations
    def _vector(self, agent: str) -> np.ndarray:
        """The agent's observation vector now (a fresh array)."""
        team = self.team
        done = team.done_mask
        base = self._done_digits.get(done)
        if base is None:
            n = self.problem.n_tasks
            base = np.zeros(self._size, dtype=np.float32)
            base[:n] = [done >> a & 1 for a in range(n)]
            base.setflags(write=False)
            remember(self._done_digits, done, base)
        vector = base.copy()
        # The clips below are min(1.0, x) and min(1.0, max(0.0, x)) written out (for speed).
        other = HUMAN if agent == ROBOT else ROBOT
        busy, own_tool, other_tool, k = self._offsets
        clock, scale = team.clock, self._time_scale
        work = team.running.get(other)
        tools = team.tools
        if work is not None:
            vector[busy + work.action] = 1.0
            remaining = (work.end - clock) / scale
            vector[k] = remaining if remaining < 1.0 else 1.0
        vector[own_tool + tools[agent]] = 1.0
        vector[other_tool + tools[other]] = 1.0
        if agent == HUMAN:
            vector[k + 1] = 1.0
        fatigue = team.human.fatigue
        vector[k + 2] = fatigue if 0.0 < fatigue < 1.0 else min(1.0, max(0.0, fatigue))
        works = team.works
        vector[k + 4 + works[-1].action if works else k + 3] = 1.0
        time = clock / scale
        vector[-1] = time if time < 1.0 else 1.0
        return vector

    def observe_agent(self, agent: str) -> dict[str, np.ndarray]:
        """The agent's vector and action mask now in the ``"dict"`` format (fresh arrays)."""
        return {"observation": self._vector(agent),
                "action_mask": self.team.action_mask(agent).astype(np.int8)}

    def _mask_now(self, agent: str) -> np.ndarray:
        """``team.action_mask(agent)`` (a fresh bool array), built once per bit set."""
        return self._masks_now(agent)[np.bool_].copy()

    def _masks_now(self, agent: str) -> dict[type, np.ndarray]:
        """``team.action_mask(agent)`` as read-only arrays by dtype (bool, int8), built once
        per bit set."""
        bits = self.team.mask_bits(agent)
        masks = self._mask_arrays.get(bits)
        if masks is None:
            mask = self.team.action_mask(agent)
            masks = {np.bool_: mask, np.int8: mask.astype(np.int8)}
            for array in masks.values():
                array.setflags(write=False)
            remember(self._mask_arrays, bits, masks)
        return masks

    def agent_output(self, agent: str, mask_dtype: type = np.int8,
                     ) -> tuple[np.ndarray, dict[str, Any]]:
        """One agent's vector and info now, fresh objects (the info's mask, ``np.int8`` or
        ``np.bool_``, holds every action after the last step; then with ``ragged_info`` the
        info also holds ``schedule`` and ``sequence``)."""
        team = self.team
        masks = self._all_valid_as if self._last else self._masks_now(agent)
        info = {"action_mask": masks[mask_dtype].copy(), "finished": team.finished,
                "tasks_done": team.done_mask.bit_count(), "makespan": team.clock,
                "peak_fatigue": team.peak_fatigue, "unwanted": team.unwanted,
                "conflicts": team.conflicts, "invalid_actions": dict(team.invalid_actions)}
        if self._last and self.ragged_info:
            info["schedule"], info["sequence"] = self.schedule(), self.sequence()
        return self._vector(agent), info

    def _outputs(self) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """Both agents' observations and infos now."""
        observations, infos = {}, {}
        pack = None if self._pack.is_flat else self._pack
        for agent in self.possible_agents:
            vector, info = self.agent_output(agent)
            observations[agent] = vector if pack is None else pack(vector, info["action_mask"])
            infos[agent] = info
        return observations, infos

    # ------------------------------------------------------------------ PettingZoo API
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        self.reset_team(seed)
        return self._outputs()

    def reset_team(self, seed: int | None = None) -> None:
        """:meth:`reset` without building the outputs (they are :meth:`agent_output`'s)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.team.reset(self._rng)
        self.agents = list(self.possible_agents)
        self._steps = 0
        self._started = True
        self._last = False
        if self.render_mode == "human":
            self.render()

    def step(self, actions: dict[str, int]):
        # Both agents' actions as Python ints in range skip step_team's checks (for speed).
        n = self.team.wait
        robot = actions.get(ROBOT) if type(actions) is dict and len(actions) == 2 else None
        human = actions.get(HUMAN) if robot is not None else None
        if self.agents and type(robot) is int and type(human) is int \
                and 0 <= robot <= n and 0 <= human <= n:
            reward, finished, truncated = self.step_checked(actions)
        else:
            reward, finished, truncated = self.step_team(actions)
        observations, infos = self._outputs()
        # Literal dicts in the order of possible_agents (AGENTS), quicker than loops (speed).
        rewards = {ROBOT: reward, HUMAN: reward}
        for agent in self.team.invalid_agents:
            rewards[agent] += self.invalid_penalty
        terminations = {ROBOT: finished, HUMAN: finished}
        truncations = {ROBOT: truncated, HUMAN: truncated}
        return observations, rewards, terminations, truncations, infos

    def step_team(self, actions: dict[str, int]) -> tuple[float, bool, bool]:
        """:meth:`step` without building the outputs: ``(team reward, terminated, truncated)``
        (the invalid penalties are for :attr:`team`'s ``invalid_agents``); the outputs are
        :meth:`agent_output`'s."""
        if not self.agents:
            if not self._started:
                raise not_started("step()")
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
        return self.step_checked(checked)

    def step_checked(self, checked: dict[str, int]) -> tuple[float, bool, bool]:
        """:meth:`step_team` for actions already checked: Python ints in ``0..N`` by agent,
        while the episode runs."""
        reward, finished = self.team.step(checked, penalize=self.invalid_action == "penalize")
        self._steps += 1
        truncated = not finished and self._steps >= self.max_steps
        if finished or truncated:
            self._last = True
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return float(reward), finished, truncated

    def render(self) -> str | np.ndarray | None:
        """A text Gantt chart (``ansi``; printed for ``human``) or its picture (``rgb_array``)
        of the schedule so far."""
        from hrc_asp.envs.gantt import gantt_rgb, gantt_text

        team = self.team
        schedule = team.schedule()
        if self.render_mode == "rgb_array":
            # Always the fatigue panel (flat for a human who never tires): one frame size.
            return gantt_rgb(schedule, f"{self.problem.name}: clock {team.clock:.1f} t.u.",
                             team.clock if team.finished else None,
                             fatigue=team.fatigue_trace, fatigue_limit=team.human.fatigue_limit)
        if self.render_mode is None:
            return None
        ids = self.problem.task_ids
        running = {agent: ids[w.action] for agent, w in team.running.items()}
        head = (f"{self.problem.name}: clock {team.clock:.1f} t.u., "
                f"{team.done_mask.bit_count()}/{self.problem.n_tasks} tasks finished, "
                f"human fatigue {team.human.fatigue:.2f}")
        if team.finished:
            head += ", " + ("UNWANTED" if team.unwanted else "wanted")
        text = head + "\n" + gantt_text(schedule, team.clock, running=running)
        if self.render_mode == "human":
            print(text, end="")
            return None
        return text

    def close(self) -> None:
        return None

    def state(self) -> np.ndarray:
        """The robot's and the human's observations side by side (for centralized critics)."""
        return np.concatenate([self._vector(a) for a in self.possible_agents])
