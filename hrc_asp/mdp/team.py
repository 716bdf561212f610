"""A robot and a human assembling together in continuous time.

:class:`TeamAssembly` is the plain-Python dynamics under the PettingZoo environment, the
robot's Gymnasium view and the human-alone baseline, so all of them follow the same rules:

- Actions are task indices ``0..N-1`` and ``WAIT = N``. A task may start when it is not done,
  nobody is doing it, every task in its ``after`` list is finished and the agent can do it.
- Each agent holds its own setup: its tool and its value of every other setup attribute (an
  assembly direction, a fixture). A task's time is eq. 18 with the agent's base time (the
  human's ``base_time``, the robot's ``robot_time`` or speed factor), the changes from the
  setup that agent holds (the robot's ``tool_change_time`` replaces the tool's scalar change
  time; every other change costs both agents the same) and the corrections of the tasks
  finished when it starts. The human model then turns that
  nominal time into this human's time now (fatigue slows it down); under stochastic rules
  the time is drawn from ``N(t, (std_fraction * t)^2)``, clipped below at ``0.01 t``, by the
  same draw as the single-agent MDP's (:func:`~hrc_asp.mdp.times.draw_task_time`).
- A decision is taken whenever some agent is idle. A busy agent can only WAIT. An idle agent
  may WAIT while some task is in progress (it waits for the next completion); when no task is
  in progress, an idle agent that can start a task must start one, so the team never stalls.
- If both pick the same task, the human gets it. Under the default conflict rule
  (:class:`~hrc_asp.mdp.rules.TeamRules`) ``"redecide"`` the robot then decides again at the
  same instant (the clock does not move while the robot, idle after losing the pick, can
  still start a task); under ``"wait"`` it waits for the next completion.
- Under the rules' fatigue constraint the human's fatigue limit
  (:attr:`HumanModel.fatigue_limit`) is a hard constraint, and the human may have to rest
  (:mod:`hrc_asp.mdp.fatigue_constraint`). The human still judges the assembly as it
  always does, so a violation (only possible with an exempt task or a stochastic overrun)
  still makes it unwanted.
- After a decision the clock jumps to the next completion (but for the robot's new choice
  after a lost pick, and a rest), and the human model's fatigue is updated for working or
  resting over that interval (:attr:`TeamAssembly.fatigue_trace` records it at every such
  instant; between two instants it only rises or only falls). The human model's state
  changes only through :meth:`TeamAssembly.step` and :meth:`TeamAssembly.reset` (the masks
  of a state are cached).
- When every task is finished the human model judges the assembly (the tasks in the order
  they were started) and the team reward is eq. 16 on the makespan.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hrc_asp.errors import ConfigurationError, InvalidActionError
from hrc_asp.humans.base import Decision, FinishedAssembly, HumanModel
from hrc_asp.mdp.agents import AGENTS, HUMAN, ROBOT
from hrc_asp.mdp.cache import remember
from hrc_asp.mdp.checks import action_index
from hrc_asp.mdp.fatigue_constraint import rest_before, rest_needed, within_limit
from hrc_asp.mdp.reward import RewardNormalizer
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.times import draw_task_time
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.parts import RobotSpec

_ORDER = (HUMAN, ROBOT)  # who gets a task both picked, and who starts first


class Work(NamedTuple):
    """One task done by one agent (immutable; a named tuple because it is quick to build)."""

    agent: str
    action: int
    start: float
    end: float


#: ``Work(...)`` without the named tuple's keyword handling (for speed).
_new_work = tuple.__new__


class TeamAssembly:
    """One team assembly after another; see the module docstring for the rules.

    :param problem: the problem, with its ``[robot]`` data and ergonomic loads.
    :param human: the human model (fatigue, durations, judging).
    :param rules: the conflict rule, the fatigue limit as verdict or constraint, and the task
        times (deterministic by default).
    :param normalizer: the eq. 16 normalizer (shared across episodes; a new one by default).
    """

    def __init__(self, problem: AssemblyProblem, human: HumanModel,
                 rules: TeamRules | None = None, *,
                 normalizer: RewardNormalizer | None = None) -> None:
        rules = TeamRules() if rules is None else rules
        if not isinstance(rules, TeamRules):
            raise ConfigurationError(f"rules must be a TeamRules, got {rules!r}")
        self.problem = problem
        self.human = human
        self.rules = rules
        # The rules as attributes, read on every start and mask (for speed).
        self._stochastic, self._std_fraction = rules.stochastic, rules.std_fraction
        self._redecide = rules.redecide
        self._constrained = rules.fatigue_constraint
        self.normalizer = RewardNormalizer() if normalizer is None else normalizer
        n = problem.n_tasks
        self.n_tasks = n
        self.wait = n
        self._all_tasks = (1 << n) - 1  # every task's bit, WAIT's not
        self._base = {HUMAN: list(problem.base_times), ROBOT: list(problem.robot_times)}
        # Each agent's change times, the tool's first (None: the attribute's own).
        others = [None] * (len(problem.times.attributes) - 1)
        self._change = {HUMAN: (float(problem.tool_change_time), *others),
                        ROBOT: (problem.robot_tool_change_time, *others)}
        capable = 0
        for a, ok in enumerate(problem.robot_can_do):
            capable |= int(ok) << a
        self._capable = {HUMAN: (1 << n) - 1, ROBOT: capable}
        self._tools = list(problem.tools)
        self._setup_of = list(problem.times.setup_of)
        # Bounded by remember(): done set -> the tasks open then (problem.open_tasks);
        # (agent, action, done set, setup) -> eq. 18; mask bits -> read-only action mask;
        # (done set, each agent's task or -1, finished) -> both agents' mask bits but for the
        # fatigue constraint; (human mask bits, done set, human's setup) -> the human's valid
        # tasks with their eq. 18 times. Shared by copies of the team (functions of their keys).
        self._open: dict[int, int] = {}
        self._nominal: dict[tuple[str, int, int, int], float] = {}
        self._mask_arrays: dict[int, np.ndarray] = {}
        self._free_masks: dict[tuple[int, int, int, bool], tuple[int, int]] = {}
        self._human_nominals: dict[tuple[int, int, int], tuple[tuple[int, float], ...]] = {}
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
        #: Each agent's setup held: an index of ``problem.times.setups`` (0: nothing yet).
        self.setups = {HUMAN: 0, ROBOT: 0}
        self.works: list[Work] = []
        self._started: tuple[int, ...] = ()
        self.conflicts = 0
        self.invalid_agents = ()
        self.invalid_actions = {HUMAN: 0, ROBOT: 0}
        self.finished = False
        self.unwanted = False
        self.human.reset(self.rng)
        self.peak_fatigue = self.human.fatigue
        self._forget_masks()
        #: ``(clock, fatigue)`` at the start and after every move of the clock.
        self.fatigue_trace: list[tuple[float, float]] = [(0.0, self.human.fatigue)]
        self.rests = 0  # times the fatigue constraint made the whole team stop for a rest

    @property
    def busy_mask(self) -> int:
        mask = 0
        for work in self.running.values():
            mask |= 1 << work.action
        return mask

    @property
    def started(self) -> tuple[int, ...]:
        """The tasks in the order they were started, by either agent."""
        works = self.works
        if len(self._started) != len(works):  # kept between starts, for speed
            self._started = tuple([w.action for w in works])
        return self._started

    def _forget_masks(self) -> None:
        """Empty the per-state cache of :meth:`mask_bits` (and so :meth:`task_mask`) at every
        change of the state: reset, a start, a move of the clock, the end (the human's fatigue,
        which the fatigue constraint reads, only changes with the clock).

        A new dict each time, never cleared in place: copies of the team (``copy.copy``) may
        share the old one, which stays right for them."""
        self._mask_bits: dict[str, int] = {}
        self._masks_done = self.done_mask  # a done set assigned from outside renews it too

    def _fill_mask(self, agent: str) -> int:
        """:meth:`mask_bits` computed from the state, kept in the per-state cache (both
        agents' at once, but the human's under the fatigue constraint: only when asked)."""
        if self._masks_done != self.done_mask:
            self._forget_masks()
        running, masks = self.running, self._mask_bits
        robot, human = running.get(ROBOT), running.get(HUMAN)
        key = (self.done_mask, -1 if robot is None else robot.action,
               -1 if human is None else human.action, self.finished)
        pair = self._free_masks.get(key)
        if pair is None:
            pair = remember(self._free_masks, key, self._masks_without_limit())
        masks[ROBOT] = pair[0]
        if not self._constrained:
            masks[HUMAN] = pair[1]
        elif agent == HUMAN:
            tasks = pair[1] & self._all_tasks
            if tasks:
                tasks = within_limit(self, tasks)
            masks[HUMAN] = tasks | (bool(running) or not tasks) << self.wait
        return masks[agent]

    def _masks_without_limit(self) -> tuple[int, int]:
        """Both agents' :meth:`mask_bits` but for the fatigue constraint: the tasks an agent
        may start (open, not in progress, its own; none while it is busy or at the end) and
        WAIT (:meth:`can_wait`)."""
        running = self.running
        free = 0  # open and not in progress
        if not self.finished:
            done = self.done_mask
            free = self._open.get(done)
            if free is None:
                free = remember(self._open, done, self.problem.open_tasks(done))
            for work in running.values():
                free &= ~(1 << work.action)
        bits = []
        for agent in (ROBOT, HUMAN):
            tasks = 0 if agent in running else free & self._capable[agent]
            # WAIT while a task is in progress (a busy agent's own counts) or with nothing to do.
            bits.append(tasks | (bool(running) or not tasks) << self.wait)
        return bits[0], bits[1]

    def task_mask(self, agent: str) -> int:
        """Bit ``a``: ``agent`` may start task ``a`` now (0 while it is busy)."""
        bits = self._mask_bits.get(agent)  # per-state cache, for speed
        if bits is None or self._masks_done != self.done_mask:
            bits = self._fill_mask(agent)
        return bits & self._all_tasks

    def capable(self, agent: str) -> int:
        """Bit ``a``: ``agent`` can do task ``a`` (the robot's ``[robot]`` data)."""
        return self._capable[agent]

    def can_wait(self, agent: str) -> bool:
        """WAIT is valid for a busy agent, while a task is in progress, or with nothing to do."""
        return bool(self.mask_bits(agent) >> self.wait & 1)

    def mask_bits(self, agent: str) -> int:
        """:meth:`action_mask` as bits: the tasks of :meth:`task_mask`, WAIT at bit N."""
        bits = self._mask_bits.get(agent)  # per-state cache, for speed
        if bits is None or self._masks_done != self.done_mask:
            bits = self._fill_mask(agent)
        return bits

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
        """Eq. 18 for ``agent`` doing ``action`` now (its base time, setup, finished tasks)."""
        key = (agent, action, self.done_mask, self.setups[agent])
        t = self._nominal.get(key)
        if t is None:
            times = self.problem.times
            t = remember(self._nominal, key, times.time(
                action, self.done_mask, times.setups[self.setups[agent]],
                base=self._base[agent][action], changes=self._change[agent]))
        return t

    def expected_time(self, agent: str, action: int) -> float:
        """The deterministic time ``agent`` would take for ``action`` if started now."""
        nominal = self.nominal_time(agent, action)
        return self.human.duration(action, nominal) if agent == HUMAN else nominal

    def decision(self, robot_plan: int | None = None) -> Decision:
        """What the simulated human sees now (``robot_plan``: the robot's action, when the
        human can see it before it acts)."""
        bits = self.mask_bits(HUMAN)
        n = self.n_tasks
        times = [math.inf] * n
        done = self.done_mask
        key = (bits, done, self.setups[HUMAN])
        nominals = self._human_nominals.get(key)
        if nominals is None:  # the valid tasks and their eq. 18 times, in task order
            nominals = remember(self._human_nominals, key, tuple(
                (a, self.nominal_time(HUMAN, a)) for a in range(n) if bits >> a & 1))
        duration = self.human.duration
        for a, t in nominals:  # the valid tasks' times (expected_time)
            times[a] = duration(a, t)
        return Decision.quick(self._mask_array(bits), tuple(times), done, self.started,
                              ROBOT in self.running, self.clock, robot_plan)

    def simulated_human_action(self, robot_plan: int | None = None) -> int:
        """The simulated human's action now: WAIT while it is busy (its only valid action; the
        model is not asked), else its model's choice, seeing ``robot_plan``."""
        if HUMAN in self.running:
            return self.wait
        return self.human.choose(self.decision(robot_plan))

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
        if type(action) is int and 0 <= action <= self.wait:
            return bool(self.mask_bits(agent) >> action & 1)  # the same, on the bits (speed)
        return (action == self.wait and self.can_wait(agent)) or (
            0 <= action < self.n_tasks and bool(self.task_mask(agent) >> action & 1))

    def step(self, actions: dict[str, int], *, penalize: bool = False) -> tuple[float, bool]:
        """Apply both agents' actions and advance to the next completion (see the module
        docstring for a lost pick and a rest); ``(reward, finished)``.

        A missing agent is taken as WAIT. An action that is not an integer (see
        :func:`~hrc_asp.mdp.checks.action_index`) always raises
        :class:`~hrc_asp.InvalidActionError`;
        an invalid one raises it too, naming the agent, before anything changes; with
        ``penalize`` it is taken as WAIT instead and the agent is listed in
        :attr:`invalid_agents` (the clock stays put if then nothing is in progress, and the
        fatigue constraint forces no rest while the robot could start a task).
        """
        if self.finished:
            raise InvalidActionError("the assembly is finished; call reset()")
        wait = self.wait
        robot, human = actions.get(ROBOT, wait), actions.get(HUMAN, wait)
        # Every type first, a refusal changes nothing (Python ints skip the call, for speed).
        if type(robot) is not int:
            robot = action_index(robot, wait + 1, ROBOT)
        if type(human) is not int:
            human = action_index(human, wait + 1, HUMAN)
        self.invalid_agents: tuple[str, ...] = ()
        # is_valid, written out on the mask bits; WAIT is valid while anything runs (for speed)
        running = self.running
        if not ((robot == wait and running)
                or (0 <= robot <= wait and self.mask_bits(ROBOT) >> robot & 1)):
            robot = self._refused(ROBOT, robot, penalize)
        if not ((human == wait and running)
                or (0 <= human <= wait and self.mask_bits(HUMAN) >> human & 1)):
            human = self._refused(HUMAN, human, penalize)
        conflict = human == robot != wait
        if conflict:
            robot = wait
            self.conflicts += 1
        if human != wait:  # the human first (_ORDER)
            self._start(HUMAN, human)
        if robot != wait:
            self._start(ROBOT, robot)
        if conflict and self._redecide and self.task_mask(ROBOT):
            return 0.0, False  # the robot lost the pick: it decides again at this instant
        if not self.running:
            rest = rest_needed(self) if self._constrained else math.inf
            if rest < math.inf:  # the fatigue constraint holds the human back: it rests
                self._idle(rest)
                return 0.0, False
            if self.invalid_agents:
                return 0.0, False  # an invalid action stood in for the only work
            # Unreachable with valid actions: an idle agent that can start a task may not
            # WAIT while nothing runs, and some task is always startable by someone.
            raise RuntimeError("no task is in progress and none was started")
        self._advance()
        if self.done_mask != self._all_tasks:  # problem.full_mask
            return 0.0, False
        self.finished = True
        self._forget_masks()
        assembly = FinishedAssembly(
            started=self.started,
            human_tasks=tuple([w.action for w in self.works if w.agent == HUMAN]),
            robot_tasks=tuple([w.action for w in self.works if w.agent == ROBOT]),
            makespan=self.clock, peak_fatigue=self.peak_fatigue)
        self.unwanted = bool(self.human.judge(assembly))
        return self.normalizer(self.clock, self.unwanted), True

    def _refused(self, agent: str, action: int, penalize: bool) -> int:
        """An invalid action of ``agent``: raise, or (``penalize``) count it and WAIT."""
        if not penalize:
            raise InvalidActionError(self.why_invalid(agent, action))
        self.invalid_agents += (agent,)
        self.invalid_actions[agent] += 1
        return self.wait

    def _start(self, agent: str, action: int) -> None:
        # expected_time, with nominal_time's cache read here directly (for speed)
        t = self._nominal.get((agent, action, self.done_mask, self.setups[agent]))
        if t is None:
            t = self.nominal_time(agent, action)
        if agent == HUMAN:
            t = self.human.duration(action, t)
        if self._stochastic:
            t = draw_task_time(self.rng, t, self._std_fraction)
        clock = self.clock
        work = _new_work(Work, (agent, action, clock, clock + t))
        self.running[agent] = work
        works = self.works
        works.append(work)
        if len(self._started) == len(works) - 1:  # started kept in step (for speed)
            self._started += (action,)
        self.tools[agent] = self._tools[action]
        self.setups[agent] = self._setup_of[action]
        self._mask_bits = {}  # _forget_masks() written out (for speed)
        self._masks_done = self.done_mask

    def _advance(self) -> None:
        # The two agents written out rather than loops over ``running`` (for speed).
        running, human = self.running, self.human
        work, robot_work = running.get(HUMAN), running.get(ROBOT)
        if work is None:
            end = robot_work.end
        elif robot_work is None:
            end = work.end
        else:
            end = min(work.end, robot_work.end)
        dt = end - self.clock
        if work is not None:
            human.work(work.action, dt)
        else:
            human.rest(dt)
        fatigue = human.fatigue
        if fatigue > self.peak_fatigue:  # max(peak_fatigue, fatigue)
            self.peak_fatigue = fatigue
        self.clock = end
        self.fatigue_trace.append((end, fatigue))
        if work is not None and work.end <= end:
            del running[HUMAN]
            self.done_mask |= 1 << work.action
        if robot_work is not None and robot_work.end <= end:
            del running[ROBOT]
            self.done_mask |= 1 << robot_work.action
        self._mask_bits = {}  # _forget_masks() written out (for speed)
        self._masks_done = self.done_mask

    def _idle(self, dt: float) -> None:
        """The whole team stands still for ``dt`` while the human rests."""
        self.human.rest(dt)
        self.clock += dt
        self.rests += 1
        self.fatigue_trace.append((self.clock, self.human.fatigue))
        self._forget_masks()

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
                "unwanted": self.unwanted, "conflicts": self.conflicts, "rests": self.rests,
                "fatigue_trace": [list(point) for point in self.fatigue_trace],
                "invalid_actions": dict(self.invalid_actions),
                "sequence": self.problem.ids_of(self.started)}


def human_alone(problem: AssemblyProblem, human: HumanModel, sequence_ids: list[int],
                rng: np.random.Generator | None = None,
                rules: TeamRules | None = None) -> dict[str, object]:
    """The human doing ``sequence_ids`` alone (the robot idle) under ``rules``: the final
    summary.

    Under the fatigue constraint the human rests before a task of the sequence that would take
    it over its fatigue limit, as briefly as the constraint allows (the team's ``rests``).
    """
    rules = TeamRules() if rules is None else rules
    idle_robot = RobotSpec(cannot_do=problem.task_ids)
    team = TeamAssembly(problem.replace(robot=idle_robot), human, rules)
    team.reset(rng if rng is not None else np.random.default_rng(0))
    index = problem.index_of
    for tid in sequence_ids:
        if rules.fatigue_constraint and not team.task_mask(HUMAN) >> index[tid] & 1:
            team._idle(rest_before(team, index[tid], float(human.fatigue_limit)))
        team.step({HUMAN: index[tid], ROBOT: team.wait})
    return team.summary()
