"""Planning the robot's next action against sampled partners.

For each valid robot action and each sampled partner (a human model beside a copy of the
team in the observed state) the planner asks what the rest of the assembly costs: the
makespan plus :attr:`Planner.unwanted_price` if the partner would judge it unwanted. Two
ways to answer, chosen by the problem's size:

- **search** (``n_tasks <= search_tasks``): the robot's best continuation beside that partner,
  a depth-first search over its decisions (the greedy robot's action first; branch and bound
  on :meth:`Planner.lower_bound`; at most ``max_waits`` WAITs of the robot), so beside a
  partner known exactly the plan is its best response;
- **rollout** (larger problems): the continuation of a base policy, the greedy robot
  (:class:`~hrc_asp.policies.team.baselines.GreedyRobotPolicy`): one step of policy
  improvement over it.

The action taken has the least mean cost over the sampled partners (ties: the lower action).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hrc_asp.mdp.agents import ROBOT
from hrc_asp.mdp.team import TeamAssembly
from hrc_asp.policies.team.baselines import GreedyRobotPolicy
from hrc_asp.policies.team.model_based_sim import TeamSimulator


@dataclass
class Planner:
    """The robot's action of least expected cost over sampled partners (module docstring)."""

    simulator: TeamSimulator
    #: The price of an assembly the partner judges unwanted, in time units.
    unwanted_price: float = 1000.0
    #: Problems up to this many tasks are searched; larger ones use the greedy rollout.
    search_tasks: int = 12
    #: The robot's WAITs a searched continuation may hold.
    max_waits: int = 3

    def __post_init__(self) -> None:
        problem = self.simulator.problem
        self.base = GreedyRobotPolicy(problem)
        self.search = problem.n_tasks <= self.search_tasks
        # Each task's least time by either agent: its quicker base time with every negative
        # correction (setup changes and fatigue only add to it).
        corrections = np.minimum(problem.correction_matrix, 0.0).sum(axis=0)
        self._least = [max(0.0, min(h, r) + float(c)) for h, r, c in
                       zip(problem.base_times, problem.robot_times, corrections, strict=True)]

    def lower_bound(self, team: TeamAssembly) -> float:
        """A makespan no continuation beats: the clock plus half the work left (two agents),
        and no sooner than the tasks in progress end."""
        running = team.running.values()
        busy = team.done_mask
        ends = team.clock
        left = 0.0
        for work in running:
            busy |= 1 << work.action
            left += work.end - team.clock
            ends = max(ends, work.end)
        least = self._least
        for a in range(team.n_tasks):
            if not busy >> a & 1:
                left += least[a]
        return max(ends, team.clock + left / 2)

    def cost(self, team: TeamAssembly) -> float:
        """A finished assembly's cost: its makespan, plus the price when it is unwanted."""
        return team.clock + (self.unwanted_price if team.unwanted else 0.0)

    def rollout(self, team: TeamAssembly) -> float:
        """The cost of playing the greedy robot from ``team`` (changed) to the end."""
        sim = self.simulator
        while not sim.advance(team, self.greedy_action(team)):
            pass
        return self.cost(team)

    def greedy_action(self, team: TeamAssembly) -> int:
        """The base policy's action in ``team``."""
        times = self.simulator.problem.times
        held = times.setups[team.setups[ROBOT]] if len(times.attributes) > 1 \
            else team.tools[ROBOT]
        return self.base.action_for(team.done_mask, held, team.action_mask(ROBOT))

    def best_continuation(self, team: TeamAssembly, waits: int, bound: float,
                          draws: bool) -> float:
        """The least cost reachable from ``team`` (a robot decision), below ``bound`` if any
        (``bound`` otherwise); the greedy robot's action is tried first."""
        if self.lower_bound(team) >= bound:
            return bound
        sim = self.simulator
        bits = team.mask_bits(ROBOT)
        first = self.greedy_action(team)
        actions = [first] + [a for a in range(team.wait + 1) if bits >> a & 1 and a != first]
        for action in actions:
            if action == team.wait and waits >= self.max_waits:
                continue
            child = sim.fork(team, draws)
            if sim.advance(child, action):
                value = self.cost(child)
            else:
                value = self.best_continuation(child, waits + (action == team.wait), bound,
                                               draws)
            bound = min(bound, value)
        return bound

    def action_costs(self, teams: Sequence[TeamAssembly],
                     weights: Sequence[float] | None = None,
                     draws: Sequence[bool] | None = None) -> dict[int, float]:
        """Each valid robot action's mean cost over the partners' copies ``teams`` (all in
        the same observed state), weighted by ``weights`` (equal by default); ``draws``: which
        partners draw their choices (all by default)."""
        weights = [1.0] * len(teams) if weights is None else list(weights)
        draws = [True] * len(teams) if draws is None else list(draws)
        first = teams[0]
        bits = first.mask_bits(ROBOT)
        actions = [a for a in range(first.wait + 1) if bits >> a & 1]
        sim = self.simulator
        costs = {}
        for action in actions:
            total = 0.0
            for team, weight, draw in zip(teams, weights, draws, strict=True):
                child = sim.fork(team, draw)
                if sim.advance(child, action):
                    value = self.cost(child)
                elif self.search:
                    value = self.best_continuation(child, int(action == first.wait), math.inf,
                                                   draw)
                else:
                    value = self.rollout(child)
                total += weight * value
            costs[action] = total / sum(weights)
        return costs

    def choose(self, teams: Sequence[TeamAssembly], weights: Sequence[float] | None = None,
               draws: Sequence[bool] | None = None) -> int:
        """The action of least mean cost (the lowest of equal ones)."""
        costs = self.action_costs(teams, weights, draws)
        values = np.array(list(costs.values()))
        return list(costs)[int(np.argmin(values))]


__all__ = ["Planner"]
