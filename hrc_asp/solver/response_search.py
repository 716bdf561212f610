"""The search under :func:`~hrc_asp.solver.best_response.solve_best_response`: the robot's
``RobotAssist-v0`` step, what it observes, and the AND-OR branch-and-bound over groups of
sampled episodes (see :mod:`hrc_asp.solver.best_response` for what it does and proves)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from hrc_asp.humans.base import HumanModel
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.solver.team_search import TeamForker, WorkSplitBound, dominance_key

#: Expansions between two looks at the clock and the generator.
CHECK_EVERY = 64

Value = tuple[int, float]  # (unwanted episodes, summed makespan), compared lexicographically
INF: Value = (1 << 62, math.inf)


def robot_step(team: TeamAssembly, action: int) -> None:
    """One ``RobotAssist-v0`` step: the robot's ``action``, the human's model answering it,
    then the team steps in which the robot can only WAIT, played through."""
    team.step({ROBOT: action, HUMAN: team.simulated_human_action(action)})
    play_through(team)


def play_through(team: TeamAssembly) -> None:
    """Step ``team`` while the robot can only WAIT (as ``RobotAssist-v0`` does)."""
    wait = team.wait
    while not team.finished and not team.task_mask(ROBOT):
        team.step({ROBOT: wait, HUMAN: team.simulated_human_action(wait)})


def observed(team: TeamAssembly) -> tuple:
    """What the robot has observed of an episode: every start (agent, task, start and end
    time), the done set, the clock and the human's fatigue."""
    return (tuple(team.works), team.done_mask, team.clock, team.human.fatigue)


class Episode:
    """One sample's episode at a node: its team, whether the verdict is already known to be
    unwanted (``doomed``, only where the model promises how it judges) and its last start."""

    __slots__ = ("doomed", "last", "sample", "team")

    def __init__(self, team: TeamAssembly, sample: int, doomed: bool, last: int) -> None:
        self.team, self.sample, self.doomed, self.last = team, sample, doomed, last


def less(a: Value, b: Value) -> bool:
    """``a < b`` lexicographically, the makespans with a relative tolerance."""
    if a[0] != b[0]:
        return a[0] < b[0]
    return a[1] < b[1] - 1e-9 * max(1.0, abs(b[1]))


def add(a: Value, b: Value) -> Value:
    return (a[0] + b[0], a[1] + b[1])


def sub(a: Value, b: Value) -> Value:
    return (a[0] - b[0], a[1] - b[1])


def least(a: Value, b: Value) -> Value:
    return b if less(b, a) else a


Plan = tuple[int, tuple[tuple[frozenset[int], Any], ...]]  # action, (samples, their plan)


