"""A robot and a human assembling together in continuous time.

:class:`TeamAssembly` is the plain-Python dynamics under the PettingZoo environment, the
robot's Gymnasium view and the human-alone baseline, so all of them follow the same rules:

- Actions are task indices ``0..N-1`` and ``WAIT = N``. A task may start when it is not done,
  nobody is doing it, every task in its ``after`` list is finished and the agent can do it.
- Each agent has its own tool. A task's time is eq. 18 with the agent's base time (the
  human's ``base_time``, the robot's ``robot_time`` or speed factor) and tool change time,
  and the corrections of the tasks finished when it starts. The human model then turns that
  nominal time into this human's time now (fatigue slows it down); in the stochastic setting
  the time is drawn from ``N(t, (std_fraction * t)^2)``, clipped below at ``0.01 t``, by the
  same draw as the single-agent MDP's (:func:`~hrc_asp.mdp.times.draw_task_time`).
- A decision is taken whenever some agent is idle. A busy agent can only WAIT. An idle agent
  may WAIT while some task is in progress (it waits for the next completion); when no task is
  in progress, an idle agent that can start a task must start one, so the team never stalls.
  If both pick the same task, the human gets it and the robot waits.
- After a decision the clock jumps to the next completion, and the human model's fatigue is
  updated for working or resting over that interval.
- When every task is finished the human model judges the assembly (the tasks in the order
  they were started) and the team reward is eq. 16 on the makespan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hrc_asp.errors import InvalidActionError
from hrc_asp.humans.base import Decision, FinishedAssembly, HumanModel
from hrc_asp.mdp.cache import remember
from hrc_asp.mdp.checks import action_index, finite_number
from hrc_asp.mdp.reward import RewardNormalizer
from hrc_asp.mdp.times import draw_task_time
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.parts import RobotSpec

ROBOT, HUMAN = "robot", "human"
AGENTS = (ROBOT, HUMAN)
_ORDER = (HUMAN, ROBOT)  # who gets a task both picked, and who starts first


@dataclass(frozen=True)
class Work:
    """One task done by one agent."""

    agent: str
    action: int
    start: float
    end: float


class TeamAssembly:
    """One team assembly after another; see the module docstring for the rules.

    :param problem: the problem, with its ``[robot]`` data and ergonomic loads.
    :param human: the human model (fatigue, durations, judging).
    :param stochastic: draw task times from ``N(t, (std_fraction * t)^2)``.
    :param normalizer: the eq. 16 normalizer (shared across episodes; a new one by default).
    :param std_fraction: standard deviation of a stochastic task time, relative to ``t``.
    """

    def __init__(self, problem: AssemblyProblem, human: HumanModel, *, stochastic: bool = False,
                 normalizer: RewardNormalizer | None = None, std_fraction: float = 0.1) -> None:
        self.problem = problem
        self.human = human
        self.stochastic = bool(stochastic)
        self.std_fraction = finite_number(std_fraction, "std_fraction", 0.0)
        self.normalizer = RewardNormalizer() if normalizer is None else normalizer
        n = problem.n_tasks
        self.n_tasks = n
        self.wait = n
        self._base = {HUMAN: list(problem.base_times), ROBOT: list(problem.robot_times)}
        self._change = {HUMAN: float(problem.tool_change_time),
                        ROBOT: problem.robot_tool_change_time}
        capable = 0
        for a, ok in enumerate(problem.robot_can_do):
            capable |= int(ok) << a
        self._capable = {HUMAN: (1 << n) - 1, ROBOT: capable}
        self._tools = list(problem.tools)
        # Bounded by remember(): done set -> the tasks open then (problem.open_tasks);
        # (agent, action, done set, tool) -> eq. 18; mask bits -> read-only action mask.
        self._open: dict[int, int] = {}
        self._nominal: dict[tuple[str, int, int, int], float] = {}
        self._mask_arrays: dict[int, np.ndarray] = {}
        self.rng = np.random.default_rng()
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Start a new assembly with both agents idle and the human rested."""
        if rng is not None:
            self.rng = rng
        self.clock = 0.0
        self.done_mask = 0
        self.running: dict[str, Work] = {}
        self.tools = {HUMAN: 0, ROBOT: 0}
        self.works: list[Work] = []
        self.conflicts = 0
        self.invalid_agents = ()
        self.invalid_actions = {HUMAN: 0, ROBOT: 0}
        self.finished = False
        self.unwanted = False
        self.human.reset(self.rng)
        self.peak_fatigue = self.human.fatigue

    @property
    def busy_mask(self) -> int:
        mask = 0
        for work in self.running.values():
            mask |= 1 << work.action
        return mask

    @property
    def started(self) -> tuple[int, ...]:
        return tuple([w.action for w in self.works])

    def task_mask(self, agent: str) -> int:
        """Bit ``a``: ``agent`` may start task ``a`` now (0 while it is busy)."""
        running = self.running
        if agent in running or self.finished:
            return 0
        done = self.done_mask
        open_tasks = self._open.get(done)
        if open_tasks is None:
            open_tasks = remember(self._open, done, self.problem.open_tasks(done))
        busy = 0  # busy_mask
        for work in running.values():
            busy |= 1 << work.action
        return open_tasks & ~busy & self._capable[agent]

    def _wait_valid(self, agent: str, tasks: int) -> bool:
        """:meth:`can_wait`, given ``tasks = task_mask(agent)``."""
        return agent in self.running or bool(self.running) or not tasks

    def can_wait(self, agent: str) -> bool:
        """WAIT is valid for a busy agent, while a task is in progress, or with nothing to do."""
        return self._wait_valid(agent, self.task_mask(agent))

    def mask_bits(self, agent: str) -> int:
        """:meth:`action_mask` as bits: the tasks of :meth:`task_mask`, WAIT at bit N."""
        tasks = self.task_mask(agent)
        return tasks | self._wait_valid(agent, tasks) << self.wait

    def action_mask(self, agent: str) -> np.ndarray:
        """Valid actions of ``agent`` as booleans, length N + 1 (WAIT last)."""
        return self._mask_array(self.mask_bits(agent))

    def _mask_array(self, bits: int) -> np.ndarray:
        """The action mask of :meth:`mask_bits` ``bits`` (a fresh bool array)."""
        mask = self._mask_arrays.get(bits)
        if mask is None:
            mask = np.zeros(self.n_tasks + 1, dtype=bool)
            for a in range(self.n_tasks + 1):
                mask[a] = bool(bits >> a & 1)
            mask.setflags(write=False)
            remember(self._mask_arrays, bits, mask)
        return mask.copy()

    def nominal_time(self, agent: str, action: int) -> float:
        """Eq. 18 for ``agent`` doing ``action`` now (its base time, tool, finished tasks)."""
        key = (agent, action, self.done_mask, self.tools[agent])
        t = self._nominal.get(key)
        if t is None:
            t = remember(self._nominal, key, self.problem.task_time(
                action, self.done_mask, self.tools[agent], base=self._base[agent][action],
                change=self._change[agent]))
        return t

    def expected_time(self, agent: str, action: int) -> float:
        """The deterministic time ``agent`` would take for ``action`` if started now."""
        nominal = self.nominal_time(agent, action)
        return self.human.duration(action, nominal) if agent == HUMAN else nominal

    def decision(self) -> Decision:
        """What the simulated human sees now."""
        bits = self.mask_bits(HUMAN)
        n = self.n_tasks
        times = [math.inf] * n
        duration, tasks = self.human.duration, bits & ~(1 << n)
        while tasks:  # the valid tasks' times (expected_time), in task order
            low = tasks & -tasks
            a = low.bit_length() - 1
            times[a] = duration(a, self.nominal_time(HUMAN, a))
            tasks ^= low
        return Decision(action_mask=self._mask_array(bits), durations=tuple(times),
                        done_mask=self.done_mask, started=self.started,
                        robot_busy=ROBOT in self.running, clock=self.clock)

    # ------------------------------------------------------------------ dynamics
    def why_invalid(self, agent: str, action: int) -> str:
        if not 0 <= action <= self.n_tasks:
            return f"{agent}: action {action} is out of range (tasks 0..{self.n_tasks - 1}, " \
                   f"WAIT {self.wait})"
        if action == self.wait:
            return f"{agent}: WAIT is not allowed now (nothing is in progress and it can start " \
                   "a task)"
        if agent in self.running:
            return f"{agent}: busy with task {self.problem.tasks[self.running[agent].action].id}" \
                   " (only WAIT is valid)"
        task = self.problem.tasks[action]
        if self.done_mask >> action & 1:
            return f"{agent}: task {task.id} is already done"
        if self.busy_mask >> action & 1:
            return f"{agent}: task {task.id} is in progress"
        if not self._capable[agent] >> action & 1:
            return f"{agent}: cannot do task {task.id}"
        return f"{agent}: task {task.id} waits for unfinished tasks"

    def is_valid(self, agent: str, action: int) -> bool:
        return (action == self.wait and self.can_wait(agent)) or (
            0 <= action < self.n_tasks and bool(self.task_mask(agent) >> action & 1))

    def step(self, actions: dict[str, int], *, penalize: bool = False) -> tuple[float, bool]:
        """Apply both agents' actions, advance to the next completion; ``(reward, finished)``.

        A missing agent is taken as WAIT. An action that is not an integer (see
        :func:`~hrc_asp.mdp.checks.action_index`) always raises
        :class:`~hrc_asp.InvalidActionError`;
        an invalid one raises it too, naming the agent, before anything changes; with
        ``penalize`` it is taken as WAIT instead and the agent is listed in
        :attr:`invalid_agents` (the clock stays put if then nothing is in progress).
        """
        if self.finished:
            raise InvalidActionError("the assembly is finished; call reset()")
        given = {agent: actions.get(agent, self.wait) for agent in AGENTS}
        for agent, action in given.items():  # every type first: a refusal changes nothing
            if type(action) is not int:
                given[agent] = action_index(action, self.wait + 1, agent)
        chosen: dict[str, int] = {}
        self.invalid_agents: tuple[str, ...] = ()
        for agent, action in given.items():
            if not self.is_valid(agent, action):
                if not penalize:
                    raise InvalidActionError(self.why_invalid(agent, action))
                self.invalid_agents += (agent,)
                self.invalid_actions[agent] += 1
                action = self.wait
            chosen[agent] = action
        if chosen[HUMAN] == chosen[ROBOT] != self.wait:
            chosen[ROBOT] = self.wait
            self.conflicts += 1
        for agent in _ORDER:
            if chosen[agent] != self.wait:
                self._start(agent, chosen[agent])
        if not self.running:
            if self.invalid_agents:
                return 0.0, False  # an invalid action stood in for the only work
            # Unreachable with valid actions: an idle agent that can start a task may not
            # WAIT while nothing runs, and some task is always startable by someone.
            raise RuntimeError("no task is in progress and none was started")
        self._advance()
        if self.done_mask != self.problem.full_mask:
            return 0.0, False
        self.finished = True
        assembly = FinishedAssembly(
            started=self.started,
            human_tasks=tuple(w.action for w in self.works if w.agent == HUMAN),
            robot_tasks=tuple(w.action for w in self.works if w.agent == ROBOT),
            makespan=self.clock, peak_fatigue=self.peak_fatigue)
        self.unwanted = bool(self.human.judge(assembly))
        return self.normalizer(self.clock, self.unwanted), True

    def _start(self, agent: str, action: int) -> None:
        t = self.expected_time(agent, action)
        if self.stochastic:
            t = draw_task_time(self.rng, t, self.std_fraction)
        work = Work(agent, action, self.clock, self.clock + t)
        self.running[agent] = work
        self.works.append(work)
        self.tools[agent] = self._tools[action]

    def _advance(self) -> None:
        running, human = self.running, self.human
        end = min([w.end for w in running.values()])
        dt = end - self.clock
        work = running.get(HUMAN)
        if work is not None:
            human.work(work.action, dt)
        else:
            human.rest(dt)
        self.peak_fatigue = max(self.peak_fatigue, human.fatigue)
        self.clock = end
        for agent in [a for a, w in running.items() if w.end <= end]:
            self.done_mask |= 1 << running.pop(agent).action

    # ------------------------------------------------------------------ results
    def schedule(self) -> dict[str, list[tuple[int, float, float]]]:
        """Each agent's tasks so far as ``(task id, start, end)``."""
        ids = self.problem.task_ids
        return {agent: [(ids[w.action], w.start, w.end) for w in self.works if w.agent == agent]
                for agent in AGENTS}

    def summary(self) -> dict[str, object]:
        """The facts of the episode so far (the team environments' infos hold the fixed-shape
        ones; ``schedule`` and ``sequence`` are the ragged ones)."""
        return {"finished": self.finished, "makespan": self.clock,
                "schedule": self.schedule(), "peak_fatigue": self.peak_fatigue,
                "unwanted": self.unwanted, "conflicts": self.conflicts,
                "invalid_actions": dict(self.invalid_actions),
                "sequence": self.problem.ids_of(self.started)}


def human_alone(problem: AssemblyProblem, human: HumanModel, sequence_ids: list[int],
                rng: np.random.Generator | None = None, stochastic: bool = False,
                ) -> dict[str, object]:
    """The human doing ``sequence_ids`` alone (the robot idle): the final summary."""
    idle_robot = RobotSpec(cannot_do=problem.task_ids)
    team = TeamAssembly(problem.replace(robot=idle_robot), human, stochastic=stochastic)
    team.reset(rng if rng is not None else np.random.default_rng(0))
    index = problem.index_of
    for tid in sequence_ids:
        team.step({HUMAN: index[tid], ROBOT: team.wait})
    return team.summary()
