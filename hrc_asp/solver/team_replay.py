"""Team plans played through the real dynamics, and a local search over them.

A :class:`Plan` is each agent's tasks in the order it should start them, and per task a number
of completions the human lets pass (resting while the robot works) before starting it.
:class:`Replayer` plays a plan through :class:`~hrc_asp.mdp.team.TeamAssembly` with
deterministic times and the real human model: an idle agent starts the next task of its list
once the dynamics allow it, and WAITs for the next completion until then; where the dynamics
do not let it wait (nothing in progress and a task it may start), it starts the first task it
may of its own list, else of the other agent's. Whatever the plan, the replay is an assembly
the dynamics reach, judged by the human model: its joint actions replay it exactly.

:func:`improve` is a local search over plans, every candidate judged by its replay: move a
task within or between the agents' lists, swap two neighbours, rest once more or less before
a task; the best wanted makespan is kept (an unwanted plan scores by how far it is from wanted).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from hrc_asp.humans.base import HumanModel
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly
from hrc_asp.problem.graph import ancestor_masks
from hrc_asp.problem.model import AssemblyProblem

AGENTS = (HUMAN, ROBOT)
#: The most completions a plan lets the human rest before one task.
MAX_HOLD = 3
#: The local search goes back to its best plan after this many moves without a better one,
#: and shakes it by this many random moves.
RESTART_AFTER = 400
KICK_MOVES = 4


@dataclass(frozen=True)
class Plan:
    """Each agent's tasks in start order, and the human's rests (completions let pass) per
    task."""

    queues: dict[str, tuple[int, ...]]
    holds: tuple[int, ...]


@dataclass(frozen=True)
class Replay:
    """A plan's assembly: its makespan, verdict, peak fatigue, joint actions and schedule."""

    makespan: float
    unwanted: bool
    peak_fatigue: float
    actions: list[dict[str, int]]
    schedule: dict[str, list[list[float]]]
    #: How far from wanted: 0 when wanted, else 1 + the rules broken + the fatigue excess.
    violation: float

    @property
    def score(self) -> tuple[float, float]:
        """Smaller is better: wanted first, then the makespan."""
        return (self.violation, self.makespan)


class Replayer:
    """Plays plans through one reused :class:`TeamAssembly` (reset with ``seed`` each time)."""

    def __init__(self, problem: AssemblyProblem, human: HumanModel, rules: TeamRules,
                 seed: int) -> None:
        self.problem = problem
        self.team = TeamAssembly(problem, human, rules.deterministic())
        self.seed = seed
        self.calls = 0

    def __call__(self, plan: Plan) -> Replay:
        self.calls += 1
        team, problem = self.team, self.problem
        team.reset(np.random.default_rng(self.seed))
        wait = team.wait
        queues = plan.queues
        heads = {HUMAN: 0, ROBOT: 0}
        rested = [0] * team.n_tasks
        actions: list[dict[str, int]] = []
        for _ in range(8 * team.n_tasks + 64):
            if team.finished:
                break
            started = team.done_mask | team.busy_mask
            running = bool(team.running)
            choice = {}
            for agent in AGENTS:
                if agent in team.running:
                    choice[agent] = wait
                    continue
                queue = queues[agent]
                head = heads[agent]
                while head < len(queue) and started >> queue[head] & 1:
                    head += 1
                heads[agent] = head
                bits = team.mask_bits(agent)
                may_wait = bits >> wait & 1
                tasks = bits & ~(1 << wait)
                taken = choice.get(HUMAN, wait) if agent == ROBOT else wait
                if taken != wait:
                    tasks &= ~(1 << taken)  # the human starts that one now
                task = queue[head] if head < len(queue) else None
                if task is not None and tasks >> task & 1:
                    if agent == HUMAN and rested[task] < plan.holds[task] and running:
                        rested[task] += 1
                        choice[agent] = wait
                    else:
                        choice[agent] = task
                elif may_wait:
                    choice[agent] = wait
                elif tasks:
                    choice[agent] = _forced(tasks, queue,
                                            queues[ROBOT if agent == HUMAN else HUMAN])
                else:  # its only task is the human's now: it loses the pick
                    choice[agent] = taken
            actions.append(choice)
            team.step(dict(choice))
        if not team.finished:
            raise RuntimeError("a team plan's replay did not finish")
        return self._result(team, problem, actions)

    def _result(self, team: TeamAssembly, problem: AssemblyProblem,
                actions: list[dict[str, int]]) -> Replay:
        violation = 0.0
        if team.unwanted:
            ids = problem.ids_of(team.started)
            violation = 1.0 + sum(rule.is_broken_by(ids) for rule in problem.preferences)
            limit = team.human.fatigue_limit
            if limit is not None:
                violation += 10.0 * max(0.0, team.peak_fatigue - limit)
        schedule = {agent: [[tid, start, end] for tid, start, end in works]
                    for agent, works in team.schedule().items()}
        return Replay(team.clock, bool(team.unwanted), float(team.peak_fatigue), actions,
                      schedule, violation)


