"""What the team environments show of a :class:`~hrc_asp.mdp.team.TeamAssembly`.

The PettingZoo environment (:mod:`hrc_asp.envs.hrc_assembly_v0`) and ``RobotAssist-v0``
(:mod:`hrc_asp.envs.robot_assist`) both sit on a ``TeamAssembly`` and show it through one
:class:`TeamObservation`: each agent's observation vector, its action mask and its info, and
:func:`render_team` for the rendered schedule.

The observation vector's layout is documented with the PettingZoo environment
(:mod:`hrc_asp.envs.hrc_assembly_v0`, "Observation space").
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from hrc_asp.envs.gantt import gantt_rgb, gantt_text
from hrc_asp.mdp.agents import HUMAN, ROBOT
from hrc_asp.mdp.cache import remember
from hrc_asp.mdp.team import TeamAssembly, Work
from hrc_asp.wrappers import MaskKeys


class TeamObservation:
    """Each agent's observation vector, action mask and info, read from ``team``'s state.

    Vectors and masks are fresh arrays on every call; the parts that depend on bit sets only
    (the done tasks' digits, the masks) are built once per bit set.
    """

    def __init__(self, team: TeamAssembly) -> None:
        self.team = team
        problem = team.problem
        n, tools = problem.n_tasks, problem.n_tools
        times = problem.times
        others = [len(a.labels) + 1 for a in times.attributes[1:]]  # beside the tool
        self.size = 3 * n + 2 * tools + 7 + 2 * sum(others)
        #: The vector's space (the same for both agents).
        self.space = spaces.Box(0.0, 1.0, (self.size,), dtype=np.float32)
        self._n = n
        self._time_scale = float(sum(max(h, r) for h, r in
                                     zip(problem.base_times, problem.robot_times, strict=True)))
        all_valid = np.ones(n + 1, dtype=bool)
        #: Every action marked valid (the masks after the last step), by dtype; read-only.
        self.all_valid = {np.bool_: all_valid, np.int8: all_valid.astype(np.int8)}
        for array in self.all_valid.values():
            array.setflags(write=False)
        # Bit sets -> read-only arrays (copied out): a zero vector holding the done tasks'
        # digits, and the masks (task bits, WAIT bit at N). Bounded by remember().
        self._done_digits: dict[int, np.ndarray] = {}
        # (done set, each agent's task, tools and setup, last started) -> both agents' vectors'
        # parts that change only with a start or a completion (read-only, copied out).
        self._bases: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._mask_arrays: dict[int, dict[type, np.ndarray]] = {}
        # Offsets in the vector: other's task, own tool, other's tool, other's remaining time.
        start = 2 * n + 2 * tools + 2  # each attribute beside the tool: own, then other's
        self._offsets = (n, 2 * n, 2 * n + tools + 1, start + 2 * sum(others))
        self._remaining = self._offsets[3]
        #: Per setup index: the vector's positions of its values beside the tool, own and
        #: other's (empty without such attributes).
        self._setup_places: list[tuple[tuple[int, int], ...]] = []
        if others:
            bases = []
            for size in others:
                bases.append((start, start + size))
                start += 2 * size
            self._setup_places = [
                tuple((own + c, other + c) for (own, other), c
                      in zip(bases, setup[1:], strict=True))
                for setup in times.setups]

    def vector(self, agent: str) -> np.ndarray:
        """The agent's observation vector now (a fresh array)."""
        return self._fill(self._discrete_pair()[agent == HUMAN], agent)

    def _discrete_pair(self) -> tuple[np.ndarray, np.ndarray]:
        """The robot's and the human's vectors' parts that change only with a start or a
        completion, once per such state (read-only)."""
        team = self.team
        running, tools, setups, works = team.running, team.tools, team.setups, team.works
        robot, human = running.get(ROBOT), running.get(HUMAN)
        key = (team.done_mask, -1 if robot is None else robot.action,
               -1 if human is None else human.action, tools[ROBOT], tools[HUMAN],
               setups[ROBOT], setups[HUMAN], works[-1].action if works else -1)
        pair = self._bases.get(key)
        if pair is None:
            pair = remember(self._bases, key, (self._discrete(ROBOT, HUMAN, human),
                                               self._discrete(HUMAN, ROBOT, robot)))
        return pair

    def _fill(self, base: np.ndarray, agent: str) -> np.ndarray:
        """A fresh copy of ``base`` (:meth:`_discrete_pair`'s) with the agent's continuous
        parts now: the other's remaining time, the human's fatigue and the clock."""
        team = self.team
        vector = base.copy()
        # The clips below are min(1.0, x) and min(1.0, max(0.0, x)) written out (for speed).
        k, clock, scale = self._remaining, team.clock, self._time_scale
        work = team.running.get(HUMAN if agent == ROBOT else ROBOT)
        if work is not None:
            remaining = (work.end - clock) / scale
            vector[k] = remaining if remaining < 1.0 else 1.0
        fatigue = team.human.fatigue
        vector[k + 2] = fatigue if 0.0 < fatigue < 1.0 else min(1.0, max(0.0, fatigue))
        time = clock / scale
        vector[-1] = time if time < 1.0 else 1.0
        return vector

    def _discrete(self, agent: str, other: str, work: Work | None) -> np.ndarray:
        """The vector's parts that change only with a start or a completion, read-only: the
        done tasks, the other's task, both setups, the human's 1 and the last task started."""
        team = self.team
        done = team.done_mask
        digits = self._done_digits.get(done)
        if digits is None:
            n = self._n
            digits = np.zeros(self.size, dtype=np.float32)
            digits[:n] = [done >> a & 1 for a in range(n)]
            digits.setflags(write=False)
            remember(self._done_digits, done, digits)
        vector = digits.copy()
        busy, own_tool, other_tool, k = self._offsets
        if work is not None:
            vector[busy + work.action] = 1.0
        tools = team.tools
        vector[own_tool + tools[agent]] = 1.0
        vector[other_tool + tools[other]] = 1.0
        places = self._setup_places
        if places:
            for own, _ in places[team.setups[agent]]:
                vector[own] = 1.0
            for _, theirs in places[team.setups[other]]:
                vector[theirs] = 1.0
        if agent == HUMAN:
            vector[k + 1] = 1.0
        works = team.works
        vector[k + 4 + works[-1].action if works else k + 3] = 1.0
        vector.setflags(write=False)
        return vector

    def masks(self, agent: str) -> dict[type, np.ndarray]:
        """``team.action_mask(agent)`` as read-only arrays by dtype (bool, int8), built once
        per bit set."""
        team = self.team
        bits = team.mask_bits(agent)
        masks = self._mask_arrays.get(bits)
        if masks is None:
            mask = team.action_mask(agent)
            masks = {np.bool_: mask, np.int8: mask.astype(np.int8)}
            for array in masks.values():
                array.setflags(write=False)
            remember(self._mask_arrays, bits, masks)
        return masks

    def output(self, agent: str, mask_dtype: type, last: bool, ragged: bool = False,
               keys: MaskKeys | None = None, base: np.ndarray | None = None,
               ) -> tuple[Any, dict[str, Any]]:
        """One agent's observation and info now, fresh objects: the info's mask (``np.int8`` or
        ``np.bool_``) holds every action after the ``last`` step, when with ``ragged`` the info
        also holds ``schedule`` and ``sequence``. The observation is the vector, or with
        ``keys`` the Dict of the vector and the mask (``MaskKeys.pack``, written out here for
        speed). ``base``: the agent's part of :meth:`_discrete_pair` when the caller has it."""
        team = self.team
        if last:
            masks = self.all_valid
        else:  # masks(agent), its cache read here directly (for speed)
            masks = self._mask_arrays.get(team.mask_bits(agent))
            if masks is None:
                masks = self.masks(agent)
        info = {"action_mask": masks[mask_dtype].copy(), "finished": team.finished,
                "tasks_done": team.done_mask.bit_count(), "makespan": team.clock,
                "peak_fatigue": team.peak_fatigue, "unwanted": team.unwanted,
                "conflicts": team.conflicts, "invalid_actions": dict(team.invalid_actions)}
        if last and ragged:
            info["schedule"] = team.schedule()
            info["sequence"] = team.problem.ids_of(team.started)
        if base is None:
            base = self._discrete_pair()[agent == HUMAN]
        vector = self._fill(base, agent)
        if keys is None:
            return vector, info
        return {keys.observation: vector, keys.mask: masks[keys.dtype].copy()}, info

    def outputs(self, mask_dtype: type, last: bool, ragged: bool = False,
                keys: MaskKeys | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
        """Both agents' :meth:`output` (observations, infos), by agent in ``AGENTS`` order."""
        robot_base, human_base = self._discrete_pair()
        robot, robot_info = self.output(ROBOT, mask_dtype, last, ragged, keys, robot_base)
        human, human_info = self.output(HUMAN, mask_dtype, last, ragged, keys, human_base)
        return {ROBOT: robot, HUMAN: human}, {ROBOT: robot_info, HUMAN: human_info}


def render_team(team: TeamAssembly, render_mode: str | None) -> str | np.ndarray | None:
    """The schedule so far: a text Gantt chart (``ansi``; printed for ``human``, which returns
    None) or its picture (``rgb_array``, always with the fatigue panel: one frame size)."""
    problem = team.problem
    schedule = team.schedule()
    if render_mode == "rgb_array":
        # Always the fatigue panel (flat for a human who never tires): one frame size.
        return gantt_rgb(schedule, f"{problem.name}: clock {team.clock:.1f} t.u.",
                         team.clock if team.finished else None,
                         fatigue=team.fatigue_trace, fatigue_limit=team.human.fatigue_limit)
    if render_mode is None:
        return None
    ids = problem.task_ids
    running = {agent: ids[w.action] for agent, w in team.running.items()}
    head = (f"{problem.name}: clock {team.clock:.1f} t.u., "
            f"{team.done_mask.bit_count()}/{problem.n_tasks} tasks finished, "
            f"human fatigue {team.human.fatigue:.2f}")
    if team.finished:
        head += ", " + ("UNWANTED" if team.unwanted else "wanted")
    text = head + "\n" + gantt_text(schedule, team.clock, running=running)
    if render_mode == "human":
        print(text, end="")
        return None
    return text


__all__ = ["TeamObservation", "render_team"]
