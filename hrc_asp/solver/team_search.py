"""What the team searches share: the lower bound, copies of a team, the dominance key.

:func:`~hrc_asp.solver.team.solve_team` (the team optimum) and
:func:`~hrc_asp.solver.best_response.solve_best_response` (the robot's best response to a
fixed human) both search over copies of a :class:`~hrc_asp.mdp.team.TeamAssembly` and cut
by :class:`TeamBound` (the best response by :class:`WorkSplitBound`, which adds the linear
relaxation of the two agents' work split).

Lower bound (a node at clock ``c``; ``U`` the tasks not started, ``R`` the works running):

- every running work must finish: ``max(end)``;
- the critical path: a task of ``U`` starts no earlier than ``c`` and than each unfinished
  prerequisite's finish (a running one's end, or that task's own earliest finish), and takes
  at least ``m_a``;
- the work: from ``c`` each of the two agents works at most ``T - c``, so
  ``T >= c + (sum of the running works' remaining time + sum of m_a over U) / 2``;
- the human's own work: the tasks the robot cannot do fall to the human, so
  ``T >= c + (the human's remaining time) + sum of their human minimum``.

``m_a`` is the least time any agent can take for task ``a`` from here: the agent's base time,
the corrections of the tasks done now, every negative correction of a task not done yet (any
of them may be done before ``a`` starts) and no tool change (or a negative one), and never
below 0. It is a lower bound of eq. 18 for every done set that can still come, and thus of
the robot's time. For the human it is a lower bound only where the human model never makes a
task quicker than eq. 18, which the model declares (:attr:`Pruning.never_quicker
<hrc_asp.humans.base.Pruning.never_quicker>`): the preference human does (its duration is
eq. 18), and so do the fatigued human and its variants, whose duration is eq. 18 times
``1 + slowdown * fatigue`` with ``slowdown >= 0`` and fatigue in ``[0, 1)``. For a model
that does not, the search takes 0 as the human's least time (sound, and weak).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly
from hrc_asp.problem.graph import topological_order
from hrc_asp.problem.model import AssemblyProblem


class TeamBound:
    """A lower bound of the makespan of every completion of a team node (module docstring)."""

    def __init__(self, problem: AssemblyProblem, human_exact: bool) -> None:
        n = problem.n_tasks
        self.n = n
        c = problem.correction_matrix
        self.neg = [float(sum(min(0.0, c[k, a]) for k in range(n) if k != a)) for a in range(n)]
        self.pos = [[max(0.0, float(c[k, a])) for k in range(n)] for a in range(n)]
        change_h = min(0.0, float(problem.tool_change_time))
        change_r = min(0.0, float(problem.robot_tool_change_time))
        self.base_h = [float(b) + change_h if human_exact else -math.inf
                       for b in problem.base_times]
        self.base_r = [float(b) + change_r if ok else math.inf
                       for b, ok in zip(problem.robot_times, problem.robot_can_do, strict=True)]
        self.robot_cannot = [not ok for ok in problem.robot_can_do]
        self.prerequisites = list(problem.prerequisite_masks)
        self.order = topological_order(self.prerequisites) or list(range(n))
        self.full = problem.full_mask
        self._least: dict[int, tuple[list[float], list[float]]] = {}

    def least(self, done: int) -> tuple[list[float], list[float]]:
        """Per task: the least time of any agent, and of the human, from done set ``done``."""
        found = self._least.get(done)
        if found is None:
            any_agent, human = [], []
            for a in range(self.n):
                corr = self.neg[a] + sum(p for k, p in enumerate(self.pos[a]) if done >> k & 1)
                h = max(0.0, self.base_h[a] + corr)
                any_agent.append(min(h, max(0.0, self.base_r[a] + corr)))
                human.append(h)
            found = self._least[done] = (any_agent, human)
        return found

    def __call__(self, team: TeamAssembly) -> float:
        clock, done = team.clock, team.done_mask
        if team.finished:
            return clock
        least, least_h = self.least(done)
        finish: dict[int, float] = {}
        bound = clock
        remaining = human_left = 0.0
        for agent, work in team.running.items():
            finish[work.action] = work.end
            remaining += work.end - clock
            if agent == HUMAN:
                human_left += work.end - clock
            bound = max(bound, work.end)
        unstarted = self.full & ~done
        for a in finish:
            unstarted &= ~(1 << a)
        total = 0.0
        for a in self.order:
            if not unstarted >> a & 1:
                continue
            start = clock
            wait = self.prerequisites[a] & ~done
            while wait:
                low = wait & -wait
                start = max(start, finish.get(low.bit_length() - 1, clock))
                wait ^= low
            finish[a] = start + least[a]
            bound = max(bound, finish[a])
            total += least[a]
            if self.robot_cannot[a]:
                human_left += least_h[a]
        return max(bound, clock + (remaining + total) / 2, clock + human_left)


class WorkSplitBound(TeamBound):
    """:class:`TeamBound`, and the two agents' work split at best (sound for any team node):
    the least ``T`` with both agents' remaining work (their running works' rest, then each
    unstarted task at its least time for the agent that takes it, the ones the robot cannot
    do the human's) within ``T - clock``, tasks split fractionally (the linear relaxation of
    two unrelated machines: the tasks go to the human in order of its time over the robot's
    until the loads meet)."""

    def __init__(self, problem: AssemblyProblem, human_exact: bool) -> None:
        super().__init__(problem, human_exact)
        self._orders: dict[int, list[tuple[int, float, float]]] = {}

    def split_order(self, done: int) -> list[tuple[int, float, float]]:
        """Per task from done set ``done``: ``(task, human's least, robot's least)``, the ones
        the robot cannot do first, then by the human's time over the robot's."""
        found = self._orders.get(done)
        if found is None:
            _, human = self.least(done)
            robot = []
            for a in range(self.n):
                corr = self.neg[a] + sum(p for k, p in enumerate(self.pos[a]) if done >> k & 1)
                robot.append(max(0.0, self.base_r[a] + corr))
            found = sorted(((a, human[a], robot[a]) for a in range(self.n)),
                           key=lambda t: -1.0 if math.isinf(t[2]) else
                           (t[1] / t[2] if t[2] > 0 else math.inf))
            self._orders[done] = found
        return found

    def __call__(self, team: TeamAssembly) -> float:
        bound = super().__call__(team)
        if team.finished:
            return bound
        clock = team.clock
        unstarted = self.full & ~team.done_mask & ~team.busy_mask
        human = robot = 0.0
        for agent, work in team.running.items():
            if agent == HUMAN:
                human += work.end - clock
            else:
                robot += work.end - clock
        movable = []
        for a, h, r in self.split_order(team.done_mask):
            if unstarted >> a & 1:
                if math.isinf(r):
                    human += h
                else:
                    robot += r
                    movable.append((h, r))
        for h, r in movable:  # to the human, while that lowers the larger load
            if human + h <= robot - r:
                human, robot = human + h, robot - r
            else:
                if human < robot:
                    share = (robot - human) / (h + r)
                    human, robot = human + share * h, robot - share * r
                break
        return max(bound, clock + max(human, robot))


def renewed_attributes(team: TeamAssembly, rng: np.random.Generator) -> list[str]:
    """Reset ``team`` and name the containers :meth:`TeamAssembly.reset` renews (its episode
    state; the containers it keeps are caches of the problem, shared by every copy)."""
    before = dict(vars(team))
    team.reset(rng)
    return [name for name, value in vars(team).items()
            if isinstance(value, dict | list | set) and value is not before.get(name)]


class TeamForker:
    """Copies of a ``TeamAssembly``: its episode state and its human's state, nothing else.

    With ``own_rng`` each copy gets a copy of the generator too (its human draws from it),
    so that copies draw the same numbers independently of each other; without it every copy
    shares the team's generator (a search whose human never draws).
    """

    def __init__(self, team: TeamAssembly, renewed: list[str], *, own_rng: bool = False) -> None:
        self.renewed = renewed
        self.own_rng = own_rng
        self.shared = {id(team.problem): team.problem, id(team.rng): team.rng}

    def __call__(self, team: TeamAssembly) -> TeamAssembly:
        new = copy.copy(team)
        for name in self.renewed:  # containers of frozen Works and numbers
            setattr(new, name, copy.copy(getattr(team, name)))
        memo = {id(team.problem): team.problem}
        if self.own_rng:
            new.rng = memo[id(team.rng)] = copy.deepcopy(team.rng)
        else:
            memo.update(self.shared)
        new.human = copy.deepcopy(team.human, memo)
        return new


def dominance_key(team: TeamAssembly, last: int) -> tuple:
    """What the future of a node depends on under a human model that promises
    :attr:`~hrc_asp.humans.base.Pruning.dominance` (``last``: the task started last): done
    set, running works with their remaining times, both setups held, ``last`` and the fatigue.
    Of two nodes with one key, the one reached no later and no more tired does at least as
    well."""
    return (team.done_mask, tuple(sorted((a, w.action, w.end - team.clock)
                                         for a, w in team.running.items())),
            team.setups[HUMAN], team.setups[ROBOT], last, team.human.fatigue)