def _forced(tasks: int, own: tuple[int, ...], other: tuple[int, ...]) -> int:
    """The task an agent that may not wait starts (``tasks``: those it may, not none): the
    first of its own list, else of the other's, else the lowest."""
    for queue in (own, other):
        for task in queue:
            if tasks >> task & 1:
                return task
    return (tasks & -tasks).bit_length() - 1


def plan_of(schedule: dict[str, list[tuple[int, float, float]]], n_tasks: int) -> Plan:
    """The plan of a schedule (per agent ``(task, start, end)`` in start order): its lists,
    and no rest."""
    return Plan({agent: tuple(work[0] for work in schedule.get(agent, ())) for agent in AGENTS},
                (0,) * n_tasks)


def improve(replayer: Replayer, plan: Plan, best: Replay, deadline: float,
            rng: np.random.Generator, *, stop_when_wanted: bool = False) -> tuple[Plan, Replay]:
    """A local search from ``plan`` (replayed as ``best``) until ``deadline``
    (``time.perf_counter()``), or (``stop_when_wanted``) until a wanted one is found:
    simulated annealing over the moves of the module docstring."""
    problem = replayer.problem
    capable = {HUMAN: [True] * problem.n_tasks, ROBOT: list(problem.robot_can_do)}
    ancestors = ancestor_masks(problem.prerequisite_masks)
    current, current_replay = plan, best
    best_plan = plan
    start = time.perf_counter()
    span = max(1e-9, deadline - start)
    scale = 0.01 * best.makespan
    since_best = 0
    while True:
        now = time.perf_counter()
        if now >= deadline:
            break
        candidate = _neighbour(current, rng, capable, ancestors)
        if candidate is None:
            continue
        replay = replayer(candidate)
        temperature = scale * max(0.0, 1.0 - (now - start) / span)
        delta = _difference(replay.score, current_replay.score)
        if delta <= 0 or (temperature > 0 and rng.random() < math.exp(-delta / temperature)):
            current, current_replay = candidate, replay
        if replay.score < best.score:
            best, best_plan, since_best = replay, candidate, 0
            if stop_when_wanted and not best.unwanted:
                break
        else:
            since_best += 1
            if since_best > RESTART_AFTER:  # back to the best, shaken by a few moves
                current, since_best = best_plan, 0
                for _ in range(KICK_MOVES):
                    current = _neighbour(current, rng, capable, ancestors) or current
                current_replay = replayer(current)
    return best_plan, best


def _difference(a: tuple[float, float], b: tuple[float, float]) -> float:
    """How much worse score ``a`` is than ``b``, in t.u. (a violation weighs 100 t.u.)."""
    return 100.0 * (a[0] - b[0]) + (a[1] - b[1])


def _neighbour(plan: Plan, rng: np.random.Generator, capable: dict[str, list[bool]],
               ancestors: list[int]) -> Plan | None:
    """One random move of the module docstring, or None when it changes nothing."""
    queues = {agent: list(queue) for agent, queue in plan.queues.items()}
    holds = plan.holds
    kind = rng.random()
    if kind < 0.15:  # rest once more or less before one of the human's tasks
        if not queues[HUMAN]:
            return None
        task = queues[HUMAN][int(rng.integers(len(queues[HUMAN])))]
        hold = holds[task] + (1 if rng.random() < 0.5 else -1)
        if not 0 <= hold <= MAX_HOLD:
            return None
        holds = (*holds[:task], hold, *holds[task + 1:])
    elif kind < 0.45:  # swap two neighbours of one list
        agent = AGENTS[int(rng.integers(2))]
        queue = queues[agent]
        if len(queue) < 2:
            return None
        k = int(rng.integers(len(queue) - 1))
        a, b = queue[k], queue[k + 1]
        if ancestors[b] >> a & 1:
            return None
        queue[k], queue[k + 1] = b, a
    else:  # move one task, maybe to the other agent, between its list's neighbours in order
        agent = AGENTS[int(rng.integers(2))]
        if not queues[agent]:
            return None
        task = queues[agent].pop(int(rng.integers(len(queues[agent]))))
        target = agent
        if rng.random() < 0.5:
            other = ROBOT if agent == HUMAN else HUMAN
            if capable[other][task]:
                target = other
        queue = queues[target]
        low = max((k + 1 for k, t in enumerate(queue) if ancestors[task] >> t & 1), default=0)
        high = min((k for k, t in enumerate(queue) if ancestors[t] >> task & 1),
                   default=len(queue))
        if low > high:
            return None
        queue.insert(int(rng.integers(low, high + 1)), task)
    return Plan({agent: tuple(queue) for agent, queue in queues.items()}, holds)
