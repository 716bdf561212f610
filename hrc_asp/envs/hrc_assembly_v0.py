"""PettingZoo environment: a robot and a human assemble together in continuous time.

PettingZoo's naming for a Parallel-native environment: :class:`parallel_env` is the Parallel
class, ``raw_env()`` the AEC version (PettingZoo's ``parallel_to_aec``, which checks each
agent's action when it is given rather than when the cycle's last agent acts) and ``env()`` the
AEC version to use. The dynamics are :class:`hrc_asp.mdp.team.TeamAssembly` under the team's
:class:`~hrc_asp.mdp.rules.TeamRules`; what each agent sees is
:class:`~hrc_asp.envs.team_observation.TeamObservation`, shared with ``RobotAssist-v0``.

## Agents
``robot`` and ``human``. Both stay in the episode until it ends; at every step both act.

## Action space
``Discrete(N + 1)`` for each agent: action ``a < N`` starts the ``a``-th task of the problem
file, ``N`` is WAIT. A busy agent can only WAIT; an idle agent may WAIT while some task is in
progress. When nothing is in progress, an idle agent that can start a task must start one,
so the team never stalls. If both pick the same task the human gets it, and the robot
decides again at the same instant: the next step keeps the clock where it is and asks the
robot alone (the human is then busy), unless the robot has nothing else it could start
(under ``TeamRules(conflict_rule="wait")`` the robot waits for the next completion).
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
other's (one-hot, T + 1 each, index 0 = none), then for each setup attribute beside the tool
(a problem's ``[[setups]]``, in the file's order; none without them) of ``K`` values the
agent's own value and the other's (one-hot, K + 1 each, index 0 = none, index ``c`` the
``c``-th value; ``2 (K + 1)`` more in the vector), the other agent's remaining time, a 1 for the
human (so one shared policy can play both), the human's fatigue, the last task started
(one-hot, N + 1, index 0 = none) and the clock. Times are divided by the sum of all tasks'
longer base times and clipped at 1; fatigue is clipped to [0, 1]. An agent's own task is not
in its observation (a busy agent can only WAIT). ``observation_format`` says how the vector
and the action mask are handed out (the same space object for both agents):

* ``"dict"`` (default): ``Dict({"observation": vector, "action_mask": Box(0, 1, (N + 1,),
  int8)})``, PettingZoo's masking convention (Tianshou's ``PettingZooEnv`` reads it);
* ``"flat"``: the vector alone, the mask in the info and :meth:`parallel_env.action_mask`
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
same as the mask of a Dict observation and as :meth:`parallel_env.action_mask` (bool). While the
episode runs it marks the agent's valid actions. On the last step (terminated or truncated)
every action is marked valid: nothing is done with the next action, so a masked sampler never
meets an empty mask (the convention of every environment of :mod:`hrc_asp.envs`). A learner
that bootstraps from a truncated last step (``max_cycles`` below what the episode needs)
should not take its maximum over that mask.

## Rewards
One team reward for both agents, only at the end: eq. 16 on the makespan, -1 if the human
model judges the finished assembly unwanted (its preference rules, and for the fatigued human
also a fatigue limit). The preference rules are read on the team's start order: the tasks of
both agents in the order they started (:meth:`parallel_env.sequence`), those that started at
the same instant the human's first. The normalizer's history persists across episodes.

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
``makespan`` (the clock so far), ``peak_fatigue``, ``unwanted`` (the human model's verdict,
which only a finished assembly gets: False until then, and for an episode truncated
unfinished, which is neither wanted nor unwanted; :func:`hrc_asp.mdp.verdict.info_verdict`
reads ``finished`` and ``unwanted`` together), ``conflicts`` (times both picked the same task)
and ``invalid_actions`` (``{"robot": int, "human": int}``). The ragged results are methods,
valid until the next reset: :meth:`parallel_env.schedule` (each agent's ``(task id, start,
end)`` list) and :meth:`parallel_env.sequence` (task ids in start order); with
``ragged_info=True`` the last infos also hold them as ``schedule`` and ``sequence``.

## Rendering
``render_mode`` ``"ansi"`` (a text Gantt chart), ``"human"`` (that text printed at reset and
after every step; :meth:`parallel_env.render` prints it and returns None) or ``"rgb_array"`` (its
picture, an ``(H, W, 3)`` uint8 frame of the same size for every call).

## Arguments
``problem`` (name, path or object; default ``"airplane"``; the only positional argument:
``env("airplane")``), ``human_model`` (a registered name, an entry-point name,
``module:Class``, a class, or an instance for this problem, which each environment copies;
default: the problem's ``[human] model``), ``human_options`` (the model's parameters),
``rules`` (a :class:`~hrc_asp.mdp.rules.TeamRules`: the conflict rule, the fatigue limit as
verdict or constraint, stochastic task times; see :mod:`hrc_asp.mdp.team`),
``invalid_action`` and ``invalid_penalty``, ``max_cycles``, ``observation_format``,
``ragged_info`` and ``render_mode``. The eq. 16 normalizer is the team's own
(:attr:`parallel_env.normalizer`; assign one to share its history between environments).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from hrc_asp.envs.formats import not_started
from hrc_asp.envs.options import RENDER_MODES, check_team_step_limit
from hrc_asp.envs.team_env import TeamEnvBase
from hrc_asp.errors import InvalidActionError
from hrc_asp.mdp.agents import AGENTS, HUMAN, ROBOT
from hrc_asp.mdp.checks import action_in_range
from hrc_asp.problem.model import AssemblyProblem


def env(problem: AssemblyProblem | str = "airplane", **kwargs: Any) -> AECEnv:
    """The AEC environment, ``raw_env(**kwargs)``.

    PettingZoo's usual AEC wrappers add nothing here: the call order is enforced, and an action
    out of bounds or not an integer (and under ``invalid_action="raise"`` an invalid one) is
    refused when the agent gives it, with the agent and the reason
    (:class:`~hrc_asp.InvalidActionError`), before it is buffered: nothing changes, and the
    same agent acts again.
    """
    return raw_env(problem, **kwargs)


def raw_env(problem: AssemblyProblem | str = "airplane", **kwargs: Any) -> AECEnv:
    """The AEC version of :class:`parallel_env` (PettingZoo's ``parallel_to_aec``, each action
    checked before it is buffered)."""
    return OrderEnforcingWrapper(_CheckedParallelToAEC(parallel_env(problem, **kwargs)))


class _CheckedParallelToAEC(parallel_to_aec_wrapper):
    """PettingZoo's ``parallel_to_aec_wrapper`` that refuses an action before buffering it.

    The wrapper keeps each agent's action until the last agent of the cycle acts, then steps the
    parallel environment; an action it refused then would stay buffered and fail every later
    step. Here it is refused at once, with the agent and the reason, and nothing changes: the
    same agent acts again.
    """

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if not (self.terminations[agent] or self.truncations[agent]):
            self.env.check_action(agent, action)
        super().step(action)


class parallel_env(TeamEnvBase, ParallelEnv):  # lower case: PettingZoo's naming convention
    """A robot and a simulated human share an assembly; see the module docstring.

    The arguments besides ``max_cycles`` are :class:`~hrc_asp.envs.team_env.TeamEnvBase`'s.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "hrc_assembly_v0",
        "render_modes": RENDER_MODES,
        "is_parallelizable": True,
        "render_fps": 2,
    }

    def __init__(self, problem: AssemblyProblem | str = "airplane", *,
                 max_cycles: int | None = None, **options: Any) -> None:
        super().__init__(problem, "dict", **options)
        self.max_cycles = check_team_step_limit(max_cycles, self.problem.n_tasks, "max_cycles")
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._started = False
        self.observation_spaces = {agent: self._space for agent in self.possible_agents}
        self.action_spaces = {agent: self._action_space for agent in self.possible_agents}
        self.state_space = spaces.Box(0.0, 1.0, (2 * self._view.size,), dtype=np.float32)
        self._penalize = self.invalid_action == "penalize"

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
        view = self._view
        return (view.all_valid if self._last else view.masks(agent))[np.bool_].copy()

    def _outputs(self) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """Both agents' observations and infos now (in the order of ``possible_agents``)."""
        return self._view.outputs(np.int8, self._last, self.ragged_info, self._keys)

    # ------------------------------------------------------------------ PettingZoo API
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.team.reset(self._rng)
        self.agents = list(self.possible_agents)
        self._steps = 0
        self._started = True
        self._last = False
        if self.render_mode == "human":
            self.render()
        return self._outputs()

    def step(self, actions: dict[str, int]):
        # Both agents' actions as Python ints in range skip _checked's checks (for speed).
        n = self.team.wait
        robot = actions.get(ROBOT) if type(actions) is dict and len(actions) == 2 else None
        human = actions.get(HUMAN) if robot is not None else None
        if not (self.agents and type(robot) is int and type(human) is int
                and 0 <= robot <= n and 0 <= human <= n):
            actions = self._checked(actions)
        team = self.team
        reward, finished = team.step(actions, penalize=self._penalize)
        self._steps += 1
        truncated = not finished and self._steps >= self.max_cycles
        if finished or truncated:
            self._last = True
            self.agents = []
        if self.render_mode == "human":
            self.render()
        reward = float(reward)
        observations, infos = self._outputs()
        # Literal dicts in the order of possible_agents (AGENTS), quicker than loops (speed).
        rewards = {ROBOT: reward, HUMAN: reward}
        for agent in team.invalid_agents:
            rewards[agent] += self.invalid_penalty
        terminations = {ROBOT: finished, HUMAN: finished}
        truncations = {ROBOT: truncated, HUMAN: truncated}
        return observations, rewards, terminations, truncations, infos

    def check_action(self, agent: str, action: Any) -> int:
        """``agent``'s ``action`` as a Python int, if the step would take it now (in range,
        and under ``invalid_action="raise"`` valid); else the
        :class:`~hrc_asp.InvalidActionError` the step would raise. Nothing changes."""
        if not self.agents:
            self._checked({})  # not started, or ended: its error
        if agent not in self.possible_agents:
            raise InvalidActionError(f"unknown agent {agent!r} (agents: "
                                     f"{', '.join(self.possible_agents)})")
        action = action_in_range(action, self.problem.n_tasks + 1, agent)
        if self.invalid_action == "raise" and not self.team.is_valid(agent, action):
            raise InvalidActionError(self.team.why_invalid(agent, action))
        return action

    def _checked(self, actions: Any) -> dict[str, int]:
        """``actions`` as Python ints in ``0..N`` by agent, while the episode runs; else an
        :class:`~hrc_asp.InvalidActionError` saying why, before anything changes."""
        if not self.agents:
            if not self._started:
                raise not_started("step()")
            raise InvalidActionError("the episode has ended; call reset() before step()")
        if type(actions) is not dict and not isinstance(actions, Mapping):
            raise InvalidActionError(f"actions must be a dict of agent -> action, got "
                                     f"{actions!r}")
        n_actions = self.problem.n_tasks + 1
        checked: dict[str, int] = {}
        for agent, action in actions.items():
            if agent not in self.possible_agents:
                raise InvalidActionError(f"unknown agent {agent!r} (agents: "
                                         f"{', '.join(self.agents)})")
            checked[agent] = action_in_range(action, n_actions, agent)
        return checked

    def close(self) -> None:
        return None

    def state(self) -> np.ndarray:
        """The robot's and the human's observations side by side (for centralized critics)."""
        return np.concatenate([self._view.vector(a) for a in self.possible_agents])
