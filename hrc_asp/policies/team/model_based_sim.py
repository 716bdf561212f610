"""The robot's simulator of the team: copies of a team assembly in an observed state, each
beside a hypothetical partner (a human model built from a parameter vector).

Only what the robot observes goes into a copy (:class:`TeamView`): the done set, the works
started so far (who does which task, when it started and when it ends), the clock, the
human's fatigue now and its peak so far. The partner is the robot's own model instance; the
dynamics are :class:`~hrc_asp.mdp.team.TeamAssembly`'s, stepped as ``RobotAssist-v0`` steps
them (the human sees the robot's action, steps where the robot can only WAIT are played
through).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from hrc_asp.humans.base import HumanModel
from hrc_asp.mdp.agents import HUMAN, ROBOT
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import TeamAssembly, Work
from hrc_asp.problem.model import AssemblyProblem

#: A cap on the team steps of one simulated assembly (the environment's own limit is 10 N).
STEP_FACTOR = 10


@dataclass(frozen=True)
class TeamView:
    """What the robot observes of a team assembly at one of its decisions."""

    clock: float
    done_mask: int
    works: tuple[Work, ...]  # every task started so far, in start order (ends included)
    fatigue: float  # the human's fatigue now
    peak_fatigue: float
    #: Each agent's setup held (an index of ``problem.times.setups``) where the works do not
    #: say it (a view read from an observation vector); None: their latest task's.
    setups: dict[str, int] | None = None

    @classmethod
    def of(cls, team: TeamAssembly) -> TeamView:
        """The observable state of ``team`` (its human model's fatigue, nothing else of it)."""
        return cls(float(team.clock), int(team.done_mask), tuple(team.works),
                   float(team.human.fatigue), float(team.peak_fatigue))

    def running(self) -> dict[str, Work]:
        """The works in progress now, by agent."""
        return {w.agent: w for w in self.works if w.end > self.clock
                and not self.done_mask >> w.action & 1}


def warm_up(human: HumanModel, fatigue: float, rng: np.random.Generator,
            load: float, fatigue_rate: float, action: int) -> None:
    """Reset ``human`` and bring it to ``fatigue`` through its own :meth:`HumanModel.work`:
    working ``-ln(1 - F) / (rate * load)`` time units on ``action`` (of ergonomic ``load``)
    from rest reaches ``F`` by the fatigue equation."""
    human.reset(rng)
    if fatigue > 0.0 and load > 0.0 and fatigue_rate > 0.0:
        human.work(action, -math.log1p(-min(fatigue, 0.999999)) / (fatigue_rate * load))


class TeamSimulator:
    """Copies of one problem's team, put in an observed state beside a given partner."""

    def __init__(self, problem: AssemblyProblem, rules: TeamRules | None, partner: HumanModel,
                 ) -> None:
        self.problem = problem
        self.template = TeamAssembly(problem, partner, rules)
        before = dict(vars(self.template))
        self.template.reset(np.random.default_rng(0))
        # The containers reset() renews are the episode's state; the others are caches of
        # the problem, shared by every copy.
        self._renewed = [name for name, value in vars(self.template).items()
                         if isinstance(value, dict | list | set)
                         and value is not before.get(name)]
        loads = problem.ergonomic_loads
        self._heaviest = int(np.argmax(loads)) if loads else 0
        self._heaviest_load = float(max(loads, default=0.0))
        self.max_steps = STEP_FACTOR * problem.n_tasks

    def team_at(self, view: TeamView, partner: HumanModel, fatigue_rate: float,
                rng: np.random.Generator) -> TeamAssembly:
        """A copy of the team in the state ``view`` beside ``partner`` (put at the observed
        fatigue; it draws from ``rng``)."""
        team = copy.copy(self.template)
        team.human = partner
        team.reset(rng)  # fresh episode containers and mask cache
        warm_up(partner, view.fatigue, rng, self._heaviest_load, fatigue_rate, self._heaviest)
        team.clock = view.clock
        team.done_mask = view.done_mask
        team.works = list(view.works)
        running = view.running()
        team.running = running
        setup_of, tools = self.problem.times.setup_of, self.problem.tools
        for work in view.works:  # the setup each agent holds: its latest task's
            team.setups[work.agent] = setup_of[work.action]
            team.tools[work.agent] = tools[work.action]
        if view.setups is not None:
            for agent, setup in view.setups.items():
                team.setups[agent] = setup
                team.tools[agent] = self.problem.times.setups[setup][0]
        team.peak_fatigue = max(view.peak_fatigue, partner.fatigue)
        team.fatigue_trace = [(view.clock, partner.fatigue)]
        return team

    def fork(self, team: TeamAssembly, draws: bool = True) -> TeamAssembly:
        """An independent copy of ``team`` and its partner (a partner of the family: its
        state is numbers, copied by a shallow copy); with ``draws`` (a partner that draws
        its choices) its generator is copied too, so both copies draw the same numbers."""
        new = copy.copy(team)
        for name in self._renewed:
            setattr(new, name, copy.copy(getattr(team, name)))
        human = new.human = copy.copy(team.human)
        if draws:
            bits = np.random.PCG64(0)
            bits.state = team.human.rng.bit_generator.state
            human.rng = np.random.Generator(bits)
        return new

    def advance(self, team: TeamAssembly, robot_action: int) -> bool:
        """Take ``robot_action`` at a robot decision and play on to the robot's next real
        choice (or the end), as ``RobotAssist-v0`` does; whether the assembly is finished."""
        wait = team.wait
        human = team.simulated_human_action(robot_action)
        _, done = team.step({ROBOT: robot_action, HUMAN: human})
        steps = 1
        while not done and not team.task_mask(ROBOT):
            human = team.simulated_human_action(wait)
            _, done = team.step({ROBOT: wait, HUMAN: human})
            steps += 1
            if steps > self.max_steps:
                raise RuntimeError(f"{self.problem.name}: a simulated assembly did not finish")
        return done


__all__ = ["TeamSimulator", "TeamView", "warm_up"]