class ResponseSearch:
    """The AND-OR branch-and-bound of :mod:`hrc_asp.solver.best_response` over groups of
    episodes the robot cannot tell apart (one group of one episode beside a deterministic
    human)."""

    def __init__(self, problem: AssemblyProblem, human: HumanModel, fork: TeamForker,
                 deadline: float, memo: bool) -> None:
        pruning = human.pruning
        self.fork = fork
        self.bound = WorkSplitBound(problem, human_exact=pruning.never_quicker)
        self.verdict = pruning.dominance
        self.limit = float(human.fatigue_limit) if pruning.dominance and \
            pruning.fatigue_verdict and human.fatigue_limit is not None else math.inf
        self.preferences = problem.constraints
        self.deadline = deadline
        self.memo: dict[tuple, list[tuple[float, float, bool]]] | None = {} if memo else None
        self.tails = _tails(problem)
        #: Per task: the human's fatigue work in it (load times base time), the robot's
        #: rollout that relieves the human taking the largest first.
        self.loads = [float(t.ergonomic_load) * float(b)
                      for t, b in zip(problem.tasks, problem.base_times, strict=True)]
        self.nodes = 0
        self.timed_out = False
        self.watch: Callable[[], None] = lambda: None

    # ------------------------------------------------------------------ episodes
    def step(self, episode: Episode, action: int) -> Episode:
        """The episode after the robot's ``action`` (a new copy)."""
        team = self.fork(episode.team)
        before = len(team.works)
        robot_step(team, action)
        return self.judged(Episode(team, episode.sample, episode.doomed, episode.last), before)

    def judged(self, episode: Episode, before: int) -> Episode:
        """``episode`` with its starts from ``works[before]`` on read: its last start and,
        where the model promises how it judges, whether it is already unwanted."""
        team = episode.team
        works = team.works
        if self.verdict:
            started = 0
            for work in works[:before]:
                started |= 1 << work.action
            for work in works[before:]:
                episode.doomed = episode.doomed or self.preferences.breaks(
                    work.action, started, episode.last)
                started |= 1 << work.action
                episode.last = work.action
            episode.doomed = episode.doomed or team.peak_fatigue > self.limit
        elif len(works) > before:
            episode.last = works[-1].action
        return episode

    def lower(self, episode: Episode) -> Value:
        """A lower bound of the episode's value under any robot policy (exact when done)."""
        team = episode.team
        if team.finished:
            return (int(team.unwanted), team.clock)
        return (int(episode.doomed), self.bound(team))

    def successors(self, group: list[Episode], action: int,
                   ) -> tuple[Value, list[list[Episode]], list[Value]]:
        """The robot's ``action`` in every episode of ``group``: the finished ones' summed
        value, the unfinished ones split by what the robot observes, each part's bound."""
        finished: Value = (0, 0.0)
        parts: dict[tuple, list[Episode]] = {}
        for episode in group:
            child = self.step(episode, action)
            if child.team.finished:
                finished = add(finished, self.lower(child))
            else:
                parts.setdefault(observed(child.team) if len(group) > 1 else (), []).append(child)
        groups = list(parts.values())
        lows = [self.group_lower(g) for g in groups]
        return finished, groups, lows

    def group_lower(self, group: list[Episode]) -> Value:
        total: Value = (0, 0.0)
        for episode in group:
            total = add(total, self.lower(episode))
        return total

    # ------------------------------------------------------------------ the search
    def solve(self, group: list[Episode], upper: Value,
              incumbent: tuple[Value, Plan] | None = None,
              ) -> tuple[Value | None, Plan | None, Value]:
        """``(value, plan, low)`` of ``group``: ``low`` a lower bound of its best value; the
        best value and its plan where it is below ``upper`` (``None, None`` where ``low``
        proves it is not); past the deadline, the best plan found (a rollout where none)."""
        self.nodes += 1
        if self.nodes % CHECK_EVERY == 1:
            self.watch()
            if time.perf_counter() > self.deadline:
                self.timed_out = True
        if self.timed_out:
            value, plan = self.rollout(group, self._by_bound)
            return value, plan, self.group_lower(group)
        if self.memo is not None:  # one episode: a node reached earlier may dominate it
            episode = group[0]
            team = episode.team
            seen = self.memo.setdefault(dominance_key(team, episode.last), [])
            if any(c <= team.clock and p <= team.peak_fatigue and d <= episode.doomed
                   for c, p, d in seen):
                return None, None, upper
            seen.append((team.clock, team.peak_fatigue, episode.doomed))
        options = []
        bits = group[0].team.mask_bits(ROBOT)
        for action in range(group[0].team.wait + 1):
            if bits >> action & 1:
                finished, groups, lows = self.successors(group, action)
                low = finished
                for part_low in lows:
                    low = add(low, part_low)
                options.append((low, action, finished, groups, lows))
        options.sort(key=lambda option: option[0])
        best, best_plan = incumbent if incumbent is not None else (None, None)
        low_all = INF
        for low, action, finished, groups, lows in options:
            threshold = upper if best is None else least(upper, best)
            if self.timed_out or not less(low, threshold):
                low_all = least(low_all, low)
                if self.timed_out:
                    continue  # no more searching: the bound is all this option adds
                break  # the options are sorted: none of the rest is below the threshold
            value, plans, action_low = self._and(groups, lows, finished, threshold)
            low_all = least(low_all, action_low)
            if value is not None and (best is None or less(value, best)):
                best, best_plan = value, (action, plans)
        if best is None and self.timed_out:
            best, best_plan = self.rollout(group, self._by_bound)
        if best is not None and (self.timed_out or less(best, upper)):
            return best, best_plan, least(low_all, best)
        return None, None, low_all

    def _and(self, groups: list[list[Episode]], lows: list[Value], finished: Value,
             threshold: Value) -> tuple[Value | None, tuple, Value]:
        """The parts of one action solved in turn while their sum can beat ``threshold``:
        their summed value and plans (``None`` when cut) and the action's lower bound."""
        total = low_sum = finished
        remaining: Value = (0, 0.0)  # the bounds of the parts not solved yet
        for part_low in lows:
            remaining = add(remaining, part_low)
        plans = []
        for part, part_low in zip(groups, lows, strict=True):
            remaining = sub(remaining, part_low)
            upper = INF if self.timed_out else sub(sub(threshold, total), remaining)
            value, plan, low = self.solve(part, upper)
            low_sum = add(low_sum, low)
            if value is None:
                return None, (), add(low_sum, remaining)
            total = add(total, value)
            plans.append((frozenset(e.sample for e in part), plan))
        return total, tuple(plans), low_sum

    # ------------------------------------------------------------------ rollouts
    def _by_bound(self, group: list[Episode], action: int) -> Value:
        finished, _, lows = self.successors(group, action)
        for part_low in lows:
            finished = add(finished, part_low)
        return finished

    def _by_critical_path(self, group: list[Episode], action: int) -> Value:
        return (0, -self.tails[action] if action < len(self.tails) else math.inf)

    def _by_load(self, group: list[Episode], action: int) -> Value:
        return (0, -self.loads[action] if action < len(self.loads) else math.inf)

    def rollout(self, group: list[Episode], score: Callable[[list[Episode], int], Value],
                ) -> tuple[Value, Plan]:
        """A complete plan for ``group``: at every decision the action of the least
        ``score``, then each part on its own; its value."""
        bits = group[0].team.mask_bits(ROBOT)
        actions = [a for a in range(group[0].team.wait + 1) if bits >> a & 1]
        action = min(actions, key=lambda a: score(group, a))
        finished, groups, _ = self.successors(group, action)
        total, plans = finished, []
        for part in groups:
            value, plan = self.rollout(part, score)
            total = add(total, value)
            plans.append((frozenset(e.sample for e in part), plan))
        return total, (action, tuple(plans))


def _tails(problem: AssemblyProblem) -> list[float]:
    """Per task: the longest chain of base times from it to the end (the greedy robot's
    critical path first)."""
    masks = problem.prerequisite_masks
    n = problem.n_tasks
    tail = [0.0] * n
    for _ in range(n):
        for a in range(n):
            after = [tail[b] for b in range(n) if masks[b] >> a & 1]
            tail[a] = float(problem.base_times[a]) + max(after, default=0.0)
    return tail


def actions_of(plan: Plan | None, sample: int) -> list[int]:
    """Sample ``sample``'s robot actions along ``plan``."""
    actions = []
    while plan is not None:
        action, parts = plan
        actions.append(action)
        plan = next((sub for members, sub in parts if sample in members), None)
    return actions
